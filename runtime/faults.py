"""Seeded, deterministic fault injection (runtime.md, "Fault injection"; the
``faults:`` grammar: interfaces.md, "Faults").

:func:`parse_faults` reads a config's ``faults:`` list into typed specs. Link faults (``drop``,
``delay``, ``duplicate``, ``reorder``, ``garbage``, ``partition``) are applied on the sending
side by :class:`FaultyTransport`, which wraps a process's transport; each message's fate is
drawn from a generator seeded by ``(seed, fault index, key, cycle, phase, seq)``, so the same
seed gives the same faults. Process faults (``kill``, ``pause``, ``restart``) are the
orchestrator's: :func:`process_actions` tells it what to do at a cycle. A liveliness flap
(``flap``) is applied by each observer to its own view of the nodes' tokens.
"""

from __future__ import annotations

import hashlib
import heapq
import itertools
import logging
import queue
import random
import threading
from collections import Counter
from collections.abc import Sequence
from fnmatch import fnmatchcase
from typing import Annotated, Any, Literal, TypeAlias

import msgpack
from pydantic import BaseModel, ConfigDict, Field, TypeAdapter, ValidationError, model_validator

from netguide.runtime.actuation import ActuationFault
from netguide.runtime.deadlines import Clock, MonotonicClock
from netguide.runtime.keys import KeySchemeError, link_of
from netguide.runtime.transport import Delivery, LivelinessEvent, Token, Transport
from netguide.runtime.wire.messages import Envelope, Prepared

log = logging.getLogger(__name__)

Probability = Annotated[float, Field(ge=0.0, le=1.0)]
_PROC = r"^[A-Za-z0-9_.\-*?\[\]]+(/[A-Za-z0-9_.\-*?\[\]]+)?$"
ProcPattern = Annotated[str, Field(pattern=_PROC)]
ProcName = Annotated[str, Field(pattern=r"^[A-Za-z0-9_.\-]+/[A-Za-z0-9_.\-]+$")]


class _Spec(BaseModel):
    model_config = ConfigDict(extra="forbid", frozen=True)


def _window(cycles: tuple[int, int] | None) -> tuple[int, int] | None:
    if cycles is not None and (cycles[0] < 0 or cycles[1] < cycles[0]):
        raise ValueError(f"cycles {list(cycles)} is not [from, to] with 0 <= from <= to")
    return cycles


class _LinkFault(_Spec):
    kind: str
    links: str = "*"
    cycles: tuple[int, int] | None = None
    phases: list[str] | None = None

    @model_validator(mode="after")
    def _check(self) -> _LinkFault:
        _window(self.cycles)
        parse_links(self.links)
        return self

    def applies(self, src: str, dst: str, cycle: int, phase: str) -> bool:
        if self.cycles is not None and not (self.cycles[0] <= cycle <= self.cycles[1]):
            return False
        if self.phases is not None and phase not in self.phases:
            return False
        ps, pd = parse_links(self.links)
        return fnmatchcase(src, ps) and fnmatchcase(dst, pd)


class DropFault(_LinkFault):
    kind: Literal["drop"]
    probability: Probability


class Uniform(_Spec):
    uniform: tuple[Annotated[float, Field(ge=0)], Annotated[float, Field(ge=0)]]

    @model_validator(mode="after")
    def _order(self) -> Uniform:
        if self.uniform[1] < self.uniform[0]:
            raise ValueError(f"uniform {list(self.uniform)}: the upper bound is below the lower")
        return self


class DelayFault(_LinkFault):
    kind: Literal["delay"]
    ms: Annotated[float, Field(ge=0)] | Uniform
    probability: Probability = 1.0

    def draw_s(self, rng: random.Random) -> float:
        if isinstance(self.ms, Uniform):
            lo, hi = self.ms.uniform
            return rng.uniform(lo, hi) / 1000.0
        return float(self.ms) / 1000.0


class DuplicateFault(_LinkFault):
    kind: Literal["duplicate"]
    probability: Probability


