"""What the navigation orchestrator received (docs/runtime.md, "Loss-tolerant control" and
"Accounting"), and one cycle's record from the nodes' metrics."""

from __future__ import annotations

from collections import Counter
from dataclasses import dataclass, field
from typing import Any

from netguide.launch.navigation.engine import CycleRecord
from netguide.launch.output.account import Accounts
from netguide.nodes.protocol import PHASES
from netguide.runtime.wire.messages import Metrics


@dataclass
class Inbox:
    """What the orchestrator has received, by cycle."""

    acks: dict[int, set[int]] = field(default_factory=dict)
    ack_t: dict[int, float] = field(default_factory=dict)
    metrics: dict[int, dict[str, Metrics]] = field(default_factory=dict)
    alive: set[str] = field(default_factory=set)
    received: Counter[str] = field(default_factory=Counter)
    exits: list[dict[str, Any]] = field(default_factory=list)
    #: cycle -> the nodes that answered its tick (or sent its metrics)
    ticked: dict[int, set[str]] = field(default_factory=dict)
    #: the processes that answered ``ctl/start`` (or showed a realtime cycle)
    started: set[str] = field(default_factory=set)
    accounts: Accounts = field(default_factory=Accounts)


def aggregate(metrics: dict[str, Metrics], planning_ms: float) -> CycleRecord:
    """One cycle's record from the nodes' metrics (docs/runtime.md, "Orchestrator")."""
    rec = CycleRecord()
    rec.planning_ms = planning_ms
    for m in metrics.values():
        for ph in PHASES:
            rec.phase_ms[ph] = max(rec.phase_ms[ph], m.phase_ms.get(ph, 0.0))
            rec.messages[ph] += m.messages.get(ph, 0)
            rec.bytes[ph] += m.bytes.get(ph, 0)
        rec.iterations = max(rec.iterations, m.iterations)
        rec.converged = rec.converged and m.converged
        rec.settled = rec.settled and m.settled
        rec.enforcements += m.counts.get("enforcements", 0)
        rec.accelerations += m.counts.get("accelerations", 0)
        rec.candidates += m.counts.get("candidates", 0)
        rec.edges += m.counts.get("edges", 0)
        rec.deadline_misses += sum(m.deadline_misses.values())
    return rec
