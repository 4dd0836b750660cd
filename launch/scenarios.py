"""Problems: a roadmap, the robots' starts and goals and how they enter, built from a config.

Scenarios (navigate.md "Environments of the seed", interfaces.md ``robots``):

* ``boundary``: each robot starts on a vertex of a random side of the roadmap's bounding box
  and has its goal on a different side (the seed's sparse-urban and dense-grid protocol).
* ``west-east``: 6 entries on the west side and 6 exits on the east side, taken evenly spread
  by latitude; each robot starts at one end and has its goal at the other (the seed's
  sparse-random protocol: robots cross in both directions).
* ``random``: distinct random starts and distinct random goals.
* ``scen`` (a movingai ``.scen``: its first ``count`` agents) and ``agents`` (JSON,
  ``{"agents": [{"start": v, "goal": v}]}``).

A vertex is on a side when it lies within half the median edge length of that side of the
bounding box. Robots sharing a start vertex wait in its FIFO entry queue.
"""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np

from netguide.launch.config.model import Config
from netguide.launch.errors import InputError
from netguide.launch.roadmaps import (
    check_connected,
    dense_grid,
    load_graph,
    load_map,
    plain_grid,
    sparse_random,
    sparse_urban,
)
from netguide.nodes.problem import GridMap, Problem
from netguide.nodes.roadmap import UNREACHABLE, Roadmap


def resolve(path: str, base: Path | None) -> Path:
    p = Path(path).expanduser()
    if not p.is_absolute() and base is not None and (base / p).exists():
        return base / p
    return p


def sides(rm: Roadmap) -> dict[str, list[int]]:
    xy = rm.xy
    lens = [float(np.hypot(*(xy[u] - xy[v]))) for u, v in rm.edges()]
    band = 0.5 * float(np.median(lens)) if lens else 0.5
    lo, hi = xy.min(axis=0), xy.max(axis=0)
    return {
        "west": [v for v in range(rm.n) if xy[v, 0] <= lo[0] + band],
        "east": [v for v in range(rm.n) if xy[v, 0] >= hi[0] - band],
        "north": [v for v in range(rm.n) if xy[v, 1] <= lo[1] + band],
        "south": [v for v in range(rm.n) if xy[v, 1] >= hi[1] - band],
    }


def build_roadmap(
    cfg: Config, base: Path | None
) -> tuple[Roadmap, GridMap | None, dict[object, int]]:
    rc = cfg.roadmap
    if rc.generator == "dense-grid":
        rm: Roadmap = dense_grid(cfg.seed)
    elif rc.generator == "sparse-random":
        rm = sparse_random(cfg.seed)
    elif rc.generator == "sparse-urban":
        rm = sparse_urban(cfg.seed)
    elif rc.generator == "grid":
        rm = plain_grid(
            cfg.seed, rc.width, rc.height, obstacles=rc.obstacles, connectivity=rc.connectivity
        )
    else:
        file_name = rc.file
        if file_name is None:
            raise InputError("config: field 'roadmap': give a generator or a file")
        p = resolve(file_name, base)
        if not p.exists():
            raise InputError(f"roadmap.file: {p}: no such file")
        if p.suffix.lower() == ".map":
            rm, gm = load_map(p)
            return rm, gm, {}
        rm, index = load_graph(p)
        check_connected(rm, str(p))
        return rm, None, index
    check_connected(rm, f"roadmap.generator {rc.generator}")
    return rm, None, {}


def _scen_agents(path: Path, gm: GridMap | None, count: int) -> list[tuple[int, int]]:
    if gm is None:
        raise InputError(f"robots.scen: {path}: a .scen needs a movingai .map roadmap")
    try:
        lines = path.read_text().splitlines()
    except OSError as err:
        raise InputError(f"robots.scen: {path}: cannot read: {err.strerror}") from err
    out: list[tuple[int, int]] = []
    for k, line in enumerate(lines):
        parts = line.split()
        if not parts or parts[0].lower() == "version":
            continue
        if len(parts) < 9:
            raise InputError(f"robots.scen: {path}: line {k + 1}: expected 9 fields")
        try:
            sx, sy, gx, gy = (int(parts[i]) for i in (4, 5, 6, 7))
        except ValueError as err:
            raise InputError(f"robots.scen: {path}: line {k + 1}: bad coordinates") from err
        for what, (x, y) in (("start", (sx, sy)), ("goal", (gx, gy))):
            if not (0 <= y < gm.height and 0 <= x < gm.width) or not gm.free[y][x]:
                raise InputError(
                    f"robots.scen: {path}: line {k + 1}: {what} ({x}, {y}) is on an obstacle"
                )
            if (x, y) not in gm.vertex_of:
                raise InputError(
                    f"robots.scen: {path}: line {k + 1}: {what} ({x}, {y}) is outside the map's largest region"
                )
        out.append((gm.vertex_of[(sx, sy)], gm.vertex_of[(gx, gy)]))
        if len(out) == count:
            break
    if len(out) < count:
        raise InputError(f"robots.scen: {path}: has {len(out)} agents, robots.count is {count}")
    return out


