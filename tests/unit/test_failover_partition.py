"""Node failover: the re-partition among the survivors, heartbeat detection, dark adopted
vertices, and kill/pause/restart in ``netguide simulate`` (docs/navigate.md "Node
failover")."""

from __future__ import annotations

from typing import Any

import numpy as np
import pytest
from helpers_nav import config, run
from hypothesis import given, settings
from hypothesis import strategies as st

from netguide.launch.navigation.simulate import build_network, monitor_collisions
from netguide.launch.roadmaps import plain_grid, sparse_random
from netguide.launch.scenarios import build_problem
from netguide.nodes.failover import Heartbeats, NoSurvivor, Partitions, repartition
from netguide.nodes.failsafe import Occupancy
from netguide.nodes.network import SensorNetwork, lattice_layout
from netguide.nodes.roadmap import Roadmap


def _connected(rm: Roadmap, vs: set[int]) -> bool:
    if not vs:
        return True
    start = min(vs)
    seen, todo = {start}, [start]
    while todo:
        u = todo.pop()
        for w in (*rm.succ[u], *rm.pred[u]):
            if w in vs and w not in seen:
                seen.add(w)
                todo.append(w)
    return seen == vs


@settings(max_examples=20, deadline=None)
@given(seed=st.integers(0, 10_000), count=st.sampled_from([4, 9, 16]), pick=st.integers(0, 99))
def test_a_dead_nodes_vertices_go_to_its_neighbours_and_regions_stay_connected(
    seed: int, count: int, pick: int
) -> None:
    rm = plain_grid(seed, 10, 10, obstacles=0.0, connectivity=4)
    base = SensorNetwork.build(rm, lattice_layout(rm, count))
    dead = pick % count
    new = repartition(rm, base, {dead})
    assert new.vertices[dead] == ()
    assert sorted(v for vs in new.vertices for v in vs) == list(range(rm.n))
    for v in base.vertices[dead]:
        assert int(new.owner[v]) in base.neighbours[dead]  # neighbours only
    for n in range(count):
        if n == dead:
            continue
        assert set(base.vertices[n]) <= set(new.vertices[n])  # survivors keep their own
        if _connected(rm, set(base.vertices[n])):
            assert _connected(rm, set(new.vertices[n]))
        assert dead not in new.neighbours[n]
    assert repartition(rm, base, {dead}).owner.tolist() == new.owner.tolist()  # deterministic


def test_the_partitions_of_single_failures_are_precomputed_and_two_failures_work() -> None:
    rm = sparse_random(3)
    base = SensorNetwork.build(rm, lattice_layout(rm, 9))
    parts = Partitions(rm, base)
    assert len(parts.cache) == 1 + 9
    assert parts.of(set()) is base
    both = parts.of({4, 5})
    assert both.vertices[4] == both.vertices[5] == ()
    assert sorted(v for vs in both.vertices for v in vs) == list(range(rm.n))
    assert parts.of({5, 4}) is both
    with pytest.raises(NoSurvivor):
        repartition(rm, base, range(9))


def test_a_silent_node_is_dead_past_the_bound_and_back_once_heard() -> None:
    hb = Heartbeats(3, bound=2)
    for c in range(4):
        for n in (0, 1, 2) if c < 2 else (0, 2):
            hb.heard(n, c)
    assert hb.dead_at(3) == frozenset()  # node 1 last heard at cycle 1: 2 cycles
    assert hb.dead_at(4) == {1}
    hb.liveliness_lost(2)
    assert hb.dead_at(4) == {1, 2}
    hb.heard(1, 4)
    hb.heard(2, 4)
    assert hb.dead_at(5) == frozenset()


def test_adopted_vertices_are_dark_until_suspects_and_neighbours_are_heard() -> None:
    w = Occupancy(frozenset({1, 2}))
    w.retarget(frozenset({1, 2, 3, 4}), gained={3, 4}, suspects={7}, awaiting={5})
    w.begin()
    w.settle_dark()
    assert w.blocked() == {3, 4}
    w.heard(5)
    w.suspect(8)  # node 5 says robot 8 may stand on one of them
    w.seen(7, 3)
    w.settle_dark()
    assert w.blocked() == {3, 4}  # robot 8 not seen yet
    w.begin()
    w.seen(7, 3)
    w.seen(8, 9)
    w.settle_dark()
    assert w.blocked() == set()
    assert w.may == {7: {3}}


CASE: dict[str, Any] = {
    "roadmap": {"generator": "grid", "width": 8, "height": 8, "obstacles": 0.0},
    "sensors": {"count": 9},
    "robots": {"count": 16, "scenario": "random", "on_arrival": "stay"},
    "planner": {"max_iterations": 40},
    "limits": {"max_cycles": 80, "stall_cycles": 30},
    "seed": 1,
}


def _run(faults: list[dict[str, Any]]) -> tuple[Any, int]:
    problem, _net, res = run(config(**CASE, faults=faults))
    return res, monitor_collisions(problem, res.frames)[0]


