"""What an area-patrol node works on and sends under ``netguide run`` (docs/area-patrol.md, "In
the runtime"): the shared patrol data (:class:`AreaWorld`) and the values
:class:`~netguide.patrol.area.flood.PatrolCore` returns for its shell to send: moves to robots,
floods, echoes and acknowledgements to neighbours, reports to the orchestrator."""

from __future__ import annotations

from collections.abc import Callable, Sequence
from dataclasses import dataclass
from typing import Literal

import numpy as np
import numpy.typing as npt

from netguide.patrol.area.cycle import Cycle
from netguide.patrol.area.events import Event
from netguide.patrol.area.grid import Cell, CostLayers, Grid
from netguide.patrol.area.initialization import Initialization
from netguide.patrol.area.simulate import RobotLoss
from netguide.runtime.wire.area import Disturbance


@dataclass(frozen=True)
class AreaWorld:
    """The read-only patrol data every process of the deployment shares."""

    grid: Grid
    costs: CostLayers
    cycle: Cycle
    init: Initialization
    #: every event of the run; its index is its order key
    events: tuple[Event, ...]
    #: robot -> order key of its loss: after the events, the config's losses in their order,
    #: then any other robot (the order the one-process simulation uses)
    loss_order: dict[int, int]
    laps: float
    tick: float
    #: vertex id -> cell and back
    cells: tuple[Cell, ...]
    ids: dict[Cell, int]


def to_disturbance(d: Disturbance) -> Event | RobotLoss:
    if d.what == "event":
        if d.cell is None or d.handle is None or d.deadline is None:
            raise ValueError("an event needs cell, handle and deadline")
        return Event((d.cell[0], d.cell[1]), d.time, d.handle, d.deadline)
    if d.robot is None:
        raise ValueError("a loss needs a robot")
    return RobotLoss(d.robot, d.time)


# ---------------------------------------------------------------- what the node sends


@dataclass(frozen=True)
class Moves:
    """To robot ``robot``: its arrivals ``(time, vertex)`` in ``cycle``."""

    robot: int
    cycle: int
    arrivals: tuple[tuple[float, int], ...]


@dataclass(frozen=True)
class FloodTo:
    """To neighbour ``dst``, sent in ``cycle``: the disturbance ``origin`` detected in cycle
    ``detected``."""

    dst: int
    cycle: int
    origin: int
    disturbance: Disturbance
    detected: int


@dataclass(frozen=True)
class EchoTo:
    """To neighbour ``dst`` (the one the flood came from first), sent in ``cycle``: my
    subtree has it."""

    dst: int
    origin: int
    order: int
    cycle: int = 0


@dataclass(frozen=True)
class AckTo:
    """To neighbour ``dst``: its ``what`` message of flood ``(origin, order)`` arrived."""

    dst: int
    what: Literal["flood", "echo"]
    origin: int
    order: int
    cycle: int = 0


#: (origin, order, cycle detected, cycle learned): when a node learned a flooded disturbance
Learned = tuple[int, int, int, int]


@dataclass(frozen=True)
class Report:
    """To the orchestrator after ``cycle``: when something must happen next, when the run
    ends, what the node detected, its counters and how long the cycle's work took."""

    cycle: int
    next_time: float
    end_time: float
    detected: tuple[Disturbance, ...]
    counts: dict[str, int]
    busy_ms: float
    #: the disturbances learned from floods since the last report
    learned: tuple[Learned, ...] = ()


Out = Moves | FloodTo | EchoTo | AckTo | Report
Reliable = FloodTo | EchoTo
#: the owners of every vertex and node ``n``'s neighbours when the nodes ``down`` are out
Owners = Callable[[frozenset[int]], tuple[npt.NDArray[np.int32] | Sequence[int], Sequence[int]]]
