"""One fence robot running FOP on the model's clock, as a state machine with no I/O
(docs/fence-patrol.md, "In the runtime"; FOP: seed 001, §3.1 Algorithm 1).

The robot's own steps are :class:`netguide.patrol.fence.fop.Walker`'s, the one FOP that
``netguide simulate`` runs too; this class adds what a robot on a network needs around them:
the gate, step 3's ``fop_clear`` hand-over, the team's barrier and the treatment of dead
teammates. The process shell (:mod:`netguide.robots.fence.shell`) feeds it messages,
liveliness changes, ticks and timer calls, and sends what it puts in :attr:`FopRobot.out`.
Wall time only paces retries and timeouts. The stages and the rules for dead teammates are
described in docs/fence-patrol.md, "The robot's stages".
"""

from __future__ import annotations

from collections import Counter
from dataclasses import dataclass
from enum import Enum
from typing import Any, Literal, TypeAlias

from netguide.patrol.fence.fop import Decision, Walker, clear_time, decide
from netguide.patrol.fence.model import Robot
from netguide.patrol.fence.trajectory import Leg
from netguide.robots.fence.team import FenceTeam, leg_wire, stay_wire
from netguide.runtime.wire.fence import (
    PEER_PHASES,
    TRACK_WINDOW,
    FopClear,
    FopClearAck,
    FopClearRequest,
    FopGate,
    FopGo,
    FopReady,
    FopTrack,
    PeerMessage,
    PieceWire,
)
from netguide.runtime.wire.messages import Envelope, MessageFactory

Target: TypeAlias = Robot | Literal["monitor", "orchestrator"]
#: how often a robot at its end sends its record again (it may be lost)
LOG_EVERY_S = 1.0


class Stage(Enum):
    GATE = "gate"
    CLEAR = "clear"
    ACK = "ack"
    READY = "ready"
    FINISHED = "finished"
    LEFT = "left"


@dataclass
class _Step:
    """The step in progress: where to, and the leg once its departure is known."""

    target: float
    provider: Robot | None = None
    follower: Robot | None = None
    leg: Leg | None = None


