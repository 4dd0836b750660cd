"""Collision-free transit to the start points: prioritized Safe Interval Path Planning.

Not from the seed (which leaves the transit to the robots). Robots are planned one at a time
(Silver's prioritized planning) with SIPP (Phillips and Likhachev, ICRA 2011) on the directed
fine graph with continuous move times: a robot occupies a cell from its arrival there until its
arrival at the next cell; a cell's *safe intervals* are the gaps between other robots' stays;
a move ``u -> v`` is allowed when the robot can stay in ``u`` until it reaches ``v`` and ``v``
is free from then on; swapping two robots across one edge at the same instant is refused.
Robots not planned yet hold their start cell, planned ones hold their goal for good. When an
order fails, other orders are tried (longest trip first, shortest first, then seeded shuffles).

:class:`TransitPlanner` is the interface a planner implements, so the network-guided planner
of the multi-process runtime can replace this one.
"""

from __future__ import annotations

import heapq
import math
import random
from collections.abc import Callable
from dataclasses import dataclass
from typing import Protocol

from netguide.patrol.area.errors import InfeasibleError
from netguide.patrol.area.finegraph import FineGraph
from netguide.patrol.area.grid import Cell

INF = math.inf
EPS = 1e-9

#: a timed path: ``(arrival time, cell)``; the robot stays on the last cell
TimedPath = list[tuple[float, Cell]]


@dataclass
class Stay:
    start: float
    end: float
    next_cell: Cell | None


class Reservations:
    """Stays of other robots per cell, kept sorted by start."""

    def __init__(self) -> None:
        self.stays: dict[Cell, list[Stay]] = {}

    def add(self, cell: Cell, start: float, end: float, next_cell: Cell | None = None) -> None:
        lst = self.stays.setdefault(cell, [])
        lst.append(Stay(start, end, next_cell))
        lst.sort(key=lambda s: s.start)

    def remove_forever(self, cell: Cell) -> None:
        lst = self.stays.get(cell, [])
        self.stays[cell] = [s for s in lst if not (s.start == 0.0 and s.end == INF)]

    def add_path(self, path: TimedPath, until: float = INF) -> None:
        for (t0, c0), (t1, c1) in zip(path, path[1:], strict=False):
            self.add(c0, t0, t1, c1)
        self.add(path[-1][1], path[-1][0], until)

    def safe_intervals(self, cell: Cell) -> list[tuple[float, float, Cell | None]]:
        """``(start, end, next cell of the stay that ended at start)`` gaps, in order."""
        out: list[tuple[float, float, Cell | None]] = []
        t: float = 0.0
        prev_next: Cell | None = None
        for s in self.stays.get(cell, []):
            if s.start > t + EPS:
                out.append((t, s.start, prev_next))
            if s.end > t:
                t = s.end
                prev_next = s.next_cell
        if t < INF:
            out.append((t, INF, prev_next))
        return out


GoalTest = Callable[[float, float], bool]


def sipp(
    graph: FineGraph,
    res: Reservations,
    start: Cell,
    goal: Cell,
    *,
    t0: float = 0.0,
    goal_ok: GoalTest | None = None,
    horizon: float = INF,
) -> TimedPath | None:
    """Earliest timed path ``start`` (at ``t0``) to ``goal`` avoiding ``res``.

    ``goal_ok(arrival, interval_end)`` accepts a goal arrival (default: the robot can stay
    there forever, ``interval_end == inf``).
    """
    ok: GoalTest = goal_ok or (lambda _a, end: end == INF)
    h = graph.distances_to(goal)
    hs = {c: float(h[i]) for i, c in enumerate(graph.cells)}
    if not math.isfinite(hs.get(start, INF)):
        return None
    intervals: dict[Cell, list[tuple[float, float, Cell | None]]] = {}

    def ivs(c: Cell) -> list[tuple[float, float, Cell | None]]:
        if c not in intervals:
            intervals[c] = res.safe_intervals(c)
        return intervals[c]

    first = [k for k, iv in enumerate(ivs(start)) if iv[0] <= t0 + EPS < iv[1] + EPS]
    if not first:
        return None
    key0 = (start, first[0])
    best: dict[tuple[Cell, int], float] = {key0: t0}
    parent: dict[tuple[Cell, int], tuple[Cell, int] | None] = {key0: None}
    heap: list[tuple[float, float, int, tuple[Cell, int]]] = [(t0 + hs[start], t0, 0, key0)]
    counter = 1
    while heap:
        _, t, _, key = heapq.heappop(heap)
        if t > best.get(key, INF) + EPS:
            continue
        u, k = key
        u_end = ivs(u)[k][1]
        if u == goal and ok(t, u_end):
            path: TimedPath = []
            node: tuple[Cell, int] | None = key
            while node is not None:
                path.append((best[node], node[0]))
                node = parent[node]
            return list(reversed(path))
        if t > horizon:
            continue
        for v, c in graph.successors(u):
            if not math.isfinite(hs.get(v, INF)):
                continue
            for kv, (vs, ve, v_prev_next) in enumerate(ivs(v)):
                if ve <= t + c - EPS:
                    continue
                arr = max(t + c, vs)
                if arr > u_end + EPS or arr >= ve - EPS:
                    if vs > u_end + EPS:
                        break
                    continue
                if abs(arr - vs) < EPS and v_prev_next == u and vs > 0:
                    continue  # the robot leaving v is moving into u right now: a swap
                nk = (v, kv)
                if arr < best.get(nk, INF) - EPS:
                    best[nk] = arr
                    parent[nk] = key
                    heapq.heappush(heap, (arr + hs[v], arr, counter, nk))
                    counter += 1
    return None


class TransitPlanner(Protocol):
    """Plans collision-free timed paths from ``starts[r]`` to ``goals[r]`` from time 0."""

    def plan(self, graph: FineGraph, starts: list[Cell], goals: list[Cell]) -> list[TimedPath]:
        """One timed path per robot; robots stay on their goal after arriving."""
        ...


@dataclass(frozen=True)
class PrioritizedSIPP:
    """Prioritized SIPP; ``attempts`` orders are tried before giving up."""

    attempts: int = 8
    seed: int = 0

    def plan(self, graph: FineGraph, starts: list[Cell], goals: list[Cell]) -> list[TimedPath]:
        k = len(starts)
        dist = graph.distances_from(starts)
        trip = [float(dist[r, graph.node(goals[r])]) for r in range(k)]
        orders = [
            sorted(range(k), key=lambda r: (-trip[r], r)),
            sorted(range(k), key=lambda r: (trip[r], r)),
        ]
        rng = random.Random(self.seed)
        while len(orders) < self.attempts:
            o = list(range(k))
            rng.shuffle(o)
            orders.append(o)
        for order in orders[: max(1, self.attempts)]:
            paths = self._try(graph, starts, goals, order)
            if paths is not None:
                return paths
        raise InfeasibleError(
            f"transit: prioritized planning found no collision-free plan for {k} robots "
            f"in {self.attempts} orders"
        )

    @staticmethod
    def _try(
        graph: FineGraph, starts: list[Cell], goals: list[Cell], order: list[int]
    ) -> list[TimedPath] | None:
        res = Reservations()
        for s in starts:
            res.add(s, 0.0, INF)
        out: dict[int, TimedPath] = {}
        for r in order:
            res.remove_forever(starts[r])
            path = sipp(graph, res, starts[r], goals[r])
            if path is None:
                return None
            res.add_path(path)
            out[r] = path
        return [out[r] for r in range(len(starts))]
