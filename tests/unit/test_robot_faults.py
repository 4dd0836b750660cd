"""Robot faults (docs/navigate.md "Robot faults"): a dead robot is an obstacle the planners
route round, and a robot that skips a move or carries it out a cycle late is planned around."""

from __future__ import annotations

import pytest
from helpers_nav import run

from netguide.launch.config.model import load_config
from netguide.launch.errors import InputError
from netguide.launch.navigation.engine import InProcessNetwork
from netguide.launch.navigation.monitor import Monitor
from netguide.launch.navigation.outputs import goals_held_by_dead
from netguide.launch.navigation.simulate import (
    NavResult,
    build_network,
    monitor_collisions,
    simulate_navigation,
)
from netguide.launch.scenarios import build_problem
from netguide.launch.validate import validate_plan
from netguide.nodes.failsafe import Occupancy
from netguide.nodes.network import SensorNetwork, lattice_layout
from netguide.nodes.planner import NodePlanner, PlannerParams
from netguide.nodes.protocol import Action, Report
from netguide.nodes.roadmap import Roadmap
from netguide.robots.actuation import actuation_fault
from netguide.robots.state import RobotState
from netguide.runtime.faults import parse_faults
from netguide.runtime.wire.messages import State


def _ladder() -> Roadmap:
    """0 - 1 - 2 - 3 - 4 below, 5 - 6 - 7 - 8 - 9 above, rungs i - i+5."""
    xy = [(float(i), 0.0) for i in range(5)] + [(float(i), 1.0) for i in range(5)]
    edges = [(i, i + 1) for i in (0, 1, 2, 3, 5, 6, 7, 8)] + [(i, i + 5) for i in range(5)]
    return Roadmap.from_edges(xy, edges, directed=False)


# -- the fault kind -------------------------------------------------------------------------


@pytest.mark.parametrize(
    ("item", "says"),
    [
        ({"kind": "actuation", "mode": "slow"}, "faults[0.actuation.mode]"),
        ({"kind": "actuation", "mode": "skip", "probability": 1.5}, "probability"),
        ({"kind": "actuation", "mode": "late", "cycles": [5, 2]}, "cycles [5, 2]"),
        ({"kind": "actuation", "mode": "late", "robots": [-1]}, "robots"),
    ],
)
def test_a_bad_actuation_fault_is_one_line_naming_it(item: dict, says: str) -> None:
    with pytest.raises(ValueError) as err:
        parse_faults([item])
    assert says in str(err.value) and "\n" not in str(err.value)


def test_an_actuation_fault_on_a_robot_the_deployment_lacks_is_refused() -> None:
    cfg = _small(faults=[{"kind": "actuation", "mode": "skip", "robots": [99]}])
    problem = build_problem(cfg, None)
    with pytest.raises(InputError, match=r"faults\[0\]\.robots: robot 99"):
        simulate_navigation(cfg, problem, build_network(cfg, problem), count_bytes=False)


def test_simulate_kills_a_robot_and_a_node_in_one_schedule() -> None:
    cfg = _small(
        faults=[
            {"kind": "kill", "target": "node/1", "cycle": 2},
            {"kind": "kill", "target": "robot/0", "cycle": 2},
        ]
    )
    problem, _net, res = run(cfg)
    assert res.lost_robots == [0]
    assert res.faults is not None and res.faults["faults"]["kill"] == 2
    assert [f["node"] for f in res.faults["failures"]] == [1]


def test_actuation_draws_replay_and_keep_to_their_robots_and_window() -> None:
    faults = parse_faults(
        [
            {
                "kind": "actuation",
                "mode": "late",
                "robots": [1, 2],
                "probability": 0.5,
                "cycles": [3, 40],
            }
        ]
    )
    draws = [actuation_fault(faults, 7, r, c) for r in range(4) for c in range(50)]
    assert draws == [actuation_fault(faults, 7, r, c) for r in range(4) for c in range(50)]
    hit = {(r, c) for r in range(4) for c in range(50) if actuation_fault(faults, 7, r, c)}
    assert hit and all(r in (1, 2) and 3 <= c <= 40 for r, c in hit)
    assert 0.3 < len(hit) / (2 * 38) < 0.7
    assert draws != [actuation_fault(faults, 8, r, c) for r in range(4) for c in range(50)]


# -- the robot ------------------------------------------------------------------------------


