"""Wire messages: one pydantic model per kind, and the msgpack codec (runtime.md, "Messages").

On the wire every message is one msgpack map whose keys are the model's field names, plus
``kind`` naming the model. Every kind carries the envelope

    ``kind: str, v: int, run: str, cycle: int >= 0, phase: str, src: str, seq: int >= 0``

``v`` is :data:`SCHEMA_VERSION`; ``run`` the deployment id; ``phase`` a key chunk naming the
phase the message belongs to; ``src`` the sending process name ``<role>/<id>``; ``seq`` the
sender's running message counter (per process, for duplicate detection and ordering).
Robot and vertex ids are ints; ``None`` travels as msgpack nil. Floats are finite. Packed
arrays (the max-plus batches, an info's reports) travel as msgpack bin.

Validation is strict (no coercion: ``"1"`` is not an int) and unknown fields are rejected, so
anything that decodes is exactly what the schema says. :func:`decode` raises
:class:`DecodeError` (with a ``cause`` the shell counts drops by) for oversized, non-msgpack,
unknown-kind, wrong-version and schema-violating payloads; it never raises anything else.
A kind is a subclass of :class:`Envelope` with a ``kind`` literal, decorated :func:`register`.
"""

from __future__ import annotations

import dataclasses
import itertools
import struct
from collections.abc import Iterable
from dataclasses import dataclass
from typing import Annotated, Any, ClassVar, Literal, TypeAlias, TypeVar, get_args, overload

import msgpack
import numpy as np
import numpy.typing as npt
from pydantic import BaseModel, ConfigDict, Field, ValidationError, model_validator

SCHEMA_VERSION = 3
#: a packed max-plus batch: ``(from_robot, to_robot, width)`` int32 triplets, float64 values
PAIR_DTYPE = np.dtype("<i4")
VALUE_DTYPE = np.dtype("<f8")
PAIR_BYTES = 3 * PAIR_DTYPE.itemsize
#: payloads larger than this are dropped unread (``DecodeError(cause="oversized")``)
MAX_MESSAGE_BYTES = 4 * 1024 * 1024

DecodeCause = Literal["oversized", "msgpack", "kind", "version", "schema"]

Chunk = Annotated[str, Field(pattern=r"^[A-Za-z0-9_.\-]+$", max_length=64)]
ProcName = Annotated[str, Field(pattern=r"^[A-Za-z0-9_.\-]+/[A-Za-z0-9_.\-]+$", max_length=96)]
Count = Annotated[int, Field(ge=0)]
Finite = Annotated[float, Field(allow_inf_nan=False)]
Ms = Annotated[float, Field(ge=0, allow_inf_nan=False)]
Vertex: TypeAlias = int
RobotId: TypeAlias = int
#: the values of ``netguide.nodes.protocol.Status``
Status = Literal["queued", "active", "done", "lost", "handed", "seen"]


class DecodeError(ValueError):
    """A payload that is not a valid message. ``cause`` is one of :data:`DecodeCause`."""

    def __init__(self, cause: DecodeCause, detail: str) -> None:
        super().__init__(f"{cause}: {detail}")
        self.cause: DecodeCause = cause
        self.detail = detail


class _Model(BaseModel):
    model_config = ConfigDict(strict=True, extra="forbid", frozen=True)


class Envelope(_Model):
    """Fields every message carries (see the module docstring)."""

    kind: str
    v: int = SCHEMA_VERSION
    run: Chunk
    cycle: Count
    phase: Chunk
    src: ProcName
    seq: Count = 0

    KIND: ClassVar[str] = ""


Message: TypeAlias = Envelope
M = TypeVar("M", bound=type[Envelope])
E = TypeVar("E", bound=Envelope)

#: kind name -> model class
KINDS: dict[str, type[Envelope]] = {}


def register(cls: M) -> M:
    """Register a message model under the default of its ``kind`` field."""
    fields: dict[str, Any] = cls.__pydantic_fields__
    default = fields["kind"].default
    if not isinstance(default, str) or not default:
        raise TypeError(f"{cls.__name__} needs a kind: Literal[...] = '...' field")
    if default in KINDS:
        raise TypeError(f"message kind {default!r} registered twice")
    cls.KIND = default
    KINDS[default] = cls
    return cls


# -- nested values ---------------------------------------------------------------------------


