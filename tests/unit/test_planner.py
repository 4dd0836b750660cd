"""The network-guided planner end to end in one process, checked by the independent oracle."""

import itertools

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from netguide.nodes.network import SensorNetwork, lattice_layout
from netguide.nodes.planner import NodePlanner, PlannerParams
from netguide.nodes.protocol import Report, Selection
from tests.helpers_nav import check, config, run


@pytest.mark.parametrize("on_arrival", ["stay", "exit"])
@pytest.mark.parametrize("horizon", [1, 2, 3])
def test_random_instances_are_collision_free(on_arrival, horizon):
    cfg = config(robots={"on_arrival": on_arrival}, planner={"horizon": horizon})
    problem, _net, res = run(cfg)
    check(problem, res)


def _boundary(generator, count):
    cfg = config(
        roadmap={"generator": generator},
        sensors={"count": 9},
        robots={"count": count, "scenario": "boundary", "on_arrival": "exit"},
        limits={"max_cycles": 400},
    )
    problem, _net, res = run(cfg)
    check(problem, res)
    return problem, res


def test_queued_boundary_protocol_finishes():
    problem, res = _boundary("dense-grid", 30)
    assert problem.queue
    assert not res.stuck
    assert all(v is None for v in res.frames[-1].values())


def test_sparse_urban_one_way_streets():
    _boundary("sparse-urban", 12)


def test_same_seed_same_trace_and_different_seed_differs():
    small = {"generator": "grid", "width": 6, "height": 6, "obstacles": 0.0}
    cfg = config(roadmap=small, robots={"count": 8})
    a = run(cfg)[2].frames
    b = run(cfg)[2].frames
    assert a == b
    c = run(config(roadmap=small, robots={"count": 8}, seed=2))[2].frames
    assert c != a


def test_without_acceleration_and_penalty_still_safe():
    cfg = config(
        planner={"acceleration": False, "backtrack_factor": 1.0, "waits": False, "sidesteps": False}
    )
    problem, _net, res = run(cfg)
    check(problem, res)


def test_two_agents_that_must_let_each_other_pass():
    """The seed's Figure 2(c): prioritised planning fails here in either order (see
    tests/test_baselines.py); the network-guided planner lets one robot step into the pocket."""
    from netguide.launch.navigation.simulate import simulate_navigation
    from netguide.launch.scenarios import Problem
    from tests.fixtures_fig2c import fig2c

    rm, starts, goals = fig2c(2)
    problem = Problem(roadmap=rm, starts=starts, goals=goals, queue=False, on_arrival="stay")
    for sensors in (1, 2, 3):
        cfg = config(sensors={"count": sensors}, robots={"count": 2})
        net = SensorNetwork.build(rm, lattice_layout(rm, sensors))
        res = simulate_navigation(cfg, problem, net, count_bytes=False)
        check(problem, res)
        assert not res.stuck
        assert res.frames[-1] == {0: goals[0], 1: goals[1]}