@pytest.mark.parametrize(
    ("faults", "adopted", "back"),
    [
        # a kill is taken as a death once the token is gone and the node has been silent for
        # more than HEARTBEAT_BOUND cycles (the evidence rule), as a pause
        ([{"kind": "kill", "target": "node/4", "cycle": 5}], 7, None),
        ([{"kind": "pause", "target": "node/0", "cycles": [5, 14]}], 7, 16),
        (
            [
                {"kind": "kill", "target": "node/4", "cycle": 5},
                {"kind": "restart", "target": "node/4", "cycle": 12},
            ],
            7,
            13,
        ),
    ],
)
def test_a_node_outage_in_simulate_is_adopted_and_every_robot_arrives(
    faults: list[dict[str, Any]], adopted: int, back: int | None
) -> None:
    res, collisions = _run(faults)
    assert collisions == 0
    assert not res.stuck
    (failure,) = res.faults["failures"]
    assert (failure["died"], failure["adopted"], failure["back"]) == (5, adopted, back)
    assert res.faults["faults"][faults[0]["kind"]] == 1
    if back is None:
        again, _ = _run(faults)
        assert again.frames == res.frames  # seeded: replays exactly


def test_a_dead_nodes_robots_stay_until_adopted() -> None:
    res, _ = _run([{"kind": "pause", "target": "node/4", "cycles": [3, 30]}])
    base = build_network(config(**CASE), build_problem(config(**CASE), None))
    orphans = [r for r, v in res.frames[3].items() if v is not None and base.owner[v] == 4]
    assert orphans
    for r in orphans:  # paused at 3, adopted at 5: cycles 3 and 4 leave them where they are
        assert res.frames[3][r] == res.frames[4][r] == res.frames[5][r]
    assert np.all(base.owner >= 0)


def test_a_node_back_from_a_pause_keeps_its_robots_vertices_blocked_until_they_are_seen() -> None:
    """Paused for one cycle under loss of its own messages, a node that forgot its memory
    granted a robot onto the vertex of one it no longer knew of; it keeps its memory now, and
    its region stays dark until those robots are seen again."""
    from netguide.launch.config.model import load_config

    data = {
        "seed": 4546,
        "roadmap": {"generator": "grid", "width": 6, "height": 6, "obstacles": 0.0},
        "sensors": {"count": 6},
        "robots": {"count": 10, "scenario": "random", "on_arrival": "stay"},
        "planner": {"max_iterations": 8},
        "runtime": {"phase_timeout_ms": 300.0},
        "limits": {"max_cycles": 25, "stall_cycles": 15},
        "faults": [
            {"kind": "drop", "links": "node/*->*", "probability": 0.2188, "phases": ["release"],
             "cycles": [5, 21]},
            {"kind": "drop", "links": "node/1->*", "probability": 0.4402},
            {"kind": "pause", "target": "node/1", "cycles": [10, 10]},
        ],
    }  # fmt: skip
    problem, _net, res = run(load_config(None, defaults=data))
    _, check = monitor_collisions(problem, res.frames)
    assert check.ok, check.describe()


def test_suspects_are_accounted_one_by_one_and_a_stale_hand_over_is_not_taken() -> None:
    w = Occupancy(frozenset({1, 2}))
    w.retarget(frozenset({1, 2, 3}), gained={3}, suspects={7, 8}, awaiting=set())
    w.begin(10)  # the first cycle with vertex 3 dark
    w.seen(7, 9)
    w.settle_dark()
    assert w.blocked() == {3}  # robot 8 not seen yet
    w.begin(11)
    w.suspect(7, since=9)  # a hand-over older than the sighting of cycle 10: not taken
    w.suspect(8, since=9)
    w.settle_dark()
    assert w.suspects == {8} and w.blocked() == {3}
    w.begin(12)
    w.seen_elsewhere(8, 9)  # before the darkening: says nothing
    w.settle_dark()
    assert w.blocked() == {3}
    w.seen_elsewhere(8, 11)  # relayed: off this node's vertices at cycle 11
    w.settle_dark()
    assert w.blocked() == set()


def test_a_pause_whose_adopters_waited_for_a_robot_gone_two_regions_on_now_ends() -> None:
    """Node 6 paused: its neighbour node 7 had seen robot 2 leave node 6's region towards
    node 3 and never saw it again (it went on to node 0 and left the roadmap), so it named
    robot 2 to the adopters for good and their dark vertices never cleared (robots 0 and 6
    stuck). The relayed sightings account for it now."""
    from netguide.launch.config.model import load_config

    data = {
        "seed": 5682,
        "roadmap": {"generator": "grid", "width": 6, "height": 6, "obstacles": 0.0},
        "sensors": {"count": 9},
        "robots": {"count": 8, "scenario": "random", "on_arrival": "exit"},
        "planner": {"max_iterations": 8},
        "runtime": {"phase_timeout_ms": 300.0},
        "limits": {"max_cycles": 25, "stall_cycles": 15},
        "faults": [{"kind": "pause", "target": "node/6", "cycles": [6, 13]}],
    }
    problem, _net, res = run(load_config(None, defaults=data))
    _, check = monitor_collisions(problem, res.frames)
    assert check.ok, check.describe()
    assert not res.stuck and res.stuck_robots == []
    (failure,) = res.faults["failures"]
    assert failure["adopted"] == 8


def test_a_node_restarted_and_killed_in_one_cycle_stays_one_outage() -> None:
    """A restart and a kill of one node in the same cycle: the node never came back, so its
    outage goes on (adopted two cycles after it died, not back), not a second outage that was
    adopted before it began (found by the property test)."""
    res, collisions = _run(
        [
            {"kind": "kill", "target": "node/4", "cycle": 5},
            {"kind": "restart", "target": "node/4", "cycle": 8},
            {"kind": "kill", "target": "node/4", "cycle": 8},
        ]
    )
    assert collisions == 0
    (failure,) = res.faults["failures"]
    assert (failure["died"], failure["adopted"], failure["back"]) == (5, 7, None)