class ReorderFault(_LinkFault):
    kind: Literal["reorder"]
    probability: Probability
    #: how long a held-back message waits for a later one to overtake it
    hold_ms: Annotated[float, Field(gt=0)] = 5.0


class GarbageFault(_LinkFault):
    kind: Literal["garbage"]
    rate_hz: Annotated[float, Field(gt=0, le=100_000)]


class PartitionFault(_Spec):
    kind: Literal["partition"]
    groups: list[list[ProcName]] = Field(min_length=2)
    cycles: tuple[int, int] | None = None

    @model_validator(mode="after")
    def _check(self) -> PartitionFault:
        _window(self.cycles)
        seen: set[str] = set()
        for g in self.groups:
            for p in g:
                if p in seen:
                    raise ValueError(f"partition: {p} is in two groups")
                seen.add(p)
        return self

    def separates(self, src: str, dst: str, cycle: int) -> bool:
        if self.cycles is not None and not (self.cycles[0] <= cycle <= self.cycles[1]):
            return False
        gs = [i for i, g in enumerate(self.groups) if src in g]
        gd = [i for i, g in enumerate(self.groups) if dst in g]
        return bool(gs) and bool(gd) and gs != gd


class KillFault(_Spec):
    kind: Literal["kill"]
    target: ProcName
    cycle: Annotated[int, Field(ge=0)]


class PauseFault(_Spec):
    kind: Literal["pause"]
    target: ProcName
    cycles: tuple[int, int]

    @model_validator(mode="after")
    def _check(self) -> PauseFault:
        _window(self.cycles)
        return self


class RestartFault(_Spec):
    kind: Literal["restart"]
    target: ProcName
    cycle: Annotated[int, Field(ge=0)]


class FlapFault(_Spec):
    """``{kind: flap, target: node/<id>, observers: "*" | [patterns], cycles: [from, to]}``: a
    liveliness flap (runtime.md "Failover"). The observers (processes matching a pattern;
    ``"*"``: every process but the target) lose the target's liveliness token for the cycles
    of the window, while the target runs on and its messages flow. It is applied where the
    token is watched, in the observer (:class:`netguide.nodes.failover.LiveNodes`), in
    ``netguide run`` and ``netguide simulate`` alike."""

    kind: Literal["flap"]
    target: Annotated[str, Field(pattern=r"^node/[0-9]+$")]
    observers: Literal["*"] | list[ProcPattern] = "*"
    cycles: tuple[int, int]

    @model_validator(mode="after")
    def _check(self) -> FlapFault:
        _window(self.cycles)
        return self

    @property
    def node(self) -> int:
        return int(self.target.split("/", 1)[1])

    def observed_by(self, observer: str) -> bool:
        """Whether ``observer`` (``<role>/<id>``) is one of those that miss the token."""
        if observer == self.target:
            return False
        return self.observers == "*" or any(fnmatchcase(observer, p) for p in self.observers)

    def hides(self, observer: str, cycle: int) -> bool:
        """Whether ``observer`` misses the target's token at ``cycle``."""
        return self.cycles[0] <= cycle <= self.cycles[1] and self.observed_by(observer)


def flaps_of(faults: Sequence[object]) -> tuple[FlapFault, ...]:
    """The liveliness flaps among ``faults``."""
    return tuple(f for f in faults if isinstance(f, FlapFault))


FaultSpec: TypeAlias = Annotated[
    DropFault
    | DelayFault
    | DuplicateFault
    | ReorderFault
    | GarbageFault
    | PartitionFault
    | KillFault
    | PauseFault
    | RestartFault
    | FlapFault
    | ActuationFault,
    Field(discriminator="kind"),
]
LINK_KINDS = ("drop", "delay", "duplicate", "reorder", "garbage", "partition")
PROCESS_KINDS = ("kill", "pause", "restart")
ROBOT_KINDS = ("actuation",)  # drawn by the robot as it executes (runtime/actuation.py)
VIEW_KINDS = ("flap",)  # applied where liveliness is watched (nodes/failover.py)
_ADAPTER: TypeAdapter[list[FaultSpec]] = TypeAdapter(list[FaultSpec])


