"""A sensor node's process in ``mission: area-patrol`` under ``netguide run``
(docs/area-patrol.md, "In the runtime").

The process first runs the navigation node (:mod:`netguide.nodes.shell`) that guides the
robots to their start points; on ``ctl/stop`` it switches to the patrol on the same session.
The patrol's logic is :class:`~netguide.patrol.area.flood.PatrolCore`; this shell subscribes,
screens what arrives (messages from non-neighbours or with a spoofed source are dropped and
counted), feeds the core and publishes what it returns: ``Itinerary`` to robots, ``Flood`` /
``Echo`` to neighbours, ``PatrolMetrics`` to the orchestrator (sent anyway when the echoes do
not come back within ``ECHO_TIMEOUT_S``).
"""

from __future__ import annotations

import logging
import queue
import time
from typing import Any

from netguide.nodes.world import World
from netguide.patrol.area.flood import (
    AreaWorld,
    EchoTo,
    FloodTo,
    Moves,
    Out,
    PatrolCore,
    Report,
    to_disturbance,
)
from netguide.runtime.keys import Keys, KeySchemeError, parse_key, proc_name, token_of
from netguide.runtime.transport import Delivery, LivelinessEvent, Transport
from netguide.runtime.wire.area import (
    Echo,
    Flood,
    Itinerary,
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
ECHO_TIMEOUT_S = 30.0


class PatrolNode:
    """The patrol half of a node process: the transport around its :class:`PatrolCore`."""

    def __init__(
        self, node: int, world: World, area: AreaWorld, transport: Transport, *, run: str
    ) -> None:
        self.node = node
        self.name = proc_name("node", node)
        self.core = PatrolCore(
            node,
            area,
            owner=world.network.owner,
            neighbours=[int(n) for n in world.network.neighbours[node]],
        )
        self.neighbours = self.core.neighbours
        self.t = transport
        self.keys = Keys(run)
        self.make = MessageFactory(run, self.name)
        self.q: queue.Queue[Any] = queue.Queue()
        self.report_by = 0.0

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
            if self.core.holding:
                wait = max(0.0, self.report_by - time.monotonic())
            try:
                item = self.q.get(timeout=wait)
            except queue.Empty:
                if not self.core.holding:
                    log.warning("%s: no patrol traffic for %.0f s, leaving", self.name, wait)
                    return
                self.core.count("echo_timeouts")
                self._send(self.core.flush())
                continue
            if not self.handle(item):
                return

    def handle(self, item: Any) -> bool:
        """Feed one received item to the core and send what it returns; False on ``Stop``."""
        core = self.core
        if isinstance(item, LivelinessEvent):
            r = token_of(item.key, "robot")
            if r is not None:
                core.liveliness(r, item.alive)
            return True
        if not isinstance(item, Delivery):
            return True
        msg = item.msg
        if isinstance(msg, Stop):
            return False
        if isinstance(msg, PatrolStart):
            core.start(msg.ready)
        elif isinstance(msg, PatrolTick):
            self.report_by = time.monotonic() + ECHO_TIMEOUT_S
            self._send(core.tick(msg.cycle, msg.time))
        elif isinstance(msg, Flood | Echo):
            nb = self._neighbour(item)
            if nb is None:
                return True
            if isinstance(msg, Flood):
                self._send(core.flood(nb, msg.cycle, msg.origin, msg.disturbance))
            else:
                self._send(core.echo(nb, msg.origin, msg.order))
        return True

    def _neighbour(self, d: Delivery) -> int | None:
        try:
            k = parse_key(d.key)
        except KeySchemeError:
            self.core.count("dropped_misrouted")
            return None
        if k.peer is None or not k.peer.isdigit() or int(k.peer) not in self.neighbours:
            self.core.count("dropped_non_neighbour")
            return None
        if d.msg.src != proc_name("node", k.peer):
            self.core.count("dropped_spoofed")
            return None
        return int(k.peer)

    def _send(self, outs: list[Out]) -> None:
        k, t, make = self.keys, self.t, self.make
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
                t.publish(k.action(o.robot), msg)
            elif isinstance(o, FloodTo):
                flood = make(
                    Flood, cycle=o.cycle, phase="flood", origin=o.origin, disturbance=o.disturbance
                )
                t.publish(k.inbox(o.dst, self.node, "flood"), flood)
            elif isinstance(o, EchoTo):
                echo = make(Echo, cycle=0, phase="echo", origin=o.origin, order=o.order)
                t.publish(k.inbox(o.dst, self.node, "echo"), echo)
            elif isinstance(o, Report):
                report = make(
                    PatrolMetrics,
                    cycle=o.cycle,
                    phase="metrics",
                    next_time=o.next_time,
                    end_time=o.end_time,
                    detected=list(o.detected),
                    counts=o.counts,
                    busy_ms=o.busy_ms,
                )
                t.publish(k.metrics(self.name), report)


def main(cfg: dict[str, Any]) -> None:
    """The node process of an area patrol: navigation to the start points, then the patrol."""
    from netguide.nodes import shell
    from netguide.runtime.shared import shared

    area = shared(AREA_KEY)
    if not isinstance(area, AreaWorld):
        raise RuntimeError("an area-patrol node needs the shared patrol data")
    with shell.opened(cfg) as (node_shell, transport):
        node_shell.serve()
        patrol = PatrolNode(node_shell.node, node_shell.world, area, transport, run=str(cfg["run"]))
        patrol.open()
        patrol.serve()
