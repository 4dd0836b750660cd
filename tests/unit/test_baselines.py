"""The two baselines of navigate.md (prioritised planning, coupled A*) and their runner.

Every plan goes through the independent oracle ``validate_plan``; coupled A* is checked for
optimality against a brute-force dynamic programme over all joint plans up to a horizon, written
here without the planners' code; the seed's Figure 2(c) case (``tests/fixtures_fig2c.py``) shows
prioritised planning failing in either order where coupled A* succeeds.
"""

from __future__ import annotations

import itertools
from collections.abc import Sequence

import numpy as np
import pytest

from netguide.launch.missions.navigate.baselines import paths_to_frames
from netguide.launch.validate import validate_plan
from netguide.nodes.baselines.coupled import plan_coupled
from netguide.nodes.baselines.prioritized import OnArrival, Order, PlanFailure, plan_prioritized
from netguide.nodes.roadmap import Roadmap
from tests.fixtures_fig2c import FIG2C_OPTIMAL_SOC, fig2c
from tests.helpers_nav import grid

# ---------------------------------------------------------------------------------------------
# helpers


def check(
    rm: Roadmap,
    starts: Sequence[int],
    goals: Sequence[int],
    paths: list[list[int]] | PlanFailure,
    on_arrival: OnArrival,
) -> list[list[int]]:
    """The plan exists, runs from every start to its goal and passes the oracle."""
    assert not isinstance(paths, PlanFailure), paths
    assert len(paths) == len(starts)
    for p, s, g in zip(paths, starts, goals, strict=True):
        assert p[0] == s and p[-1] == g
    frames = paths_to_frames(paths, on_arrival)
    verdict = validate_plan(
        rm.edges(),
        rm.directed,
        frames,
        starts=dict(enumerate(starts)),
        goals=dict(enumerate(goals)) if on_arrival == "exit" else None,
    )
    assert verdict.ok, verdict.describe()
    return paths


def soc(paths: list[list[int]]) -> int:
    return sum(len(p) - 1 for p in paths)


def brute_force_soc(
    rm: Roadmap, starts: Sequence[int], goals: Sequence[int], horizon: int
) -> int | None:
    """The least sum of costs (``stay``) over every joint plan that has all robots on their goals
    from cycle ``horizon`` on, by a backward dynamic programme over (positions, flags) layers:
    ``flags[i]`` says robot ``i`` was seen off its goal at a later cycle, so the first (going
    backwards) cycle ``t - 1`` at which it is off its goal fixes its cost ``t``."""
    n = len(starts)
    adj = [set(rm.succ[v]) | {v} for v in range(rm.n)]  # undirected roadmaps only
    assert not rm.directed

    def legal(q: tuple[int, ...], p: tuple[int, ...]) -> bool:
        if len(set(q)) < n:
            return False
        return not any(q[i] == p[j] and q[j] == p[i] for i in range(n) for j in range(i + 1, n))

    layer: dict[tuple[tuple[int, ...], tuple[bool, ...]], int] = {(tuple(goals), (False,) * n): 0}
    for t in range(horizon, 0, -1):
        nxt: dict[tuple[tuple[int, ...], tuple[bool, ...]], int] = {}
        for (p, flags), cost in layer.items():
            for q in itertools.product(*(sorted(adj[v]) for v in p)):
                if not legal(q, p):
                    continue
                add = 0
                nf = list(flags)
                for i in range(n):
                    if not flags[i] and q[i] != goals[i]:
                        add += t
                        nf[i] = True
                key = (q, tuple(nf))
                if cost + add < nxt.get(key, 1 << 30):
                    nxt[key] = cost + add
        layer = nxt
    found = [c for (p, _f), c in layer.items() if p == tuple(starts)]
    if horizon == 0:
        return 0 if tuple(starts) == tuple(goals) else None
    return min(found) if found else None


def random_instance(rm: Roadmap, robots: int, seed: int) -> tuple[tuple[int, ...], tuple[int, ...]]:
    rng = np.random.default_rng(seed)
    starts = tuple(int(v) for v in rng.permutation(rm.n)[:robots])
    goals = tuple(int(v) for v in rng.permutation(rm.n)[:robots])
    return starts, goals


