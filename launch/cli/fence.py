"""``netguide fop``: fence patrol (FOP) as a tool — predict, optimise, inverse questions, and the
seed's experiment. The algorithms live in :mod:`netguide.patrol.fence`; this module parses and
checks the input, calls them and prints (text or ``--json``) or writes an SVG plot.
"""

from __future__ import annotations

import argparse
import json
import sys
from collections.abc import Sequence
from pathlib import Path
from typing import Any

from netguide.launch.errors import InputError
from netguide.launch.missions.fence.inputs import (
    DEFAULT_EXPERIMENT,
    build_experiment,
    integer,
    load_experiment,
    number,
    parse_delay,
)
from netguide.launch.missions.fence.simulate import json_safe
from netguide.patrol.fence import experiment as fexp
from netguide.patrol.fence.evaluate import (
    Method,
    PointSeries,
    Prediction,
    dense_points,
    predict,
    series_at,
)
from netguide.patrol.fence.model import Fence, Motion, NoDelay, Patrol
from netguide.patrol.fence.optimize import Optimum, optimize, robots_for_overlap, turn_changes
from netguide.patrol.fence.svg import Panel, interval_plot

PLOT_SAMPLES = 24


# -- input ---------------------------------------------------------------------------------


def _patrol(args: argparse.Namespace, overlap_text: str | None) -> Patrol:
    length = number(args.length, "--length")
    robots = integer(args.robots, "--robots")
    overlap = 1 if overlap_text is None else integer(overlap_text, "--overlap")
    if overlap > robots:
        raise InputError(f"--overlap: {overlap} must be in 1..{robots} (the number of robots)")
    fence = Fence(length, number(args.velocity, "--velocity"))
    motion = Motion(number(args.turn, "--turn", strict=False), parse_delay(args.delay))
    return Patrol(fence, robots, overlap, motion)


def _points(text: str | None, patrol: Patrol) -> list[float]:
    if text is None:  # default: the middle of every segment
        cuts = patrol.boundaries
        return [(a + b) / 2 for a, b in zip(cuts, cuts[1:], strict=False)]
    out = []
    for item in text.split(","):
        at = number(item, "--points", strict=False)
        if at > patrol.fence.length:
            raise InputError(
                f"--points: {at:g} m is beyond the fence end ({patrol.fence.length:g} m)"
            )
        out.append(at)
    return out


def _method(args: argparse.Namespace) -> Method:
    return Method.CLOSED_FORM if args.closed_form else Method.SIMULATION


# -- output --------------------------------------------------------------------------------


def _model_json(patrol: Patrol, method: Method, samples: int) -> dict[str, Any]:
    return {
        "length": patrol.fence.length,
        "robots": patrol.robots,
        "overlap": patrol.overlap,
        "velocity": patrol.fence.speed,
        "turn": patrol.motion.turn,
        "delay": patrol.motion.delay.spec,
        "method": method.value,
        "samples_per_segment": samples,
    }


def _points_json(points: Sequence[PointSeries]) -> list[dict[str, Any]]:
    return [
        {"at": s.at, "intervals": list(s.intervals), "avg": s.avg, "max": s.max} for s in points
    ]


def _prediction_json(pred: Prediction) -> dict[str, Any]:
    return {
        "period": pred.period,
        "points": _points_json(pred.points),
        "fence": pred.fence.as_dict(),
    }


def _optimum_json(opt: Optimum) -> dict[str, Any]:
    return {
        "by_criterion": dict(opt.by_criterion),
        "table": [{"overlap": row.overlap, **row.figures.as_dict()} for row in opt.table],
    }


def _print_json(data: Any) -> None:
    json.dump(json_safe(data), sys.stdout, indent=2, allow_nan=False)
    sys.stdout.write("\n")


def _write(path_text: str, text: str, option: str) -> None:
    path = Path(path_text)
    try:
        path.write_text(text, encoding="utf-8")
    except OSError as err:
        raise InputError(f"{option}: cannot write {path}: {err.strerror or err}") from None


def _panel(patrol: Patrol, method: Method, title: str) -> Panel:
    dense = dense_points(patrol, PLOT_SAMPLES)
    new = series_at(patrol, dense, method)
    old = series_at(patrol.old(), dense, method)
    return Panel(
        title,
        [PointSeries(float(x), s) for x, s in zip(dense, new, strict=True)],
        patrol.boundaries,
        [PointSeries(float(x), s) for x, s in zip(dense, old, strict=True)]
        if not isinstance(patrol.motion.delay, NoDelay)
        else [],
    )


def _figures_line(name: str, f: dict[str, Any]) -> str:
    return (
        f"{name:>10}  avg {f['avg_interval']:9.3f} s   max {f['max_interval']:9.3f} s   "
        f"std {f['std_interval']:8.3f} s   std freq {f['std_frequency']:.5f} Hz"
    )


