"""The robots' reports to a sensor node, and which robots the node expects to report
(runtime.md, "One cycle, per node").

:class:`ReportDesk` takes a cycle's reports off the node's screened report subscription: one
per robot, each about a robot on (or queued at) one of the node's vertices, until every
expected robot answered or the deadline. It predicts next cycle's reporters from what the node
decided in this one, so a cycle does not wait out the report deadline when nothing is lost.
"""

from __future__ import annotations

import queue
from collections import Counter
from collections.abc import Collection, Iterable, Mapping, Sequence
from dataclasses import dataclass

from netguide.nodes import wire as convert
from netguide.nodes.protocol import Action, Report, Status
from netguide.runtime.bounds import Bounds
from netguide.runtime.deadlines import Clock, Deadline
from netguide.runtime.screen import ScreenedQueue, Whereabouts, report_check
from netguide.runtime.transport import Delivery
from netguide.runtime.wire.messages import Report as WireReport

#: reports queued per robot at most (one a cycle, and repeats of a lost one)
REPORTS_PER_ROBOT = 16


@dataclass(frozen=True)
class Reports:
    """What one cycle's report phase got."""

    reports: list[Report]
    #: wire bytes of the reports taken
    size: int
    #: the deadline passed before every expected robot answered
    missed: bool


class ReportDesk:
    """The report side of node ``node``, which owns the vertices ``own``."""

    def __init__(
        self,
        node: int,
        own: frozenset[int],
        succ: Sequence[Collection[int]],
        *,
        clock: Clock,
        initial: Iterable[int] | None,
        bounds: Bounds | None = None,
    ) -> None:
        self.own = own
        self.clock = clock
        #: the subscription sink of ``ng/<run>/n/<node>/report/*`` (a robot reports once a
        #: cycle: a few queued per robot at most)
        self.queue = ScreenedQueue(report_check(node, bounds), per_sender=REPORTS_PER_ROBOT)
        #: robots expected to report next cycle (None: unknown, wait for the deadline)
        self.expect: set[int] | None = None if initial is None else {int(r) for r in initial}
        self.drops: Counter[str] = Counter()
        self.whereabouts = Whereabouts(succ)
        self._later: list[Delivery] = []
        #: ``(robot process, cycle)`` -> the ``seq`` of the report taken (the last two
        #: cycles): a later copy is a repeat (navigate.md "Repeated messages")
        self._took: dict[tuple[str, int], int] = {}

    def collect(self, cycle: int, deadline: Deadline) -> Reports:
        """The reports of ``cycle``, by robot id, until every expected robot answered or
        ``deadline``; reports of a later cycle are kept for it."""
        got: dict[int, Report] = {}
        size = 0
        pending, self._later = self._later, []
        self._took = {k: q for k, q in self._took.items() if k[1] >= cycle - 1}

        def take(d: Delivery) -> None:
            nonlocal size
            first = self._took.get((d.msg.src, d.msg.cycle))
            if first is not None:
                self.drops["duplicate" if first == d.msg.seq else "repeat"] += 1
                return
            r = self._screen(d, cycle)
            if r is None:
                return
            if r.robot in got:
                self.drops["duplicate"] += 1
                return
            if not self.whereabouts.plausible(r.robot, cycle, r.vertex):
                self.drops["teleport"] += 1
                return
            self.whereabouts.saw(r.robot, cycle, r.vertex)
            got[r.robot] = r
            self._took[(d.msg.src, cycle)] = d.msg.seq
            size += d.size

        for d in pending:
            take(d)
        while True:  # whatever came already, expected or not: a robot this node did not
            # expect (a restart that remembers nobody, a robot handed back) is seen, and its
            # reports do not pile up until the queue refuses them
            try:
                take(self.queue.get_nowait())
            except queue.Empty:
                break

        def complete() -> bool:
            return self.expect is not None and self.expect <= got.keys()

        missed = False
        while not complete():
            try:
                take(self.queue.get_nowait())
                continue
            except queue.Empty:
                pass
            left = deadline.remaining()
            if left <= 0:
                missed = True
                break
            try:
                take(self.clock.get(self.queue, left))
            except queue.Empty:  # the loop re-checks the deadline
                continue
        return Reports([got[r] for r in sorted(got)], size, missed)

    def _screen(self, d: Delivery, cycle: int) -> Report | None:
        """The report ``d`` carries if it is of ``cycle`` and about a robot of this node;
        ``None`` otherwise (counted, or kept when it is of a later cycle)."""
        m = d.msg
        if not isinstance(m, WireReport):
            self.drops["kind"] += 1
            return None
        if m.cycle < cycle:
            self.drops["stale"] += 1
            return None
        if m.cycle > cycle + 1:  # only the current and the next cycle are kept
            self.drops["future"] += 1
            return None
        if m.cycle > cycle:
            if sum(1 for k in self._later if k.msg.src == m.src) >= REPORTS_PER_ROBOT:
                self.drops["flood"] += 1
            else:
                self._later.append(d)
            return None
        try:
            r = convert.report_value(m)
        except ValueError:
            self.drops["schema"] += 1
            return None
        home = r.vertex if r.vertex is not None else r.start
        if r.status is Status.DONE:  # its departure, to its goal's owner ("Departures")
            home = r.goal
        mine = (
            (r.status is Status.QUEUED and r.start in self.own)
            or (r.status is Status.ACTIVE and r.vertex is not None and r.vertex in self.own)
            or (r.status is Status.DONE and r.vertex is None)
        )
        if not mine or home not in self.own:
            self.drops["not_ours"] += 1
            return None
        return r

    def predict(
        self,
        reports: list[Report],
        verdicts: Mapping[int, Mapping[int, bool]],
        grants: Mapping[int, Iterable[int]],
        actions: Mapping[int, Action],
        *,
        leaves_at_goal: bool,
    ) -> None:
        """Set :attr:`expect` from this cycle: the node's robots that stay or move within its
        region (not those leaving at their goal), the neighbours' robots it let onto its
        vertices (``verdicts``, ``grants``), and the robots queued at its entries."""
        own = self.own
        nxt: set[int] = set()
        for r in reports:
            if r.status is Status.QUEUED:
                nxt.add(r.robot)  # still queued, or entering onto its (our) entry vertex
                continue
            if r.status is Status.DONE:  # gone: waited for only while the node holds it
                continue
            if leaves_at_goal and r.vertex == r.goal:
                continue
            a = actions.get(r.robot)
            target = a.target if a is not None else None
            if target is None or target in own:
                nxt.add(r.robot)
        for vd in verdicts.values():
            nxt.update(rid for rid, ok in vd.items() if ok)
        for g in grants.values():
            nxt.update(g)
        self.expect = nxt