# ---------------------------------------------------------------------------------------------
# the seed's Figure 2(c)


@pytest.mark.parametrize("on_arrival", ["stay", "exit"])
@pytest.mark.parametrize("order", ["id", "longest-first"])
@pytest.mark.parametrize("arm", [1, 2, 3])
def test_fig2c_prioritized_fails_in_either_order(
    arm: int, order: Order, on_arrival: OnArrival
) -> None:
    rm, starts, goals = fig2c(arm)
    out = plan_prioritized(rm, starts, goals, on_arrival, time_limit_s=5.0, order=order)
    assert isinstance(out, PlanFailure)
    assert out.reason == "no path" and out.robot == 1
    assert "robot 1" in out.describe()


@pytest.mark.parametrize("on_arrival", ["stay", "exit"])
def test_fig2c_coupled_succeeds_and_is_optimal(on_arrival: OnArrival) -> None:
    rm, starts, goals = fig2c()
    paths = check(
        rm, starts, goals, plan_coupled(rm, starts, goals, on_arrival, time_limit_s=5.0), on_arrival
    )
    assert soc(paths) == FIG2C_OPTIMAL_SOC
    assert brute_force_soc(rm, starts, goals, FIG2C_OPTIMAL_SOC) == FIG2C_OPTIMAL_SOC
    # one robot uses the pocket
    pocket = rm.n - 1
    assert any(pocket in p for p in paths)


def test_fig2c_fixture_shape() -> None:
    rm, starts, goals = fig2c(2)
    assert rm.n == 6 and rm.n_edges == 5 and not rm.directed
    assert starts == (0, 4) and goals == (4, 0)
    assert rm.has_edge(2, 5)
    with pytest.raises(ValueError):
        fig2c(0)


# ---------------------------------------------------------------------------------------------
# coupled A*: optimality


CASES = [
    # (roadmap, starts, goals, known optimal sum of costs)
    # a 4-cycle, two robots exchanging opposite corners: one goes each way round
    (Roadmap.from_edges([(0, 0), (1, 0), (1, 1), (0, 1)], [(0, 1), (1, 2), (2, 3), (3, 0)],
                        directed=False), (0, 2), (2, 0), 4),
    # a line: robot 1 stands on robot 0's way and has to move ahead of it
    (Roadmap.from_edges([(x, 0) for x in range(4)], [(0, 1), (1, 2), (2, 3)], directed=False),
     (0, 1), (2, 3), 4),
    # robot 1 sits on its goal in robot 0's corridor next to a pocket: it steps aside and back
    (Roadmap.from_edges([(0, 0), (1, 0), (2, 0), (1, 1)], [(0, 1), (1, 2), (1, 3)],
                        directed=False), (0, 1), (2, 1), 2 + 2),
]  # fmt: skip


@pytest.mark.parametrize(("rm", "starts", "goals", "best"), CASES)
def test_coupled_hand_made_optimum(
    rm: Roadmap, starts: tuple[int, ...], goals: tuple[int, ...], best: int
) -> None:
    paths = check(
        rm, starts, goals, plan_coupled(rm, starts, goals, "stay", time_limit_s=5.0), "stay"
    )
    assert soc(paths) == best
    assert brute_force_soc(rm, starts, goals, best) == best
    assert brute_force_soc(rm, starts, goals, best) is not None


@pytest.mark.parametrize("seed", range(8))
def test_coupled_matches_brute_force_two_robots(seed: int) -> None:
    rm = grid(3, 3, blocked=[(1, 1)] if seed % 2 else [])
    starts, goals = random_instance(rm, 2, seed)
    paths = check(
        rm, starts, goals, plan_coupled(rm, starts, goals, "stay", time_limit_s=5.0), "stay"
    )
    best = soc(paths)
    assert brute_force_soc(rm, starts, goals, max(best, 1)) == best
    if best > 0:
        # nothing cheaper exists within the same horizon
        assert brute_force_soc(rm, starts, goals, best) == best


