"""The sensor node's process shell (runtime.md, "One cycle, per node"; navigate.md "One
planning cycle").

:class:`NodeShell` moves messages and enforces deadlines around the pure
:class:`~netguide.nodes.planner.NodePlanner`; it hands the planner, phase by phase, exactly
what :class:`~netguide.launch.navigation.engine.InProcessNetwork` hands it in ``netguide
simulate`` when nothing is lost or late, so both produce the same plans. Its robots' reports
are taken by :class:`~netguide.nodes.reports.ReportDesk`. Deadlines and the lockstep and
realtime cycles: runtime.md, "Cycles and deadlines".
"""

from __future__ import annotations

import contextlib
import logging
import math
import queue
import time
from collections import Counter
from collections.abc import Callable, Collection, Iterable, Iterator, Mapping, Sequence
from dataclasses import dataclass
from typing import Any

from netguide.nodes import wire as convert
from netguide.nodes.confirms import ConfirmDesk
from netguide.nodes.failover import LiveNodes, Partitions, exposed
from netguide.nodes.planner import NodePlanner
from netguide.nodes.protocol import Action, MaxPlusBatch, Report, Status, copies
from netguide.nodes.reports import ReportDesk
from netguide.nodes.shell_metrics import Accounting, CycleLog, PhaseTimer
from netguide.nodes.world import World, load_world, world_bounds
from netguide.runtime.bounds import Bounds, Horizon
from netguide.runtime.deadlines import Clock, Collected, Deadline, Mailbox, MonotonicClock, Pace
from netguide.runtime.faults import child_transport, flaps_of, parse_faults, unfaulted
from netguide.runtime.keys import Keys, proc_name, token_of
from netguide.runtime.screen import ScreenedCall, ScreenedQueue, ctl_check, inbox_check
from netguide.runtime.transport import LivelinessEvent, Transport
from netguide.runtime.wire.messages import (
    Down,
    Heartbeat,
    MaxPlus,
    MessageFactory,
    Metrics,
    Ping,
    Start,
    Stop,
    Tick,
)

log = logging.getLogger(__name__)

#: a max-plus round waits at least this share of the phase deadline for a neighbour's batch
ROUND_SHARE = 20.0

#: the node-to-node phases (the inbox key's last chunk)
NODE_PHASES = ("info", "candidates", "maxplus", "select", "check", "accel", "release")


@dataclass
class Timing:
    """Deadlines of one node (seconds)."""

    phase_timeout: float = 2.0
    budget: float = 1.5
    ready_timeout: float = 60.0

    @property
    def round_timeout(self) -> float:
        """The least a max-plus round waits for a neighbour's batch: a :data:`ROUND_SHARE` of
        the phase deadline (runtime.md "Max-plus rounds")."""
        return self.phase_timeout / ROUND_SHARE


