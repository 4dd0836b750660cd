"""Clocks, deadlines and the phase mailbox (anytime: what arrived, plus a miss flag)."""

from __future__ import annotations

import queue

import pytest

from netguide.runtime.deadlines import Deadline, Mailbox, ManualClock, MonotonicClock, Pace, drain
from netguide.runtime.transport import Delivery
from netguide.runtime.wire.messages import Envelope, MaxPlus, MessageFactory, Ping, Selection

pytestmark = pytest.mark.timeout(30)


def deliver(q: queue.Queue[Delivery], msg: Envelope) -> None:
    q.put(Delivery("k", msg, 10))


def ping(src: str, cycle: int, phase: str, seq: int = 0) -> Ping:
    return Ping(run="r", src=src, cycle=cycle, phase=phase, seq=seq)


def test_manual_clock_jumps_to_the_deadline_when_nothing_comes() -> None:
    clock = ManualClock(100.0)
    q: queue.Queue[Delivery] = queue.Queue()
    deliver(q, ping("node/1", 0, "info"))
    dl = Deadline.after(clock, 0.5)
    got = drain(q, dl, lambda items: len(items) >= 2)
    assert got.missed and len(got.items) == 1
    assert clock.now() == pytest.approx(100.5)
    with pytest.raises(ValueError):
        clock.advance(-1)


def test_drain_stops_as_soon_as_done() -> None:
    clock = ManualClock()
    q: queue.Queue[Delivery] = queue.Queue()
    for i in range(3):
        deliver(q, ping(f"node/{i}", 0, "info"))
    got = drain(q, Deadline.after(clock, 1.0), lambda items: len(items) >= 2)
    assert not got.missed and len(got.items) == 2 and q.qsize() == 1
    assert clock.now() == 0.0


def test_drain_takes_queued_items_after_the_deadline() -> None:
    clock = ManualClock(5.0)
    q: queue.Queue[Delivery] = queue.Queue()
    deliver(q, ping("node/1", 0, "info"))
    got = drain(q, Deadline(clock, 1.0), lambda items: len(items) >= 1)
    assert not got.missed and len(got.items) == 1


def test_real_clock_deadline_flags_a_miss() -> None:
    q: queue.Queue[Delivery] = queue.Queue()
    got = drain(q, Deadline.after(MonotonicClock(), 0.01), lambda items: bool(items))
    assert got.missed and got.items == []


def test_mailbox_collects_keeps_and_drops() -> None:
    clock = ManualClock()
    q: queue.Queue[Delivery] = queue.Queue()
    box = Mailbox(q, clock)
    deliver(q, ping("node/1", 4, "candidates"))  # early: next phase
    deliver(q, ping("node/2", 5, "info"))  # early: next cycle
    deliver(q, ping("node/1", 3, "info"))  # stale
    deliver(q, ping("node/1", 4, "info", seq=1))
    deliver(q, ping("node/1", 4, "info", seq=1))  # the same message twice
    deliver(q, ping("node/1", 4, "info", seq=2))  # a copy the sender sent again
    deliver(q, ping("node/9", 4, "info"))  # not a neighbour
    got = box.collect(4, "info", {"node/1", "node/2"}, Deadline.after(clock, 0.2))
    assert set(got.messages) == {"node/1"} and got.messages["node/1"].seq == 1
    assert got.missing == {"node/2"} and got.missed
    assert box.dropped == {"stale": 1, "duplicate": 1, "repeat": 1, "unexpected": 1}
    later = box.collect(4, "candidates", {"node/1"}, Deadline.after(clock, 0.2))
    assert set(later.messages) == {"node/1"} and not later.missed
    nxt = box.collect(5, "info", {"node/2"}, Deadline.after(clock, 0.2))
    assert set(nxt.messages) == {"node/2"} and not nxt.missed


def test_mailbox_where_selects_an_iteration() -> None:
    clock = ManualClock()
    q: queue.Queue[Delivery] = queue.Queue()
    box = Mailbox(q, clock)
    make = MessageFactory("r", "node/1")
    for it in (2, 1):
        deliver(q, make(MaxPlus, cycle=0, phase="maxplus", iteration=it, pairs=b"", values=b""))

    def at(i: int):
        return lambda m: isinstance(m, MaxPlus) and m.iteration == i

    first = box.collect(0, "maxplus", {"node/1"}, Deadline.after(clock, 0.1), where=at(1))
    second = box.collect(0, "maxplus", {"node/1"}, Deadline.after(clock, 0.1), where=at(2))
    assert first.messages["node/1"].iteration == 1  # type: ignore[attr-defined]
    assert second.messages["node/1"].iteration == 2  # type: ignore[attr-defined]
    assert not first.missed and not second.missed


