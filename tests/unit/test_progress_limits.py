"""The progress rule's answers to its hard cases (navigate.md "Progress"): two robots whose
goals are neighbours no longer push each other off in turn, a push into a dead end is given
up for the pusher's other ways (PIBT's backtracking), a robot pushed along a corridor no
longer runs ahead of its pusher, and two robots each standing on the other's goal in a
corridor go round instead of pushing each other through it."""

from __future__ import annotations

from pathlib import Path

import pytest
from helpers_nav import check, config, grid, ring, run

from netguide.launch.bench.navigate import Options
from netguide.launch.bench.oneshot import one_config
from netguide.launch.config.model import load_config
from netguide.launch.navigation.simulate import build_network, simulate_navigation
from netguide.nodes.problem import Problem
from netguide.nodes.roadmap import Roadmap

DATA = Path(__file__).resolve().parents[3] / "shared" / "data"


def _solved(rm: Roadmap, starts: tuple[int, ...], goals: tuple[int, ...], *, cycles: int) -> None:
    """Robots parked on arrival, two nodes: every robot home within ``cycles``, no collision."""
    problem = Problem(roadmap=rm, starts=starts, goals=goals, queue=False, on_arrival="stay")
    cfg = config(
        sensors={"count": 2},
        robots={"count": len(starts)},
        limits={"max_cycles": cycles, "stall_cycles": cycles},
    )
    res = simulate_navigation(cfg, problem, build_network(cfg, problem), count_bytes=False)
    check(problem, res)
    assert not res.stuck
    assert res.frames[-1] == dict(enumerate(goals))


def test_two_robots_with_neighbouring_goals_do_not_push_each_other_off_in_turn():
    """8x8 grid, 9 nodes, 16 robots parked on arrival (``bench faults``' ``grid8-9-16``), seed
    3: robots 0 and 1 have the neighbouring goals 3 and 4 on the top row, the vertices below
    them hold parked robots. Robot 1, home, pushed by robot 0 from the east, used to step onto
    robot 0's goal and from there away west; back from the west it pushed robot 0 off again
    (the cycle ran to the cap). Now it pushes the parked robot below it aside instead."""
    cfg = config(
        seed=3,
        roadmap={"generator": "grid", "width": 8, "height": 8, "obstacles": 0.0},
        sensors={"count": 9},
        robots={"count": 16},
        planner={},
        limits={"max_cycles": 150, "stall_cycles": 150},
    )
    problem, _net, res = run(cfg)
    check(problem, res)
    assert problem.goals[0] == 3 and problem.goals[1] == 4
    assert not res.stuck
    assert res.frames[-1] == dict(enumerate(problem.goals))


def test_a_push_into_a_dead_end_is_given_up_for_another_way():
    """Robot 0 must pass through the corridor 1-3-5 held by the parked robots 1 and 3; robot
    1 also has the dead end 2 beside it, held by robot 2. Pushed, robot 1 first pushes robot 2
    (off robot 0's way), which cannot leave; without backtracking it pushed robot 2 for ever.

        0 1 2 #        robots: 0 on 0 (goal 6), 1 on 1, 2 on 2, 3 on 3 (parked)
        # 3 # #
        4 5 6 7
    """
    _solved(grid(3, 4, blocked=[(0, 1), (2, 1)]), (0, 1, 2, 3), (9, 1, 2, 3), cycles=80)


@pytest.mark.skipif(
    not (DATA / "paper-analog").exists(), reason="shared benchmark data not present"
)
def test_a_robot_pushed_along_a_corridor_does_not_run_ahead_of_its_pusher():
    """The paper-analog one-shot instance dense4 10 (75 robots, parked on arrival), as
    ``netguide bench navigate --suite oneshot`` runs it: robots 14 and 30, goals on the top
    row two apart, used to push each other off in turn, each stepping ahead of its pusher
    along the row (73 of 75 home at the 200-cycle cap). A push off the pusher's way now ranks
    before a free vertex on it, and every robot gets home."""
    cfg = load_config(None, defaults=one_config("dense4", 10, DATA, Options()))
    problem, _net, res = run(cfg)
    check(problem, res)
    assert not res.stuck
    assert res.frames[-1] == dict(enumerate(problem.goals))


def test_two_robots_on_each_others_goals_in_a_corridor_go_round():
    """A ring of ten vertices (every vertex a corridor), robot 0 on 2 with its goal on 3,
    robot 1 on 3 with its goal on 2. Without going round they pushed each other through their
    goals in turn to the cap (robot 0 home on 3, pushed back off it by robot 1 coming round,
    and so on); now the robot whose push would send the other through its own goal goes
    round the ring instead, and both get home."""
    _solved(ring(10), (2, 3), (3, 2), cycles=120)