def _json_agents(
    path: Path, index: dict[object, int], rm: Roadmap, count: int
) -> list[tuple[int, int]]:
    try:
        data = json.loads(path.read_text())
        agents = data["agents"]
        pairs = [(a["start"], a["goal"]) for a in agents]
    except OSError as err:
        raise InputError(f"robots.agents: {path}: cannot read: {err.strerror}") from err
    except (ValueError, KeyError, TypeError) as err:
        raise InputError(
            f'robots.agents: {path}: expected {{"agents": [{{"start", "goal"}}]}}'
        ) from err
    out = []
    for k, (s, g) in enumerate(pairs[:count]):
        try:
            sv = index[s] if index else int(s)
            gv = index[g] if index else int(g)
        except (KeyError, ValueError) as err:
            raise InputError(f"robots.agents: {path}: agent {k}: unknown vertex") from err
        if not (0 <= sv < rm.n and 0 <= gv < rm.n):
            raise InputError(f"robots.agents: {path}: agent {k}: vertex outside the roadmap")
        out.append((sv, gv))
    if len(out) < count:
        raise InputError(f"robots.agents: {path}: has {len(out)} agents, robots.count is {count}")
    return out


def generate(rm: Roadmap, scenario: str, count: int, seed: int) -> list[tuple[int, int]]:
    rng = np.random.default_rng([seed, 201])
    if scenario == "random":
        if count > rm.n:
            raise InputError(f"robots.count: {count} robots do not fit on {rm.n} vertices")
        starts = rng.permutation(rm.n)[:count]
        goals = rng.permutation(rm.n)[:count]
        return [(int(s), int(g)) for s, g in zip(starts, goals, strict=True)]
    sd = sides(rm)
    if scenario == "boundary":
        names = [k for k, v in sd.items() if v]
        out = []
        for _ in range(count):
            a = names[int(rng.integers(len(names)))]
            others = [k for k in names if k != a and set(sd[k]) - set(sd[a])]
            b = others[int(rng.integers(len(others)))]
            s = sd[a][int(rng.integers(len(sd[a])))]
            goals_b = [v for v in sd[b] if v != s]
            g = goals_b[int(rng.integers(len(goals_b)))]
            out.append((int(s), int(g)))
        return out

    # west-east: 6 entries each side, spread by latitude
    def spread(vs: list[int]) -> list[int]:
        vs = sorted(vs, key=lambda v: (rm.xy[v, 1], rm.xy[v, 0]))
        if len(vs) <= 6:
            return vs
        idx = np.linspace(0, len(vs) - 1, 6).round().astype(int)
        return [vs[i] for i in idx]

    west, east = spread(sd["west"]), spread(sd["east"])
    out = []
    for _ in range(count):
        if rng.integers(2) == 0:
            out.append((west[int(rng.integers(len(west)))], east[int(rng.integers(len(east)))]))
        else:
            out.append((east[int(rng.integers(len(east)))], west[int(rng.integers(len(west)))]))
    return [(int(s), int(g)) for s, g in out]


def build_problem(cfg: Config, base: Path | None = None) -> Problem:
    rm, gm, index = build_roadmap(cfg, base)
    rc = cfg.robots
    if rc.scen is not None:
        agents = _scen_agents(resolve(rc.scen, base), gm, rc.count)
        generated = False
    elif rc.agents is not None:
        agents = _json_agents(resolve(rc.agents, base), index, rm, rc.count)
        generated = False
    else:
        agents = generate(rm, rc.scenario, rc.count, cfg.seed)
        generated = rc.scenario in ("boundary", "west-east")
    queue = rc.entry == "queue" or (rc.entry == "auto" and generated)
    for k, (s, g) in enumerate(agents):
        if rm.dist_to(g)[s] >= UNREACHABLE:
            raise InputError(f"robots: robot {k}: goal {g} is unreachable from its start {s}")
        if s == g and queue:
            raise InputError(f"robots: robot {k}: start and goal are both vertex {s}")
    if not queue:
        seen: dict[int, int] = {}
        for k, (s, _g) in enumerate(agents):
            if s in seen:
                raise InputError(f"robots: robots {seen[s]} and {k} share the start vertex {s}")
            seen[s] = k
    return Problem(
        roadmap=rm,
        starts=tuple(s for s, _ in agents),
        goals=tuple(g for _, g in agents),
        queue=queue,
        on_arrival=rc.on_arrival,
        grid=gm,
    )