def test_a_skipped_move_is_not_made_and_a_late_one_is_made_next_cycle_whatever_comes() -> None:
    succ = _ladder().succ
    rb = RobotState(robot=0, start=0, goal=4)
    rb.place()
    rb.apply(Action(0, 1, "move"), succ, "skip")
    assert (rb.vertex, rb.pending, rb.faulted) == (0, None, 1)
    rb.apply(Action(0, 1, "move"), succ, "late")
    assert (rb.vertex, rb.pending) == (0, 1)
    assert rb.report().pending == 1  # it says so in its next report
    rb.apply(Action(0, 5, "move"), succ, "skip")  # the late move, not this action nor fault
    assert (rb.vertex, rb.prev, rb.pending, rb.faulted) == (1, 0, None, 2)
    rb.apply(Action(0, 3, "move"), succ, "late")  # a fault on an illegal move changes nothing
    assert (rb.vertex, rb.pending, rb.refused) == (1, None, 1)


# -- the planners ---------------------------------------------------------------------------


def test_a_dead_robot_keeps_its_vertices_for_good_even_its_exit_goal() -> None:
    occ = Occupancy(frozenset(range(5)), exits=True)
    occ.begin()
    occ.seen(7, 2, goal=2)
    occ.project({7: {2, 3}}, [])
    occ.begin()
    occ.lose(7)
    for _ in range(3):
        occ.seen(7, None)  # nothing it might still say counts
        occ.project({}, [7])
        occ.begin()
    assert occ.obstacles() == {2, 3} and occ.blocked() == {2, 3}
    assert occ.lying() == [(7, 2), (7, 3)]


def test_a_selection_does_not_release_a_vertex_a_robot_was_let_into_last_cycle() -> None:
    """A late robot may still be on its way into the vertex; only its report tells."""
    occ = Occupancy(frozenset({3, 4}))
    occ.begin()
    occ.grant(5, 3)  # robot 5, a neighbour's on vertex 9, let into 3
    occ.grant(6, 4)
    occ.project({}, [])
    occ.begin()
    occ.seen_selecting(5, 9)
    assert occ.blocked() == {3, 4}
    occ.seen(6, 9)  # a report (through an info) places robot 6 off this node
    assert occ.blocked() == {3}
    occ.begin()  # a cycle later a selection pins again
    occ.seen_selecting(5, 9)
    assert occ.blocked() == set()


def test_a_late_robot_is_held_on_both_vertices_and_not_planned() -> None:
    rm = _ladder()
    net = SensorNetwork.build(rm, lattice_layout(rm, 1))
    node = NodePlanner(0, rm, net, PlannerParams(on_arrival="stay"))
    node.start_cycle(
        0,
        [
            Report(robot=0, vertex=1, prev=0, goal=4, start=0, pending=2),
            Report(robot=1, vertex=3, prev=4, goal=0, start=4),
        ],
    )
    node.on_info({})
    assert 0 not in node.s.cands  # it is moving already
    assert {1, 2} <= set(node.s.occupied)
    assert all(c.first != 2 for c in node.s.cands[1])  # nobody is offered its target
    node.select()
    node.on_selections({})
    node.on_verdicts({})
    acts = node.on_grants({})
    assert acts[0].target is None
    assert node.mem.may[0] == {1, 2}


def _loop() -> Roadmap:
    """A short way 0 - 1 - 2 - 3 - 4 and a long one round, 0 - 5 - 6 - ... - 11 - 4 (on two
    nodes: 0, 1, 2, 5 - 8 and 3, 4, 9 - 11)."""
    xy = [(float(i), 0.0) for i in range(5)] + [(float(i) - 0.5, 2.0) for i in range(7)]
    edges = [(i, i + 1) for i in range(4)] + [(0, 5), *((i, i + 1) for i in range(5, 11)), (11, 4)]
    return Roadmap.from_edges(xy, edges, directed=False)


@pytest.mark.parametrize("sensors", [1, 2])
def test_a_robot_routes_round_a_dead_one_and_arrives(sensors: int) -> None:
    """The dead robot lies on the short way; the other goes the long way round (the candidates
    know the obstacle, not only the check: else it would wait before it, or go back and forth),
    on one node and across two (the dead robot's node tells the other one where it lies)."""
    rm = _loop()
    net = SensorNetwork.build(rm, lattice_layout(rm, sensors))
    engine = InProcessNetwork(rm, net, PlannerParams(on_arrival="stay", seed=1), count_bytes=False)
    engine.assume({0: 0, 1: 3})
    engine.lose(1)
    a = RobotState(robot=0, start=0, goal=4, on_arrival="stay")
    a.place()
    frames = [{0: 0, 1: 3}]
    for cycle in range(30):
        if a.vertex == 4:
            break
        actions, _ = engine.plan(cycle, [a.report()])
        a.apply(actions.get(0), rm.succ)
        frames.append({0: a.vertex, 1: 3})
    # straight the long way (8 moves), never towards the dead robot first
    assert [f[0] for f in frames] == [0, 5, 6, 7, 8, 9, 10, 11, 4]
    assert validate_plan(rm.edges(), rm.directed, frames).ok


