"""The area node's patrol core (patrol/area/flood.py) on its own, and its transport shell
(nodes/area_shell.py) on the in-memory transport: moves, detection, the echo algorithm, the
held report, screening."""

from __future__ import annotations

from collections import deque
from types import SimpleNamespace
from typing import Any, cast

import numpy as np
import pytest

from netguide.nodes.area_shell import PatrolNode
from netguide.nodes.world import World
from netguide.patrol.area.blocks import build_block_graph
from netguide.patrol.area.events import Event
from netguide.patrol.area.finegraph import FineGraph
from netguide.patrol.area.flood import (
    AckTo,
    AreaWorld,
    EchoTo,
    FloodTo,
    Moves,
    Out,
    PatrolCore,
    Report,
)
from netguide.patrol.area.grid import grid_from_array, uniform_costs
from netguide.patrol.area.initialization import initialize
from netguide.patrol.area.stc import generate_cycle
from netguide.runtime.keys import Keys
from netguide.runtime.transport import Delivery, InMemoryBus, LivelinessEvent
from netguide.runtime.wire.area import (
    Echo,
    Itinerary,
    PatrolMetrics,
    PatrolStart,
    PatrolTick,
)
from netguide.runtime.wire.messages import MessageFactory

RUN = "t1"


def _area(events: tuple[Event, ...] = ()) -> AreaWorld:
    grid = grid_from_array(np.ones((4, 6), dtype=bool))
    costs = uniform_costs((4, 6))
    cycle = generate_cycle(build_block_graph(grid), costs).cycle
    graph = FineGraph(grid, costs)
    init = initialize(graph, cycle, [(0, 0), (5, 3)])
    cells = tuple(graph.cells)
    ids = {c: i for i, c in enumerate(cells)}
    return AreaWorld(grid, costs, cycle, init, events, {0: 10, 1: 11}, 3.0, 1.0, cells, ids)