class RobotReport(_Model):
    """``robot, vertex, prev, goal, status: str, start, queued_since, waited, pending, away,
    origin, avoid``. ``vertex`` is ``None`` while the robot is not on the roadmap (queued or
    done); ``queued_since`` orders an entry queue (the cycle the robot started waiting);
    ``waited`` counts the cycles since the robot last moved; ``pending``: a late move's
    target; ``away``: cycles since it was last on its goal, counted from ``origin``;
    ``avoid``: the vertex its way home goes round, as its node told it."""

    robot: RobotId
    vertex: Vertex | None
    prev: Vertex | None
    goal: Vertex
    status: Status
    start: Vertex | None = None
    queued_since: Count = 0
    waited: Count = 0
    pending: Vertex | None = None
    away: Count = 0
    origin: Vertex | None = None
    avoid: Vertex | None = None


class CandidateSet(_Model):
    """``{robot: int, paths: [[int, ...], ...], payoffs: [float, ...], lengths: [int, ...] |
    None}``: one entry per candidate.

    A path lists vertices starting at the robot's current vertex (it may be only the prefix
    the horizon needs); the zero path is ``[v]``. ``lengths``, if given, are the full path
    lengths in moves.
    """

    robot: RobotId
    paths: list[list[Vertex]] = Field(min_length=1)
    payoffs: list[Finite]
    lengths: list[Count] | None = None

    @model_validator(mode="after")
    def _same_length(self) -> CandidateSet:
        if len(self.paths) != len(self.payoffs):
            raise ValueError("paths and payoffs differ in length")
        if self.lengths is not None and len(self.lengths) != len(self.paths):
            raise ValueError("paths and lengths differ in length")
        if any(not p for p in self.paths):
            raise ValueError("a candidate path is empty")
        return self


class SelectedMove(_Model):
    """``{robot: int, vertex: int, target: int|None, follow: int|None, priority: [int, int]}``:
    a robot's chosen first move from ``vertex`` (``target=None``: stay; ``follow``: the
    occupied vertex it waits for, for acceleration)."""

    robot: RobotId
    vertex: Vertex
    target: Vertex | None
    follow: Vertex | None = None
    priority: list[int] = Field(default_factory=lambda: [0, 0], min_length=2, max_length=2)


# -- message kinds ---------------------------------------------------------------------------


@register
class Ping(Envelope):
    """Node -> its robots: "report now". Envelope only."""

    kind: Literal["ping"] = "ping"


@register
class Report(Envelope):
    """Robot -> owning node: the fields of :class:`RobotReport`."""

    kind: Literal["report"] = "report"
    robot: RobotId
    vertex: Vertex | None
    prev: Vertex | None
    goal: Vertex
    status: Status
    start: Vertex | None = None
    queued_since: Count = 0
    waited: Count = 0
    pending: Vertex | None = None
    away: Count = 0
    origin: Vertex | None = None
    avoid: Vertex | None = None

    def as_entry(self) -> RobotReport:
        return RobotReport.model_validate(self.model_dump(include=set(RobotReport.model_fields)))


@register
class Action(Envelope):
    """Node -> robot: ``robot, next: int|None`` (``None``: stay), ``mode`` (``wait``: stay
    unless a phase ``follow`` action comes), ``confirm: bool`` (a follow action of a round
    before the last: the robot confirms it as it does a move), ``avoid: int|None`` (from
    now until it is home its way goes round this vertex; ``None``: as it was)."""

    kind: Literal["action"] = "action"
    robot: RobotId
    next: Vertex | None
    mode: Literal["move", "stay", "enter", "accel", "wait"] = "move"
    confirm: bool = False
    avoid: Vertex | None = None


#: a process's running totals (``fault.<kind>[.<phase>]``, ``dropped.<cause>``) since it started
Account = dict[Chunk, Count]


@register
class Ack(Envelope):
    """Robot -> orchestrator: ``robot, vertex`` after ``cycle``; ``account`` (:data:`Account`)."""

    kind: Literal["ack"] = "ack"
    robot: RobotId
    vertex: Vertex | None
    account: Account = Field(default_factory=dict)


@register
class Start(Envelope):
    """Orchestrator -> all: ``epoch: float|None`` (realtime: wall time of cycle 0),
    ``period_ms: float|None`` (realtime period)."""

    kind: Literal["start"] = "start"
    epoch: Finite | None = None
    period_ms: Annotated[float, Field(gt=0, allow_inf_nan=False)] | None = None


