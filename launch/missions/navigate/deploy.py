"""``netguide run`` for the navigate mission: every node and robot as its own process
(docs/runtime.md, "Navigation deployment")."""

from __future__ import annotations

from pathlib import Path
from typing import Any

from netguide.launch.config.model import Config
from netguide.launch.errors import InputError
from netguide.launch.navigation.deploy import Deployment
from netguide.launch.navigation.robotfaults import RobotFaults
from netguide.launch.navigation.simulate import build_network
from netguide.launch.scenarios import build_problem
from netguide.runtime.faults import parse_faults


def run_mission(cfg: Config, base: Path | None, out: Path) -> dict[str, Any]:
    """Launch the navigation of ``cfg`` as a multi-process deployment and write the run
    directory ``out``; return the summary. Raise :class:`RunFailed` when a process crashed (the
    run directory and its ``summary.json``, with ``failure``, are written first)."""
    if cfg.planner.kind != "maxplus":
        raise InputError(
            f"planner.kind: '{cfg.planner.kind}' is a one-process baseline; use netguide simulate"
        )
    try:
        faults = parse_faults(cfg.faults)
    except ValueError as err:
        raise InputError(str(err)) from err
    problem = build_problem(cfg, base)
    try:
        RobotFaults(faults, cfg.seed, len(problem.starts))  # robot ids in range
    except ValueError as err:
        raise InputError(f"field 'faults': {err}") from err
    network = build_network(cfg, problem)
    return Deployment(cfg, problem, network=network, faults=faults, out=out).run()