def parse_links(links: str) -> tuple[str, str]:
    """``"*"`` -> ``("*", "*")``; ``"a->b"`` -> ``("a", "b")``; raise ``ValueError`` otherwise."""
    import re

    if links == "*":
        return "*", "*"
    src, sep, dst = links.partition("->")
    if not sep or not re.match(_PROC, src.strip()) or not re.match(_PROC, dst.strip()):
        raise ValueError(f"links {links!r} is not '*' or '<src>-><dst>' (e.g. node/3->*)")
    return src.strip(), dst.strip()


def parse_faults(items: Sequence[Any]) -> list[FaultSpec]:
    """Validate the ``faults:`` list; raise ``ValueError`` naming the item and field."""
    try:
        return _ADAPTER.validate_python(list(items))
    except ValidationError as err:
        errors = err.errors()
        # in a union, a failed check of the right branch says more than a type mismatch
        first = next((e for e in errors if e["type"] == "value_error"), errors[0])
        where = ".".join(str(p) for p in first["loc"] if "-" not in str(p))
        raise ValueError(f"faults[{where}]: {first['msg']}") from None


def process_actions(
    faults: Sequence[FaultSpec], cycle: int
) -> list[tuple[Literal["kill", "pause", "resume", "restart"], str]]:
    """What the orchestrator does to processes at the start of ``cycle``, in config order."""
    out: list[tuple[Literal["kill", "pause", "resume", "restart"], str]] = []
    for f in faults:
        if isinstance(f, KillFault) and f.cycle == cycle:
            out.append(("kill", f.target))
        elif isinstance(f, RestartFault) and f.cycle == cycle:
            out.append(("restart", f.target))
        elif isinstance(f, PauseFault):
            if f.cycles[0] == cycle:
                out.append(("pause", f.target))
            if f.cycles[1] + 1 == cycle:
                out.append(("resume", f.target))
    return out


def digest(*parts: object) -> int:
    """A 64-bit number that depends on ``parts`` alone (the seed of every fault draw)."""
    return int.from_bytes(hashlib.blake2b(repr(parts).encode(), digest_size=8).digest(), "big")


def _rng(*parts: object) -> random.Random:
    return random.Random(digest(*parts))


def garbage_payload(rng: random.Random) -> bytes:
    """One malformed payload: random bytes, a non-map, a map of the wrong shape, or a
    truncated message."""
    choice = rng.randrange(4)
    if choice == 0:
        return rng.randbytes(rng.randrange(1, 64))
    if choice == 1:
        return bytes(msgpack.packb([rng.random(), "x", None]))
    if choice == 2:
        return bytes(msgpack.packb({"kind": "report", "v": 1, "robot": "seven", "cycle": -1}))
    whole = bytes(msgpack.packb({"kind": "ping", "v": 1, "run": "x", "cycle": 1}))
    return whole[: rng.randrange(1, len(whole))]


