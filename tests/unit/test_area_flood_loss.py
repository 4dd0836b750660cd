"""The area patrol's flood under loss (patrol/area/reliable.py, patrol/area/flood.py; the shell
nodes/area_shell.py on the in-memory transport): acknowledgements, retries with bounded
back-off, duplicates and stale messages, dead neighbours, late floods and their lateness."""

from __future__ import annotations

from types import SimpleNamespace
from typing import cast

import pytest

from netguide.nodes.area_shell import PatrolNode
from netguide.nodes.world import World
from netguide.patrol.area.flood import AckTo, EchoTo, FloodTo, PatrolCore, Report
from netguide.patrol.area.reliable import FIRST_RETRY_S, MAX_RETRY_S, Outbox
from netguide.runtime.faults import FaultyTransport, parse_faults
from netguide.runtime.keys import Keys
from netguide.runtime.transport import InMemoryBus
from netguide.runtime.wire.area import PatrolMetrics, PatrolStart, PatrolTick
from netguide.runtime.wire.messages import MessageFactory
from tests.helpers_area import LINE, RING, TRIANGLE, Clock, Net, area, cores, outcome, owner


def test_the_outbox_doubles_its_wait_up_to_the_cap_and_forgets_what_is_acknowledged() -> None:
    box: Outbox[str] = Outbox(first_s=1.0, max_s=4.0)
    box.sent((1, "flood", 0, 0), "m", 0.0)
    box.sent((1, "flood", 0, 0), "again", 0.5)  # the same message: its timer stays
    assert box.due(0.9) == [] and box.next_due() == 1.0
    times = []
    t = 0.0
    for _ in range(5):
        t = cast(float, box.next_due())
        assert box.due(t) == ["m"]
        times.append(t)
    assert times == [1.0, 3.0, 7.0, 11.0, 15.0]  # waits 1, 2, 4, 4, 4
    assert box.acked((1, "flood", 0, 0)) and not box.acked((1, "flood", 0, 0))
    assert box.next_due() is None and box.due(100.0) == []
    box.sent((2, "echo", 0, 0), "e", 0.0)
    assert box.forget(2) == 1 and len(box) == 0
    with pytest.raises(ValueError, match="retry waits"):
        Outbox(first_s=2.0, max_s=1.0)


def _detect(links: dict[int, list[int]]) -> tuple[dict[int, PatrolCore], Clock, list[object]]:
    clock = Clock()
    cs = cores(area(len(links), detectors=[0]), links, clock)
    s = cs[0].schedule
    assert s is not None
    return cs, clock, list(cs[0].tick(0, s.t0))


def test_a_lost_flood_goes_again_after_the_back_off_until_it_is_acknowledged() -> None:
    cs, clock, outs = _detect(LINE)
    (flood,) = [o for o in outs if isinstance(o, FloodTo)]  # lost on the way
    assert cs[0].holding and cs[1].counts.get("disturbances") is None
    clock.t = FIRST_RETRY_S / 2
    assert cs[0].resend() == []
    clock.t = FIRST_RETRY_S
    (again,) = cs[0].resend()
    assert again == flood and cs[0].counts["retransmissions"] == 1
    got = cs[1].flood(0, again.cycle, again.origin, again.disturbance, detected=again.detected)
    assert got[0] == AckTo(0, "flood", 0, 0)
    assert cs[0].ack(1, "flood", 0, 0) == []
    clock.t = 100.0
    assert [o for o in cs[0].resend() if isinstance(o, FloodTo)] == []


def test_a_duplicate_flood_is_acknowledged_again_and_changes_nothing() -> None:
    cs, _, outs = _detect(LINE)
    (flood,) = [o for o in outs if isinstance(o, FloodTo)]
    first = cs[1].flood(0, 0, 0, flood.disturbance, detected=0)
    second = cs[1].flood(0, 0, 0, flood.disturbance, detected=0)
    assert first[0] == second[0] == AckTo(0, "flood", 0, 0)
    assert second == [AckTo(0, "flood", 0, 0)]  # nothing forwarded twice
    assert cs[1].counts["disturbances"] == 1 and cs[1].counts["duplicates"] == 1
    assert [o.dst for o in first if isinstance(o, FloodTo)] == [2]