def test_mailbox_drops_a_copy_of_an_earlier_round() -> None:
    """Selection rounds (navigate.md "Progress"): round 2 is waited for; a copy of round 1
    that comes in the meantime is dropped as a repeat, not kept for later."""
    clock = ManualClock()
    q: queue.Queue[Delivery] = queue.Queue()
    box = Mailbox(q, clock)
    make = MessageFactory("r", "node/1")
    first = make(Selection, cycle=0, phase="select", round=1)
    deliver(q, first)

    def this(k: int):
        return lambda m: m.round == k

    def before(k: int):
        return lambda m: m.round < k

    one = box.collect(0, "select", {"node/1"}, Deadline.after(clock, 0.1), where=this(1))
    assert one.messages["node/1"].round == 1  # type: ignore[attr-defined]
    deliver(q, make.again(first))
    deliver(q, make(Selection, cycle=0, phase="select", round=2))
    two = box.collect(
        0, "select", {"node/1"}, Deadline.after(clock, 0.1), where=this(2), past=before(2)
    )
    assert two.messages["node/1"].round == 2  # type: ignore[attr-defined]
    assert box.dropped["repeat"] == 1 and not box._kept


def test_nothing_expected_is_not_a_miss() -> None:
    clock = ManualClock()
    box = Mailbox(queue.Queue(), clock)
    got = box.collect(0, "info", set(), Deadline.after(clock, 1.0))
    assert not got.missed and got.messages == {} and clock.now() == 0.0


def test_mailbox_a_repeat_after_its_phase_is_a_repeat_not_kept_nor_stale() -> None:
    """A copy that comes once its phase was collected (navigate.md "Repeated messages") is
    dropped as a repeat at once, in its cycle or the next, and is never taken twice."""
    clock = ManualClock()
    q: queue.Queue[Delivery] = queue.Queue()
    box = Mailbox(q, clock)
    deliver(q, ping("node/1", 4, "select", seq=1))
    got = box.collect(4, "select", {"node/1"}, Deadline.after(clock, 0.2))
    assert got.messages["node/1"].seq == 1
    deliver(q, ping("node/1", 4, "select", seq=2))  # the copy, during the next phase
    deliver(q, ping("node/1", 4, "check", seq=3))
    later = box.collect(4, "check", {"node/1"}, Deadline.after(clock, 0.2))
    assert later.messages["node/1"].seq == 3
    deliver(q, ping("node/1", 4, "check", seq=4))  # the copy, in the next cycle
    deliver(q, ping("node/1", 5, "select", seq=5))
    nxt = box.collect(5, "select", {"node/1"}, Deadline.after(clock, 0.2))
    assert nxt.messages["node/1"].seq == 5
    assert box.dropped == {"repeat": 2}


def test_mailbox_takes_the_newest_of_a_sender_it_does_not_wait_for() -> None:
    clock = ManualClock()
    q: queue.Queue[Delivery] = queue.Queue()
    box = Mailbox(q, clock)
    late = MessageFactory("r", "node/2")
    on_time = MessageFactory("r", "node/1")
    for rnd in (3, 4):  # a lagging neighbour's rounds 3 and 4, then one from the future
        deliver(
            q,
            late(
                MaxPlus, cycle=0, phase="maxplus", iteration=rnd, round=rnd, pairs=b"", values=b""
            ),
        )
    deliver(q, late(MaxPlus, cycle=0, phase="maxplus", iteration=9, round=9, pairs=b"", values=b""))

    def up_to(rnd: int):
        return lambda m: isinstance(m, MaxPlus) and m.round <= rnd

    # nothing from the neighbour waited for: a miss, but the lagging one's newest is in
    got = box.collect(
        0, "maxplus", {"node/1"}, Deadline.after(clock, 0.1), where=up_to(5), newest={"node/2"}
    )
    assert got.missed and got.missing == {"node/1"}
    assert got.messages["node/2"].round == 4  # type: ignore[attr-defined]
    assert clock.now() == pytest.approx(0.1)  # waited once, for node/1 only
    deliver(
        q, on_time(MaxPlus, cycle=0, phase="maxplus", iteration=5, round=5, pairs=b"", values=b"")
    )
    again = box.collect(
        0, "maxplus", {"node/1"}, Deadline.after(clock, 0.1), where=up_to(9), newest={"node/2"}
    )
    assert not again.missed and clock.now() == pytest.approx(0.1)  # no wait: node/1 was in
    assert again.messages["node/2"].round == 9  # type: ignore[attr-defined]
    # nothing new from the lagging sender: not waited for, not a miss
    last = box.collect(0, "maxplus", set(), Deadline.after(clock, 0.1), newest={"node/2"})
    assert not last.missed and last.messages == {} and clock.now() == pytest.approx(0.1)
    assert box.dropped["duplicate"] == 0


def test_pace_follows_the_waits_between_its_floor_and_cap() -> None:
    pace = Pace(0.05, 1.0)
    assert pace.bound() == 0.05  # nothing measured yet
    for w in (0.001, 0.002, 0.003):
        pace.record(w)
    assert pace.bound() == 0.05  # quick waits: the floor
    for _ in range(30):
        pace.record(0.1)
    assert pace.bound() == pytest.approx(0.3)  # three times the 90th percentile
    for _ in range(64):
        pace.record(5.0)
    assert pace.bound() == 1.0
    with pytest.raises(ValueError):
        Pace(0.0, 1.0)