# -- commands ------------------------------------------------------------------------------


def cmd_predict(args: argparse.Namespace) -> int:
    patrol = _patrol(args, args.overlap)
    method = _method(args)
    samples = integer(args.samples, "--samples")
    points = _points(args.points, patrol)
    try:
        new = predict(patrol, points, method, samples)
        old = predict(patrol.old(), points, method, samples)
    except ValueError as err:
        raise InputError(f"--closed-form: {err}") from None
    if args.plot:
        title = f"o = {patrol.overlap}: {patrol.robots} robots, {method.value}"
        _write(
            args.plot,
            interval_plot(
                [_panel(patrol, method, title)],
                patrol.fence.length,
                f"visit intervals, d = {patrol.motion.delay.spec}",
            ),
            "--plot",
        )
    data: dict[str, Any] = {
        "model": {**_model_json(patrol, method, samples), "period": new.period},
        "points": _points_json(new.points),
        "fence": new.fence.as_dict(),
        "old_model": _prediction_json(old),
    }
    if args.json:
        _print_json(data)
        return 0
    print(
        f"FOP {method.value}: l = {patrol.fence.length:g} m, r = {patrol.robots}, "
        f"o = {patrol.overlap}, v = {patrol.fence.speed:g} m/s, t = {patrol.motion.turn:g} s, "
        f"d = {patrol.motion.delay.spec}; period {new.period:.3f} s (old model {old.period:.3f} s)"
    )
    for s, o in zip(new.points, old.points, strict=True):
        series = ", ".join(f"{x:.3f}" for x in s.intervals)
        print(
            f"  {s.at:8.3f} m  avg {s.avg:8.3f}  max {s.max:8.3f}  [{series}]  (old avg {o.avg:.3f})"
        )
    print(_figures_line("fence", data["fence"]))
    print(_figures_line("old model", data["old_model"]["fence"]))
    return 0


def cmd_optimize(args: argparse.Namespace) -> int:
    patrol = _patrol(args, None)
    method = _method(args)
    samples = integer(args.samples, "--samples")
    try:
        answer = optimize(patrol, method, samples)
    except ValueError as err:
        raise InputError(f"--closed-form: {err}") from None
    if args.plot:
        panels = [
            _panel(patrol.with_overlap(o), method, f"o = {o}") for o in range(1, patrol.robots + 1)
        ]
        heading = f"visit intervals, {patrol.robots} robots, d = {patrol.motion.delay.spec}"
        _write(args.plot, interval_plot(panels, patrol.fence.length, heading), "--plot")
    data = {
        "model": _model_json(patrol, method, samples),
        **_optimum_json(answer.new),
        "old_model": _optimum_json(answer.old),
    }
    if args.json:
        _print_json(data)
        return 0
    print(
        f"best overlap (l = {patrol.fence.length:g} m, r = {patrol.robots}, "
        f"v = {patrol.fence.speed:g} m/s, t = {patrol.motion.turn:g} s, d = {patrol.motion.delay.spec}):"
    )
    for name, o in answer.new.by_criterion.items():
        print(f"  {name:>20}: o = {o}   (old model: o = {answer.old.by_criterion[name]})")
    for row, old in zip(data["table"], data["old_model"]["table"], strict=True):
        print(_figures_line(f"o = {row['overlap']}", row))
        print(_figures_line("old", old))
    return 0


