"""What a node's process shell measures and reports each cycle (runtime.md "Observability"):
the time in each phase, deadline misses, messages and bytes by phase, drops by cause, and the
running totals the orchestrator adds up. :class:`Accounting` is mixed into
:class:`~netguide.nodes.shell.NodeShell`; :class:`PhaseTimer` takes the per phase wall, CPU
and run-queue times ``netguide profile`` reads (runtime.md "Profiling").
"""

from __future__ import annotations

import contextlib
import os
import time
from collections import Counter
from dataclasses import dataclass, field
from typing import Any

from netguide.nodes.confirms import ConfirmDesk
from netguide.nodes.failover import LiveNodes, Partitions
from netguide.nodes.planner import NodePlanner
from netguide.nodes.protocol import PHASES
from netguide.nodes.reports import ReportDesk
from netguide.runtime.deadlines import Clock, Mailbox
from netguide.runtime.faults import fault_account
from netguide.runtime.keys import Keys
from netguide.runtime.screen import ScreenedQueue
from netguide.runtime.transport import Transport
from netguide.runtime.wire.messages import Heartbeat, MessageFactory, Metrics

#: this thread's scheduler figures: CPU ns, ns runnable but waiting for a core, time slices
SCHEDSTAT = "/proc/thread-self/schedstat"


@dataclass
class CycleLog:
    """What one cycle measured."""

    phase_ms: dict[str, float] = field(default_factory=dict)
    misses: Counter[str] = field(default_factory=Counter)
    drops: Counter[str] = field(default_factory=Counter)
    reports: int = 0
    report_bytes: int = 0
    #: messages robots sent this node, by phase, other than reports (``confirm``)
    reports_by: Counter[str] = field(default_factory=Counter)
    cut: bool = False
    #: the max-plus exchange rounds of the cycle
    rounds: int = 0
    #: what ``Metrics.profile`` carries (:class:`PhaseTimer`)
    profile: dict[str, float] = field(default_factory=dict)


class PhaseTimer:
    """The time of each phase of one cycle on the planning thread (runtime.md "Profiling"):
    wall ms on the shell's clock, CPU ms of this thread (``cpu.<phase>``), ms it was runnable
    but waited for a core (``runq.<phase>``, where ``/proc`` tells), the cycle's start as Unix
    seconds (``start_s``) and the whole process's CPU ms (``process_cpu``, the Zenoh threads'
    decoding included). The rest of a phase's wall time it waited for messages."""

    def __init__(self, clock: Clock, cyc: CycleLog) -> None:
        self.clock = clock
        self.cyc = cyc
        self._fd: int | None = None
        with contextlib.suppress(OSError):
            self._fd = os.open(SCHEDSTAT, os.O_RDONLY)
        self.mark = clock.now()
        self.cpu = time.thread_time()
        self.process = time.process_time()
        self.runq = self._runq()
        cyc.profile["start_s"] = time.time()

    def _runq(self) -> float:
        if self._fd is None:
            return 0.0
        try:
            return int(os.pread(self._fd, 96, 0).split()[1]) / 1e9
        except (OSError, ValueError, IndexError):
            self.close()
            return 0.0

    def lap(self, phase: str) -> None:
        """The phase ``phase`` ended now (a phase may lap more than once: they add up)."""
        now, cpu, runq = self.clock.now(), time.thread_time(), self._runq()
        cyc, prof = self.cyc, self.cyc.profile
        cyc.phase_ms[phase] = cyc.phase_ms.get(phase, 0.0) + 1000.0 * (now - self.mark)
        prof[f"cpu.{phase}"] = prof.get(f"cpu.{phase}", 0.0) + 1000.0 * max(0.0, cpu - self.cpu)
        if self._fd is not None:
            prof[f"runq.{phase}"] = prof.get(f"runq.{phase}", 0.0) + 1000.0 * max(
                0.0, runq - self.runq
            )
        self.mark, self.cpu, self.runq = now, cpu, runq

    def close(self) -> None:
        """The cycle ended: the process's CPU time, and the ``/proc`` file closed."""
        self.cyc.profile["process_cpu"] = 1000.0 * max(0.0, time.process_time() - self.process)
        if self._fd is not None:
            with contextlib.suppress(OSError):
                os.close(self._fd)
            self._fd = None


