"""Generate_Cycle: the minimal spanning-tree-coverage cycle (STP, §3.2, Algorithm 1, Assign_Opt).

In each world (CW, CCW) every fine move has one fixed direction. Without tree edges each block's
four cells form a loop of four *side* moves; a tree edge between blocks ``u`` and ``v`` replaces
the two side moves facing each other across their border (``c`` in ``u``, ``d`` in ``v``) by the
two crossing moves (``a`` from ``u`` to ``v``, ``b`` back), so

    cost(cycle) = Σ side costs of all blocks + Σ_{tree edges} w(u, v),  w = (a + b) − (c + d).

All spanning trees have the same number of edges, so Kruskal's minimum spanning tree under ``w``
(negative weights need no shift) gives the cheapest STC cycle of that world; both worlds are
tried and the cheaper kept. As area-patrol.md notes, this is the cheapest *STC* cycle, not
always the cheapest Hamiltonian cycle (the seed's Lemma 1 does not hold; see ``exact``).
"""

from __future__ import annotations

from collections.abc import Iterable
from dataclasses import dataclass

from netguide.patrol.area.blocks import (
    Block,
    BlockEdge,
    BlockGraph,
    block_cells,
    block_of,
    find_root,
)
from netguide.patrol.area.cycle import Cycle, World, make_cycle
from netguide.patrol.area.errors import DisconnectedBlockGraphError, STPError
from netguide.patrol.area.grid import Cell, CostLayers


def _side_target(p: Cell, offset: Cell) -> Cell:
    """The CW side move of fine cell ``p`` inside its block."""
    x, y = p
    px, py = (x - offset[0]) % 2, (y - offset[1]) % 2
    if px == 0 and py == 0:
        return x + 1, y  # top-left: east along the top
    if px == 1 and py == 0:
        return x, y + 1  # top-right: south along the right
    if px == 1:
        return x - 1, y  # bottom-right: west along the bottom
    return x, y - 1  # bottom-left: north along the left


def _cross_target(p: Cell, offset: Cell) -> Cell:
    """The CW crossing move that replaces ``p``'s side move when the block beyond is joined."""
    x, y = p
    px, py = (x - offset[0]) % 2, (y - offset[1]) % 2
    if px == 0 and py == 0:
        return x, y - 1  # into the block to the north
    if px == 1 and py == 0:
        return x + 1, y  # into the block to the east
    if px == 1:
        return x, y + 1  # into the block to the south
    return x - 1, y  # into the block to the west


def _facing_cells(edge: BlockEdge, offset: Cell) -> tuple[Cell, Cell]:
    """The two fine cells whose side moves face the border of ``edge`` (one per block)."""
    u, v = edge
    tl_u, tr_u, br_u, bl_u = block_cells(u, offset)
    tl_v, tr_v, br_v, bl_v = block_cells(v, offset)
    if v == (u[0] + 1, u[1]):  # v east of u
        return tr_u, bl_v
    if v == (u[0], u[1] + 1):  # v south of u
        return br_u, tl_v
    raise STPError(f"blocks {u} and {v} are not an east/south pair")


def edge_weight(edge: BlockEdge, costs: CostLayers, world: World, offset: Cell = (0, 0)) -> float:
    """Assign_Opt: ``w(u, v) = (a + b) − (c + d)`` in ``world``."""
    w = 0.0
    for p in _facing_cells(edge, offset):
        side, cross = _side_target(p, offset), _cross_target(p, offset)
        if world is World.CW:
            w += costs.cost(p, cross) - costs.cost(p, side)
        else:
            w += costs.cost(cross, p) - costs.cost(side, p)
    return w


def side_cost(
    blocks: Iterable[Block], costs: CostLayers, world: World, offset: Cell = (0, 0)
) -> float:
    """Σ of the four side moves of every block (the cycle cost before any tree edge)."""
    total = 0.0
    for b in blocks:
        for p in block_cells(b, offset):
            q = _side_target(p, offset)
            total += costs.cost(p, q) if world is World.CW else costs.cost(q, p)
    return total


def kruskal(nodes: Iterable[Block], weighted: list[tuple[float, BlockEdge]]) -> list[BlockEdge]:
    """Kruskal's minimum spanning tree (ties broken by the edge itself, so it is deterministic)."""
    parent = {n: n for n in nodes}
    tree: list[BlockEdge] = []
    for _, (u, v) in sorted(weighted):
        ru, rv = find_root(parent, u), find_root(parent, v)
        if ru != rv:
            parent[ru] = rv
            tree.append((u, v))
    if len(tree) != len(parent) - 1:
        raise DisconnectedBlockGraphError("block graph is not connected; no spanning tree")
    return tree


def stc_cells(
    blocks: tuple[Block, ...], tree: Iterable[BlockEdge], offset: Cell = (0, 0)
) -> list[Cell]:
    """The CW circumnavigation of ``tree``: every fine cell of ``blocks`` once, from the first
    block's top-left cell."""
    joined: set[tuple[Block, Block]] = set()
    for u, v in tree:
        joined.add((u, v))
        joined.add((v, u))
    start = block_cells(blocks[0], offset)[0]
    n = 4 * len(blocks)
    cells = [start]
    p = start
    for _ in range(n - 1):
        cross = _cross_target(p, offset)
        joins = (block_of(p, offset), block_of(cross, offset)) in joined
        p = cross if joins else _side_target(p, offset)
        cells.append(p)
    closing = _cross_target(p, offset)
    joins = (block_of(p, offset), block_of(closing, offset)) in joined
    last = closing if joins else _side_target(p, offset)
    if last != start or len(set(cells)) != n:
        raise STPError("the edges are not a spanning tree of the blocks")
    return cells


def stc_cycle(
    graph: BlockGraph, tree: Iterable[BlockEdge], costs: CostLayers, world: World
) -> Cycle:
    """The fine cycle around ``tree`` in ``world`` (CCW is the CW cycle reversed)."""
    cells = stc_cells(graph.blocks, tree, graph.offset)
    if world is World.CCW:
        cells = [cells[0], *reversed(cells[1:])]
    return make_cycle(cells, costs, world, "stc")


@dataclass(frozen=True)
class STCResult:
    """The cheaper world's cycle, its tree, and the cost of the best cycle in each world."""

    cycle: Cycle
    tree: tuple[BlockEdge, ...]
    world_lengths: dict[World, float]


def generate_cycle(graph: BlockGraph, costs: CostLayers) -> STCResult:
    """Generate_Cycle (Algorithm 1): the MST under Assign_Opt in each world, keep the cheaper."""
    candidates: list[tuple[float, int, World, list[BlockEdge]]] = []
    for rank, world in enumerate((World.CW, World.CCW)):
        weighted = [(edge_weight(e, costs, world, graph.offset), e) for e in graph.edges]
        tree = kruskal(graph.blocks, weighted)
        in_tree = set(tree)
        wsum = sum(w for w, e in weighted if e in in_tree)
        base = side_cost(graph.blocks, costs, world, graph.offset)
        candidates.append((base + wsum, rank, world, tree))
    lengths = {c[2]: c[0] for c in candidates}
    _, _, world, tree = min(candidates, key=lambda c: (c[0], c[1]))
    cycle = stc_cycle(graph, tree, costs, world)
    return STCResult(cycle, tuple(tree), lengths)
