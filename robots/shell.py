"""The robot's process shell (navigate.md steps 1 and 9; runtime.md "Keys").

One process per robot. It holds the robot's own :class:`~netguide.robots.state.RobotState`
and:

- answers the ping of the node owning its *home vertex* (where it stands, or its entry while
  queued) with a report (``id, vertex, previous vertex, goal``, status, entry). The owner table
  is the sensor network's partition without the nodes whose liveliness token vanished
  (runtime.md "Failover"), so the robot listens to the pings of that node and of its
  neighbours only: after one move, or an adoption, its new owner is one of them;
- executes the action of that cycle (:meth:`RobotState.apply`: an illegal move is refused and
  counted), and stays put without one; an action that moves it (a move, an entry, its exit) it
  first confirms to the node that sent it (``ng/<run>/n/<node>/confirm/<robot>``); told to
  ``wait``, it waits for the cycle's ``follow`` action (an acceleration, or stay) before it
  ends the cycle (navigate.md "Confirmed acceleration"); an actuation fault of the config
  (drawn by :mod:`netguide.robots.actuation`) makes it skip the move or carry it out a cycle
  late, and such a move is not confirmed (navigate.md "Robot faults");
- publishes its own state on ``ng/<run>/r/<robot>/state`` (telemetry for the monitor, never
  read by the planner) and acknowledges the cycle to the orchestrator (``Ack`` on its metrics
  key);
- answers the orchestrator's ``ctl/query`` (docs/runtime.md, "Loss-tolerant control"): the
  initial state again, or, for a cycle that is over, its state and ack of that cycle (ending
  it without an action if the action never came); answers ``ctl/start`` with a heartbeat.

``lockstep``: a cycle ends when the action arrives; a ping of a later cycle while an action
is still missing ends the earlier cycle without one. ``realtime`` (after ``ctl/start``): cycle
``c`` ends at ``epoch + (c + 1) * period`` whatever arrived.
"""

from __future__ import annotations

import contextlib
import logging
import queue
import time
from collections.abc import Iterator, Sequence
from typing import Any

from netguide.nodes import wire as convert
from netguide.nodes.failover import LiveNodes, Partitions
from netguide.nodes.protocol import DONE_REPORTS, Status, copies
from netguide.nodes.world import World, load_world, world_bounds
from netguide.robots.actuation import actuation_fault
from netguide.robots.state import RobotState
from netguide.runtime.bounds import Bounds
from netguide.runtime.faults import (
    child_transport,
    fault_account,
    flaps_of,
    parse_faults,
    unfaulted,
)
from netguide.runtime.keys import Keys, KeySchemeError, parse_key, proc_name
from netguide.runtime.screen import ScreenedCall, ScreenedQueue, robot_check
from netguide.runtime.transport import Delivery, Transport
from netguide.runtime.wire.messages import (
    QUERY_WINDOW,
    TRAIL_CYCLES,
    Ack,
    Action,
    Down,
    Heartbeat,
    MessageFactory,
    Metrics,
    Ping,
    Query,
    Start,
    State,
    Stop,
)

log = logging.getLogger(__name__)

#: deliveries queued per sender at most (a node sends a robot a ping and an action a cycle)
QUEUED_PER_SENDER = 64
#: seconds the robot waits for its node's subscription when the orchestrator names no bound
#: (``cfg["ready_s"]``, which grows with the deployment: docs/runtime.md "Scale on one host")
READY_S = 60.0


