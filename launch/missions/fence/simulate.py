"""``mission: fence-patrol`` under ``netguide simulate`` (interfaces.md "Run directory").

One FOP patrol (docs/fence-patrol.md) run in one process with the exact event-driven model
(:func:`netguide.patrol.fence.simulate.simulate`), optionally with the per-leg motion noise of
``netguide fop experiment``, and scored as that experiment scores a run
(:func:`netguide.patrol.fence.experiment.run_overlap`: per point the error of the old model,
the new model and the closed form, Figure 5; per segment, Figure 6). A monitor's view of the
run is written as ``visits.csv``: every visit of a robot to a sample point (a pass, or the
arrival and the departure of a robot that stops on it), ``cell_or_point`` the point in metres
from the left end.

The ``fence_patrol:`` section is
:class:`netguide.launch.config.fence.FencePatrolConfig`; the top-level ``seed`` seeds the noise
and a top-level ``robots.count`` stands in for ``fence_patrol.robots``.

Files: ``config.yaml`` (resolved), ``visits.csv``, ``metrics.csv`` (one row per FOP cycle:
its start and duration), ``summary.json`` (measured fence-wide figures of
:func:`netguide.patrol.fence.evaluate.fence_figures` at the top level, the exact model's
prediction beside them, idleness, per-point and per-segment comparison, ``collisions`` from
:func:`netguide.patrol.fence.validate.overlap_problems`) and ``report.html``. There is no
roadmap or trace: fence robots sit at real-valued positions on a line, not on vertices.
"""

from __future__ import annotations

import math
import time
from collections.abc import Mapping
from dataclasses import replace
from pathlib import Path
from typing import Any

import numpy as np

from netguide.launch.config.fence import (
    SECTION,
    ExperimentConfig,
    FencePatrolConfig,
    NoiseConfig,
)
from netguide.launch.config.model import Config, check_top_level, dump_config, top_level_robots
from netguide.launch.errors import InputError
from netguide.launch.missions.fence.inputs import build_experiment
from netguide.launch.output.rundir import RunDir
from netguide.launch.progress import reporter
from netguide.patrol.fence import experiment as fexp
from netguide.patrol.fence.evaluate import (
    Method,
    PointSeries,
    Prediction,
    dense_points,
    fence_figures,
    predict,
)
from netguide.patrol.fence.model import Fence, Motion, Patrol
from netguide.patrol.fence.simulate import Trajectory, cycle_intervals, simulate, visit_times
from netguide.patrol.fence.validate import continuity_problems, overlap_problems


def fence_config(
    cfg: Config, base: Path | None, *, deployed: bool = False
) -> tuple[FencePatrolConfig, fexp.Experiment]:
    """The validated section (defaults filled in) and the experiment of one run it describes.

    ``deployed``: for ``netguide run``, where ``faults`` apply (``simulate`` refuses them)."""
    if deployed:
        check_top_level(cfg.model_copy(update={"faults": []}), SECTION)
    else:
        check_top_level(cfg, SECTION)
    sec = cfg.fence_patrol
    if sec is None:
        raise InputError(f"field '{SECTION}': missing")
    top = top_level_robots(cfg)
    if sec.robots is not None and top is not None and sec.robots != top:
        raise InputError(
            f"field 'robots.count': {top} disagrees with '{SECTION}.robots' ({sec.robots}); "
            "give one of them"
        )
    robots = sec.robots if sec.robots is not None else top
    if robots is None:
        raise InputError(f"field '{SECTION}.robots': missing")
    if sec.overlap > robots:
        raise InputError(f"field '{SECTION}.overlap': {sec.overlap} must be in 1..{robots}")
    points = sec.points
    if points is None:
        try:
            cuts = Patrol(Fence(sec.length, sec.velocity), robots, 1, Motion(sec.turn)).boundaries
        except ValueError as err:
            raise InputError(f"{SECTION}: {err}") from None
        points = [(a + b) / 2 for a, b in zip(cuts, cuts[1:], strict=False)]
    sec = sec.model_copy(update={"robots": robots, "points": points})
    o = sec.overlap
    spec = ExperimentConfig(
        length=sec.length,
        robots=robots,
        velocity=sec.velocity,
        turn=sec.turn,
        delay=sec.delay,
        points=points,
        overlaps=[o],
        runs={o: 1},
        cycles=sec.cycles,
        noise=sec.noise or NoiseConfig(speed=0, delay=0, turn=0),
        seed=cfg.seed,
        samples_per_segment=sec.samples_per_segment,
    )
    return sec, build_experiment(spec, SECTION, base, None)


