"""``netguide bench navigate``, ``netguide bench runtime`` and ``netguide bench faults``
(interfaces.md "netguide bench"; navigate.md "Fault simulation")."""

from __future__ import annotations

import argparse
import datetime as _dt
import json
import os
import re
from collections.abc import Callable, Sequence
from pathlib import Path
from typing import Any

from netguide.launch.cli.final import final_lines
from netguide.launch.cli.progress import progress_args, reporter_of
from netguide.launch.errors import InputError
from netguide.launch.progress import reporting

OUT_HELP = "output directory (default runs/bench-<suite>-<timestamp>/)"


def bench_out(args: argparse.Namespace, name: str) -> Path:
    """``--out``, or a fresh ``runs/bench-<name>-<timestamp>/`` (``runs/`` is git-ignored);
    set on ``args`` so every later use sees the same folder."""
    if args.out is None:
        stamp = _dt.datetime.now().strftime("%Y%m%d-%H%M%S")
        args.out = Path("runs") / f"bench-{name}-{stamp}"
    out: Path = args.out
    return out


def write_page(
    args: argparse.Namespace,
    suite: str,
    *,
    seeds: str,
    plots: Sequence[str] = (),
    notes: Sequence[tuple[str, str]] = (),
) -> Path:
    """``bench.html`` beside ``bench.md`` in ``args.out``, with the command as typed."""
    from netguide.launch.output.bench_page import BenchHead, write_bench_page

    command = getattr(args, "command_line", None) or f"netguide bench {suite}"
    head = BenchHead(suite=suite, command=command, seeds=seeds, notes=notes)
    return write_bench_page(args.out, head, plots)


def _reported(cmd: Callable[[argparse.Namespace], int]) -> Callable[[argparse.Namespace], int]:
    """``cmd`` with the progress reporter of its options active."""

    def run(args: argparse.Namespace) -> int:
        with reporting(reporter_of(args)):
            return cmd(args)

    return run


def register(sub: Any) -> None:
    p = sub.add_parser(
        "bench",
        help="benchmark and profiling suites",
        description="Benchmarks that write tables: 'navigate' runs the seed's experiment grid or "
        "the MAPF benchmark; 'runtime' profiles the multi-process runtime.",
    )
    bsub = p.add_subparsers(dest="bench", metavar="SUITE")
    nav = bsub.add_parser(
        "navigate",
        help="path planning: the seed's grid (paper), MAPF maps (mapf), scale, quick",
        description="Runs the planner over a suite of instances in one process per run and "
        "writes bench.csv (one row per run) and bench.md (tables with the seed's and the "
        "anchor solvers' figures beside ours).",
    )
    _navigate_args(nav)
    progress_args(nav)
    nav.set_defaults(func=_reported(cmd_navigate))
    rt = bsub.add_parser(
        "runtime",
        help="profile the multi-process runtime as the number of processes grows",
        description="The scaling table: one `netguide run` per row of --grid (seed: robots 25 "
        "-> 250 and sensors 16 -> 64 on the seed's environments; tiny: two small grids), "
        "start-up, planning p50/p95, messages/s, bytes per cycle, PSS; writes "
        "bench-runtime.csv, bench.md and planning.svg. --children N ...: also the probe "
        "figures (start-up, memory, fan-out) of N bare children.",
    )
    rt.add_argument("--out", type=Path, help=OUT_HELP)
    rt.add_argument(
        "--grid",
        choices=["seed", "tiny", "none"],
        help="the rows (default: seed, or none when --children is given)",
    )
    rt.add_argument("--cycles", type=int, default=12, help="cycles per run (the first ones)")
    rt.add_argument("--seed", type=int, default=1)
    rt.add_argument(
        "--max-processes", type=int, help="skip the rows of more processes (a loaded machine)"
    )
    rt.add_argument("--children", type=int, nargs="*", default=[])
    progress_args(rt)
    rt.set_defaults(func=_reported(cmd_runtime))
    fl = bsub.add_parser(
        "faults",
        help="navigation and the patrols under faults: fault kind x intensity, or random "
        "fault schedules",
        description="Runs the named deployments under loss (every link, per phase), delays, "
        "duplicates, reordering, a partition, a malformed-message flood, node and robot kills, "
        "pauses, restarts and actuation faults, navigation in simulate and run, the patrols in "
        "run, a few seeds a cell, and writes bench.csv, bench.md and loss.svg (cycles to finish "
        "against the loss rate). With --schedules N: the property test's random fault "
        "schedules, collisions and the fraction arrived.",
    )
    _faults_args(fl)
    progress_args(fl)
    fl.set_defaults(func=_reported(cmd_faults))
    p.set_defaults(func=lambda args: (p.print_help(), 2)[1])


