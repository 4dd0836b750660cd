"""A sensor node's process in ``mission: area-patrol`` under ``netguide run``
(docs/area-patrol.md, "In the runtime").

The process first runs the navigation node (:mod:`netguide.nodes.shell`) that guides the
robots to their start points; on ``ctl/stop`` it switches to the patrol, on the same session:

- every node replicates the patrol's :class:`~netguide.patrol.area.simulate.Schedule` (built
  from the shared plan and the robots' arrival times at their start points, announced by
  ``PatrolStart``); replicas fed the same disturbances stay identical, so every node knows
  where every robot is meant to be;
- on each ``PatrolTick`` (cycle ``n`` ending at ``time``) the node applies the disturbances
  that fell due, and sends each robot standing on one of *its* cells at the start of the cycle
  its arrivals of the cycle (``Itinerary``);
- it *detects* what happens on its cells: an event at one of them when the patrol clock
  reaches it (the events of the config, or generated, stand for what the node's sensor
  would see), and the loss of a robot on one of them when that robot's liveliness token
  disappears (its process died);
- a detection is spread to every node by an echo algorithm over the 1-hop neighbour links
  (``Flood`` forwarded once by each node, ``Echo`` back along the tree); the detecting node
  sends its per-cycle ``PatrolMetrics`` only when the echo has come back, so every replica
  has the disturbance before the next cycle starts. It reports what it detected and when the
  next thing must happen (the orchestrator's next tick lands on every event and every
  deferred disturbance exactly).

Messages from non-neighbours or with a spoofed source are dropped and counted.
"""

from __future__ import annotations

import logging
import queue
import time
from dataclasses import dataclass, field
from typing import Any

from netguide.patrol.area.cycle import Cycle
from netguide.patrol.area.events import Event
from netguide.patrol.area.grid import Cell, CostLayers, Grid
from netguide.patrol.area.initialization import Initialization
from netguide.patrol.area.simulate import RobotLoss, Schedule
from netguide.patrol.area.timeline import EPS
from netguide.runtime.keys import Keys, KeySchemeError, parse_key, proc_name, token_of
from netguide.runtime.transport import Delivery, LivelinessEvent, Transport
from netguide.runtime.wire.area import (
    Disturbance,
    Echo,
    Flood,
    Itinerary,
    PatrolMetrics,
    PatrolReady,
    PatrolStart,
    PatrolTick,
)
from netguide.runtime.wire.messages import MessageFactory, Stop
from netguide.runtime.world import World

log = logging.getLogger(__name__)

#: the key the patrol data is shared under in the fork server
AREA_KEY = "area-world"
#: a patrol process with nothing to do for this long leaves (its orchestrator is gone)
IDLE_TIMEOUT_S = 300.0
#: how long a detecting node waits for its echoes before reporting anyway
ECHO_TIMEOUT_S = 30.0


@dataclass(frozen=True)
class AreaWorld:
    """The read-only patrol data every process of the deployment shares."""

    grid: Grid
    costs: CostLayers
    cycle: Cycle
    init: Initialization
    #: every event of the run; its index is its order key
    events: tuple[Event, ...]
    #: robot -> order key of its loss: after the events, the config's losses in their order,
    #: then any other robot (the order the one-process simulation uses)
    loss_order: dict[int, int]
    laps: float
    tick: float
    #: vertex id -> cell and back
    cells: tuple[Cell, ...]
    ids: dict[Cell, int]


def to_disturbance(d: Disturbance) -> Event | RobotLoss:
    if d.what == "event":
        if d.cell is None or d.handle is None or d.deadline is None:
            raise ValueError("an event needs cell, handle and deadline")
        return Event((d.cell[0], d.cell[1]), d.time, d.handle, d.deadline)
    if d.robot is None:
        raise ValueError("a loss needs a robot")
    return RobotLoss(d.robot, d.time)


@dataclass
class _Flood:
    parent: int | None
    waiting: set[int] = field(default_factory=set)


