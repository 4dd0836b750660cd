"""Candidate paths of one agent (network-guided planning, navigate.md step 3, and the
stop-safety rule of step 8).

For an agent at ``s`` with goal ``g``, owned by node ``n``: for every leaf ``l`` of ``LNG(n)``
the shortest path from ``s`` to ``g`` that passes ``l``; the shortest path to ``g`` when ``g``
lies inside ``LNG(n)``; the zero path (stay at ``s``). No candidate starts with a move into a
vertex another agent occupies now. :class:`Offer` adds side steps, wait paths, park paths,
tie-broken paths, detours round parked robots and the keep-right path (navigate.md
"Candidate paths"); candidates with the same ``horizon``-prefix are merged, the shortest kept.
"""

from __future__ import annotations

from collections.abc import Collection, Sequence
from dataclasses import dataclass

import numpy as np
import numpy.typing as npt

from netguide.nodes.roadmap import UNREACHABLE, Roadmap


@dataclass(frozen=True)
class RawCandidate:
    prefix: tuple[int, ...]
    length: int


@dataclass(frozen=True)
class Lane:
    """An agent's keep-right tables: which vertices lie left of its line from start to goal,
    the distance to its goal when entering one of them costs ``1 + weight`` moves, and
    ``weight``."""

    left: npt.NDArray[np.bool_]
    dist: npt.NDArray[np.float64]
    weight: float

    @classmethod
    def keep_right(cls, roadmap: Roadmap, start: int, goal: int, weight: float) -> Lane:
        """The tables of an agent from ``start`` to ``goal`` (``keep_right: weight``)."""
        return cls(
            left=roadmap.keep_right_left(start, goal),
            dist=roadmap.keep_right_dist(start, goal, weight),
            weight=weight,
        )


@dataclass(frozen=True)
class Offer:
    """Which candidates an agent is offered besides the shortest paths (navigate.md
    "Candidate paths"). ``wait_into``, when given, restricts the wait paths to the occupied
    successors in it; ``parked`` are vertices where robots stand parked on their goals
    (``on_arrival: stay``), when the agent's shortest path runs into one within the horizon the
    shortest path around them is a candidate too; ``lane`` the agent's keep-right tables, the
    path down them is a candidate too."""

    horizon: int
    sidesteps: bool = True
    waits: bool = True
    park_radius: int = 0
    ties: bool = False
    wait_into: Collection[int] | None = None
    parked: Collection[int] = ()
    lane: Lane | None = None


@dataclass(frozen=True)
class _Agent:
    """An agent at ``s`` with goal ``goal`` (distance table ``dg``) among ``occupied``."""

    roadmap: Roadmap
    s: int
    goal: int
    dg: npt.NDArray[np.int32]
    occupied: Collection[int]
    horizon: int


def _keep(best: dict[tuple[int, ...], int], pre: tuple[int, ...], length: int) -> None:
    """Merge a candidate into ``best``: per prefix, the shortest length."""
    if pre not in best or length < best[pre]:
        best[pre] = length


def walk(
    roadmap: Roadmap, start: int, dist: npt.NDArray[np.int32], steps: int, *, high: bool = False
) -> list[int]:
    """Up to ``steps`` vertices after ``start`` going down the distance table ``dist`` (lowest
    id among equals, or the highest with ``high``); stops early at the table's target."""
    out: list[int] = []
    cur = start
    for _ in range(steps):
        dc = dist[cur]
        if dc == 0:
            break
        down = (v for v in roadmap.succ[cur] if dist[v] == dc - 1)
        cur = max(down) if high else next(down)
        out.append(cur)
    return out


def _prefix(
    a: _Agent,
    u: int,
    dist_via: npt.NDArray[np.int32],
    horizon: int,
    *,
    high: bool = False,
) -> tuple[int, ...]:
    """``[s, u, ...]`` going to ``via`` then to the goal, padded to ``horizon + 1`` vertices by
    waiting at the last one."""
    seq = [a.s, u]
    if len(seq) < horizon + 1:
        seq += walk(a.roadmap, u, dist_via, horizon + 1 - len(seq), high=high)
    if len(seq) < horizon + 1:
        seq += walk(a.roadmap, seq[-1], a.dg, horizon + 1 - len(seq), high=high)
    return _padded(seq, horizon)