@settings(max_examples=30, deadline=None)
@given(seed=st.integers(0, 10_000))
def test_enforcement_never_creates_a_conflict(seed):
    """Random selections (any claims on free vertices, random follow wishes) go through the
    check and acceleration phases of every node; the resulting moves never collide."""
    rng = np.random.default_rng(seed)
    from netguide.launch.roadmaps import plain_grid

    rm = plain_grid(seed, 6, 6, obstacles=0.1, connectivity=4)
    net = SensorNetwork.build(rm, lattice_layout(rm, 4))
    params = PlannerParams(horizon=1)
    nodes = [NodePlanner(n, rm, net, params) for n in range(net.m)]
    k = int(rng.integers(2, min(14, rm.n)))
    verts = rng.permutation(rm.n)[:k]
    reports = [
        Report(robot=i, vertex=int(v), prev=None, goal=int(rng.integers(rm.n)), start=int(v))
        for i, v in enumerate(verts)
    ]
    occupied = {int(v) for v in verts}
    by_node = {n: [r for r in reports if int(net.owner[r.vertex]) == n] for n in range(net.m)}
    inbox = {n: {} for n in range(net.m)}
    for nd in nodes:
        for dst, msg in nd.start_cycle(0, by_node[nd.node]).items():
            inbox[dst][nd.node] = msg
    for nd in nodes:
        nd.on_info(inbox[nd.node])
    # random selections, bypassing max-plus
    sels = {}
    for r in reports:
        free = [u for u in rm.succ[r.vertex] if u not in occupied]
        busy = [u for u in rm.succ[r.vertex] if u in occupied]
        target = int(rng.choice(free)) if free and rng.random() < 0.7 else None
        follow = int(rng.choice(busy)) if target is None and busy and rng.random() < 0.8 else None
        sels[r.robot] = Selection(
            r.robot, r.vertex, target, follow, (int(rng.integers(5)), -r.robot)
        )
    stage = {n: {} for n in range(net.m)}
    for nd in nodes:
        own = tuple(sels[r.robot] for r in by_node[nd.node])
        for s in own:
            nd.s.selections[s.robot] = s
        for dst in nd.neighbours:
            stage[dst][nd.node] = own
    phase = {n: {} for n in range(net.m)}
    for nd in nodes:
        for dst, msg in nd.on_selections(stage[nd.node]).items():
            phase[dst][nd.node] = msg
    grants = {n: {} for n in range(net.m)}
    for nd in nodes:
        for dst, msg in nd.on_verdicts(phase[nd.node]).items():
            grants[dst][nd.node] = msg
    actions = {}
    for nd in nodes:
        actions.update(nd.on_grants(grants[nd.node]))
    # a robot standing on its goal leaves the roadmap this cycle (on_arrival: exit), so a
    # follower may move into its vertex
    after = {
        r.robot: (actions[r.robot].target if actions[r.robot].target is not None else r.vertex)
        for r in reports
        if not (params.on_arrival == "exit" and r.vertex == r.goal)
    }
    assert len(set(after.values())) == len(after)
    before = {r.robot: r.vertex for r in reports if r.robot in after}
    for a, b in itertools.combinations(before, 2):
        assert not (after[a] == before[b] and after[b] == before[a] and after[a] != before[a])


def _parked_in_corridor(sensors: int):
    from netguide.launch.navigation.simulate import simulate_navigation
    from netguide.launch.scenarios import Problem
    from tests.fixtures_fig2c import fig2c

    # robot 0 is parked on its goal, the middle of the corridor; robot 1 must get past it, so
    # robot 0 has to step into the pocket and come back
    rm, _starts, _goals = fig2c(2)
    problem = Problem(roadmap=rm, starts=(2, 0), goals=(2, 4), queue=False, on_arrival="stay")
    cfg = config(sensors={"count": sensors}, robots={"count": 2})
    net = SensorNetwork.build(rm, lattice_layout(rm, sensors))
    return problem, simulate_navigation(cfg, problem, net, count_bytes=False)


@pytest.mark.parametrize("sensors", [1, 2, 3])
def test_a_robot_parked_on_its_goal_steps_aside(sensors):
    problem, res = _parked_in_corridor(sensors)
    check(problem, res)
    assert not res.stuck
    assert res.frames[-1] == {0: 2, 1: 4}
    assert any(f[0] != 2 for f in res.frames)


@pytest.mark.parametrize("on_arrival", ["stay", "exit"])
def test_a_robot_held_up_by_a_parked_one_keeps_its_wait_path(on_arrival):
    """After waiting, a robot is offered a wait path (stay, then enter) only into the vertex of
    a robot parked on its goal (stay protocol): that path is how the parked robot learns to step
    aside; a robot that waits for one merely passing by gets none (no waiting in turn)."""
    from tests.fixtures_fig2c import fig2c

    rm, _starts, _goals = fig2c(2)
    net = SensorNetwork.build(rm, lattice_layout(rm, 1))
    params = PlannerParams(on_arrival=on_arrival)
    for parked_goal in (2, 5):
        node = NodePlanner(0, rm, net, params)
        node.start_cycle(
            0,
            [
                Report(robot=0, vertex=2, prev=None, goal=parked_goal, start=2),
                Report(robot=1, vertex=1, prev=0, goal=4, start=0, waited=3),
            ],
        )
        node.on_info({})
        waits_into_2 = [c for c in node.s.cands[1] if c.prefix[:3] == (1, 1, 2)]
        assert bool(waits_into_2) == (parked_goal == 2 and on_arrival == "stay")


