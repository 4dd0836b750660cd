"""The transport interface and its in-memory twin (the Zenoh one: :mod:`netguide.runtime.zenoh_transport`).

A process talks to the deployment only through a :class:`Transport`:

- ``publish(key, msg)`` encodes and sends one message (a publisher is declared once per key
  and kept; Zenoh publishers use congestion control BLOCK);
- ``subscribe(key_expr, sink=None)`` returns a :class:`queue.Queue` that receives a
  :class:`Delivery` ``(key, msg, size)`` per valid message. The subscriber callback only
  decodes and enqueues (it never blocks and never calls Zenoh); invalid payloads are dropped
  and counted in :attr:`Transport.stats` by cause (``oversized``, ``msgpack``, ``schema``, ...,
  ``run`` for a message of another deployment, ``overflow`` for a full bounded sink);
- ``declare_token(key)`` / ``subscribe_liveliness(key_expr)`` for liveliness: a
  :class:`LivelinessEvent` ``(key, alive)`` per token appearing or vanishing;
- ``close()`` releases everything (idempotent).

Waiting with a deadline is the caller's business (:mod:`netguide.runtime.deadlines`), with
``queue.get(timeout=...)``. Key expressions follow Zenoh: chunks separated by ``/``, ``*``
matches exactly one chunk, ``**`` any number (zero included); wildcards never match a chunk
starting with ``@`` (so ``**`` does not see liveliness keys). :func:`key_expr_intersects`
implements that for the in-memory twin, :class:`InMemoryTransport`, whose :class:`InMemoryBus`
delivers synchronously in the publisher's thread.
"""

from __future__ import annotations

import logging
import queue
import threading
from abc import ABC, abstractmethod
from collections import Counter
from dataclasses import dataclass, field
from functools import cache, lru_cache
from typing import Any, NamedTuple, Protocol

from netguide.runtime.wire.messages import (
    MAX_MESSAGE_BYTES,
    DecodeError,
    Envelope,
    Prepared,
    encode,
    unpack,
    validate,
)

__all__ = [
    "Delivery",
    "InMemoryBus",
    "InMemoryTransport",
    "LivelinessEvent",
    "Token",
    "Transport",
    "TransportStats",
    "key_expr_intersects",
]

log = logging.getLogger(__name__)


class Delivery(NamedTuple):
    """One received message: the concrete key, the decoded message, its size in bytes."""

    key: str
    msg: Envelope
    size: int


class LivelinessEvent(NamedTuple):
    """A liveliness token ``key`` appeared (``alive``) or vanished."""

    key: str
    alive: bool


class Token(Protocol):
    def undeclare(self) -> None: ...


@dataclass
class TransportStats:
    """Counters of one transport, safe to update from callback threads.

    ``sent``/``sent_bytes``/``received``/``received_bytes`` are keyed by message phase,
    ``dropped`` by cause.
    """

    sent: Counter[str] = field(default_factory=Counter)
    sent_bytes: Counter[str] = field(default_factory=Counter)
    received: Counter[str] = field(default_factory=Counter)
    received_bytes: Counter[str] = field(default_factory=Counter)
    dropped: Counter[str] = field(default_factory=Counter)
    _lock: threading.Lock = field(default_factory=threading.Lock, repr=False, compare=False)

    def count_sent(self, phase: str, size: int) -> None:
        with self._lock:
            self.sent[phase] += 1
            self.sent_bytes[phase] += size

    def count_received(self, phase: str, size: int) -> None:
        with self._lock:
            self.received[phase] += 1
            self.received_bytes[phase] += size

    def count_drop(self, cause: str) -> None:
        with self._lock:
            self.dropped[cause] += 1

    def snapshot(self) -> dict[str, dict[str, int]]:
        """A copy of every counter, as plain dicts."""
        with self._lock:
            return {
                "sent": dict(self.sent),
                "sent_bytes": dict(self.sent_bytes),
                "received": dict(self.received),
                "received_bytes": dict(self.received_bytes),
                "dropped": dict(self.dropped),
            }


