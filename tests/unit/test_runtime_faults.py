"""Fault injection: seeded and deterministic, per link, phase and cycle window."""

from __future__ import annotations

import queue

import pytest

from netguide.runtime.deadlines import ManualClock
from netguide.runtime.faults import FaultyTransport, parse_faults, process_actions
from netguide.runtime.keys import Keys
from netguide.runtime.transport import Delivery, InMemoryBus
from netguide.runtime.wire.messages import MessageFactory, Ping

pytestmark = pytest.mark.timeout(30)

K = Keys("f1")


def rig(faults: list[dict], seed: int = 1, clock: ManualClock | None = None):
    bus = InMemoryBus()
    clock = clock or ManualClock()
    sender = FaultyTransport(bus.transport("node/1", "f1"), parse_faults(faults), seed, clock)
    rx = {n: bus.transport(f"node/{n}", "f1") for n in (2, 3)}
    qs = {n: t.subscribe(K.inbox_expr(n)) for n, t in rx.items()}
    return sender, rx, qs, clock


def drained(q: queue.Queue[Delivery]) -> list[tuple[int, int]]:
    out = []
    while not q.empty():
        d = q.get_nowait()
        out.append((d.msg.cycle, d.msg.seq))
    return out


def traffic(faults: list[dict], seed: int, n: int = 300) -> tuple[list[tuple[int, int]], dict]:
    sender, _, qs, clock = rig(faults, seed)
    make = MessageFactory("f1", "node/1")
    for i in range(n):
        sender.publish(K.inbox(2, 1, "info"), make(Ping, cycle=i // 10, phase="info"))
        clock.advance(0.001)
    clock.advance(10.0)
    sender.pump()
    return drained(qs[2]), dict(sender.applied)


MIX = [
    {"kind": "drop", "links": "*", "probability": 0.2},
    {"kind": "duplicate", "links": "*", "probability": 0.1},
    {"kind": "delay", "links": "node/1->*", "ms": {"uniform": [0, 20]}, "probability": 0.3},
    {"kind": "reorder", "links": "*", "probability": 0.1},
]


def test_same_seed_same_faults() -> None:
    a, fa = traffic(MIX, seed=7)
    b, fb = traffic(MIX, seed=7)
    c, _ = traffic(MIX, seed=8)
    assert a == b and fa == fb
    assert a != c
    assert {"drop", "duplicate", "delay", "reorder"} <= set(fa)
    assert len(a) == 300 - fa["drop"] + fa["duplicate"]  # nothing delayed is lost
    assert a != sorted(a)  # delays and holds changed the order


def test_drop_everything_on_one_link_only() -> None:
    sender, rx, qs, _ = rig([{"kind": "drop", "links": "node/1->node/2", "probability": 1.0}])
    make = MessageFactory("f1", "node/1")
    for _ in range(5):
        sender.publish(K.inbox(2, 1, "info"), make(Ping, cycle=0, phase="info"))
        sender.publish(K.inbox(3, 1, "info"), make(Ping, cycle=0, phase="info"))
    assert drained(qs[2]) == [] and len(drained(qs[3])) == 5
    assert sender.applied["drop"] == 5
    assert sender.stats.sent["info"] == 10  # sent as far as the sender knows


def test_cycle_and_phase_windows() -> None:
    sender, _, qs, _ = rig(
        [
            {
                "kind": "drop",
                "links": "*",
                "probability": 1.0,
                "cycles": [2, 3],
                "phases": ["maxplus"],
            }
        ]
    )
    make = MessageFactory("f1", "node/1")
    for c in range(6):
        for phase in ("info", "maxplus"):
            sender.publish(K.inbox(2, 1, phase), make(Ping, cycle=c, phase=phase))
    got = [(d.msg.cycle, d.msg.phase) for d in (qs[2].get_nowait() for _ in range(qs[2].qsize()))]
    assert (2, "maxplus") not in got and (3, "maxplus") not in got
    assert (2, "info") in got and (4, "maxplus") in got and len(got) == 10


def test_partition_cuts_between_groups_in_its_window() -> None:
    sender, _, qs, _ = rig(
        [{"kind": "partition", "groups": [["node/1"], ["node/2"]], "cycles": [1, 2]}]
    )
    make = MessageFactory("f1", "node/1")
    for c in range(4):
        sender.publish(K.inbox(2, 1, "info"), make(Ping, cycle=c, phase="info"))
        sender.publish(K.inbox(3, 1, "info"), make(Ping, cycle=c, phase="info"))
    assert [c for c, _ in drained(qs[2])] == [0, 3]
    assert [c for c, _ in drained(qs[3])] == [0, 1, 2, 3]  # node/3 is in no group
    assert sender.applied["partition"] == 2


def test_delay_waits_for_the_clock() -> None:
    sender, _, qs, clock = rig([{"kind": "delay", "links": "*", "ms": 50}])
    make = MessageFactory("f1", "node/1")
    sender.publish(K.inbox(2, 1, "info"), make(Ping, cycle=0, phase="info"))
    assert qs[2].empty() and sender.pending() == 1
    clock.advance(0.049)
    sender.pump()
    assert qs[2].empty()
    clock.advance(0.002)
    assert sender.pump() == 1 and qs[2].qsize() == 1


def test_reorder_lets_the_next_message_overtake() -> None:
    sender, _, qs, _ = rig(
        [{"kind": "reorder", "links": "*", "probability": 1.0, "cycles": [0, 0]}]
    )
    make = MessageFactory("f1", "node/1")
    sender.publish(K.inbox(2, 1, "info"), make(Ping, cycle=0, phase="info"))
    sender.publish(K.inbox(2, 1, "info"), make(Ping, cycle=1, phase="info"))
    assert [c for c, _ in drained(qs[2])] == [1, 0]


def test_duplicate_sends_the_same_message_twice() -> None:
    sender, _, qs, _ = rig([{"kind": "duplicate", "links": "*", "probability": 1.0}])
    make = MessageFactory("f1", "node/1")
    sender.publish(K.inbox(2, 1, "info"), make(Ping, cycle=0, phase="info"))
    assert drained(qs[2]) == [(0, 0), (0, 0)]


def test_garbage_is_sent_at_its_rate_and_dropped_by_receivers() -> None:
    sender, rx, qs, clock = rig([{"kind": "garbage", "links": "*", "rate_hz": 100}], seed=3)
    make = MessageFactory("f1", "node/1")
    sender.publish(K.inbox(2, 1, "info"), make(Ping, cycle=0, phase="info"))
    clock.advance(1.0)
    sender.pump()
    assert sender.applied["garbage"] == 100
    assert sum(rx[2].stats.dropped.values()) == 100
    assert drained(qs[2]) == [(0, 0)]  # only the real message got through


def test_delay_on_the_real_clock_is_released_by_the_pump_thread() -> None:
    bus = InMemoryBus()
    sender = FaultyTransport(
        bus.transport("node/1", "f1"), parse_faults([{"kind": "delay", "ms": 20}]), 0
    )
    q = bus.transport("node/2", "f1").subscribe(K.inbox_expr(2))
    try:
        sender.publish(
            K.inbox(2, 1, "info"), MessageFactory("f1", "node/1")(Ping, cycle=0, phase="info")
        )
        assert q.get(timeout=10).msg.cycle == 0
    finally:
        sender.close()


def test_process_faults_are_orchestrator_actions() -> None:
    faults = parse_faults(
        [
            {"kind": "kill", "target": "node/5", "cycle": 10},
            {"kind": "pause", "target": "node/2", "cycles": [10, 30]},
            {"kind": "restart", "target": "node/5", "cycle": 30},
            {"kind": "drop", "links": "*", "probability": 0.5},
        ]
    )
    assert process_actions(faults, 10) == [("kill", "node/5"), ("pause", "node/2")]
    assert process_actions(faults, 30) == [("restart", "node/5")]
    assert process_actions(faults, 31) == [("resume", "node/2")]
    assert process_actions(faults, 5) == []


@pytest.mark.parametrize(
    ("item", "needle"),
    [
        ({"kind": "drop", "links": "*", "probability": 2}, "probability"),
        ({"kind": "drop", "links": "node/1", "probability": 0.1}, "links"),
        ({"kind": "delay", "links": "*", "ms": {"uniform": [5, 1]}}, "upper bound"),
        ({"kind": "partition", "groups": [["node/1"], ["node/1"]]}, "two groups"),
        ({"kind": "pause", "target": "node/2", "cycles": [5, 1]}, "cycles"),
        ({"kind": "explode", "target": "node/2"}, "kind"),
        ({"kind": "kill", "target": "node/2", "cycle": 1, "extra": 1}, "extra"),
    ],
)
def test_bad_fault_configs_name_the_problem(item: dict, needle: str) -> None:
    with pytest.raises(ValueError, match=r"faults\[0") as info:
        parse_faults([item])
    assert needle in str(info.value).lower() or needle in str(info.value)
