"""Roadmaps: the graph the robots move on (network-guided planning, navigate.md "Problem").

A roadmap has vertices ``0 .. n-1`` with plane positions ``(x, y)`` and edges that each take one
cycle to traverse; edges may be directed (one-way streets). Shortest-path distances come from
breadth-first search on the reversed graph (every edge costs one cycle), computed in C by
``scipy.sparse.csgraph`` and cached per target: a per-goal distance table is exact and cheaper
than A* once several agents share a goal or a node asks for the same leaf every cycle.
"""

from __future__ import annotations

from collections.abc import Iterable, Sequence
from dataclasses import dataclass, field
from typing import TypeAlias

import numpy as np
import numpy.typing as npt
from scipy.sparse import csr_matrix
from scipy.sparse.csgraph import shortest_path

Vertex: TypeAlias = int

#: distance used for "unreachable" in integer distance tables
UNREACHABLE = np.iinfo(np.int32).max // 4
#: at most this many tables of :meth:`Roadmap.dist_round` kept
ROUND_KEPT = 1024


@dataclass(frozen=True, eq=False)
class Roadmap:
    """An immutable roadmap with adjacency lists in both directions.

    ``succ[v]`` are the vertices reachable from ``v`` in one move, ``pred[v]`` the vertices from
    which ``v`` is reachable in one move; both sorted, so every tie broken "by lower id" is
    reproducible. For an undirected roadmap ``succ == pred``.
    """

    xy: npt.NDArray[np.float64]
    succ: tuple[tuple[int, ...], ...]
    pred: tuple[tuple[int, ...], ...]
    directed: bool
    name: str = "roadmap"
    _dist: dict[int, npt.NDArray[np.int32]] = field(default_factory=dict, repr=False)
    _lanes: dict[tuple[int, int, float], npt.NDArray[np.float64]] = field(
        default_factory=dict, repr=False
    )
    _left: dict[tuple[int, int], npt.NDArray[np.bool_]] = field(default_factory=dict, repr=False)
    _round: dict[tuple[int, int], npt.NDArray[np.int32]] = field(default_factory=dict, repr=False)

    @staticmethod
    def from_edges(
        xy: Sequence[tuple[float, float]] | npt.NDArray[np.float64],
        edges: Iterable[tuple[int, int]],
        *,
        directed: bool,
        name: str = "roadmap",
    ) -> Roadmap:
        pts = np.asarray(xy, dtype=np.float64).reshape(-1, 2)
        n = len(pts)
        succ: list[set[int]] = [set() for _ in range(n)]
        pred: list[set[int]] = [set() for _ in range(n)]
        for u, v in edges:
            if not (0 <= u < n and 0 <= v < n):
                raise ValueError(f"edge ({u}, {v}) names a vertex outside 0..{n - 1}")
            if u == v:
                continue
            succ[u].add(v)
            pred[v].add(u)
            if not directed:
                succ[v].add(u)
                pred[u].add(v)
        return Roadmap(
            xy=pts,
            succ=tuple(tuple(sorted(s)) for s in succ),
            pred=tuple(tuple(sorted(p)) for p in pred),
            directed=directed,
            name=name,
        )

    @property
    def n(self) -> int:
        return len(self.succ)

    def edges(self) -> list[tuple[int, int]]:
        """Every edge once: directed edges as given, undirected ones with ``u < v``."""
        out: list[tuple[int, int]] = []
        for u, vs in enumerate(self.succ):
            for v in vs:
                if self.directed or u < v:
                    out.append((u, v))
        return out

    @property
    def n_edges(self) -> int:
        return len(self.edges())

    def has_edge(self, u: int, v: int) -> bool:
        return v in self.succ[u]

    def _matrix(self, reverse: bool) -> csr_matrix:
        rows: list[int] = []
        cols: list[int] = []
        for u, vs in enumerate(self.succ):
            for v in vs:
                if reverse:
                    rows.append(v)
                    cols.append(u)
                else:
                    rows.append(u)
                    cols.append(v)
        data = np.ones(len(rows), dtype=np.float64)
        return csr_matrix((data, (rows, cols)), shape=(self.n, self.n))

    def dist_to(self, target: int) -> npt.NDArray[np.int32]:
        """``d[x]`` = the number of moves from ``x`` to ``target`` (``UNREACHABLE`` if none)."""
        d = self._dist.get(target)
        if d is None:
            self.precompute_dist_to([target])
            d = self._dist[target]
        return d

    def dist_round(self, target: int, avoid: int) -> npt.NDArray[np.int32]:
        """``d[x]`` = the number of moves from ``x`` to ``target`` that never enter ``avoid``
        (``UNREACHABLE`` if none; cached)."""
        key = (target, avoid)
        d = self._round.get(key)
        if d is None:
            if len(self._round) >= ROUND_KEPT:  # the keys come from reports: bounded
                self._round.clear()
            d = self.without((avoid,)).dist_to(target)
            self._round[key] = d
        return d

    def keep_right_left(self, start: int, goal: int) -> npt.NDArray[np.bool_]:
        """``left[x]``: ``x`` lies left of the line from ``start`` to ``goal`` (cached)."""
        key = (int(start), int(goal))
        hit = self._left.get(key)
        if hit is not None:
            return hit
        line = self.xy[goal] - self.xy[start]
        off = self.xy - self.xy[start]
        out = np.asarray((line[0] * off[:, 1] - line[1] * off[:, 0]) > 0.0)
        out.setflags(write=False)
        self._left[key] = out
        return out

    def keep_right_dist(self, start: int, goal: int, weight: float) -> npt.NDArray[np.float64]:
        """``W[x]``: the distance from ``x`` to ``goal`` when entering a vertex left of the line
        from ``start`` to ``goal`` costs ``1 + weight`` moves instead of 1 (Dijkstra, cached per
        ``(start, goal, weight)``; ``inf`` where ``goal`` is unreachable). ``W`` decreases along
        its own shortest paths, so a robot led by it cannot circle."""
        key = (int(start), int(goal), float(weight))
        hit = self._lanes.get(key)
        if hit is not None:
            return hit
        enter = 1.0 + weight * self.keep_right_left(start, goal).astype(np.float64)
        rev = self._matrix(reverse=True)
        rows = np.repeat(np.arange(self.n), np.diff(rev.indptr))
        rev = csr_matrix((enter[rows], rev.indices, rev.indptr), shape=rev.shape)
        out = np.asarray(shortest_path(rev, directed=True, indices=int(goal)), dtype=np.float64)
        out.setflags(write=False)
        self._lanes[key] = out
        return out

    def dist_table(self, targets: Sequence[int]) -> npt.NDArray[np.int32]:
        """Row ``i`` is :meth:`dist_to` of ``targets[i]`` (shape ``(len(targets), n)``)."""
        if not targets:
            return np.zeros((0, self.n), dtype=np.int32)
        self.precompute_dist_to(targets)
        return np.vstack([self.dist_to(v) for v in targets])

    def precompute_dist_to(self, targets: Iterable[int]) -> None:
        """Fill the distance cache for many targets in one call into the C breadth-first search."""
        todo = sorted({int(t) for t in targets} - set(self._dist))
        if not todo:
            return
        rev = self._matrix(reverse=True)
        raw = shortest_path(rev, directed=True, unweighted=True, indices=todo)
        raw = np.atleast_2d(raw)
        for t, row in zip(todo, raw, strict=True):
            out = np.where(np.isfinite(row), row, UNREACHABLE).astype(np.int32)
            out.setflags(write=False)
            self._dist[t] = out

    def without(self, blocked: Iterable[int]) -> Roadmap:
        """The same vertices with no edge into or out of ``blocked`` (obstacles): distances on
        it go round them."""
        out = set(blocked)
        succ = tuple(
            () if u in out else tuple(v for v in vs if v not in out)
            for u, vs in enumerate(self.succ)
        )
        pred = tuple(
            () if u in out else tuple(v for v in vs if v not in out)
            for u, vs in enumerate(self.pred)
        )
        return Roadmap(xy=self.xy, succ=succ, pred=pred, directed=self.directed, name=self.name)

    def dist(self, source: int, target: int) -> int:
        return int(self.dist_to(target)[source])

    def shortest_path(self, source: int, target: int) -> list[int]:
        """A shortest path ``[source, ..., target]``: at each step the successor one move closer,
        the lowest id among equals. Raises ``ValueError`` if ``target`` is unreachable."""
        d = self.dist_to(target)
        if d[source] >= UNREACHABLE:
            raise ValueError(f"vertex {target} is unreachable from vertex {source}")
        path = [source]
        cur = source
        while cur != target:
            cur = next(v for v in self.succ[cur] if d[v] == d[cur] - 1)
            path.append(cur)
        return path

    def is_strongly_connected(self) -> bool:
        if self.n == 0:
            return False
        if not self.directed:
            d = self.dist_to(0)
            return bool(np.all(d < UNREACHABLE))
        fwd = shortest_path(self._matrix(reverse=False), unweighted=True, indices=[0])
        back = self.dist_to(0)
        return bool(np.all(np.isfinite(fwd)) and np.all(back < UNREACHABLE))

    def to_node_link(self) -> dict[str, object]:
        """networkx node-link form of interfaces.md (``directed``, ``nodes``, ``edges``)."""
        return {
            "directed": self.directed,
            "multigraph": False,
            "graph": {"name": self.name},
            "nodes": [
                {"id": v, "x": float(self.xy[v, 0]), "y": float(self.xy[v, 1])}
                for v in range(self.n)
            ],
            "edges": [{"source": u, "target": v} for u, v in self.edges()],
        }
