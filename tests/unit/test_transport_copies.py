"""A node's inbox drops a copy of the message it took last on a key before validating it
(runtime.md "Transport"); a duplicate on the wire (the same ``seq``) still reaches the
mailbox, which drops it as it always did."""

from __future__ import annotations

import pytest

from netguide.nodes import protocol as p
from netguide.nodes import wire as convert
from netguide.runtime.keys import Keys
from netguide.runtime.screen import ScreenedQueue
from netguide.runtime.transport import Copies, InMemoryBus, InMemoryTransport
from netguide.runtime.wire.messages import MessageFactory, Ping, encode

pytestmark = pytest.mark.timeout(60)

K = Keys("c1")


def _rig(copies: bool) -> tuple[InMemoryTransport, ScreenedQueue, InMemoryTransport]:
    bus = InMemoryBus()
    tx = bus.transport("node/1", "c1")
    rx = bus.transport("node/2", "c1")
    inbox = ScreenedQueue(lambda d: None, copies=copies)
    rx.subscribe(K.inbox_expr(2), inbox)
    return tx, inbox, rx


def test_a_copy_is_dropped_before_validation_and_a_wire_duplicate_is_not() -> None:
    tx, inbox, rx = _rig(copies=True)
    make = MessageFactory("c1", "node/1")
    key = K.inbox(2, 1, "select")
    sels = (p.Selection(robot=3, vertex=4, target=5, follow=None, priority=(1, 2)),)
    first = convert.selection_wire(sels, make, 6, 1)
    tx.publish(key, first)
    tx.publish(key, make.again(first))
    assert inbox.qsize() == 1 and rx.stats.dropped["copy"] == 1
    tx.publish_bytes(key, encode(first))  # the same seq: a duplicate
    assert inbox.qsize() == 2
    nxt = convert.selection_wire(sels, make, 6, 2)  # the next round: not a copy
    tx.publish(key, nxt)
    tx.publish(key, make.again(nxt))
    assert inbox.qsize() == 3 and rx.stats.dropped["copy"] == 2
    other = K.inbox(2, 1, "check")  # the same body on another key is its own message
    tx.publish(other, make(Ping, cycle=6, phase="check"))
    assert inbox.qsize() == 4


def test_without_copies_every_copy_reaches_the_sink() -> None:
    tx, inbox, rx = _rig(copies=False)
    make = MessageFactory("c1", "node/1")
    first = make(Ping, cycle=1, phase="select")
    tx.publish(K.inbox(2, 1, "select"), first)
    tx.publish(K.inbox(2, 1, "select"), make.again(first))
    assert inbox.qsize() == 2 and "copy" not in rx.stats.dropped


def test_copies_forget_at_their_limit() -> None:
    c = Copies(limit=2)
    body = {"kind": "ping", "seq": 1}
    assert not c.repeats("a", body) and c.repeats("a", {**body, "seq": 2})
    assert not c.repeats("b", body)
    assert not c.repeats("c", body)  # the limit: everything forgotten, then "c" kept
    assert not c.repeats("a", {**body, "seq": 3})


def test_a_copy_of_a_refused_message_is_screened_again() -> None:
    """A message the screen refuses (here: the first of a cycle not yet open) is forgotten, so
    its copy is screened on its own merits, not dropped as a copy."""
    bus = InMemoryBus()
    tx = bus.transport("node/1", "c1")
    rx = bus.transport("node/2", "c1")
    open_ = {"yes": False}
    inbox = ScreenedQueue(lambda d: None if open_["yes"] else "closed", copies=True)
    rx.subscribe(K.inbox_expr(2), inbox)
    make = MessageFactory("c1", "node/1")
    first = make(Ping, cycle=3, phase="select")
    tx.publish(K.inbox(2, 1, "select"), first)
    assert inbox.qsize() == 0 and inbox.rejected["closed"] == 1
    open_["yes"] = True
    tx.publish(K.inbox(2, 1, "select"), make.again(first))
    assert inbox.qsize() == 1 and "copy" not in rx.stats.dropped
