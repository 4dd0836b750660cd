"""A deployed fence patrol scored against the model, epoch by epoch and point by point
(docs/fence-patrol.md, "In the runtime"; the comparison of seed 001, §4.2, Figure 5).

For each epoch (a fleet on one segmentation, :mod:`netguide.launch.missions.fence.monitor`) with measured
cycles: per sample point the measured intervals (from the monitor's visits) beside the exact
noise-free model of that fleet (``new``: ``len(layout)`` robots, overlap ``min(o, r)``), the
same with ``d ≡ 0`` (``old``) and the seed's closed form where it applies, each as the mean
absolute difference over the aligned intervals (``error``), and the largest one
(``max_error``).

*Within the injected noise.* The noise-free model is off by the noise itself and by the
barrier's bias (it waits for the slowest noisy robot, so intervals run long). Two references
account for it:

- ``replay_max_error``: the exact model replayed over the epoch with the run's own noise draws
  (each survivor's table continued from where its counters stood at the epoch's start); the
  largest difference from the measured intervals. ``within_noise`` is ``replay_max_error <=
  1e-6`` s: everything the measurement differs from the noise-free model by is the injected
  noise;
- ``band``: the same fleet simulated with :data:`NOISE_DRAWS` independent draws of the
  configured noise over as many measured cycles, the mean and standard deviation of a point's
  mean interval across them, and ``z``, the measured mean's distance from the band's mean in
  band deviations: how unusual this run's draw was.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np

from netguide.launch.missions.fence.monitor import Assembled, Epoch, visit_lists
from netguide.patrol.fence import closed_form
from netguide.patrol.fence import experiment as fexp
from netguide.patrol.fence.evaluate import Method, PointSeries, dense_points, fence_figures, predict
from netguide.patrol.fence.model import Patrol
from netguide.patrol.fence.simulate import intervals_in, simulate, steady_series, visit_times
from netguide.patrol.fence.trajectory import LegMotion, Perturbation, Trajectory

#: independent noise draws behind ``band``, and the most cycles each runs
NOISE_DRAWS = 32
BAND_CYCLES = 20
#: ``within_noise``: the largest difference (s) from the replayed model
EXACT = 1e-6


@dataclass(frozen=True)
class Continued:
    """A run's noise table seen from an epoch's start: epoch rank ``k`` is robot
    ``robots[k − 1]``, its leg and turn counters shifted by ``offsets[k − 1]``."""

    noise: Perturbation
    robots: tuple[int, ...]
    offsets: tuple[int, ...]

    def leg(self, robot: int, index: int) -> LegMotion:
        return self.noise.leg(self.robots[robot - 1], self.offsets[robot - 1] + index)

    def turn(self, robot: int, index: int) -> float:
        return self.noise.turn(self.robots[robot - 1], self.offsets[robot - 1] + index)


def replay(run: Assembled, epoch: Epoch, patrol: Patrol, noise: Perturbation) -> Trajectory:
    """The exact model of the epoch's fleet from the epoch's start, with the run's noise."""
    start = epoch.cycles[0].start
    offsets = tuple(
        sum(1 for g in run.trajectory.legs if g.robot == r and g.depart < start)
        for r in epoch.layout
    )
    pe = epoch_patrol(patrol, epoch.layout)
    return simulate(pe, len(epoch.cycles), Continued(noise, epoch.layout, offsets))


def epoch_patrol(patrol: Patrol, layout: Sequence[int]) -> Patrol:
    r = len(layout)
    return patrol.with_robots(r, min(patrol.overlap, r))


def noise_band(
    patrol: Patrol, points: np.ndarray, cycles: int, *, noise: fexp.Noise, seed: int
) -> tuple[np.ndarray, np.ndarray]:
    """Mean and standard deviation, over independent noise draws, of each point's mean
    interval in ``cycles`` measured cycles (after one warm-up cycle). Beyond
    :data:`BAND_CYCLES` cycles the draws run that many and the deviation is scaled by
    ``sqrt(BAND_CYCLES / cycles)`` (every cycle restarts from the base segments)."""
    run_cycles = min(cycles, BAND_CYCLES)
    means = np.zeros((NOISE_DRAWS, len(points)))
    for j in range(NOISE_DRAWS):
        rng = np.random.default_rng([seed, patrol.robots, patrol.overlap, 7919, j])
        drawn = fexp.DrawnNoise.draw(
            rng, patrol.robots, 2 * (run_cycles + 1), turn=patrol.motion.turn, noise=noise
        )
        run = simulate(patrol, cycles=run_cycles + 1, perturbation=drawn)
        seen = visit_times(run, points)
        per: list[list[float]] = [[] for _ in points]
        for c in range(1, run_cycles + 1):
            got = intervals_in(seen, run.releases[c], run.releases[c + 1])
            for k, iv in enumerate(got):
                per[k].extend(iv)
        means[j] = [np.mean(v) if v else math.nan for v in per]
    scale = math.sqrt(run_cycles / cycles)
    return means.mean(axis=0), scale * means.std(axis=0, ddof=1)


def _predicted(patrol: Patrol, points: np.ndarray) -> dict[str, list[tuple[float, ...]]]:
    out = {"new": steady_series(patrol, points)[0], "old": steady_series(patrol.old(), points)[0]}
    if patrol.fence.uniform:
        out["closed_form"] = [closed_form.series(patrol, *patrol.locate(float(x))) for x in points]
    return out