@register
class Tick(Envelope):
    """Orchestrator -> all: start cycle ``cycle``; ``budget_ms: float|None`` for the cycle;
    ``nodes: [int, ...]|None``: the nodes it is for (``None``: every node)."""

    kind: Literal["tick"] = "tick"
    budget_ms: Annotated[float, Field(gt=0, allow_inf_nan=False)] | None = None
    nodes: list[Count] | None = None


@register
class Down(Envelope):
    """Orchestrator -> all (``ctl/down``), every cycle once a node has been stopped: ``nodes:
    [int, ...]``, the nodes whose process it has stopped for sure as of ``cycle`` (killed and
    seen to exit, or paused), so that no other process may take a live node for dead
    (navigate.md "Node failover", "Death certificates"). Each message is the whole set."""

    kind: Literal["down"] = "down"
    nodes: list[Count]


QUERY_WINDOW = 16  #: a robot keeps its state and ack of this many cycles for a ``Query``
#: a robot keeps the compact state of this many cycles (a bound, far above any run's length)
#: for the monitor's last queries after the run
TRAIL_CYCLES = 100_000


@register
class Query(Envelope):
    """Orchestrator -> robots (``ctl/query``): ``robots: [int, ...]`` to answer for ``cycle``;
    ``init``: the initial ``state`` again. Else the cycle is over: a robot still in it ends it
    without an action; it sends its ``state`` and ``ack`` of the cycle (again)."""

    kind: Literal["query"] = "query"
    robots: list[RobotId]
    init: bool = False


@register
class Stop(Envelope):
    """Orchestrator -> all: stop after this message; ``reason: str``."""

    kind: Literal["stop"] = "stop"
    reason: Annotated[str, Field(max_length=200)] = ""


@register
class Heartbeat(Envelope):
    """Every process -> orchestrator, once per cycle: ``busy_ms: float`` spent in ``cycle``."""

    kind: Literal["heartbeat"] = "heartbeat"
    busy_ms: Annotated[float, Field(ge=0, allow_inf_nan=False)] = 0.0


@register
class Metrics(Envelope):
    """Every process -> orchestrator, per cycle.

    ``phase_ms: {phase: float}``, ``iterations: int`` (max-plus), ``converged: bool``,
    ``settled: bool``, ``messages: {phase: int}``, ``bytes: {phase: int}`` (sent; a node counts
    the robots' reports it received under ``report``), ``deadline_misses: {phase: int}``,
    ``dropped: {cause: int}`` (this cycle), ``counts: {name: int}`` (planner figures:
    ``enforcements``, ``accelerations``, ``candidates``, ``edges``), ``busy_ms: float`` (wall
    time of the process's cycle), ``account`` (the running totals, :data:`Account`; phase
    ``final``: the last totals, sent as the process stops), ``profile: {name: float}`` (what
    ``netguide profile`` reads, optional; names in docs/runtime.md "Profiling")."""

    kind: Literal["metrics"] = "metrics"
    phase_ms: dict[Chunk, Ms] = Field(default_factory=dict)
    iterations: Count = 0
    converged: bool = True
    settled: bool = True
    messages: dict[Chunk, Count] = Field(default_factory=dict)
    bytes: dict[Chunk, Count] = Field(default_factory=dict)
    deadline_misses: dict[Chunk, Count] = Field(default_factory=dict)
    dropped: dict[Chunk, Count] = Field(default_factory=dict)
    counts: dict[Chunk, Count] = Field(default_factory=dict)
    busy_ms: Annotated[float, Field(ge=0, allow_inf_nan=False)] = 0.0
    account: Account = Field(default_factory=dict)
    profile: dict[Chunk, Ms] = Field(default_factory=dict)


#: an info's reports packed (:class:`Info`): one row of little-endian int32 per report, the
#: columns in this order, ``None`` as -1 and ``status`` as its index in :data:`STATUSES`
REPORT_COLUMNS = (
    "robot",
    "vertex",
    "prev",
    "goal",
    "start",
    "status",
    "queued_since",
    "waited",
    "pending",
    "away",
    "origin",
    "avoid",
)
REPORT_DTYPE = np.dtype("<i4")
REPORT_BYTES = len(REPORT_COLUMNS) * REPORT_DTYPE.itemsize
#: the status codes of a packed report
STATUSES: tuple[str, ...] = get_args(Status)
#: at most this many reports in one info
MAX_INFO_REPORTS = 65536
_COL = {name: k for k, name in enumerate(REPORT_COLUMNS)}
#: the columns that must be >= 0 (the others are >= -1: -1 is ``None``)
_NONNEGATIVE = [_COL[c] for c in ("robot", "goal", "status", "queued_since", "waited", "away")]