class FopRobot:
    """Robot ``me`` of ``team`` (see the module docstring). ``now`` is wall time (any
    monotonic clock, seconds)."""

    def __init__(self, me: Robot, team: FenceTeam, make: MessageFactory, now: float) -> None:
        if me not in team.team:
            raise ValueError(f"robot {me} is not in the team {team.team}")
        self.me = me
        self.team = team
        self.make = make
        self.tol = team.tolerance
        self.dead: set[Robot] = set()
        self.last = team.first()
        self.acted: dict[int, Decision] = {self.last.barrier: self.last}
        self.walker = Walker(me, team.layout(team.team).base(me))
        self.tick = -1
        self.stage = Stage.GATE
        self.step: _Step | None = None
        self.out: list[tuple[Target, Envelope]] = []
        self.pieces: list[PieceWire] = []
        #: ready ``(time, position)`` per barrier and robot (this robot's own included)
        self.ready: dict[int, dict[Robot, tuple[float, float]]] = {}
        #: ``fop_clear`` times received, by (step, sender); this robot's own, by step
        self.clears: dict[tuple[int, Robot], float] = {}
        self.my_clear: dict[int, float] = {}
        #: per back step, the neighbour whose ``fop_clear`` this robot departed on (or None)
        self.used_provider: dict[int, Robot | None] = {}
        #: retry rounds spent in the current wait
        self.rounds = 0
        self.ready_at_wall: dict[int, float] = {}
        self.next_retry: float | None = None
        self.retries: Counter[str] = Counter()
        self.latencies_ms: list[float] = []
        self.conflicts = 0
        #: messages from teammates held dead (answered with a death notice only)
        self.ignored = 0
        self.log_due = False
        self._gate(now)

    # -- inputs ------------------------------------------------------------------------------
    def on_tick(self, cycle: int, now: float) -> None:
        self.tick = max(self.tick, cycle)
        if self.stage is Stage.GATE and self.tick >= self.last.cycle:
            self._begin_step(now)

    def on_alive(self, robot: Robot, alive: bool, now: float) -> None:
        """A teammate's token appeared or vanished (one that vanished stays dead)."""
        if not alive and robot != self.me:
            self._mark_dead(robot, now)

    def _alive(self, robot: Robot) -> bool:
        return robot not in self.dead

    def _mark_dead(self, robot: Robot, now: float) -> None:
        if robot == self.me:
            self._leave()
            return
        if robot in self.dead or robot not in self.team.team:
            return
        was_leader = robot == self._leader_before(robot)
        self.dead.add(robot)
        step = self.step
        if self.stage is Stage.READY:
            if was_leader:  # a new wait: for the new leader, or as the new leader
                self.rounds = 0
            if self._leader() == self.me:
                self._try_decide(now)
            elif was_leader:
                self._send_ready(now)
        elif self.stage is Stage.CLEAR and step is not None and robot == step.provider:
            step.provider = self._provider()
            self.rounds = 0
            self._seek_clear(now)
        elif self.stage is Stage.ACK and step is not None and robot == step.follower:
            step.follower = self._follower()
            self.rounds = 0
            if step.follower is None:
                self._commit(now)
            else:
                self._send_clear(now)

    def _leader_before(self, dead: Robot) -> Robot:
        """Who the leader was before ``dead`` died."""
        return min(m for m in self.last.members if m == dead or self._alive(m))

    def on_peer(self, src: Robot, msg: PeerMessage, now: float) -> None:
        """A message from teammate ``src`` (the shell checked that the key names it)."""
        if self.stage is Stage.LEFT:
            return
        if src in self.dead:  # never act on a dead teammate's word; tell it instead
            self.ignored += 1
            self._send(src, FopGo, self.last.cycle, decision=self.last.to_wire())
            return
        for robot in msg.dead:
            self._mark_dead(robot, now)
            if self.stage is Stage.LEFT:
                return
        last = getattr(msg, "last", None)
        if last is not None:
            self._consider(Decision.from_wire(last), now)
        if isinstance(msg, FopGo):
            self._consider(Decision.from_wire(msg.decision), now)
        if self.stage is Stage.LEFT:
            return
        if isinstance(msg, FopReady):
            held = self.acted.get(msg.barrier)
            if held is not None:
                self._send(src, FopGo, held.cycle, decision=held.to_wire())
                return
            self.ready.setdefault(msg.barrier, {})[src] = (msg.time, msg.position)
            self._try_decide(now)
        elif isinstance(msg, FopClearRequest):
            t = self.my_clear.get(msg.step)
            if t is not None:
                self._send(src, FopClear, self.last.cycle, step=msg.step, time=t)
        elif isinstance(msg, FopClear):
            self._on_clear(src, msg, now)
        elif isinstance(msg, FopClearAck):
            step = self.step
            if (
                self.stage is Stage.ACK
                and step is not None
                and msg.step == self.last.barrier
                and src == step.follower
            ):
                if msg.via is not None and self.me <= msg.via < src:
                    self._commit(now)
                else:
                    self._leave()

    def on_timer(self, now: float) -> None:
        """Re-send what is waited for, every ``retry_s``; give up on a silent teammate."""
        if self.next_retry is None or now < self.next_retry:
            return
        self.next_retry = now + self.team.retry_s
        self.rounds += 1
        waited = self.rounds * self.team.retry_s
        patience = self.team.timeout_s
        step = self.step
        stage = self.stage
        if stage is Stage.GATE:
            self._gate_message()
            self.retries["gate"] += 1
        elif stage is Stage.CLEAR and step is not None and step.provider is not None:
            if waited >= patience / 2:
                self._mark_dead(step.provider, now)
            else:
                self._send_request(step.provider)
                self.retries["clearreq"] += 1
        elif stage is Stage.ACK and step is not None and step.follower is not None:
            if waited >= patience / 2:
                self._mark_dead(step.follower, now)
            else:
                self._send_clear(now, again=True)
                self.retries["clear"] += 1
        elif stage is Stage.READY:
            self._retry_barrier(now, waited)
        elif stage in (Stage.FINISHED, Stage.LEFT) and waited >= LOG_EVERY_S:
            self.rounds = 0
            self.log_due = True
            self.retries["log"] += 1

    def next_wakeup(self) -> float | None:
        return self.next_retry

    @property
    def done(self) -> bool:
        return self.stage in (Stage.FINISHED, Stage.LEFT)

    def take(self) -> list[tuple[Target, Envelope]]:
        out, self.out = self.out, []
        return out

    # -- sending -----------------------------------------------------------------------------
    def _send(self, dst: Target, cls: type[Envelope], cycle: int, **fields: Any) -> None:
        if isinstance(dst, int):
            if cls is not FopGo:
                fields.setdefault("last", self.last.to_wire())
            fields["dead"] = sorted(self.dead)
        phase = PEER_PHASES.get(cls.KIND, "ctl")
        self.out.append((dst, self.make(cls, cycle=cycle, phase=phase, **fields)))

    def _piece(self, **what: Any) -> None:
        self.pieces.append(PieceWire(index=len(self.pieces), **what))
        window = self.pieces[-TRACK_WINDOW:]
        msg = self.make(
            FopTrack, cycle=self.last.cycle, phase="track", robot=self.me, pieces=window
        )
        self.out.append(("monitor", msg))

    def _gate_message(self) -> None:
        msg = self.make(
            FopGate,
            cycle=self.last.cycle,
            phase="gate",
            robot=self.me,
            decision=self.last.to_wire(),
        )
        self.out.append(("orchestrator", msg))

    def _arm(self, now: float) -> None:
        """A new wait begins."""
        self.next_retry = now + self.team.retry_s
        self.rounds = 0

    # -- the team's view ---------------------------------------------------------------------
    @property
    def position(self) -> float:
        return self.walker.position

    def _leader(self) -> Robot:
        return min(m for m in self.last.members if self._alive(m))

    def _provider(self) -> Robot | None:
        """The member this robot waits for in step 3, or None (nobody at the end on its left)."""
        return self.walker.provider(self.team.patrol, self.last, self._alive)

    def _follower(self) -> Robot | None:
        """The member that waits for this robot in step 3, or None."""
        return self.walker.follower(self.team.patrol, self.last, self._alive)

    # -- decisions ---------------------------------------------------------------------------
    def _consider(self, d: Decision, now: float) -> None:
        held = self.acted.get(d.barrier)
        if held is not None:
            if held != d:
                self.conflicts += 1
            return
        if d.barrier <= self.last.barrier:
            return
        if self.me not in d.members:
            self._leave()
        elif d.barrier == self.last.barrier + 1 and self.stage is Stage.READY:
            self._act(d, now)
        else:  # lists this robot for a barrier it has not reached: not a decision of this run
            self.conflicts += 1

    def _act(self, d: Decision, now: float) -> None:
        self.acted[d.barrier] = d
        self.last = d
        self.ready.pop(d.barrier, None)
        self._piece(decision=d.to_wire())
        sent = self.ready_at_wall.pop(d.barrier, None)
        if sent is not None:
            self.latencies_ms.append(max(0.0, 1000.0 * (now - sent)))
        if self.me not in d.members:
            self._leave()
        elif d.step == "finish":
            self._piece(stay=stay_wire(self.walker.stay_until(d.release)))
            self.stage = Stage.FINISHED
            self.step = None
            self.log_due = True
            self._arm(now)
        elif d.step == "forward" and self.tick < d.cycle:
            self._gate(now)
        else:
            self._begin_step(now)

    def _leave(self) -> None:
        self.stage = Stage.LEFT
        self.step = None
        self.log_due = True

    def _gate(self, now: float) -> None:
        self.stage = Stage.GATE
        self.step = None
        self._gate_message()
        self._arm(now)

    # -- a step ------------------------------------------------------------------------------
    def _begin_step(self, now: float) -> None:
        d = self.last
        self.step = _Step(self.walker.target(self.team.layout(d.layout), d))
        if d.step == "forward":
            self._depart(d.release, now)
            return
        if d.step == "back":
            self.step.provider = self._provider()
            self._seek_clear(now)
        elif abs(self.step.target - self.position) <= self.tol:  # reposition: already there
            self.step = None
            self._ready_at(d.release, now)
        else:
            self._depart(d.release, now)

    def _seek_clear(self, now: float) -> None:
        step = self.step
        if step is None:
            return
        s = self.last.barrier
        if step.provider is None:
            self.used_provider[s] = None
            self._depart(self.last.release, now)
            return
        known = self.clears.get((s, step.provider))
        if known is not None:
            self._use_clear(step.provider, known, now)
            return
        self.stage = Stage.CLEAR
        self._send_request(step.provider)
        self._arm(now)

    def _send_request(self, provider: Robot) -> None:
        self._send(provider, FopClearRequest, self.last.cycle, step=self.last.barrier)

    def _on_clear(self, src: Robot, msg: FopClear, now: float) -> None:
        s = msg.step
        self.clears[(s, src)] = msg.time
        if s in self.used_provider:  # departed already: say on whose
            self._send(src, FopClearAck, self.last.cycle, step=s, via=self.used_provider[s])
            return
        step = self.step
        if (
            self.stage is Stage.CLEAR
            and step is not None
            and self.last.barrier == s
            and src == step.provider
        ):
            self._use_clear(src, msg.time, now)

    def _use_clear(self, provider: Robot, time: float, now: float) -> None:
        s = self.last.barrier
        self.used_provider[s] = provider
        self._send(provider, FopClearAck, self.last.cycle, step=s, via=provider)
        self._depart(time, now)

    def _depart(self, time: float, now: float) -> None:
        step = self.step
        if step is None:
            return
        d = self.last
        lay = self.team.layout(d.layout)
        motion = self.team.noise.leg(self.me, self.walker.legs)
        step.leg = leg = self.walker.leg(lay, d, step.target, depart=time, motion=motion)
        if d.step == "back" and self.walker.at_end(self.team.patrol, self.position):
            self.my_clear[d.barrier] = clear_time(lay, leg)
            step.follower = self._follower()
            if step.follower is not None:
                self.stage = Stage.ACK
                self._send_clear(now)
                return
        self._commit(now)

    def _send_clear(self, now: float, again: bool = False) -> None:
        step = self.step
        if step is None or step.follower is None:
            return
        s = self.last.barrier
        self._send(step.follower, FopClear, self.last.cycle, step=s, time=self.my_clear[s])
        if not again:
            self._arm(now)

    def _commit(self, now: float) -> None:
        """Depart for real: record the stay that ends and the leg, arrive, turn, get ready."""
        step = self.step
        if step is None or step.leg is None:
            return
        leg = step.leg
        stay, ready = self.walker.move(leg, self.team.noise.turn(self.me, self.walker.turns))
        self._piece(stay=stay_wire(stay))
        self._piece(leg=leg_wire(leg))
        self.step = None
        self._ready_at(ready, now)

    # -- the barrier -------------------------------------------------------------------------
    def _ready_at(self, time: float, now: float) -> None:
        b = self.last.barrier + 1
        self.ready.setdefault(b, {})[self.me] = (time, self.position)
        self.stage = Stage.READY
        self.ready_at_wall[b] = now
        self._arm(now)
        self._send_ready(now)
        if self.stage is Stage.READY:
            self._try_decide(now)

    def _ready_message(self, dst: Robot) -> None:
        b = self.last.barrier + 1
        time, position = self.ready[b][self.me]
        self._send(dst, FopReady, self.last.cycle, barrier=b, time=time, position=position)

    def _send_ready(self, now: float) -> None:
        leader = self._leader()
        if leader != self.me:
            self._ready_message(leader)

    def _missing(self) -> set[Robot]:
        got = self.ready.get(self.last.barrier + 1, {})
        return {m for m in self.last.members if self._alive(m) and m not in got}

    def _try_decide(self, now: float) -> None:
        if self.stage is not Stage.READY or self._leader() != self.me or self._missing():
            return
        got = self.ready.get(self.last.barrier + 1, {})
        chosen = {m: got[m] for m in self.last.members if m in got and self._alive(m)}
        d = decide(self.last, chosen)
        for m in self.last.members:
            if m != self.me and self._alive(m):
                self._send(m, FopGo, d.cycle, decision=d.to_wire())
        self._act(d, now)

    def _retry_barrier(self, now: float, waited: float) -> None:
        leader = self._leader()
        if leader != self.me:
            if waited >= 2 * self.team.timeout_s:
                self._mark_dead(leader, now)
            else:
                self._send_ready(now)
                self.retries["ready"] += 1
            return
        missing = self._missing()
        if missing and waited >= self.team.timeout_s:
            for m in sorted(missing):
                self._mark_dead(m, now)
            return
        for m in sorted(missing):  # probe: a member holding the decision answers with it
            self._ready_message(m)
            self.retries["ready"] += 1
