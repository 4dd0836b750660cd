"""Run a centralised baseline (``planner.kind: prioritized`` or ``coupled``) as a navigation run.

The baselines of navigate.md "Baselines the project ships" plan every path once, before the
first cycle, from global knowledge: :func:`~netguide.nodes.baselines.prioritized.plan_prioritized`
(Silver 2005, robots in id order) and :func:`~netguide.nodes.baselines.coupled.plan_coupled` (coupled A*
with Standley's operator decomposition). They need every robot on its start at cycle 0
(``robots.entry: present``); entry queues are the network-guided planner's protocol only.

The plan becomes the same frames a simulated run records (``frames[t][robot]`` = vertex, or
``None`` off the roadmap): with ``on_arrival: stay`` a robot stays on its goal to the last frame;
with ``exit`` it is shown on its goal for one frame and is ``None`` afterwards. The planning
happens once, so the first :class:`~netguide.launch.navigation.engine.CycleRecord` carries the whole
planning time and the others none. When the planner fails (a robot without a path, the time or
node limit), the result has only the initial frame, no records, ``stuck=True``, and ``extra``
says why (``baseline_failed``, ``stuck_reason``).
"""

from __future__ import annotations

import time
from collections.abc import Sequence
from typing import Any

from netguide.launch.config.model import Config
from netguide.launch.errors import InputError
from netguide.launch.navigation.engine import CycleRecord
from netguide.launch.navigation.simulate import NavResult, max_cycles
from netguide.launch.scenarios import Problem
from netguide.nodes.baselines.coupled import plan_coupled
from netguide.nodes.baselines.prioritized import (
    OnArrival,
    Order,
    Path,
    PlanFailure,
    plan_prioritized,
)

#: the priority order of the prioritised baseline in runs (see netguide.nodes.baselines.prioritized)
PRIORITY_ORDER: Order = "id"


def paths_to_frames(paths: Sequence[Path], on_arrival: OnArrival) -> list[dict[int, int | None]]:
    """The frames of a plan (see the module docstring); ``paths[r][t]`` = vertex at cycle ``t``."""
    if not paths:
        return [{}]
    longest = max(len(p) for p in paths)
    count = longest if on_arrival == "stay" else longest + 1
    frames: list[dict[int, int | None]] = []
    for t in range(count):
        frame: dict[int, int | None] = {}
        for r, p in enumerate(paths):
            if on_arrival == "stay":
                frame[r] = p[min(t, len(p) - 1)]
            else:
                frame[r] = p[t] if t < len(p) else None
        frames.append(frame)
    return frames


def _on_arrival(problem: Problem) -> OnArrival:
    if problem.on_arrival == "stay":
        return "stay"
    if problem.on_arrival == "exit":
        return "exit"
    raise InputError(f"robots.on_arrival: {problem.on_arrival!r} is neither 'stay' nor 'exit'")


def run_baseline(cfg: Config, problem: Problem) -> tuple[NavResult, dict[str, Any]]:
    """Plan ``problem`` with the baseline ``cfg.planner.kind``; the run's frames and records,
    and the summary fields the baseline adds (``baseline``, and on failure ``baseline_failed``
    and ``stuck_reason``)."""
    kind = cfg.planner.kind
    if kind not in ("prioritized", "coupled"):
        raise InputError(f"planner.kind {kind} is not a baseline (prioritized, coupled)")
    if problem.queue:
        raise InputError(
            f"planner.kind {kind} needs every robot present at cycle 0 (robots.entry: present)"
        )
    on_arrival = _on_arrival(problem)
    limit = cfg.planner.time_limit_s
    t0 = time.perf_counter()
    try:
        if kind == "prioritized":
            plan = plan_prioritized(
                problem.roadmap,
                problem.starts,
                problem.goals,
                on_arrival,
                time_limit_s=limit,
                order=PRIORITY_ORDER,
            )
        else:
            plan = plan_coupled(
                problem.roadmap, problem.starts, problem.goals, on_arrival, time_limit_s=limit
            )
    except ValueError as err:
        raise InputError(f"planner.kind {kind}: {err}") from err
    wall = time.perf_counter() - t0
    planning_ms = 1000.0 * wall
    info: dict[str, Any] = {"kind": kind, "planning_ms": round(planning_ms, 3)}
    if kind == "prioritized":
        info["order"] = PRIORITY_ORDER
    extra: dict[str, Any] = {"baseline": info}
    initial: dict[int, int | None] = dict(enumerate(problem.starts))

    def failed(why: str) -> tuple[NavResult, dict[str, Any]]:
        extra["baseline_failed"] = why
        extra["stuck_reason"] = f"planner.kind {kind} found no plan: {why}"
        # nobody moves: under "exit" nobody leaves either, under "stay" those on their goal are done
        stuck = [
            r
            for r, (s, g) in enumerate(zip(problem.starts, problem.goals, strict=True))
            if on_arrival == "exit" or s != g
        ]
        result = NavResult(
            frames=[initial], records=[], stuck=True, stuck_robots=stuck, wall_s=wall
        )
        return result, extra

    if isinstance(plan, PlanFailure):
        info["expansions"] = plan.expansions
        return failed(plan.describe())
    frames = paths_to_frames(plan, on_arrival)
    cycles = len(frames) - 1
    if cycles > max_cycles(cfg, problem):
        return failed(
            f"the plan takes {cycles} cycles, limits.max_cycles is {max_cycles(cfg, problem)}"
        )
    records = [CycleRecord() for _ in range(cycles)]
    if records:
        records[0].planning_ms = planning_ms
    return NavResult(frames=frames, records=records, stuck=False, wall_s=wall), extra
