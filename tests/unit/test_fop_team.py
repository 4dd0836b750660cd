"""The fence team's barrier and re-segmentation, driven over a simulated network.

The very :class:`~netguide.robots.fence.robot.FopRobot` the process shell runs, with the
orchestrator's :class:`~netguide.launch.missions.fence.monitor.Pacer` and monitor, over a deterministic
discrete-event network (seeded delays, loss, deaths at any event, frozen robots): message loss
never changes the trajectory, and a robot dying at any point of any step leaves a team that
finishes on ``r − 1`` segments without two robots ever overlapping (the independent
validator), with the intervals of the exact model of the survivors.
"""

from __future__ import annotations

import heapq
import itertools
import math
import random
from dataclasses import dataclass, field
from typing import Any

import numpy as np
import pytest

from netguide.launch.config.model import load_config
from netguide.launch.missions.fence.deploy import build_team
from netguide.launch.missions.fence.monitor import Assembled, Pacer, TeamRecord, epochs_of
from netguide.launch.missions.fence.score import replay
from netguide.launch.missions.fence.simulate import fence_config, run_trajectory
from netguide.patrol.fence.fop import Decision, decide
from netguide.patrol.fence.simulate import cycle_intervals
from netguide.patrol.fence.validate import continuity_problems, overlap_problems
from netguide.robots.fence.robot import FopRobot, Stage
from netguide.robots.fence.team import FenceTeam
from netguide.runtime.wire.fence import FopGate, FopLog, FopTrack
from netguide.runtime.wire.messages import MessageFactory, decode, encode

BASE: dict[str, Any] = {
    "mission": "fence-patrol",
    "seed": 4,
    "fence_patrol": {
        "length": 5.4,
        "robots": 3,
        "overlap": 2,
        "velocity": 0.1,
        "turn": 6.0,
        "delay": "linear:0.5",
        "points": [0.45, 2.25, 2.85, 4.95],
        "cycles": 3,
    },
}


def config(**section: Any) -> Any:
    data = {**BASE, "fence_patrol": {**BASE["fence_patrol"], **section}}
    return load_config(None, [], None, defaults=data)


@dataclass(order=True)
class _Event:
    time: float
    order: int
    what: str = field(compare=False)
    dst: int = field(compare=False)
    data: Any = field(compare=False)


