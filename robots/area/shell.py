"""A robot's process in ``mission: area-patrol`` under ``netguide run``
(docs/area-patrol.md, "In the runtime").

First the navigation robot (:mod:`netguide.robots.shell`): guided by the nodes to its start
point. On ``ctl/stop`` it switches to the patrol on the same session: each cycle the node
owning the cell it stands on sends its moves (``Itinerary``: arrivals ``(time, vertex)``); the
robot executes them one by one, refusing (and counting) a move that is not to a neighbouring
cell or goes back in time, and an itinerary from any other node; then it publishes where it
went (``PatrolState``: the monitor's ground truth and the orchestrator's acknowledgement).

An itinerary is carried out once: a copy, or one for a cycle already done (a node back from a
pause sending what it owed), is dropped and counted. A cell's moves may come from its owner
or, when that node is out, from the node that adopts the cell in the re-partition without it
(docs/area-patrol.md, "Node faults").
"""

from __future__ import annotations

import logging
import queue
from typing import Any

from netguide.nodes.area_shell import AREA_KEY, IDLE_TIMEOUT_S, AreaWorld
from netguide.nodes.failover import Partitions
from netguide.nodes.world import World
from netguide.runtime.keys import Keys, proc_name
from netguide.runtime.transport import Delivery, Transport
from netguide.runtime.wire.area import Itinerary, PatrolReady, PatrolState, PatrolTick
from netguide.runtime.wire.messages import MessageFactory, Stop

log = logging.getLogger(__name__)


class PatrolRobot:
    """The patrol half of a robot process (see the module docstring)."""

    def __init__(
        self, robot: int, world: World, transport: Transport, *, run: str, vertex: int
    ) -> None:
        self.robot = robot
        self.name = proc_name("robot", robot)
        self.succ = world.problem.roadmap.succ
        self.owner = world.network.owner
        self.parts = Partitions(world.problem.roadmap, world.network, precompute=False)
        #: the last cycle whose itinerary was carried out; the nodes the ticks named out
        self.done_cycle = -1
        self.down: frozenset[int] = frozenset()
        self.t = transport
        self.keys = Keys(run)
        self.make = MessageFactory(run, self.name)
        self.vertex = vertex
        self.clock = 0.0
        self.refused = 0
        self.dropped: dict[str, int] = {}
        self.q: queue.Queue[Delivery] = queue.Queue()

    def open(self) -> None:
        k, t = self.keys, self.t
        t.subscribe(k.action_expr(self.robot), self.q)
        t.subscribe(k.ctl("patrol"), self.q)
        t.subscribe(k.ctl("end"), self.q)
        t.declare_publisher(k.state(self.robot))
        t.declare_publisher(k.metrics(self.name))
        t.publish(k.metrics(self.name), self.make(PatrolReady, cycle=0, phase="ready"))

    def execute(self, msg: Itinerary) -> list[tuple[float, int]]:
        """Apply the itinerary's arrivals while they are legal; the ones done."""
        done: list[tuple[float, int]] = []
        for when, v in msg.arrivals():
            if when < self.clock or not (v == self.vertex or v in self.succ[self.vertex]):
                self.refused += 1
                break
            self.vertex, self.clock = v, when
            done.append((when, v))
        return done

    def senders(self) -> set[str]:
        """Who may send the moves of the cell the robot stands on: its owner, the node that
        adopts it when the owner alone is out, and its owner with the nodes the ticks named
        out."""
        v = self.vertex
        base = int(self.owner[v])
        ids = {base, int(self.parts.of(self.down).owner[v])}
        if self.parts.base.m > 1:
            ids.add(int(self.parts.of({base}).owner[v]))
        return {proc_name("node", n) for n in ids}

    def serve(self) -> None:
        while True:
            try:
                d = self.q.get(timeout=IDLE_TIMEOUT_S)
            except queue.Empty:
                log.warning("%s: no patrol traffic for %.0f s, leaving", self.name, IDLE_TIMEOUT_S)
                return
            msg = d.msg
            if isinstance(msg, Stop):
                return
            if isinstance(msg, PatrolTick):
                self.down = frozenset(msg.down)
                continue
            if not isinstance(msg, Itinerary):
                continue
            if msg.robot != self.robot:
                self.dropped["foreign"] = self.dropped.get("foreign", 0) + 1
                continue
            if msg.src not in self.senders():
                self.dropped["spoofed"] = self.dropped.get("spoofed", 0) + 1
                continue
            if msg.cycle <= self.done_cycle:
                self.dropped["repeated"] = self.dropped.get("repeated", 0) + 1
                continue
            self.done_cycle = msg.cycle
            done = self.execute(msg)
            self.t.publish(
                self.keys.state(self.robot),
                self.make(
                    PatrolState,
                    cycle=msg.cycle,
                    phase="patrol",
                    robot=self.robot,
                    vertex=self.vertex,
                    times=[a[0] for a in done],
                    vertices=[a[1] for a in done],
                    refused=self.refused,
                ),
            )


def main(cfg: dict[str, Any]) -> None:
    """The robot process of an area patrol: navigation to its start point, then the patrol."""
    from netguide.robots import shell
    from netguide.runtime.shared import shared

    if not isinstance(shared(AREA_KEY), AreaWorld):
        raise RuntimeError("an area-patrol robot needs the shared patrol data")
    with shell.opened(cfg) as (nav, transport):
        nav.serve()
        vertex = nav.state.vertex
        if vertex is None:
            raise RuntimeError(f"robot {nav.robot} is not on the roadmap after the transit")
        patrol = PatrolRobot(nav.robot, nav.world, transport, run=str(cfg["run"]), vertex=vertex)
        patrol.open()
        patrol.serve()