class Copies:
    """A sink's memory of the last message on each key, to recognise a copy (a message its
    sender sent again with a ``seq`` of its own: navigate.md "Repeated messages") before it
    is validated. A copy is the same map but for ``seq``; what the first one was, was already
    validated, screened and delivered, so dropping the copy loses nothing. A message with the
    same ``seq`` (a duplicate on the wire) is not a copy here: the mailbox drops it, as it
    always did. Keys are remembered up to ``limit``, then forgotten all at once (a forgotten
    key only costs a copy its validation). Safe to use from several callback threads."""

    def __init__(self, limit: int = 4096) -> None:
        self.limit = limit
        self._last: dict[str, tuple[object, dict[Any, Any]]] = {}
        self._lock = threading.Lock()

    def repeats(self, key: str, obj: dict[Any, Any]) -> bool:
        """Whether ``obj`` is a copy of the last map on ``key``; if not, it is the last now."""
        seq = obj.get("seq")
        body = {k: v for k, v in obj.items() if k != "seq"}
        with self._lock:
            last = self._last.get(key)
            if last is not None and last[0] != seq and last[1] == body:
                return True
            if len(self._last) >= self.limit:
                self._last.clear()
            self._last[key] = (seq, body)
        return False

    def forget(self, key: str) -> None:
        """The last message on ``key`` was refused after all (a screen): its copy is not one."""
        with self._lock:
            self._last.pop(key, None)


class Transport(ABC):
    """How a process sends and receives messages (see the module docstring).

    ``name`` is the process name (``node/3``); ``run``, when given, makes the transport drop
    (cause ``run``) any message whose envelope names another deployment.
    """

    def __init__(self, name: str, run: str | None = None, max_bytes: int = MAX_MESSAGE_BYTES):
        self.name = name
        self.run = run
        self.max_bytes = max_bytes
        self.stats = TransportStats()

    # -- to implement ------------------------------------------------------------------------
    @abstractmethod
    def declare_publisher(self, key: str) -> None:
        """Declare the publisher of ``key`` now (``publish`` does it on first use)."""

    @abstractmethod
    def wait_matching(self, key: str, timeout: float) -> bool:
        """Declare the publisher of ``key`` and wait until at least one subscriber matches it
        (so a first message is not sent into the void); False on timeout. A subscriber that
        declared its liveliness token after its subscriptions is matched once the token is
        seen, so this is needed only between peers that do not watch each other's tokens."""

    @abstractmethod
    def publish_bytes(self, key: str, payload: bytes) -> None:
        """Send raw bytes on ``key`` (fault injection and tests; not counted as sent)."""

    @abstractmethod
    def subscribe(
        self, key_expr: str, sink: queue.Queue[Delivery] | None = None
    ) -> queue.Queue[Delivery]:
        """Deliver every valid message on keys matching ``key_expr`` into ``sink`` (a new
        unbounded queue if ``None``), which is returned. Several subscriptions may share one
        sink."""

    def unsubscribe(self, key_expr: str, sink: queue.Queue[Delivery]) -> bool:
        """Undeclare the subscription of ``key_expr`` into ``sink``; False if there was none."""
        raise NotImplementedError(f"{type(self).__name__} cannot unsubscribe")

    @abstractmethod
    def declare_token(self, key: str) -> Token:
        """Declare a liveliness token on ``key`` (undeclared on ``close``)."""

    @abstractmethod
    def subscribe_liveliness(
        self,
        key_expr: str,
        sink: queue.Queue[LivelinessEvent] | None = None,
        history: bool = True,
    ) -> queue.Queue[LivelinessEvent]:
        """Liveliness changes on ``key_expr``; ``history`` first reports the live tokens."""

    @abstractmethod
    def close(self) -> None:
        """Undeclare everything and close the session (idempotent)."""

    # -- shared ------------------------------------------------------------------------------
    def encode_checked(self, key: str, msg: Envelope | Prepared) -> bytes:
        """``msg`` encoded, refused (``ValueError``) when larger than ``max_bytes``."""
        payload = encode(msg)
        if len(payload) > self.max_bytes:
            raise ValueError(
                f"{self.name}: {msg.kind} message of {len(payload)} bytes on {key} exceeds "
                f"the {self.max_bytes}-byte limit"
            )
        return payload

    def publish(self, key: str, msg: Envelope | Prepared) -> int:
        """Encode and send ``msg`` on ``key``; return its size in bytes."""
        payload = self.encode_checked(key, msg)
        self._send(key, payload)
        self.stats.count_sent(msg.phase, len(payload))
        return len(payload)

    def _send(self, key: str, payload: bytes) -> None:
        self.publish_bytes(key, payload)

    def _deliver(self, key: str, payload: bytes, sink: queue.Queue[Delivery]) -> None:
        """Decode ``payload`` and enqueue it; count and drop it if invalid. Never raises. A
        sink with :class:`Copies` has a copy of the message it got last on ``key`` dropped
        before validation (cause ``copy``)."""
        copies = getattr(sink, "copies", None)
        try:
            obj = unpack(payload, self.max_bytes)
            if isinstance(copies, Copies) and copies.repeats(key, obj):
                self.stats.count_drop("copy")
                return
            msg = validate(obj)
        except DecodeError as err:
            self.stats.count_drop(err.cause)
            log.debug("%s: dropped a payload on %s: %s", self.name, key, err)
            return
        if self.run is not None and msg.run != self.run:
            self.stats.count_drop("run")
            return
        try:
            sink.put_nowait(Delivery(key, msg, len(payload)))
        except queue.Full:
            self.stats.count_drop("overflow")
            return
        self.stats.count_received(msg.phase, len(payload))

    def __enter__(self) -> Transport:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()


