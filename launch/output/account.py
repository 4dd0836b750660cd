"""Honest accounting of a deployment (docs/runtime.md, "Accounting"): every fault applied and
every message dropped, added up over the processes.

Each process sends its running totals (``account``: ``fault.<kind>``, ``fault.<kind>.<phase>``,
``dropped.<cause>``) on its per-cycle messages and once more as it stops. Totals only grow, so
the orchestrator keeps, per process, the largest value of each count it has seen: a lost,
late or repeated message costs nothing but freshness. :func:`summary_counts` adds them up with
the orchestrator's own and the process faults it applied.
"""

from __future__ import annotations

from collections import Counter
from collections.abc import Mapping
from dataclasses import dataclass, field
from typing import Any

#: sender-side fault counts that are drops of a message (``dropped`` counts them as causes)
FAULT_DROPS = {"drop": "fault_drop", "partition": "fault_partition", "lost_on_close": "fault_lost"}


@dataclass
class Accounts:
    """The running totals of every process, by process name."""

    by_process: dict[str, dict[str, int]] = field(default_factory=dict)

    def take(self, src: str, account: Mapping[str, int]) -> None:
        mine = self.by_process.setdefault(src, {})
        for k, n in account.items():
            if n > mine.get(k, 0):
                mine[k] = n

    def total(self) -> Counter[str]:
        out: Counter[str] = Counter()
        for acc in self.by_process.values():
            out.update(acc)
        return out


def summary_counts(
    accounts: Accounts,
    *,
    process_faults: Mapping[str, int],
    extra_drops: Mapping[str, int] | None = None,
) -> dict[str, Any]:
    """``faults`` (by kind), ``faults_by_phase`` (link faults: kind -> phase -> count) and
    ``dropped`` (by cause, the faults' drops included) for ``summary.json``."""
    faults: Counter[str] = Counter({k: n for k, n in process_faults.items() if n})
    by_phase: dict[str, dict[str, int]] = {}
    dropped: Counter[str] = Counter()
    for key, n in sorted(accounts.total().items()):
        head, _, rest = key.partition(".")
        if head == "dropped" and rest:
            dropped[rest] += n
        elif head == "fault" and rest:
            kind, _, phase = rest.partition(".")
            if phase:
                by_phase.setdefault(kind, {})[phase] = n
            else:
                faults[kind] += n
                if kind in FAULT_DROPS:
                    dropped[FAULT_DROPS[kind]] += n
    dropped.update({k: n for k, n in (extra_drops or {}).items() if n})
    return {
        "faults": dict(sorted(faults.items())),
        "faults_by_phase": by_phase,
        "dropped": dict(sorted(dropped.items())),
    }
