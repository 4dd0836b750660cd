"""Confirmed acceleration (docs/navigate.md "Confirmed acceleration"): a follower moves into a
vertex only behind a confirmed move; a lost confirmation, release or follow action leaves it
where it is, and confirmations free the fail-safe memory."""

from __future__ import annotations

from collections import Counter
from typing import Any

import pytest
from helpers_nav import check, config, grid

from netguide.launch.config.model import Config
from netguide.launch.navigation.simulate import (
    NavResult,
    build_network,
    monitor_collisions,
    simulate_navigation,
)
from netguide.launch.scenarios import build_problem
from netguide.nodes.failsafe import Occupancy
from netguide.nodes.planner import NodePlanner
from netguide.nodes.problem import Problem
from netguide.nodes.protocol import Action, Confirm, Status
from netguide.robots.state import RobotState

#: a small deployment whose robots stay on their goals: every acceleration is behind a move
STAY: dict[str, Any] = {
    "seed": 3,
    "roadmap": {"generator": "grid", "width": 8, "height": 8},
    "sensors": {"count": 6},
    "robots": {"count": 12, "scenario": "random", "on_arrival": "stay"},
    "limits": {"max_cycles": 80, "stall_cycles": 30},
}


def sim(cfg: Config, *, failsafe: bool = True) -> tuple[NavResult, int, int]:
    """The run's result, its collisions and its accelerations."""
    problem = build_problem(cfg, None)
    res = simulate_navigation(
        cfg, problem, build_network(cfg, problem), count_bytes=False, failsafe=failsafe
    )
    accel = sum(r.accelerations for r in res.records)
    return res, monitor_collisions(problem, res.frames)[0], accel


def test_followers_accelerate_behind_confirmed_moves_as_without_the_rule() -> None:
    res, collisions, accel = sim(config(**STAY))
    old, _, old_accel = sim(config(**STAY), failsafe=False)
    assert collisions == 0 and not res.stuck
    assert accel > 0
    # without loss the decisions are those of the seed's rule (granted in phase accel)
    assert (res.frames, accel) == (old.frames, old_accel)


def test_without_confirmations_nobody_follows() -> None:
    drop = [{"kind": "drop", "links": "robot/*->*", "phases": ["confirm"], "probability": 1.0}]
    res, collisions, accel = sim(config(**STAY, faults=drop))
    assert collisions == 0
    assert accel == 0


@pytest.mark.parametrize("phase", ["confirm", "release", "follow"])
def test_lost_confirmations_releases_and_follow_actions_meet_nobody(phase: str) -> None:
    drop = [{"kind": "drop", "links": "*", "phases": [phase], "probability": 0.5}]
    for seed in (1, 2, 3):
        res, collisions, _ = sim(config(**{**STAY, "seed": seed}, faults=drop))
        assert collisions == 0, (phase, seed)
        assert res.faults is not None and res.faults["faults"]["drop"] > 0


def test_a_confirmation_frees_the_vertex_the_robot_left() -> None:
    w = Occupancy(frozenset({1, 2}))
    w.assume(7, 1)
    w.begin()
    w.seen(7, 1)
    w.project({7: {1}}, gone=())  # sent to 3, a neighbour's: it may still be on 1
    w.begin()
    assert w.blocked() == {1}  # nothing heard of it since: 1 stays blocked
    w.project({}, gone=())
    w.settle(7, 3)  # its confirmation (a cycle late is as good): it is on 3
    w.begin()
    assert w.blocked() == set()


def test_an_exit_from_a_vertex_entered_from_a_neighbour_frees_it() -> None:
    w = Occupancy(frozenset({1, 2}), exits=True)
    w.begin()
    w.grant(5, 2, goal=2)  # a neighbour's robot let onto its goal, 2
    w.project({}, gone=())
    w.begin()
    assert w.blocked() == {2}  # its report from 2 was lost: it may be there
    w.project({}, gone=())  # on its goal at the start of the cycle: gone by the next
    w.begin()
    assert w.blocked() == set()