def test_a_lost_echo_holds_the_report_until_its_retry_comes_back() -> None:
    cs, clock, outs = _detect(LINE)
    net = Net(cs, clock)
    net.post(0, outs)
    while not any(isinstance(o, EchoTo) and o.dst == 0 for _, o in net.flight):
        src, o = net.flight.pop(0)
        net.deliver(src, o)
    net.flight = [(s, o) for s, o in net.flight if not (isinstance(o, EchoTo) and o.dst == 0)]
    while net.flight:
        src, o = net.flight.pop(0)
        net.deliver(src, o)
    assert cs[0].holding and 0 not in net.reports  # the echo is lost: still waiting
    assert cs[1].next_resend() is not None
    net.run()  # time passes, node 1 sends its echo again
    assert not cs[0].holding and len(net.reports[0]) == 1
    assert cs[1].counts["retransmissions"] >= 1


def test_stale_and_unknown_messages_are_acknowledged_and_change_nothing() -> None:
    cs, _, _ = _detect(TRIANGLE)
    assert cs[1].echo(2, 7, 3) == [AckTo(2, "echo", 7, 3)]  # an echo of a flood never seen
    assert cs[1].ack(2, "flood", 7, 3) == [] and cs[1].counts["acks_stale"] == 1
    assert not cs[1].floods and not cs[1].done and len(cs[1].outbox) == 0


def test_a_flood_before_the_start_is_not_acknowledged_so_it_comes_again() -> None:
    cs, _, outs = _detect(LINE)
    (flood,) = [o for o in outs if isinstance(o, FloodTo)]
    late = PatrolCore(1, cs[1].area, owner=owner(cs[1].area), neighbours=LINE[1])
    assert late.flood(0, 0, 0, flood.disturbance) == []
    assert late.counts == {"flood_before_start": 1}


def test_a_dead_neighbour_is_no_longer_retried_nor_waited_for() -> None:
    cs, _, outs = _detect(TRIANGLE)
    assert cs[0].peer(1, False) == []  # never seen alive: not known dead
    for nb in (1, 2):
        cs[0].peer(nb, True)
    assert len(cs[0].outbox) == 2 and cs[0].holding
    assert cs[0].peer(1, False) == []  # 2 still owes its echo
    assert len(cs[0].outbox) == 1 and cs[0].counts["unacked_to_dead"] == 1
    reports = cs[0].peer(2, False)
    assert [type(r) for r in reports] == [Report] and not cs[0].holding
    assert len(cs[0].outbox) == 0 and cs[0].dead == {1, 2}


def test_a_flood_held_past_its_cycle_is_learned_late_and_holds_the_next_report() -> None:
    cs, clock, outs = _detect(LINE)
    assert cs[0].holding
    (held,) = cs[0].flush()  # the shell stopped waiting (a partition)
    assert isinstance(held, Report) and held.detected
    for n in (1, 2):
        s = cs[n].schedule
        assert s is not None
        cs[n].tick(0, s.t0)
        cs[n].tick(1, s.t0 + 1.0)
    s0 = cs[0].schedule
    assert s0 is not None
    nxt = cs[0].tick(1, s0.t0 + 1.0)  # the flood of cycle 0 still spreads: wait for it again
    assert not any(isinstance(o, Report) for o in nxt) and cs[0].holding
    net = Net(cs, clock)
    net.run()  # the partition is over: retries get through
    assert all(c.counts.get("disturbances") == 1 for c in cs.values())
    assert not cs[0].holding and [r.cycle for r in net.reports[0]] == [1]
    learned = [x for n in (1, 2) for x in cs[n].learned]
    assert sorted(learned) == [(0, 0, 0, 1), (0, 0, 0, 1)]  # detected in 0, learned in 1