class FaultyTransport(Transport):
    """A transport wrapper that applies the link faults of ``faults`` to what ``name`` sends.

    Receiving, liveliness and counters are the wrapped transport's. With the real clock and
    ``background=True``, a thread releases delayed messages on time; otherwise call
    :meth:`pump` (it is also called on every publish).
    """

    def __init__(
        self,
        inner: Transport,
        faults: Sequence[FaultSpec],
        seed: int,
        clock: Clock | None = None,
        *,
        background: bool = True,
    ) -> None:
        super().__init__(inner.name, inner.run, inner.max_bytes)
        self.inner = inner
        self.stats = inner.stats
        self.seed = seed
        self.clock: Clock = clock if clock is not None else MonotonicClock()
        self.faults: list[_LinkFault | PartitionFault] = [
            f for f in faults if isinstance(f, _LinkFault | PartitionFault)
        ]
        self.applied: Counter[str] = Counter()
        #: link faults applied, by ``(kind, phase)`` of the message
        self.by_phase: Counter[tuple[str, str]] = Counter()
        self._lock = threading.RLock()
        self._heap: list[tuple[float, int, bytes, str, int, bool]] = []
        self._order = itertools.count()
        self._keys: list[str] = []
        self._garbage_t: dict[int, float] = {}
        self._garbage_budget: dict[int, float] = {}
        self._garbage_rng = {
            i: _rng(seed, i, self.name, "garbage") for i in range(len(self.faults))
        }
        self._closed = False
        self._wake = threading.Condition(self._lock)
        self._thread: threading.Thread | None = None
        if background and isinstance(self.clock, MonotonicClock) and self.faults:
            self._thread = threading.Thread(target=self._run, name="faults-pump", daemon=True)
            self._thread.start()

    # -- sending -----------------------------------------------------------------------------
    def publish(self, key: str, msg: Envelope | Prepared) -> int:
        payload = self.encode_checked(key, msg)
        self.stats.count_sent(msg.phase, len(payload))
        try:
            dst = link_of(key)
        except KeySchemeError:
            dst = "*"
        with self._lock:
            if key not in self._keys:
                self._keys.append(key)
            now = self.clock.now()
            self._pump_locked(now)
            copies, delay, hold = 1, 0.0, 0.0
            for i, f in enumerate(self.faults):
                if isinstance(f, PartitionFault):
                    if f.separates(self.name, dst, msg.cycle):
                        self._count("partition", msg.phase)
                        return len(payload)
                    continue
                if isinstance(f, GarbageFault) or not f.applies(
                    self.name, dst, msg.cycle, msg.phase
                ):
                    continue
                rng = _rng(self.seed, i, key, msg.cycle, msg.phase, msg.seq, msg.src)
                if rng.random() >= getattr(f, "probability", 1.0):
                    continue
                self._count(f.kind, msg.phase)
                if isinstance(f, DropFault):
                    return len(payload)
                if isinstance(f, DuplicateFault):
                    copies += 1
                elif isinstance(f, DelayFault):
                    delay += f.draw_s(rng)
                elif isinstance(f, ReorderFault):
                    hold = max(hold, f.hold_ms / 1000.0)
            if delay > 0 or hold > 0:
                due = now + delay + hold
                heapq.heappush(self._heap, (due, next(self._order), payload, key, copies, hold > 0))
                self._wake.notify()
            else:
                self._send_copies(key, payload, copies)
                self._release_held()
        return len(payload)

    def _count(self, kind: str, phase: str) -> None:
        self.applied[kind] += 1
        self.by_phase[(kind, phase)] += 1

    def account(self) -> dict[str, int]:
        """The faults applied so far as ``fault.<kind>`` and ``fault.<kind>.<phase>`` counts
        (``garbage`` and ``lost_on_close`` have no phase)."""
        with self._lock:
            out = {f"fault.{k}": n for k, n in self.applied.items() if n}
            out.update({f"fault.{k}.{ph}": n for (k, ph), n in self.by_phase.items() if n})
            return out

    def _send_copies(self, key: str, payload: bytes, copies: int) -> None:
        for _ in range(copies):
            self.inner.publish_bytes(key, payload)

    def _release_held(self) -> None:
        """A message went out: every held-back (reordered) one follows it now."""
        held = [e for e in self._heap if e[5]]
        if held:
            self._heap = [e for e in self._heap if not e[5]]
            heapq.heapify(self._heap)
            for e in sorted(held):
                self._send_copies(e[3], e[2], e[4])

    def pump(self) -> int:
        """Send what is due on the clock (delays, holds, garbage); return how many went out."""
        with self._lock:
            return self._pump_locked(self.clock.now())

    def _pump_locked(self, now: float) -> int:
        if self._closed:
            return 0
        sent = 0
        while self._heap and self._heap[0][0] <= now:
            _, _, payload, key, copies, _ = heapq.heappop(self._heap)
            self._send_copies(key, payload, copies)
            sent += 1
        for i, f in enumerate(self.faults):
            if isinstance(f, GarbageFault):
                sent += self._garbage(i, f, now)
        return sent

    def _garbage(self, i: int, f: GarbageFault, now: float) -> int:
        last = self._garbage_t.setdefault(i, now)
        budget = self._garbage_budget.get(i, 0.0) + (now - last) * f.rate_hz
        self._garbage_t[i] = now
        ps, pd = parse_links(f.links)
        keys = []
        for k in self._keys:
            try:
                dst = link_of(k)
            except KeySchemeError:
                dst = "*"
            if fnmatchcase(self.name, ps) and fnmatchcase(dst, pd):
                keys.append(k)
        n = int(budget)
        self._garbage_budget[i] = budget - n
        if not keys:
            return 0
        rng = self._garbage_rng[i]
        for _ in range(n):
            self.inner.publish_bytes(rng.choice(keys), garbage_payload(rng))
        self.applied["garbage"] += n
        return n

    def _run(self) -> None:
        with self._lock:
            while not self._closed:
                self._pump_locked(self.clock.now())
                timeout = None
                if self._heap:
                    timeout = max(0.0, self._heap[0][0] - self.clock.now())
                if any(isinstance(f, GarbageFault) for f in self.faults):
                    rate = max(f.rate_hz for f in self.faults if isinstance(f, GarbageFault))
                    timeout = min(timeout or 1.0, 1.0 / rate)
                self._wake.wait(timeout)

    def pending(self) -> int:
        """Messages delayed or held back, not sent yet."""
        with self._lock:
            return len(self._heap)

    # -- everything else is the wrapped transport's ------------------------------------------
    def declare_publisher(self, key: str) -> None:
        self.inner.declare_publisher(key)

    def publish_bytes(self, key: str, payload: bytes) -> None:
        self.inner.publish_bytes(key, payload)

    def wait_matching(self, key: str, timeout: float) -> bool:
        return self.inner.wait_matching(key, timeout)

    def subscribe(
        self, key_expr: str, sink: queue.Queue[Delivery] | None = None
    ) -> queue.Queue[Delivery]:
        return self.inner.subscribe(key_expr, sink)

    def unsubscribe(self, key_expr: str, sink: queue.Queue[Delivery]) -> bool:
        return self.inner.unsubscribe(key_expr, sink)

    def declare_token(self, key: str) -> Token:
        return self.inner.declare_token(key)

    def subscribe_liveliness(
        self,
        key_expr: str,
        sink: queue.Queue[LivelinessEvent] | None = None,
        history: bool = True,
    ) -> queue.Queue[LivelinessEvent]:
        return self.inner.subscribe_liveliness(key_expr, sink, history)

    def close(self) -> None:
        with self._lock:
            if self._closed:
                return
            self._closed = True
            if self._heap:
                self.applied["lost_on_close"] += len(self._heap)
                self._heap.clear()
            self._wake.notify_all()
        if self._thread is not None:
            self._thread.join(timeout=5)
        self.inner.close()