def test_a_follower_admitted_may_stand_on_either_vertex() -> None:
    w = Occupancy(frozenset({1, 2}))
    w.begin()
    w.seen(4, 1)
    w.project({4: {1}}, gone=())
    w.admit(4, 2)  # released into 2; the follow action may be lost
    w.begin()
    assert w.blocked() == {1, 2}


def test_a_robot_confirms_what_it_will_do() -> None:
    succ = [[1], [0, 2], [1]]
    rb = RobotState(robot=3, start=0, goal=2, on_arrival="exit")
    rb.place()
    assert rb.confirmation(Action(3, 1, "move"), succ) == Confirm(3, 0, 1)
    assert rb.confirmation(Action(3, 2, "move"), succ) is None  # refused: not an edge
    assert rb.confirmation(Action(3, None, "stay"), succ) is None
    assert rb.confirmation(Action(3, None, "wait"), succ) is None
    assert rb.confirmation(Action(3, 1, "accel"), succ) is None  # nobody follows it
    # a follow of a round before the last: the robot behind may follow it
    assert rb.confirmation(Action(3, 1, "accel", confirm=True), succ) == Confirm(3, 0, 1)
    assert rb.vertex == 0  # confirming does not move it
    rb.vertex = 2
    assert rb.confirmation(Action(3, None, "stay"), succ) == Confirm(3, 2, None)  # exit
    q = RobotState(robot=4, start=1, goal=2)
    assert q.status is Status.QUEUED
    assert q.confirmation(Action(4, 1, "enter"), succ) == Confirm(4, None, 1)


@pytest.mark.parametrize("rounds", [1, 2, 3, 4])
def test_a_line_closes_up_behind_one_move_by_one_robot_a_follow_round(rounds: int) -> None:
    """A row of six vertices, two nodes (vertices 0-2 and 3-5), four robots in a line each one
    vertex from its goal: the head's move is granted, and in each follow round the robot behind
    the last one to leave follows it, across the node boundary too; a line longer than the
    rounds goes on in the next cycle."""
    rm = grid(6, 1)
    problem = Problem(
        roadmap=rm, starts=(0, 1, 2, 3), goals=(2, 3, 4, 5), queue=False, on_arrival="stay"
    )
    cfg = config(
        sensors={"count": 2},
        robots={"count": 4},
        planner={"follow_rounds": rounds},
        limits={"max_cycles": 20, "stall_cycles": 20},
    )
    res = simulate_navigation(cfg, problem, build_network(cfg, problem), count_bytes=False)
    check(problem, res)
    moved = {rid for rid, v in res.frames[1].items() if v != problem.starts[rid]}
    assert moved == set(range(3 - min(rounds, 3), 4))  # the head and one robot a round
    assert res.frames[-1] == dict(enumerate(problem.goals))
    assert len(res.frames) - 1 == (2 if rounds >= 3 else 3)


#: (phase, the planner's method that sends it, the one that takes it, who the taker waits for)
WAITS = (
    ("check", "on_selections", "on_verdicts", "verdict_senders"),
    ("accel", "on_verdicts", "on_grants", "grant_senders"),
    ("release", "on_confirms", "on_release", "release_senders"),
)