@pytest.mark.parametrize("seed", range(4))
def test_coupled_matches_brute_force_three_robots(seed: int) -> None:
    rm = grid(3, 2)
    starts, goals = random_instance(rm, 3, 100 + seed)
    paths = check(
        rm, starts, goals, plan_coupled(rm, starts, goals, "stay", time_limit_s=5.0), "stay"
    )
    assert brute_force_soc(rm, starts, goals, max(soc(paths), 1)) == soc(paths)


@pytest.mark.parametrize("seed", range(6))
def test_prioritized_is_never_better_than_coupled(seed: int) -> None:
    rm = grid(3, 3)
    starts, goals = random_instance(rm, 3, 200 + seed)
    best = soc(
        check(rm, starts, goals, plan_coupled(rm, starts, goals, "stay", time_limit_s=5.0), "stay")
    )
    for order in ("id", "longest-first"):
        out = plan_prioritized(rm, starts, goals, "stay", time_limit_s=5.0, order=order)
        if not isinstance(out, PlanFailure):
            assert soc(check(rm, starts, goals, out, "stay")) >= best


def test_coupled_five_robots_small_grid() -> None:
    rm = grid(4, 4, blocked=[(1, 1), (2, 2)])
    starts, goals = random_instance(rm, 5, 7)
    paths = check(
        rm, starts, goals, plan_coupled(rm, starts, goals, "stay", time_limit_s=10.0), "stay"
    )
    lower = sum(rm.dist(s, g) for s, g in zip(starts, goals, strict=True))
    assert soc(paths) >= lower


def test_coupled_exit_protocol() -> None:
    # robot 1 starts on its goal in robot 0's way: under "exit" it leaves at once
    rm = Roadmap.from_edges([(x, 0) for x in range(3)], [(0, 1), (1, 2)], directed=False)
    paths = check(
        rm, (0, 1), (2, 1), plan_coupled(rm, (0, 1), (2, 1), "exit", time_limit_s=5.0), "exit"
    )
    assert paths == [[0, 1, 2], [1]]
    # shared goals are fine when robots leave
    paths = check(
        rm, (0, 2), (1, 1), plan_coupled(rm, (0, 2), (1, 1), "exit", time_limit_s=5.0), "exit"
    )
    assert sorted(soc([p]) for p in paths) == [1, 2]


def test_coupled_limits() -> None:
    rm = grid(4, 4)
    starts, goals = (0, 3, 12, 15, 5, 10), (15, 12, 3, 0, 10, 5)
    ticks = iter(itertools.count())
    out = plan_coupled(
        rm, starts, goals, "stay", time_limit_s=0.5, clock=lambda: float(next(ticks))
    )
    assert isinstance(out, PlanFailure) and out.reason == "timed out"
    out = plan_coupled(rm, starts, goals, "stay", time_limit_s=60.0, max_nodes=50)
    assert isinstance(out, PlanFailure) and out.reason == "node limit"


# ---------------------------------------------------------------------------------------------
# prioritised planning


@pytest.mark.parametrize("on_arrival", ["stay", "exit"])
@pytest.mark.parametrize("order", ["id", "longest-first"])
@pytest.mark.parametrize("seed", range(3))
def test_prioritized_plans_are_valid(seed: int, order: Order, on_arrival: OnArrival) -> None:
    rm = grid(8, 8, blocked=[(3, y) for y in range(2, 6)])
    starts, goals = random_instance(rm, 12, 300 + seed)
    out = plan_prioritized(rm, starts, goals, on_arrival, time_limit_s=5.0, order=order)
    if isinstance(out, PlanFailure):  # allowed (incomplete), but it must name the robot
        assert out.robot is not None
        return
    paths = check(rm, starts, goals, out, on_arrival)
    assert all(len(p) - 1 >= rm.dist(p[0], p[-1]) for p in paths)


