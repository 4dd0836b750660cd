"""Clocks and phase deadlines (runtime.md, "Cycles and deadlines").

A phase waits for the messages it expects until its deadline, then goes on with what it has
(anytime). The waiting is ``queue.get(timeout=remaining)``, done through the clock, so that the
same shell code runs on the real monotonic clock (:class:`MonotonicClock`) and on a manual one
(:class:`ManualClock`, for tests: when nothing is queued, waiting makes the time jump to the
deadline at once, like a discrete-event simulation, instead of blocking).

:class:`Deadline` is a point in time on a clock; :func:`drain` takes items off a queue until a
predicate says the expected ones are in or the deadline passes; :class:`Mailbox` adds what a
phase needs on top: messages of the current cycle and phase are collected (first one per
sender), those of a later phase or cycle are kept for later, stale ones are dropped and
counted.
"""

from __future__ import annotations

import queue
import statistics
import threading
import time
from collections import Counter, deque
from collections.abc import Callable, Collection
from dataclasses import dataclass, field
from typing import Protocol, TypeVar

from netguide.runtime.transport import Delivery
from netguide.runtime.wire.messages import Envelope

T = TypeVar("T")


class Clock(Protocol):
    """Seconds on a monotonic time line, and a queue wait measured on it."""

    def now(self) -> float: ...

    def get(self, q: queue.Queue[T], timeout: float) -> T:
        """Take an item from ``q`` waiting at most ``timeout`` seconds of this clock's time;
        raise :class:`queue.Empty` when none came."""
        ...


class MonotonicClock:
    """The real clock: :func:`time.monotonic` and a blocking ``get(timeout=...)``."""

    def now(self) -> float:
        return time.monotonic()

    def get(self, q: queue.Queue[T], timeout: float) -> T:
        return q.get(timeout=max(0.0, timeout))


class ManualClock:
    """A clock that moves only when told (or when a wait finds nothing to take)."""

    def __init__(self, start: float = 0.0) -> None:
        self._t = start
        self._lock = threading.Lock()

    def now(self) -> float:
        with self._lock:
            return self._t

    def advance(self, seconds: float) -> None:
        if seconds < 0:
            raise ValueError(f"a clock does not go back ({seconds} s)")
        with self._lock:
            self._t += seconds

    def set(self, t: float) -> None:
        with self._lock:
            if t < self._t:
                raise ValueError(f"a clock does not go back ({t} < {self._t})")
            self._t = t

    def get(self, q: queue.Queue[T], timeout: float) -> T:
        try:
            return q.get_nowait()
        except queue.Empty:
            self.advance(max(0.0, timeout))
            raise


@dataclass(frozen=True)
class Deadline:
    """The instant ``at`` on ``clock``."""

    clock: Clock
    at: float

    @classmethod
    def after(cls, clock: Clock, seconds: float) -> Deadline:
        return cls(clock, clock.now() + seconds)

    def remaining(self) -> float:
        return max(0.0, self.at - self.clock.now())

    def expired(self) -> bool:
        return self.clock.now() >= self.at


@dataclass
class Drained:
    """What :func:`drain` got: ``items`` in arrival order; ``missed`` when the deadline
    passed before ``done`` held."""

    items: list[Delivery]
    missed: bool


def drain(
    q: queue.Queue[Delivery],
    deadline: Deadline,
    done: Callable[[list[Delivery]], bool],
) -> Drained:
    """Take deliveries off ``q`` until ``done(items)`` holds or ``deadline`` passes.

    Items already queued are taken even if the deadline has passed; the wait itself never
    outlasts the deadline.
    """
    items: list[Delivery] = []
    while not done(items):
        try:
            items.append(q.get_nowait())
            continue
        except queue.Empty:
            pass
        remaining = deadline.remaining()
        if remaining <= 0:
            return Drained(items, True)
        try:
            items.append(deadline.clock.get(q, remaining))
        except queue.Empty:
            continue
    return Drained(items, False)


@dataclass
class Collected:
    """One phase's harvest: ``messages`` by sender, the ``missing`` senders, whether the
    deadline was ``missed``, and ``sizes`` (bytes) by sender."""

    messages: dict[str, Envelope]
    missing: set[str]
    missed: bool
    sizes: dict[str, int] = field(default_factory=dict)


