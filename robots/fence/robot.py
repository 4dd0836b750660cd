"""One fence robot running FOP on the model's clock, as a state machine with no I/O
(docs/fence-patrol.md, "In the runtime"; FOP: seed 001, §3.1 Algorithm 1).

The process shell (:mod:`netguide.robots.fence.shell`) feeds it messages, liveliness changes,
ticks and timer calls, and sends what it puts in :attr:`FopRobot.out`; a test drives the very
same class over a simulated network. Wall time only paces retries and timeouts: a leg's
arrival is its departure plus the travel time of the motion model with this robot's pre-drawn
noise (the table ``netguide simulate`` draws), so a run over a network yields the trajectory of
the exact model however long the messages took.

Per step (stages in brackets):

1. *gate* [GATE]: before a forward step the robot waits for the orchestrator's tick of its
   cycle (the orchestrator applies process faults at cycle starts);
2. *step 3* [CLEAR]: in a back step, a robot at the fence end whose left neighbour (the next
   member to the left it believes alive) is at the end too waits for that neighbour's
   ``fop_clear`` (asking with ``fop_clear_req``); a neighbour that dies is replaced by the
   next one on the left, and with none at the end the robot departs at the release;
3. *departure* [ACK]: a robot with a follower sends it ``fop_clear`` and departs (records its
   stay and leg) only once the follower acknowledged it, so a robot that dies before that has
   no recorded departure, and a follower never departs on the word of a robot whose move is
   not on record. The acknowledgement names whose ``fop_clear`` the follower departed on: this
   robot's, or that of a robot between them (which waited for this one), and this robot
   departs; anyone else's (the follower gave up on this robot), and it leaves the fence;
4. *barrier* [READY]: after the arrival and the turn, ``fop_ready`` to the leader, again every
   ``retry_s`` until a decision comes. The leader decides (:func:`decide`) once every member
   it holds alive is ready, each retry round probing the missing ones with its own
   ``fop_ready`` (a member that already holds the decision answers with it). Whoever holds a
   decision answers a ``fop_ready`` of its barrier with it, and every message carries the
   sender's last decision, so a robot that missed one (a new leader after a death) adopts it
   instead of taking another;
5. a decision that does not list the robot makes it leave the fence [LEFT]; ``finish``
   ends the run [FINISHED].

*Dead teammates.* A teammate is dead for the rest of the run once its liveliness token
vanished, once a teammate says so (every message carries its sender's dead set), or once it
was silent past a bound while waited for, counted in retry rounds so a robot that was itself
frozen does not condemn the others on waking: ``timeout_s`` for the leader waiting for a
member, ``timeout_s / 2`` between step-3 neighbours (so a follower stuck behind a silent
neighbour is ready before the leader gives up on it), ``2 * timeout_s`` for a member waiting
for the leader's decision. A robot that finds itself in a teammate's dead set leaves. A message from a teammate held
dead is never acted on, only answered with this robot's last decision and dead set (so its
sender learns and leaves): a robot acts on a dead leader's decision only if it did so before
giving up on that leader, and then it never turns to the new one, whose probe gets that
decision back from it; so no two live robots act on different decisions for one barrier.
"""

from __future__ import annotations

from collections import Counter
from dataclasses import dataclass, replace
from enum import Enum
from typing import Any, Literal, TypeAlias

from netguide.patrol.fence.model import Robot
from netguide.patrol.fence.simulate import Leg, Stay
from netguide.robots.fence.team import Decision, FenceTeam, decide, leg_wire, stay_wire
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
        self.end = team.patrol.fence.length
        self.dead: set[Robot] = set()
        self.last = team.first()
        self.acted: dict[int, Decision] = {self.last.barrier: self.last}
        self.position = team.layout(team.team).base(me)
        self.since: float | None = None
        self.legs = 0
        self.turns = 0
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
    def _leader(self) -> Robot:
        return min(m for m in self.last.members if self._alive(m))

    def _at_end(self, x: float) -> bool:
        return x >= self.end - self.tol

    def _provider(self) -> Robot | None:
        """The member this robot waits for in step 3, or None (nobody at the end on its left)."""
        d = self.last
        if not self._at_end(self.position):
            return None
        left = [m for m in d.members if m < self.me and self._alive(m)]
        if left and self._at_end(d.position_of(left[-1])):
            return left[-1]
        return None

    def _follower(self) -> Robot | None:
        """The member that waits for this robot in step 3, or None."""
        d = self.last
        if not self._at_end(self.position):
            return None
        right = [m for m in d.members if m > self.me and self._alive(m)]
        if right and self._at_end(d.position_of(right[0])):
            return right[0]
        return None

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
            self._piece(stay=stay_wire(Stay(self.me, self.position, self.since, d.release)))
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
        lay = self.team.layout(d.layout)
        if d.step == "forward":
            self.step = _Step(lay.far(self.me))
            self._depart(d.release, now)
            return
        self.step = _Step(lay.base(self.me))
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
        motion = self.team.noise.leg(self.me, self.legs)
        forward = d.step == "forward" or (d.step == "reposition" and step.target > self.position)
        cycle = d.cycle if d.step != "reposition" else max(d.cycle - 1, 0)
        leg = Leg(self.me, cycle, forward, self.position, step.target, time, time, motion)
        step.leg = replace(leg, arrive=time + leg.elapsed_to(lay.patrol, step.target))
        if d.step == "back" and self._at_end(self.position):
            self.my_clear[d.barrier] = time + leg.elapsed_to(lay.patrol, lay.clear_point)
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
        self._piece(stay=stay_wire(Stay(self.me, self.position, self.since, leg.depart)))
        self._piece(leg=leg_wire(leg))
        self.legs += 1
        self.position, self.since = leg.end, leg.arrive
        turn = self.team.noise.turn(self.me, self.turns)
        self.turns += 1
        self.step = None
        self._ready_at(leg.arrive + turn, now)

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