def _navigate_args(nav: argparse.ArgumentParser) -> None:
    nav.add_argument(
        "--suite", default="quick", choices=["paper", "mapf", "oneshot", "scale", "quick"]
    )
    nav.add_argument("--out", type=Path, help=OUT_HELP)
    nav.add_argument("--seeds", type=int, default=10, help="seeds per cell (paper, scale)")
    nav.add_argument(
        "--instances",
        default="25",
        help="paper-analog instances (mapf, oneshot): N (the first N, 0: none), A-B or A,B,...",
    )
    nav.add_argument(
        "--settings",
        action="append",
        default=[],
        metavar="S[,S...]",
        help="oneshot: only these settings (dense8, dense4, sparse4, roadmap2c, roadmap, "
        "random-32-32-10, all; repeatable; default the five paper-analog ones)",
    )
    nav.add_argument(
        "--jobs", type=int, default=os.cpu_count() or 1, help="runs in parallel (1 for timing)"
    )
    nav.add_argument("--data", type=Path, help="the benchmark data folder (shared/data)")
    nav.add_argument(
        "--env",
        action="append",
        default=[],
        choices=["sparse-urban", "dense-grid", "sparse-random"],
        help="paper: only these environments (repeatable)",
    )
    nav.add_argument(
        "--sensors",
        type=int,
        action="append",
        default=[],
        help="paper: only these sensor counts (repeatable); oneshot: the sensor count (one)",
    )
    nav.add_argument(
        "--robots",
        type=int,
        action="append",
        default=[],
        help="paper: only these robot counts (repeatable)",
    )
    nav.add_argument(
        "--penalty",
        choices=["on", "off"],
        action="append",
        default=[],
        help="paper: only penalty on/off",
    )
    nav.add_argument(
        "--planner",
        action="append",
        default=[],
        metavar="KEY=VALUE",
        help="planner override for every run, e.g. --planner horizon=2 (repeatable)",
    )


def _faults_args(fl: argparse.ArgumentParser) -> None:
    from netguide.launch.bench.matrix import DEPLOYMENTS

    fl.add_argument("--out", type=Path, help=OUT_HELP)
    fl.add_argument(
        "--seeds",
        help="seeds per cell: N (1..N), A-B or A,B,... (default 3); --schedules: the seed of "
        "the schedules' draws (default 1)",
    )
    fl.add_argument(
        "--jobs", type=int, default=os.cpu_count() or 1, help="simulate runs in parallel"
    )
    fl.add_argument(
        "--deployment",
        action="append",
        default=[],
        choices=list(DEPLOYMENTS),
        help="only these deployments (repeatable; default: the two navigation ones and both "
        "patrols)",
    )
    fl.add_argument(
        "--mode",
        action="append",
        default=[],
        choices=["simulate", "run"],
        help="only this mode (repeatable; default both; the patrols run in 'run' only)",
    )
    fl.add_argument(
        "--select",
        "--cell",
        action="append",
        default=[],
        metavar="PATTERN",
        help="only the cells whose name matches PATTERN (a glob: 'loss 10%%' is that cell, "
        "'loss 10%% *' the per-phase ones, 'node*' every node fault; repeatable; the "
        "fault-free cell always runs)",
    )
    fl.add_argument(
        "--schedules",
        type=int,
        metavar="N",
        help="instead of the matrix: N random fault schedules of the property test",
    )
    fl.add_argument(
        "--rule",
        choices=["on", "off"],
        default="on",
        help="--schedules: the fail-safe rule on (default) or off (shows the bench finds "
        "collisions)",
    )


