"""Bottleneck assignment and Initialization against brute force over all permutations."""

from __future__ import annotations

import itertools

import networkx as nx
import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from netguide.patrol.area.blocks import build_block_graph
from netguide.patrol.area.bottleneck import bottleneck_assignment
from netguide.patrol.area.errors import InfeasibleError
from netguide.patrol.area.finegraph import FineGraph
from netguide.patrol.area.grid import CostLayers, grid_from_array
from netguide.patrol.area.initialization import initialize, rotation_count
from netguide.patrol.area.stc import generate_cycle


def brute(cost):
    k = len(cost)
    best = None
    for perm in itertools.permutations(range(k)):
        vals = [cost[r][perm[r]] for r in range(k)]
        key = (max(vals), sum(vals))
        if best is None or key < best:
            best = key
    return best


@settings(max_examples=150, deadline=None)
@given(
    st.integers(1, 6).flatmap(
        lambda k: st.lists(
            st.lists(st.integers(0, 12), min_size=k, max_size=k), min_size=k, max_size=k
        )
    )
)
def test_bottleneck_matches_all_permutations(cost):
    a = bottleneck_assignment(np.array(cost, dtype=float))
    b, s = brute(cost)
    assert a.bottleneck == b
    assert a.total == pytest.approx(s)
    assert sorted(a.columns) == list(range(len(cost)))
    vals = [cost[r][a.columns[r]] for r in range(len(cost))]
    assert max(vals) == b and sum(vals) == pytest.approx(s)


def test_bottleneck_many_robots_no_overflow():
    # the seed's PMPM weights |V|^rank overflow here; the exact method does not care
    rng = np.random.default_rng(0)
    cost = rng.uniform(0, 1000, (60, 60))
    a = bottleneck_assignment(cost)
    assert a.bottleneck <= cost.max(axis=0).min() + 1e9
    assert sorted(a.columns) == list(range(60))


def test_unreachable_target_is_an_error():
    with pytest.raises(InfeasibleError):
        bottleneck_assignment(np.array([[1.0, np.inf], [2.0, np.inf]]))


def _nx_distances(grid, costs, source):
    g = nx.DiGraph()
    for c in grid.free_cells():
        for _, v in grid.neighbours(c):
            g.add_edge(c, v, weight=costs.cost(c, v))
    return nx.single_source_dijkstra_path_length(g, source)


@pytest.mark.parametrize("seed", range(4))
def test_initialization_matches_brute_force(seed):
    rng = np.random.default_rng(seed)
    shape = (6, 6)
    free = np.ones(shape, bool)
    free[0, 5] = False  # a free-cell layout that is not all blocks
    grid = grid_from_array(free)
    costs = CostLayers(*[rng.integers(1, 4, shape).astype(float) for _ in range(4)])
    cycle = generate_cycle(build_block_graph(grid, component="largest"), costs).cycle
    cells = grid.free_cells()
    k = int(rng.integers(1, 5))
    robots = [cells[i] for i in rng.choice(len(cells), k, replace=False)]
    bw = [1.0, 0.5, 1.0, 2.0][seed]
    init = initialize(FineGraph(grid, costs), cycle, robots, bw)
    # brute force: every rotation, every permutation, distances from networkx
    dists = [_nx_distances(grid, costs, r) for r in robots]
    length = cycle.length
    best = None
    for m in range(rotation_count(length, k, bw)):
        pts = []
        for j in range(k):
            s = (m * bw + j * length / k) % length
            i = max(i for i, a in enumerate(cycle.arc) if a <= s + 1e-12)
            pts.append((cycle.cells[i], s - cycle.arc[i]))
        cost = [[dists[r][p[0]] + p[1] for p in pts] for r in range(k)]
        key = brute(cost)
        if best is None or key < best:
            best = key
    assert init.bottleneck == pytest.approx(best[0])
    assert init.total == pytest.approx(best[1])
    assert max(init.travel) == pytest.approx(init.bottleneck)
    gaps = [(init.points[(j + 1) % k].arc - init.points[j].arc) % length for j in range(k)]
    assert gaps == pytest.approx([length / k if k > 1 else 0.0] * k)


def test_rotation_rule():
    assert rotation_count(64, 4, 1.0) == 16  # L/k a multiple of BW: the seed's L/(k BW)
    assert rotation_count(4096, 50, 1.0) == 82  # 81.92 rounds up: offsets 0, 1, ..., 81


def test_too_many_robots_and_shared_starts_are_errors():
    grid = grid_from_array(np.ones((4, 4), bool))
    costs = CostLayers(*[np.full((4, 4), v) for v in (2.0, 2.0, 20.0, 2.0)])
    cycle = generate_cycle(build_block_graph(grid), costs).cycle
    graph = FineGraph(grid, costs)
    with pytest.raises(InfeasibleError, match="too many"):
        initialize(graph, cycle, grid.free_cells()[:9])
    with pytest.raises(InfeasibleError, match="same cell"):
        initialize(graph, cycle, [(0, 0), (0, 0)])


def test_min_sum_assignment_matches_scipy_on_random_matrices() -> None:
    import numpy as np
    from scipy.optimize import linear_sum_assignment

    from netguide.patrol.area.bottleneck import min_sum_assignment
    from netguide.patrol.area.errors import InfeasibleError

    rng = np.random.default_rng(7)
    for trial in range(400):
        n = int(rng.integers(1, 10))
        cost = rng.integers(0, 6, size=(n, n)).astype(float)
        if trial % 3 == 0:
            cost[rng.random((n, n)) < 0.35] = np.inf
        try:
            rows, cols = linear_sum_assignment(cost)
            best: float | None = float(cost[rows, cols].sum())
        except ValueError:
            best = None
        if best is None:
            with pytest.raises(InfeasibleError):
                min_sum_assignment(cost)
            continue
        got = min_sum_assignment(cost)
        assert sorted(got.tolist()) == list(range(n))
        assert float(cost[np.arange(n), got].sum()) == pytest.approx(best)
