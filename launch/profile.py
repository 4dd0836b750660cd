"""Where a ``netguide run``'s cycles spent their time, from its ``profile.csv`` (docs/runtime.md,
"Profiling"): planning per cycle; per phase the slowest node's wall time and how much of it
was computing, waiting for a core and waiting for messages; per node the totals; the critical
path of each cycle (which node's which phase held everyone up); max-plus rounds, convergence
and message sizes.

Only the standard library is imported (the command starts fast). :func:`load` reads a run
directory (one :class:`ProfileError` line for one that is not a profiled run);
:func:`critical_path` walks one cycle back from the node that finished last; :func:`profile`
puts the figures together as a dict.
"""

from __future__ import annotations

import csv
import json
import math
from collections import Counter
from collections.abc import Iterable, Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from netguide.launch.errors import InputError
from netguide.launch.output.profile_log import PROFILE_CSV
from netguide.launch.stats import percentile, spread
from netguide.nodes.protocol import PHASES

#: phase -> the phases of the neighbours whose messages it waits for (a message is taken as
#: sent when its sender's phase ended); the other phases wait for no neighbour
WAITS_ON: dict[str, tuple[str, ...]] = {
    "candidates": ("info",),
    "maxplus": ("candidates", "maxplus"),
    "check": ("select",),
    "accel": ("check",),
    "action": ("accel",),
    "follow": ("release",),
}


class ProfileError(InputError):
    """A directory ``netguide profile`` cannot read (one line)."""


@dataclass
class NodeCycle:
    """One node's row of one cycle (times in ms; ``start`` in Unix seconds)."""

    node: int
    neighbours: tuple[int, ...]
    start: float
    planning_ms: float
    busy_ms: float
    process_cpu_ms: float
    iterations: int
    rounds: int
    converged: bool
    cut: bool
    wall: dict[str, float] = field(default_factory=dict)
    cpu: dict[str, float] = field(default_factory=dict)
    runq: dict[str, float] = field(default_factory=dict)
    msgs: dict[str, int] = field(default_factory=dict)
    bytes: dict[str, int] = field(default_factory=dict)

    def split(self, phase: str, span: float) -> tuple[float, float, float]:
        """``span`` ms of ``phase`` as (computing, waiting for a core, waiting for messages):
        its CPU time first, then its run-queue time, the rest waiting."""
        c = min(self.cpu.get(phase, 0.0), span)
        r = min(self.runq.get(phase, 0.0), span - c)
        return c, r, max(0.0, span - c - r)


@dataclass(frozen=True)
class Segment:
    """A stretch of a critical path: ``ms`` of ``node``'s ``phase``, split as
    :meth:`NodeCycle.split`."""

    node: int
    phase: str
    ms: float
    cpu: float
    runq: float
    wait: float


def _row(d: Mapping[str, str]) -> NodeCycle:
    def f(key: str) -> float:
        v = d.get(key) or ""
        return float(v) if v != "" else 0.0

    nc = NodeCycle(
        node=int(d["node"]),
        neighbours=tuple(int(n) for n in (d.get("neighbours") or "").split()),
        start=f("start_s"),
        planning_ms=f("planning_ms"),
        busy_ms=f("busy_ms"),
        process_cpu_ms=f("process_cpu_ms"),
        iterations=int(f("iterations")),
        rounds=int(f("rounds")),
        converged=bool(int(f("converged"))),
        cut=bool(int(f("cut"))),
    )
    for ph in PHASES:
        nc.wall[ph] = f(f"wall_{ph}")
        nc.cpu[ph] = f(f"cpu_{ph}")
        nc.runq[ph] = f(f"runq_{ph}")
        nc.msgs[ph] = int(f(f"msgs_{ph}"))
        nc.bytes[ph] = int(f(f"bytes_{ph}"))
    if not all(math.isfinite(v) and v >= 0 for v in (*nc.wall.values(), *nc.cpu.values())):
        raise ValueError("a phase time is negative or not finite")
    return nc


