"""``netguide bench navigate``, ``netguide bench runtime`` and ``netguide bench faults``
(interfaces.md "netguide bench"; navigate.md "Fault simulation")."""

from __future__ import annotations

import argparse
import json
import os
from pathlib import Path
from typing import Any

from netguide.launch.errors import InputError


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
    nav.set_defaults(func=cmd_navigate)
    rt = bsub.add_parser(
        "runtime",
        help="profile the multi-process runtime as the number of processes grows",
        description="Start-up time, cycle latency, messages/s and memory per process.",
    )
    rt.add_argument("--out", type=Path, default=Path("bench-runtime"))
    rt.add_argument("--children", type=int, nargs="*", default=[25, 75, 125])
    rt.set_defaults(func=cmd_runtime)
    fl = bsub.add_parser(
        "faults",
        help="navigation under link faults in simulate: fault kind x intensity",
        description="Runs every deployment under loss, per-phase loss, duplicates, reordering, "
        "delays and a partition, a few seeds a cell, and writes bench.csv, bench.md and loss.svg "
        "(cycles to finish against the loss rate).",
    )
    _faults_args(fl)
    fl.set_defaults(func=cmd_faults)
    p.set_defaults(func=lambda args: (p.print_help(), 2)[1])


def _navigate_args(nav: argparse.ArgumentParser) -> None:
    nav.add_argument("--suite", default="quick", choices=["paper", "mapf", "scale", "quick"])
    nav.add_argument("--out", type=Path, default=Path("bench-navigate"), help="output directory")
    nav.add_argument("--seeds", type=int, default=10, help="seeds per cell (paper, scale)")
    nav.add_argument(
        "--instances", type=int, default=25, help="paper-analog instances (mapf; 0: none)"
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
        help="paper: only these sensor counts (repeatable)",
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
    fl.add_argument("--out", type=Path, default=Path("bench-faults"), help="output directory")
    fl.add_argument("--seeds", type=int, default=3, help="seeds per cell")
    fl.add_argument("--jobs", type=int, default=os.cpu_count() or 1, help="runs in parallel")
    fl.add_argument(
        "--deployment",
        action="append",
        default=[],
        choices=["grid8-9-16", "dense-25-50"],
        help="only these deployments (repeatable; default: all)",
    )
    fl.add_argument(
        "--cell",
        action="append",
        default=[],
        metavar="PREFIX",
        help="only the cells whose name starts with PREFIX, e.g. 'loss 10%%' (repeatable)",
    )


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

    if args.seeds < 1 or args.jobs < 1:
        raise InputError("--seeds and --jobs must be at least 1")
    if args.instances < 0:
        raise InputError("--instances must be at least 0 (0: no paper-analog instances)")
    opt = Options(
        seeds=args.seeds,
        jobs=args.jobs,
        planner=_planner(args.planner),
        data=args.data,
        instances=args.instances,
        envs=tuple(args.env),
        sensors=tuple(args.sensors),
        robots=tuple(args.robots),
        penalty=tuple(p == "on" for p in args.penalty),
    )
    rows = navigate(args.suite, args.out, opt, progress=True)
    bad = sum(r.get("collisions", 0) or 0 for r in rows)
    print(f"{args.out}/bench.md: {len(rows)} runs, {bad} collisions")
    return 0


def cmd_faults(args: argparse.Namespace) -> int:
    from netguide.launch.bench.faults import DEPLOYMENTS, bench_faults

    if args.seeds < 1 or args.jobs < 1:
        raise InputError("--seeds and --jobs must be at least 1")
    deps = args.deployment or list(DEPLOYMENTS)
    rows = bench_faults(
        args.out, deployments=deps, seeds=args.seeds, jobs=args.jobs, only=args.cell, progress=True
    )
    bad = sum(r["collisions"] + r["illegal"] for r in rows)
    print(f"{args.out}/bench.md: {len(rows)} runs, {bad} collisions or illegal moves")
    return 1 if bad else 0


def cmd_runtime(args: argparse.Namespace) -> int:
    from netguide.launch.bench.runtime import measure

    args.out.mkdir(parents=True, exist_ok=True)
    results = []
    for n in args.children:
        if n < 1:
            raise InputError(f"--children: {n} is not a positive count")
        results.append(measure(n))
    (args.out / "bench-runtime.json").write_text(json.dumps(results, indent=2, default=str) + "\n")
    print(json.dumps(results, indent=2, default=str))
    return 0
