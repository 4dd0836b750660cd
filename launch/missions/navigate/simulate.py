"""``netguide simulate`` for the navigate mission: the network-guided planner in one process
(or a one-process baseline), written as a run directory (docs/navigate.md)."""

from __future__ import annotations

from pathlib import Path
from typing import Any

from netguide.launch.config.model import Config
from netguide.launch.missions.navigate.baselines import run_baseline
from netguide.launch.navigation.outputs import write_navigation
from netguide.launch.navigation.simulate import (
    build_network,
    max_cycles,
    simulate_navigation,
    terminal_progress,
)
from netguide.launch.scenarios import build_problem


def simulate_mission(
    cfg: Config, base: Path | None, out: Path, quiet: bool = False
) -> dict[str, Any]:
    problem = build_problem(cfg, base)
    if cfg.planner.kind != "maxplus":
        result, extra = run_baseline(cfg, problem)
        return write_navigation(
            cfg, problem, network=None, result=result, out=out, processes=1, extra=extra
        )
    network = build_network(cfg, problem)
    progress = None if quiet else terminal_progress(max_cycles(cfg, problem))
    result = simulate_navigation(cfg, problem, network, progress=progress)
    return write_navigation(cfg, problem, network=network, result=result, out=out, processes=1)
