"""Coarse 2x2 blocks: approximate cell decomposition (STP, §3.2; MSTC, Hazon and Kaminka).

A coarse cell is a 2x2 block of fine cells; only fully free blocks are patrolled. With the
alignment ``offset = (ox, oy)`` block ``(bx, by)`` holds the fine cells
``(ox + 2bx + i, oy + 2by + j)`` for ``i, j`` in ``{0, 1}``. Free fine cells in partial blocks
are left out and counted. ``offset="auto"`` tries the four alignments and keeps the connected
one that covers most cells. A graph that is not connected is an error unless the caller asks
explicitly for its largest component (``component="largest"``); the coverage figures then
count the cells left out.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Literal, TypeAlias

from netguide.patrol.area.errors import DisconnectedBlockGraphError, EmptyBlockGraphError
from netguide.patrol.area.grid import Cell, Grid

Block: TypeAlias = tuple[int, int]
#: an undirected coarse edge, the smaller block first
BlockEdge: TypeAlias = tuple[Block, Block]


@dataclass(frozen=True)
class BlockGraph:
    """The fully free blocks, their 4-neighbour edges and the coverage figures."""

    blocks: tuple[Block, ...]
    edges: tuple[BlockEdge, ...]
    free_cells: int
    offset: Cell = (0, 0)

    @property
    def covered_cells(self) -> int:
        return 4 * len(self.blocks)

    @property
    def left_out(self) -> int:
        """Free fine cells that lie in partial blocks and are not patrolled."""
        return self.free_cells - self.covered_cells

    def fine_cells(self) -> list[Cell]:
        return [c for b in self.blocks for c in block_cells(b, self.offset)]


def block_cells(b: Block, offset: Cell = (0, 0)) -> tuple[Cell, Cell, Cell, Cell]:
    """The fine cells of block ``b``: top-left, top-right, bottom-right, bottom-left."""
    x, y = offset[0] + 2 * b[0], offset[1] + 2 * b[1]
    return (x, y), (x + 1, y), (x + 1, y + 1), (x, y + 1)


def block_of(c: Cell, offset: Cell = (0, 0)) -> Block:
    return (c[0] - offset[0]) // 2, (c[1] - offset[1]) // 2


Component = Literal["error", "largest"]


def build_block_graph(
    grid: Grid,
    source: str = "grid",
    offset: Cell | Literal["auto"] = (0, 0),
    component: Component = "error",
) -> BlockGraph:
    """Fully free blocks of ``grid`` and their adjacency; an error if empty or disconnected."""
    if offset != "auto":
        return _build(grid, source, offset, component)
    errors: list[DisconnectedBlockGraphError | EmptyBlockGraphError] = []
    found: list[BlockGraph] = []
    for off in ((0, 0), (1, 0), (0, 1), (1, 1)):
        try:
            found.append(_build(grid, source, off, component))
        except (DisconnectedBlockGraphError, EmptyBlockGraphError) as err:
            errors.append(err)
    if found:
        return max(found, key=lambda g: len(g.blocks))  # first offset wins ties
    raise errors[0]


def _build(grid: Grid, source: str, offset: Cell, component: Component) -> BlockGraph:
    blocks = []
    for by in range((grid.height - offset[1]) // 2):
        for bx in range((grid.width - offset[0]) // 2):
            if all(grid.is_free(c) for c in block_cells((bx, by), offset)):
                blocks.append((bx, by))
    free = int(grid.free.sum())
    if not blocks:
        raise EmptyBlockGraphError(
            f"{source}: no fully free 2x2 block ({free} free cells), nothing to patrol"
        )
    present = set(blocks)
    edges: list[BlockEdge] = []
    for b in blocks:
        for nb in ((b[0] + 1, b[1]), (b[0], b[1] + 1)):
            if nb in present:
                edges.append((b, nb))
    roots = _components(blocks, edges)
    sizes: dict[Block, int] = {}
    for r in roots.values():
        sizes[r] = sizes.get(r, 0) + 1
    if len(sizes) > 1:
        if component == "error":
            raise DisconnectedBlockGraphError(
                f"{source}: the {len(blocks)} free 2x2 blocks (offset {offset}) form "
                f"{len(sizes)} separate areas; patrol needs one connected area"
            )
        keep = max(sizes, key=lambda r: (sizes[r], -blocks.index(r)))
        blocks = [b for b in blocks if roots[b] == keep]
        edges = [e for e in edges if roots[e[0]] == keep]
    return BlockGraph(tuple(blocks), tuple(edges), free, offset)


def find_root(parent: dict[Block, Block], b: Block) -> Block:
    """The root of ``b``'s set in the union-find forest ``parent`` (with path halving)."""
    while parent[b] != b:
        parent[b] = parent[parent[b]]
        b = parent[b]
    return b


def _components(blocks: list[Block], edges: list[BlockEdge]) -> dict[Block, Block]:
    parent = {b: b for b in blocks}
    for u, v in edges:
        parent[find_root(parent, u)] = find_root(parent, v)
    return {b: find_root(parent, b) for b in blocks}