@pytest.mark.parametrize("ahead_waited", [0, 2])
def test_follow_waits_offer_following_a_robot_that_moves_on(ahead_waited):
    """With ``follow_waits`` a robot that has waited is still offered the path that waits and
    then follows the robot ahead on its way, but only while that robot keeps moving (it moved
    in the last cycle): behind a robot that waits itself it gets none, so no chain of robots
    puts a conflict off for ever by waiting for each other."""
    from tests.fixtures_fig2c import fig2c

    rm, _starts, _goals = fig2c(2)
    net = SensorNetwork.build(rm, lattice_layout(rm, 1))
    for follow in (False, True):
        node = NodePlanner(0, rm, net, PlannerParams(follow_waits=follow))
        node.start_cycle(
            0,
            [
                Report(robot=0, vertex=2, prev=1, goal=4, start=0, waited=ahead_waited),
                Report(robot=1, vertex=1, prev=0, goal=4, start=0, waited=3),
            ],
        )
        node.on_info({})
        follows = [c for c in node.s.cands[1] if c.prefix[:3] == (1, 1, 2)]
        assert bool(follows) == (follow and ahead_waited == 0)


def _two_ways():
    from netguide.nodes.roadmap import Roadmap

    # 0 - 1 - 2 - 3 on the south side, 0 - 4 - 5 - 3 on the north side
    xy = [(0.0, 0.0), (1.0, -1.0), (2.0, -1.0), (3.0, 0.0), (1.0, 1.0), (2.0, 1.0)]
    edges = [(0, 1), (1, 2), (2, 3), (0, 4), (4, 5), (5, 3)]
    return Roadmap.from_edges(xy, edges, directed=False)


def test_keep_right_dist_charges_for_the_vertices_left_of_the_line():
    rm = _two_ways()
    # heading east from 0 to 3, the north vertices 4 and 5 lie left: entering one costs 2
    assert list(rm.keep_right_left(0, 3)) == [False, False, False, False, True, True]
    assert list(rm.keep_right_dist(0, 3, 1.0)) == [3.0, 2.0, 1.0, 0.0, 3.0, 1.0]
    # heading west from 3 to 0, the south side is the left one
    assert list(rm.keep_right_dist(3, 0, 1.0)) == [0.0, 1.0, 3.0, 3.0, 1.0, 2.0]
    assert list(rm.keep_right_dist(3, 0, 0.0)) == list(rm.dist_to(0).astype(float))


def test_keep_right_leads_a_lone_robot_home_without_circling():
    """A robot alone follows the keep-right table: every move lowers it, so it arrives. (Here,
    choosing among the shortest-path candidates alone by their keep-right cost, the robot
    circled 141 - 28 - 42 for ever.)"""
    from netguide.launch.navigation.simulate import simulate_navigation
    from netguide.launch.roadmaps import sparse_random
    from netguide.launch.scenarios import Problem

    rm = sparse_random(4)
    problem = Problem(roadmap=rm, starts=(43,), goals=(2,), queue=False, on_arrival="exit")
    cfg = config(
        sensors={"count": 36},
        robots={"count": 1, "on_arrival": "exit"},
        planner={"keep_right": 4.0},
        limits={"max_cycles": 200},
    )
    net = SensorNetwork.build(rm, lattice_layout(rm, 36))
    res = simulate_navigation(cfg, problem, net, count_bytes=False)
    check(problem, res)
    assert not res.stuck
    assert res.frames[-1] == {0: None}


@pytest.mark.parametrize("start, goal, right_first", [(0, 3, 1), (3, 0, 5)])
def test_keep_right_prices_the_left_way(start, goal, right_first):
    """Two equally short ways: with ``keep_right`` the one on the right of the robot's line
    from start to goal keeps its payoff, the left one pays for its two left vertices."""
    rm = _two_ways()
    net = SensorNetwork.build(rm, lattice_layout(rm, 1))
    pay: dict[float, dict[int, float]] = {}
    for k in (0.0, 1.5):
        node = NodePlanner(0, rm, net, PlannerParams(keep_right=k, noise=0.0, ties=False))
        node.start_cycle(0, [Report(robot=0, vertex=start, prev=None, goal=goal, start=start)])
        node.on_info({})
        moving = [c for c in node.s.cands[0] if c.first != start and c.length == 3]
        pay[k] = {c.first: c.payoff for c in moving}
    (left_first,) = set(pay[0.0]) - {right_first}
    assert pay[0.0][right_first] == pay[0.0][left_first]
    assert pay[1.5][right_first] == pay[0.0][right_first]
    assert pay[1.5][left_first] == pay[0.0][left_first] - 3.0