def best_time_around(
    rm: Roadmap, path0: list[int], start: int, goal: int, on_arrival: OnArrival
) -> int | None:
    """The earliest cycle at which a robot from ``start`` can finish at ``goal`` while robot 0
    follows ``path0``: a breadth-first search over the cycles, written for this test."""

    def at(t: int) -> int | None:
        if t < len(path0):
            return path0[t]
        return path0[-1] if on_arrival == "stay" else None

    horizon = len(path0) + rm.n + 1
    frontier = {start} if at(0) != start else set()
    for t in range(horizon + 1):
        if goal in frontier and (
            on_arrival == "exit" or all(at(u) != goal for u in range(t, horizon + 1))
        ):
            return t
        nxt = set()
        for v in frontier:
            for w in (v, *rm.succ[v]):
                if at(t + 1) == w or (w != v and at(t) == w and at(t + 1) == v):
                    continue
                nxt.add(w)
        frontier = nxt
    return None


@pytest.mark.parametrize("on_arrival", ["stay", "exit"])
@pytest.mark.parametrize("seed", range(24))
def test_prioritized_second_robot_is_optimal_around_the_first(
    seed: int, on_arrival: OnArrival
) -> None:
    # small, crowded roadmaps, so that the second robot is often delayed and sometimes stuck
    rm = [grid(3, 2), grid(3, 3, blocked=[(1, 1)]), fig2c(2)[0]][seed % 3]
    starts, goals = random_instance(rm, 2, 400 + seed)
    if on_arrival == "stay" and goals[0] == goals[1]:
        return
    out = plan_prioritized(rm, starts, goals, on_arrival, time_limit_s=5.0)
    alone = plan_prioritized(rm, starts[:1], goals[:1], on_arrival, time_limit_s=5.0)
    assert not isinstance(alone, PlanFailure)
    path0 = alone[0]
    assert len(path0) - 1 == rm.dist(starts[0], goals[0])
    best = best_time_around(rm, path0, starts[1], goals[1], on_arrival)
    if best is None:
        assert isinstance(out, PlanFailure) and out.robot == 1
    else:
        paths = check(rm, starts, goals, out, on_arrival)
        assert paths[0] == path0 and len(paths[1]) - 1 == best


def test_prioritized_first_robot_takes_a_shortest_path() -> None:
    rm = grid(5, 5)
    starts, goals = (0, 24), (24, 0)
    paths = check(
        rm, starts, goals, plan_prioritized(rm, starts, goals, "stay", time_limit_s=5.0), "stay"
    )
    assert len(paths[0]) - 1 == rm.dist(0, 24)


def test_prioritized_longest_first_order() -> None:
    # a 5 x 2 grid (0..4 / 5..9): robot 0 steps up from 7 to its goal 2, in the middle of
    # robot 1's row; whoever is planned first keeps its shortest path
    rm = grid(5, 2)
    starts, goals = (7, 0), (2, 4)
    by_id = check(
        rm, starts, goals, plan_prioritized(rm, starts, goals, "stay", time_limit_s=5.0), "stay"
    )
    assert len(by_id[0]) - 1 == 1 and len(by_id[1]) - 1 > 4  # robot 1 goes round robot 0
    longest = plan_prioritized(rm, starts, goals, "stay", time_limit_s=5.0, order="longest-first")
    longest = check(rm, starts, goals, longest, "stay")
    assert len(longest[1]) - 1 == 4
    # robot 0 settles on vertex 2 only after robot 1 passed it (cycle 2)
    assert longest[1][2] == 2 and len(longest[0]) - 1 == 3


def test_prioritized_later_robot_steps_off_its_goal_and_back() -> None:
    # robot 1 stands on its goal (vertex 1) in robot 0's corridor; the pocket 3 lets it dodge.
    # Under "stay" it may only settle after robot 0's last visit of vertex 1.
    rm = Roadmap.from_edges([(0, 0), (1, 0), (2, 0), (1, 1)], [(0, 1), (1, 2), (1, 3)],
                            directed=False)  # fmt: skip
    paths = check(
        rm, (0, 1), (2, 1), plan_prioritized(rm, (0, 1), (2, 1), "stay", time_limit_s=5.0), "stay"
    )
    assert paths == [[0, 1, 2], [1, 3, 1]]
    # under "exit" robot 1 is done at cycle 0 and leaves
    paths = check(
        rm, (0, 1), (2, 1), plan_prioritized(rm, (0, 1), (2, 1), "exit", time_limit_s=5.0), "exit"
    )
    assert paths == [[0, 1, 2], [1]]