# -- key expressions -------------------------------------------------------------------------


def _check_expr(expr: str) -> tuple[str, ...]:
    chunks = tuple(expr.split("/"))
    for c in chunks:
        if not c:
            raise ValueError(f"key expression {expr!r} has an empty chunk")
        if c not in ("*", "**") and ("*" in c or "$" in c or "?" in c or "#" in c):
            raise ValueError(f"key expression {expr!r}: chunk {c!r} is not supported")
    return chunks


def _wild_ok(c: str) -> bool:
    return not c.startswith("@")


@lru_cache(maxsize=4096)
def key_expr_intersects(a: str, b: str) -> bool:
    """Whether some concrete key matches both expressions (Zenoh's ``*``/``**`` semantics)."""
    ca, cb = _check_expr(a), _check_expr(b)

    @cache
    def go(i: int, j: int) -> bool:
        if i == len(ca) and j == len(cb):
            return True
        if i < len(ca) and ca[i] == "**":
            if go(i + 1, j):
                return True
            return j < len(cb) and (cb[j] == "**" or _wild_ok(cb[j])) and go(i, j + 1)
        if j < len(cb) and cb[j] == "**":
            if go(i, j + 1):
                return True
            return i < len(ca) and _wild_ok(ca[i]) and go(i + 1, j)
        if i == len(ca) or j == len(cb):
            return False
        x, y = ca[i], cb[j]
        if x == "*" and y == "*":
            ok = True
        elif x == "*":
            ok = _wild_ok(y)
        elif y == "*":
            ok = _wild_ok(x)
        else:
            ok = x == y
        return ok and go(i + 1, j + 1)

    return go(0, 0)


# -- in-memory twin --------------------------------------------------------------------------


class _MemToken:
    def __init__(self, bus: InMemoryBus, key: str, owner: InMemoryTransport) -> None:
        self._bus, self.key, self._owner, self._live = bus, key, owner, True

    def undeclare(self) -> None:
        if self._live:
            self._live = False
            self._bus._token_gone(self)


