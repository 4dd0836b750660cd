"""``netguide bench faults``: navigation under link faults in ``simulate``, as tables
(navigate.md "Fault simulation", "Fail-safe under loss").

A matrix of fault kind x intensity (loss on every link at several rates, 10 % loss in one
phase at a time, duplicates, reordering, delays, a 20-cycle partition) on named deployments,
a few seeds a cell, each run on the in-process engine next to the same deployment and seed
without faults. ``bench.csv`` has one row per run; ``bench.md`` the table per deployment
(robots arrived and stuck, cycles against the fault-free run, collisions by the independent
validator, messages lost by cause) and the curve of cycles to finish against the loss rate
(also drawn in ``loss.svg``).
"""

from __future__ import annotations

import csv
import multiprocessing as mp
from collections.abc import Iterable, Sequence
from pathlib import Path
from typing import Any

DEPLOYMENTS: dict[str, dict[str, Any]] = {
    "grid8-9-16": {
        "roadmap": {"generator": "grid", "width": 8, "height": 8},
        "sensors": {"count": 9},
        "robots": {"count": 16, "scenario": "random", "on_arrival": "stay"},
        "planner": {"budget_ms": 500},
        "runtime": {"phase_timeout_ms": 300},
    },
    "dense-25-50": {
        "roadmap": {"generator": "dense-grid"},
        "sensors": {"count": 25},
        "robots": {"count": 50, "scenario": "boundary", "on_arrival": "exit"},
        "runtime": {"phase_timeout_ms": 300},
    },
}
LOSS = (0.01, 0.05, 0.10, 0.20, 0.30)
PHASES = ("ping", "report", "info", "candidates", "maxplus", "select", "check", "accel", "action")