class NodeShell(Accounting):
    """One sensor node: its planner, its transport, its deadlines."""

    def __init__(
        self,
        node: int,
        world: World,
        transport: Transport,
        *,
        run: str,
        timing: Timing,
        initial: Iterable[int] | None,
        clock: Clock | None = None,
        bounds: Bounds | None = None,
        faults: Sequence[object] = (),
    ) -> None:
        self.node = node
        self.name = proc_name("node", node)
        self.world = world
        self.t = transport
        self.run = run
        self.keys = Keys(run)
        self.timing = timing
        self.clock: Clock = clock if clock is not None else MonotonicClock()
        self.make = MessageFactory(run, self.name)
        net = world.network
        self.planner = NodePlanner(node, world.problem.roadmap, net, world.params)
        self.planner.assume(world.problem.first_frame())
        self.neighbours: tuple[int, ...] = tuple(int(n) for n in net.neighbours[node])
        self.own = frozenset(int(v) for v in net.vertices[node])
        # what a message may say, and how much of it is kept (docs/runtime.md, "Security")
        self.bounds = bounds if bounds is not None else world_bounds(world)
        self.horizon = Horizon()
        rounds = self.bounds.max_rounds + self.bounds.select_rounds + self.bounds.follow_rounds
        cap = 2 * (len(NODE_PHASES) + rounds) + 8
        #: the config's liveliness flaps, applied to this node's view of the tokens
        self.flaps = flaps_of(faults)
        self.live: LiveNodes | None = None
        check = inbox_check(node, self.neighbours, self.bounds, self._heard)
        self.inbox = ScreenedQueue(check, per_sender=cap, horizon=self.horizon, copies=True)
        succ = world.problem.roadmap.succ
        self.reports = ReportDesk(
            node, self.own, succ, clock=self.clock, initial=initial, bounds=self.bounds
        )
        self.box = Mailbox(self.inbox, self.clock, per_sender=cap)
        #: how long a max-plus round waits for a neighbour's batch (runtime.md "Max-plus rounds")
        self.pace = Pace(timing.round_timeout, timing.phase_timeout)
        self.confirms = ConfirmDesk(node, self.clock, bounds=self.bounds, per_sender=cap)
        self._dropped_before: dict[str, int] = {}
        self._phase_drops: Counter[str] = Counter()
        #: the metrics of the last finished cycle (sent again on a repeated tick)
        self.last_metrics: Metrics | None = None
        self.ctl: Any = None
        self.parts = Partitions(world.problem.roadmap, net, precompute=False)
        #: the nodes the planner plans without
        self.planned_dead: frozenset[int] = frozenset()
        #: robots' liveliness changes: a robot whose token goes is dead, one whose token
        #: comes back was restarted (navigate.md "Robot faults")
        self.robots_alive: queue.Queue[LivelinessEvent] = queue.Queue()

    # -- set-up ----------------------------------------------------------------------------

    def open(self) -> None:
        """Subscriptions first, then publishers, then (once the neighbours' inboxes match)
        the liveliness token."""
        k, t = self.keys, self.t
        t.subscribe(k.inbox_expr(self.node), self.inbox)
        t.subscribe(k.report_expr(self.node), self.reports.queue)
        t.subscribe(k.confirm_expr(self.node), self.confirms.queue)
        self.live = LiveNodes(
            t.subscribe_liveliness(k.alive_expr("node")),
            me=self.name,
            flaps=self.flaps,
            certified=True,
        )
        self.ctl = t.subscribe(k.ctl_expr(), ScreenedQueue(ctl_check(self.bounds, self.horizon)))
        #: the death certificates (``ctl/down``), taken at once from the transport's thread
        self.certificates = ScreenedCall(ctl_check(self.bounds), self._on_down)
        t.subscribe(k.ctl("down"), self.certificates)
        t.subscribe_liveliness(k.alive_expr("robot"), self.robots_alive, history=False)
        t.declare_publisher(k.ping(self.node))
        t.declare_publisher(k.metrics(self.name))
        end = time.monotonic() + self.timing.ready_timeout
        for n in self.neighbours:
            for ph in NODE_PHASES:
                key = k.inbox(n, self.node, ph)
                if not t.wait_matching(key, max(0.0, end - time.monotonic())):
                    raise RuntimeError(f"{self.name}: neighbour node/{n} never subscribed")
        t.declare_token(k.alive("node", self.node))

    # -- sending ---------------------------------------------------------------------------

    def _send(self, phase: str, out: Mapping[int, Any], cycle: int, round_: int = 0) -> None:
        for dst in sorted(out):
            if dst not in self.neighbours:  # the planner only addresses neighbours
                continue
            if phase == "maxplus":
                msg: Any = convert.maxplus_wire(out[dst], self.make, cycle, round_)
            else:
                msg = convert.phase_wire(phase, out[dst], self.make, cycle, round_)
            self._publish(self.keys.inbox(dst, self.node, phase), msg)

    def _publish(self, key: str, msg: Any) -> None:
        """Publish ``msg`` and, for a phase of :data:`~netguide.nodes.protocol.REPEATED`, its
        copies, each a message of its own (navigate.md "Repeated messages")."""
        self.t.publish(key, msg)
        for _ in range(copies(msg.phase) - 1):
            self.t.publish(key, self.make.again(msg))

    # -- receiving -------------------------------------------------------------------------

    def _deadline(
        self, end: float | None, cap: float | None = None, *, after: float | None = None
    ) -> Deadline:
        """A phase deadline: ``phase_timeout`` from now, or from ``after`` if that is later
        (a neighbour may still be busy until then), capped by ``end`` and ``cap``."""
        start = self.clock.now()
        if after is not None:
            start = max(start, after)
        at = start + self.timing.phase_timeout
        for c in (end, cap):
            if c is not None:
                at = min(at, c)
        return Deadline(self.clock, at)

    def _collect(
        self,
        cyc: CycleLog,
        cycle: int,
        phase: str,
        end: float | None,
        *,
        after: float | None = None,
        round_: int = 0,
        only: Collection[int] | None = None,
    ) -> dict[int, Any]:
        """Every neighbour's message of ``phase`` (of round ``round_`` when not 0: one of an
        earlier round is a copy or late, and is dropped), until the phase deadline; with
        ``only``, the messages of those neighbours are waited for, the others' taken when in."""
        waited = self.neighbours if only is None else [n for n in self.neighbours if n in only]
        names = [proc_name("node", n) for n in waited]
        rest = [proc_name("node", n) for n in self.neighbours if n not in waited]
        where = past = None
        if round_:

            def where(m: Any) -> bool:
                return getattr(m, "round", 0) == round_

            def past(m: Any) -> bool:
                return getattr(m, "round", 0) < round_

        got = self.box.collect(
            cycle,
            phase,
            names,
            self._deadline(end, after=after),
            where=where,
            past=past,
            newest=rest,
        )
        if got.missed:
            cyc.misses[phase] += 1
        return self._values(cyc, phase, got.messages)

    def _values(self, cyc: CycleLog, phase: str, msgs: Mapping[str, Any]) -> dict[int, Any]:
        out: dict[int, Any] = {}
        for src, msg in msgs.items():
            try:
                out[int(src.split("/")[1])] = convert.phase_value(phase, msg)
            except ValueError:
                cyc.drops["phase_kind"] += 1
        return out

    # -- one cycle -------------------------------------------------------------------------

    def _robot_liveliness(self) -> None:
        """Tell the planner of the robots that died (or came back) since the last cycle."""
        while True:
            try:
                ev = self.robots_alive.get_nowait()
            except queue.Empty:
                return
            rid = token_of(ev.key, "robot")
            if rid is not None and rid < len(self.world.problem.starts):
                if ev.alive:
                    self.planner.revive(rid)
                else:
                    self.planner.lose(rid)

    def cycle(self, cycle: int, t0: float, end: float | None = None) -> None:
        """Plan cycle ``cycle`` (started at ``t0`` on the clock; ``end``: realtime cut)."""
        clock, p, k = self.clock, self.planner, self.keys
        self._follow_partition(cycle)
        cyc = CycleLog()
        self.horizon.advance(cycle)
        sent0 = self.t.stats.snapshot()
        opt_at = t0 + self.timing.budget
        if end is not None:
            opt_at = min(opt_at, end)
        timer = PhaseTimer(clock, cyc)
        lap = timer.lap
        self._robot_liveliness()
        self._publish(k.ping(self.node), self.make(Ping, cycle=cycle, phase="ping"))
        got = self.reports.collect(cycle, self._deadline(end))
        reports = got.reports
        cyc.reports += len(reports)
        cyc.report_bytes += got.size
        if got.missed:
            cyc.misses["report"] += 1
        lap("report")
        self._send("info", p.start_cycle(cycle, reports), cycle)
        lap("info")
        infos = self._collect(cyc, cycle, "info", end)
        self._send("candidates", p.on_info(infos), cycle)
        lap("candidates")
        sets = self._collect(cyc, cycle, "candidates", end)
        self._maxplus(cyc, cycle, p.on_candidates(sets), opt_at=opt_at, end=end)
        lap("maxplus")
        rounds = self.world.params.select_rounds
        self._send("select", p.select(), cycle, 1 if rounds > 1 else 0)
        lap("select")
        # a neighbour may iterate until its budget ends (opt_at, give or take the ticks'
        # skew), even when this node had nothing to coordinate: its selections are waited for
        # a phase deadline past that, not from now (runtime.md "Cycles and deadlines")
        after: float | None = opt_at
        for rnd in range(1, rounds):  # the selection rounds (navigate.md "Progress")
            sels = self._collect(
                cyc, cycle, "select", end, after=after, round_=rnd, only=p.select_senders()
            )
            after = None
            self._send("select", p.on_reselect(sels), cycle, rnd + 1)
            lap("select")
        sels = self._collect(
            cyc, cycle, "select", end, after=after, round_=rounds if rounds > 1 else 0
        )
        p.mem.fenced = self._fenced(cycle)
        verdicts = p.on_selections(sels)
        self._send("check", verdicts, cycle)
        lap("check")
        vds = self._collect(cyc, cycle, "check", end, only=p.verdict_senders())
        grants = p.on_verdicts(vds)
        self._send("accel", grants, cycle)
        lap("accel")
        gts = self._collect(cyc, cycle, "accel", end, only=p.grant_senders())
        actions = p.on_grants(gts)
        self._act(cycle, reports, actions)
        lap("action")
        releases, follows = self._follow(cyc, cycle, end, lap)
        leaves_at_goal = self.world.params.on_arrival == "exit"
        let_in = {n: (*grants.get(n, ()), *releases.get(n, ())) for n in self.neighbours}
        acted = {**actions, **follows}
        self.reports.predict(reports, verdicts, let_in, acted, leaves_at_goal=leaves_at_goal)
        if self.reports.expect is not None:  # and those it did not hear from, but may hold
            self.reports.expect |= p.mem.unheard()
        if p.mem.dark:  # who stands on a dark vertex is what it waits to learn: the deadline
            self.reports.expect = None
        timer.close()
        self._publish_metrics(cycle, cyc, sent0, clock.now() - t0)

    def _on_down(self, msg: Any) -> None:
        """The orchestrator's certificate of the nodes it stopped (navigate.md "Death
        certificates"): without it no node counts as dead here."""
        if self.live is not None and isinstance(msg, Down):
            self.live.certify(msg.nodes, msg.cycle)

    def _fenced(self, cycle: int) -> set[int]:
        """The vertices this node adopted from dead nodes whose death certificate it does not
        hold for ``cycle`` (``ctl/down`` of this cycle naming them): blocked this cycle. A
        node that came back (resumed, restarted) is withdrawn before it runs, so an adopter
        that missed the withdrawal grants nothing on its region either (navigate.md "Death
        certificates")."""
        if not self.planned_dead or self.live is None:
            return set()
        base = self.parts.base.owner
        return {
            v
            for v in self.own
            if int(base[v]) != self.node and not self.live.current(int(base[v]), cycle)
        }

    def _heard(self, node: int, cycle: int) -> None:
        """A message of ``node`` reached the inbox (a Zenoh thread): it is alive (a cycle past
        the next is refused at the door, and no evidence)."""
        if self.live is not None and not self.horizon.future(cycle):
            self.live.heard(node, cycle)

    def _adjacent(self, node: int, others: frozenset[int]) -> bool:
        """Whether ``node`` borders this one in the partition without ``others``."""
        return self.parts.borders(self.node, node, others)

    def _follow_partition(self, cycle: int) -> None:
        """Plan on the partition without the nodes taken as dead: token gone, and not heard
        from for more than ``HEARTBEAT_BOUND`` cycles (runtime.md "Failover")."""
        if self.live is None:
            return
        me = self.node
        self.live.take(cycle, self._adjacent)
        returned = self.live.take_returned() - {me}
        if me in self.live.dead:  # its own token gone: its session lost the router
            return
        dead = self.live.dead - {me}
        net = self.parts.of(dead)
        for r in sorted(returned):  # restarted unnoticed: tell it who may stand on its vertices
            self.planner.hand_back({int(v) for v in net.vertices[r]})
        before, self.planned_dead = self.planned_dead, dead
        if dead == before:
            return
        self.planner.repartition(net, exposed(self.parts, me, before, dead))
        self.neighbours = tuple(int(n) for n in net.neighbours[self.node])
        self.own = frozenset(int(v) for v in net.vertices[self.node])
        self.inbox.check = inbox_check(self.node, self.neighbours, self.bounds, self._heard)
        self.reports.own = self.own
        self.reports.expect = None

    def _maxplus(
        self,
        cyc: CycleLog,
        cycle: int,
        first: Mapping[int, MaxPlusBatch],
        *,
        opt_at: float,
        end: float | None,
    ) -> None:
        """The max-plus rounds (runtime.md "Max-plus rounds"): round ``q`` waits for the round
        ``q - 1`` batch of every neighbour not ``done``, at most :attr:`pace`'s bound; a
        neighbour whose batch did not come is not waited for again in this cycle: its newest
        batch is taken when one is in, else its last messages stand."""
        p = self.planner
        rnd = 1
        self._send("maxplus", first, cycle, rnd)
        active = set(self.neighbours)
        lagging: set[int] = set()
        while not p.maxplus_done:
            if self.clock.now() >= opt_at:
                rnd += 1
                self._send("maxplus", p.stop_maxplus(), cycle, rnd)
                cyc.cut = True
                break
            t0 = self.clock.now()
            got = self._round(cycle, rnd, active, lagging, min(opt_at, end or opt_at))
            if not got.missed:
                self.pace.record(self.clock.now() - t0)
            if got.missed and self.clock.now() >= opt_at:
                continue  # the cut-off: stop_maxplus at the top of the loop
            if got.missed:
                cyc.misses["maxplus"] += 1
                lagging |= {int(src.split("/")[1]) for src in got.missing}
            batches: dict[int, MaxPlusBatch] = {}
            for src, b in self._values(cyc, "maxplus", got.messages).items():
                batches[src] = b
                if b.done:
                    active.discard(src)
            out = p.on_maxplus(batches)
            rnd += 1
            self._send("maxplus", out, cycle, rnd)
        cyc.rounds = rnd

    def _round(
        self, cycle: int, rnd: int, active: set[int], lagging: set[int], cap: float
    ) -> Collected:
        """Round ``rnd``'s batches: the neighbours in ``active`` waited for, those also in
        ``lagging`` only taken when in (their newest batch of a round up to ``rnd``)."""
        late = {proc_name("node", n) for n in active & lagging}

        def this_round(m: Any) -> bool:
            if not isinstance(m, MaxPlus):
                return False
            if m.src in late:
                return m.round <= rnd
            return m.round == rnd or (m.done and m.round < rnd)

        names = [proc_name("node", n) for n in sorted(active - lagging)]
        at = min(self.clock.now() + self.pace.bound(), cap)
        return self.box.collect(
            cycle, "maxplus", names, Deadline(self.clock, at), where=this_round, newest=late
        )

    def _follow(
        self, cyc: CycleLog, cycle: int, end: float | None, lap: Callable[[str], None]
    ) -> tuple[dict[int, tuple[int, ...]], dict[int, Action]]:
        """The confirm, release and follow phases (navigate.md "Confirmed acceleration"):
        the releases sent to neighbours and the follow actions sent to own robots."""
        p = self.planner
        rounds = self.world.params.follow_rounds
        released: dict[int, list[int]] = {n: [] for n in self.neighbours}
        followed: dict[int, Action] = {}
        for rnd in range(1, rounds + 1):
            before = self.confirms.received
            confirms, missed = self.confirms.collect(cycle, p.confirmers(), self._deadline(end))
            cyc.reports_by["confirm"] += self.confirms.received - before
            if missed:
                cyc.misses["confirm"] += 1
            lap("confirm")
            releases = p.on_confirms(confirms)
            tag = rnd if rounds > 1 else 0
            self._send("release", releases, cycle, tag)
            for n, lst in releases.items():
                released.setdefault(n, []).extend(lst)
            lap("release")
            got = self._collect(cyc, cycle, "release", end, round_=tag, only=p.release_senders())
            follows = p.on_release(got)
            for rid in sorted(follows):
                msg = convert.action_wire(follows[rid], self.make, cycle, "follow")
                self._publish(self.keys.action(rid, self.node), msg)
            followed.update(follows)
            lap("follow")
        return {n: tuple(lst) for n, lst in released.items()}, followed

    def _act(self, cycle: int, reports: list[Report], actions: Mapping[int, Action]) -> None:
        """Send every robot its action; a robot that reported and got none stays."""
        todo = dict(actions)
        for r in reports:
            if r.robot not in todo and r.status is Status.QUEUED:
                todo[r.robot] = Action(r.robot, None, "stay")
        for rid in sorted(todo):
            msg = convert.action_wire(todo[rid], self.make, cycle)
            self._publish(self.keys.action(rid, self.node), msg)

    # -- main loops ------------------------------------------------------------------------

    def _for_me(self, msg: Any) -> bool:
        return not isinstance(msg, Tick) or msg.nodes is None or self.node in msg.nodes

    def _next_ctl(self) -> Any:
        """The next control message for this node; of queued ticks only the newest counts
        (behind: paused, slow)."""
        msg = self.ctl.get().msg
        while not self._for_me(msg):
            msg = self.ctl.get().msg
        while isinstance(msg, Tick):
            try:
                nxt = self.ctl.get_nowait().msg
            except queue.Empty:
                break
            if not self._for_me(nxt):
                continue
            if isinstance(nxt, Stop | Start) or (isinstance(nxt, Tick) and nxt.cycle > msg.cycle):
                msg = nxt
        return msg

    def _answer(self, cycle: int, phase: str) -> None:
        """Acknowledge a control message (a ``heartbeat`` of phase ``tick`` or ``start``)."""
        self.t.publish(self.keys.metrics(self.name), self.make(Heartbeat, cycle=cycle, phase=phase))

    def _repeat(self, cycle: int) -> None:
        """A tick of a cycle already run: acknowledge it, and send that cycle's metrics again
        if they are the last (they may have been lost)."""
        self._answer(cycle, "tick")
        m = self.last_metrics
        if m is not None and m.cycle == cycle:
            self.t.publish(self.keys.metrics(self.name), self.make.again(m))

    def farewell(self) -> None:
        """The last running totals, as the node stops (past the fault injector: they are the
        measurement; runtime.md "Fault injection")."""
        final = self.make(Metrics, cycle=0, phase="final", account=self.account())
        with contextlib.suppress(Exception):
            unfaulted(self.t).publish(self.keys.metrics(self.name), final)

    def serve(self) -> None:
        """Run cycles until ``ctl/stop``: on each tick (lockstep), or on the clock after
        ``ctl/start`` names an epoch and a period (realtime). Ticks and starts are answered
        and may come more than once (the orchestrator repeats what was not answered)."""
        last = -1
        while True:
            msg = self._next_ctl()
            if isinstance(msg, Stop):
                self.farewell()
                return
            if isinstance(msg, Tick) and msg.cycle > last:
                if msg.cycle != last + 1:
                    self.reports.expect = None  # skipped cycles: the prediction is void
                    if last < 0:  # a restarted process: nothing it remembers holds
                        self.planner.restarted()
                    else:  # paused: what it remembers may be stale
                        self.planner.resumed()
                last = msg.cycle
                self._answer(msg.cycle, "tick")
                self.cycle(msg.cycle, self.clock.now())
            elif isinstance(msg, Tick):
                self._repeat(msg.cycle)
            elif isinstance(msg, Start) and msg.epoch is not None and msg.period_ms:
                self._answer(msg.cycle, "start")
                self._realtime(msg.epoch, msg.period_ms / 1000.0, msg.cycle)
                self.farewell()
                return

    def _realtime(self, epoch_wall: float, period: float, first: int) -> None:
        epoch = epoch_wall - time.time() + self.clock.now()
        c = first
        while True:
            start = epoch + c * period
            while True:
                left = start - self.clock.now()
                if left <= 0:
                    break
                try:
                    msg = self.clock.get(self.ctl, left).msg
                except queue.Empty:  # the cycle starts
                    break
                if isinstance(msg, Stop):
                    return
                if isinstance(msg, Start):  # a repeated start: its answer was lost
                    self._answer(msg.cycle, "start")
            late = self.clock.now() - start
            if late >= period:  # overran whole periods: skip to the current cycle
                c += int(math.floor(late / period))
                self.reports.expect = None
                self.planner.resumed()
                continue
            self.cycle(c, start, end=start + 0.9 * period)
            c += 1