class Accounting:
    """The metrics side of a node shell (the shell sets the fields)."""

    name: str
    t: Transport
    keys: Keys
    make: MessageFactory
    planner: NodePlanner
    inbox: ScreenedQueue
    reports: ReportDesk
    confirms: ConfirmDesk
    box: Mailbox
    ctl: Any
    live: LiveNodes | None
    parts: Partitions
    planned_dead: frozenset[int]
    last_metrics: Metrics | None
    _dropped_before: dict[str, int]
    _phase_drops: Counter[str]

    def _adopting(self) -> int:
        """How many dead nodes' vertices this node plans on (it adopted part of their region)."""
        own = self.planner.own_vertices
        first = self.parts.base
        return sum(1 for d in self.planned_dead if own & {int(v) for v in first.vertices[d]})

    def _drop_totals(self) -> Counter[str]:
        """Every message dropped on receipt since the start, by cause."""
        total: Counter[str] = Counter()
        total.update(self.t.stats.snapshot()["dropped"])
        total.update(self.inbox.rejected_snapshot())
        total.update(self.reports.queue.rejected_snapshot())
        total.update(self.confirms.queue.rejected_snapshot())
        if isinstance(self.ctl, ScreenedQueue):
            total.update({f"ctl_{c}": n for c, n in self.ctl.rejected_snapshot().items()})
        total.update({f"mailbox_{c}": n for c, n in self.box.dropped.items()})
        total.update({f"report_{c}": n for c, n in self.reports.drops.items()})
        total.update({f"confirm_{c}": n for c, n in self.confirms.box.dropped.items()})
        total.update(self._phase_drops)
        return total

    def _dropped(self, cyc: CycleLog) -> dict[str, int]:
        self._phase_drops.update(cyc.drops)
        total = self._drop_totals()
        out = {c: n - self._dropped_before.get(c, 0) for c, n in total.items()}
        self._dropped_before = dict(total)
        return {c: n for c, n in out.items() if n}

    def account(self) -> dict[str, int]:
        """The running totals the orchestrator adds up (``Metrics.account``)."""
        out = fault_account(self.t)
        out.update({f"dropped.{c}": n for c, n in self._drop_totals().items() if n})
        if self.live is not None and self.live.flapped:
            out["fault.flap"] = self.live.flapped
        return out

    def _publish_metrics(
        self, cycle: int, cyc: CycleLog, sent0: dict[str, dict[str, int]], busy_s: float
    ) -> None:
        now = self.t.stats.snapshot()
        msgs = {
            ph: now["sent"].get(ph, 0) - sent0["sent"].get(ph, 0)
            for ph in set(now["sent"]) | {"ping"}
        }
        byts = {
            ph: now["sent_bytes"].get(ph, 0) - sent0["sent_bytes"].get(ph, 0)
            for ph in set(now["sent_bytes"])
        }
        msgs = {ph: n for ph, n in msgs.items() if ph in PHASES or ph == "ping"}
        byts = {ph: n for ph, n in byts.items() if ph in PHASES or ph == "ping"}
        msgs["report"] = cyc.reports
        byts["report"] = cyc.report_bytes
        msgs.update(cyc.reports_by)
        st = self.planner.stats
        metrics = self.make(
            Metrics,
            cycle=cycle,
            phase="metrics",
            phase_ms={ph: max(0.0, v) for ph, v in cyc.phase_ms.items()},
            iterations=int(st.iterations),
            converged=bool(st.converged),
            settled=bool(st.settled),
            messages=msgs,
            bytes=byts,
            deadline_misses=dict(cyc.misses),
            dropped=self._dropped(cyc),
            counts={
                "enforcements": int(st.enforcements),
                "accelerations": int(st.accelerations),
                "candidates": int(st.candidates),
                "edges": int(st.edges),
                "dead_nodes": len(self.live.dead) if self.live is not None else 0,
                "adopting": self._adopting(),
                "dark": len(self.planner.mem.dark),
            },
            busy_ms=max(0.0, 1000.0 * busy_s),
            account=self.account(),
            profile={
                **{k: max(0.0, v) for k, v in cyc.profile.items()},
                "rounds": float(cyc.rounds),
                "cut": float(cyc.cut),
            },
        )
        self.last_metrics = metrics
        key = self.keys.metrics(self.name)
        self.t.publish(key, metrics)
        self.t.publish(
            key, self.make(Heartbeat, cycle=cycle, phase="heartbeat", busy_ms=metrics.busy_ms)
        )