def draw_noise(exp: fexp.Experiment, overlap: int, moves: int | None = None) -> fexp.DrawnNoise:
    """The motion noise of run 0 (as :func:`fexp.run_overlap` draws it), ``moves`` legs and
    turns per robot. Beyond the ``2 * (cycles + 1)`` the simulation uses, the table goes on
    with further draws from the same generator, so its first columns never change."""
    patrol = exp.patrol.with_overlap(overlap)
    rng = np.random.default_rng([exp.seed, overlap, 0])
    used = 2 * (exp.cycles + 1)
    noise = fexp.DrawnNoise.draw(rng, patrol.robots, used, turn=patrol.motion.turn, noise=exp.noise)
    if moves is None or moves <= used:
        return noise
    more = fexp.DrawnNoise.draw(
        rng, patrol.robots, moves - used, turn=patrol.motion.turn, noise=exp.noise
    )
    return fexp.DrawnNoise(
        np.concatenate([noise.speeds, more.speeds], axis=1),
        np.concatenate([noise.delays, more.delays], axis=1),
        np.concatenate([noise.turns, more.turns], axis=1),
    )


def run_trajectory(exp: fexp.Experiment, overlap: int) -> Trajectory:
    """The run that :func:`fexp.run_overlap` scores as run 0: same patrol, same noise draw."""
    patrol = exp.patrol.with_overlap(overlap)
    return simulate(patrol, cycles=exp.cycles + 1, perturbation=draw_noise(exp, overlap))


def measured_series(trajectory: Trajectory, points: np.ndarray) -> list[PointSeries]:
    """Per point, the intervals ending in the measured cycles (all but the first)."""
    per_point: list[list[float]] = [[] for _ in points]
    for c in range(1, trajectory.cycles):
        for k, iv in enumerate(cycle_intervals(trajectory, points, c)):
            per_point[k].extend(iv)
    return [PointSeries(float(x), tuple(iv)) for x, iv in zip(points, per_point, strict=True)]


def visits_rows(
    trajectory: Trajectory, points: list[float], leave: Mapping[int, float] | None = None
) -> list[dict[str, Any]]:
    """Every visit of every robot to the sample points, in time order; none of a robot in
    ``leave`` after it left the line."""
    at = np.asarray(points, dtype=np.float64)
    rows: list[tuple[float, int, float]] = []
    for robot in range(1, trajectory.patrol.robots + 1):
        own = replace(
            trajectory,
            legs=tuple(g for g in trajectory.legs if g.robot == robot),
            stays=tuple(s for s in trajectory.stays if s.robot == robot),
        )
        until = leave.get(robot, math.inf) if leave else math.inf
        for x, times in zip(points, visit_times(own, at), strict=True):
            rows.extend((float(t), robot, x) for t in times if t <= until)
    rows.sort()
    return [
        {"time": round(t, 6), "robot": robot, "cell_or_point": f"{x:g}"} for t, robot, x in rows
    ]


def trajectory_json(t: Trajectory) -> dict[str, Any]:
    """``trajectory.json``'s legs, stays and releases (docs/fence-patrol.md, "As a mission")."""
    return {
        "robots": t.patrol.robots,
        "releases": list(t.releases),
        "legs": [
            {
                "robot": g.robot,
                "cycle": g.cycle,
                "forward": g.forward,
                "start": g.start,
                "end": g.end,
                "depart": g.depart,
                "arrive": g.arrive,
                "speed": g.motion.speed,
                "delay": g.motion.delay,
            }
            for g in t.legs
        ],
        "stays": [
            {"robot": s.robot, "position": s.position, "since": s.since, "until": s.until}
            for s in t.stays
        ],
    }


def json_safe(data: Any) -> Any:
    """JSON has no infinities or NaN: they become ``null``."""
    if isinstance(data, float):
        return data if math.isfinite(data) else None
    if isinstance(data, dict):
        return {k: json_safe(v) for k, v in data.items()}
    if isinstance(data, list | tuple):
        return [json_safe(v) for v in data]
    return data


def _idleness(series: list[PointSeries]) -> tuple[float, float]:
    """Time-averaged idleness ``Σ I² / (2 Σ I)`` per point, averaged; worst = longest interval."""
    per_point = [
        sum(i * i for i in s.intervals) / (2 * sum(s.intervals)) for s in series if s.intervals
    ]
    pooled = [i for s in series for i in s.intervals]
    if not per_point:
        return math.nan, math.nan
    return sum(per_point) / len(per_point), max(pooled)


def resolved_config(cfg: Config, sec: FencePatrolConfig, base: Path | None) -> Config:
    """``cfg`` with the section's defaults filled in and a delay table's path made absolute
    (``config.yaml`` of the run directory repeats the run)."""
    section = sec
    if isinstance(sec.delay, str) and sec.delay.startswith("table:") and base is not None:
        table = Path(sec.delay[len("table:") :])
        if not table.is_absolute():
            section = sec.model_copy(update={"delay": f"table:{(base / table).resolve()}"})
    return cfg.model_copy(
        update={
            "fence_patrol": section,
            "robots": cfg.robots.model_copy(update={"count": sec.robots}),
        }
    )


