"""The patrol cycle: a directed Hamiltonian cycle over the covered fine cells (STP, §3.2).

``Cycle.cells[i] -> Cycle.cells[i + 1]`` costs ``Cycle.costs[i]``; the last move closes the
cycle. ``arc[i]`` is the cost-distance from ``cells[0]`` to ``cells[i]`` along the cycle and
``length`` the total cost, closing move included.
"""

from __future__ import annotations

import enum
from dataclasses import dataclass, field
from typing import Literal

from netguide.patrol.area.errors import STPError
from netguide.patrol.area.grid import Cell, CostLayers


class World(enum.Enum):
    """Direction of circumnavigation, as seen on the map with north (row 0) at the top."""

    CW = "cw"
    CCW = "ccw"


Method = Literal["stc", "exact"]


@dataclass(frozen=True)
class Cycle:
    cells: tuple[Cell, ...]
    costs: tuple[float, ...]
    world: World
    method: Method
    arc: tuple[float, ...] = field(init=False, repr=False)
    index: dict[Cell, int] = field(init=False, repr=False, compare=False)

    def __post_init__(self) -> None:
        if len(self.cells) != len(self.costs) or len(self.cells) < 2:
            raise STPError("a cycle needs at least two cells and one cost per move")
        arc = [0.0]
        for c in self.costs[:-1]:
            arc.append(arc[-1] + c)
        object.__setattr__(self, "arc", tuple(arc))
        object.__setattr__(self, "index", {c: i for i, c in enumerate(self.cells)})

    @property
    def length(self) -> float:
        return float(sum(self.costs))

    def __len__(self) -> int:
        return len(self.cells)

    @property
    def max_move(self) -> float:
        """The longest single move; robots on the cycle must be at least this far apart."""
        return max(self.costs)

    def successor(self, i: int) -> int:
        return (i + 1) % len(self.cells)

    def locate(self, s: float) -> tuple[int, float]:
        """Cycle index ``i`` of the move that contains arc position ``s`` and the offset in it."""
        from bisect import bisect_right

        s = s % self.length
        i = bisect_right(self.arc, s) - 1
        return i, s - self.arc[i]


def make_cycle(cells: list[Cell], costs: CostLayers, world: World, method: Method) -> Cycle:
    """A :class:`Cycle` through ``cells`` in order, its move costs taken from ``costs``."""
    n = len(cells)
    move_costs = tuple(costs.cost(cells[i], cells[(i + 1) % n]) for i in range(n))
    return Cycle(tuple(cells), move_costs, world, method)


def orientation(cells: list[Cell] | tuple[Cell, ...]) -> World:
    """Clockwise or counter-clockwise on the map (rows grow downwards), by the shoelace sum."""
    n = len(cells)
    twice_area = sum(
        cells[i][0] * cells[(i + 1) % n][1] - cells[(i + 1) % n][0] * cells[i][1] for i in range(n)
    )
    return World.CW if twice_area > 0 else World.CCW


def reversed_cycle(cells: list[Cell]) -> list[Cell]:
    """The same cells traversed the other way, starting at the same cell."""
    return [cells[0], *reversed(cells[1:])]
