"""``netguide run`` and ``netguide simulate`` (interfaces.md "Install and commands")."""

from __future__ import annotations

import argparse
import logging
import sys
import time
from pathlib import Path
from typing import Any

from netguide.launch.cli.final import final_lines
from netguide.launch.cli.progress import progress_args, reporter_of
from netguide.launch.config.model import Config, dump_config, load_config
from netguide.launch.deploy.capacity import check_processes
from netguide.launch.missions import Entry, run_deployment, simulate_mission
from netguide.launch.output.rundir import RunDir, default_out
from netguide.launch.progress import reporting
from netguide.launch.scenarios import build_problem

log = logging.getLogger(__name__)


def _common(p: argparse.ArgumentParser) -> None:
    p.add_argument("config", nargs="?", help="deployment config (YAML); default: the built-in one")
    p.add_argument("--out", type=Path, help="run directory (default runs/<timestamp>-<mission>/)")
    p.add_argument("--seed", type=int, help="override the config's seed")
    p.add_argument(
        "--set",
        action="append",
        default=[],
        metavar="KEY.PATH=VALUE",
        help="override any config field, e.g. --set robots.count=50 (repeatable)",
    )
    progress_args(p)


def register(sub: Any) -> None:
    p = sub.add_parser(
        "simulate",
        help="run a mission in one process (deterministic) and write a run directory",
        description="Run the mission's algorithms in one process, deterministically, and write "
        "the run directory (config.yaml, roadmap.json, trace.jsonl, summary.json, metrics.csv).",
    )
    _common(p)
    p.set_defaults(func=cmd_simulate)
    p = sub.add_parser(
        "run",
        help="launch a deployment as real OS processes over Zenoh",
        description="Launch every sensor node and every robot as its own OS process over a Zenoh "
        "router on 127.0.0.1 and write the run directory. With no CONFIG: the built-in default "
        "deployment (dense grid, 25 sensors, 50 robots).",
    )
    _common(p)
    p.set_defaults(func=cmd_run)


def _load(args: argparse.Namespace) -> tuple[Config, Path | None]:
    """The config of ``args``; with no file, the built-in default, which is the model's
    defaults (an empty file gives the same)."""
    base = Path(args.config).resolve().parent if args.config else None
    cfg = load_config(args.config, args.set, args.seed)
    return cfg, base


def simulate_to(cfg: Config, base: Path | None, out: Path) -> dict[str, Any]:
    """Simulate ``cfg`` and write the run directory ``out``; returns the summary."""
    return simulate_mission(cfg, base, out)


def _execute(args: argparse.Namespace, entry: Entry) -> int:
    """Load the config, run ``entry`` on it, print the one-line report; the exit status."""
    cfg, base = _load(args)
    if entry is run_deployment:
        _check_planned(cfg)
    out = args.out or default_out(cfg.mission)
    t0 = time.monotonic()
    with reporting(reporter_of(args)):
        summary = entry(cfg, base, out)
    _report(summary, out, time.monotonic() - t0)
    return _status(summary, out)


def _check_planned(cfg: Config) -> None:
    """Refuse at once a navigation with more processes than the machine can run (the
    deployment checks its exact count again before it starts: docs/runtime.md, "Capacity")."""
    robots = cfg.robots
    if cfg.hosts:  # each host's share is checked where it runs
        return
    if cfg.mission == "navigate" and robots.scen is None and robots.agents is None:
        what = f"sensors.count {cfg.sensors.count} + robots.count {robots.count}"
        check_processes(cfg.sensors.count + robots.count, what)


def cmd_simulate(args: argparse.Namespace) -> int:
    return _execute(args, simulate_to)


def unsafe(summary: dict[str, Any]) -> str | None:
    """What the independent monitor saw that must never happen (collisions, illegal moves),
    as one phrase; ``None`` when it saw neither."""
    bits = []
    for key, what in (("collisions", "collision"), ("illegal_moves", "illegal move")):
        n = summary.get(key) or 0
        if isinstance(n, int) and n > 0:
            blind = summary.get(f"unverified_{key}") or 0
            more = (
                f" ({blind} on states that never came)" if isinstance(blind, int) and blind else ""
            )
            bits.append(f"{n} {what}{'s' if n != 1 else ''}{more}")
    return " and ".join(bits) if bits else None


def _status(summary: dict[str, Any], out: Path) -> int:
    """The exit status of a run: 1 when it got stuck or the monitor saw a collision or an
    illegal move (one line on stderr; the run directory is written either way)."""
    bad = unsafe(summary)
    stuck = f"stuck ({summary.get('stuck_reason', 'no progress')})" if summary.get("stuck") else ""
    if bad is not None:
        also = f"; also {stuck}" if stuck else ""
        print(
            f"netguide: run failed: the monitor saw {bad}{also} (run directory {out})",
            file=sys.stderr,
        )
        return 1
    if stuck:
        print(f"netguide: run failed: {stuck}", file=sys.stderr)
        return 1
    return 0


def _report(summary: dict[str, Any], out: Path, wall: float) -> None:
    keys = [
        "cycles",
        "makespan",
        "arrived",
        "robots",
        "path_ratio",
        "soc_over_lb",
        "deadlocks",
        "collisions",
    ]
    bits = [
        f"{k}={summary[k]:.3f}" if isinstance(summary.get(k), float) else f"{k}={summary.get(k)}"
        for k in keys
        if k in summary
    ]
    final_lines(f"{out}: " + " ".join(bits) + f" wall={wall:.1f}s", out)


def cmd_run(args: argparse.Namespace) -> int:
    return _execute(args, run_deployment)


__all__ = ["register", "simulate_to", "dump_config", "RunDir", "build_problem"]
