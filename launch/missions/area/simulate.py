"""``mission: area-patrol`` under ``netguide simulate`` and ``netguide stp simulate``
(interfaces.md "Run directory"; docs/area-patrol.md, "Simulation" and "Run directory").

The typed ``area_patrol`` section (:class:`~netguide.launch.config.area.AreaPatrolConfig`)
with the top-level seed and robots resolved, the one-process patrol
(:func:`~netguide.patrol.area.simulate.simulate_patrol`) and the run directory: the files of a
navigation run where they apply plus ``visits.csv``.
"""

from __future__ import annotations

import bisect
import csv
import json
import math
import time
from pathlib import Path
from typing import Any, TypeVar

import numpy as np
import yaml
from pydantic import BaseModel, ValidationError

from netguide.launch.config.area import AreaPatrolConfig, AreaRobots, StpSimulateHead
from netguide.launch.config.model import Config, check_top_level, dump_config, top_level_robots
from netguide.launch.errors import InputError
from netguide.launch.missions.area.plan import Plan, prepare
from netguide.launch.missions.area.summary import summary_of
from netguide.launch.output.rundir import RunDir
from netguide.launch.progress import reporter
from netguide.patrol.area.errors import STPError
from netguide.patrol.area.finegraph import FineGraph
from netguide.patrol.area.grid import Cell
from netguide.patrol.area.simulate import SimulationResult, simulate_patrol

SECTION = "area_patrol"
#: the trace is sampled at most this many times (the step grows for long runs)
MAX_FRAMES = 20_000
#: an arrival this close after a sample time counts as done at that sample
_EPS = 1e-9

M = TypeVar("M", bound=BaseModel)


# ---------------------------------------------------------------- config (shared with fence)


def validate_section(model: type[M], raw: dict[str, Any], section: str) -> M:
    """``raw`` checked by ``model``; the first problem as one line naming ``section.<field>``."""
    for key in ("mission", "seed"):
        if key in raw:
            raise InputError(
                f"field '{section}.{key}': not allowed here; set the top-level {key!r}"
            )
    try:
        return model.model_validate(raw)
    except ValidationError as err:
        first = err.errors()[0]
        loc = ".".join(str(x) for x in first["loc"])
        where = f"{section}.{loc}" if loc else section
        msg = "unknown key" if first["type"] == "extra_forbidden" else first["msg"]
        raise InputError(f"field '{where}': {msg}") from None


def _absolute(path: str | None, base: Path) -> str | None:
    if path is None or Path(path).is_absolute():
        return path
    return str((base / path).resolve())


def area_config(cfg: Config, base: Path) -> AreaPatrolConfig:
    """The ``area_patrol`` section with the top-level ``robots.count`` applied and its paths
    absolute (relative ones are relative to ``base``, the config's folder)."""
    check_top_level(cfg, SECTION)
    section = cfg.area_patrol
    if section is None:
        raise InputError(f"field '{SECTION}': missing")
    top = top_level_robots(cfg)
    if "robots" not in section.model_fields_set and top is not None:
        section = section.model_copy(update={"robots": AreaRobots(count=top)})
    elif top is not None:
        robots = section.robots
        given = len(robots.positions) if robots.positions is not None else robots.count
        if given != top:
            raise InputError(
                f"field 'robots.count': {top} disagrees with '{SECTION}.robots' ({given}); "
                "give one of them"
            )
    return section.model_copy(
        update={"map": _absolute(section.map, base), "costs": _absolute(section.costs, base)}
    )


def resolved_config(cfg: Config, section: AreaPatrolConfig, robots: int) -> Config:
    """``cfg`` with the section's defaults filled in, as written to ``config.yaml``."""
    return cfg.model_copy(
        update={
            "area_patrol": section,
            "robots": cfg.robots.model_copy(update={"count": robots}),
        }
    )