class Net:
    """Robots, a pacer and a monitor on a simulated network (wall seconds)."""

    def __init__(self, team: FenceTeam, seed: int = 0, loss: float = 0.0) -> None:
        self.team = team
        self.rng = random.Random(seed)
        self.loss = loss
        self.now = 0.0
        self.heap: list[_Event] = []
        self.order = itertools.count()
        self.robots = {
            i: FopRobot(i, team, MessageFactory("t", f"robot/{i}"), 0.0) for i in team.team
        }
        self.dead: set[int] = set()
        self.tokens: set[int] = set(team.team)
        self.frozen: dict[int, float] = {}
        self.pacer = Pacer(patience=2 * team.timeout_s)
        self.record = TeamRecord()
        self.finished: dict[int, Decision] = {}
        self.events = 0
        self.peer_messages = 0
        for i in team.team:
            self._route(i)

    # -- plumbing ----------------------------------------------------------------------------
    def _push(self, delay: float, what: str, dst: int, data: Any) -> None:
        heapq.heappush(self.heap, _Event(self.now + delay, next(self.order), what, dst, data))

    def _delay(self) -> float:
        return self.rng.uniform(1e-4, 3e-3)

    def _route(self, i: int) -> None:
        rb = self.robots[i]
        for dst, msg in rb.take():
            msg = decode(encode(msg))  # through the codec, as on the wire
            if dst == "monitor":
                assert isinstance(msg, FopTrack)
                self.record.take_track(msg)
            elif dst == "orchestrator":
                assert isinstance(msg, FopGate)
                if self.pacer.at_gate(i, Decision.from_wire(msg.decision), self.now):
                    self._push(self._delay(), "tick", i, self.pacer.ticked)
                self._pace()
            else:
                self.peer_messages += 1
                if self.rng.random() >= self.loss:
                    self._push(self._delay(), "peer", dst, (i, msg))
        if rb.log_due:
            rb.log_due = False
            state = "finished" if rb.stage is Stage.FINISHED else "left"
            log = rb.make(
                FopLog,
                cycle=0,
                phase="log",
                robot=i,
                state=state,
                total=len(rb.pieces),
                pieces=list(rb.pieces),
            )
            self.record.take_log(log)
            if state == "finished":
                self.finished[i] = rb.last

    def _alive(self) -> set[int]:
        """The robots the orchestrator sees alive (by their tokens)."""
        return {i for i in self.robots if i not in self.dead and i in self.tokens}

    def _pace(self) -> None:
        c = self.pacer.due(self._alive(), self.now)
        if c is not None:
            self.pacer.ticked = c
            for i in self._alive():
                self._push(self._delay(), "tick", i, c)

    def kill(self, robot: int) -> None:
        """SIGKILL: the robot stops at once, its token vanishes for the others ~1 ms later."""
        self.dead.add(robot)
        for i in self.robots:
            if i != robot:
                self._push(1e-3, "alive", i, robot)

    def freeze(self, robot: int, seconds: float, lease: float | None = None) -> None:
        """SIGSTOP for ``seconds``; with ``lease``, its token vanishes after that long."""
        self.frozen[robot] = self.now + seconds
        if lease is not None:
            for i in self.robots:
                if i != robot:
                    self._push(lease, "alive", i, robot)
            self._push(lease, "token", robot, None)

    def ended(self) -> bool:
        """Someone acted on the final decision already."""
        return any(rb.last.step == "finish" for rb in self.robots.values())

    def done(self) -> bool:
        if not self.finished:
            return False
        end = next(iter(self.finished.values()))
        return all(m in self.finished for m in end.members if m in self._alive())

    # -- running -----------------------------------------------------------------------------
    def step(self) -> bool:
        timers = [
            (rb.next_wakeup(), i)
            for i, rb in self.robots.items()
            if i not in self.dead and rb.next_wakeup() is not None and not rb.done
        ]
        when = [max(t, self.frozen.get(i, 0.0)) for t, i in timers if t is not None]
        t_timer = min(when, default=math.inf)
        t_msg = self.heap[0].time if self.heap else math.inf
        t_pace = self.pacer.deadline()
        if math.isinf(t_timer) and math.isinf(t_msg):
            return False
        self.events += 1
        if t_pace < min(t_timer, t_msg):
            self.now = max(self.now, t_pace)
            self._pace()
            if self.pacer.deadline() == t_pace:  # nobody alive at the gate: nothing to tick
                self.pacer.first.pop(self.pacer.ticked + 1, None)
            return True
        if t_msg <= t_timer:
            ev = heapq.heappop(self.heap)
            self.now = max(self.now, ev.time)
            if ev.what == "token":  # the orchestrator sees the token vanish
                self.tokens.discard(ev.dst)
                self._pace()
                return True
            if ev.dst in self.dead:
                return True
            thaw = self.frozen.get(ev.dst, 0.0)
            if thaw > self.now:  # frozen: it gets the message when it thaws
                heapq.heappush(self.heap, _Event(thaw, ev.order, ev.what, ev.dst, ev.data))
                return True
            rb = self.robots[ev.dst]
            if ev.what == "peer":
                src, msg = ev.data
                rb.on_peer(src, msg, self.now)
            elif ev.what == "tick":
                rb.on_tick(ev.data, self.now)
            elif ev.what == "alive":
                rb.on_alive(ev.data, False, self.now)
            self._route(ev.dst)
        else:
            self.now = max(self.now, t_timer)
            for t, i in timers:
                if t is not None and max(t, self.frozen.get(i, 0.0)) <= self.now:
                    self.robots[i].on_timer(self.now)
                    self._route(i)
        return True

    def run(self, limit: int = 200_000) -> Assembled:
        while not self.done():
            assert self.events < limit, "the team never finished"
            assert self.step(), "nothing left to happen, and the team did not finish"
        return self.record.assemble(self.team.patrol, self.team.first())


