"""Random fault schedules on small deployments, and the property bench that runs them
(navigate.md "Fail-safe under loss", "Fault simulation"; bench.md "netguide bench faults").

One generator, two sources of choices: :func:`schedule` asks a :class:`Chooser` for every
decision, so the property test (tests/properties/test_failsafe.py) drives it with hypothesis
(which shrinks a failing schedule) and :func:`bench_schedules` with a seeded
:class:`RandomChooser` (schedule ``i`` of a bench replays from ``(seed, i)`` alone). Each
schedule is a config: a small grid, a few nodes and robots, and one to three link faults
(drop, delay, duplicate, reorder, partition on random links, phases, probabilities and
windows). A run goes through the independent ``validate_plan()``.
"""

from __future__ import annotations

import json
import multiprocessing as mp
import os
import random
import time
from collections.abc import Sequence
from pathlib import Path
from typing import Any, Protocol, TypeVar

from netguide.launch.bench.pool import init_worker
from netguide.launch.progress import reporter
from netguide.nodes.protocol import PHASES as CYCLE_PHASES

#: every phase a link fault may name: the ping and the planning cycle's phases
PHASES = ["ping", *CYCLE_PHASES]
LINKS = ["*", "node/*->node/*", "robot/*->*", "node/*->robot/*", "node/*->*"]
KINDS = ["drop", "drop", "delay", "duplicate", "reorder", "partition"]
#: cycles a schedule runs at most
CYCLES = 25

T = TypeVar("T")


class Chooser(Protocol):
    """Where the generator's decisions come from."""

    def integer(self, lo: int, hi: int) -> int: ...  # lo..hi inclusive

    def real(self, lo: float, hi: float) -> float: ...

    def choice(self, options: Sequence[T]) -> T: ...

    def flag(self) -> bool: ...

    def permutation(self, items: Sequence[T]) -> list[T]: ...


class RandomChooser:
    """A :class:`Chooser` from a seeded ``random.Random``."""

    def __init__(self, seed: int) -> None:
        self.rng = random.Random(seed)

    def integer(self, lo: int, hi: int) -> int:
        return self.rng.randint(lo, hi)

    def real(self, lo: float, hi: float) -> float:
        return self.rng.uniform(lo, hi)

    def choice(self, options: Sequence[T]) -> T:
        return options[self.rng.randrange(len(options))]

    def flag(self) -> bool:
        return self.rng.random() < 0.5

    def permutation(self, items: Sequence[T]) -> list[T]:
        out = list(items)
        self.rng.shuffle(out)
        return out


def link_fault(c: Chooser, nodes: int, cycles: int) -> dict[str, Any]:
    """One random link fault on a deployment of ``nodes`` nodes, as a config item."""
    kind = c.choice(KINDS)
    window = sorted([c.integer(0, cycles), c.integer(0, cycles)]) if c.flag() else None
    if kind == "partition":
        split = c.integer(1, nodes - 1)
        names = [f"node/{n}" for n in c.permutation(range(nodes))]
        f: dict[str, Any] = {"kind": kind, "groups": [names[:split], names[split:]]}
    else:
        a, b = c.integer(0, nodes - 1), c.integer(0, nodes - 1)
        links = c.choice([*LINKS, f"node/{a}->node/{b}", f"node/{a}->*"])
        f = {"kind": kind, "links": links, "probability": c.real(0.05, 0.6)}
        if c.flag():
            f["phases"] = sorted({c.choice(PHASES) for _ in range(c.integer(1, 3))})
        if kind == "delay":
            f["ms"] = c.choice([100.0, 300.0, 900.0])
    if window is not None:
        f["cycles"] = window
    return f


def robot_fault(c: Chooser, robots: int, cycles: int, kills: bool) -> dict[str, Any]:
    """A robot killed at a cycle (with ``kills``), or actuation faults (moves skipped or
    carried out late) on some robots, as a config item."""
    if kills and c.flag():
        return {
            "kind": "kill",
            "target": f"robot/{c.integer(0, robots - 1)}",
            "cycle": c.integer(0, cycles),
        }
    f: dict[str, Any] = {
        "kind": "actuation",
        "mode": c.choice(["skip", "late"]),
        "probability": c.real(0.05, 0.6),
    }
    if c.flag():
        f["robots"] = sorted({c.integer(0, robots - 1) for _ in range(c.integer(1, 3))})
    if c.flag():
        f["cycles"] = sorted([c.integer(0, cycles), c.integer(0, cycles)])
    return f


