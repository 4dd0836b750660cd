"""STC cycles (Generate_Cycle) against brute force over every spanning tree, both worlds."""

from __future__ import annotations

import itertools

import numpy as np
import pytest

from netguide.patrol.area.blocks import build_block_graph
from netguide.patrol.area.cycle import World, orientation
from netguide.patrol.area.errors import (
    DisconnectedBlockGraphError,
    EmptyBlockGraphError,
    GridError,
)
from netguide.patrol.area.grid import (
    CostLayers,
    costs_from_elevation,
    grid_from_array,
    load_costs_npz,
    parse_movingai_map,
    parse_text_grid,
    uniform_costs,
)
from netguide.patrol.area.stc import generate_cycle, stc_cycle


def random_costs(shape, seed, integer=False):
    rng = np.random.default_rng(seed)
    if integer:
        return CostLayers(*[rng.integers(1, 5, shape).astype(float) for _ in range(4)])
    return CostLayers(*[rng.uniform(0.5, 3.0, shape) for _ in range(4)])


def spanning_trees(nodes, edges):
    """Every spanning tree, by testing every (n − 1)-subset of the edges (small graphs only)."""
    n = len(nodes)
    for subset in itertools.combinations(edges, n - 1):
        parent = {v: v for v in nodes}

        def find(v, parent=parent):
            while parent[v] != v:
                v = parent[v]
            return v

        ok = True
        for u, v in subset:
            ru, rv = find(u), find(v)
            if ru == rv:
                ok = False
                break
            parent[ru] = rv
        if ok:
            yield subset


def check_hamiltonian(cells, grid, world):
    """Independent check: every covered cell once, 4-neighbour moves, closed."""
    assert len(set(cells)) == len(cells)
    for a, b in zip(cells, cells[1:] + cells[:1], strict=True):
        assert abs(a[0] - b[0]) + abs(a[1] - b[1]) == 1
        assert grid.is_free(a)
    assert orientation(cells) is world


def walk_cost(cells, costs):
    return sum(costs.cost(a, b) for a, b in zip(cells, cells[1:] + cells[:1], strict=True))


SHAPES = [
    (np.ones((4, 4), bool), None),
    (np.ones((4, 6), bool), None),
    (np.ones((6, 4), bool), None),
    (np.ones((6, 6), bool), None),
    (np.ones((4, 8), bool), None),
    (np.ones((6, 6), bool), (1, 1)),  # centre block blocked
    (np.ones((6, 6), bool), (0, 2)),
]


@pytest.mark.parametrize("shape_i", range(len(SHAPES)))
@pytest.mark.parametrize("seed", [0, 1])
def test_mst_is_cheapest_stc_cycle_in_each_world(shape_i, seed):
    free, hole = SHAPES[shape_i]
    free = free.copy()
    if hole is not None:
        free[2 * hole[1] : 2 * hole[1] + 2, 2 * hole[0] : 2 * hole[0] + 2] = False
    grid = grid_from_array(free)
    costs = random_costs(free.shape, seed + 10 * shape_i, integer=seed == 1)
    graph = build_block_graph(grid)
    result = generate_cycle(graph, costs)
    trees = list(spanning_trees(graph.blocks, graph.edges))
    for world in World:
        best = np.inf
        for tree in trees:
            cyc = stc_cycle(graph, tree, costs, world)
            check_hamiltonian(list(cyc.cells), grid, world)
            cost = walk_cost(list(cyc.cells), costs)
            assert cost == pytest.approx(cyc.length)
            best = min(best, cost)
        assert result.world_lengths[world] == pytest.approx(best)
    assert result.cycle.length == pytest.approx(min(result.world_lengths.values()))
    assert result.cycle.length == pytest.approx(walk_cost(list(result.cycle.cells), costs))
    check_hamiltonian(list(result.cycle.cells), grid, result.cycle.world)


def test_spanning_tree_counts_match_spec():
    # area-patrol.md: 4 STC cycles on 4x4, 15 on 4x6, 192 on 6x6
    for shape, count in (((4, 4), 4), ((4, 6), 15), ((6, 6), 192)):
        graph = build_block_graph(grid_from_array(np.ones(shape, bool)))
        assert len(list(spanning_trees(graph.blocks, graph.edges))) == count


def test_uniform_costs_cycle_length_is_cell_count():
    grid = grid_from_array(np.ones((8, 10), bool))
    result = generate_cycle(build_block_graph(grid), uniform_costs((8, 10)))
    assert result.cycle.length == 80
    assert len(result.cycle) == 80


def test_empty_and_disconnected_block_graphs_are_clear_errors():
    free = np.ones((4, 4), bool)
    free[1:3, :] = False
    with pytest.raises(EmptyBlockGraphError, match="no fully free 2x2 block"):
        build_block_graph(grid_from_array(free), "m.map")
    free = np.ones((2, 6), bool)
    free[:, 2:4] = False
    with pytest.raises(DisconnectedBlockGraphError, match="2 separate areas"):
        build_block_graph(grid_from_array(free), "m.map")
    graph = build_block_graph(grid_from_array(free), component="largest")
    assert graph.covered_cells == 4 and graph.left_out == 4


def test_auto_offset_and_coverage_figures():
    free = np.zeros((7, 7), bool)
    free[1:5, 1:5] = True
    free[5, 1] = True
    grid = grid_from_array(free)
    assert build_block_graph(grid, offset=(0, 0)).covered_cells == 4
    graph = build_block_graph(grid, offset="auto")
    assert graph.offset == (1, 1) and graph.covered_cells == 16 and graph.left_out == 1
    result = generate_cycle(graph, random_costs((7, 7), 3))
    check_hamiltonian(list(result.cycle.cells), grid, result.cycle.world)


def test_loaders(tmp_path):
    grid = parse_movingai_map("type octile\nheight 2\nwidth 3\nmap\n.@.\nG.T\n")
    assert grid.free.tolist() == [[True, False, True], [True, True, False]]
    with pytest.raises(GridError, match="expected 2 rows"):
        parse_movingai_map("type octile\nheight 2\nwidth 3\nmap\n...\n")
    with pytest.raises(GridError, match="unknown grid characters"):
        parse_text_grid("..x\n...\n")
    assert parse_text_grid("..#\n...\n").free.sum() == 5
    layers = uniform_costs((2, 3), 2.0).layers()
    np.savez(tmp_path / "c.npz", **layers)
    assert load_costs_npz(tmp_path / "c.npz", (2, 3)).cost((0, 0), (1, 0)) == 2.0
    with pytest.raises(GridError, match="shape"):
        load_costs_npz(tmp_path / "c.npz", (3, 3))
    np.savez(tmp_path / "bad.npz", north=np.ones((2, 3)))
    with pytest.raises(GridError, match="missing cost arrays"):
        load_costs_npz(tmp_path / "bad.npz", (2, 3))


def test_elevation_layers_are_slower_uphill():
    z = np.array([[0.0, 1.0, 2.0]])
    c = costs_from_elevation(z, uphill=2.0, downhill=0.5)
    assert c.cost((0, 0), (1, 0)) == pytest.approx(3.0)  # climb 1
    assert c.cost((1, 0), (0, 0)) == pytest.approx(0.5)  # descend 1