class RobotShell:
    def __init__(
        self,
        robot: int,
        world: World,
        transport: Transport,
        *,
        run: str,
        state: RobotState,
        ready_timeout: float = READY_S,
        bounds: Bounds | None = None,
        faults: Sequence[object] = (),
        seed: int = 0,
    ) -> None:
        self.robot = robot
        self.name = proc_name("robot", robot)
        self.world = world
        self.t = transport
        self.keys = Keys(run)
        self.make = MessageFactory(run, self.name)
        self.state = state
        self.succ = world.problem.roadmap.succ
        self.owner = world.network.owner
        self.neighbours = world.network.neighbours
        self.parts = Partitions(world.problem.roadmap, world.network, precompute=False)
        self.live: LiveNodes | None = None
        self.ready_timeout = ready_timeout
        #: actions, pings and control, screened and bounded (docs/runtime.md, "Security")
        check = robot_check(robot, bounds if bounds is not None else world_bounds(world))
        self.q = ScreenedQueue(check, per_sender=QUEUED_PER_SENDER)
        #: the death certificates (``ctl/down``), taken at once, never queued
        self.certificates = ScreenedCall(check, self.on_down)
        self._pings: set[int] = set()
        #: the cycle being executed (its report sent), and the last one finished
        self.current = -1
        self.finished = -1
        self.reported_to: int | None = None
        self.pending: dict[int, Action] = {}
        #: the departure reports sent since it left the roadmap, and the last one's cycle
        self.announced = 0
        self.announced_at = -1
        #: ``(cycle, phase)`` -> the ``seq`` of the action taken (the last two cycles)
        self.taken: dict[tuple[int, str], int] = {}
        self.dropped: dict[str, int] = {}
        #: what was sent for the last few cycles (state, ack), and the initial state
        self.sent: dict[int, tuple[State, Ack]] = {}
        #: every finished cycle's state, compactly (vertex, prev, status, refused): a query for
        #: a cycle past :data:`QUERY_WINDOW` is answered from here, so the monitor's frames can
        #: be mended whole after the last cycle (runtime.md "Loss-tolerant control", the monitor)
        self.trail: dict[int, tuple[int | None, int | None, str, int]] = {}
        self.init_state: State | None = None
        #: the first cycle this process lived (0, or the cycle it was restarted in): it tells
        #: nothing of the cycles before, which an earlier process of it lived
        self.since = 0
        #: the config's faults and seed: actuation faults are drawn here, as the move is made
        self.faults = list(faults)
        self.seed = seed

    def _drop(self, cause: str) -> None:
        self.dropped[cause] = self.dropped.get(cause, 0) + 1

    def home_owner(self) -> int:
        return int(self.owner[self.state.home_vertex])

    def _listen(self) -> None:
        """Listen to the pings of the home vertex's owner and its neighbours."""
        if self.state.status is Status.DONE:  # its departure, to its goal's owner, a while
            want: set[int] = (
                {int(self.owner[self.state.goal])} if self.announced < DONE_REPORTS else set()
            )
        else:
            o = self.home_owner()
            want = {o, *(int(n) for n in self.neighbours[o])}
        for n in sorted(want - self._pings):
            self.t.subscribe(self.keys.ping(n), self.q)
            self.t.declare_publisher(self.keys.report(n, self.robot))
            self.t.declare_publisher(self.keys.confirm(n, self.robot))
        for n in sorted(self._pings - want):
            self.t.unsubscribe(self.keys.ping(n), self.q)
        self._pings = want

    def _follow_partition(self, cycle: int) -> None:
        """Report to the owner of the home vertex in the partition without the nodes taken as
        dead: token gone, and no ping of theirs for more than ``HEARTBEAT_BOUND`` cycles
        (runtime.md "Failover")."""
        if self.live is None or not self.live.take(cycle):
            return
        if len(self.live.dead) >= self.parts.base.m:
            # every node's token gone at once: this robot's own session lost the router, not
            # the nodes their lives; keep reporting where it did (runtime.md "Failover")
            return
        net = self.parts.of(self.live.dead)
        self.owner, self.neighbours = net.owner, net.neighbours
        self._listen()

    def open(self) -> None:
        k, t = self.keys, self.t
        t.subscribe(k.action_expr(self.robot), self.q)
        t.subscribe(k.ctl("stop"), self.q)
        t.subscribe(k.ctl("start"), self.q)
        t.subscribe(k.ctl("query"), self.q)
        self.live = LiveNodes(
            t.subscribe_liveliness(k.alive_expr("node")),
            me=self.name,
            flaps=flaps_of(self.faults),
            certified=True,
        )
        t.subscribe(k.ctl("down"), self.certificates)
        self._listen()
        t.declare_publisher(k.state(self.robot))
        t.declare_publisher(k.metrics(self.name))
        if self.state.status is not Status.DONE:
            key = k.report(self.home_owner(), self.robot)
            if not t.wait_matching(key, self.ready_timeout):
                raise RuntimeError(f"{self.name}: node/{self.home_owner()} never subscribed")
        t.declare_token(k.alive("robot", self.robot))
        self.init_state = self._publish_state(0, "init")

    def account(self) -> dict[str, int]:
        """The running totals the orchestrator adds up (``Ack.account``)."""
        out = fault_account(self.t)
        drops = dict(self.t.stats.snapshot()["dropped"])
        for c, n in [
            *self.dropped.items(),
            *self.q.rejected_snapshot().items(),
            *self.certificates.rejected_snapshot().items(),
        ]:
            drops[c] = drops.get(c, 0) + n
        out.update({f"dropped.{c}": n for c, n in drops.items() if n})
        if self.state.faulted:
            out["fault.actuation"] = self.state.faulted
        if self.live is not None and self.live.flapped:
            out["fault.flap"] = self.live.flapped
        return out

    def _publish_state(self, cycle: int, phase: str) -> State:
        s = self.state
        msg = self.make(
            State,
            cycle=cycle,
            phase=phase,
            robot=self.robot,
            vertex=s.vertex,
            prev=s.prev,
            goal=s.goal,
            status=s.status.value,
            refused=s.refused,
        )
        self.t.publish(self.keys.state(self.robot), msg)
        return msg

    def finish(self, cycle: int, action: Action | None) -> None:
        """End ``cycle``: execute ``action`` (or stay), publish the state, acknowledge."""
        if cycle <= self.finished:
            return
        act = convert.action_value(action) if action is not None else None
        mode = None
        if act is not None and act.target is not None:
            mode = actuation_fault(self.faults, self.seed, self.robot, cycle)
        self.state.apply(act, self.succ, mode)
        self.finished = cycle
        self.pending.pop(cycle, None)
        self._tell(cycle)
        self._listen()

    def _tell(self, cycle: int) -> None:
        """Publish the state and the ack of ``cycle`` (and keep them to send again); nothing
        for a cycle before :attr:`since` (a restarted robot catching up on the clock)."""
        if cycle < self.since:
            return
        state = self._publish_state(cycle, "state")
        ack = self.make(
            Ack,
            cycle=cycle,
            phase="ack",
            robot=self.robot,
            vertex=self.state.vertex,
            account=self.account(),
        )
        self.t.publish(self.keys.metrics(self.name), ack)
        self.sent[cycle] = (state, ack)
        self.sent.pop(cycle - QUERY_WINDOW, None)
        if len(self.trail) < TRAIL_CYCLES:
            self.trail[cycle] = (state.vertex, state.prev, state.status, state.refused)

    def on_query(self, msg: Query, realtime: bool) -> None:
        """Answer ``ctl/query`` (module docstring); repeated queries are answered again."""
        if self.robot not in msg.robots:
            return
        if msg.init:
            if self.init_state is not None:
                self.t.publish(self.keys.state(self.robot), self.make.again(self.init_state))
            return
        c = msg.cycle
        if c < self.since:  # an earlier process of this robot lived that cycle
            return
        kept = self.sent.get(c)
        if kept is not None:
            self.t.publish(self.keys.state(self.robot), self.make.again(kept[0]))
            self.t.publish(self.keys.metrics(self.name), self.make.again(kept[1]))
        elif c in self.trail:  # past the window: the state alone, rebuilt from the trail
            vertex, prev, status, refused = self.trail[c]
            old = self.make(
                State,
                cycle=c,
                phase="state",
                robot=self.robot,
                vertex=vertex,
                prev=prev,
                goal=self.state.goal,
                status=status,
                refused=refused,
            )
            self.t.publish(self.keys.state(self.robot), old)
        elif realtime or c <= self.finished:
            return
        elif c < self.current:  # a cycle it was never pinged in, and has not moved since
            self._tell(c)
        else:  # the cycle is over: no action will come for it any more
            if self.finished < self.current < c:
                self.finish(self.current, None)
            self.finish(c, None)

    def _answer_start(self, msg: Start) -> None:
        self.t.publish(
            self.keys.metrics(self.name), self.make(Heartbeat, cycle=msg.cycle, phase="start")
        )

    def farewell(self) -> None:
        """The last running totals, as the robot stops (past the fault injector: they are the
        measurement; runtime.md "Fault injection")."""
        final = self.make(Metrics, cycle=0, phase="final", account=self.account())
        with contextlib.suppress(Exception):
            unfaulted(self.t).publish(self.keys.metrics(self.name), final)

    def on_ping(self, d: Delivery, msg: Ping, realtime: bool) -> None:
        try:
            k = parse_key(d.key)
        except KeySchemeError:
            self._drop("misrouted")
            return
        if k.node is None:
            return
        if msg.src != proc_name("node", k.node):
            self._drop("spoofed")
            return
        if self.live is not None and k.node.isdigit():  # it is alive (runtime.md "Failover")
            self.live.heard(int(k.node), msg.cycle)
        if self.state.status is Status.DONE:
            self._announce(int(k.node), msg.cycle)
            return
        c = msg.cycle
        if c <= self.finished or c == self.current:
            return
        if not realtime and self.current > self.finished:
            self.finish(self.current, None)  # the action of the last cycle never came
        if realtime:
            for late in range(self.finished + 1, c):
                self.finish(late, self.pending.get(late))
        if self.state.status is Status.DONE:
            return
        self._follow_partition(c)
        if int(k.node) != self.home_owner():
            return  # a neighbour of the owner pinging its own robots
        self.current = c
        self.reported_to = int(k.node)
        report = convert.report_wire(self.state.report(), self.make, c)
        self._publish(self.keys.report(self.reported_to, self.robot), report)

    def _publish(self, key: str, msg: Any) -> None:
        """Publish ``msg`` and, for a phase of :data:`~netguide.nodes.protocol.REPEATED`, its
        copies, each a message of its own (navigate.md "Repeated messages")."""
        self.t.publish(key, msg)
        for _ in range(copies(msg.phase) - 1):
            self.t.publish(key, self.make.again(msg))

    def _announce(self, node: int, cycle: int) -> None:
        """A robot that left the roadmap answers its goal's owner's ping with a report of
        status ``done``, for :data:`~netguide.nodes.protocol.DONE_REPORTS` cycles (navigate.md
        "Departures")."""
        if node != int(self.owner[self.state.goal]) or cycle <= self.announced_at:
            return
        if self.announced >= DONE_REPORTS:
            self._listen()
            return
        self.announced += 1
        self.announced_at = cycle
        report = convert.report_wire(self.state.report(), self.make, cycle)
        self._publish(self.keys.report(node, self.robot), report)

    def on_action(self, msg: Action, realtime: bool, key: str | None = None) -> None:
        if msg.robot != self.robot or self.reported_to is None:
            self._drop("foreign")
            return
        if key is not None and parse_key(key).node != str(self.reported_to):
            self._drop("not_owner")  # only the node it reported to may act for it
            return
        if self.taken.get((msg.cycle, msg.phase), msg.seq) != msg.seq:
            # a copy of an action already taken (navigate.md "Repeated messages")
            self._drop("repeat")
            return
        if (
            msg.src != proc_name("node", self.reported_to)
            or msg.cycle != self.current
            or msg.cycle <= self.finished
        ):
            self._drop("stale")
            return
        held = self.pending.get(msg.cycle)
        self.taken = {k: q for k, q in self.taken.items() if k[0] >= msg.cycle - 1}
        self.taken[(msg.cycle, msg.phase)] = msg.seq
        if msg.phase == "follow":
            if held is not None and held.mode != "wait":
                self._drop("foreign")  # a follow for a robot that was not told to wait
                return
            if msg.mode == "accel" and msg.confirm:
                self._confirm(msg)  # a follow round before the last: a robot may follow it
        elif held is not None:
            self._drop("duplicate")
            return
        else:
            self._confirm(msg)
        if realtime or msg.mode == "wait":
            self.pending[msg.cycle] = msg
        else:
            self.finish(msg.cycle, msg)

    def _confirm(self, msg: Action) -> None:
        """Confirm an action that moves the robot to the node that sent it, before it is
        carried out (navigate.md "Confirmed acceleration")."""
        act = convert.action_value(msg)
        mode = None  # a move the actuation fault keeps from being made is not confirmed
        if act.target is not None:
            mode = actuation_fault(self.faults, self.seed, self.robot, msg.cycle)
        conf = self.state.confirmation(act, self.succ, mode)
        if conf is None or self.reported_to is None:
            return
        out = convert.confirm_wire(conf, self.make, msg.cycle)
        self._publish(self.keys.confirm(self.reported_to, self.robot), out)

    def on_down(self, msg: Any) -> None:
        """The orchestrator's certificate of the nodes it stopped (navigate.md "Death
        certificates"; from the transport's thread): without it no node counts as dead."""
        if self.live is not None and isinstance(msg, Down):
            self.live.certify(msg.nodes, msg.cycle)

    def serve(self) -> None:
        """Lockstep until ``ctl/start`` switches to realtime; leave on ``ctl/stop``."""
        while True:
            d = self.q.get()
            msg = d.msg
            if isinstance(msg, Stop):
                self.farewell()
                return
            if isinstance(msg, Ping):
                self.on_ping(d, msg, realtime=False)
            elif isinstance(msg, Action):
                self.on_action(msg, realtime=False, key=d.key)
            elif isinstance(msg, Query):
                self.on_query(msg, realtime=False)
            elif isinstance(msg, Start) and msg.epoch is not None and msg.period_ms:
                self._answer_start(msg)
                self._realtime(msg.epoch, msg.period_ms / 1000.0, msg.cycle)
                self.farewell()
                return

    def _realtime(self, epoch_wall: float, period: float, first: int) -> None:
        epoch = epoch_wall - time.time() + time.monotonic()
        self.finished = max(self.finished, first - 1)
        while True:
            c = self.finished + 1
            boundary = epoch + (c + 1) * period
            left = boundary - time.monotonic()
            if left <= 0:
                self.finish(c, self.pending.get(c))
                continue
            try:
                d = self.q.get(timeout=left)
            except queue.Empty:
                continue
            msg = d.msg
            if isinstance(msg, Stop):
                return
            if isinstance(msg, Ping):
                self.on_ping(d, msg, realtime=True)
            elif isinstance(msg, Action):
                self.on_action(msg, realtime=True, key=d.key)
            elif isinstance(msg, Query):
                self.on_query(msg, realtime=True)
            elif isinstance(msg, Start):  # a repeated start: its answer was lost
                self._answer_start(msg)