# -- simulate and the monitor ---------------------------------------------------------------


def _small(**over: object):
    data = {
        "seed": 2,
        "roadmap": {"generator": "grid", "width": 6, "height": 6, "obstacles": 0.0},
        "sensors": {"count": 4},
        "robots": {"count": 6, "scenario": "random", "on_arrival": "stay"},
        "planner": {"max_iterations": 20},
        "limits": {"max_cycles": 80, "stall_cycles": 20},
        **over,
    }
    return load_config(None, defaults=data)


def test_simulate_lists_a_killed_robot_as_lost_and_the_others_arrive() -> None:
    cfg = _small(faults=[{"kind": "kill", "target": "robot/0", "cycle": 2}])
    problem, _net, res = run(cfg)
    assert res.lost_robots == [0]
    assert res.faults is not None and res.faults["faults"] == {"kill": 1}
    last = res.frames[-1]
    assert all(res.frames[t][0] == res.frames[2][0] for t in range(2, len(res.frames)))
    assert not res.stuck and res.stuck_robots == []
    assert all(last[r] == problem.goals[r] for r in range(1, 6))
    assert validate_plan(problem.roadmap.edges(), problem.roadmap.directed, res.frames).ok


def _state(robot: int, cycle: int, vertex: int, goal: int, *, phase: str = "state") -> State:
    return State(
        run="t",
        cycle=cycle,
        phase=phase,
        src=f"robot/{robot}",
        robot=robot,
        vertex=vertex,
        prev=None,
        goal=goal,
        status="active",
    )


def test_the_monitor_waits_for_no_lost_robot_and_does_not_call_it_stuck() -> None:
    mon = Monitor((0, 1))
    mon.take(_state(0, 0, 3, 9, phase="init"))
    mon.take(_state(1, 0, 5, 5, phase="init"))
    mon.open()
    mon.lose(0)
    assert mon.active() == {1}
    mon.take(_state(1, 0, 5, 5))
    frame = mon.close(0)
    assert frame == {0: 3, 1: 5} and mon.missing == 0 and mon.gaps(0) == {}
    assert mon.finished("stay") and mon.unfinished() == []


def test_a_robot_killed_while_a_node_is_paused_is_routed_round_on_the_new_partition() -> None:
    """Candidates go round a dead robot on the leaves of the partition the node plans on,
    also after a failover changed them."""
    data = {
        "seed": 3030,
        "roadmap": {"generator": "grid", "width": 7, "height": 7, "obstacles": 0.0},
        "sensors": {"count": 4},
        "robots": {"count": 8, "scenario": "random", "on_arrival": "exit"},
        "planner": {"max_iterations": 8},
        "runtime": {"phase_timeout_ms": 300.0},
        "limits": {"max_cycles": 25, "stall_cycles": 15},
        "faults": [
            {"kind": "kill", "target": "robot/4", "cycle": 5},
            {"kind": "pause", "target": "node/3", "cycles": [2, 5]},
        ],
    }
    problem, _net, res = run(load_config(None, defaults=data))
    assert res.lost_robots == [4]
    _, check = monitor_collisions(problem, res.frames)
    assert check.ok


def test_a_robot_whose_goal_a_dead_robot_lies_on_is_stuck_with_that_reason() -> None:
    cfg = load_config(
        None,
        defaults={
            "roadmap": {"generator": "grid", "width": 6, "height": 6},
            "sensors": {"count": 4},
            "robots": {"count": 3, "scenario": "random", "on_arrival": "stay"},
        },
    )
    problem = build_problem(cfg)
    goal = problem.goals[0]
    elsewhere = next(v for v in range(problem.roadmap.n) if v not in problem.goals)
    frames = [dict(enumerate(problem.starts)), {0: elsewhere, 1: goal, 2: problem.goals[2]}]
    result = NavResult(
        frames=frames,
        records=[],
        stuck=True,
        stuck_robots=[0],
        wall_s=0.0,
        lost_robots=[1],
    )
    assert goals_held_by_dead(problem, result) == {0: 1}
    result.lost_robots = []
    assert goals_held_by_dead(problem, result) == {}
