"""The :class:`~netguide.runtime.transport.Transport` on a Zenoh session (runtime.md, "Transport").

Puts go through the session on declared key expressions, with congestion control BLOCK (no
standing Zenoh publishers: see :meth:`ZenohTransport._keyexpr`); the subscriber callbacks only
decode and enqueue.
"""

from __future__ import annotations

import logging
import queue
import threading
import time
from collections.abc import Callable
from typing import Any

from netguide.runtime.session import Router, SessionSpec
from netguide.runtime.transport import Delivery, LivelinessEvent, Token, Transport

log = logging.getLogger(__name__)


class ZenohTransport(Transport):
    """A :class:`Transport` on a Zenoh session.

    Build it with :meth:`open` (a new session from a :class:`~netguide.runtime.session.SessionSpec`,
    closed with the transport) or around an existing session (``owns_session=False``: the
    router's own session in the orchestrator).
    """

    def __init__(
        self,
        session: Any,
        name: str,
        run: str | None = None,
        *,
        owns_session: bool = True,
        express: bool = False,
    ) -> None:
        super().__init__(name, run)
        import zenoh

        self._zenoh = zenoh
        self.session = session
        self._owns = owns_session
        self._express = express
        self._lock = threading.Lock()
        self._keyexprs: dict[str, Any] = {}
        self._entities: list[Any] = []
        self._subs: dict[tuple[str, int], list[Any]] = {}
        self._closed = False

    @classmethod
    def on_router(
        cls, router: Router, name: str = "orchestrator/0", run: str | None = None
    ) -> ZenohTransport:
        """A transport on the router's own session (closing it leaves the router running)."""
        return cls(router.session, name, run, owns_session=False)

    @classmethod
    def open(
        cls, spec: SessionSpec, name: str, run: str | None = None, **kw: Any
    ) -> ZenohTransport:
        """Open a session from ``spec`` and wrap it (the session closes with the transport)."""
        return cls(spec.open(), name, run, owns_session=True, **kw)

    def _live(self) -> None:
        if self._closed:
            raise RuntimeError(f"transport {self.name} is closed")

    def _keyexpr(self, key: str) -> Any:
        """The declared key expression of ``key`` (wire-optimised, declared once).

        Publishing does not declare a Zenoh publisher: a publisher of a client session is a
        standing *interest* in the router, which the router matches against every subscriber
        declared afterwards, and every new interest against every subscriber declared before.
        With hundreds of processes declaring both at start-up that matching is quadratic and
        stalls the router (docs/runtime.md "Scale on one host"). A put through the session
        always reaches the router, which routes it to the subscribers it has."""
        ke = self._keyexprs.get(key)
        if ke is None:
            with self._lock:
                self._live()
                ke = self._keyexprs.get(key)
                if ke is None:
                    ke = self._keyexprs[key] = self.session.declare_keyexpr(key)
        return ke

    def declare_publisher(self, key: str) -> None:
        self._keyexpr(key)

    def wait_matching(self, key: str, timeout: float) -> bool:
        """Whether a subscriber matches ``key`` within ``timeout``: a publisher declared for
        the wait only (its interest goes with it)."""
        with self._lock:
            self._live()
            pub = self.session.declare_publisher(key)
        changes: queue.Queue[bool] = queue.Queue()

        def on_change(status: Any) -> None:
            changes.put_nowait(bool(status.matching))

        listener = pub.declare_matching_listener(on_change)
        try:
            if pub.matching_status.matching:
                return True
            end = time.monotonic() + timeout
            while True:
                left = end - time.monotonic()
                if left <= 0:
                    return bool(pub.matching_status.matching)
                try:
                    if changes.get(timeout=left):
                        return True
                except queue.Empty:
                    continue
        finally:
            listener.undeclare()
            pub.undeclare()

    def publish_bytes(self, key: str, payload: bytes) -> None:
        self._live()
        self.session.put(
            self._keyexpr(key),
            bytes(payload),
            congestion_control=self._zenoh.CongestionControl.BLOCK,
            express=self._express,
        )

    def _callback(self, sink: queue.Queue[Delivery]) -> Callable[[Any], None]:
        def on_sample(sample: Any) -> None:
            # runs on a Zenoh thread: decode and enqueue only
            try:
                key = str(sample.key_expr)
                payload = sample.payload.to_bytes()
            except Exception:  # a callback must never raise into Zenoh
                self.stats.count_drop("internal")
                log.exception("%s: unreadable sample", self.name)
                return
            self._deliver(key, payload, sink)

        return on_sample

    def subscribe(
        self, key_expr: str, sink: queue.Queue[Delivery] | None = None
    ) -> queue.Queue[Delivery]:
        q: queue.Queue[Delivery] = queue.Queue() if sink is None else sink
        with self._lock:
            self._live()
            sub = self.session.declare_subscriber(key_expr, self._callback(q))
            self._entities.append(sub)
            self._subs.setdefault((key_expr, id(q)), []).append(sub)
        return q

    def unsubscribe(self, key_expr: str, sink: queue.Queue[Delivery]) -> bool:
        with self._lock:
            self._live()
            subs = self._subs.get((key_expr, id(sink)))
            if not subs:
                return False
            sub = subs.pop()
            if not subs:
                del self._subs[(key_expr, id(sink))]
            self._entities.remove(sub)
        sub.undeclare()
        return True

    def declare_token(self, key: str) -> Token:
        with self._lock:
            self._live()
            token = self.session.liveliness().declare_token(key)
            self._entities.append(token)
        return token

    def subscribe_liveliness(
        self,
        key_expr: str,
        sink: queue.Queue[LivelinessEvent] | None = None,
        history: bool = True,
    ) -> queue.Queue[LivelinessEvent]:
        q: queue.Queue[LivelinessEvent] = queue.Queue() if sink is None else sink
        put_kind = self._zenoh.SampleKind.PUT

        def on_change(sample: Any) -> None:
            try:
                q.put_nowait(LivelinessEvent(str(sample.key_expr), sample.kind == put_kind))
            except Exception:  # a callback must never raise into Zenoh
                log.exception("%s: unreadable liveliness sample", self.name)

        with self._lock:
            self._live()
            sub = self.session.liveliness().declare_subscriber(key_expr, on_change, history=history)
            self._entities.append(sub)
        return q

    def close(self) -> None:
        with self._lock:
            if self._closed:
                return
            self._closed = True
            entities = list(self._entities)
            keyexprs = list(self._keyexprs.values())
            self._keyexprs.clear()
            self._entities.clear()
            self._subs.clear()
        for e in reversed(entities):
            try:
                e.undeclare()
            except self._zenoh.ZError as err:  # already gone with a closed session
                log.debug("%s: undeclare: %s", self.name, err)
        for ke in keyexprs:
            try:
                self.session.undeclare(ke)
            except self._zenoh.ZError as err:
                log.debug("%s: undeclare key: %s", self.name, err)
        if self._owns and not self.session.is_closed():
            self.session.close()