def test_prioritized_later_robot_routes_around_a_parked_one() -> None:
    # robot 0 parks on the middle of the bottom row; robot 1 crosses that row after it parked
    rm = grid(3, 2)  # 0 1 2 / 3 4 5
    paths = check(
        rm, (0, 3), (1, 5), plan_prioritized(rm, (0, 3), (1, 5), "stay", time_limit_s=5.0), "stay"
    )
    assert paths[0] == [0, 1]
    assert 1 not in paths[1][1:]


def test_prioritized_robot_settles_after_earlier_robots_passed() -> None:
    # robot 1 (planned first under longest-first) crosses vertex 2 at cycle 2; robot 0's goal
    # is vertex 2, so robot 0 must settle there only afterwards
    rm = grid(5, 1)
    starts, goals = (1, 4), (2, 0)
    out = plan_prioritized(rm, starts, goals, "stay", time_limit_s=5.0, order="longest-first")
    # robot 0 is in robot 1's only way: the line has no room to dodge, so this must fail
    assert isinstance(out, PlanFailure) and out.robot == 0
    rm = grid(5, 2)  # with a second row robot 0 dodges and returns after robot 1 passed
    starts, goals = (1, 4), (2, 0)
    out = plan_prioritized(rm, starts, goals, "stay", time_limit_s=5.0, order="longest-first")
    paths = check(rm, starts, goals, out, "stay")
    t_pass = paths[1].index(2)
    assert len(paths[0]) - 1 > t_pass


def test_directed_roadmap() -> None:
    # a one-way ring 0 -> 1 -> 2 -> 3 -> 0: robots may only go round one way
    rm = Roadmap.from_edges([(0, 0), (1, 0), (1, 1), (0, 1)], [(0, 1), (1, 2), (2, 3), (3, 0)],
                            directed=True)  # fmt: skip
    starts, goals = (0, 2), (3, 1)
    for plan in (plan_prioritized, plan_coupled):
        paths = check(rm, starts, goals, plan(rm, starts, goals, "stay", time_limit_s=5.0), "stay")
        assert soc(paths) >= rm.dist(0, 3) + rm.dist(2, 1)


def test_failures_and_bad_instances() -> None:
    rm = Roadmap.from_edges([(0, 0), (1, 0), (2, 0)], [(0, 1), (1, 2)], directed=True)
    for plan in (plan_prioritized, plan_coupled):
        out = plan(rm, (2,), (0,), "stay", time_limit_s=1.0)
        assert isinstance(out, PlanFailure) and out.reason == "no path" and out.robot == 0
        out = plan(rm, (0, 1), (2, 2), "stay", time_limit_s=1.0)
        assert isinstance(out, PlanFailure) and out.reason == "shared goal" and out.robot == 1
        with pytest.raises(ValueError, match="share the start"):
            plan(rm, (0, 0), (1, 2), "stay", time_limit_s=1.0)
        with pytest.raises(ValueError, match="on_arrival"):
            plan(rm, (0,), (1,), "leave", time_limit_s=1.0)  # type: ignore[arg-type]
        with pytest.raises(ValueError, match="outside"):
            plan(rm, (0,), (7,), "stay", time_limit_s=1.0)
    # shared goals are fine when robots leave
    out = plan_prioritized(rm, (0, 1), (2, 2), "exit", time_limit_s=1.0)
    check(rm, (0, 1), (2, 2), out, "exit")


def test_prioritized_limits() -> None:
    rm = grid(6, 6)
    starts, goals = random_instance(rm, 6, 5)
    out = plan_prioritized(rm, starts, goals, "stay", time_limit_s=5.0, max_expansions=3)
    assert isinstance(out, PlanFailure) and out.reason == "expansion limit"
    ticks = iter(itertools.count())
    out = plan_prioritized(
        rm,
        starts,
        goals,
        "stay",
        time_limit_s=0.5,
        max_expansions=10**6,
        clock=lambda: float(next(ticks)),
    )
    assert isinstance(out, PlanFailure) and out.reason == "timed out"