def initial_state(cfg: dict[str, Any], world: World) -> RobotState:
    robot = int(cfg["id"])
    p = world.problem
    st = RobotState(
        robot=robot, start=p.starts[robot], goal=p.goals[robot], on_arrival=p.on_arrival
    )
    if cfg.get("placed"):
        st.place()
    resume = cfg.get("resume")
    if isinstance(resume, dict):  # a restarted robot: where the monitor last saw it
        st.status = Status(resume["status"])
        st.vertex = resume["vertex"]
        st.prev = resume["prev"]
        st.waited = int(resume.get("waited", 0))
    return st


@contextlib.contextmanager
def opened(cfg: dict[str, Any]) -> Iterator[tuple[RobotShell, Transport]]:
    """The robot of ``cfg`` with its session open (closed on the way out)."""
    world = load_world(cfg)
    robot = int(cfg["id"])
    run = str(cfg["run"])
    transport = child_transport(cfg, proc_name("robot", robot))
    try:
        shell = RobotShell(
            robot,
            world,
            transport,
            run=run,
            state=initial_state(cfg, world),
            bounds=world_bounds(world, cfg.get("max_cycles")),
            faults=parse_faults(cfg.get("faults") or []),
            seed=int(cfg.get("seed", 0)),
            ready_timeout=float(cfg.get("ready_s", READY_S)),
        )
        resume = cfg.get("resume")
        if isinstance(resume, dict):
            shell.since = int(resume.get("since", 0))
        shell.open()
        yield shell, transport
    finally:
        transport.close()


def main(cfg: dict[str, Any]) -> None:
    """The robot process: ``cfg`` = ``{"spec", "run", "id", "placed": bool, "world" |
    "config", "faults", "seed", "resume": state | None}``."""
    with opened(cfg) as (shell, _):
        shell.serve()