def _owner(area: AreaWorld) -> np.ndarray:
    """Three nodes: columns 0-1, 2-3 and 4-5 of the grid."""
    return np.array([c[0] // 2 for c in area.cells], dtype=np.int32)


LINE = {0: [1], 1: [0, 2], 2: [1]}
TRIANGLE = {0: [1, 2], 1: [0, 2], 2: [0, 1]}


def _cores(area: AreaWorld, links: dict[int, list[int]]) -> dict[int, PatrolCore]:
    owner = _owner(area)
    cores = {n: PatrolCore(n, area, owner=owner, neighbours=nb) for n, nb in links.items()}
    for c in cores.values():
        c.start([0.0, 0.0])
    return cores


def _deliver(cores: dict[int, PatrolCore], src: int, outs: list[Out]) -> list[Report]:
    """Pass every flood and echo on, in order, until none is left; the reports sent."""
    todo: deque[tuple[int, Out]] = deque((src, o) for o in outs)
    reports: list[Report] = []
    while todo:
        sender, o = todo.popleft()
        if isinstance(o, FloodTo):
            more = cores[o.dst].flood(sender, o.cycle, o.origin, o.disturbance)
        elif isinstance(o, EchoTo):
            more = cores[o.dst].echo(sender, o.origin, o.order)
        else:
            if isinstance(o, Report):
                reports.append(o)
            continue
        todo.extend((cast(Any, o).dst, m) for m in more)
    return reports


def _event_at_node(area: AreaWorld, node: int) -> Event:
    cell = next(c for c in area.cycle.cells if c[0] // 2 == node)
    return Event(cell, 0.0, 1.0, 50.0)


@pytest.mark.parametrize("links", [LINE, TRIANGLE], ids=["line", "triangle"])
def test_a_detected_event_reaches_every_node_before_the_report(links: dict[int, list[int]]) -> None:
    base = _area()
    area = AreaWorld(**{**base.__dict__, "events": (_event_at_node(base, 0),)})
    cores = _cores(area, links)
    t0 = cores[0].schedule.t0 if cores[0].schedule is not None else 0.0
    outs = cores[0].tick(0, t0)
    assert not any(isinstance(o, Report) for o in outs)  # held until the echoes are back
    assert cores[0].holding
    assert [o.dst for o in outs if isinstance(o, FloodTo)] == links[0]
    reports = _deliver(cores, 0, outs)
    assert len(reports) == 1 and [d.what for d in reports[0].detected] == ["event"]
    assert not cores[0].holding
    for c in cores.values():
        assert c.counts.get("disturbances") == 1
        assert not c.floods and c.done == {(0, 0)}
    # every replica applies it the same way
    for c in cores.values():
        assert c.schedule is not None
        c.schedule.advance(t0 + 1)
    reports_of = [c.schedule.event_reports for c in cores.values() if c.schedule is not None]
    assert all(r == reports_of[0] for r in reports_of) and len(reports_of[0]) == 1


def test_a_quiet_tick_reports_at_once_and_moves_the_robots_on_my_cells() -> None:
    area = _area()
    cores = _cores(area, LINE)
    total = 0
    for n, c in cores.items():
        s = c.schedule
        assert s is not None
        first = c.tick(0, s.t0)
        assert isinstance(first[-1], Report) and not first[-1].detected
        assert not any(isinstance(o, Moves) and o.arrivals for o in first)
        later = c.tick(1, s.t0 + 2.0)
        moves = [o for o in later if isinstance(o, Moves)]
        for m in moves:
            here = s.cell_at(m.robot, s.t0)
            assert here is not None and here[0] // 2 == n
            assert m.arrivals and all(s.t0 < t <= s.t0 + 2.0 + 1e-9 for t, _ in m.arrivals)
        sent = sum(isinstance(o, Moves) for o in first) + len(moves)
        report = later[-1]
        assert isinstance(report, Report) and report.counts.get("itineraries", 0) == sent
        total += len(moves)
    assert total == 2  # each robot is told its moves by exactly one node


def test_a_vanished_robot_is_detected_once_by_the_node_it_stands_on() -> None:
    area = _area()
    cores = _cores(area, LINE)
    s0 = cores[0].schedule
    assert s0 is not None
    for c in cores.values():
        c.liveliness(1, True)
        c.liveliness(1, False)
    cell = s0.cell_at(1, s0.t0 + 3.0)
    assert cell is not None
    holder = cell[0] // 2
    found = []
    for n, c in cores.items():
        outs = c.tick(0, s0.t0 + 3.0)
        found += [(n, o.disturbance) for o in outs if isinstance(o, FloodTo)]
    assert {n for n, _ in found} == {holder}
    assert all(d.what == "loss" and d.robot == 1 and d.order == 11 for _, d in found)
    again = cores[holder].tick(1, s0.t0 + 4.0)
    assert not any(isinstance(o, FloodTo) for o in again)


def test_a_tick_before_the_start_is_counted_and_ignored() -> None:
    core = PatrolCore(0, _area(), owner=[0] * 24, neighbours=[])
    assert core.tick(0, 1.0) == [] and core.counts == {"tick_before_start": 1}


def test_a_bad_flooded_disturbance_is_dropped() -> None:
    cores = _cores(_area(), LINE)
    from netguide.runtime.wire.area import Disturbance

    bad = Disturbance(what="event", order=3, time=0.0)  # an event without a cell
    assert cores[1].flood(0, 0, 0, bad) == [AckTo(0, "flood", 0, 3)]  # no retries of it
    assert cores[1].counts == {"dropped_schema": 1}


# ---------------------------------------------------------------- the shell


def _node(bus: InMemoryBus, n: int, area: AreaWorld, links: dict[int, list[int]]) -> PatrolNode:
    network = SimpleNamespace(owner=_owner(area), neighbours={k: v for k, v in links.items()})
    world = cast(World, SimpleNamespace(network=network))
    node = PatrolNode(n, world, area, bus.transport(f"node/{n}", RUN), run=RUN)
    node.open()
    return node


def _drain(node: PatrolNode) -> None:
    while not node.q.empty():
        assert node.handle(node.q.get_nowait())


def test_the_shell_moves_the_cores_messages_on_the_in_memory_transport() -> None:
    base = _area()
    area = AreaWorld(**{**base.__dict__, "events": (_event_at_node(base, 0),)})
    bus = InMemoryBus()
    keys = Keys(RUN)
    orch = bus.transport("orch/0", RUN)
    metrics = orch.subscribe(keys.metrics_expr())
    actions = orch.subscribe(f"{keys.prefix}/r/*/action")
    nodes = {n: _node(bus, n, area, LINE) for n in LINE}
    make = MessageFactory(RUN, "orch/0")
    orch.publish(keys.ctl("patrol"), make(PatrolStart, cycle=0, phase="ctl", ready=[0.0, 0.0]))
    for node in nodes.values():
        _drain(node)
    t0 = nodes[0].core.schedule.t0 if nodes[0].core.schedule is not None else 0.0
    orch.publish(keys.ctl("patrol"), make(PatrolTick, cycle=0, phase="ctl", time=t0))
    for _ in range(4):  # tick, then the flood out and the echo back along the line
        for node in nodes.values():
            _drain(node)
    got: list[Delivery] = []
    while not metrics.empty():
        got.append(metrics.get_nowait())
    reports = [d.msg for d in got if isinstance(d.msg, PatrolMetrics)]
    assert sorted(r.src for r in reports) == ["node/0", "node/1", "node/2"]
    (mine,) = [r for r in reports if r.src == "node/0"]
    assert [d.what for d in mine.detected] == ["event"]
    assert all(n.core.counts.get("disturbances") == 1 for n in nodes.values())
    assert all(isinstance(d.msg, Itinerary) for d in list(actions.queue))


def test_the_shell_drops_floods_from_non_neighbours_and_spoofed_senders() -> None:
    area = _area()
    bus = InMemoryBus()
    keys = Keys(RUN)
    node = _node(bus, 0, area, LINE)
    stranger = bus.transport("node/2", RUN)
    echo = MessageFactory(RUN, "node/2")(Echo, cycle=0, phase="echo", origin=0, order=0)
    stranger.publish(keys.inbox(0, 2, "echo"), echo)  # node 2 is no neighbour of node 0
    liar = MessageFactory(RUN, "node/2")(Echo, cycle=0, phase="echo", origin=0, order=0)
    stranger.publish(keys.inbox(0, 1, "echo"), liar)  # claims to be node 1
    _drain(node)
    assert node.core.counts == {"dropped_non_neighbour": 1, "dropped_spoofed": 1}
    assert node.handle(LivelinessEvent(keys.alive("robot", 1), True))
    assert node.core.alive == {1}