@contextlib.contextmanager
def opened(cfg: dict[str, Any]) -> Iterator[tuple[NodeShell, Transport]]:
    """The node of ``cfg`` with its session open (closed on the way out)."""
    world = load_world(cfg)
    node = int(cfg["id"])
    run = str(cfg["run"])
    tm = cfg.get("timing", {})
    timing = Timing(
        phase_timeout=float(tm.get("phase_timeout_ms", 2000.0)) / 1000.0,
        budget=float(tm.get("budget_ms", 1500.0)) / 1000.0,
        ready_timeout=float(cfg.get("ready_s", Timing.ready_timeout)),
    )
    transport = child_transport(cfg, proc_name("node", node))
    try:
        shell = NodeShell(
            node,
            world,
            transport,
            run=run,
            timing=timing,
            initial=cfg.get("initial"),
            bounds=world_bounds(world, cfg.get("max_cycles")),
            faults=parse_faults(cfg.get("faults") or []),
        )
        shell.open()
        yield shell, transport
    finally:
        transport.close()


def main(cfg: dict[str, Any]) -> None:
    """The node process: ``cfg`` = ``{"spec", "run", "id", "world" | "config", "timing":
    {"phase_timeout_ms", "budget_ms"}, "initial": [robot ids] | None, "faults", "seed",
    "ready_s"}``."""
    with opened(cfg) as (shell, _):
        shell.serve()