def test_without_retries_one_lost_flood_loses_the_disturbance() -> None:
    """The property test's oracle can fail: the same loss without retries is noticed."""

    class Never(Outbox[FloodTo | EchoTo]):
        def due(self, now: float) -> list[FloodTo | EchoTo]:
            return []

    clock = Clock()
    a = area(3, detectors=[0])
    cs = {
        n: PatrolCore(n, a, owner=owner(a), neighbours=nb, wall=clock, outbox=Never())
        for n, nb in LINE.items()
    }
    for c in cs.values():
        c.start([0.0, 0.0])
    s = cs[0].schedule
    assert s is not None
    net = Net(cs, clock)
    net.post(0, cs[0].tick(0, s.t0))
    with pytest.raises(AssertionError, match="did not settle"):
        net.run([("drop", 0)], limit=200)
    assert cs[1].counts.get("disturbances") is None and cs[0].holding


@pytest.mark.parametrize("links", [LINE, TRIANGLE, RING], ids=["line", "triangle", "ring"])
def test_drops_duplicates_and_reordering_end_like_no_faults(links: dict[int, list[int]]) -> None:
    def settle(fates: list[tuple[str, int]]) -> dict[int, tuple[object, ...]]:
        clock = Clock()
        net = Net(cores(area(len(links), detectors=[0, 2]), links, clock), clock)
        net.tick(0)
        net.run(fates)
        return outcome(net)

    clean = settle([])
    assert all(o[0] == 2 and o[2] == 0 and not o[3] and o[4] == 0 for o in clean.values())
    fates = [("drop", 0), ("dup", 3), ("drop", 1), ("ok", 5), ("wait", 0), ("dup", 2)] * 4
    assert settle(fates) == clean


# ---------------------------------------------------------------- the shell

RUN = "t2"


def test_the_shell_under_half_its_links_dropped_spreads_the_flood_to_every_node() -> None:
    a = area(3, detectors=[0])
    bus = InMemoryBus()
    keys = Keys(RUN)
    orch = bus.transport("orch/0", RUN)
    metrics = orch.subscribe(keys.metrics_expr())
    clock = Clock()
    drop = parse_faults([{"kind": "drop", "links": "node/*->node/*", "probability": 0.5}])
    nodes: dict[int, PatrolNode] = {}
    for n in LINE:
        network = SimpleNamespace(owner=owner(a), neighbours=LINE)
        world = cast(World, SimpleNamespace(network=network))
        inner = bus.transport(f"node/{n}", RUN)
        links = FaultyTransport(inner, drop, seed=3, background=False)
        nodes[n] = PatrolNode(n, world, a, inner, run=RUN, links=links, wall=clock)
        nodes[n].open()
    make = MessageFactory(RUN, "orch/0")
    orch.publish(keys.ctl("patrol"), make(PatrolStart, cycle=0, phase="ctl", ready=[0.0, 0.0]))
    s = None
    for node in nodes.values():
        while not node.q.empty():
            assert node.handle(node.q.get_nowait())
        s = node.core.schedule
    assert s is not None
    orch.publish(keys.ctl("patrol"), make(PatrolTick, cycle=0, phase="ctl", time=s.t0))
    for _ in range(200):
        for node in nodes.values():
            while not node.q.empty():
                assert node.handle(node.q.get_nowait())
        if not any(n.core.holding or len(n.core.outbox) for n in nodes.values()):
            break
        clock.t += MAX_RETRY_S
        for node in nodes.values():
            node.pending()
    reports = [d.msg for d in list(metrics.queue) if isinstance(d.msg, PatrolMetrics)]
    assert sorted(r.src for r in reports) == ["node/0", "node/1", "node/2"]
    assert all(n.core.counts.get("disturbances") == 1 for n in nodes.values())
    assert all(len(n.core.outbox) == 0 for n in nodes.values())
    assert sum(cast(FaultyTransport, n.links).applied["drop"] for n in nodes.values()) > 0
    assert sum(n.core.counts.get("retransmissions", 0) for n in nodes.values()) > 0
    assert not any(n.core.counts.get("echo_timeouts") for n in nodes.values())