def check(run: Assembled, team: FenceTeam, survivors: tuple[int, ...]) -> None:
    """No overlap, continuous records, one decision per barrier, the survivors' last epoch
    measured and equal to the exact model replayed with the run's noise. (A robot that died
    after its last ready reached the leader is in the final decision too.)"""
    assert overlap_problems(run.trajectory, run.leave) == []
    assert continuity_problems(run.trajectory) == []
    assert run.conflicts == 0
    assert run.finished is not None and set(survivors) <= set(run.finished.members)
    last = epochs_of(run)[-1]
    assert last.layout == run.finished.members and last.measured
    points = np.asarray(BASE["fence_patrol"]["points"])
    again = replay(run, last, team.patrol, team.noise)
    first = last.cycles[0].cycle
    for c in last.measured:
        cyc = next(x for x in last.cycles if x.cycle == c)
        got = intervals(run, points, cyc.start, cyc.end)
        want = cycle_intervals(again, points, c - first)
        for g, w in zip(got, want, strict=True):
            assert len(g) == len(w)
            assert np.allclose(g, w, rtol=0, atol=1e-9)


def intervals(run: Assembled, points: np.ndarray, lo: float, hi: float) -> list[tuple[float, ...]]:
    from netguide.launch.missions.fence.monitor import visit_lists
    from netguide.patrol.fence.simulate import intervals_in

    return intervals_in(visit_lists(run.trajectory, points, run.leave), lo, hi)


def same_trajectory(run: Assembled, cfg: Any) -> None:
    sec, exp = fence_config(cfg, None, deployed=True)
    sim = run_trajectory(exp, sec.overlap)
    key = lambda g: (g.robot, g.depart)  # noqa: E731
    assert sorted(run.trajectory.legs, key=key) == sorted(sim.legs, key=key)
    assert np.array_equal(run.trajectory.releases, sim.releases)
    skey = lambda s: (s.robot, s.until)  # noqa: E731
    assert sorted(run.trajectory.stays, key=skey) == sorted(sim.stays, key=skey)


# ---------------------------------------------------------------------------------------------


def test_decide_is_fop_and_resegments() -> None:
    team = build_team(config(), None)
    d0 = team.first()
    ready = {1: (10.0, 3.6), 2: (11.0, 5.4), 3: (10.5, 5.4)}
    d1 = decide(d0, ready)
    assert (d1.step, d1.release, d1.members, d1.cycle) == ("back", 11.0, (1, 2, 3), 0)
    d2 = decide(d1, {1: (20.0, 0.0), 3: (21.0, 3.6)})
    assert (d2.step, d2.layout, d2.cycle, d2.end_cycle) == ("reposition", (1, 3), 1, 4)
    d3 = decide(d2, {1: (21.0, 0.0), 3: (40.0, 2.7)})
    assert (d3.step, d3.layout, d3.cycle) == ("forward", (1, 3), 1)
    late = decide(decide(d3, {1: (1.0, 0), 3: (1.0, 0)}), {1: (2.0, 0)})
    assert late.step == "reposition" and late.end_cycle == 1 + 2 + 1


@pytest.mark.parametrize("overlap", [1, 2, 3])
@pytest.mark.parametrize("loss", [0.0, 0.3])
def test_lost_messages_never_change_the_trajectory(overlap: int, loss: float) -> None:
    cfg = config(overlap=overlap, noise={"speed": 0.03, "delay": 0.2, "turn": 0.1})
    team = build_team(cfg, None)
    net = Net(team, seed=overlap, loss=loss)
    run = net.run()
    same_trajectory(run, cfg)
    assert overlap_problems(run.trajectory, run.leave) == []
    retries = sum(sum(rb.retries.values()) for rb in net.robots.values())
    if loss > 0:
        assert retries > 0