def _padded(seq: list[int], horizon: int) -> tuple[int, ...]:
    """``seq`` cut or padded (waiting at its last vertex) to ``horizon + 1`` positions."""
    return tuple((seq + [seq[-1]] * (horizon + 1 - len(seq)))[: horizon + 1])


def candidate_paths(
    roadmap: Roadmap,
    s: int,
    goal: int,
    *,
    leaves: Sequence[int],
    leaf_dists: npt.NDArray[np.int32],
    goal_in_lng: bool,
    occupied: Collection[int],
    offer: Offer,
) -> list[RawCandidate]:
    """The merged candidate set of an agent at ``s``; the zero path comes first.

    ``leaf_dists[k]`` is the distance table to ``leaves[k]`` (``leaf_dists.shape == (len(leaves),
    |V|)``); ``occupied`` the vertices other agents occupy now.
    """
    horizon = offer.horizon
    zero = RawCandidate(prefix=(s,) * (horizon + 1), length=0)
    if not roadmap.succ[s]:
        return [zero]
    a = _Agent(roadmap, s, goal, roadmap.dist_to(goal), occupied, horizon)
    best: dict[tuple[int, ...], int] = {}
    via = _Via.of(a, leaves, leaf_dists, goal_in_lng)
    if via is not None:
        via.add_shortest(a, offer, best)
        if offer.waits and horizon >= 2:
            via.add_waits(a, offer.wait_into, best)
    if offer.parked:
        _add_detour(a, offer.parked, best)
    if offer.lane is not None and s != goal:
        _add_lane(a, offer.lane, best)
    if offer.park_radius > 0:
        _add_parks(a, min(offer.park_radius, horizon), best)
    out = [zero]
    for pre, length in sorted(best.items(), key=lambda kv: (kv[1], kv[0])):
        out.append(RawCandidate(prefix=pre, length=length))
    return out


@dataclass(frozen=True)
class _Via:
    """The shortest paths via each target (the LNG's leaves, and the goal when inside it):
    ``cost[t, k] = 1 + d(u_k, target_t) + d(target_t, goal)`` over the successors ``u_k``."""

    succ: list[int]
    cost: npt.NDArray[np.int64]
    tdists: list[npt.NDArray[np.int32]]
    is_free: npt.NDArray[np.bool_]

    @classmethod
    def of(
        cls,
        a: _Agent,
        leaves: Sequence[int],
        leaf_dists: npt.NDArray[np.int32],
        goal_in_lng: bool,
    ) -> _Via | None:
        succ = list(a.roadmap.succ[a.s])
        fu = np.asarray(succ, dtype=np.int64)
        dg = a.dg
        rows: list[npt.NDArray[np.int64]] = []
        tdists: list[npt.NDArray[np.int32]] = []
        if len(leaves):
            la = np.asarray(leaves, dtype=np.int64)
            rows.append(1 + leaf_dists[:, fu].astype(np.int64) + dg[la].astype(np.int64)[:, None])
            tdists.extend(leaf_dists[k] for k in range(len(leaves)))
        if goal_in_lng:
            rows.append(1 + dg[fu].astype(np.int64)[None, :])
            tdists.append(dg)
        if not rows:
            return None
        cost = np.vstack(rows)
        cost[cost >= UNREACHABLE] = UNREACHABLE
        is_free = np.asarray([u not in a.occupied for u in succ], dtype=bool)
        return cls(succ, cost, tdists, is_free)

    def _prefix(
        self, a: _Agent, t: int, k: int, horizon: int, *, high: bool = False
    ) -> tuple[int, ...]:
        """The path through successor ``k`` and target ``t``."""
        return _prefix(a, self.succ[k], self.tdists[t], horizon, high=high)

    def add_shortest(self, a: _Agent, offer: Offer, best: dict[tuple[int, ...], int]) -> None:
        """Per target the shortest path with a free first move (still a shortest path under
        the stop-safety rule), and with ``sidesteps`` the best path through every free
        successor; with ``ties`` each also walked down its tables the other way."""
        cost = self.cost
        free_cost = np.where(self.is_free[None, :], cost, UNREACHABLE)
        picks: set[tuple[int, int]] = set()
        for t in range(cost.shape[0]):
            k = int(np.argmin(free_cost[t]))
            if free_cost[t, k] < UNREACHABLE:
                picks.add((t, k))
        if offer.sidesteps:
            for kk in np.flatnonzero(self.is_free):
                k = int(kk)
                t = int(np.argmin(cost[:, k]))
                if cost[t, k] < UNREACHABLE:
                    picks.add((t, k))
        for t, k in sorted(picks):
            length = int(cost[t, k])
            for high in (False, True) if offer.ties else (False,):
                _keep(best, self._prefix(a, t, k, a.horizon, high=high), length)

    def add_waits(
        self, a: _Agent, wait_into: Collection[int] | None, best: dict[tuple[int, ...], int]
    ) -> None:
        """The paths that wait one cycle and then enter an occupied successor (those in
        ``wait_into`` when given, else every one and the successor on the shortest path)."""
        cost = self.cost
        col_best = cost.min(axis=0)
        wanted = {
            int(k)
            for k in np.flatnonzero(~self.is_free)
            if wait_into is None or self.succ[int(k)] in wait_into
        }
        if wait_into is None:
            wanted.add(int(np.argmin(col_best)))
        for k in sorted(wanted):
            if col_best[k] >= UNREACHABLE:
                continue
            t = int(np.argmin(cost[:, k]))
            tail = self._prefix(a, t, k, a.horizon - 1)
            _keep(best, (a.s, *tail), 1 + int(col_best[k]))


