"""Repeated messages and departures (docs/navigate.md "Repeated messages", "Departures"):
the small messages are sent twice and a second copy is dropped as a repeat; a robot that left
the roadmap at its goal tells its goal's owner, which then frees the vertex it held it on."""

from __future__ import annotations

import queue
from typing import Any

from helpers_nav import config

from netguide.launch.navigation.engine import InProcessNetwork
from netguide.launch.navigation.linkfaults import SimFaults
from netguide.launch.navigation.simulate import build_network, simulate_navigation
from netguide.launch.scenarios import build_problem
from netguide.nodes.network import SensorNetwork, lattice_layout
from netguide.nodes.planner import NodePlanner, PlannerParams
from netguide.nodes.protocol import COPIES, DONE_REPORTS, REPEATED, Action, Report, Status, copies
from netguide.nodes.reports import ReportDesk
from netguide.nodes.roadmap import Roadmap
from netguide.robots.state import RobotState
from netguide.runtime.deadlines import Deadline, ManualClock
from netguide.runtime.faults import parse_faults
from netguide.runtime.keys import Keys
from netguide.runtime.transport import Delivery
from netguide.runtime.wire.messages import MessageFactory
from netguide.runtime.wire.messages import Report as WireReport


def _line() -> Roadmap:
    """0 - 1 - 2 - 3 - 4."""
    return Roadmap.from_edges(
        [(float(i), 0.0) for i in range(5)], [(i, i + 1) for i in range(4)], directed=False
    )


def test_the_small_messages_are_sent_twice_and_the_large_ones_once() -> None:
    assert COPIES == 2
    assert {"report", "action", "confirm", "select", "check"} <= REPEATED
    assert copies("action") == 2 and copies("maxplus") == 1 and copies("candidates") == 1


def test_a_message_is_lost_in_simulate_only_when_every_copy_is() -> None:
    """Copy ``k`` draws its fate with ``seq`` ``k``: the first copy's fate is what the message
    had before it was repeated, and the message is lost only when both are."""
    cfg = config()
    problem = build_problem(cfg, None)
    net = build_network(cfg, problem)
    drop = parse_faults([{"kind": "drop", "links": "*", "probability": 0.5}])
    faults = SimFaults(drop, seed=3, phase_timeout_ms=300)
    eng = InProcessNetwork(problem.roadmap, net, PlannerParams(), faults=faults)
    lost = both = 0
    for cycle in range(200):
        eng._cycle = cycle
        first = faults.copies("node/0", "robot/1", cycle=cycle, phase="action", seq=0, last=True)
        second = faults.copies("node/0", "robot/1", cycle=cycle, phase="action", seq=1, last=True)
        arrives = eng._arrives("node/0", "robot/1", "action")
        assert arrives == (first > 0 or second > 0)
        lost += first == 0
        both += first == 0 and second == 0
    assert 0 < both < lost  # some copies were lost alone, and cost nothing


KEY = Keys("r").report(0, 1)


def _report(make: MessageFactory, cycle: int, rid: int, vertex: int | None, **kw: Any) -> Any:
    return make(
        WireReport,
        cycle=cycle,
        phase="report",
        robot=rid,
        vertex=vertex,
        prev=None,
        goal=kw.get("goal", 4),
        start=0,
        status=kw.get("status", "active"),
        queued_since=0,
        waited=0,
    )


def test_the_report_desk_takes_one_copy_and_counts_the_other_as_a_repeat() -> None:
    clock = ManualClock()
    desk = ReportDesk(0, frozenset(range(5)), _line().succ, clock=clock, initial=None)
    make = MessageFactory("r", "robot/1")
    first = _report(make, 3, 1, 2)
    desk.queue.put(Delivery(KEY, first, 10))
    desk.queue.put(Delivery(KEY, make.again(first), 10))
    got = desk.collect(3, Deadline.after(clock, 0.1))
    assert [r.robot for r in got.reports] == [1]
    late = make.again(first)  # the copy after the phase, in the next cycle's collect
    desk.queue.put(Delivery(KEY, late, 10))
    desk.collect(4, Deadline.after(clock, 0.1))
    assert desk.drops["repeat"] == 2 and desk.drops["stale"] == 0


def test_the_report_desk_takes_a_departure_on_the_goals_owner() -> None:
    clock = ManualClock()
    desk = ReportDesk(0, frozenset(range(5)), _line().succ, clock=clock, initial=None)
    make = MessageFactory("r", "robot/1")
    desk.queue.put(Delivery(KEY, _report(make, 3, 1, None, status="done", goal=4), 10))
    got = desk.collect(3, Deadline.after(clock, 0.1))
    assert [(r.robot, r.status) for r in got.reports] == [(1, Status.DONE)]


def test_a_departure_frees_the_vertex_a_robot_was_held_on() -> None:
    """Robot 0 was sent onto its goal 4 from 3; its confirmation and its report on the goal
    were lost, so its node holds it on 3 (the move may not have been made) after the goal is
    given up (it left from there, if it made it). Only its departure report frees 3."""
    rm = _line()
    net = SensorNetwork.build(rm, lattice_layout(rm, 1))
    node = NodePlanner(0, rm, net, PlannerParams(on_arrival="exit"))
    node.assume({0: 3})
    node.start_cycle(0, [Report(robot=0, vertex=3, prev=2, goal=4, start=0)])
    node.on_info({})
    node.on_candidates({})
    while not node.maxplus_done:
        node.on_maxplus({})
    node.select()
    node.on_selections({})
    node.on_verdicts({})
    acts = node.on_grants({})
    assert acts[0] == Action(0, 4, "move")
    node.on_confirms([])  # lost
    for cycle in (1, 2):  # not heard from: on its goal, or still on 3
        node.start_cycle(cycle, [])
        node.on_info({})
        assert 3 in node.s.blocked
    gone = Report(robot=0, vertex=None, prev=3, goal=4, start=0, status=Status.DONE)
    node.start_cycle(3, [gone])
    node.on_info({})
    assert node.s.blocked == set() and 0 not in node.mem.may


def test_a_robot_that_left_reports_its_departure_for_a_while() -> None:
    rb = RobotState(robot=0, start=3, goal=4, on_arrival="exit")
    rb.place()
    succ = _line().succ
    rb.apply(Action(0, 4, "move"), succ)
    assert rb.status is Status.ACTIVE and not rb.announces
    rb.apply(None, succ)  # on its goal at the start of the cycle: it leaves
    assert rb.status is Status.DONE
    told = 0
    while rb.announces:
        told += 1
        rb.apply(None, succ)
    assert told == DONE_REPORTS


def test_simulate_sends_departures_to_the_goals_owner_without_changing_plans() -> None:
    """Departure reports reach the planners but change nothing without faults."""
    cfg = config(robots={"on_arrival": "exit"}, seed=2)
    problem = build_problem(cfg, None)
    net = build_network(cfg, problem)
    seen: queue.Queue[Report] = queue.Queue()
    real = NodePlanner.start_cycle

    def spy(self: NodePlanner, cycle: int, reports: Any) -> Any:
        for r in reports:
            if r.status is Status.DONE:
                assert net.owner[r.goal] == self.node
                seen.put(r)
        return real(self, cycle, reports)

    NodePlanner.start_cycle = spy  # type: ignore[method-assign]
    try:
        res = simulate_navigation(cfg, problem, net, count_bytes=False)
    finally:
        NodePlanner.start_cycle = real  # type: ignore[method-assign]
    assert not res.stuck and not seen.empty()
