"""Frequency figures of a patrol (STP §3.1) and idleness (Machado et al., 2002).

Per cell, the *intervals* are the times between successive visits (any robot); frequency is
1 / mean interval. Uniformity is the standard deviation of the cells' frequencies (0 is
perfect), with the average and the minimum frequency. Idleness of a cell at time ``t`` is the
time since its last visit. Its *time average* over a cell's intervals ``I_i`` is
``Σ I_i² / (2 Σ I_i)``: for constant intervals it is **half the interval** (idleness climbs
linearly from 0 to ``I``). Average idleness is that time average over all cells; worst idleness
is the largest idleness reached, i.e. the largest interval. Exploration time is the first time
at which every covered cell has been visited at least once.
"""

from __future__ import annotations

import math
from collections.abc import Iterable
from dataclasses import dataclass

from netguide.patrol.area.grid import Cell


@dataclass(frozen=True)
class Visit:
    time: float
    robot: int
    cell: Cell


@dataclass(frozen=True)
class FrequencyFigures:
    cells: int
    intervals_mean: float
    intervals_min: float
    intervals_max: float
    interval_std: float
    uniformity: float
    average_frequency: float
    minimum_frequency: float
    average_idleness: float
    worst_idleness: float
    exploration_time: float | None
    unvisited_cells: int

    def as_dict(self) -> dict[str, float | int | None]:
        return dict(self.__dict__)


def cell_intervals(
    visits: Iterable[Visit], start: float = 0.0, stop: float = math.inf
) -> dict[Cell, list[float]]:
    """Per cell, the intervals between successive visits both within ``[start, stop]``."""
    times: dict[Cell, list[float]] = {}
    for v in visits:
        if start - 1e-9 <= v.time <= stop + 1e-9:
            times.setdefault(v.cell, []).append(v.time)
    out: dict[Cell, list[float]] = {}
    for c, ts in times.items():
        ts.sort()
        out[c] = [b - a for a, b in zip(ts, ts[1:], strict=False)]
    return out


def frequency_figures(
    visits: list[Visit], cells: Iterable[Cell], start: float, stop: float
) -> FrequencyFigures:
    """Figures over the visits in ``[start, stop]``; exploration time over all visits."""
    cell_list = list(cells)
    intervals = cell_intervals(visits, start, stop)
    means, pooled, idle_num, idle_den = [], [], 0.0, 0.0
    per_cell_idleness = []
    unvisited = 0
    for c in cell_list:
        iv = intervals.get(c, [])
        if not iv:
            unvisited += 1
            continue
        means.append(sum(iv) / len(iv))
        pooled.extend(iv)
        idle_num = sum(x * x for x in iv)
        idle_den = sum(iv)
        per_cell_idleness.append(idle_num / (2 * idle_den))
    freqs = [1 / m for m in means if m > 0]
    seen: set[Cell] = set()
    exploration: float | None = None
    target = set(cell_list)
    for v in sorted(visits, key=lambda v: v.time):
        if v.cell in target:
            seen.add(v.cell)
            if len(seen) == len(target):
                exploration = v.time
                break

    def _std(xs: list[float]) -> float:
        if not xs:
            return 0.0
        mu = sum(xs) / len(xs)
        return math.sqrt(sum((x - mu) ** 2 for x in xs) / len(xs))

    nan = math.nan
    return FrequencyFigures(
        cells=len(cell_list),
        intervals_mean=sum(pooled) / len(pooled) if pooled else nan,
        intervals_min=min(pooled) if pooled else nan,
        intervals_max=max(pooled) if pooled else nan,
        interval_std=_std(pooled),
        uniformity=_std(freqs),
        average_frequency=sum(freqs) / len(freqs) if freqs else 0.0,
        minimum_frequency=min(freqs) if freqs and unvisited == 0 else 0.0,
        average_idleness=(
            sum(per_cell_idleness) / len(per_cell_idleness) if per_cell_idleness else nan
        ),
        worst_idleness=max(pooled) if pooled else nan,
        exploration_time=exploration,
        unvisited_cells=unvisited,
    )