def _seeds(text: str) -> list[int]:
    try:
        if "," in text:
            seeds = [int(x) for x in text.split(",")]
        elif "-" in text:
            a, b = (int(x) for x in text.split("-", 1))
            seeds = list(range(a, b + 1))
        else:
            seeds = list(range(1, int(text) + 1))
    except ValueError:
        seeds = []
    if not seeds or min(seeds) < 0:
        raise InputError(f"--seeds {text}: expected N, A-B or A,B,... of non-negative seeds")
    return seeds


def _instances(text: str) -> tuple[int, ...]:
    """``--instances``: ``N`` (instances 0 to N-1; 0: none), ``A-B`` or ``A,B,...``."""
    t = text.replace(" ", "")
    span = re.fullmatch(r"(\d+)-(\d+)", t)
    if re.fullmatch(r"\d+", t):
        return tuple(range(int(t)))
    if span and int(span[1]) <= int(span[2]):
        return tuple(range(int(span[1]), int(span[2]) + 1))
    if re.fullmatch(r"\d+(,\d+)+", t):
        return tuple(dict.fromkeys(int(x) for x in t.split(",")))
    raise InputError(f"--instances {text}: expected N, A-B or A,B,... (instances from 0)")


def _planner(items: list[str]) -> dict[str, Any]:
    import yaml

    out: dict[str, Any] = {}
    for item in items:
        if "=" not in item:
            raise InputError(f"--planner {item}: expected KEY=VALUE")
        k, v = item.split("=", 1)
        out[k.strip()] = yaml.safe_load(v)
    from netguide.launch.config.model import PlannerConfig

    try:
        PlannerConfig.model_validate(out)
    except ValueError as err:
        raise InputError(
            f"--planner: {str(err).splitlines()[0]}: {str(err).splitlines()[1:2]}"
        ) from err
    return out


def cmd_navigate(args: argparse.Namespace) -> int:
    from netguide.launch.bench.navigate import Options, navigate
    from netguide.launch.bench.oneshot import oneshot, parse_settings

    if args.seeds < 1 or args.jobs < 1:
        raise InputError("--seeds and --jobs must be at least 1")
    if args.settings and args.suite != "oneshot":
        raise InputError("--settings: only for --suite oneshot")
    opt = Options(
        seeds=args.seeds,
        jobs=args.jobs,
        planner=_planner(args.planner),
        data=args.data,
        instances=_instances(args.instances),
        settings=parse_settings(args.settings),
        envs=tuple(args.env),
        sensors=tuple(args.sensors),
        robots=tuple(args.robots),
        penalty=tuple(p == "on" for p in args.penalty),
    )
    bench_out(args, args.suite)
    from netguide.launch.bench.cells import seeds_per_cell
    from netguide.launch.bench.plots import navigate_plots, oneshot_plots

    if args.suite == "oneshot":
        rows = oneshot(args.out, opt, progress=True)
        plots = oneshot_plots(rows)
    else:
        rows = navigate(args.suite, args.out, opt, progress=True)
        plots = navigate_plots(rows)
    write_page(args, f"navigate --suite {args.suite}", seeds=seeds_per_cell(rows), plots=plots)
    bad = sum(r.get("collisions", 0) or 0 for r in rows)
    solved = f", {sum(1 for r in rows if r['solved'])} solved" if args.suite == "oneshot" else ""
    final_lines(
        f"{args.out}/bench.md: {len(rows)} runs{solved}, {bad} collisions",
        args.out,
        what="bench folder",
    )
    return 0


