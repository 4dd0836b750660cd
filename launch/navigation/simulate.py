"""``netguide simulate``: a navigation mission in one process, deterministic.

The robots are :class:`~netguide.robots.state.RobotState` values, the nodes run in an
:class:`~netguide.launch.navigation.engine.InProcessNetwork`; each cycle the robots report, the network
plans, the robots execute, and a monitor records every robot's position from the robots' own
state and checks them independently of the planner (:func:`~netguide.launch.validate.validate_plan`).
The config's ``faults:`` are applied to the engine's messages, seeded by the run's seed
(navigate.md "Fault simulation").
"""

from __future__ import annotations

import logging
import time
from collections.abc import Callable, Collection
from dataclasses import dataclass, field
from typing import Any

from netguide.launch.config.model import Config
from netguide.launch.errors import InputError
from netguide.launch.navigation.engine import CycleRecord, InProcessNetwork
from netguide.launch.navigation.linkfaults import SimFaults
from netguide.launch.navigation.nodefaults import NodeFaults
from netguide.launch.navigation.robotfaults import RobotFaults
from netguide.launch.progress import cycle_text, reporter
from netguide.launch.scenarios import Problem
from netguide.launch.validate import validate_plan
from netguide.nodes.network import SensorNetwork, lattice_layout
from netguide.nodes.planner import PlannerParams
from netguide.nodes.protocol import Status
from netguide.robots.state import RobotState

log = logging.getLogger(__name__)


def planner_params(cfg: Config) -> PlannerParams:
    return cfg.planner.params(on_arrival=cfg.robots.on_arrival, seed=cfg.seed)


def build_network(cfg: Config, problem: Problem) -> SensorNetwork:
    from netguide.launch.errors import InputError
    from netguide.nodes.network import DisconnectedNetwork

    try:
        return SensorNetwork.build(
            problem.roadmap, lattice_layout(problem.roadmap, cfg.sensors.count)
        )
    except DisconnectedNetwork as err:
        raise InputError(f"sensors.count {cfg.sensors.count}: {err}") from err


def max_cycles(cfg: Config, problem: Problem) -> int:
    if cfg.limits.max_cycles is not None:
        return cfg.limits.max_cycles
    return 10 * problem.roadmap.n + 10 * len(problem.starts)


def initial_robots(problem: Problem) -> list[RobotState]:
    robots = [
        RobotState(robot=r, start=s, goal=g, on_arrival=problem.on_arrival)
        for r, (s, g) in enumerate(zip(problem.starts, problem.goals, strict=True))
    ]
    # the head of every entry queue stands on its entry vertex in the first frame
    first = problem.first_frame()
    for rb in robots:
        if rb.robot in first:
            rb.place()
    return robots


def finished(robots: list[RobotState], on_arrival: str, lost: Collection[int] = ()) -> bool:
    """Whether every robot that is not lost has arrived."""
    alive = [rb for rb in robots if rb.robot not in lost]
    if on_arrival == "exit":
        return all(rb.status is Status.DONE for rb in alive)
    return all(rb.vertex == rb.goal for rb in alive)


@dataclass
class NavResult:
    frames: list[dict[int, int | None]]
    records: list[CycleRecord]
    stuck: bool
    stuck_robots: list[int] = field(default_factory=list)
    wall_s: float = 0.0
    refused: int = 0
    faults: dict[str, Any] | None = None
    #: robots that died during the run (``kill``): obstacles, neither arrived nor stuck
    lost_robots: list[int] = field(default_factory=list)


Progress = Callable[[int, int, int, float], None]


def terminal_progress(total: int) -> Progress | None:
    """The navigation loops' progress callback: the active reporter's line
    (:mod:`netguide.launch.progress`); ``None`` when it is quiet."""
    rep = reporter()
    if not rep.active:
        return None

    def show(cycle: int, arrived: int, robots: int, ms: float) -> None:
        text = cycle_text(cycle, total, arrived=f"{arrived}/{robots}", planning=f"{ms:.0f} ms")
        rep.step(text, force=cycle >= total)

    return show


