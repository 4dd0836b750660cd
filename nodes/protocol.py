"""The values nodes and robots exchange in one planning cycle (navigate.md "One planning cycle").

These are the planner's domain types: plain frozen dataclasses, free of any transport. The
runtime maps them to and from its wire schemas (``netguide.runtime.wire.messages``); ``simulate``
hands them over directly. The phases of a cycle, in order, are :data:`PHASES`.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from enum import StrEnum

import numpy as np
import numpy.typing as npt

from netguide.runtime.wire.messages import PAIR_BYTES as PAIR_BYTES
from netguide.runtime.wire.messages import PAIR_DTYPE, VALUE_DTYPE

Vertex = int
RobotId = int

#: the phases of one planning cycle, in order; messages and bytes are counted per phase
PHASES: tuple[str, ...] = (
    "report",  # robots answer the ping of their owning node
    "info",  # nodes forward their robots' reports to neighbours
    "candidates",  # candidate paths and unary payoffs to neighbours
    "maxplus",  # max-plus messages, batched per neighbour and iteration
    "select",  # chosen first moves to neighbours
    "check",  # verdicts of the vertex owners on contested moves
    "accel",  # acceleration grants of the vertex owners
    "action",  # each robot's action for the next cycle
    "confirm",  # robots confirm the move they carry out to the node that sent it
    "release",  # vertex owners release a confirmed-vacated vertex to a follower's node
    "follow",  # the follower's node sends it its second action: follow
)

#: the small messages every sender sends twice, each copy a message of its own on the wire
#: (navigate.md "Repeated messages"): a move needs all of them, and one lost copy costs
#: nothing; the receivers keep one copy per sender and phase (``ping``: a node's ping to its
#: robots)
REPEATED: frozenset[str] = frozenset(
    {"ping", "report", "select", "check", "accel", "action", "confirm", "release", "follow"}
)
#: how many copies of a message of :data:`REPEATED` are sent
COPIES = 2


#: the cycles a robot that left the roadmap at its goal goes on answering the ping of its goal's
#: owner with a report of status ``done`` (navigate.md "Departures"): the vertex it left is
#: then known to be free even when its confirmation and its last report were lost
DONE_REPORTS = 8


def copies(phase: str) -> int:
    """How many copies of a message of ``phase`` its sender sends."""
    return COPIES if phase in REPEATED else 1


class Status(StrEnum):
    QUEUED = "queued"  # waiting in the entry queue of its start vertex
    ACTIVE = "active"  # on the roadmap
    DONE = "done"  # left the roadmap at its goal
    LOST = "lost"  # dead where it stands: an obstacle (navigate.md "Robot faults")
    # in a node's info only (navigate.md "Node failover"): a robot the sender may have on a
    # vertex that changed hands, since cycle ``queued_since``; a robot the sender heard of
    # from a neighbour, standing at cycle ``queued_since`` on that neighbour's vertex
    HANDED = "handed"
    SEEN = "seen"


@dataclass(frozen=True)
class Report:
    """A robot's answer to its node's ping: ``id, vertex, previous vertex, goal``.

    ``prev`` is the vertex the robot came from on its last move (kept while it waits), so a
    first move back to it is a backtrack. A queued robot reports to the node owning its entry
    vertex with ``vertex=None``; ``queued_since`` orders the entry queue (FIFO, then id).
    ``pending`` is the target of a move the robot carries out late, at the end of this cycle
    (navigate.md "Robot faults"). A node's info carries a lost robot (``status`` ``lost``) on
    each of the node's vertices where it may lie dead: an obstacle.
    """

    robot: RobotId
    vertex: Vertex | None
    prev: Vertex | None
    goal: Vertex
    start: Vertex
    status: Status = Status.ACTIVE
    queued_since: int = 0
    waited: int = 0  # cycles since the robot last moved (0: it moved last cycle)
    #: a move the robot is still to carry out (late), to this vertex: it holds both
    pending: Vertex | None = None
    #: cycles since the robot was last on its goal, and where it was when that count began
    #: (its start, or its goal): the progress rule's lag and priority (navigate.md "Progress")
    away: int = 0
    origin: Vertex | None = None
    #: the vertex its way home goes round, set by its node and kept until it is home
    #: (navigate.md "Progress": "Going round a goal in a corridor")
    avoid: Vertex | None = None


@dataclass(frozen=True)
class Candidate:
    """One candidate path: its first ``horizon + 1`` positions (index 0 = now), its full length
    in moves (``0`` for the zero path) and its unary payoff (noise included)."""

    prefix: tuple[Vertex, ...]
    length: int
    payoff: float

    @property
    def first(self) -> Vertex:
        return self.prefix[1] if len(self.prefix) > 1 else self.prefix[0]


@dataclass(frozen=True)
class CandidateSet:
    robot: RobotId
    candidates: tuple[Candidate, ...]


@dataclass(frozen=True)
class MaxPlusBatch:
    """All max-plus messages one node sends one neighbour in one iteration, packed.

    ``pairs`` holds one ``(i, j, width)`` triplet per message (:data:`PAIR_DTYPE`): ``mu_ij``
    over the ``width`` candidates of robot ``j`` (a robot of the receiver), sent by the owner
    of ``i``. ``values`` are the messages' values one after the other, in the order of
    ``pairs`` (:data:`VALUE_DTYPE`): exactly the floats the sender computed. Within a cycle a
    sender's ``pairs`` are the same bytes every iteration. ``delta`` is the largest change of
    any message the sender computed this iteration; ``settled`` that the sender's own agents
    kept their argmax choices for ``patience`` iterations; ``done`` says the sender has
    stopped iterating (its last messages stand).

    :meth:`pack` and :meth:`messages` convert from and to ``{(i, j): (value, ...)}``."""

    iteration: int
    pairs: bytes
    values: bytes
    delta: float
    done: bool
    settled: bool = False

    @classmethod
    def pack(
        cls,
        iteration: int,
        messages: Mapping[tuple[RobotId, RobotId], Sequence[float]],
        delta: float,
        done: bool,
        *,
        settled: bool = False,
    ) -> MaxPlusBatch:
        """The batch of ``messages`` (``{(i, j): values}``, in their order)."""
        trip = [(i, j, len(v)) for (i, j), v in messages.items()]
        flat = [float(x) for v in messages.values() for x in v]
        return cls(
            iteration=iteration,
            pairs=np.asarray(trip, dtype=PAIR_DTYPE).reshape(-1, 3).tobytes(),
            values=np.asarray(flat, dtype=VALUE_DTYPE).tobytes(),
            delta=delta,
            done=done,
            settled=settled,
        )

    def triplets(self) -> npt.NDArray[np.int32]:
        """``pairs`` as an ``(n, 3)`` array of ``(i, j, width)``."""
        return np.frombuffer(self.pairs, dtype=PAIR_DTYPE).reshape(-1, 3)

    def messages(self) -> dict[tuple[RobotId, RobotId], tuple[float, ...]]:
        """``{(i, j): (value, ...)}``; raises ``ValueError`` if the lengths do not match."""
        vals = np.frombuffer(self.values, dtype=VALUE_DTYPE).tolist()
        out: dict[tuple[RobotId, RobotId], tuple[float, ...]] = {}
        at = 0
        for i, j, w in self.triplets().tolist():
            if w < 0 or at + w > len(vals):
                raise ValueError("max-plus batch: widths do not match the values")
            out[(i, j)] = tuple(vals[at : at + w])
            at += w
        if at != len(vals):
            raise ValueError("max-plus batch: widths do not match the values")
        return out


@dataclass(frozen=True)
class Selection:
    """A robot's chosen first move (``target=None``: stay) and, when it stays because the vertex
    it wants is occupied, that vertex (``follow``), for acceleration."""

    robot: RobotId
    vertex: Vertex
    target: Vertex | None
    follow: Vertex | None
    priority: tuple[int, int]


@dataclass(frozen=True)
class Action:
    """What a robot does next cycle: move to ``target`` (or enter at it), or stay (``None``).

    ``wait``: stay, unless a ``follow`` action (an acceleration, kind ``accel``) comes in the
    same cycle's ``follow`` phase."""

    robot: RobotId
    target: Vertex | None
    kind: str = "move"  # move | stay | enter | accel | wait
    #: an ``accel`` of a follow round before the last: the robot confirms it, so that a robot
    #: behind it may follow in the next round (navigate.md "Confirmed acceleration")
    confirm: bool = False
    #: from now until it is home, the robot's way goes round this vertex (it reports it)
    avoid: Vertex | None = None


@dataclass(frozen=True)
class Confirm:
    """A robot's confirmation of the action it carries out this cycle, to the node that sent
    it: it goes from ``source`` to ``target`` (``None``: off the roadmap, ``done``;
    ``target == source``: it stays, e.g. a refused move)."""

    robot: RobotId
    source: Vertex | None
    target: Vertex | None


@dataclass
class NodeCycleStats:
    """What one node measured in one cycle (filled by the planner and its shell)."""

    iterations: int = 0
    converged: bool = True
    settled: bool = True
    enforcements: int = 0
    accelerations: int = 0
    candidates: int = 0
    edges: int = 0