def _add_detour(a: _Agent, parked: Collection[int], best: dict[tuple[int, ...], int]) -> None:
    """The shortest path to the goal that keeps off the ``parked`` vertices, when the agent's
    shortest path enters one of them within the horizon (first move into a free vertex)."""
    roadmap, s, goal = a.roadmap, a.s, a.goal
    ahead = walk(roadmap, s, a.dg, a.horizon)
    if not any(v in parked and v != goal for v in ahead):
        return
    dist = np.full(roadmap.n, UNREACHABLE, dtype=np.int32)
    dist[goal] = 0
    frontier = [goal]
    depth = 0
    while frontier:
        depth += 1
        nxt: list[int] = []
        for x in frontier:
            for w in roadmap.pred[x]:
                if dist[w] == UNREACHABLE and (w not in parked or w == s):
                    dist[w] = depth
                    nxt.append(w)
        frontier = nxt
    free = [u for u in roadmap.succ[s] if u not in a.occupied and dist[u] < UNREACHABLE]
    if not free:
        return
    u = min(free, key=lambda v: (int(dist[v]), v))
    pre = _padded([s, u, *walk(roadmap, u, dist, a.horizon - 1)], a.horizon)
    _keep(best, pre, 1 + int(dist[u]))


def _add_lane(a: _Agent, lane: Lane, best: dict[tuple[int, ...], int]) -> None:
    """The path down the keep-right distance table (first move into a free vertex), its length
    that of the prefix and then the shortest path on. The other candidates are shortest paths,
    which may all run left; without this one, an agent would choose among them by a cost they
    do not minimise, and could circle. With it, an agent alone follows the table to its goal."""

    def step(u: int) -> tuple[float, int]:
        return (float(lane.dist[u]) + 1.0 + lane.weight * float(lane.left[u]), u)

    roadmap = a.roadmap
    free = [u for u in roadmap.succ[a.s] if u not in a.occupied and np.isfinite(lane.dist[u])]
    if not free:
        return
    seq = [a.s, min(free, key=step)]
    while len(seq) < a.horizon + 1 and seq[-1] != a.goal:
        seq.append(min(roadmap.succ[seq[-1]], key=step))
    _keep(best, _padded(seq, a.horizon), len(seq) - 1 + int(a.dg[seq[-1]]))


def _add_parks(a: _Agent, radius: int, best: dict[tuple[int, ...], int]) -> None:
    """Park candidates: breadth-first from ``s`` (first move into a free vertex only), lowest
    ids first, so each ``w`` gets one reproducible shortest way there."""
    s, dg = a.s, a.dg
    parent: dict[int, int] = {s: s}
    frontier = [s]
    for depth in range(1, radius + 1):
        nxt: list[int] = []
        for x in frontier:
            for w in a.roadmap.succ[x]:
                if w in parent or (depth == 1 and w in a.occupied):
                    continue
                parent[w] = x
                nxt.append(w)
                if dg[w] >= UNREACHABLE or dg[w] < dg[s]:
                    continue
                way = [w]
                while way[-1] != s:
                    way.append(parent[way[-1]])
                way.reverse()
                _keep(best, _padded(way, a.horizon), a.horizon + int(dg[w]))
        frontier = nxt
