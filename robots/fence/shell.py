"""The fence robot's process shell (docs/fence-patrol.md, "In the runtime").

One process per robot. It opens its own Zenoh session (wrapped in the fault injector when the
config has link faults), subscribes to what teammates send it (``ng/<run>/r/<me>/from/*/*``),
to the orchestrator's ``ctl/tick`` and ``ctl/stop`` and to the team's liveliness tokens,
declares its own token, and then only moves messages between the network and its
:class:`~netguide.robots.fence.robot.FopRobot`: every wait is a ``queue.get`` bounded by the
robot's next retry. A message on a peer key whose envelope names another sender or phase than
the key is dropped (``spoofed``), one from a robot outside the team too (``foreign``).

It ends on ``ctl/stop`` (sending its full record first), or at once after leaving the fence (a
decision went on without it): exit status 0 either way.
"""

from __future__ import annotations

import logging
import queue
import time
from typing import Any

from netguide.robots.fence.robot import FopRobot, Stage, Target
from netguide.robots.fence.team import TEAM_KEY, FenceTeam
from netguide.runtime.faults import child_transport
from netguide.runtime.keys import Keys, KeySchemeError, parse_key, proc_name, token_of
from netguide.runtime.shared import shared
from netguide.runtime.transport import Delivery, LivelinessEvent, Transport
from netguide.runtime.wire.fence import (
    LOG_SLICE,
    PEER_PHASES,
    FopLog,
    PeerMessage,
    TeamStats,
)
from netguide.runtime.wire.messages import Envelope, MessageFactory, Stop, Tick

log = logging.getLogger(__name__)

#: the longest the shell sleeps without looking at the robot's timers
IDLE_S = 1.0


class FopShell:
    def __init__(self, me: int, team: FenceTeam, transport: Transport, run: str) -> None:
        self.me = me
        self.team = team
        self.t = transport
        self.keys = Keys(run)
        self.name = proc_name("robot", me)
        self.make = MessageFactory(run, self.name)
        self.q: queue.Queue[Delivery | LivelinessEvent] = queue.Queue()
        self.dropped: dict[str, int] = {}
        self.robot = FopRobot(me, team, self.make, time.monotonic())

    def _drop(self, cause: str) -> None:
        self.dropped[cause] = self.dropped.get(cause, 0) + 1

    def open(self) -> None:
        k, t = self.keys, self.t
        q: Any = self.q
        t.subscribe(k.peer_expr(self.me), q)
        t.subscribe(k.ctl("tick"), q)
        t.subscribe(k.ctl("stop"), q)
        t.subscribe_liveliness(k.alive_expr("robot"), q, history=True)
        for other in self.team.team:
            if other != self.me:
                for phase in PEER_PHASES.values():
                    t.declare_publisher(k.peer(other, self.me, phase))
        t.declare_publisher(k.state(self.me))
        t.declare_publisher(k.metrics(self.name))
        t.declare_token(k.alive("robot", self.me))

    # -- sending -----------------------------------------------------------------------------
    def _key(self, dst: Target, msg: Envelope) -> str:
        if dst == "monitor":
            return self.keys.state(self.me)
        if dst == "orchestrator":
            return self.keys.metrics(self.name)
        return self.keys.peer(dst, self.me, msg.phase)

    def flush(self) -> None:
        for dst, msg in self.robot.take():
            self.t.publish(self._key(dst, msg), msg)
        if self.robot.log_due:
            self.robot.log_due = False
            self.send_log()

    def send_log(self, state: str | None = None) -> None:
        rb = self.robot
        if state is None:
            state = "finished" if rb.stage is Stage.FINISHED else "left"
        snap = self.t.stats.snapshot()
        dropped = dict(snap["dropped"])
        for cause, n in self.dropped.items():
            dropped[cause] = dropped.get(cause, 0) + n
        applied = getattr(self.t, "applied", {})
        stats = TeamStats(
            sent=snap["sent"],
            retries=dict(rb.retries),
            dropped=dropped,
            faults=dict(applied),
            latencies_ms=rb.latencies_ms,
            conflicts=rb.conflicts,
        )
        total = len(rb.pieces)
        for first in range(0, max(total, 1), LOG_SLICE):
            msg = self.make(
                FopLog,
                cycle=rb.last.cycle,
                phase="log",
                robot=self.me,
                state=state,
                total=total,
                pieces=rb.pieces[first : first + LOG_SLICE],
                stats=stats,
            )
            self.t.publish(self.keys.metrics(self.name), msg)

    # -- receiving ---------------------------------------------------------------------------
    def _peer(self, d: Delivery, now: float) -> None:
        try:
            k = parse_key(d.key)
        except KeySchemeError:
            self._drop("misrouted")
            return
        if k.kind != "peer" or k.peer is None or not k.peer.isdigit():
            self._drop("misrouted")
            return
        src = int(k.peer)
        msg = d.msg
        if msg.src != proc_name("robot", src) or msg.phase != k.name:
            self._drop("spoofed")
            return
        if src not in self.team.team or src == self.me:
            self._drop("foreign")
            return
        if PEER_PHASES.get(msg.kind) != msg.phase:
            self._drop("kind")
            return
        peer: PeerMessage = msg  # type: ignore[assignment]
        self.robot.on_peer(src, peer, now)

    def _alive(self, ev: LivelinessEvent, now: float) -> None:
        robot = token_of(ev.key, "robot")
        if robot is not None:
            self.robot.on_alive(robot, ev.alive, now)

    def serve(self) -> None:
        """Run until ``ctl/stop`` or until the robot left the fence."""
        rb = self.robot
        self.flush()
        while True:
            now = time.monotonic()
            wake = rb.next_wakeup()
            wait = IDLE_S if wake is None else min(IDLE_S, max(0.0, wake - now))
            try:
                item = self.q.get(timeout=wait)
            except queue.Empty:
                item = None
            now = time.monotonic()
            if isinstance(item, LivelinessEvent):
                self._alive(item, now)
            elif isinstance(item, Delivery):
                msg = item.msg
                if isinstance(msg, Stop):
                    if rb.stage is not Stage.FINISHED:
                        self.send_log("stopped")
                    return
                if isinstance(msg, Tick):
                    rb.on_tick(msg.cycle, now)
                else:
                    self._peer(item, now)
            rb.on_timer(now)
            self.flush()
            if rb.stage is Stage.LEFT:
                log.info("%s left the fence after barrier %d", self.name, rb.last.barrier)
                return


def load_team() -> FenceTeam:
    """The team the deployment shared with the fork server before forking this robot."""
    team = shared(TEAM_KEY)
    if not isinstance(team, FenceTeam):
        raise ValueError(f"no fence team shared under {TEAM_KEY!r} (fork this robot after share)")
    return team


def main(cfg: dict[str, Any]) -> None:
    """The robot process: ``cfg`` = ``{"spec", "run", "id", "faults", "seed"}``; the team is
    the one shared by the fork server."""
    team = load_team()
    me = int(cfg["id"])
    run = str(cfg["run"])
    transport = child_transport(cfg, proc_name("robot", me))
    try:
        shell = FopShell(me, team, transport, run)
        shell.open()
        shell.serve()
    finally:
        transport.close()
