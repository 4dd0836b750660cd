"""Wire messages of the fence-patrol team (docs/fence-patrol.md, "In the runtime").

Robot to robot, on ``ng/<run>/r/<dst>/from/<src>/<phase>``: ``fop_ready`` (ready at a
barrier), ``fop_go`` (the leader's decision), ``fop_clear_req``, ``fop_clear`` and
``fop_clear_ack`` (FOP step 3 between neighbours at the fence end); each but ``fop_go`` carries
its sender's last decision, and each its dead set. Robot to monitor: ``fop_track`` (the newest
trajectory pieces); robot to orchestrator: ``fop_gate`` and ``fop_log``. Times are seconds of
patrol time; a step is numbered by the barrier of the decision that started it (``-1``: the
start of the run).
"""

from __future__ import annotations

from typing import Annotated, Literal

from pydantic import Field, model_validator

from netguide.runtime.wire.messages import (
    Chunk,
    Count,
    Envelope,
    Finite,
    RobotId,
    _Model,
    register,
)

Barrier = Annotated[int, Field(ge=-1)]
StepKind = Literal["forward", "back", "reposition", "finish"]
#: the most pieces one ``fop_track`` message carries
TRACK_WINDOW = 8
#: the most pieces one ``fop_log`` message carries (well under the message size limit)
LOG_SLICE = 2000
_MAX_ROBOTS = 4096
Dead = Annotated[list[RobotId], Field(default_factory=list, max_length=_MAX_ROBOTS)]


class DecisionWire(_Model):
    """``barrier, release, members, positions, layout, step, cycle, end_cycle``: who goes on
    after ``barrier`` (ascending ids) and from where, released at patrol time ``release``; the
    robots the segmentation of the next step is made for (``layout``); what that step is; the
    FOP cycle it belongs to and the cycle the run ends before."""

    barrier: Barrier
    release: Finite
    members: list[RobotId] = Field(min_length=1, max_length=_MAX_ROBOTS)
    positions: list[Finite] = Field(max_length=_MAX_ROBOTS)
    layout: list[RobotId] = Field(min_length=1, max_length=_MAX_ROBOTS)
    step: StepKind
    cycle: Count
    end_cycle: Count

    @model_validator(mode="after")
    def _shape(self) -> DecisionWire:
        if len(self.positions) != len(self.members):
            raise ValueError("members and positions differ in length")
        for name in ("members", "layout"):
            ids = getattr(self, name)
            if any(b <= a for a, b in zip(ids, ids[1:], strict=False)):
                raise ValueError(f"{name} must be strictly ascending robot ids")
        return self


class LegWire(_Model):
    """One move: ``robot, cycle, forward, start, end, depart, arrive, speed, delay``."""

    robot: RobotId
    cycle: Count
    forward: bool
    start: Finite
    end: Finite
    depart: Finite
    arrive: Finite
    speed: Annotated[float, Field(gt=0, allow_inf_nan=False)]
    delay: Annotated[float, Field(ge=0, allow_inf_nan=False)]


class StayWire(_Model):
    """At rest at ``position`` from ``since`` (``None``: from the start) until ``until``."""

    robot: RobotId
    position: Finite
    since: Finite | None
    until: Finite


class PieceWire(_Model):
    """Piece ``index`` of a robot's record: exactly one of ``leg``, ``stay``, ``decision``."""

    index: Count
    leg: LegWire | None = None
    stay: StayWire | None = None
    decision: DecisionWire | None = None

    @model_validator(mode="after")
    def _one(self) -> PieceWire:
        if sum(x is not None for x in (self.leg, self.stay, self.decision)) != 1:
            raise ValueError("a piece is exactly one of leg, stay and decision")
        return self


class TeamStats(_Model):
    """A robot's counters: messages ``sent`` and ``retries`` per phase, ``dropped`` by cause,
    link ``faults`` applied to what it sent, barrier wall ``latencies_ms`` (first ready to
    release, one per barrier), ``conflicts`` (two decisions seen for one barrier)."""

    sent: dict[Chunk, Count] = Field(default_factory=dict)
    retries: dict[Chunk, Count] = Field(default_factory=dict)
    dropped: dict[Chunk, Count] = Field(default_factory=dict)
    faults: dict[Chunk, Count] = Field(default_factory=dict)
    latencies_ms: list[Annotated[float, Field(ge=0, allow_inf_nan=False)]] = Field(
        default_factory=list
    )
    conflicts: Count = 0


@register
class FopReady(Envelope):
    kind: Literal["fop_ready"] = "fop_ready"
    barrier: Count
    time: Finite
    position: Finite
    last: DecisionWire | None = None
    dead: Dead


@register
class FopGo(Envelope):
    kind: Literal["fop_go"] = "fop_go"
    decision: DecisionWire
    dead: Dead


@register
class FopClearRequest(Envelope):
    kind: Literal["fop_clear_req"] = "fop_clear_req"
    step: Count
    last: DecisionWire | None = None
    dead: Dead


@register
class FopClear(Envelope):
    kind: Literal["fop_clear"] = "fop_clear"
    step: Count
    time: Finite
    last: DecisionWire | None = None
    dead: Dead


@register
class FopClearAck(Envelope):
    kind: Literal["fop_clear_ack"] = "fop_clear_ack"
    step: Count
    via: RobotId | None
    last: DecisionWire | None = None
    dead: Dead


@register
class FopTrack(Envelope):
    kind: Literal["fop_track"] = "fop_track"
    robot: RobotId
    pieces: list[PieceWire] = Field(min_length=1, max_length=TRACK_WINDOW)


@register
class FopGate(Envelope):
    kind: Literal["fop_gate"] = "fop_gate"
    robot: RobotId
    decision: DecisionWire


@register
class FopLog(Envelope):
    """A robot's record at its end, in slices of at most :data:`LOG_SLICE` pieces: ``total``
    pieces in all. ``state``: ``finished`` (after the last barrier), ``left`` (the team went
    on without it) or ``stopped`` (told to stop before the end)."""

    kind: Literal["fop_log"] = "fop_log"
    robot: RobotId
    state: Literal["finished", "left", "stopped"]
    total: Count
    pieces: list[PieceWire] = Field(max_length=LOG_SLICE)
    stats: TeamStats = Field(default_factory=TeamStats)


#: robot-to-robot kinds and the phase (key chunk) each travels under
PEER_PHASES: dict[str, str] = {
    FopReady.KIND: "ready",
    FopGo.KIND: "go",
    FopClearRequest.KIND: "clearreq",
    FopClear.KIND: "clear",
    FopClearAck.KIND: "clearack",
}
PeerMessage = FopReady | FopGo | FopClearRequest | FopClear | FopClearAck