def _events_of_a_clean_run(team: FenceTeam) -> int:
    net = Net(team, seed=1)
    net.run()
    return net.events


@pytest.mark.parametrize("victim", [1, 2, 3])
@pytest.mark.parametrize("overlap", [1, 2])
def test_a_death_at_any_point_leaves_a_valid_team(victim: int, overlap: int) -> None:
    """Kill ``victim`` after each k-th event of a run (a stride over the whole run)."""
    cfg = config(overlap=overlap)
    team = build_team(cfg, None)
    total = _events_of_a_clean_run(team)
    survivors = tuple(i for i in team.team if i != victim)
    for k in range(0, total, 3):
        net = Net(team, seed=k, loss=0.1)
        while net.events < k and not net.ended():
            net.step()
        if net.ended():
            break
        net.kill(victim)
        run = net.run()
        check(run, team, survivors)


def test_two_deaths_in_a_row() -> None:
    cfg = config(robots=4, overlap=2, points=[0.45, 2.25, 2.85, 4.95])
    team = build_team(cfg, None)
    total = _events_of_a_clean_run(team)
    for k in range(0, total // 2, 7):
        net = Net(team, seed=k, loss=0.1)
        while net.events < k:
            net.step()
        net.kill(2)
        while net.events < k + 40 and not net.done():
            net.step()
        net.kill(4)
        check(net.run(), team, (1, 3))


@pytest.mark.parametrize("victim", [1, 2, 3])
def test_a_frozen_robot_is_dropped_and_leaves(victim: int) -> None:
    """Frozen long past the barrier timeout, its token alive (no lease expiry): the leader
    drops it by timeout; it learns on waking that the team went on, and leaves."""
    cfg = config(overlap=2)
    team = build_team(cfg, None)
    net = Net(team, seed=victim, loss=0.1)
    while net.pacer.ticked < 1:
        net.step()
    net.freeze(victim, seconds=4 * team.timeout_s)
    run = net.run()
    survivors = tuple(i for i in team.team if i != victim)
    check(run, team, survivors)
    assert run.finished is not None and victim not in run.finished.members
    rb = net.robots[victim]
    while rb.stage is not Stage.LEFT:  # it wakes up, hears that it was dropped, leaves
        assert net.events < 400_000 and net.step()
    again = net.record.assemble(team.patrol, team.first())
    assert again.finished == run.finished
    assert overlap_problems(again.trajectory, again.leave) == []


@pytest.mark.parametrize("victim", [1, 3])
def test_a_frozen_robot_whose_lease_expires(victim: int) -> None:
    cfg = config(overlap=2)
    team = build_team(cfg, None)
    net = Net(team, seed=7, loss=0.2)
    while net.pacer.ticked < 2:
        net.step()
    net.freeze(victim, seconds=3.0, lease=2.0)
    check(net.run(), team, tuple(i for i in team.team if i != victim))


def test_malformed_team_messages_are_refused() -> None:
    from pydantic import ValidationError

    from netguide.runtime.wire.fence import DecisionWire, PieceWire, StayWire

    good = {
        "barrier": 0,
        "release": 1.0,
        "members": [1, 2],
        "positions": [0.0, 2.7],
        "layout": [1, 2],
        "step": "back",
        "cycle": 0,
        "end_cycle": 3,
    }
    DecisionWire(**good)
    for bad in ({"members": [2, 1]}, {"positions": [0.0]}, {"layout": [1, 1]}, {"step": "x"}):
        with pytest.raises(ValidationError):
            DecisionWire(**{**good, **bad})
    stay = StayWire(robot=1, position=0.0, since=None, until=1.0)
    with pytest.raises(ValidationError):
        PieceWire(index=0)
    with pytest.raises(ValidationError):
        PieceWire(index=0, stay=stay, decision=DecisionWire(**good))
