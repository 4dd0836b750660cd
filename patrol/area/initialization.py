"""Initialization: robots to equally spaced start points, least latest arrival (STP §3.3, Alg. 2).

1. The cycle is cut every ``BW`` cost units (``BW`` default 1).
2. A configuration is ``k`` points spaced exactly ``L / k`` apart along the cycle, starting at a
   rotation ``ρ``. **Rounding rule**: the spacing is kept exact (uniformity needs it) and the
   rotation steps by ``BW``: ``ρ = 0, BW, 2·BW, ... < L / k``, i.e. ``ceil(L / (k·BW))``
   rotations. When ``L / k`` is a multiple of ``BW`` every point lies on a ``BW`` mark and these
   are exactly the seed's ``L / (k·BW)`` rotations; otherwise the points of a configuration lie
   between marks (the cut is used for the rotations only).
3. Travel cost of robot ``r`` to a point at arc ``s`` on the move ``cells[i] -> cells[i + 1]``:
   the Dijkstra distance to ``cells[i]`` plus ``s − arc[i]`` (a robot enters the cycle at a cell
   and moves along it to the point; moves are directed).
4. Per rotation the exact bottleneck assignment (``bottleneck``); the rotation with the least
   bottleneck wins, ties by the least sum, then the smaller rotation.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
import numpy.typing as npt

from netguide.patrol.area.bottleneck import bottleneck_value, min_sum_under
from netguide.patrol.area.cycle import Cycle
from netguide.patrol.area.errors import InfeasibleError
from netguide.patrol.area.finegraph import FineGraph
from netguide.patrol.area.grid import Cell


@dataclass(frozen=True)
class StartPoint:
    """A point at arc ``arc`` on the move from cycle index ``index``, ``offset`` into it."""

    arc: float
    index: int
    offset: float
    cell: Cell


@dataclass(frozen=True)
class Initialization:
    spacing: float
    rotation: float
    rotations: int
    points: tuple[StartPoint, ...]
    #: ``assignment[r]``: the index in ``points`` given to robot ``r``
    assignment: tuple[int, ...]
    #: ``travel[r]``: robot ``r``'s shortest travel cost to its point
    travel: tuple[float, ...]
    bottleneck: float
    total: float

    def start_of(self, robot: int) -> StartPoint:
        return self.points[self.assignment[robot]]


def rotation_count(length: float, k: int, bw: float) -> int:
    """``ceil(L / (k·BW))`` rotations (the seed's ``L / (k·BW)`` when that is an integer)."""
    return max(1, math.ceil(length / (k * bw) - 1e-9))


def configuration(cycle: Cycle, k: int, rotation: float) -> tuple[StartPoint, ...]:
    """``k`` points ``rotation + j·L/k`` along ``cycle``."""
    spacing = cycle.length / k
    points = []
    for j in range(k):
        s = rotation + j * spacing
        i, off = cycle.locate(s)
        points.append(StartPoint(cycle.arc[i] + off, i, off, cycle.cells[i]))
    return tuple(points)


def _costs(
    dist_to_cycle: npt.NDArray[np.float64], points: tuple[StartPoint, ...]
) -> npt.NDArray[np.float64]:
    idx = np.array([p.index for p in points])
    offsets = np.array([p.offset for p in points])
    return dist_to_cycle[:, idx] + offsets[None, :]


def initialize(
    graph: FineGraph, cycle: Cycle, robots: list[Cell], bw: float = 1.0
) -> Initialization:
    """Initialization (Algorithm 2) with an exact bottleneck assignment per rotation."""
    k = len(robots)
    if k == 0:
        raise InfeasibleError("no robots to place")
    if bw <= 0:
        raise InfeasibleError(f"resolution BW must be > 0, got {bw}")
    if len(set(robots)) != k:
        raise InfeasibleError("two robots start on the same cell")
    spacing = cycle.length / k
    if spacing < cycle.max_move - 1e-9:
        raise InfeasibleError(
            f"{k} robots are too many: spacing L/k = {spacing:g} is shorter than the longest "
            f"move of the cycle ({cycle.max_move:g}), so two robots would share a cell"
        )
    dist = graph.distances_from(robots)
    cycle_nodes = np.array([graph.node(c) for c in cycle.cells])
    dist_to_cycle = dist[:, cycle_nodes]
    n_rot = rotation_count(cycle.length, k, bw)
    best: tuple[float, float, int] | None = None  # (bottleneck, sum, rotation index)
    best_assignment = None
    for m in range(n_rot):
        points = configuration(cycle, k, m * bw)
        cost = _costs(dist_to_cycle, points)
        upper = best[0] if best is not None else np.inf
        b = bottleneck_value(cost, upper)
        if b is None:
            continue
        a = min_sum_under(cost, b)
        if best is None or (b, a.total) < (best[0], best[1] - 1e-9):
            best = (b, a.total, m)
            best_assignment = a
    if best is None or best_assignment is None:
        raise InfeasibleError("some robot cannot reach the cycle")
    points = configuration(cycle, k, best[2] * bw)
    cost = _costs(dist_to_cycle, points)
    cols = best_assignment.columns
    travel = tuple(float(cost[r, cols[r]]) for r in range(k))
    return Initialization(spacing, best[2] * bw, n_rot, points, cols, travel, best[0], best[1])