def cmd_faults(args: argparse.Namespace) -> int:
    if args.jobs < 1:
        raise InputError("--jobs must be at least 1")
    if args.schedules is not None:
        return _schedules(args)
    from netguide.launch.bench.faults import bench_faults, plan, unsafe
    from netguide.launch.bench.matrix import DEPLOYMENTS

    jobs = plan(
        args.deployment or list(DEPLOYMENTS),
        args.mode or ["simulate", "run"],
        args.select,
        _seeds(args.seeds or "3"),
    )
    if not jobs:
        raise InputError("bench faults: no cell matches --deployment, --mode and --select")
    rows = bench_faults(bench_out(args, "faults"), jobs, workers=args.jobs, progress=True)
    from netguide.launch.bench.cells import seeds_per_cell

    write_page(args, "faults", seeds=seeds_per_cell(rows, ("deployment", "mode", "cell")))
    bad = unsafe(rows)
    refused = sum(1 for r in rows if r["status"] == "refused")
    failed = sum(1 for r in rows if r["status"] == "error")
    left = sum(r["left_behind"] or 0 for r in rows)
    final_lines(
        f"{args.out}/bench.md: {len(rows)} runs ({refused} refused, {failed} failed), "
        f"{bad} collisions or illegal moves, {left} processes left behind",
        args.out,
        what="bench folder",
    )
    return 1 if bad else 0


def _schedules(args: argparse.Namespace) -> int:
    from netguide.launch.bench.schedules import bench_schedules

    if args.schedules < 1:
        raise InputError("--schedules must be at least 1")
    if args.seeds is not None and not args.seeds.isdigit():
        raise InputError(f"--seeds {args.seeds}: --schedules takes one seed, a number")
    seed = int(args.seeds or 1)
    bench_out(args, "schedules").mkdir(parents=True, exist_ok=True)
    res = bench_schedules(
        args.schedules,
        seed=seed,
        failsafe=args.rule == "on",
        jobs=args.jobs,
        log=args.out / "schedules-rows.jsonl",
        progress=True,
    )
    (args.out / "schedules.json").write_text(json.dumps(res, indent=2) + "\n")
    from netguide.launch.output.bench_page import kv_markdown

    (args.out / "bench.md").write_text(
        kv_markdown(f"`netguide bench faults --schedules {args.schedules}`", res)
    )
    write_page(
        args,
        "faults --schedules",
        seeds=f"{args.schedules} random schedules drawn from seed {seed}",
        notes=[("fail-safe rule", args.rule)],
    )
    print(json.dumps(res))
    final_lines(None, args.out, what="bench folder")
    return 1 if res["collisions"] or res["illegal_moves"] else 0


def cmd_runtime(args: argparse.Namespace) -> int:
    from netguide.launch.bench.runtime import measure
    from netguide.launch.bench.scaling import bench, line

    if args.cycles < 1:
        raise InputError(f"--cycles: {args.cycles} is not a positive count")
    for n in args.children:
        if n < 1:
            raise InputError(f"--children: {n} is not a positive count")
    bench_out(args, "runtime").mkdir(parents=True, exist_ok=True)
    grid = args.grid or ("none" if args.children else "seed")
    if grid != "none":
        rows = bench(
            grid,
            args.out,
            cycles=args.cycles,
            seed=args.seed,
            max_processes=args.max_processes,
            progress=lambda r: print(line(r), flush=True),
        )
        failed = any(r.get("error") and not r["error"].startswith("skipped") for r in rows)
        if failed:
            _runtime_page(args, grid)
            return 1
    if args.children:
        from netguide.launch.output.bench_page import records_markdown

        results = [measure(n) for n in args.children]
        (args.out / "bench-runtime.json").write_text(
            json.dumps(results, indent=2, default=str) + "\n"
        )
        probes = records_markdown("Bare children: start-up and memory", results)
        md = args.out / "bench.md"
        before = md.read_text() + "\n" if grid != "none" and md.is_file() else ""
        md.write_text(before + probes)
        print(json.dumps(results, indent=2, default=str))
    _runtime_page(args, grid)
    final_lines(None, args.out, what="bench folder")
    return 0


def _runtime_page(args: argparse.Namespace, grid: str) -> None:
    rows = "none" if grid == "none" else f"one run per row of --grid {grid}, seed {args.seed}"
    kids = f"; probes of {', '.join(map(str, args.children))} children" if args.children else ""
    write_page(args, "runtime", seeds=rows + kids, notes=[("cycles per run", str(args.cycles))])