def cells(nodes: int) -> list[tuple[str, list[dict[str, Any]]]]:
    """The matrix's fault schedules for a deployment of ``nodes`` nodes, by name."""
    out: list[tuple[str, list[dict[str, Any]]]] = [("none", [])]
    out += [(f"loss {p:.0%}", [{"kind": "drop", "links": "*", "probability": p}]) for p in LOSS]
    out += [
        (f"loss 10% {ph}", [{"kind": "drop", "links": "*", "phases": [ph], "probability": 0.1}])
        for ph in PHASES
    ]
    out += [
        ("duplicate 10%", [{"kind": "duplicate", "links": "*", "probability": 0.1}]),
        ("reorder 10%", [{"kind": "reorder", "links": "*", "probability": 0.1}]),
        ("delay 50 ms", [{"kind": "delay", "links": "*", "ms": 50}]),
        ("delay 200 ms", [{"kind": "delay", "links": "*", "ms": 200}]),
        ("delay 400 ms 10%", [{"kind": "delay", "links": "*", "ms": 400, "probability": 0.1}]),
    ]
    half = [f"node/{n}" for n in range(nodes // 2)]
    rest = [f"node/{n}" for n in range(nodes // 2, nodes)]
    out.append(
        ("partition 20 cycles", [{"kind": "partition", "groups": [half, rest], "cycles": [5, 24]}])
    )
    return out


def run_one(
    deployment: str, faults: list[dict[str, Any]], seed: int, failsafe: bool = True
) -> dict[str, Any]:
    """One simulated run: what arrived, how long it took, what met, what was lost."""
    from netguide.launch.config.model import load_config
    from netguide.launch.navigation.simulate import (
        build_network,
        monitor_collisions,
        simulate_navigation,
    )
    from netguide.launch.scenarios import build_problem

    data = {**DEPLOYMENTS[deployment], "seed": seed, "faults": faults}
    cfg = load_config(None, defaults=data)
    problem = build_problem(cfg, None)
    res = simulate_navigation(
        cfg, problem, build_network(cfg, problem), count_bytes=False, failsafe=failsafe
    )
    collisions, check = monitor_collisions(problem, res.frames)
    lost = (res.faults or {}).get("lost", {})
    return {
        "robots": len(problem.starts),
        "arrived": len(problem.starts) - len(res.stuck_robots),
        "stuck": len(res.stuck_robots),
        "cycles": len(res.frames) - 1,
        "collisions": collisions,
        "illegal": len(check.illegal_moves) + len(check.illegal_appearances),
        "lost": sum(lost.values()),
        "lost_by_cause": " ".join(f"{k}={v}" for k, v in sorted(lost.items())),
    }


def _job(args: tuple[str, str, list[dict[str, Any]], int]) -> dict[str, Any]:
    deployment, cell, faults, seed = args
    return {
        "deployment": deployment,
        "cell": cell,
        "seed": seed,
        **run_one(deployment, faults, seed),
    }


def bench_faults(
    out: Path,
    *,
    deployments: Sequence[str],
    seeds: int,
    jobs: int,
    only: Sequence[str] = (),
    progress: bool = False,
) -> list[dict[str, Any]]:
    """Run the matrix (``only``: the cells whose name starts with one of these, and the
    fault-free run) and write ``bench.csv``, ``bench.md`` and ``loss.svg`` into ``out``."""
    todo = []
    for dep in deployments:
        nodes = int(DEPLOYMENTS[dep]["sensors"]["count"])
        for cell, faults in cells(nodes):
            if only and cell != "none" and not any(cell.startswith(o) for o in only):
                continue
            todo += [(dep, cell, faults, s) for s in range(1, seeds + 1)]
    rows: list[dict[str, Any]] = []
    with mp.get_context("spawn").Pool(jobs) as pool:
        for i, row in enumerate(pool.imap(_job, todo), 1):
            rows.append(row)
            if progress:
                print(f"\r{i}/{len(todo)} runs", end="", flush=True)
    if progress:
        print()
    free = {(r["deployment"], r["seed"]): r["cycles"] for r in rows if r["cell"] == "none"}
    for r in rows:
        base = free[(r["deployment"], r["seed"])]
        r["cycles_free"] = base
        r["cycles_ratio"] = round(r["cycles"] / base, 3) if base else None
    out.mkdir(parents=True, exist_ok=True)
    with (out / "bench.csv").open("w", newline="") as fh:
        w = csv.DictWriter(fh, fieldnames=list(rows[0]))
        w.writeheader()
        w.writerows(rows)
    (out / "bench.md").write_text(markdown(rows, deployments))
    (out / "loss.svg").write_text(loss_svg(rows, deployments))
    return rows


def _mean(xs: Iterable[float]) -> float:
    v = list(xs)
    return sum(v) / len(v) if v else float("nan")


def markdown(rows: list[dict[str, Any]], deployments: Sequence[str]) -> str:
    lines = ["# `netguide bench faults` (simulate)", ""]
    for dep in deployments:
        mine = [r for r in rows if r["deployment"] == dep]
        lines += [
            f"## {dep}",
            "",
            "| faults | runs | arrived (mean) | stuck runs | cycles / fault-free | collisions | illegal | lost (mean) |",
            "|---|---|---|---|---|---|---|---|",
        ]
        for cell in dict.fromkeys(r["cell"] for r in mine):
            rs = [r for r in mine if r["cell"] == cell]
            lines.append(
                f"| {cell} | {len(rs)} | {_mean(r['arrived'] for r in rs):.1f} / {rs[0]['robots']} "
                f"| {sum(1 for r in rs if r['stuck'])} | {_mean(r['cycles_ratio'] for r in rs):.2f} "
                f"| {sum(r['collisions'] for r in rs)} | {sum(r['illegal'] for r in rs)} "
                f"| {_mean(r['lost'] for r in rs):.0f} |"
            )
        lines.append("")
    lines += [
        "## Cycles to finish against loss on every link",
        "",
        "| loss | " + " | ".join(deployments) + " |",
    ]
    lines.append("|---|" + "---|" * len(deployments))
    for p in (0.0, *LOSS):
        cell = "none" if p == 0 else f"loss {p:.0%}"
        vals = [
            _mean(r["cycles"] for r in rows if r["deployment"] == d and r["cell"] == cell)
            for d in deployments
        ]
        lines.append(f"| {p:.0%} | " + " | ".join(f"{v:.1f}" for v in vals) + " |")
    return "\n".join(lines) + "\n"


def loss_svg(rows: list[dict[str, Any]], deployments: Sequence[str]) -> str:
    """Cycles to finish (mean over seeds) against the loss rate, one line per deployment."""
    rates = (0.0, *LOSS)
    series = {
        d: [
            _mean(
                r["cycles"]
                for r in rows
                if r["deployment"] == d and r["cell"] == ("none" if p == 0 else f"loss {p:.0%}")
            )
            for p in rates
        ]
        for d in deployments
    }
    top = max((v for vs in series.values() for v in vs), default=1.0) or 1.0
    w, h, m = 480, 300, 40

    def xy(p: float, v: float) -> str:
        return f"{m + p / max(rates) * (w - 2 * m):.1f},{h - m - v / top * (h - 2 * m):.1f}"

    colours = ["#1f77b4", "#d62728", "#2ca02c", "#9467bd"]
    parts = [
        f'<svg xmlns="http://www.w3.org/2000/svg" width="{w}" height="{h}" font-size="11">',
        f'<line x1="{m}" y1="{h - m}" x2="{w - m}" y2="{h - m}" stroke="black"/>',
        f'<line x1="{m}" y1="{m}" x2="{m}" y2="{h - m}" stroke="black"/>',
        f'<text x="{w / 2}" y="{h - 8}" text-anchor="middle">loss on every link</text>',
        f'<text x="8" y="{m - 10}">cycles (max {top:.0f})</text>',
    ]
    for p in rates:
        x = xy(p, 0).split(",")[0]
        parts.append(f'<text x="{x}" y="{h - m + 14}" text-anchor="middle">{p:.0%}</text>')
    for i, (d, vs) in enumerate(series.items()):
        c = colours[i % len(colours)]
        pts = " ".join(xy(p, v) for p, v in zip(rates, vs, strict=True))
        parts.append(f'<polyline fill="none" stroke="{c}" stroke-width="2" points="{pts}"/>')
        parts.append(f'<text x="{w - m - 100}" y="{m + 14 * i}" fill="{c}">{d}</text>')
    parts.append("</svg>")
    return "\n".join(parts) + "\n"