def outage(c: Chooser, nodes: int, cycles: int) -> list[dict[str, Any]]:
    """One outage of a node, as config items: killed, killed and restarted, or paused for a
    window."""
    target = f"node/{c.integer(0, nodes - 1)}"
    at = c.integer(0, cycles // 2)
    kind = c.choice(["kill", "restart", "pause"])
    if kind == "pause":
        return [{"kind": "pause", "target": target, "cycles": [at, at + c.integer(0, 8)]}]
    out: list[dict[str, Any]] = [{"kind": "kill", "target": target, "cycle": at}]
    if kind == "restart":
        out.append({"kind": "restart", "target": target, "cycle": at + c.integer(1, 8)})
    return out


def flaps(c: Chooser, nodes: int, robots: int, cycles: int) -> list[dict[str, Any]]:
    """A liveliness flap, as config items: a running node's token missed by some observers
    (every process, the nodes, the robots or a few nodes) for a window, or a split: the nodes
    fall in two groups (as over two hosts whose routers lose their link), each missing the
    other's tokens, with some robots on either side, and half the time a real partition: the
    two groups' messages cut too, for the same window (the death certificates are what keeps
    that safe: navigate.md "Death certificates")."""
    at = c.integer(0, cycles)
    window = [at, at + c.integer(0, 6)]
    if c.flag():
        target = c.integer(0, nodes - 1)
        others = [n for n in range(nodes) if n != target]
        few = sorted({f"node/{c.choice(others)}" for _ in range(c.integer(1, 2))})
        observers: Any = c.choice(["*", ["node/*"], ["robot/*"], few])
        return [
            {"kind": "flap", "target": f"node/{target}", "observers": observers, "cycles": window}
        ]
    order = c.permutation(range(nodes))
    split = c.integer(1, nodes - 1)
    groups = [sorted(order[:split]), sorted(order[split:])]
    side = [c.integer(0, 2) for _ in range(robots)]  # 2: a robot that sees both
    out: list[dict[str, Any]] = []
    for g, far in ((0, 1), (1, 0)):
        observers = [f"node/{n}" for n in groups[far]]
        observers += [f"robot/{r}" for r in range(robots) if side[r] == far]
        for n in groups[g]:
            out.append(
                {"kind": "flap", "target": f"node/{n}", "observers": observers, "cycles": window}
            )
    if c.flag():
        cut = [[f"node/{n}" for n in g] for g in groups]
        out.append({"kind": "partition", "groups": cut, "cycles": window})
    return out


def schedule(
    c: Chooser,
    *,
    link: bool = True,
    robot: bool = True,
    kills: bool = True,
    outages: int = 0,
    flapping: int = 0,
) -> dict[str, Any]:
    """One small deployment with a random fault schedule, as config data: 1-3 faults, each a
    link fault (with ``link``) or a robot fault (with ``robot``; ``kills``: robots killed
    among them), up to ``outages`` node outages (kill, kill and restart, pause) and up to
    ``flapping`` liveliness flaps."""
    side = c.integer(6, 8)
    # a 6x6 grid split 7 ways leaves a node without vertices
    nodes = c.choice([n for n in range(4, 10) if (side, n) != (6, 7)])
    robots = c.integer(6, 12)
    kinds = [k for k, on in (("link", link), ("robot", robot)) if on]
    flapped = c.integer(0, flapping) if flapping else 0
    faults = []
    for _ in range(c.integer(1, 3)):
        if c.choice(kinds) == "link":
            faults.append(link_fault(c, nodes, CYCLES))
        else:
            faults.append(robot_fault(c, robots, CYCLES, kills))
    for _ in range(c.integer(0, outages)):
        faults += outage(c, nodes, CYCLES)
    for _ in range(flapped):
        faults += flaps(c, nodes, robots, CYCLES)
    return {
        "seed": c.integer(1, 10_000),
        "roadmap": {"generator": "grid", "width": side, "height": side, "obstacles": 0.0},
        "sensors": {"count": nodes},
        "robots": {"count": robots, "scenario": "random", "on_arrival": c.choice(["stay", "exit"])},
        "planner": {"max_iterations": 8},
        "runtime": {"phase_timeout_ms": 300.0},
        "limits": {"max_cycles": CYCLES, "stall_cycles": 15},
        "faults": faults,
    }


def run_schedule(data: dict[str, Any], *, failsafe: bool) -> dict[str, Any]:
    """Run one schedule on the in-process engine: collisions and illegal moves by the
    independent validator, robots arrived, and whether the stuck report names exactly the
    robots that did not arrive."""
    from netguide.launch.config.model import load_config
    from netguide.launch.navigation.simulate import (
        build_network,
        monitor_collisions,
        simulate_navigation,
    )
    from netguide.launch.scenarios import build_problem

    cfg = load_config(None, defaults=data)
    problem = build_problem(cfg, None)
    res = simulate_navigation(
        cfg, problem, build_network(cfg, problem), count_bytes=False, failsafe=failsafe
    )
    _, check = monitor_collisions(problem, res.frames)
    last = res.frames[-1]
    gone_ok = problem.on_arrival == "exit"
    home = {r for r, v in last.items() if v == problem.goals[r] or (gone_ok and v is None)}
    lost = set(res.lost_robots)
    short = set(range(len(problem.starts))) - home - lost
    return {
        "robots": len(problem.starts),
        "arrived": len(home),
        "lost": len(lost),
        "stuck": bool(res.stuck),
        "collisions": check.collisions,
        "illegal": len(check.illegal_moves) + len(check.illegal_appearances),
        "reported": set(res.stuck_robots) == (short if res.stuck else set())
        and (bool(res.stuck) or not short),
        "problem": "" if check.ok else check.describe(),
    }


def _one(args: tuple[int, int, bool]) -> dict[str, Any]:
    seed, i, failsafe = args
    data = schedule(RandomChooser(seed * 1_000_003 + i), outages=1, flapping=1)
    return {"index": i, **run_schedule(data, failsafe=failsafe)}


def bench_schedules(
    n: int,
    *,
    seed: int = 1,
    failsafe: bool = True,
    jobs: int = 1,
    log: Path | None = None,
    progress: bool = False,
) -> dict[str, Any]:
    """Run ``n`` random schedules: wall time, collisions, illegal moves, the fraction of robots
    arrived, of runs stuck, and runs whose stuck report did not name the robots short (each
    run's row appended to ``log`` as it finishes)."""
    t0 = time.monotonic()
    rows: list[dict[str, Any]] = []
    todo = [(seed, i, failsafe) for i in range(n)]
    fh = log.open("w") if log is not None else None
    with mp.get_context("spawn").Pool(
        jobs, initializer=init_worker, initargs=(os.getpid(),)
    ) as pool:
        for k, row in enumerate(pool.imap_unordered(_one, todo, chunksize=4), 1):
            rows.append(row)
            if fh is not None:
                fh.write(json.dumps({**row, "wall_s": round(time.monotonic() - t0, 1)}) + "\n")
                fh.flush()
            if progress:
                reporter().step(f"bench: {k}/{n} schedules", force=k == n)
    if fh is not None:
        fh.close()
    reporter().done()
    robots = sum(r["robots"] for r in rows) or 1
    colliding = sorted(r["index"] for r in rows if r["collisions"] or r["illegal"])
    return {
        "schedules": n,
        "seed": seed,
        "rule": "on" if failsafe else "off",
        "wall_s": round(time.monotonic() - t0, 1),
        "collisions": sum(r["collisions"] for r in rows),
        "illegal_moves": sum(r["illegal"] for r in rows),
        "schedules_colliding": len(colliding),
        "first_colliding": colliding[:10],
        "arrived_fraction": round(sum(r["arrived"] for r in rows) / robots, 4),
        "stuck_fraction": round(sum(1 for r in rows if r["stuck"]) / max(n, 1), 4),
        "misreported": sum(1 for r in rows if not r["reported"]),
    }
