"""The sensor network: layouts, nearest-node partition, neighbours, local neighbourhood graphs
(network-guided planning, navigate.md "Problem").

Every vertex belongs to the Euclidean-nearest node (ties: lower node id); two nodes are
neighbours when an edge of the roadmap joins their subgraphs; ``LNG(n)`` is the union of ``n``'s
subgraph and its neighbours'. A *leaf* of ``LNG(n)`` is one of its vertices with an edge leaving
the LNG. Everything here is computed offline, before a run.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np
import numpy.typing as npt
from scipy.sparse import csr_matrix
from scipy.sparse.csgraph import breadth_first_order

from netguide.nodes.roadmap import Roadmap

NodeId = int


def lattice_shape(count: int) -> tuple[int, int]:
    """Rows and columns of the most nearly square lattice with ``count`` nodes."""
    if count < 1:
        raise ValueError(f"sensors.count must be at least 1, got {count}")
    best = (1, count)
    for rows in range(1, int(math.isqrt(count)) + 1):
        if count % rows == 0:
            best = (rows, count // rows)
    return best


def lattice_layout(roadmap: Roadmap, count: int) -> npt.NDArray[np.float64]:
    """An equally spaced lattice of ``count`` nodes over the roadmap's bounding box: each node at
    the centre of its cell of a ``rows x cols`` division (the wider side gets more columns)."""
    rows, cols = lattice_shape(count)
    lo = roadmap.xy.min(axis=0)
    hi = roadmap.xy.max(axis=0)
    span = hi - lo
    if span[1] > span[0]:
        rows, cols = cols, rows
    out = np.empty((count, 2), dtype=np.float64)
    k = 0
    for r in range(rows):
        for c in range(cols):
            out[k, 0] = lo[0] + (c + 0.5) * span[0] / cols
            out[k, 1] = lo[1] + (r + 0.5) * span[1] / rows
            k += 1
    return out


class DisconnectedNetwork(ValueError):
    """The neighbour graph of the sensor nodes is not connected."""


def _reachable(nbr: Sequence[set[int]], source: int) -> set[int]:
    """The nodes of the neighbour graph ``nbr`` (symmetric) that ``source`` reaches."""
    pairs = [(a, b) for a, bs in enumerate(nbr) for b in bs]
    rows = np.asarray([a for a, _ in pairs], dtype=np.int64)
    cols = np.asarray([b for _, b in pairs], dtype=np.int64)
    graph = csr_matrix((np.ones(len(pairs), dtype=np.int8), (rows, cols)), shape=(len(nbr),) * 2)
    order = breadth_first_order(graph, source, directed=False, return_predecessors=False)
    return {int(n) for n in order}


def _neighbour_sets(roadmap: Roadmap, owner: npt.NDArray[np.int32], m: int) -> list[set[int]]:
    """Node ``a`` and ``b`` are neighbours when a roadmap edge joins their subgraphs."""
    nbr: list[set[int]] = [set() for _ in range(m)]
    for u, vs in enumerate(roadmap.succ):
        for v in vs:
            a, b = int(owner[u]), int(owner[v])
            if a != b:
                nbr[a].add(b)
                nbr[b].add(a)
    return nbr


@dataclass(frozen=True, eq=False)
class SensorNetwork:
    """A static sensor network over a roadmap.

    ``owner[v]`` is the node owning vertex ``v``; ``vertices[n]`` node ``n``'s subgraph (sorted);
    ``neighbours[n]`` the neighbour nodes (sorted); ``lng[n]`` the LNG's vertex set and
    ``leaves[n]`` its leaves (sorted). Nodes whose subgraph is empty are kept (they own nothing
    and have no neighbours through edges) only if the neighbour graph stays connected without
    them; otherwise construction fails.
    """

    positions: npt.NDArray[np.float64]
    owner: npt.NDArray[np.int32]
    vertices: tuple[tuple[int, ...], ...]
    neighbours: tuple[tuple[int, ...], ...]
    lng: tuple[frozenset[int], ...]
    leaves: tuple[tuple[int, ...], ...]

    @property
    def m(self) -> int:
        return len(self.vertices)

    @staticmethod
    def build(roadmap: Roadmap, positions: npt.NDArray[np.float64]) -> SensorNetwork:
        pos = np.asarray(positions, dtype=np.float64).reshape(-1, 2)
        m = len(pos)
        # nearest node, ties by lower id: argmin returns the first minimum
        d2 = ((roadmap.xy[:, None, :] - pos[None, :, :]) ** 2).sum(axis=2)
        owner = np.argmin(d2, axis=1).astype(np.int32)
        verts: list[list[int]] = [[] for _ in range(m)]
        for v, n in enumerate(owner):
            verts[int(n)].append(v)
        nbr = _neighbour_sets(roadmap, owner, m)
        occupied = [n for n in range(m) if verts[n]]
        empty = [n for n in range(m) if not verts[n]]
        if empty:
            shown = ", ".join(str(n) for n in empty[:5]) + (", ..." if len(empty) > 5 else "")
            raise DisconnectedNetwork(
                f"{len(empty)} sensor nodes ({shown}) own no roadmap vertex (too many sensors "
                "for this roadmap)"
            )
        seen = _reachable(nbr, occupied[0])
        if len(seen) != len(occupied):
            missing = sorted(set(occupied) - seen)
            raise DisconnectedNetwork(
                f"the sensor neighbour graph is not connected: nodes {missing} cannot reach node "
                f"{occupied[0]}"
            )
        return SensorNetwork.from_owner(roadmap, pos, owner)

    @staticmethod
    def from_owner(
        roadmap: Roadmap, positions: npt.NDArray[np.float64], owner: npt.NDArray[np.int32]
    ) -> SensorNetwork:
        """The network whose vertex owners are ``owner`` (a node may own nothing: a dead node
        after a re-partition, navigate.md "Node failover"); neighbours, LNGs and leaves follow
        from it."""
        m = len(positions)
        verts: list[list[int]] = [[] for _ in range(m)]
        for v, n in enumerate(owner):
            verts[int(n)].append(v)
        nbr = _neighbour_sets(roadmap, owner, m)
        lngs: list[frozenset[int]] = []
        leaves: list[tuple[int, ...]] = []
        for n in range(m):
            members = {n, *nbr[n]} if verts[n] else set()
            lng = frozenset(v for k in members for v in verts[k])
            lngs.append(lng)
            lv = sorted(v for v in lng if any(w not in lng for w in roadmap.succ[v]))
            leaves.append(tuple(lv))
        return SensorNetwork(
            positions=positions,
            owner=np.asarray(owner, dtype=np.int32),
            vertices=tuple(tuple(v) for v in verts),
            neighbours=tuple(tuple(sorted(s)) for s in nbr),
            lng=tuple(lngs),
            leaves=tuple(leaves),
        )

    def are_neighbours(self, a: int, b: int) -> bool:
        return b in self.neighbours[a]


def borders(
    roadmap: Roadmap, network: SensorNetwork, node: int
) -> tuple[dict[int, frozenset[int]], dict[int, frozenset[int]]]:
    """For each neighbour ``n`` of ``node``: ``node``'s vertices with a move to or from ``n``'s
    region, and ``n``'s vertices with a move to or from ``node``'s (the same pairs of
    vertices seen from either end, so each side computes what the other does)."""
    mine: dict[int, set[int]] = {n: set() for n in network.neighbours[node]}
    theirs: dict[int, set[int]] = {n: set() for n in network.neighbours[node]}
    owner = network.owner
    for v in network.vertices[node]:
        for x in (*roadmap.succ[v], *roadmap.pred[v]):
            o = int(owner[x])
            if o != node and o in mine:
                mine[o].add(int(v))
                theirs[o].add(int(x))
    return (
        {n: frozenset(vs) for n, vs in mine.items()},
        {n: frozenset(vs) for n, vs in theirs.items()},
    )
