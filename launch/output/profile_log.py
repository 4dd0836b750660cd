"""``profile.csv``: one row per node and cycle of a ``netguide run`` (docs/runtime.md,
"Profiling"), from the nodes' :class:`~netguide.runtime.wire.messages.Metrics`: the per phase
wall, CPU, run-queue ms, messages, bytes and deadline misses, the cycle's start and the
max-plus rounds; what ``netguide profile`` reads. ``simulate`` writes none (one process)."""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from typing import TYPE_CHECKING, Any

from netguide.nodes.protocol import PHASES

if TYPE_CHECKING:  # the reader (``netguide profile``) imports this module: keep it light
    from netguide.launch.output.rundir import RunDir
    from netguide.runtime.wire.messages import Metrics

PROFILE_CSV = "profile.csv"

#: the columns of a row before the per phase ones, in order
HEAD = (
    "cycle",
    "node",
    "neighbours",
    "planning_ms",
    "start_s",
    "busy_ms",
    "process_cpu_ms",
    "iterations",
    "rounds",
    "converged",
    "cut",
)
#: per phase ``<prefix>_<phase>`` columns
PER_PHASE = ("wall", "cpu", "runq", "msgs", "bytes", "misses")


def columns() -> list[str]:
    return [*HEAD, *(f"{c}_{ph}" for ph in PHASES for c in PER_PHASE)]


def node_row(
    cycle: int, node: int, m: Metrics, *, neighbours: Sequence[int], planning_ms: float
) -> dict[str, Any]:
    """The row of ``node``'s metrics ``m`` of ``cycle``."""
    prof = m.profile
    row: dict[str, Any] = {
        "cycle": cycle,
        "node": node,
        "neighbours": " ".join(str(n) for n in neighbours),
        "planning_ms": round(planning_ms, 3),
        "start_s": f"{prof.get('start_s', 0.0):.6f}",
        "busy_ms": round(m.busy_ms, 3),
        "process_cpu_ms": round(prof.get("process_cpu", 0.0), 3),
        "iterations": m.iterations,
        "rounds": int(prof.get("rounds", 0.0)),
        "converged": int(m.converged),
        "cut": int(prof.get("cut", 0.0)),
    }
    for ph in PHASES:
        row[f"wall_{ph}"] = round(m.phase_ms.get(ph, 0.0), 3)
        row[f"cpu_{ph}"] = round(prof.get(f"cpu.{ph}", 0.0), 3)
        row[f"runq_{ph}"] = round(prof[f"runq.{ph}"], 3) if f"runq.{ph}" in prof else ""
        row[f"msgs_{ph}"] = m.messages.get(ph, 0)
        row[f"bytes_{ph}"] = m.bytes.get(ph, 0)
        row[f"misses_{ph}"] = m.deadline_misses.get(ph, 0)
    return row


class NodeLog:
    """The rows of every node's metrics, cycle by cycle (the orchestrator adds each cycle)."""

    def __init__(self, neighbours: Sequence[Sequence[int]]) -> None:
        self.neighbours = [tuple(int(n) for n in ns) for ns in neighbours]
        self.rows: list[dict[str, Any]] = []

    def add(self, cycle: int, metrics: Mapping[str, Metrics], planning_ms: float) -> None:
        """The metrics of ``cycle`` by process name (``node/<id>``)."""
        for name in sorted(metrics, key=lambda s: int(s.split("/")[1])):
            node = int(name.split("/")[1])
            ns = self.neighbours[node] if 0 <= node < len(self.neighbours) else ()
            self.rows.append(
                node_row(cycle, node, metrics[name], neighbours=ns, planning_ms=planning_ms)
            )

    def write(self, rd: RunDir) -> None:
        """``profile.csv`` in the run directory (a header only when no cycle ran)."""
        if self.rows:
            rd.write_csv(PROFILE_CSV, self.rows)
        else:
            rd.write_text(PROFILE_CSV, ",".join(columns()) + "\n")