_STATUS_CODE = {name: k for k, name in enumerate(STATUSES)}


def _packed(v: int | None) -> int:
    return -1 if v is None else int(v)


def report_row(e: Any) -> tuple[int, ...]:
    """The packed row of a report: ``e`` has the fields of :class:`RobotReport` (a
    :class:`RobotReport`, or the planner's report, whose status is a ``str`` enum)."""
    return (
        int(e.robot),
        _packed(e.vertex),
        _packed(e.prev),
        int(e.goal),
        _packed(e.start),
        _STATUS_CODE[e.status],
        int(e.queued_since),
        int(e.waited),
        _packed(e.pending),
        int(e.away),
        _packed(e.origin),
        _packed(e.avoid),
    )


#: one packed row (the layout of :data:`REPORT_DTYPE` rows)
REPORT_STRUCT = struct.Struct(f"<{len(REPORT_COLUMNS)}i")


def pack_row(row: tuple[int, ...]) -> bytes:
    """One packed report: the bytes of a row (:func:`report_row`)."""
    return REPORT_STRUCT.pack(*row)


def pack_rows(rows: Iterable[tuple[int, ...]]) -> bytes:
    """An info's ``reports`` from rows (:func:`report_row`)."""
    return b"".join(pack_row(row) for row in rows)


def pack_reports(entries: Iterable[Any]) -> bytes:
    """An info's ``reports`` from :class:`RobotReport` entries."""
    return pack_rows(report_row(e) for e in entries)


def report_rows(data: bytes) -> npt.NDArray[np.int32]:
    """The ``(reports, columns)`` array of an info's packed ``reports`` (a read-only view)."""
    return np.frombuffer(data, dtype=REPORT_DTYPE).reshape(-1, len(REPORT_COLUMNS))


@register
class Info(Envelope):
    """Node -> neighbour nodes: ``reports: bin``, the reports of the sender's robots (and the
    sightings it relays, navigate.md "Node failover"), packed: one row of
    :data:`REPORT_COLUMNS` per report (:data:`REPORT_DTYPE`, ``None`` as -1, ``status`` an
    index into :data:`STATUSES`). One msgpack bin instead of a map per report: an info carries
    every robot its node heard of, and a map of eleven named fields per report made the infos
    the costliest messages to decode.

    Checked on receipt: whole rows, ids, counts and goals non-negative, the vertices -1 or
    more, every status a known one (:meth:`rows` gives the array)."""

    kind: Literal["info"] = "info"
    reports: bytes = Field(max_length=REPORT_BYTES * MAX_INFO_REPORTS)

    @model_validator(mode="after")
    def _packed(self) -> Info:
        if len(self.reports) % REPORT_BYTES:
            raise ValueError(f"reports is not a whole number of {REPORT_BYTES}-byte rows")
        rows = report_rows(self.reports)
        if len(rows):
            low = rows.min(axis=0).tolist()
            if min(low) < -1 or min(low[k] for k in _NONNEGATIVE) < 0:
                raise ValueError("a robot id, goal, status or count is negative")
            if int(rows[:, _COL["status"]].max()) >= len(STATUSES):
                raise ValueError("a status code is out of range")
        return self

    def rows(self) -> npt.NDArray[np.int32]:
        """The packed reports as a ``(reports, columns)`` int32 array."""
        return report_rows(self.reports)


@register
class Candidates(Envelope):
    """Node -> neighbour nodes: ``sets: [CandidateSet, ...]``, one per own robot."""

    kind: Literal["candidates"] = "candidates"
    sets: list[CandidateSet]


#: at most this many messages in one batch, each at most this wide
MAX_MAXPLUS_PAIRS = 65536
MAX_MAXPLUS_WIDTH = 65536