class PatrolNode:
    """The patrol half of a node process (see the module docstring)."""

    def __init__(
        self, node: int, world: World, area: AreaWorld, transport: Transport, run: str
    ) -> None:
        self.node = node
        self.name = proc_name("node", node)
        self.area = area
        self.owner = world.network.owner
        self.neighbours = tuple(int(n) for n in world.network.neighbours[node])
        self.t = transport
        self.keys = Keys(run)
        self.make = MessageFactory(run, self.name)
        self.q: queue.Queue[Any] = queue.Queue()
        self.schedule: Schedule | None = None
        self.k = 0
        self.prev: float | None = None
        self.alive: set[int] = set()
        self.ever_alive: set[int] = set()
        self.lost: set[int] = set()  # robots whose loss is known (offered)
        self.detected_events: set[int] = set()
        self.mine = [
            i for i, e in enumerate(area.events) if int(self.owner[area.ids[e.at]]) == node
        ]
        self.floods: dict[tuple[int, int], _Flood] = {}
        self.done: set[tuple[int, int]] = set()
        self.report: PatrolMetrics | None = None  # held back until my floods have echoed
        self.report_by = 0.0
        self.counts: dict[str, int] = {}

    def _count(self, what: str, n: int = 1) -> None:
        self.counts[what] = self.counts.get(what, 0) + n

    # -- wiring ------------------------------------------------------------------------------

    def open(self) -> None:
        k, t = self.keys, self.t
        t.subscribe(k.ctl("patrol"), self.q)
        t.subscribe(k.ctl("end"), self.q)
        t.subscribe(k.inbox_expr(self.node, phase="flood"), self.q)
        t.subscribe(k.inbox_expr(self.node, phase="echo"), self.q)
        t.subscribe_liveliness(k.alive_expr("robot"), self.q)
        for nb in self.neighbours:
            t.declare_publisher(k.inbox(nb, self.node, "flood"))
            t.declare_publisher(k.inbox(nb, self.node, "echo"))
        t.declare_publisher(k.metrics(self.name))
        t.publish(k.metrics(self.name), self.make(PatrolReady, cycle=0, phase="ready"))

    def serve(self) -> None:
        while True:
            wait = IDLE_TIMEOUT_S
            if self.report is not None:
                wait = max(0.0, self.report_by - time.monotonic())
            try:
                item = self.q.get(timeout=wait)
            except queue.Empty:
                if self.report is None:
                    log.warning("%s: no patrol traffic for %.0f s, leaving", self.name, wait)
                    return
                self._count("echo_timeouts")
                self._send_report()
                continue
            if isinstance(item, LivelinessEvent):
                self._liveliness(item)
                continue
            if not isinstance(item, Delivery):
                continue
            msg = item.msg
            if isinstance(msg, Stop):
                return
            if isinstance(msg, PatrolStart):
                self._start(msg)
            elif isinstance(msg, PatrolTick):
                self._tick(msg.cycle, msg.time)
            elif isinstance(msg, Flood | Echo):
                nb = self._neighbour(item)
                if nb is None:
                    continue
                if isinstance(msg, Flood):
                    self._on_flood(nb, msg)
                else:
                    self._heard((msg.origin, msg.order), nb)

    def _neighbour(self, d: Delivery) -> int | None:
        try:
            k = parse_key(d.key)
        except KeySchemeError:
            self._count("dropped_misrouted")
            return None
        if k.peer is None or not k.peer.isdigit() or int(k.peer) not in self.neighbours:
            self._count("dropped_non_neighbour")
            return None
        if d.msg.src != proc_name("node", k.peer):
            self._count("dropped_spoofed")
            return None
        return int(k.peer)

    def _liveliness(self, ev: LivelinessEvent) -> None:
        r = token_of(ev.key, "robot")
        if r is None:
            return
        if ev.alive:
            self.alive.add(r)
            self.ever_alive.add(r)
        else:
            self.alive.discard(r)

    # -- the patrol --------------------------------------------------------------------------

    def _start(self, msg: PatrolStart) -> None:
        area = self.area
        self.k = len(msg.ready)
        transit = [[(float(msg.ready[r]), area.init.start_of(r).cell)] for r in range(self.k)]
        self.schedule = Schedule(area.grid, area.costs, area.cycle, area.init, transit=transit)

    def _owner_of(self, cell: Cell) -> int:
        return int(self.owner[self.area.ids[cell]])

    def _tick(self, cycle: int, now: float) -> None:
        s = self.schedule
        if s is None:
            self._count("tick_before_start")
            return
        began = time.perf_counter()
        s.advance(now)
        k = self.keys
        for r in range(self.k):
            if not s.working(r):
                continue
            here = s.cell_at(r, self.prev if self.prev is not None else now)
            if here is None or self._owner_of(here) != self.node:
                continue
            arrivals = s.arrivals(r, self.prev, now) if self.prev is not None else []
            self.t.publish(
                k.action(r),
                self.make(
                    Itinerary,
                    cycle=cycle,
                    phase="act",
                    robot=r,
                    times=[a[0] for a in arrivals],
                    vertices=[self.area.ids[a[1]] for a in arrivals],
                ),
            )
            self._count("itineraries")
        detected = self._detect(s, now)
        for d in detected:
            self._offer(d)
            key = (self.node, d.order)
            self.floods[key] = _Flood(None, set(self.neighbours))
            for nb in self.neighbours:
                self._send_flood(nb, cycle, self.node, d)
            if not self.neighbours:
                self._finish(key)
        self.prev = now
        self.report = self.make(
            PatrolMetrics,
            cycle=cycle,
            phase="metrics",
            next_time=self._next_time(s, now),
            end_time=self._end_time(s),
            detected=detected,
            counts=dict(self.counts),
            busy_ms=1000.0 * (time.perf_counter() - began),
        )
        self.report_by = time.monotonic() + ECHO_TIMEOUT_S
        if not any(f.parent is None for f in self.floods.values()):
            self._send_report()

    def _detect(self, s: Schedule, now: float) -> list[Disturbance]:
        out: list[Disturbance] = []
        for i in self.mine:
            e = self.area.events[i]
            if i not in self.detected_events and s.t0 + e.time <= now + EPS:
                self.detected_events.add(i)
                out.append(
                    Disturbance(
                        what="event",
                        order=i,
                        time=e.time,
                        cell=[e.at[0], e.at[1]],
                        handle=e.handle,
                        deadline=e.deadline,
                    )
                )
        for r in range(self.k):
            if r in self.lost or r in self.alive or r not in self.ever_alive:
                continue
            if not s.working(r):
                continue
            here = s.cell_at(r, now)
            if here is None or self._owner_of(here) != self.node:
                continue
            order = self.area.loss_order[r]
            out.append(Disturbance(what="loss", order=order, time=now - s.t0, robot=r))
        return out

    def _next_time(self, s: Schedule, now: float) -> float:
        nxt = now + self.area.tick
        for i in self.mine:
            if i not in self.detected_events:
                nxt = min(nxt, max(now, s.t0 + self.area.events[i].time))
        due = s.due()
        if due is not None and due > now + EPS:
            nxt = min(nxt, due)
        return nxt

    def _end_time(self, s: Schedule) -> float:
        """When the run ends as far as this node knows: ``laps`` cycles after the last
        disturbance settled, and at least that long after each event it has yet to see."""
        end = s.end_time(self.area.laps)
        tail = self.area.laps * self.area.cycle.length
        for i in self.mine:
            if i not in self.detected_events:
                end = max(end, s.t0 + self.area.events[i].time + tail)
        return end

    def _offer(self, d: Disturbance) -> None:
        if self.schedule is None:
            return
        what = to_disturbance(d)
        if isinstance(what, RobotLoss):
            self.lost.add(what.robot)
        self.schedule.offer(what, d.order)
        self._count("disturbances")

    def _send_report(self) -> None:
        if self.report is None:
            return
        report = self.report
        if self.counts != report.counts:
            report = report.model_copy(update={"counts": dict(self.counts)})
        self.t.publish(self.keys.metrics(self.name), report)
        self.report = None

    # -- the echo algorithm ------------------------------------------------------------------

    def _on_flood(self, nb: int, msg: Flood) -> None:
        key = (msg.origin, msg.disturbance.order)
        if key in self.floods or key in self.done:
            self._heard(key, nb)  # a neighbour that has it already: as good as its echo
            return
        try:
            self._offer(msg.disturbance)
        except ValueError:
            self._count("dropped_schema")
            return
        waiting = set(self.neighbours) - {nb}
        self.floods[key] = _Flood(nb, waiting)
        for other in sorted(waiting):
            self._send_flood(other, msg.cycle, msg.origin, msg.disturbance)
        if not waiting:
            self._finish(key)

    def _send_flood(self, dst: int, cycle: int, origin: int, d: Disturbance) -> None:
        self.t.publish(
            self.keys.inbox(dst, self.node, "flood"),
            self.make(Flood, cycle=cycle, phase="flood", origin=origin, disturbance=d),
        )

    def _heard(self, key: tuple[int, int], nb: int) -> None:
        f = self.floods.get(key)
        if f is None:
            return
        f.waiting.discard(nb)
        if not f.waiting:
            self._finish(key)

    def _finish(self, key: tuple[int, int]) -> None:
        f = self.floods.pop(key)
        self.done.add(key)
        if f.parent is not None:
            self.t.publish(
                self.keys.inbox(f.parent, self.node, "echo"),
                self.make(Echo, cycle=0, phase="echo", origin=key[0], order=key[1]),
            )
        elif self.report is not None and not any(g.parent is None for g in self.floods.values()):
            self._send_report()


def main(cfg: dict[str, Any]) -> None:
    """The node process of an area patrol: navigation to the start points, then the patrol."""
    from netguide.launch.deploy.forkserver import shared
    from netguide.nodes import shell

    area = shared(AREA_KEY)
    if not isinstance(area, AreaWorld):
        raise RuntimeError("an area-patrol node needs the shared patrol data")
    with shell.opened(cfg) as (node_shell, transport):
        node_shell.serve()
        patrol = PatrolNode(node_shell.node, node_shell.world, area, transport, str(cfg["run"]))
        patrol.open()
        patrol.serve()
