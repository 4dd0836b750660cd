"""The node shell's max-plus rounds (runtime.md "Max-plus rounds"): a neighbour whose batch
does not come is waited for once; after that its newest batch is taken when in, and the
other neighbours' rounds go on without waiting for it."""

from __future__ import annotations

import queue
from collections.abc import Mapping
from typing import Any

import pytest

from netguide.nodes.protocol import MaxPlusBatch
from netguide.nodes.shell import NodeShell
from netguide.nodes.shell_metrics import CycleLog
from netguide.runtime.deadlines import Mailbox, ManualClock, Pace
from netguide.runtime.transport import Delivery
from netguide.runtime.wire.messages import MaxPlus, MessageFactory

pytestmark = pytest.mark.timeout(30)


class Planner:
    """Stops after ``rounds`` calls of :meth:`on_maxplus`; remembers who it heard from."""

    def __init__(self, rounds: int) -> None:
        self.rounds = rounds
        self.heard: list[dict[int, int]] = []

    @property
    def maxplus_done(self) -> bool:
        return len(self.heard) >= self.rounds

    def on_maxplus(self, batches: Mapping[int, MaxPlusBatch]) -> dict[int, MaxPlusBatch]:
        self.heard.append({src: b.iteration for src, b in batches.items()})
        return {}

    def stop_maxplus(self) -> dict[int, MaxPlusBatch]:
        raise AssertionError("no cut-off in this test")


def batch(src: int, rnd: int) -> Delivery:
    make = MessageFactory("r", f"node/{src}")
    msg = make(MaxPlus, cycle=0, phase="maxplus", iteration=rnd, round=rnd, pairs=b"", values=b"")
    return Delivery("k", msg, 10)


def shell(planner: Planner, clock: ManualClock, inbox: queue.Queue[Delivery]) -> Any:
    """A node shell with just what its round loop uses (neighbours 1 and 2, nothing sent)."""
    s: Any = object.__new__(NodeShell)
    s.planner, s.clock, s.neighbours = planner, clock, (1, 2)
    s.box = Mailbox(inbox, clock)
    s.pace = Pace(0.1, 2.0)
    return s


def test_a_lost_batch_is_waited_for_once_then_the_newest_is_taken() -> None:
    clock = ManualClock()
    inbox: queue.Queue[Delivery] = queue.Queue()
    # node/2's batch of round 1 is lost; its round-2 batch comes late, with node/1's
    for d in (batch(1, 1), batch(1, 2), batch(2, 2), batch(1, 3)):
        inbox.put(d)
    planner = Planner(rounds=3)
    cyc = CycleLog()
    shell(planner, clock, inbox)._maxplus(cyc, 0, {}, opt_at=100.0, end=None)
    # round 1 without node/2; round 2 with its late batch; round 3 not waiting for it
    assert planner.heard == [{1: 1}, {1: 2, 2: 2}, {1: 3}]
    assert clock.now() == pytest.approx(0.1)  # one wait, of the pace's floor
    assert cyc.misses["maxplus"] == 1


def test_no_loss_no_wait_and_no_miss() -> None:
    clock = ManualClock()
    inbox: queue.Queue[Delivery] = queue.Queue()
    for rnd in (1, 2):
        inbox.put(batch(2, rnd))
        inbox.put(batch(1, rnd))
    planner = Planner(rounds=2)
    cyc = CycleLog()
    shell(planner, clock, inbox)._maxplus(cyc, 0, {}, opt_at=100.0, end=None)
    assert planner.heard == [{1: 1, 2: 1}, {1: 2, 2: 2}]
    assert clock.now() == 0.0 and cyc.misses["maxplus"] == 0
