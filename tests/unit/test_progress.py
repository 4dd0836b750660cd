"""The progress rule (navigate.md "Progress"): the lag a robot reports never falls until it is
home, and the rule gets robots home where max-plus alone leaves them circling."""

from __future__ import annotations

import random

import pytest
from helpers_nav import check, config, grid, ring, run

from netguide.launch.navigation.simulate import build_network
from netguide.nodes.offers import CycleState, Known
from netguide.nodes.params import PlannerParams
from netguide.nodes.planner import NodePlanner
from netguide.nodes.problem import Problem
from netguide.nodes.progress import closest_free, in_mode, lag, rank
from netguide.nodes.protocol import Action, Report, Status
from netguide.robots.state import RobotState


@pytest.mark.parametrize("seed", range(5))
def test_lag_never_falls_until_the_robot_is_home(seed):
    rm = grid(5, 5)
    rng = random.Random(seed)
    rb = RobotState(robot=0, start=0, goal=24, on_arrival="stay")
    rb.place()
    last = 0
    for _ in range(60):
        nxt = rng.choice([None, *rm.succ[rb.vertex]])
        rb.apply(Action(0, nxt, "move" if nxt is not None else "stay"), rm.succ)
        now = lag(rm, rb.report())
        if rb.vertex == rb.goal:
            assert rb.away == 0 and rb.origin == rb.goal
        else:
            assert now >= last
        last = now if rb.vertex != rb.goal else 0


def test_a_robot_keeps_the_vertex_it_goes_round_until_it_is_home():
    """An action's ``avoid`` stays with the robot, which reports it, until it reaches its goal
    (navigate.md "Going round a goal in a corridor"); one naming no vertex of the roadmap is
    ignored."""
    rm = grid(5, 1)  # 0 - 1 - 2 - 3 - 4
    rb = RobotState(robot=0, start=0, goal=3, on_arrival="stay")
    rb.place()
    rb.apply(Action(0, 1, "move", avoid=99), rm.succ)
    assert rb.report().avoid is None
    rb.apply(Action(0, 2, "move", avoid=4), rm.succ)
    assert rb.report().avoid == 4
    rb.apply(Action(0, None, "stay"), rm.succ)  # an action without one keeps it
    assert rb.report().avoid == 4
    rb.apply(Action(0, 3, "move"), rm.succ)  # home
    assert rb.vertex == 3 and rb.report().avoid is None


def test_a_lagging_robot_ranks_above_every_robot_not_lagging():
    rm = grid(5, 5)
    rb = RobotState(robot=3, start=0, goal=24, on_arrival="stay")
    rb.place()
    for _ in range(7):  # waits on its start: the lag grows by one a cycle
        rb.apply(None, rm.succ)
    r = rb.report()
    assert lag(rm, r) == 7 and in_mode(rm, r, 6) and not in_mode(rm, r, 8)
    far = RobotState(robot=1, start=24, goal=0, status=Status.ACTIVE, vertex=24)
    assert rank(rm, r, True) > rank(rm, far.report(), False)


@pytest.mark.parametrize("seed", [4])
def test_the_rule_gets_home_robots_max_plus_alone_leaves_short(seed):
    """An 8x8 one-shot instance (24 robots parked on arrival) that max-plus alone does not
    solve within 120 cycles; with the rule every robot is home, with no collision."""
    out = {}
    for rule in ({"progress_after": None}, {}):  # off, then the default
        cfg = config(
            seed=seed,
            robots={"count": 24},
            planner={"max_iterations": 40, **rule},
            limits={"max_cycles": 120, "stall_cycles": 30},
        )
        problem, _net, res = run(cfg)
        check(problem, res)
        out[bool(rule)] = res.stuck
    assert out == {True: True, False: False}


def test_stepping_aside_takes_the_free_successor_closest_to_the_goal():
    """A robot on 4 (the 3x3 grid's centre) bound for 8 whose closer successors 5 and 7 are
    taken: the closest free one, farther or not."""
    rm = grid(3, 3)
    dg = rm.dist_to(8)
    assert closest_free(rm, 4, dg, {5, 7}, closer=True) is None
    assert closest_free(rm, 4, dg, {5, 7}, closer=False) == 1  # 1 and 3 are as far: lower id
    assert closest_free(rm, 4, dg, {1, 5, 7}, closer=False) == 3


def _ring_planner(on_arrival: str) -> tuple[NodePlanner, Report]:
    """One node over a ring of ten; robot 0 on 2 (goal 4) long in progress mode, robot 1 home
    on 3: the push into 3 would send robot 1 along the ring onto robot 0's goal."""
    rm = ring(10)
    problem = Problem(roadmap=rm, starts=(2, 3), goals=(4, 3), queue=False, on_arrival="stay")
    cfg = config(sensors={"count": 1}, robots={"count": 2})
    node = NodePlanner(0, rm, build_network(cfg, problem), PlannerParams(on_arrival=on_arrival))
    mover = Report(0, 2, 1, 4, 2, away=20, origin=2)
    home = Report(1, 3, None, 3, 3)
    node.s = CycleState(
        cycle=30,
        own=[mover, home],
        known={0: Known(mover, 0), 1: Known(home, 0)},
        occupied={2: 0, 3: 1},
    )
    return node, mover


def test_a_robot_goes_round_a_robot_home_in_a_corridor_before_its_goal():
    node, mover = _ring_planner("stay")
    target, follow, _rank = node._progress(mover, None, None)
    assert node.s.avoiding == {0: 3}
    assert (target, follow) == (1, None)  # the other way round the ring


def test_nobody_goes_round_a_robot_that_leaves_at_its_goal():
    """With ``on_arrival: exit`` a robot home leaves the roadmap in the next cycle: the push
    stands."""
    node, mover = _ring_planner("exit")
    target, follow, _rank = node._progress(mover, None, None)
    assert node.s.avoiding == {}
    assert (target, follow) == (None, 3)


def test_a_robot_going_round_does_not_push_into_the_vertex_it_goes_round():
    """The way round held by a robot ranking above it, it waits: it neither pushes into the
    vertex it goes round nor names it to follow into."""
    node, mover = _ring_planner("stay")
    high = Report(2, 1, None, 9, 1, away=40, origin=1)
    node.s.known[2] = Known(high, 0)
    node.s.occupied[1] = 2
    target, follow, _rank = node._progress(mover, None, 3)
    assert node.s.avoiding == {0: 3}
    assert (target, follow) == (None, None)