def fault_account(transport: Transport) -> dict[str, int]:
    """The ``fault.*`` counts of ``transport`` (empty unless it is a :class:`FaultyTransport`)."""
    return transport.account() if isinstance(transport, FaultyTransport) else {}


def unfaulted(transport: Transport) -> Transport:
    """The transport under the fault injector, if any: for the accounting a process sends as
    it stops, which is the measurement and not part of the protocol (runtime.md,
    "Fault injection")."""
    return transport.inner if isinstance(transport, FaultyTransport) else transport


def child_transport(cfg: dict[str, Any], name: str) -> Transport:
    """The session of a deployment's child process ``name`` (``<role>/<id>``) from its
    ``cfg`` (``spec``, ``run``, ``faults``, ``seed``): a :class:`ZenohTransport` client of the
    deployment's router, wrapped in a :class:`FaultyTransport` when the config has link
    faults."""
    from netguide.runtime.session import SessionSpec
    from netguide.runtime.zenoh_transport import ZenohTransport

    spec = SessionSpec.from_dict(cfg["spec"])
    transport: Transport = ZenohTransport.open(spec, name, str(cfg["run"]))
    faults = parse_faults(cfg.get("faults") or [])
    if any(f.kind in LINK_KINDS for f in faults):
        transport = FaultyTransport(transport, faults, int(cfg.get("seed", 0)))
    return transport