def _point_rows(
    patrol: Patrol,
    sampled: list[PointSeries],
    prediction: Prediction,
    score: fexp.OverlapResult,
    *,
    noisy: bool,
) -> list[dict[str, Any]]:
    """Per sample point: what was measured, what the exact model predicts, and the errors of
    the models as the experiment scores them (with Z-tests when the run is noisy)."""
    rows = []
    for s, p, err in zip(sampled, prediction.points, score.points, strict=True):
        segment = patrol.locate(s.at)[0]
        row: dict[str, Any] = {
            "at": s.at,
            "segment": segment,
            "visitors": patrol.visited_by(segment),
            "intervals": len(s.intervals),
            "observed_mean": s.avg if s.intervals else None,
            "observed_max": s.max if s.intervals else None,
            "observed_sd": err.observed_sd,
            "predicted_mean": p.avg,
            "predicted_max": p.max,
            "error": dict(err.error),
        }
        if noisy:
            row["z_test"] = {m: {"z": t.z, "p": t.p} for m, t in err.test.items()}
        rows.append(row)
    return rows


def simulate_mission(cfg: Config, base: Path | None, out: Path) -> dict[str, Any]:
    """Run the fence patrol of ``cfg`` in one process and write the run directory ``out``."""
    start = time.perf_counter()
    sec, exp = fence_config(cfg, base)
    o = sec.overlap
    rep = reporter()
    rep.step(f"fence patrol: {sec.robots} robots, {exp.cycles} cycles: simulating", force=True)
    patrol = exp.patrol.with_overlap(o)
    noisy = any(v > 0 for v in (exp.noise.speed, exp.noise.delay, exp.noise.turn))
    points = list(exp.points)

    trajectory = run_trajectory(exp, o)
    score = fexp.run_overlap(exp, o)
    prediction = predict(patrol, points, Method.SIMULATION, exp.per_segment)
    old = predict(patrol.old(), points, Method.SIMULATION, exp.per_segment)
    dense = measured_series(trajectory, dense_points(patrol, exp.per_segment))
    sampled = measured_series(trajectory, np.asarray(points, dtype=np.float64))
    measured = fence_figures(dense)
    avg_idle, worst_idle = _idleness(dense)
    collisions = overlap_problems(trajectory)
    illegal = continuity_problems(trajectory)
    releases = trajectory.releases
    measured_cycles = [b - a for a, b in zip(releases[1:], releases[2:], strict=False)]

    rep.step(
        f"fence patrol: {len(trajectory.legs)} legs simulated and scored; writing {out}",
        force=True,
    )
    point_rows = _point_rows(patrol, sampled, prediction, score, noisy=noisy)
    summary: dict[str, Any] = {
        "mission": "fence-patrol",
        "robots": patrol.robots,
        "overlap": o,
        "length": patrol.fence.length,
        "velocity": patrol.fence.speed,
        "turn": patrol.motion.turn,
        "delay": patrol.motion.delay.spec,
        "noise": vars(exp.noise) if noisy else None,
        "cycles": len(measured_cycles),
        "period": sum(measured_cycles) / len(measured_cycles),
        "predicted_period": prediction.period,
        **measured.as_dict(),
        "average_idleness": avg_idle,
        "worst_idleness": worst_idle,
        "idleness_note": "time-averaged idleness of a point = sum(I^2) / (2 sum(I)) over its "
        "measured intervals I, averaged over the sampled points; worst idleness = longest "
        "interval",
        "figures_note": "top-level interval and frequency figures are measured over the "
        "densely sampled points in the measured cycles; 'predicted' is the exact noise-free "
        "model, 'old_model' the same with d = 0",
        "predicted": prediction.fence.as_dict(),
        "old_model": old.fence.as_dict(),
        "fence_std_interval": dict(score.fence_std),
        "points": point_rows,
        "segments": [
            {"segment": s.segment, **{src: vars(f) for src, f in s.figures.items()}}
            for s in score.segments
        ],
        "collisions": len(collisions),
        "illegal_moves": len(illegal),
        "conflicts": (collisions + illegal)[:20],
        "stuck": False,
        "wall_s": 0.0,
        "processes": 1,
    }
    rd = RunDir(out)
    rd.write_text("config.yaml", dump_config(resolved_config(cfg, sec, base)))
    rd.write_csv("visits.csv", visits_rows(trajectory, points))
    rd.write_csv(
        "metrics.csv",
        [
            {"cycle": c, "start": round(a, 6), "period": round(b - a, 6)}
            for c, (a, b) in enumerate(zip(releases, releases[1:], strict=False))
        ],
    )
    rd.write_json("trajectory.json", json_safe(trajectory_json(trajectory)))
    summary["wall_s"] = time.perf_counter() - start
    summary = json_safe(summary)
    rd.write_json("summary.json", summary)
    from netguide.launch.output.report import write_report

    write_report(out)
    return summary