def test_a_node_waits_only_for_the_neighbours_that_send_to_it(
    monkeypatch: pytest.MonkeyPatch,
) -> None:
    """A node waits for verdicts, acceleration grants and releases only from the neighbours
    that have some for it (``verdict_senders``, ``grant_senders``, ``release_senders``), and
    each of those sends it that phase's message (``follower_nodes`` for grants and releases,
    the verdicts on its claims): without loss no node waits for a message that is never sent,
    and the messages left out are the ones nobody waits for."""
    sent: dict[tuple[str, int], set[int]] = {}  # (phase, node) -> the neighbours sent to
    unsent: list[tuple[str, int, set[int]]] = []  # waited for, never sent
    waited: Counter[str] = Counter()
    left_out: Counter[str] = Counter()

    def sender(phase: str, fn: Any) -> Any:
        def wrapped(self: NodePlanner, *args: Any) -> Any:
            out = fn(self, *args)
            sent[phase, self.node] = set(out)
            left_out[phase] += len(self.neighbours) - len(out)
            return out

        return wrapped

    def taker(phase: str, fn: Any, senders: str) -> Any:
        def wrapped(self: NodePlanner, *args: Any) -> Any:
            expect = getattr(self, senders)()
            waited[phase] += len(expect)
            missing = {a for a in expect if self.node not in sent[phase, a]}
            if missing:
                unsent.append((phase, self.node, missing))
            return fn(self, *args)

        return wrapped

    for phase, send, _take, _senders in WAITS:  # the sending side first: on_verdicts is both
        monkeypatch.setattr(NodePlanner, send, sender(phase, getattr(NodePlanner, send)))
    for phase, _send, take, senders in WAITS:
        monkeypatch.setattr(NodePlanner, take, taker(phase, getattr(NodePlanner, take), senders))
    cfg = config(
        seed=5,
        roadmap={"generator": "grid", "width": 10, "height": 10},
        sensors={"count": 9},
        robots={"count": 40, "scenario": "random", "on_arrival": "stay"},
        limits={"max_cycles": 60, "stall_cycles": 30},
    )
    _res, collisions, accel = sim(cfg)
    assert collisions == 0 and accel > 0
    assert unsent == []
    for phase in ("check", "accel", "release"):
        assert waited[phase] > 0, phase  # robots did wait on a neighbour's message
        assert left_out[phase] > 0, phase  # and messages nobody waits for were not sent


def test_a_selection_round_before_the_last_goes_only_next_door(
    monkeypatch: pytest.MonkeyPatch,
) -> None:
    """A node sends a selection round before the last only to the neighbours next to one of
    its robots, and waits only for those (``select_senders``): no node waits for a round
    never sent, some rounds are left out, and the plan is the one every node sending every
    round to every neighbour makes (the rounds carry pushes and ranks only next door)."""
    cfg = config(
        seed=4,
        roadmap={"generator": "grid", "width": 10, "height": 10},
        sensors={"count": 9},
        robots={"count": 45, "scenario": "random", "on_arrival": "stay"},
        limits={"max_cycles": 60, "stall_cycles": 30},
    )
    plain, _, _ = sim(cfg)
    sent: dict[tuple[int, int], set[int]] = {}  # (node, round) -> the neighbours sent to
    unsent: list[tuple[int, int, set[int]]] = []
    counts: Counter[str] = Counter()
    select, on_reselect = NodePlanner.select, NodePlanner.on_reselect

    def sending(self: NodePlanner) -> Any:
        out = select(self)
        sent[self.node, self.s.select_round] = set(out)
        counts["left_out"] += len(self.neighbours) - len(out)
        return out

    def taking(self: NodePlanner, got: Any) -> Any:
        expect = self.select_senders()
        rnd = self.s.select_round
        counts["waited"] += len(expect)
        missing = {a for a in expect if self.node not in sent[a, rnd]}
        if missing:
            unsent.append((self.node, rnd, missing))
        return on_reselect(self, got)

    monkeypatch.setattr(NodePlanner, "select", sending)
    monkeypatch.setattr(NodePlanner, "on_reselect", taking)
    res, collisions, _ = sim(cfg)
    assert collisions == 0
    assert unsent == []
    assert counts["waited"] > 0 and counts["left_out"] > 0
    monkeypatch.undo()

    def to_all(self: NodePlanner) -> Any:  # every round to every neighbour, as the last
        select(self)
        own = tuple(self.s.selections[r.robot] for r in self.s.own)
        return {n: own for n in self.neighbours}

    monkeypatch.setattr(NodePlanner, "select", to_all)
    monkeypatch.setattr(NodePlanner, "select_senders", lambda self: set(self.neighbours))
    full, _, _ = sim(cfg)
    assert res.frames == plain.frames == full.frames