def _model_errors(
    obs: np.ndarray,
    per_cycle: list[tuple[float, ...]],
    predicted: dict[str, tuple[float, ...]],
    *,
    tested: bool,
) -> dict[str, Any]:
    """A point's mean (and, for the new model, largest) error against each model whose
    series has as many intervals as the new model's, with Z-tests when ``tested``."""
    series = predicted["new"]
    out: dict[str, Any] = {}
    errors, tests = {}, {}
    for model, s in predicted.items():
        if len(s) != len(series):
            continue
        residual = obs - np.tile(np.asarray(s), len(per_cycle))
        errors[model] = float(np.abs(residual).mean())
        if model == "new":
            out["max_error"] = float(np.abs(residual).max())
        if tested:
            t = fexp.ZTest.of(residual)
            tests[model] = {"z": t.z, "p": t.p}
    out["error"] = errors
    if tests:
        out["z_test"] = tests
    return out


def _replay_gap(per_cycle: list[tuple[float, ...]], replayed: list[tuple[float, ...]]) -> float:
    """The largest difference between a point's measured and replayed intervals, cycle by
    cycle (infinite where their numbers differ)."""
    gaps = [
        max((abs(a - b) for a, b in zip(iv, rp, strict=True)), default=0.0)
        if len(iv) == len(rp)
        else math.inf
        for iv, rp in zip(per_cycle, replayed, strict=True)
    ]
    return max(gaps, default=0.0)


def _fence_wide(
    pe: Patrol,
    points: Sequence[float],
    dense: np.ndarray,
    *,
    observed: list[list[float]],
    periods: list[float],
    per_segment: int,
) -> dict[str, Any]:
    """An epoch's fence-wide figures, measured over the ``dense`` points and predicted by
    the exact model, and its mean period beside the predicted one."""
    out: dict[str, Any] = {}
    dense_series = [
        PointSeries(float(x), tuple(observed[k])) for k, x in enumerate(dense) if observed[k]
    ]
    if dense_series:
        out["measured"] = fence_figures(dense_series).as_dict()
    prediction = predict(pe, list(points), Method.SIMULATION, per_segment)
    out["predicted"] = prediction.fence.as_dict()
    out["period"] = sum(periods) / len(periods)
    out["predicted_period"] = prediction.period
    return out


def score_epoch(
    run: Assembled,
    epoch: Epoch,
    patrol: Patrol,
    points: Sequence[float],
    *,
    per_segment: int,
    noise: fexp.Noise | None,
    seed: int,
    drawn: Perturbation,
) -> dict[str, Any]:
    """One epoch's figures (see the module docstring); ``drawn``: the run's noise table."""
    pe = epoch_patrol(patrol, epoch.layout)
    cycles = {c.cycle: c for c in epoch.cycles}
    measured = epoch.measured
    row: dict[str, Any] = {
        "members": list(epoch.layout),
        "robots": pe.robots,
        "overlap": pe.overlap,
        "cycles": [epoch.cycles[0].cycle, epoch.cycles[-1].cycle],
        "measured_cycles": measured,
        "start": epoch.cycles[0].start,
        "end": epoch.cycles[-1].end,
    }
    if not measured:
        row["points"] = []
        return row
    asked = np.asarray(points, dtype=np.float64)
    dense = dense_points(pe, per_segment)
    everything = np.concatenate([asked, dense])
    visits = visit_lists(run.trajectory, everything, run.leave)
    observed: list[list[float]] = [[] for _ in everything]
    per_cycle: list[list[tuple[float, ...]]] = [[] for _ in everything]
    for c in measured:
        for k, iv in enumerate(intervals_in(visits, cycles[c].start, cycles[c].end)):
            observed[k].extend(iv)
            per_cycle[k].append(iv)
    predicted = _predicted(pe, asked)
    band = (
        noise_band(pe, asked, len(measured), noise=noise, seed=seed) if noise is not None else None
    )
    again = replay(run, epoch, patrol, drawn)
    first = epoch.cycles[0].cycle
    seen = visit_times(again, asked)
    rel = again.releases
    replayed = [intervals_in(seen, rel[c - first], rel[c - first + 1]) for c in measured]
    rows = []
    for k, at in enumerate(asked):
        obs = np.asarray(observed[k])
        series = predicted["new"][k]
        aligned = all(len(iv) == len(series) for iv in per_cycle[k])
        entry: dict[str, Any] = {
            "at": float(at),
            "segment": pe.locate(float(at))[0],
            "visitors": pe.visited_by(pe.locate(float(at))[0]),
            "intervals": len(obs),
            "observed_mean": float(obs.mean()) if len(obs) else None,
            "observed_max": float(obs.max()) if len(obs) else None,
            "predicted_mean": float(np.mean(series)),
            "predicted_max": float(np.max(series)),
            "aligned": aligned,
        }
        if aligned and len(obs):
            by_model = {model: p[k] for model, p in predicted.items()}
            entry.update(_model_errors(obs, per_cycle[k], by_model, tested=noise is not None))
        entry["replay_max_error"] = _replay_gap(per_cycle[k], [rp[k] for rp in replayed])
        entry["within_noise"] = entry["replay_max_error"] <= EXACT
        if band is not None and len(obs) and band[1][k] > 0:
            entry["band"] = {"mean": float(band[0][k]), "sd": float(band[1][k])}
            entry["z"] = (float(obs.mean()) - float(band[0][k])) / float(band[1][k])
        rows.append(entry)
    row["points"] = rows
    periods = [cycles[c].end - cycles[c].start for c in measured]
    wide = _fence_wide(
        pe, points, dense, observed=observed[len(asked) :], periods=periods, per_segment=per_segment
    )
    row.update(wide)
    return row