@register
class MaxPlus(Envelope):
    """Node -> neighbour node, per iteration: ``iteration: int`` (the planner's batch
    iteration), ``round: int`` (the shell's exchange round of the cycle: 1 for the batch sent
    after the candidates, then one more per exchange), ``pairs: bin`` and ``values: bin``
    (every message from a sender's robot to a receiver's robot, batched and packed: ``pairs``
    one ``(from_robot, to_robot, width)`` int32 triplet per message, ``mu_{from,to}`` over the
    ``width`` candidates of ``to_robot``; ``values`` their float64 values one after the other,
    both little-endian), ``delta: float`` (the largest change the sender saw this iteration),
    ``done: bool`` (the sender stopped iterating; its last messages stand), ``settled: bool``
    (the sender's own choices have been stable for the planner's patience).

    Checked on receipt: whole triplets, ids and widths non-negative and bounded, the widths
    adding up to the values, every value finite."""

    kind: Literal["maxplus"] = "maxplus"
    iteration: Count
    pairs: bytes = Field(max_length=PAIR_BYTES * MAX_MAXPLUS_PAIRS)
    values: bytes = Field(max_length=MAX_MESSAGE_BYTES)
    delta: Annotated[float, Field(ge=0, allow_inf_nan=False)] = 0.0
    done: bool = False
    settled: bool = False
    round: Count = 0

    @model_validator(mode="after")
    def _packed(self) -> MaxPlus:
        if len(self.pairs) % PAIR_BYTES:
            raise ValueError("pairs is not a whole number of (from, to, width) int32 triplets")
        trip = np.frombuffer(self.pairs, dtype=PAIR_DTYPE).reshape(-1, 3)
        if len(trip):
            if int(trip.min()) < 0:
                raise ValueError("a robot id or width is negative")
            if int(trip[:, 2].max()) > MAX_MAXPLUS_WIDTH:
                raise ValueError(f"a message is wider than {MAX_MAXPLUS_WIDTH}")
        want = int(trip[:, 2].sum(dtype=np.int64)) * VALUE_DTYPE.itemsize
        if want != len(self.values):
            raise ValueError(f"the widths need {want} bytes of values, not {len(self.values)}")
        if not np.isfinite(np.frombuffer(self.values, dtype=VALUE_DTYPE)).all():
            raise ValueError("a value is not finite")
        return self


@register
class Selection(Envelope):
    """Node -> neighbour nodes: ``moves: [SelectedMove, ...]`` (the chosen first moves of the
    sender's robots), optionally ``choices: {robot: candidate index}``, and ``round: int`` (the
    selection round of the cycle, 1 to the planner's ``select_rounds``; 0: unnumbered)."""

    kind: Literal["selection"] = "selection"
    choices: dict[RobotId, Count] = Field(default_factory=dict)
    moves: list[SelectedMove] = Field(default_factory=list)
    round: Count = 0


@register
class Verdicts(Envelope):
    """Node -> neighbour node (phase ``check``): ``verdicts: {robot: bool}``, the vertex
    owner's decision on each claim of the receiver's robots on the sender's vertices (``True``:
    the move stands; ``False``: the robot stops)."""

    kind: Literal["verdicts"] = "verdicts"
    verdicts: dict[RobotId, bool]


@register
class Grants(Envelope):
    """Node -> neighbour (phase ``accel``, ``release``): the receiver's ``robots`` to follow;
    ``round: int`` (phase ``release``: the follow round of the cycle, 1 to the planner's
    ``follow_rounds``; 0: unnumbered)."""

    kind: Literal["grants"] = "grants"
    robots: list[RobotId]
    round: Count = 0


@register
class Confirm(Envelope):
    """Robot -> its action's sender: ``robot, source, target`` of the move it carries out."""

    kind: Literal["confirm"] = "confirm"
    robot: RobotId
    source: Vertex | None
    target: Vertex | None


@register
class State(Envelope):
    """Robot -> monitor (ground truth, never read by the planner): ``robot, vertex, prev,
    goal, status`` at the end of ``cycle`` (``vertex=None``: queued or done), and ``refused``:
    how many actions the robot refused so far (moves that were not a legal edge). Phase
    ``init`` is the state before the first cycle."""

    kind: Literal["state"] = "state"
    robot: RobotId
    vertex: Vertex | None
    prev: Vertex | None
    goal: Vertex
    status: Status
    refused: Count = 0


# -- codec -----------------------------------------------------------------------------------


def encode(msg: Envelope | Prepared) -> bytes:
    """The msgpack bytes of ``msg`` (a map of its fields, ``kind`` included)."""
    if isinstance(msg, Prepared):
        return msg.payload
    data: bytes = msgpack.packb(msg.model_dump(mode="python"), use_bin_type=True)
    return data