def cmd_inverse(args: argparse.Namespace) -> int:
    patrol = _patrol(args, args.overlap)
    method = _method(args)
    samples = integer(args.samples, "--samples")
    max_robots = integer(args.max_robots, "--max-robots")
    if max_robots < patrol.overlap:
        raise InputError(f"--max-robots: {max_robots} is below --overlap {patrol.overlap}")
    low_text, sep, high_text = args.turn_range.partition(":")
    if not sep:
        raise InputError(f"--turn-range: {args.turn_range!r} is not LOW:HIGH")
    low = number(low_text, "--turn-range", strict=False)
    high = number(high_text, "--turn-range", low=low)
    steps = integer(args.turn_steps, "--turn-steps")
    out: dict[str, Any] = {"model": _model_json(patrol, method, samples)}
    try:
        for label, model in (("new", patrol), ("old_model", patrol.old())):
            robots = robots_for_overlap(
                model, patrol.overlap, max_robots, method=method, per_segment=samples
            )
            turns = turn_changes(model, low, high, steps=steps, method=method, per_segment=samples)
            out[label] = {
                "robots": {
                    "overlap": patrol.overlap,
                    "robots_where_best": {k: list(v) for k, v in robots.robots_where_best.items()},
                    "best_by_robots": {str(r): dict(b) for r, b in robots.best_by_robots.items()},
                },
                "turn": {
                    "robots": patrol.robots,
                    "range": [low, high],
                    "best_at_low": dict(turns.best_at_low),
                    "changes": [
                        {"criterion": c.criterion, "turn": c.turn, "from": c.before, "to": c.after}
                        for c in turns.changes
                    ],
                    "ranges_for_overlap": {
                        k: [list(span) for span in turns.ranges_for(k, patrol.overlap)]
                        for k in turns.best_at_low
                    },
                },
            }
    except ValueError as err:
        raise InputError(f"--closed-form: {err}") from None
    if args.json:
        _print_json(out)
        return 0
    for label in ("new", "old_model"):
        part = out[label]
        print(f"{'realistic model' if label == 'new' else 'old model (d = 0)'}:")
        for name, sizes in part["robots"]["robots_where_best"].items():
            shown = ", ".join(map(str, sizes)) or "none"
            print(
                f"  o = {patrol.overlap} is the best {name} for r in {{{shown}}} (up to {max_robots})"
            )
        for name, spans in part["turn"]["ranges_for_overlap"].items():
            shown = ", ".join(f"[{a:.3f}, {b:.3f}]" for a, b in spans) or "no turn time"
            print(
                f"  with r = {patrol.robots}, o = {patrol.overlap} is the best {name} for t in {shown} s"
            )
        for c in part["turn"]["changes"]:
            print(f"    {c['criterion']}: o {c['from']} -> {c['to']} at t = {c['turn']:.3f} s")
    return 0


def _experiment_json(result: fexp.ExperimentResult) -> dict[str, Any]:
    exp = result.experiment
    out: dict[str, Any] = {
        "model": {
            "length": exp.patrol.fence.length,
            "robots": exp.patrol.robots,
            "velocity": exp.patrol.fence.speed,
            "turn": exp.patrol.motion.turn,
            "delay": exp.patrol.motion.delay.spec,
            "seed": exp.seed,
            "cycles": exp.cycles,
            "noise": {"speed": exp.noise.speed, "delay": exp.noise.delay, "turn": exp.noise.turn},
        },
        "overlaps": [],
    }
    for o in result.overlaps:
        out["overlaps"].append(
            {
                "overlap": o.overlap,
                "runs": o.runs,
                "robots_kept_apart": o.overlaps_ok,
                "points": [
                    {
                        "at": p.at,
                        "segment": p.segment,
                        "observations": p.observations,
                        "observed_mean": p.observed_mean,
                        "observed_sd": p.observed_sd,
                        "error": dict(p.error),
                        "z_test": {m: {"z": t.z, "p": t.p} for m, t in p.test.items()},
                    }
                    for p in o.points
                ],
                "segments": [
                    {
                        "segment": s.segment,
                        **{src: vars(f) for src, f in s.figures.items()},
                    }
                    for s in o.segments
                ],
                "fence_std_interval": dict(o.fence_std),
                "points_std_interval": dict(o.points_std),
            }
        )
    return out


def cmd_experiment(args: argparse.Namespace) -> int:
    cfg, name, base = load_experiment(Path(args.config) if args.config else None)
    if args.seed is not None:
        try:
            cfg = cfg.model_copy(update={"seed": int(args.seed)})
        except ValueError:
            raise InputError(f"--seed: {args.seed!r} is not an integer") from None
    result = fexp.run(build_experiment(cfg, name, base, args.delay))
    data = _experiment_json(result)
    if args.json:
        _print_json(data)
        return 0
    m = data["model"]
    print(
        f"FOP experiment ({name}): l = {m['length']:g} m, r = {m['robots']}, v = {m['velocity']:g} m/s, "
        f"t = {m['turn']:g} s, d = {m['delay']}, seed {m['seed']}"
    )
    for o in data["overlaps"]:
        models = list(o["points"][0]["error"]) if o["points"] else []
        print(
            f"\no = {o['overlap']} ({o['runs']} runs; robots kept apart: {o['robots_kept_apart']})"
        )
        print("  Figure 5: mean |observed - predicted| interval (s) per point")
        print("    point (cm)   n " + "".join(f"{x:>14}" for x in models) + "   observed sd")
        for p in o["points"]:
            errs = "".join(f"{p['error'][x]:7.2f} p={p['z_test'][x]['p'] or 0:.2f}" for x in models)
            print(
                f"    {p['at'] * 100:9.0f} {p['observations']:4d} {errs} {p['observed_sd']:13.2f}"
            )
        print(
            "  Figure 6: per segment  avg frequency (1/s) | uniformity: std of intervals (s) | min frequency (1/s)"
        )
        for s in o["segments"]:
            cells = "  ".join(
                f"{src} {s[src]['avg_frequency']:.4f}|{s[src]['uniformity']:.2f}|{s[src]['min_frequency']:.4f}"
                for src in (*models, "observed")
            )
            print(f"    segment {s['segment']}: {cells}")
        fs = "  ".join(f"{k} {v:.3f}" for k, v in o["fence_std_interval"].items())
        ps = "  ".join(f"{k} {v:.3f}" for k, v in o["points_std_interval"].items())
        print(f"  std of visit intervals, whole fence: {fs}")
        print(f"  std of visit intervals, sample points: {ps}")
    return 0


