"""A sensor node's process in ``mission: area-patrol`` under ``netguide run``
(docs/area-patrol.md, "In the runtime").

The process first runs the navigation node (:mod:`netguide.nodes.shell`) that guides the
robots to their start points; on ``ctl/stop`` it switches to the patrol on the same session.
The patrol's logic is :class:`~netguide.patrol.area.flood.PatrolCore`; this shell subscribes,
screens what arrives (messages from non-neighbours or with a spoofed source are dropped and
counted), feeds the core and publishes what it returns: ``Itinerary`` to robots, ``Flood`` /
``Echo`` / ``FloodAck`` to neighbours, ``PatrolMetrics`` to the orchestrator (sent anyway when
the echoes do not come back within ``ECHO_TIMEOUT_S``); a node restarted in the patrol skips
the transit and catches up from ``PatrolHistory``. It sends the core's overdue floods and
echoes again when their retry falls due (docs/area-patrol.md, "A flood that survives loss") and
tells the core when a neighbour's liveliness token goes. Messages to neighbours go through
``links``: the transport the patrol's link faults are applied on.
"""

from __future__ import annotations

import logging
import queue
import time
from collections.abc import Callable
from typing import Any

from netguide.nodes.failover import Partitions
from netguide.nodes.world import World
from netguide.patrol.area.flood import (
    AckTo,
    AreaWorld,
    EchoTo,
    FloodTo,
    Moves,
    Out,
    PatrolCore,
    Report,
    to_disturbance,
)
from netguide.runtime.faults import FaultyTransport, parse_faults
from netguide.runtime.keys import Keys, KeySchemeError, parse_key, proc_name, token_of
from netguide.runtime.transport import Delivery, LivelinessEvent, Transport
from netguide.runtime.wire.area import (
    Echo,
    Flood,
    FloodAck,
    Itinerary,
    PatrolHistory,
    PatrolMetrics,
    PatrolReady,
    PatrolStart,
    PatrolTick,
)
from netguide.runtime.wire.messages import MessageFactory, Stop

__all__ = ["AREA_KEY", "IDLE_TIMEOUT_S", "AreaWorld", "PatrolNode", "main", "to_disturbance"]

log = logging.getLogger(__name__)

#: the key the patrol data is shared under in the fork server
AREA_KEY = "area-world"
#: a patrol process with nothing to do for this long leaves (its orchestrator is gone)
IDLE_TIMEOUT_S = 300.0
#: how long a detecting node waits for its echoes before reporting anyway
ECHO_TIMEOUT_S = 10.0
#: the neighbour-link phases of the patrol
LINK_PHASES = ("flood", "echo", "ack")


