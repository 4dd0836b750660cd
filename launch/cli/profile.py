"""``netguide profile RUN_DIR [--json] [--nodes N]``: where a run's cycles spent their time
(interfaces.md; the figures: docs/runtime.md "Profiling")."""

from __future__ import annotations

import argparse
import json
import os
import sys
from pathlib import Path
from typing import Any

from netguide.launch.profile import load, profile


def register(sub: Any) -> None:
    p = sub.add_parser(
        "profile",
        help="where a run's cycles spent their time: per phase, per node, the critical path",
        description="Reads RUN_DIR/profile.csv (written by `netguide run`) and prints planning "
        "per cycle; per phase the slowest node's wall time split into computing, waiting for a "
        "core and waiting for messages; per node the totals; the critical path of the cycles "
        "(which node's which phase held everyone up); max-plus rounds, convergence and message "
        "sizes.",
    )
    p.add_argument("run_dir", type=Path, metavar="RUN_DIR", help="a `netguide run` directory")
    p.add_argument("--json", action="store_true", help="print the figures as JSON")
    p.add_argument(
        "--nodes", type=int, default=8, help="the nodes longest on the critical path to list"
    )
    p.set_defaults(func=cmd_profile)


def _ms(d: dict[str, float]) -> str:
    return f"{d['p50']:.0f} / {d['p95']:.0f} / {d['max']:.0f} ms"


def render(fig: dict[str, Any], *, nodes: int = 8) -> list[str]:
    """The profile as text lines."""
    cpu = fig["node_cpu_ms_per_cycle"]
    out = [
        f"{fig['cycles']} cycles, {fig['nodes']} nodes",
        f"planning per cycle p50 / p95 / max: {_ms(fig['planning_ms'])}",
        f"critical path per cycle p50 / p95 / max: {_ms(fig['critical_path']['length_ms'])}",
        "CPU per cycle summed over nodes, p50: "
        f"{cpu['planning_threads']['p50']:.0f} ms planning threads, "
        f"{cpu['processes']['p50']:.0f} ms processes (with the Zenoh threads)",
        "",
        "phase        slowest node: wall p50    p95   cpu p50  runq p50  wait p50  most often",
    ]
    for ph, d in fig["phases"].items():
        out.append(
            f"{ph:12s} {d['wall_ms']['p50']:24.1f} {d['wall_ms']['p95']:6.1f} "
            f"{d['cpu_ms_p50']:9.1f} {d['runq_ms_p50']:9.1f} {d['wait_ms_p50']:9.1f}  "
            f"node/{d['slowest_node']}"
        )
    cp = fig["critical_path"]
    out += ["", "critical path, ms per cycle: phase   total    cpu   runq   wait"]
    for ph, d in cp["by_phase_ms_per_cycle"].items():
        out.append(
            f"{'':30s}{ph:10s} {d['ms']:6.1f} {d['cpu']:6.1f} {d['runq']:6.1f} {d['wait']:6.1f}"
        )
    held = ", ".join(f"node/{h['node']} {h['phase']} ({h['cycles']})" for h in cp["held_by"])
    phases = ", ".join(f"{ph} ({n})" for ph, n in cp["held_by_phase"].items())
    out += [
        f"held everyone up (the longest stretch of a cycle's path), cycles: {held}",
        f"  by phase: {phases}",
        "",
        "node       wall ms    cpu ms   runq ms  process cpu ms  on critical path ms",
    ]
    ranked = sorted(fig["nodes_ms"].items(), key=lambda kv: -kv[1]["on_path"])[: max(0, nodes)]
    for n, d in ranked:
        out.append(
            f"node/{n:<5s} {d['wall']:8.0f} {d['cpu']:9.0f} {d['runq']:9.0f} "
            f"{d['process_cpu']:15.0f} {d['on_path']:20.0f}"
        )
    mp = fig["maxplus"]
    out += [
        "",
        f"max-plus: iterations mean {mp['iterations']['mean']:.1f} max {mp['iterations']['max']}; "
        f"rounds mean {mp['rounds']['mean']:.1f} max {mp['rounds']['max']}; "
        f"converged {100 * mp['converged_fraction']:.1f} % of cycles, "
        f"cut by the budget {100 * mp['cut_fraction']:.1f} %",
        f"max-plus traffic: {mp['messages']} messages, {mp['bytes'] / 1e6:.1f} MB; "
        f"{mp['messages_per_cycle']:.0f} messages and {mp['bytes_per_cycle'] / 1e3:.0f} kB "
        f"per cycle, {mp['bytes_per_message'] / 1e3:.2f} kB per message",
    ]
    return out


def cmd_profile(args: argparse.Namespace) -> int:
    fig = profile(load(args.run_dir))
    text = json.dumps(fig, indent=2) if args.json else "\n".join(render(fig, nodes=args.nodes))
    try:
        print(text, flush=True)
    except BrokenPipeError:  # the reader stopped early (``| head``): not an error
        os.dup2(os.open(os.devnull, os.O_WRONLY), sys.stdout.fileno())
    return 0