class InMemoryBus:
    """An in-process stand-in for a router: every :class:`InMemoryTransport` made from one
    bus sees the others' messages and tokens, with Zenoh's key-expression matching."""

    def __init__(self) -> None:
        self._lock = threading.RLock()
        self._subs: list[tuple[str, InMemoryTransport, queue.Queue[Delivery]]] = []
        self._lsubs: list[tuple[str, InMemoryTransport, queue.Queue[LivelinessEvent]]] = []
        self._tokens: list[_MemToken] = []

    def transport(self, name: str, run: str | None = None) -> InMemoryTransport:
        return InMemoryTransport(self, name, run)

    def _publish(self, key: str, payload: bytes) -> None:
        _check_expr(key)
        with self._lock:
            targets = [(t, s) for e, t, s in self._subs if key_expr_intersects(e, key)]
        for transport, sink in targets:
            transport._deliver(key, payload, sink)

    def _has_subscriber(self, key: str) -> bool:
        with self._lock:
            return any(key_expr_intersects(e, key) for e, _, _ in self._subs)

    def _subscribe(self, expr: str, owner: InMemoryTransport, sink: queue.Queue[Delivery]) -> None:
        _check_expr(expr)
        with self._lock:
            self._subs.append((expr, owner, sink))

    def _unsubscribe(
        self, expr: str, owner: InMemoryTransport, sink: queue.Queue[Delivery]
    ) -> bool:
        with self._lock:
            for k, (e, t, s) in enumerate(self._subs):
                if e == expr and t is owner and s is sink:
                    del self._subs[k]
                    return True
        return False

    def _declare_token(self, key: str, owner: InMemoryTransport) -> _MemToken:
        _check_expr(key)
        token = _MemToken(self, key, owner)
        with self._lock:
            self._tokens.append(token)
            sinks = [s for e, _, s in self._lsubs if key_expr_intersects(e, key)]
        for s in sinks:
            s.put_nowait(LivelinessEvent(key, True))
        return token

    def _token_gone(self, token: _MemToken) -> None:
        with self._lock:
            self._tokens.remove(token)
            sinks = [s for e, _, s in self._lsubs if key_expr_intersects(e, token.key)]
        for s in sinks:
            s.put_nowait(LivelinessEvent(token.key, False))

    def _subscribe_liveliness(
        self,
        expr: str,
        owner: InMemoryTransport,
        sink: queue.Queue[LivelinessEvent],
        history: bool,
    ) -> None:
        _check_expr(expr)
        with self._lock:
            self._lsubs.append((expr, owner, sink))
            live = [t.key for t in self._tokens if key_expr_intersects(expr, t.key)]
        if history:
            for key in live:
                sink.put_nowait(LivelinessEvent(key, True))

    def _detach(self, owner: InMemoryTransport) -> None:
        with self._lock:
            self._subs = [x for x in self._subs if x[1] is not owner]
            self._lsubs = [x for x in self._lsubs if x[1] is not owner]
            mine = [t for t in self._tokens if t._owner is owner]
        for t in mine:
            t.undeclare()


class InMemoryTransport(Transport):
    """A :class:`Transport` on an :class:`InMemoryBus` (unit tests; no Zenoh session).

    Messages go through the same codec as on the wire, so sizes, limits and drops behave the
    same; delivery is synchronous and in publish order.
    """

    def __init__(self, bus: InMemoryBus, name: str, run: str | None = None) -> None:
        super().__init__(name, run)
        self.bus = bus
        self._declared: set[str] = set()
        self._closed = False

    def _live(self) -> None:
        if self._closed:
            raise RuntimeError(f"transport {self.name} is closed")

    def declare_publisher(self, key: str) -> None:
        self._live()
        _check_expr(key)
        self._declared.add(key)

    def wait_matching(self, key: str, timeout: float) -> bool:
        self.declare_publisher(key)
        return self.bus._has_subscriber(key)

    def publish_bytes(self, key: str, payload: bytes) -> None:
        self._live()
        if key not in self._declared:
            self.declare_publisher(key)
        self.bus._publish(key, bytes(payload))

    def subscribe(
        self, key_expr: str, sink: queue.Queue[Delivery] | None = None
    ) -> queue.Queue[Delivery]:
        self._live()
        q: queue.Queue[Delivery] = queue.Queue() if sink is None else sink
        self.bus._subscribe(key_expr, self, q)
        return q

    def unsubscribe(self, key_expr: str, sink: queue.Queue[Delivery]) -> bool:
        self._live()
        return self.bus._unsubscribe(key_expr, self, sink)

    def declare_token(self, key: str) -> Token:
        self._live()
        return self.bus._declare_token(key, self)

    def subscribe_liveliness(
        self,
        key_expr: str,
        sink: queue.Queue[LivelinessEvent] | None = None,
        history: bool = True,
    ) -> queue.Queue[LivelinessEvent]:
        self._live()
        q: queue.Queue[LivelinessEvent] = queue.Queue() if sink is None else sink
        self.bus._subscribe_liveliness(key_expr, self, q, history)
        return q

    def close(self) -> None:
        if not self._closed:
            self._closed = True
            self.bus._detach(self)