def run_simulation(
    section: AreaPatrolConfig, seed: int, base: Path, source: str
) -> tuple[SimulationResult, Plan, float]:
    """Set up and simulate the patrol of ``section``; the result, the plan and the wall time."""
    start = time.perf_counter()
    setup = prepare(section, seed, base, source)
    plan = setup.plan
    try:
        result = simulate_patrol(
            plan.grid,
            plan.costs,
            plan.cycle,
            setup.positions,
            events=setup.events,
            losses=setup.losses,
            bw=section.bw,
            laps=section.laps,
        )
    except STPError as err:
        raise InputError(f"{source}: {err}") from err
    return result, plan, time.perf_counter() - start


# ---------------------------------------------------------------- run directory pieces


def roadmap_of(plan: Plan) -> tuple[dict[str, Any], dict[Cell, int]]:
    """The free fine cells in node-link form (ids as in ``FineGraph``) and the cell -> id map."""
    graph = FineGraph(plan.grid, plan.costs)
    patrolled = plan.cycle.index
    arcs = [
        (graph.index[c], graph.index[v], plan.costs.cost(c, v))
        for c in graph.cells
        for _, v in plan.grid.neighbours(c)
    ]
    cost = {(u, v): w for u, v, w in arcs}
    directed = any(cost[(v, u)] != w for u, v, w in arcs)
    height = plan.grid.height
    nodes = [
        {
            "id": i,
            "x": float(c[0]),
            "y": float(height - 1 - c[1]),  # y up: row 0 (the map's first line) on top
            "cell": [c[0], c[1]],
            "patrolled": c in patrolled,
        }
        for i, c in enumerate(graph.cells)
    ]
    edges = [{"source": u, "target": v, "cost": w} for u, v, w in arcs if directed or u < v]
    data = {
        "directed": directed,
        "multigraph": False,
        "graph": {"name": "area-patrol fine grid", "width": plan.grid.width, "height": height},
        "nodes": nodes,
        "edges": edges,
    }
    return data, dict(graph.index)


def trace_step(result: SimulationResult) -> float:
    """1 time unit, or less when some move is quicker (so a frame never skips a cell); more
    when the run would need over ``MAX_FRAMES`` frames."""
    gaps = [
        b[0] - a[0]
        for path in result.paths
        for a, b in zip(path, path[1:], strict=False)
        if b[0] - a[0] > _EPS
    ]
    step = min([1.0, *gaps])
    return max(step, result.end / (MAX_FRAMES - 1))


def frames_of(
    result: SimulationResult, ids: dict[Cell, int], step: float
) -> tuple[list[float], list[dict[int, int | None]]]:
    """Sample times and, at each, every robot's vertex (``None`` once it has left)."""
    n = int(math.floor(result.end / step + _EPS)) + 1
    times = [i * step for i in range(n)]
    frames: list[dict[int, int | None]] = [{} for _ in times]
    for r, path in enumerate(result.paths):
        arrivals = [a[0] for a in path]
        for f, t in enumerate(times):
            k = bisect.bisect_right(arrivals, t + _EPS) - 1
            gone = t > result.ends[r] + _EPS and result.ends[r] < result.end - _EPS
            frames[f][r] = None if gone or k < 0 else ids[path[k][1]]
    return times, frames


def metrics_rows(
    result: SimulationResult, times: list[float], frames: list[dict[int, int | None]]
) -> list[dict[str, Any]]:
    """Per frame: robots present and moved, instantaneous idleness of the patrolled cells
    (time since the cell's last visit, counted from 0 for a cell not visited yet)."""
    by_cell: dict[Cell, list[float]] = {c: [] for c in result.cycle.cells}
    for v in result.visits:
        if v.cell in by_cell:
            by_cell[v.cell].append(v.time)
    t = np.asarray(times)
    idle = np.empty((len(by_cell), len(t)))
    for j, visits in enumerate(by_cell.values()):
        ts = np.asarray(sorted(visits))
        k = np.searchsorted(ts, t + _EPS, side="right") - 1
        last = np.where(k >= 0, ts[np.maximum(k, 0)] if len(ts) else 0.0, 0.0)
        idle[j] = t - last
    rows = []
    for f, when in enumerate(times):
        prev = frames[f - 1] if f else frames[f]
        here = frames[f]
        rows.append(
            {
                "cycle": f,
                "time": round(when, 6),
                "on_roadmap": sum(1 for v in here.values() if v is not None),
                "moved": sum(
                    1 for r, v in here.items() if v is not None and prev.get(r) not in (None, v)
                ),
                "average_idleness": round(float(idle[:, f].mean()), 6),
                "worst_idleness": round(float(idle[:, f].max()), 6),
            }
        )
    return rows


