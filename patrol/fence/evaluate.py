"""Point and fence-wide visit figures, from the exact model or from the seed's closed form.

Source: seed 001, §3.3 (the three criteria: average frequency, minimum frequency, uniformity)
and ``spec/interfaces.md`` (``netguide fop predict --json``: the ``fence`` figures).

Fence-wide figures are over points sampled densely and uniformly along the fence (``k``
cells per segment); what each figure is and how it reads the seed: docs/fence-patrol.md,
"Fence-wide figures". All standard deviations are population ones (``ddof = 0``).
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass
from enum import Enum

import numpy as np

from netguide.patrol.fence import closed_form
from netguide.patrol.fence.model import FloatArray, Patrol
from netguide.patrol.fence.simulate import simulate, steady_series

#: default number of sampled points per segment for fence-wide figures
SAMPLES_PER_SEGMENT = 48


class Method(Enum):
    """Which model produces the interval series."""

    SIMULATION = "simulation"
    CLOSED_FORM = "closed-form"


@dataclass(frozen=True)
class PointSeries:
    """The cyclic series of times between successive visits to one point (one period)."""

    at: float
    intervals: tuple[float, ...]

    @property
    def avg(self) -> float:
        return sum(self.intervals) / len(self.intervals)

    @property
    def max(self) -> float:
        return max(self.intervals)

    @property
    def frequency(self) -> float:
        return 1.0 / self.avg


@dataclass(frozen=True)
class FenceFigures:
    """Fence-wide figures over densely sampled points (see the module docstring)."""

    avg_interval: float
    max_interval: float
    std_interval: float
    std_frequency: float
    avg_frequency: float
    min_frequency: float
    point_std_interval: float
    samples: int

    def as_dict(self) -> dict[str, float | int]:
        return {
            "avg_interval": self.avg_interval,
            "max_interval": self.max_interval,
            "std_interval": self.std_interval,
            "std_frequency": self.std_frequency,
            "avg_frequency": self.avg_frequency,
            "min_frequency": self.min_frequency,
            "point_std_interval": self.point_std_interval,
            "samples": self.samples,
        }


@dataclass(frozen=True)
class Prediction:
    """Series at the requested points, fence-wide figures and the period of the patrol."""

    patrol: Patrol
    method: Method
    period: float
    points: tuple[PointSeries, ...]
    fence: FenceFigures


def dense_points(patrol: Patrol, per_segment: int = SAMPLES_PER_SEGMENT) -> FloatArray:
    """Centres of ``r·per_segment`` equal cells along the fence."""
    if per_segment < 1:
        raise ValueError(f"need at least one sample per segment, got {per_segment}")
    n = patrol.robots * per_segment
    return (np.arange(n, dtype=np.float64) + 0.5) * (patrol.fence.length / n)


def fence_figures(series: Sequence[PointSeries]) -> FenceFigures:
    """The fence-wide figures of points sampled uniformly along the fence."""
    if not series:
        raise ValueError("no sampled points")
    avgs = np.array([s.avg for s in series])
    pooled = np.concatenate([np.asarray(s.intervals) for s in series])
    freqs = 1.0 / avgs
    worst = float(pooled.max())
    return FenceFigures(
        avg_interval=float(avgs.mean()),
        max_interval=worst,
        std_interval=float(pooled.std()),
        std_frequency=float(freqs.std()),
        avg_frequency=float(freqs.mean()),
        min_frequency=1.0 / worst if worst > 0 else math.inf,
        point_std_interval=float(np.mean([np.std(s.intervals) for s in series])),
        samples=len(series),
    )


def closed_form_series(patrol: Patrol, points: FloatArray) -> list[tuple[float, ...]]:
    """The seed's Eq. 2 at every point."""
    out: list[tuple[float, ...]] = []
    for at in points:
        segment, p = patrol.locate(float(at))
        out.append(closed_form.series(patrol, segment, p))
    return out


def series_at(patrol: Patrol, points: FloatArray, method: Method) -> list[tuple[float, ...]]:
    if method is Method.CLOSED_FORM:
        return closed_form_series(patrol, points)
    return steady_series(patrol, points)[0]


def period(patrol: Patrol, method: Method) -> float:
    """One full cycle: exact from the simulation; ``2·(T(o·l/r) + t)`` in the closed form."""
    if method is Method.CLOSED_FORM:
        seg = patrol.segment_length
        travel = patrol.overlap * seg / patrol.fence.speed + patrol.motion.delay(
            patrol.overlap * seg
        )
        return 2 * (travel + patrol.motion.turn)
    return simulate(patrol, cycles=1).period


def predict(
    patrol: Patrol,
    points: Sequence[float],
    method: Method = Method.SIMULATION,
    per_segment: int = SAMPLES_PER_SEGMENT,
) -> Prediction:
    """Series at ``points`` (metres from the left end) and fence-wide figures."""
    asked = np.asarray(list(points), dtype=np.float64)
    dense = dense_points(patrol, per_segment)
    everything = np.concatenate([asked, dense])
    series = series_at(patrol, everything, method)
    rows = [PointSeries(float(x), s) for x, s in zip(everything, series, strict=True)]
    return Prediction(
        patrol=patrol,
        method=method,
        period=period(patrol, method),
        points=tuple(rows[: len(asked)]),
        fence=fence_figures(rows[len(asked) :]),
    )


def figures(
    patrol: Patrol, method: Method = Method.SIMULATION, per_segment: int = SAMPLES_PER_SEGMENT
) -> FenceFigures:
    """Only the fence-wide figures."""
    return predict(patrol, (), method, per_segment).fence
