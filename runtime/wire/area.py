"""Wire messages of the area-patrol mission under ``netguide run`` (docs/area-patrol.md, "In
the runtime"); the envelope, codec and validation are those of :mod:`netguide.runtime.wire.messages`.

Times are on the deployment's absolute clock (transit cycles, then patrol time); cells travel
as roadmap vertex ids. Keys: ``PatrolTick``, ``PatrolStart`` on ``ctl/patrol``, ``Stop`` on
``ctl/end``; ``Itinerary`` on a robot's action key; ``PatrolState`` on its state key;
``Flood`` / ``Echo`` / ``FloodAck`` on node inboxes (phases ``flood`` / ``echo`` / ``ack``);
``PatrolReady`` and ``PatrolMetrics`` on metrics keys.
"""

from __future__ import annotations

from typing import Annotated, Literal

from pydantic import Field, model_validator

from netguide.runtime.wire.messages import (
    Count,
    Envelope,
    Finite,
    RobotId,
    Vertex,
    _Model,
    register,
)

Time = Annotated[float, Field(ge=0, allow_inf_nan=False)]


class _Arrivals(Envelope):
    """``times[i]``: when the robot arrived at ``vertices[i]`` (equal lengths)."""

    times: list[Time] = Field(default_factory=list, max_length=10_000)
    vertices: list[Vertex] = Field(default_factory=list, max_length=10_000)

    @model_validator(mode="after")
    def _same_length(self) -> _Arrivals:
        if len(self.times) != len(self.vertices):
            raise ValueError("times and vertices differ in length")
        return self

    def arrivals(self) -> list[tuple[float, int]]:
        return list(zip(self.times, self.vertices, strict=True))


@register
class PatrolStart(Envelope):
    """Orchestrator -> all: the transit is over; ``ready[r]`` is when robot ``r`` reached its
    start point (``-1``: it never did)."""

    kind: Literal["patrol_start"] = "patrol_start"
    ready: list[Finite] = Field(max_length=100_000)


@register
class PatrolTick(Envelope):
    """Orchestrator -> all: patrol cycle ``cycle`` ends at ``time``; ``down``: the nodes out
    (killed, or silent past the bound), whose cells the others adopt (docs/area-patrol.md,
    "Node faults"); ``gone``: the robots lost so far, so that the node owning a lost robot's
    cell detects the loss in this cycle whenever its own view of the token catches up. The
    same cycle again with more nodes out is a re-tick."""

    kind: Literal["patrol_tick"] = "patrol_tick"
    time: Time
    down: list[Count] = Field(default_factory=list, max_length=4096)
    #: the robots whose liveliness token the orchestrator saw go before this tick
    gone: list[RobotId] = Field(default_factory=list, max_length=100_000)


@register
class PatrolReady(Envelope):
    """Node or robot -> orchestrator: listening for the patrol."""

    kind: Literal["patrol_ready"] = "patrol_ready"


@register
class Itinerary(_Arrivals):
    """Owning node -> robot: its arrivals in the cycle just ended."""

    kind: Literal["itinerary"] = "itinerary"
    robot: RobotId


@register
class PatrolState(_Arrivals):
    """Robot -> monitor (telemetry) and acknowledgement: where it went in ``cycle`` (its
    arrivals), where it is (``vertex``), how many itinerary moves it refused so far."""

    kind: Literal["patrol_state"] = "patrol_state"
    robot: RobotId
    vertex: Vertex
    refused: Count = 0


class Disturbance(_Model):
    """An event (``cell``, ``time``, ``handle``, ``deadline``) or a robot loss (``robot``,
    ``time``), on the patrol clock; ``order`` breaks ties like the one-process simulation."""

    what: Literal["event", "loss"]
    order: Count
    time: Finite
    cell: Annotated[list[int], Field(min_length=2, max_length=2)] | None = None
    handle: Finite | None = None
    deadline: Finite | None = None
    robot: RobotId | None = None


@register
class Flood(Envelope):
    """Node -> neighbour node: a disturbance detected by node ``origin`` in patrol cycle
    ``detected``, spread to every node (echo algorithm: a node forwards it once and answers
    with an echo when its subtree has it). ``cycle`` is the cycle it is (re)sent in; the flood
    is named by ``(origin, disturbance.order)``."""

    kind: Literal["flood"] = "flood"
    origin: Count
    disturbance: Disturbance
    detected: Count


@register
class Echo(Envelope):
    """Node -> the neighbour it first heard a flood from: everyone behind me has it."""

    kind: Literal["echo"] = "echo"
    origin: Count
    order: Count


@register
class FloodAck(Envelope):
    """Node -> neighbour node: your ``what`` message (``flood`` or ``echo``) of flood
    ``(origin, order)`` arrived; sent for every copy received, so the sender stops retrying."""

    kind: Literal["flood_ack"] = "flood_ack"
    what: Literal["flood", "echo"]
    origin: Count
    order: Count


@register
class PatrolMetrics(Envelope):
    """Node -> orchestrator after ``cycle``: the next time something must happen
    (``next_time``: an event this node will detect, a queued disturbance falling due), when
    the run ends (``end_time``), what it detected (``detected``), and counters."""

    kind: Literal["patrol_metrics"] = "patrol_metrics"
    next_time: Finite | None = None
    end_time: Finite
    detected: list[Disturbance] = Field(default_factory=list, max_length=1000)
    counts: dict[str, Count] = Field(default_factory=dict)
    #: ``[origin, order, cycle detected, cycle learned]`` of each flood learned since the last
    #: report (learned after the detection cycle: the node applied it late)
    learned: list[Annotated[list[Count], Field(min_length=4, max_length=4)]] = Field(
        default_factory=list, max_length=1000
    )
    busy_ms: Annotated[float, Field(ge=0, allow_inf_nan=False)] = 0.0


@register
class PatrolHistory(Envelope):
    """Orchestrator -> a restarted node: the patrol so far, for it to take its region back
    (docs/area-patrol.md, "Node faults"): the robots' ``ready`` times, every disturbance the
    nodes detected, the time ``prev`` of the last cycle ticked (``cycle`` is that cycle)."""

    kind: Literal["patrol_history"] = "patrol_history"
    node: Count
    ready: list[Finite] = Field(max_length=100_000)
    disturbances: list[Disturbance] = Field(default_factory=list, max_length=100_000)
    prev: Time
