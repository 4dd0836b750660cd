"""A navigation run in one process, from config to run directory."""

from __future__ import annotations

import csv
import io
from collections.abc import Callable
from pathlib import Path
from typing import Any

from netguide.launch.config.model import Config, dump_config
from netguide.launch.navigation.simulate import (
    NavResult,
    max_cycles,
    monitor_collisions,
)
from netguide.launch.output.metrics import summarize
from netguide.launch.output.rundir import RunDir
from netguide.launch.scenarios import Problem
from netguide.launch.validate import PlanCheck
from netguide.nodes.network import SensorNetwork
from netguide.nodes.protocol import PHASES


def metrics_rows(result: NavResult) -> list[dict[str, Any]]:
    rows = []
    for t, rec in enumerate(result.records):
        frame_a, frame_b = result.frames[t], result.frames[t + 1]
        row: dict[str, Any] = {
            "cycle": t,
            "on_roadmap": sum(1 for v in frame_b.values() if v is not None),
            "moved": sum(
                1 for r, v in frame_b.items() if v is not None and frame_a.get(r) not in (None, v)
            ),
            "planning_ms": round(rec.planning_ms, 3),
            "iterations": rec.iterations,
            "converged": int(rec.converged),
            "enforcements": rec.enforcements,
            "accelerations": rec.accelerations,
            "candidates": rec.candidates,
            "edges": rec.edges,
            "deadline_misses": rec.deadline_misses,
        }
        for ph in PHASES:
            row[f"ms_{ph}"] = round(rec.phase_ms.get(ph, 0.0), 3)
        for ph in PHASES:
            row[f"msgs_{ph}"] = rec.messages.get(ph, 0)
        for ph in PHASES:
            row[f"bytes_{ph}"] = rec.bytes.get(ph, 0)
        rows.append(row)
    return rows


def goals_held_by_dead(problem: Problem, result: NavResult) -> dict[int, int]:
    """The stuck robots whose goal a dead robot lies on (navigate.md "Robot faults": an
    obstacle for good, so they cannot arrive): robot -> the dead robot."""
    last = result.frames[-1] if result.frames else {}
    dead_at = {last[d]: d for d in sorted(result.lost_robots) if last.get(d) is not None}
    return {
        r: dead_at[problem.goals[r]] for r in result.stuck_robots if problem.goals[r] in dead_at
    }


def write_navigation(
    cfg: Config,
    problem: Problem,
    *,
    network: SensorNetwork | None,
    result: NavResult,
    out: Path,
    processes: int,
    extra: dict[str, Any] | None = None,
    blind: Callable[[PlanCheck], dict[str, int]] | None = None,
) -> dict[str, Any]:
    """Write the run directory and return the summary. ``blind`` (a deployment's monitor)
    says which of the validator's findings rest on states that never came; its fields join
    the summary."""
    rd = RunDir(out)
    rd.write_text("config.yaml", dump_config(cfg))
    rd.write_roadmap(problem.roadmap)
    rd.write_trace(problem.starts, problem.goals, network, result.frames)
    collisions, check = monitor_collisions(problem, result.frames)
    more: dict[str, Any] = {
        "illegal_moves": len(check.illegal_moves) + len(check.illegal_appearances),
        **(blind(check) if blind is not None else {}),
        "stuck_robots": result.stuck_robots,
        "lost_robots": result.lost_robots,
        "max_cycles": max_cycles(cfg, problem),
        "planner": cfg.planner.kind,
        "roadmap": {
            "name": problem.roadmap.name,
            "vertices": problem.roadmap.n,
            "edges": problem.roadmap.n_edges,
            "directed": problem.roadmap.directed,
        },
        "protocol": {
            "on_arrival": problem.on_arrival,
            "entry": "queue" if problem.queue else "present",
        },
        "refused_actions": result.refused,
    }
    if result.stuck:
        more["stuck_reason"] = (
            f"no progress for {cfg.limits.stall_cycles} cycles"
            if len(result.frames) - 1 < max_cycles(cfg, problem)
            else f"not finished after {max_cycles(cfg, problem)} cycles"
        )
        held = goals_held_by_dead(problem, result)
        if held:
            more["goals_held_by_dead"] = {str(r): d for r, d in sorted(held.items())}
            named = ", ".join(f"{r} (by {d})" for r, d in sorted(held.items()))
            more["stuck_reason"] += f"; goals held by dead robots: {named}"
    if result.faults is not None:
        more.update(result.faults)
    if extra:
        more.update(extra)
    summary, figs = summarize(
        mission=cfg.mission,
        frames=result.frames,
        starts=problem.starts,
        goals=problem.goals,
        roadmap=problem.roadmap,
        sensors=network.m if network is not None else 0,
        records=result.records,
        collisions=collisions,
        stuck=result.stuck,
        wall_s=result.wall_s,
        processes=processes,
        extra=more,
    )
    rd.write_csv("metrics.csv", metrics_rows(result))
    buf = io.StringIO()
    if figs:
        w = csv.DictWriter(buf, fieldnames=list(figs[0].keys()))
        w.writeheader()
        w.writerows(figs)
    rd.write_text("robots.csv", buf.getvalue())
    rd.write_json("summary.json", summary)
    from netguide.launch.output.report import write_report

    write_report(out)
    return summary
