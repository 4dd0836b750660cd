"""Run metrics from the monitor's frames (navigate.md "Metrics", interfaces.md
``summary.json``; definitions as in ``shared/data/ANCHORS.md``).

A robot's *steps* are the cycles from the frame where it first appears on the roadmap to the
frame where it reaches its goal for the last time; ``path_ratio`` is their mean over arrived
robots of steps / shortest-path length; ``soc_over_lb`` = sum of steps / sum of shortest-path
lengths; ``moves_over_lb`` counts only the cycles in which the robot moved; ``makespan`` is the
last arrival cycle. A *deadlock* cycle is one in which no robot on the roadmap moves although
one of them is not on its goal; an *episode* is a maximal run of such cycles.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from typing import Any

import numpy as np

from netguide.launch.stats import spread
from netguide.nodes.roadmap import Roadmap


def percentiles(values: Sequence[float]) -> dict[str, float]:
    """p50 / p95 / max of ``values`` (0 for none)."""
    return spread(values)


def robot_figures(
    frames: Sequence[Mapping[int, int | None]],
    starts: Sequence[int],
    goals: Sequence[int],
    roadmap: Roadmap,
    *,
    prevs: Sequence[int | None] | None = None,
) -> list[dict[str, Any]]:
    """Per robot: first frame on the roadmap, last arrival, steps, moves, stops, backtracks."""
    out = []
    for r, (s, g) in enumerate(zip(starts, goals, strict=True)):
        first = None
        arrive = None
        moves = stops = backtracks = 0
        last_from: int | None = None
        prev_v: int | None = None
        for t, f in enumerate(frames):
            v = f.get(r)
            if v is not None and first is None:
                first = t
            if v is not None and v == g:
                arrive = t
            if prev_v is not None and v is not None:
                if v != prev_v:
                    moves += 1
                    if last_from is not None and v == last_from:
                        backtracks += 1
                    last_from = prev_v
                elif v != g:
                    stops += 1
            prev_v = v
        # a robot that is on its goal and stays there counts its arrival at the first frame of
        # the final stay
        if arrive is not None:
            t = arrive
            while t > 0 and frames[t - 1].get(r) == g:
                t -= 1
            arrive = t
        lb = int(roadmap.dist_to(g)[s])
        steps = (arrive - first) if (arrive is not None and first is not None) else None
        out.append(
            {
                "robot": r,
                "start": s,
                "goal": g,
                "entered": first,
                "arrived": arrive,
                "steps": steps,
                "lb": lb,
                "moves": moves,
                "stops": stops,
                "backtracks": backtracks,
            }
        )
    return out


def deadlock_cycles(frames: Sequence[Mapping[int, int | None]], goals: Sequence[int]) -> list[bool]:
    """``out[t]`` for the move from frame ``t`` to ``t + 1``."""
    out = []
    for t in range(len(frames) - 1):
        a, b = frames[t], frames[t + 1]
        on = [r for r, v in a.items() if v is not None]
        waiting = [r for r in on if a[r] != goals[r]]
        moved = any(b.get(r) is not None and b.get(r) != a[r] for r in on)
        out.append(bool(waiting) and not moved)
    return out


def episodes(flags: Sequence[bool]) -> int:
    n = 0
    prev = False
    for f in flags:
        if f and not prev:
            n += 1
        prev = f
    return n


def summarize(
    *,
    mission: str,
    frames: Sequence[Mapping[int, int | None]],
    starts: Sequence[int],
    goals: Sequence[int],
    roadmap: Roadmap,
    sensors: int,
    records: Sequence[Any],
    collisions: int,
    stuck: bool,
    wall_s: float,
    processes: int,
    extra: Mapping[str, Any] | None = None,
) -> tuple[dict[str, Any], list[dict[str, Any]]]:
    figs = robot_figures(frames, starts, goals, roadmap)
    arrived = [f for f in figs if f["steps"] is not None]
    ratios = [f["steps"] / f["lb"] for f in arrived if f["lb"] > 0]
    soc = sum(f["steps"] for f in arrived)
    lb = sum(f["lb"] for f in arrived)
    moves = sum(f["moves"] for f in arrived)
    flags = deadlock_cycles(frames, goals)
    phases: dict[str, list[float]] = {}
    msgs: dict[str, int] = {}
    byts: dict[str, int] = {}
    for rec in records:
        for k, v in rec.phase_ms.items():
            phases.setdefault(k, []).append(v)
        for k, v in rec.messages.items():
            msgs[k] = msgs.get(k, 0) + v
        for k, v in rec.bytes.items():
            byts[k] = byts.get(k, 0) + v
    iters = [rec.iterations for rec in records]
    summary: dict[str, Any] = {
        "mission": mission,
        "robots": len(starts),
        "sensors": sensors,
        "cycles": len(frames) - 1,
        "makespan": max((f["arrived"] for f in arrived), default=0),
        "sum_of_costs": soc,
        "soc_over_lb": (soc / lb) if lb else None,
        "moves_over_lb": (moves / lb) if lb else None,
        "path_ratio": float(np.mean(ratios)) if ratios else None,
        "path_ratio_std": float(np.std(ratios)) if ratios else None,
        "arrived": len(arrived),
        "stuck": stuck,
        "stops": sum(f["stops"] for f in figs),
        "backtracks": sum(f["backtracks"] for f in figs),
        "enforcements": sum(rec.enforcements for rec in records),
        "accelerations": sum(getattr(rec, "accelerations", 0) for rec in records),
        "deadlocks": episodes(flags),
        "deadlock_cycles": int(sum(flags)),
        "collisions": collisions,
        "planning_ms": percentiles([rec.planning_ms for rec in records]),
        "phase_ms": {
            k: {kk: vv for kk, vv in percentiles(v).items() if kk != "max"}
            for k, v in phases.items()
        },
        "maxplus_iterations": {
            "mean": float(np.mean(iters)) if iters else 0.0,
            "max": int(max(iters)) if iters else 0,
        },
        "converged_fraction": (
            float(np.mean([1.0 if rec.converged else 0.0 for rec in records])) if records else 1.0
        ),
        "messages": msgs,
        "bytes": byts,
        "deadline_misses": sum(getattr(rec, "deadline_misses", 0) for rec in records),
        "wall_s": wall_s,
        "processes": processes,
    }
    if extra:
        summary.update(extra)
    return summary, figs