@pytest.mark.parametrize(
    "waited, patience, zero_is_seed", [(0, 4, False), (3, 4, False), (4, 4, True), (9, None, False)]
)
def test_stay_patience_gives_the_zero_path_back_its_seed_value(waited, patience, zero_is_seed):
    """With ``stay_payoff: wait`` the zero path is worth waiting and then the shortest path;
    once the robot has waited ``stay_patience`` cycles it is worth 0 again, below a backtrack,
    so a robot facing another in a corridor backs away instead of waiting for ever."""
    rm = _two_ways()
    net = SensorNetwork.build(rm, lattice_layout(rm, 1))
    params = PlannerParams(
        noise=0.0, stay_payoff="wait", stay_cost=3.0, stay_patience=patience, backtrack_factor=0.5
    )
    node = NodePlanner(0, rm, net, params)
    me = Report(robot=0, vertex=1, prev=0, goal=3, start=0, waited=waited)
    node.start_cycle(0, [me])
    node.on_info({})
    zero = next(c for c in node.s.cands[0] if c.length == 0)
    back = next(c for c in node.s.cands[0] if c.first == 0)
    if zero_is_seed:
        assert zero.payoff == 0.0
        assert back.payoff > zero.payoff
    else:
        assert zero.payoff == node.bound - 2 - 3.0
        assert back.payoff < zero.payoff


def _next_door():
    """Four nodes on a 6x6 grid with two selection rounds: the roadmap, the network, the
    planners, node 0's first neighbour and a vertex of that neighbour's next to node 0's
    region."""
    from netguide.launch.roadmaps import plain_grid

    rm = plain_grid(1, 6, 6, obstacles=0.0, connectivity=4)
    net = SensorNetwork.build(rm, lattice_layout(rm, 4))
    params = PlannerParams(horizon=1, select_rounds=2)
    nodes = [NodePlanner(n, rm, net, params) for n in range(net.m)]
    nbr = nodes[0].neighbours[0]
    v = next(
        u
        for u in range(rm.n)
        if int(net.owner[u]) == nbr and any(int(net.owner[w]) == 0 for w in rm.succ[u])
    )
    return rm, net, nodes, nbr, v


def test_a_lost_last_selection_round_is_no_claim_not_the_round_before():
    """Selection rounds (navigate.md "Progress"): a neighbour's robot that claimed one of this
    node's vertices in an earlier round and whose last-round selection is lost has no claim in
    the check (a verdict names a robot, not a vertex: an older claim must not stand for it)."""
    rm, net, nodes, nbr, v = _next_door()
    me = nodes[0]
    w = next(w for w in rm.succ[v] if int(net.owner[w]) == 0)
    r = Report(robot=0, vertex=v, prev=None, goal=w, start=v)
    inbox = {n: {} for n in range(net.m)}
    for nd in nodes:
        for dst, msg in nd.start_cycle(0, [r] if nd.node == nbr else []).items():
            inbox[dst][nd.node] = msg
    for nd in nodes:
        nd.on_info(inbox[nd.node])
    claim = Selection(0, v, w, None, (1, 0))
    me.on_reselect({nbr: (claim,)})  # round 1: the claim on w
    assert me.s.selections[0] == claim
    verdicts = me.on_selections({})  # round 2 lost
    assert 0 not in me.s.selections
    assert all(0 not in vd for vd in verdicts.values())
    # the same claim in the last round stands
    verdicts = me.on_selections({nbr: (claim,)})
    assert verdicts[nbr] == {0: True}


def test_a_selection_round_before_the_last_is_waited_for_only_next_door():
    """Who waits for whom (navigate.md): in a selection round before the last a node waits
    only for the neighbours whose info names a robot next to its region, and they send it
    that round; a neighbour whose info was lost is not waited for; the last round goes to,
    and is waited for from, every neighbour."""
    rm, net, nodes, nbr, v = _next_door()
    me = nodes[0]
    r = Report(robot=0, vertex=v, prev=None, goal=v, start=v)

    def cycle(lose_info: bool) -> dict[int, dict[int, object]]:
        inbox: dict[int, dict[int, object]] = {n: {} for n in range(net.m)}
        for nd in nodes:
            for dst, msg in nd.start_cycle(0, [r] if nd.node == nbr else []).items():
                if not (lose_info and nd.node == nbr and dst == 0):
                    inbox[dst][nd.node] = msg
        for nd in nodes:
            nd.on_info(inbox[nd.node])
        return {nd.node: nd.select() for nd in nodes}

    sent = cycle(lose_info=False)
    assert me.select_senders() == {nbr}  # round 1: only the neighbour with a robot next door
    assert 0 in sent[nbr]  # which sends it this round
    assert all(0 not in sent[n] for n in me.neighbours if n != nbr)
    cycle(lose_info=True)
    assert me.select_senders() == set()  # its info lost: its pushes lost, no wait
    me.on_reselect({})
    assert me.select_senders() == set(me.neighbours)  # the last round: every neighbour