def decode(data: bytes | bytearray | memoryview, max_bytes: int = MAX_MESSAGE_BYTES) -> Envelope:
    """Parse and validate one message; raise :class:`DecodeError` for anything invalid."""
    return validate(unpack(data, max_bytes))


def unpack(
    data: bytes | bytearray | memoryview, max_bytes: int = MAX_MESSAGE_BYTES
) -> dict[Any, Any]:
    """The first half of :func:`decode`: the msgpack map of one message, not yet validated."""
    if len(data) > max_bytes:
        raise DecodeError("oversized", f"{len(data)} bytes > {max_bytes}")
    try:
        obj: Any = msgpack.unpackb(data, raw=False, strict_map_key=False)
    except (ValueError, TypeError, OverflowError) as err:
        # msgpack's errors on garbage: ExtraData/FormatError/StackError/UnicodeDecodeError are
        # ValueErrors; an unhashable map key is a TypeError
        raise DecodeError("msgpack", f"{type(err).__name__}: {err}") from err
    if not isinstance(obj, dict):
        raise DecodeError("schema", f"top level is {type(obj).__name__}, not a map")
    return obj


def validate(obj: dict[Any, Any]) -> Envelope:
    """The second half of :func:`decode`: the message of a map :func:`unpack` returned."""
    kind = obj.get("kind")
    cls = KINDS.get(kind) if isinstance(kind, str) else None
    if cls is None:
        raise DecodeError("kind", f"unknown message kind {kind!r}")
    if obj.get("v") != SCHEMA_VERSION:
        raise DecodeError("version", f"schema version {obj.get('v')!r} != {SCHEMA_VERSION}")
    try:
        return cls.model_validate(obj)
    except ValidationError as err:
        first = err.errors()[0]
        where = ".".join(str(p) for p in first["loc"])
        raise DecodeError("schema", f"{kind}.{where}: {first['msg']}") from err


class MessageFactory:
    """Fills ``run``, ``src`` and a running ``seq`` into new messages of one process.

    ``make = MessageFactory("r1", "node/3"); make(Ping, cycle=4, phase="ping")``.
    """

    def __init__(self, run: str, src: str) -> None:
        self.run = run
        self.src = src
        self._seq = itertools.count()

    def __call__(self, cls: type[E], /, **fields: Any) -> E:
        return cls(run=self.run, src=self.src, seq=next(self._seq), **fields)

    @overload
    def again(self, msg: Prepared) -> Prepared: ...
    @overload
    def again(self, msg: E) -> E: ...
    def again(self, msg: E | Prepared) -> E | Prepared:
        """``msg`` with a fresh ``seq``: a re-sent message is a new one on the wire (a fault
        drawn for the first copy does not doom the next)."""
        seq = next(self._seq)
        if isinstance(msg, Prepared):
            body = msgpack.unpackb(msg.payload, raw=False, strict_map_key=False)
            body["seq"], body["src"] = seq, self.src
            payload: bytes = msgpack.packb(body, use_bin_type=True)
            return dataclasses.replace(msg, seq=seq, src=self.src, payload=payload)
        return msg.model_copy(update={"seq": seq, "src": self.src})

    def prepared(
        self, cls: type[Envelope], /, *, cycle: int, phase: str, **fields: Any
    ) -> Prepared:
        """A message of kind ``cls`` encoded at once from plain values (no model built): the
        hot path for messages made of values this process computed itself. ``fields`` must be
        what the model's fields hold in ``model_dump()`` form (nested models as dicts). The
        receiver validates as always, so a bad value costs the message, never a crash."""
        seq = next(self._seq)
        body = {
            "kind": cls.KIND,
            "v": SCHEMA_VERSION,
            "run": self.run,
            "cycle": cycle,
            "phase": phase,
            "src": self.src,
            "seq": seq,
            **fields,
        }
        payload: bytes = msgpack.packb(body, use_bin_type=True)
        return Prepared(cls.KIND, self.run, cycle, phase, self.src, seq, payload)


@dataclass(frozen=True)
class Prepared:
    """An already encoded message (:meth:`MessageFactory.prepared`) with its envelope
    fields; :func:`encode` returns its payload as is."""

    kind: str
    run: str
    cycle: int
    phase: str
    src: str
    seq: int
    payload: bytes