def load(run_dir: Path) -> dict[int, list[NodeCycle]]:
    """The rows of ``run_dir/profile.csv`` by cycle; :class:`ProfileError` for a directory
    that is not a run, a run without per-process metrics, or a malformed file."""
    if not run_dir.is_dir():
        raise ProfileError(f"{run_dir}: not a directory")
    summary = run_dir / "summary.json"
    if not summary.is_file():
        raise ProfileError(f"{run_dir}: not a run directory (no summary.json)")
    path = run_dir / PROFILE_CSV
    if not path.is_file():
        try:
            ran = "runtime" in json.loads(summary.read_text())
        except (OSError, ValueError):
            ran = False
        what = (
            "a run recorded before profile.csv existed"
            if ran
            else "a `netguide simulate` run (one process) has no per-process metrics; "
            "profile a `netguide run`"
        )
        raise ProfileError(f"{run_dir}: no {PROFILE_CSV}: {what}")
    out: dict[int, list[NodeCycle]] = {}
    with path.open(newline="") as fh:
        reader = csv.DictReader(fh)
        missing = {"cycle", "node", "wall_maxplus"} - set(reader.fieldnames or ())
        if missing:
            raise ProfileError(f"{path}: not a profile (no column {sorted(missing)[0]})")
        for i, d in enumerate(reader, start=2):
            try:
                out.setdefault(int(d["cycle"]), []).append(_row(d))
            except (ValueError, TypeError, KeyError) as err:
                raise ProfileError(f"{path}: line {i}: {err}") from err
    if not out:
        raise ProfileError(f"{path}: no cycle ran")
    return out


def windows(nodes: Iterable[NodeCycle]) -> dict[int, list[tuple[float, float]]]:
    """Each node's phases as (start, end) ms after the first node's cycle start."""
    nodes = list(nodes)
    origin = min(nc.start for nc in nodes)
    out: dict[int, list[tuple[float, float]]] = {}
    for nc in nodes:
        t = 1000.0 * (nc.start - origin)
        spans = []
        for ph in PHASES:
            spans.append((t, t + nc.wall[ph]))
            t += nc.wall[ph]
        out[nc.node] = spans
    return out


def critical_path(nodes: Sequence[NodeCycle]) -> list[Segment]:
    """The critical path of one cycle, last stretch first (docs/runtime.md "Profiling"): from
    the node whose last phase ended last, back through each phase; where a phase waits for its
    neighbours' messages and the last of them came while it was running, the path goes on at
    that neighbour's phase, else at the node's own previous phase."""
    by = {nc.node: nc for nc in nodes}
    win = windows(nodes)
    last = len(PHASES) - 1
    node = max(win, key=lambda n: (win[n][last][1], -n))
    i = last
    path: list[Segment] = []
    for _ in range(4 * len(PHASES) * (len(by) + 1)):  # times fall at every jump: a bound
        ph = PHASES[i]
        s, e = win[node][i]
        best: tuple[float, int, int] | None = None
        for q in WAITS_ON.get(ph, ()):
            j = PHASES.index(q)
            for m in by[node].neighbours:
                if m in win and s < win[m][j][1] < e and (best is None or win[m][j][1] > best[0]):
                    best = (win[m][j][1], m, j)
        lo = best[0] if best is not None else s
        c, r, w = by[node].split(ph, e - lo)
        path.append(Segment(node, ph, e - lo, c, r, w))
        if best is not None:
            node, i = best[1], best[2]
        elif i == 0:
            break
        else:
            i -= 1
    return path


def holder(path: Sequence[Segment]) -> Segment | None:
    """The longest stretch of a path: the node's phase that held everyone up."""
    return max(path, key=lambda sg: sg.ms, default=None)


def _phase_figures(cycles: Mapping[int, list[NodeCycle]]) -> dict[str, Any]:
    """Per phase: the slowest node's wall time, and its split, over cycles."""
    out: dict[str, Any] = {}
    for ph in PHASES:
        walls: list[float] = []
        parts: list[tuple[float, float, float]] = []
        slowest: Counter[int] = Counter()
        for nodes in cycles.values():
            nc = max(nodes, key=lambda x: (x.wall[ph], -x.node))
            walls.append(nc.wall[ph])
            parts.append(nc.split(ph, nc.wall[ph]))
            slowest[nc.node] += 1
        out[ph] = {
            "wall_ms": spread(walls),
            "cpu_ms_p50": percentile([p[0] for p in parts], 50),
            "runq_ms_p50": percentile([p[1] for p in parts], 50),
            "wait_ms_p50": percentile([p[2] for p in parts], 50),
            "slowest_node": slowest.most_common(1)[0][0],
        }
    return out


