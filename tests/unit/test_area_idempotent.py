"""Copies change nothing in the area patrol (docs/area-patrol.md, "A flood that survives loss",
"Node faults"): a robot carries out one itinerary a cycle, a node offers a disturbance to its
replica once whatever reaches it, and a node out stays quiet."""

from __future__ import annotations

import queue
from types import SimpleNamespace
from typing import cast

import numpy as np

from netguide.nodes.network import SensorNetwork
from netguide.nodes.roadmap import Roadmap
from netguide.nodes.world import World
from netguide.patrol.area.flood import FloodTo, PatrolCore, Report
from netguide.robots.area.shell import PatrolRobot
from netguide.runtime.keys import Keys
from netguide.runtime.transport import Delivery, InMemoryBus
from netguide.runtime.wire.area import Disturbance, Itinerary, PatrolState
from netguide.runtime.wire.messages import MessageFactory, Stop
from tests.helpers_area import Clock, area, cores

RUN = "idem"


def _line_world(n: int = 4) -> World:
    """A path of ``n`` vertices, two nodes owning its halves."""
    xy = [(float(i), 0.0) for i in range(n)]
    edges = [(i, i + 1) for i in range(n - 1)] + [(i + 1, i) for i in range(n - 1)]
    rm = Roadmap.from_edges(xy, edges, directed=True, name="line")
    net = SensorNetwork.build(rm, np.array([[0.5, 0.0], [n - 1.5, 0.0]]))
    return cast(World, SimpleNamespace(problem=SimpleNamespace(roadmap=rm), network=net))


def test_a_robot_carries_out_a_copied_itinerary_once() -> None:
    bus = InMemoryBus()
    keys = Keys(RUN)
    world = _line_world()
    robot = PatrolRobot(0, world, bus.transport("robot/0", RUN), run=RUN, vertex=0)
    robot.open()
    orch = bus.transport("orch/0", RUN)
    states: queue.Queue[Delivery] = orch.subscribe(keys.state(0))
    node = bus.transport("node/0", RUN)
    make = MessageFactory(RUN, "node/0")
    moves = make(Itinerary, cycle=1, phase="act", robot=0, times=[1.0, 2.0], vertices=[1, 0])
    node.publish(keys.action(0, 0), moves)
    node.publish(keys.action(0, 0), moves)  # the same message again
    stale = make(Itinerary, cycle=0, phase="act", robot=0, times=[3.0], vertices=[1])
    node.publish(keys.action(0, 0), stale)  # a cycle already done
    orch.publish(keys.ctl("end"), MessageFactory(RUN, "orch/0")(Stop, cycle=0, phase="ctl"))
    robot.serve()
    got = []
    while not states.empty():
        got.append(states.get_nowait().msg)
    assert [type(m) for m in got] == [PatrolState]
    assert isinstance(got[0], PatrolState) and got[0].arrivals() == [(1.0, 1), (2.0, 0)]
    assert robot.refused == 0 and robot.vertex == 0
    assert robot.dropped == {"repeated": 2}


def test_a_disturbance_reaching_a_node_from_two_origins_is_offered_once() -> None:
    clock = Clock()
    a = area(3, detectors=[0])
    node = cores(a, {0: [1], 1: [0, 2], 2: [1]}, clock)[1]
    e = a.events[0]
    d = Disturbance(
        what="event",
        order=0,
        time=e.time,
        cell=[e.at[0], e.at[1]],
        handle=e.handle,
        deadline=e.deadline,
    )
    node.flood(0, 0, 0, d)  # from the node that detected it
    node.flood(2, 0, 2, d)  # the same event, detected again by the node that adopted its cell
    s = node.schedule
    assert s is not None
    assert node.counts["disturbances"] == 1 and len(s.pending) == 1


def test_a_node_out_sends_nothing_and_forgets_what_it_retried() -> None:
    clock = Clock()
    nodes = cores(area(3, detectors=[1]), {0: [1], 1: [0, 2], 2: [1]}, clock)
    core: PatrolCore = nodes[1]
    s = core.schedule
    assert s is not None
    out = core.tick(0, s.t0)
    assert any(isinstance(o, FloodTo) for o in out) and len(core.outbox) > 0
    assert core.tick(1, 1.0, frozenset({1})) == []
    assert len(core.outbox) == 0 and not core.holding and core.resend() == []


def test_a_loss_is_detected_in_the_cycle_the_tick_names_it_gone() -> None:
    """The orchestrator saw robot 0's token go before the tick; the node owning its cell has
    not heard of it yet, and still detects the loss in that cycle (so the replicas, and the
    visits, do not depend on when the token's deletion reaches each node)."""
    clock = Clock()
    nodes = cores(area(3), {0: [1], 1: [0, 2], 2: [1]}, clock)
    s0 = nodes[0].schedule
    assert s0 is not None
    here = s0.cell_at(0, s0.t0 + 2)
    assert here is not None
    mine = nodes[next(n for n, c in nodes.items() if c._owner_of(here) == n)]
    for c in nodes.values():
        c.liveliness(0, True)
        c.liveliness(1, True)
    t0 = s0.t0
    for cycle in range(2):
        mine.tick(cycle, t0 + cycle)
    out = mine.tick(2, t0 + 2, gone=[0])
    (report,) = [o for o in out if isinstance(o, Report)] or [mine.held]
    assert report is not None
    assert [(d.what, d.robot) for d in report.detected] == [("loss", 0)]
