"""The directed fine graph and its shortest paths (STP §3.3, Algorithm 2 lines 5-6: Dijkstra).

Nodes are the free fine cells (covered or not: robots may start anywhere free), arcs the
4-neighbour moves with their directional costs. Distances come from
``scipy.sparse.csgraph.dijkstra`` on the directed CSR matrix.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
import numpy.typing as npt
from scipy.sparse import csr_matrix
from scipy.sparse.csgraph import dijkstra

from netguide.patrol.area.errors import InfeasibleError
from netguide.patrol.area.grid import Cell, CostLayers, Grid


@dataclass(frozen=True)
class FineGraph:
    grid: Grid
    costs: CostLayers
    cells: tuple[Cell, ...] = field(init=False)
    index: dict[Cell, int] = field(init=False, repr=False)
    matrix: csr_matrix = field(init=False, repr=False)

    def __post_init__(self) -> None:
        cells = tuple(self.grid.free_cells())
        index = {c: i for i, c in enumerate(cells)}
        rows, cols, data = [], [], []
        for c in cells:
            for _, v in self.grid.neighbours(c):
                rows.append(index[c])
                cols.append(index[v])
                data.append(self.costs.cost(c, v))
        n = len(cells)
        matrix = csr_matrix((data, (rows, cols)), shape=(n, n))
        object.__setattr__(self, "cells", cells)
        object.__setattr__(self, "index", index)
        object.__setattr__(self, "matrix", matrix)

    def node(self, c: Cell) -> int:
        try:
            return self.index[c]
        except KeyError:
            raise InfeasibleError(f"cell {list(c)} is not a free cell of the map") from None

    def distances_from(self, sources: list[Cell]) -> npt.NDArray[np.float64]:
        """``d[i, j]``: least cost from ``sources[i]`` to ``cells[j]`` (inf if unreachable)."""
        idx = [self.node(c) for c in sources]
        if not idx:
            return np.zeros((0, len(self.cells)))
        out = dijkstra(self.matrix, directed=True, indices=idx)
        return np.atleast_2d(np.asarray(out, dtype=float))

    def successors(self, c: Cell) -> list[tuple[Cell, float]]:
        return [(v, self.costs.cost(c, v)) for _, v in self.grid.neighbours(c)]

    def shortest_path(self, source: Cell, target: Cell) -> list[Cell]:
        """One least-cost path ``source .. target`` (inclusive)."""
        dist, pred = dijkstra(
            self.matrix, directed=True, indices=self.node(source), return_predecessors=True
        )
        t = self.node(target)
        if not np.isfinite(dist[t]):
            raise InfeasibleError(f"cell {list(target)} cannot be reached from {list(source)}")
        path = [t]
        while path[-1] != self.node(source):
            path.append(int(pred[path[-1]]))
        return [self.cells[i] for i in reversed(path)]

    def distances_to(self, target: Cell) -> npt.NDArray[np.float64]:
        """``d[j]``: least cost from ``cells[j]`` to ``target`` (Dijkstra on reversed arcs)."""
        out = dijkstra(self.matrix.T.tocsr(), directed=True, indices=self.node(target))
        return np.asarray(out, dtype=float)