# -- parser --------------------------------------------------------------------------------


def _common(p: argparse.ArgumentParser, *, robots: bool = True) -> None:
    p.add_argument("--length", required=True, metavar="L", help="fence length (m)")
    if robots:
        p.add_argument("--robots", required=True, metavar="R", help="number of robots")
    p.add_argument("--velocity", required=True, metavar="V", help="robot speed (m/s)")
    p.add_argument("--turn", required=True, metavar="T", help="turn time (s)")
    p.add_argument(
        "--delay",
        default="none",
        metavar="SPEC",
        help="deviation d(x): none, linear:A, quadratic:A, power:A:K (A·x^K), or "
        "table:FILE.csv (distance,seconds rows, piecewise linear); default none",
    )
    p.add_argument(
        "--closed-form",
        action="store_true",
        help="use the seed's Eq. 1-2 instead of the exact model",
    )
    p.add_argument(
        "--samples",
        default="48",
        metavar="K",
        help="fence-wide figures: sampled points per segment",
    )
    p.add_argument("--json", action="store_true", help="print one JSON object")


def register(subparsers: Any) -> None:
    fop = subparsers.add_parser(
        "fop",
        help="fence patrol (FOP): predict visit intervals, optimise the overlap",
        description="Frequency-based Overlapping Patrol on a fence with a realistic motion model "
        "(travel time x/v + d(x)). See docs/fence-patrol.md.",
    )
    sub = fop.add_subparsers(dest="fop_command", metavar="COMMAND", parser_class=type(fop))
    fop.set_defaults(func=lambda _args: (fop.print_help(), 2)[1])

    p = sub.add_parser(
        "predict",
        help="visit-interval series at points and fence-wide figures",
        description="The cyclic series of times between visits at each point in "
        "steady state (exact event-driven FOP; --closed-form: the seed's Eq. 1-2).",
    )
    _common(p)
    p.add_argument("--overlap", required=True, metavar="O", help="overlap factor, 1..R")
    p.add_argument(
        "--points", metavar="P1,P2,...", help="metres from the left end (default: segment middles)"
    )
    p.add_argument(
        "--plot", metavar="FILE.svg", help="write the interval series along the fence as SVG"
    )
    p.set_defaults(func=cmd_predict)

    p = sub.add_parser(
        "optimize",
        help="the best overlap per criterion (old model beside)",
        description="Evaluate every overlap 1..R; best by avg (mean interval), "
        "min_frequency (worst interval), uniformity (std of intervals), and more.",
    )
    _common(p)
    p.add_argument(
        "--plot", metavar="FILE.svg", help="write the interval series for every overlap as SVG"
    )
    p.set_defaults(func=cmd_optimize)

    p = sub.add_parser(
        "inverse",
        help="team sizes and turn times for which an overlap is best",
        description="For --overlap O: the team sizes up to --max-robots for which O is "
        "the best overlap, and with --robots R the turn times (scan + bisection over "
        "--turn-range) at which the best overlap changes.",
    )
    _common(p)
    p.add_argument("--overlap", required=True, metavar="O", help="overlap factor of interest")
    p.add_argument(
        "--max-robots", default="10", metavar="N", help="largest team size tried (default 10)"
    )
    p.add_argument(
        "--turn-range",
        default="0:30",
        metavar="LOW:HIGH",
        help="turn times scanned (s; default 0:30)",
    )
    p.add_argument(
        "--turn-steps", default="24", metavar="N", help="scan steps before bisection (default 24)"
    )
    p.set_defaults(func=cmd_inverse)

    p = sub.add_parser(
        "experiment",
        help="the seed's experiment: noisy runs against the old and new models",
        description="Simulated runs with random motion noise around d, scored per point "
        "(Figure 5), per segment (Figure 6) and fence-wide, as the seed's §4 does.",
    )
    p.add_argument(
        "config",
        nargs="?",
        metavar="CONFIG.yaml",
        help=f"default: the packaged {DEFAULT_EXPERIMENT}",
    )
    p.add_argument(
        "--delay", metavar="SPEC", help="replace the config's d (e.g. table:measured.csv)"
    )
    p.add_argument("--seed", metavar="N", help="replace the config's seed")
    p.add_argument("--json", action="store_true", help="print one JSON object")
    p.set_defaults(func=cmd_experiment)