def _node_figures(
    cycles: Mapping[int, list[NodeCycle]], paths: Mapping[int, list[Segment]]
) -> dict[int, dict[str, float]]:
    """Per node: totals over the run (ms), and its time on the critical paths."""
    out: dict[int, dict[str, float]] = {}
    for nodes in cycles.values():
        for nc in nodes:
            d = out.setdefault(
                nc.node, dict.fromkeys(("wall", "cpu", "runq", "process_cpu", "on_path"), 0.0)
            )
            d["wall"] += sum(nc.wall.values())
            d["cpu"] += sum(nc.cpu.values())
            d["runq"] += sum(nc.runq.values())
            d["process_cpu"] += nc.process_cpu_ms
    for path in paths.values():
        for sg in path:
            out[sg.node]["on_path"] += sg.ms
    return dict(sorted(out.items()))


def _path_figures(paths: Mapping[int, list[Segment]]) -> dict[str, Any]:
    """The critical paths taken together: time by phase (split), and who held them up."""
    by_phase = {ph: dict.fromkeys(("ms", "cpu", "runq", "wait"), 0.0) for ph in PHASES}
    held: Counter[tuple[int, str]] = Counter()
    held_phase: Counter[str] = Counter()
    lengths = []
    for path in paths.values():
        lengths.append(sum(sg.ms for sg in path))
        for sg in path:
            d = by_phase[sg.phase]
            d["ms"] += sg.ms
            d["cpu"] += sg.cpu
            d["runq"] += sg.runq
            d["wait"] += sg.wait
        h = holder(path)
        if h is not None:
            held[(h.node, h.phase)] += 1
            held_phase[h.phase] += 1
    n = max(1, len(paths))
    return {
        "length_ms": spread(lengths),
        "by_phase_ms_per_cycle": {
            ph: {k: v / n for k, v in d.items()} for ph, d in by_phase.items() if d["ms"] > 0
        },
        "held_by": [
            {"node": node, "phase": ph, "cycles": c} for (node, ph), c in held.most_common(5)
        ],
        "held_by_phase": dict(held_phase.most_common()),
    }


def _maxplus_figures(cycles: Mapping[int, list[NodeCycle]]) -> dict[str, Any]:
    iters = [max(nc.iterations for nc in ns) for ns in cycles.values()]
    rounds = [max(nc.rounds for nc in ns) for ns in cycles.values()]
    msgs = [sum(nc.msgs["maxplus"] for nc in ns) for ns in cycles.values()]
    byts = [sum(nc.bytes["maxplus"] for nc in ns) for ns in cycles.values()]
    n = max(1, len(cycles))
    return {
        "iterations": {"mean": sum(iters) / n, "max": max(iters, default=0)},
        "rounds": {"mean": sum(rounds) / n, "max": max(rounds, default=0)},
        "converged_fraction": sum(all(nc.converged for nc in ns) for ns in cycles.values()) / n,
        "cut_fraction": sum(any(nc.cut for nc in ns) for ns in cycles.values()) / n,
        "messages": sum(msgs),
        "bytes": sum(byts),
        "messages_per_cycle": sum(msgs) / n,
        "bytes_per_cycle": sum(byts) / n,
        "bytes_per_message": sum(byts) / sum(msgs) if sum(msgs) else 0.0,
    }


def profile(cycles: Mapping[int, list[NodeCycle]]) -> dict[str, Any]:
    """Every figure of the profile (docs/runtime.md "Profiling") as a JSON-able dict."""
    paths = {c: critical_path(ns) for c, ns in sorted(cycles.items())}
    planning = [ns[0].planning_ms for ns in cycles.values()]
    cpu = [sum(sum(nc.cpu.values()) for nc in ns) for ns in cycles.values()]
    proc = [sum(nc.process_cpu_ms for nc in ns) for ns in cycles.values()]
    return {
        "cycles": len(cycles),
        "nodes": len({nc.node for ns in cycles.values() for nc in ns}),
        "planning_ms": spread(planning),
        "node_cpu_ms_per_cycle": {"planning_threads": spread(cpu), "processes": spread(proc)},
        "phases": _phase_figures(cycles),
        "nodes_ms": {str(k): v for k, v in _node_figures(cycles, paths).items()},
        "critical_path": _path_figures(paths),
        "paths": {
            str(c): [{"node": sg.node, "phase": sg.phase, "ms": round(sg.ms, 3)} for sg in p]
            for c, p in paths.items()
        },
        "maxplus": _maxplus_figures(cycles),
    }