# ---------------------------------------------------------------- the mission


def simulate_mission(cfg: Config, base: Path | None, out: Path) -> dict[str, Any]:
    """Run the area patrol of ``cfg`` in one process and write the run directory ``out``."""
    start = time.perf_counter()
    rep = reporter()
    section = area_config(cfg, base or Path.cwd())
    rep.step(f"area patrol: planning and simulating (seed {cfg.seed})", force=True)
    result, plan, wall = run_simulation(section, cfg.seed, base or Path.cwd(), SECTION)
    rep.step(
        f"area patrol: {len(result.paths)} robots, {len(result.visits)} visits up to "
        f"t = {result.end:.0f}, simulated in {wall:.1f} s; writing {out}",
        force=True,
    )
    summary = summary_of(result, plan, wall)
    return write_area_run(out, cfg, section, result=result, plan=plan, summary=summary, start=start)


def write_area_run(
    out: Path,
    cfg: Config,
    section: AreaPatrolConfig,
    *,
    result: SimulationResult,
    plan: Plan,
    summary: dict[str, Any],
    start: float,
) -> dict[str, Any]:
    """Write the run directory of an area patrol (see the module docstring); the summary."""
    rd = RunDir(out)
    rd.write_text("config.yaml", dump_config(resolved_config(cfg, section, len(result.paths))))
    roadmap, ids = roadmap_of(plan)
    rd.write_json("roadmap.json", roadmap)
    cycle = plan.cycle
    rd.write_json(
        "patrol_cycle.json",
        {"vertices": [ids[c] for c in cycle.cells], "length": float(sum(cycle.costs))},
    )
    step = trace_step(result)
    times, frames = frames_of(result, ids, step)
    starts = [ids[path[0][1]] for path in result.paths]
    goals = [ids[result.init.start_of(r).cell] for r in range(len(result.paths))]
    rd.write_trace(starts, goals, None, frames)
    rd.write_csv("metrics.csv", metrics_rows(result, times, frames))
    rd.write_csv(
        "visits.csv",
        [
            {
                "time": round(v.time, 6),
                "robot": v.robot,
                "cell_or_point": f"{v.cell[0]},{v.cell[1]}",
            }
            for v in result.visits
        ],
    )
    summary.update(
        trace_step=step,
        frames=len(frames),
        wall_s=time.perf_counter() - start,
    )
    rd.write_json("summary.json", summary)
    from netguide.launch.output.report import write_report

    reporter().step(f"area patrol: {len(frames)} frames written; drawing report.html", force=True)
    write_report(out)
    return summary


def write_stp_run(
    out: Path,
    head: StpSimulateHead,
    section: AreaPatrolConfig,
    *,
    result: SimulationResult,
    summary: dict[str, Any],
) -> None:
    """The run directory of ``netguide stp simulate``: ``config.yaml``, ``visits.csv`` and
    ``summary.json``."""
    out.mkdir(parents=True, exist_ok=True)
    resolved = {**head.model_dump(mode="json"), **section.model_dump(mode="json")}
    (out / "config.yaml").write_text(yaml.safe_dump(resolved, sort_keys=False))
    with (out / "visits.csv").open("w", newline="") as fh:
        w = csv.writer(fh)
        w.writerow(["time", "robot", "cell_or_point"])
        for v in result.visits:
            w.writerow([f"{v.time:.6g}", v.robot, f"{v.cell[0]},{v.cell[1]}"])
    (out / "summary.json").write_text(json.dumps(summary, indent=2) + "\n")
