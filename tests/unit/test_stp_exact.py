"""``--exact`` (CP-SAT circuit) against exhaustive search of all Hamiltonian cycles."""

from __future__ import annotations

from functools import cache

import numpy as np
import pytest

from netguide.patrol.area.blocks import build_block_graph
from netguide.patrol.area.exact import exact_cycle
from netguide.patrol.area.grid import CostLayers, grid_from_array
from netguide.patrol.area.stc import generate_cycle


def hamiltonian_cycles(free: np.ndarray) -> list[tuple[int, ...]]:
    """Every directed Hamiltonian cycle of the free cells' grid graph, from the first cell.

    Depth-first search over bitmasks, pruning a branch as soon as some unvisited cell has fewer
    than two neighbours it could still be entered from and left to.
    """
    cells = [(x, y) for y in range(free.shape[0]) for x in range(free.shape[1]) if free[y, x]]
    idx = {c: i for i, c in enumerate(cells)}
    n = len(cells)
    nbr = [0] * n
    for (x, y), i in idx.items():
        for v in ((x + 1, y), (x - 1, y), (x, y + 1), (x, y - 1)):
            if v in idx:
                nbr[i] |= 1 << idx[v]
    full = (1 << n) - 1
    out: list[tuple[int, ...]] = []
    path = [0]

    def feasible(visited: int, head: int) -> bool:
        rem = full & ~visited
        avail = rem | (1 << head) | 1
        if not nbr[0] & (rem | (1 << head)):
            return False
        m = rem
        while m:
            b = m & -m
            m ^= b
            if (nbr[b.bit_length() - 1] & avail).bit_count() < 2:
                return False
        return True

    def dfs(head: int, visited: int) -> None:
        if visited == full:
            if nbr[head] & 1:
                out.append(tuple(path))
            return
        m = nbr[head] & ~visited
        while m:
            b = m & -m
            m ^= b
            v = b.bit_length() - 1
            nv = visited | b
            if feasible(nv, v):
                path.append(v)
                dfs(v, nv)
                path.pop()

    dfs(0, 1)
    return out


@cache
def _cycles_for(shape: tuple[int, int], holes: tuple[tuple[int, int], ...]):
    free = _free(shape, holes)
    cells = [(x, y) for y in range(shape[0]) for x in range(shape[1]) if free[y, x]]
    return cells, hamiltonian_cycles(free)


def _free(shape, holes):
    free = np.ones(shape, bool)
    for bx, by in holes:
        free[2 * by : 2 * by + 2, 2 * bx : 2 * bx + 2] = False
    return free


@pytest.mark.parametrize(
    ("shape", "count"), [((4, 4), 6), ((4, 6), 37), ((6, 6), 1072), ((4, 8), 236)]
)
def test_hamiltonian_cycle_counts(shape, count):
    _, cycles = _cycles_for(shape, ())
    assert len(cycles) == 2 * count  # each cycle once per direction


def brute_force_min(shape, holes, costs):
    cells, cycles = _cycles_for(shape, holes)
    best = np.inf
    for cyc in cycles:
        total = 0.0
        for a, b in zip(cyc, cyc[1:] + cyc[:1], strict=True):
            total += costs.cost(cells[a], cells[b])
        best = min(best, total)
    return best


CASES = [
    ((4, 4), ()),
    ((4, 6), ()),
    ((6, 4), ()),
    ((6, 6), ()),
    ((6, 6), ((1, 1),)),
    ((6, 6), ((2, 0),)),
    ((4, 8), ()),
    ((8, 4), ((1, 1),)),
]


@pytest.mark.parametrize("case", range(len(CASES)))
def test_exact_matches_exhaustive_search(case):
    shape, holes = CASES[case]
    rng = np.random.default_rng(100 + case)
    costs = CostLayers(*[rng.integers(1, 6, shape).astype(float) for _ in range(4)])
    graph = build_block_graph(grid_from_array(_free(shape, holes)))
    stc = generate_cycle(graph, costs)
    result = exact_cycle(graph, costs, stc.cycle, time_limit=20, workers=1)
    best = brute_force_min(shape, holes, costs)
    assert result.optimal
    assert result.cycle.length == pytest.approx(best)
    assert result.lower_bound == pytest.approx(best)
    assert result.gap == 0.0
    assert stc.cycle.length >= best - 1e-9


def test_exact_with_fractional_costs_keeps_a_valid_bound():
    shape = (4, 6)
    rng = np.random.default_rng(7)
    costs = CostLayers(*[rng.uniform(0.5, 2.0, shape) for _ in range(4)])
    graph = build_block_graph(grid_from_array(np.ones(shape, bool)))
    result = exact_cycle(graph, costs, generate_cycle(graph, costs).cycle, time_limit=10)
    best = brute_force_min(shape, (), costs)
    assert result.lower_bound <= best + 1e-9
    assert result.cycle.length == pytest.approx(best, abs=0.01)
