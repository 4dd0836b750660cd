"""The seed's experiment replayed: noisy runs of FOP scored against the old and new models.

Source: seed 001, §4 (the experiment: 3 robots on a 5.40 m fence, turn about 6 s, sample points
at 45, 225, 255 and 285 cm, runs with ``o = 1`` and ``o = 2``) and §4.2 (Figure 5: the mean
prediction error of each model per point beside the observed spread; Figure 6: average
frequency, uniformity and minimum frequency per segment; the fence-wide standard deviation of
visits; two-tailed Z-tests).

The robots of a run follow the motion model with random noise: every leg draws a speed scale
``1 + N(0, σ_v)`` and a deviation scale ``1 + N(0, σ_d)``, every turn a duration
``t·(1 + N(0, σ_t))`` (scales clipped at 0.2 so time never runs backwards), from a generator
seeded by ``(seed, overlap, run)``: the same seed gives the same result. A run is simulated for
``cycles + 1`` cycles; the intervals ending in the last ``cycles`` are the observations, each
paired with the predicted interval at the same place in the cyclic series.

Predictions: ``old`` is the exact model with ``d ≡ 0`` (what the seed's reference [8]
assumed), ``new`` the exact model with the noise-free ``d``, ``closed_form`` the seed's Eq. 2.
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass

import numpy as np

from netguide.patrol.fence import closed_form
from netguide.patrol.fence.evaluate import SAMPLES_PER_SEGMENT, dense_points
from netguide.patrol.fence.model import FloatArray, Patrol, Robot
from netguide.patrol.fence.simulate import cycle_intervals, simulate, steady_series
from netguide.patrol.fence.trajectory import LegMotion
from netguide.patrol.fence.validate import overlap_problems

#: the models a run is scored against
MODELS = ("old", "new", "closed_form")
_FLOOR = 0.2


@dataclass(frozen=True)
class Noise:
    """Relative standard deviations of the per-leg speed and deviation and per-turn duration."""

    speed: float = 0.03
    delay: float = 0.2
    turn: float = 0.1

    def __post_init__(self) -> None:
        for name in ("speed", "delay", "turn"):
            value = getattr(self, name)
            if not (math.isfinite(value) and 0 <= value <= 0.5):
                raise ValueError(f"noise.{name} must be in [0, 0.5], got {value!r}")


@dataclass(frozen=True)
class DrawnNoise:
    """Pre-drawn scales for one run, indexed ``[robot − 1, counter]``."""

    speeds: FloatArray
    delays: FloatArray
    turns: FloatArray

    @classmethod
    def draw(
        cls, rng: np.random.Generator, robots: int, moves: int, *, turn: float, noise: Noise
    ) -> DrawnNoise:
        def scales(sd: float) -> FloatArray:
            return np.maximum(1.0 + rng.normal(0.0, sd, size=(robots, moves)), _FLOOR)

        return cls(scales(noise.speed), scales(noise.delay), turn * scales(noise.turn))

    def leg(self, robot: Robot, index: int) -> LegMotion:
        return LegMotion(float(self.speeds[robot - 1, index]), float(self.delays[robot - 1, index]))

    def turn(self, robot: Robot, index: int) -> float:
        return float(self.turns[robot - 1, index])


@dataclass(frozen=True)
class Experiment:
    """What to run: the patrol (its ``overlap`` is ignored), points, overlaps and runs."""

    patrol: Patrol
    points: tuple[float, ...]
    overlaps: tuple[int, ...]
    runs: Mapping[int, int]
    cycles: int = 1
    noise: Noise = Noise()
    seed: int = 1
    per_segment: int = SAMPLES_PER_SEGMENT

    def __post_init__(self) -> None:
        if self.cycles < 1:
            raise ValueError(f"cycles must be >= 1, got {self.cycles}")
        for o in self.overlaps:
            if not 1 <= o <= self.patrol.robots:
                raise ValueError(f"overlap {o} must be in 1..{self.patrol.robots}")
            if self.runs.get(o, 0) < 1:
                raise ValueError(f"overlap {o} needs at least one run")


@dataclass(frozen=True)
class ZTest:
    """Two-tailed Z-test of ``mean(observed − predicted) = 0``."""

    z: float
    p: float

    @classmethod
    def of(cls, residuals: FloatArray) -> ZTest:
        n = len(residuals)
        sd = float(residuals.std(ddof=1)) if n > 1 else 0.0
        mean = float(residuals.mean())
        if sd == 0.0:
            return cls(
                0.0 if mean == 0.0 else math.copysign(math.inf, mean), 1.0 if mean == 0.0 else 0.0
            )
        z = mean / (sd / math.sqrt(n))
        return cls(z, math.erfc(abs(z) / math.sqrt(2.0)))


@dataclass(frozen=True)
class PointError:
    """Figure 5: one sample point."""

    at: float
    segment: int
    observations: int
    observed_mean: float
    observed_sd: float
    error: Mapping[str, float]
    test: Mapping[str, ZTest]


@dataclass(frozen=True)
class SegmentFigures:
    avg_frequency: float
    uniformity: float
    min_frequency: float


@dataclass(frozen=True)
class SegmentRow:
    """Figure 6: one segment, per source (the models and ``observed``)."""

    segment: int
    figures: Mapping[str, SegmentFigures]


@dataclass(frozen=True)
class OverlapResult:
    overlap: int
    runs: int
    points: tuple[PointError, ...]
    segments: tuple[SegmentRow, ...]
    fence_std: Mapping[str, float]
    points_std: Mapping[str, float]
    overlaps_ok: bool


@dataclass(frozen=True)
class ExperimentResult:
    experiment: Experiment
    overlaps: tuple[OverlapResult, ...]


def _segment_figures(series: Sequence[Sequence[float]]) -> SegmentFigures:
    means = np.array([np.mean(s) for s in series])
    pooled = np.concatenate([np.asarray(s, dtype=np.float64) for s in series])
    return SegmentFigures(
        float((1.0 / means).mean()), float(pooled.std()), float(1.0 / pooled.max())
    )


def _predictions(patrol: Patrol, points: FloatArray) -> dict[str, list[tuple[float, ...]]]:
    out = {"old": steady_series(patrol.old(), points)[0], "new": steady_series(patrol, points)[0]}
    if patrol.fence.uniform:
        out["closed_form"] = [closed_form.series(patrol, *patrol.locate(float(x))) for x in points]
    return out


def _observe(
    patrol: Patrol, points: FloatArray, exp: Experiment, run: int
) -> tuple[list[list[float]], bool]:
    """Observed intervals per point (aligned with the series) of one noisy run, and whether
    the robots kept clear of one another."""
    rng = np.random.default_rng([exp.seed, patrol.overlap, run])
    moves = 2 * (exp.cycles + 1)
    noise = DrawnNoise.draw(rng, patrol.robots, moves, turn=patrol.motion.turn, noise=exp.noise)
    trajectory = simulate(patrol, cycles=exp.cycles + 1, perturbation=noise)
    per_point: list[list[float]] = [[] for _ in points]
    for cycle in range(1, exp.cycles + 1):
        for k, intervals in enumerate(cycle_intervals(trajectory, points, cycle)):
            per_point[k].extend(intervals)
    return per_point, not overlap_problems(trajectory)


def run_overlap(exp: Experiment, overlap: int) -> OverlapResult:
    patrol = exp.patrol.with_overlap(overlap)
    asked = np.asarray(exp.points, dtype=np.float64)
    dense = dense_points(patrol, exp.per_segment)
    everything = np.concatenate([asked, dense])
    predicted = _predictions(patrol, everything)
    observed: list[list[float]] = [[] for _ in everything]
    aligned: dict[str, list[list[float]]] = {m: [[] for _ in everything] for m in predicted}
    ok = True
    for run in range(exp.runs[overlap]):
        seen, clean = _observe(patrol, everything, exp, run)
        ok = ok and clean
        for k, values in enumerate(seen):
            for model, series in predicted.items():
                if len(values) != exp.cycles * len(series[k]):
                    raise ValueError(f"visits at {everything[k]:.4g} m out of order in run {run}")
                aligned[model][k].extend(list(series[k]) * exp.cycles)
            observed[k].extend(values)

    points: list[PointError] = []
    for k, at in enumerate(asked):
        obs = np.asarray(observed[k])
        width = len(predicted["new"][k])
        by_index = obs.reshape(-1, width)
        spread = float(np.sqrt(by_index.var(axis=0, ddof=1).mean())) if len(by_index) > 1 else 0.0
        errors, tests = {}, {}
        for model in predicted:
            residual = obs - np.asarray(aligned[model][k])
            errors[model] = float(np.abs(residual).mean())
            tests[model] = ZTest.of(residual)
        points.append(
            PointError(
                float(at),
                patrol.locate(float(at))[0],
                len(obs),
                float(obs.mean()),
                spread,
                errors,
                tests,
            )
        )

    offset = len(asked)
    segments: list[SegmentRow] = []
    for i in range(1, patrol.robots + 1):
        idx = [offset + k for k, x in enumerate(dense) if patrol.locate(float(x))[0] == i]
        figs = {m: _segment_figures([predicted[m][k] for k in idx]) for m in predicted}
        figs["observed"] = _segment_figures([observed[k] for k in idx])
        segments.append(SegmentRow(i, figs))

    def pooled_std(rows: Sequence[Sequence[float]]) -> float:
        if not rows:
            return math.nan
        return float(np.concatenate([np.asarray(r, dtype=np.float64) for r in rows]).std())

    fence_std = {m: pooled_std(predicted[m][offset:]) for m in predicted}
    fence_std["observed"] = pooled_std(observed[offset:])
    points_std = {m: pooled_std(predicted[m][:offset]) for m in predicted}
    points_std["observed"] = pooled_std(observed[:offset])
    return OverlapResult(
        overlap, exp.runs[overlap], tuple(points), tuple(segments), fence_std, points_std, ok
    )


def run(exp: Experiment) -> ExperimentResult:
    """Every overlap of the experiment."""
    return ExperimentResult(exp, tuple(run_overlap(exp, o) for o in exp.overlaps))