class Mailbox:
    """Phase-aware reading of one process's input queue.

    ``collect(cycle, phase, expected, deadline)`` returns the first message per sender in
    ``expected`` with that cycle and phase (and, if given, ``where(msg)`` true). Messages of
    the same cycle in another phase, or of the next cycle, are kept for the ``collect`` that
    wants them, at most ``per_sender`` of them per sender (beyond: ``dropped["flood"]``);
    messages of a later cycle are dropped (``dropped["future"]``: only the current and the
    next cycle are kept, docs/runtime.md "Security"), as are those of an earlier cycle
    (``dropped["stale"]``); a second message from the same sender for the same phase is
    dropped (``dropped["duplicate"]``; ``dropped["repeat"]`` when it is a copy the sender sent
    again, with a ``seq`` of its own, also after its phase was collected: navigate.md
    "Repeated messages"), as is a message from a sender not in ``expected``
    (``dropped["unexpected"]``).

    Senders in ``newest`` are not waited for: every message of theirs that matches and is
    already in is taken, a later one replacing an earlier one (the max-plus round loop's
    lagging neighbours, whose last message stands: runtime.md "Max-plus rounds").
    """

    def __init__(
        self, q: queue.Queue[Delivery], clock: Clock, *, per_sender: int | None = None
    ) -> None:
        self.queue = q
        self.clock = clock
        self.per_sender = per_sender
        self._kept: list[Delivery] = []
        self.dropped: Counter[str] = Counter()
        #: cycle -> ``(sender, phase)`` -> the ``seq`` taken in that phase (the last two
        #: cycles; not max-plus rounds, collected with ``where``): a later copy is a repeat
        self._taken: dict[int, dict[tuple[str, str], int]] = {}

    def collect(
        self,
        cycle: int,
        phase: str,
        expected: Collection[str],
        deadline: Deadline,
        *,
        where: Callable[[Envelope], bool] | None = None,
        past: Callable[[Envelope], bool] | None = None,
        newest: Collection[str] = (),
    ) -> Collected:
        want = set(expected)
        latest = set(newest) - want
        got: dict[str, Envelope] = {}
        sizes: dict[str, int] = {}
        seen: set[tuple[str, int, str]] = set()
        if cycle not in self._taken:
            self._taken = {c: t for c, t in self._taken.items() if c == cycle - 1}
            self._taken[cycle] = {}
        taken = self._taken

        def take(d: Delivery) -> bool:
            """File one delivery; True when it was kept for later."""
            m = d.msg
            first = taken.get(m.cycle, {}).get((m.src, m.phase))
            if first is not None:
                self.dropped["duplicate" if first == m.seq else "repeat"] += 1
                return False
            if m.cycle < cycle:
                self.dropped["stale"] += 1
                return False
            if m.cycle > cycle + 1:
                self.dropped["future"] += 1
                return False
            if m.cycle == cycle and m.phase == phase and past is not None and past(m):
                self.dropped["repeat"] += 1  # of an earlier round of the phase: a copy, or late
                return False
            if m.cycle > cycle or m.phase != phase or (where is not None and not where(m)):
                return True
            waited = m.src in want  # else in latest: a newer message replaces the one got
            if not waited and m.src not in latest:
                self.dropped["unexpected"] += 1
            elif (m.src, m.seq, m.phase) in seen or (waited and m.src in got):
                self.dropped["duplicate"] += 1
            else:
                got[m.src] = m
                sizes[m.src] = d.size
                seen.add((m.src, m.seq, m.phase))
                if waited and where is None:
                    taken[cycle][(m.src, m.phase)] = m.seq
            return False

        kept, self._kept = self._kept, []
        held: Counter[str] = Counter()

        def keep(d: Delivery) -> None:
            src = d.msg.src
            if self.per_sender is not None and held[src] >= self.per_sender:
                self.dropped["flood"] += 1
                return
            held[src] += 1
            self._kept.append(d)

        for d in kept:
            if take(d):
                keep(d)

        def done(items: list[Delivery]) -> bool:
            while items:
                d = items.pop(0)
                if take(d):
                    keep(d)
            return want <= got.keys()

        result = drain(self.queue, deadline, done)
        while latest:  # what else is already in, for the senders not waited for
            try:
                d = self.queue.get_nowait()
            except queue.Empty:
                break
            if take(d):
                keep(d)
        return Collected(got, want - got.keys(), result.missed, sizes)


class Pace:
    """How long to wait for a message that usually comes quickly: ``factor`` times the 90th
    percentile of the last ``window`` waits that ended with everything in, at least ``floor``
    and at most ``cap`` seconds (runtime.md "Max-plus rounds"). Under load the waits grow, and
    so does the bound: a neighbour is only given up on when it is late for the pace of the
    moment."""

    def __init__(self, floor: float, cap: float, *, factor: float = 3.0, window: int = 64) -> None:
        if not 0 < floor <= cap:
            raise ValueError(f"a pace needs 0 < floor <= cap (got {floor}, {cap})")
        self.floor = floor
        self.cap = cap
        self.factor = factor
        self._waits: deque[float] = deque(maxlen=window)

    def record(self, seconds: float) -> None:
        """A wait that ended with every expected message in, after ``seconds``."""
        self._waits.append(max(0.0, seconds))

    def bound(self) -> float:
        if len(self._waits) < 2:
            return self.floor
        slow = statistics.quantiles(self._waits, n=10, method="inclusive")[-1]
        return min(self.cap, max(self.floor, self.factor * slow))