class PatrolNode:
    """The patrol half of a node process: the transport around its :class:`PatrolCore`.

    ``links`` carries what it sends its neighbours (default: ``transport``); ``hold_s`` bounds
    how long a report waits for its echoes; ``wall`` is the clock of retries and waits."""

    def __init__(
        self,
        node: int,
        world: World,
        area: AreaWorld,
        transport: Transport,
        *,
        run: str,
        links: Transport | None = None,
        hold_s: float = ECHO_TIMEOUT_S,
        wall: Callable[[], float] = time.monotonic,
    ) -> None:
        self.node = node
        self.name = proc_name("node", node)
        parts: list[Partitions] = []

        def owners(down: frozenset[int]) -> tuple[Any, list[int]]:
            """The re-partition for the nodes ``down`` (computed when first needed)."""
            if not parts:
                parts.append(Partitions(world.problem.roadmap, world.network, precompute=False))
            net = parts[0].of(down)
            return net.owner, [int(n) for n in net.neighbours[node]]

        self.core = PatrolCore(
            node,
            area,
            owner=world.network.owner,
            neighbours=[int(n) for n in world.network.neighbours[node]],
            wall=wall,
            owners=owners,
        )
        self.wall = wall
        self.t = transport
        self.links = links if links is not None else transport
        self.hold_s = hold_s
        self.keys = Keys(run)
        self.make = MessageFactory(run, self.name)
        self.q: queue.Queue[Any] = queue.Queue()
        self.report_by = 0.0

    # -- wiring ------------------------------------------------------------------------------

    def open(self) -> None:
        k, t = self.keys, self.t
        t.subscribe(k.ctl("patrol"), self.q)
        t.subscribe(k.ctl("end"), self.q)
        for phase in LINK_PHASES:
            t.subscribe(k.inbox_expr(self.node, phase=phase), self.q)
        t.subscribe_liveliness(k.alive_expr("robot"), self.q)
        t.subscribe_liveliness(k.alive_expr("node"), self.q)
        for nb in self.core.neighbours:
            for phase in LINK_PHASES:
                t.declare_publisher(k.inbox(nb, self.node, phase))
        t.declare_publisher(k.metrics(self.name))
        t.publish(k.metrics(self.name), self.make(PatrolReady, cycle=0, phase="ready"))

    def serve(self) -> None:
        idle_since = self.wall()
        while True:
            now = self.wall()
            wait = idle_since + IDLE_TIMEOUT_S - now
            if self.core.holding:
                wait = min(wait, self.report_by - now)
            retry = self.core.next_resend()
            if retry is not None:
                wait = min(wait, retry - now)
            try:
                item = self.q.get(timeout=max(0.0, wait))
            except queue.Empty:
                item = None
            if item is not None:
                idle_since = self.wall()
                if not self.handle(item):
                    return
            self.pending()
            if item is None and self.wall() >= idle_since + IDLE_TIMEOUT_S:
                log.warning("%s: no patrol traffic for %.0f s, leaving", self.name, IDLE_TIMEOUT_S)
                return

    def pending(self) -> None:
        """Send what fell due: overdue floods and echoes, a report whose echoes are late."""
        self._send(self.core.resend())
        if self.core.holding and self.wall() >= self.report_by:
            self.core.count("echo_timeouts")
            self._send(self.core.flush())

    def handle(self, item: Any) -> bool:
        """Feed one received item to the core and send what it returns; False on ``Stop``."""
        core = self.core
        if isinstance(item, LivelinessEvent):
            r = token_of(item.key, "robot")
            if r is not None:
                core.liveliness(r, item.alive)
            n = token_of(item.key, "node")
            if n is not None:
                self._send(core.peer(n, item.alive))
            return True
        if not isinstance(item, Delivery):
            return True
        msg = item.msg
        if isinstance(msg, Stop):
            return False
        if isinstance(msg, PatrolStart):
            core.start(msg.ready)
        elif isinstance(msg, PatrolHistory):
            if msg.node == self.node:
                core.catch_up(msg.ready, msg.disturbances, cycle=msg.cycle, prev=msg.prev)
        elif isinstance(msg, PatrolTick):
            if msg.cycle != core.ticked:
                self.report_by = self.wall() + self.hold_s
            self._send(core.tick(msg.cycle, msg.time, frozenset(msg.down), msg.gone))
        elif isinstance(msg, Flood | Echo | FloodAck):
            nb = self._neighbour(item)
            if nb is None:
                return True
            if isinstance(msg, Flood):
                self._send(
                    core.flood(nb, msg.cycle, msg.origin, msg.disturbance, detected=msg.detected)
                )
            elif isinstance(msg, Echo):
                self._send(core.echo(nb, msg.origin, msg.order))
            else:
                self._send(core.ack(nb, msg.what, msg.origin, msg.order))
        return True

    def _fault_counts(self) -> dict[str, int]:
        """The link faults applied so far to what this node sent its neighbours."""
        if not isinstance(self.links, FaultyTransport):
            return {}
        return {f"fault_{kind}": n for kind, n in sorted(self.links.applied.items())}

    def _neighbour(self, d: Delivery) -> int | None:
        try:
            k = parse_key(d.key)
        except KeySchemeError:
            self.core.count("dropped_misrouted")
            return None
        if k.peer is None or not k.peer.isdigit() or int(k.peer) not in self.core.neighbours:
            self.core.count("dropped_non_neighbour")
            return None
        if d.msg.src != proc_name("node", k.peer):
            self.core.count("dropped_spoofed")
            return None
        return int(k.peer)

    def _send(self, outs: list[Out]) -> None:
        k, t, make = self.keys, self.t, self.make
        links = self.links
        for o in outs:
            if isinstance(o, Moves):
                msg = make(
                    Itinerary,
                    cycle=o.cycle,
                    phase="act",
                    robot=o.robot,
                    times=[a[0] for a in o.arrivals],
                    vertices=[a[1] for a in o.arrivals],
                )
                t.publish(k.action(o.robot, self.node), msg)
            elif isinstance(o, FloodTo):
                flood = make(
                    Flood,
                    cycle=o.cycle,
                    phase="flood",
                    origin=o.origin,
                    disturbance=o.disturbance,
                    detected=o.detected,
                )
                links.publish(k.inbox(o.dst, self.node, "flood"), flood)
            elif isinstance(o, EchoTo):
                echo = make(Echo, cycle=o.cycle, phase="echo", origin=o.origin, order=o.order)
                links.publish(k.inbox(o.dst, self.node, "echo"), echo)
            elif isinstance(o, AckTo):
                ack = make(
                    FloodAck,
                    cycle=o.cycle,
                    phase="ack",
                    what=o.what,
                    origin=o.origin,
                    order=o.order,
                )
                links.publish(k.inbox(o.dst, self.node, "ack"), ack)
            elif isinstance(o, Report):
                report = make(
                    PatrolMetrics,
                    cycle=o.cycle,
                    phase="metrics",
                    next_time=o.next_time,
                    end_time=o.end_time,
                    detected=list(o.detected),
                    counts={**o.counts, **self._fault_counts()},
                    learned=[list(x) for x in o.learned],
                    busy_ms=o.busy_ms,
                )
                t.publish(k.metrics(self.name), report)


def main(cfg: dict[str, Any]) -> None:
    """The node process of an area patrol: navigation to the start points, then the patrol;
    ``cfg["patrol_faults"]``: the link faults applied to what it sends its neighbours then."""
    from netguide.nodes import shell
    from netguide.runtime.shared import shared

    area = shared(AREA_KEY)
    if not isinstance(area, AreaWorld):
        raise RuntimeError("an area-patrol node needs the shared patrol data")
    faults = parse_faults(cfg.get("patrol_faults") or [])
    with shell.opened(cfg) as (node_shell, transport):
        if not cfg.get("patrol_only"):  # a node restarted in the patrol has no transit
            node_shell.serve()
        links = FaultyTransport(transport, faults, int(cfg.get("seed", 0))) if faults else None
        try:
            patrol = PatrolNode(
                node_shell.node, node_shell.world, area, transport, run=str(cfg["run"]), links=links
            )
            patrol.open()
            patrol.serve()
        finally:
            if links is not None:
                links.close()