def simulate_navigation(
    cfg: Config,
    problem: Problem,
    network: SensorNetwork,
    *,
    progress: Progress | None = None,
    count_bytes: bool = True,
    failsafe: bool = True,
    flapsafe: bool = True,
    certified: bool = True,
) -> NavResult:
    """Run ``cfg`` on the in-process engine; ``failsafe=False`` (tests only) switches the
    planners' fail-safe rule off, ``flapsafe=False`` (tests only) the failover rules against
    liveliness flaps (navigate.md "Node failover", "Liveliness flaps"), ``certified=False``
    (tests only) the death certificates (a gone token and silence are a death)."""
    params = planner_params(cfg)
    faults = sim_faults(cfg)
    node_faults = sim_node_faults(cfg, network, evidence=flapsafe, certified=certified)
    engine = InProcessNetwork(
        problem.roadmap,
        network,
        params,
        count_bytes=count_bytes,
        faults=faults,
        node_faults=node_faults,
        failsafe=failsafe,
        flapsafe=flapsafe,
    )
    robots = initial_robots(problem)
    rf = robot_faults(cfg, faults, len(robots))
    engine.actuation = rf.mode if rf is not None else None
    lost: list[int] = []
    succ = problem.roadmap.succ
    frames: list[dict[int, int | None]] = [{rb.robot: rb.vertex for rb in robots}]
    engine.assume(problem.first_frame())
    records: list[CycleRecord] = []
    limit = max_cycles(cfg, problem)
    still = 0
    stuck = False
    t0 = time.perf_counter()
    for cycle in range(limit):
        if finished(robots, problem.on_arrival, lost):
            break
        for rid in rf.killed_at(cycle, robots) if rf is not None else ():
            lost.append(rid)
            engine.lose(rid)
        reports = [
            rb.report()
            for rb in robots
            if (rb.status is not Status.DONE or rb.announces) and rb.robot not in lost
        ]
        actions, rec = engine.plan(
            cycle, reports, {rb.robot: rb for rb in robots if rb.robot not in lost}
        )
        records.append(rec)
        for rb in robots:
            if rb.robot in lost:
                continue
            if rf is not None:
                rf.execute(rb, actions.get(rb.robot), succ, cycle)
            else:
                rb.apply(actions.get(rb.robot), succ)
        frame = {rb.robot: rb.vertex for rb in robots}
        changed = frame != frames[-1]
        frames.append(frame)
        still = 0 if changed else still + 1
        if progress is not None:
            arrived = sum(1 for rb in robots if rb.status is Status.DONE or rb.vertex == rb.goal)
            progress(cycle + 1, arrived, len(robots), rec.planning_ms)
        if still >= cfg.limits.stall_cycles:
            stuck = True
            break
    else:
        stuck = not finished(robots, problem.on_arrival, lost)
    if not stuck and not finished(robots, problem.on_arrival, lost):
        stuck = True
    stuck_robots = [
        rb.robot
        for rb in robots
        if rb.status is not Status.DONE and rb.vertex != rb.goal and rb.robot not in lost
    ]
    return NavResult(
        frames=frames,
        records=records,
        stuck=stuck,
        stuck_robots=stuck_robots if stuck else [],
        wall_s=time.perf_counter() - t0,
        refused=sum(rb.refused for rb in robots),
        faults=fault_summary(faults, node_faults, rf),
        lost_robots=sorted(lost),
    )


def fault_summary(
    faults: SimFaults | None, node_faults: NodeFaults | None, rf: RobotFaults | None
) -> dict[str, Any] | None:
    """What ``summary.json`` says of the faults: ``faults`` (link, node and robot faults
    applied, by kind), ``faults_by_phase``, ``lost``; with node faults also ``failures`` (per
    outage: the cycles of death, adoption and return)."""
    if faults is None and node_faults is None:
        return None
    out = faults.summary() if faults is not None else {"faults": {}, "faults_by_phase": {}}
    counts = dict(out["faults"])
    if node_faults is not None:
        for kind, n in node_faults.counts().items():
            counts[kind] = counts.get(kind, 0) + n
        out["failures"] = node_faults.summary()
    if rf is not None:
        for kind, n in rf.applied.items():
            if n:
                counts[kind] = counts.get(kind, 0) + n
    out["faults"] = dict(sorted(counts.items()))
    return out


def sim_node_faults(
    cfg: Config, network: SensorNetwork, *, evidence: bool = True, certified: bool = True
) -> NodeFaults | None:
    """The node faults (kill, pause, restart, flap) of ``cfg``; one clear line when bad."""
    from netguide.runtime.faults import parse_faults

    try:
        if not cfg.faults:
            return None
        return NodeFaults.of(
            parse_faults(cfg.faults), network.m, evidence=evidence, certified=certified
        )
    except ValueError as err:
        raise InputError(f"field 'faults': {err}") from None


def robot_faults(cfg: Config, faults: SimFaults | None, robots: int) -> RobotFaults | None:
    """The robot faults of ``cfg`` (``None`` without faults); one clear line when bad."""
    if faults is None:
        return None
    try:
        return RobotFaults(faults.all, cfg.seed, robots)
    except ValueError as err:
        raise InputError(f"field 'faults': {err}") from None


def sim_faults(cfg: Config) -> SimFaults | None:
    """The link faults of ``cfg`` for the in-process engine; one clear line when bad."""
    try:
        return SimFaults.from_config(cfg.faults, cfg.seed, cfg.runtime.phase_timeout_ms)
    except ValueError as err:
        raise InputError(f"field 'faults': {err}") from None


def monitor_collisions(problem: Problem, frames: list[dict[int, int | None]]) -> tuple[int, Any]:
    check = validate_plan(
        problem.roadmap.edges(),
        problem.roadmap.directed,
        frames,
        starts=dict(enumerate(problem.starts)),
        goals=dict(enumerate(problem.goals)) if problem.on_arrival == "exit" else None,
    )
    return check.collisions, check
