"""Candidate paths of one agent (network-guided planning, navigate.md step 3, and the
stop-safety rule of step 8).

For an agent at ``s`` with goal ``g``, owned by node ``n``:

* for every leaf ``l`` of ``LNG(n)``, the shortest path from ``s`` to ``g`` that passes ``l``;
* the shortest path to ``g`` when ``g`` lies inside ``LNG(n)``;
* the zero path: stay at ``s``.

*Stop-safety rule.* No candidate may start with a move into a vertex another agent occupies
now. Rather than dropping a shortest path whose first vertex is occupied, we take the shortest
path through the same leaf among those whose first vertex is free (``1 + d(u, l) + d(l, g)``
minimised over the free successors ``u``): still a shortest path under the rule.

*Side steps* (on by default, ``sidesteps``): for every free successor ``u`` also the best path
that starts with ``u``; it gives each agent a way out of every free direction, which is what
lets two agents pass each other (the seed's Figure 2(c)).

*Waiting* (``waits``, on by default when ``horizon >= 2``; the node offers it only to an agent
that moved in the last cycle, so that two agents cannot put a conflict off for ever by waiting
in turn): for every successor ``u`` that another agent occupies now, and for the successor on
the agent's shortest path, the path that waits one cycle and then enters ``u``. An agent held up
by a robot parked on its goal (``on_arrival: stay``) keeps the wait path into that robot's vertex
for as long as it waits (``wait_into``): it is what tells the parked robot to step aside, and a
parked robot never waits for it in turn. With the planner's ``follow_waits``, ``wait_into`` also
holds the robots ahead on the agent's way that moved in the last cycle: the agent may keep
waiting to follow them while they keep moving. A wait path starts by staying, so the
stop-safety rule holds; it lets the payoffs say "let me through, I will follow", which the zero
path (payoff 0) cannot.

*Parking* (``park_radius``): for every vertex ``w`` at most ``park_radius`` moves away (first move
free) that brings the agent no closer to its goal (``d(w, g) >= d(s, g)``: a refuge, not
progress), the path that goes to ``w`` and waits there until the horizon ends, then takes the
shortest path (length ``horizon + d(w, g)``). It
lets an agent step aside into a pocket and stay there while another passes (the seed's
Figure 2(c)), which paths that turn straight back cannot express within the horizon.

*Ties* (``ties``): a path is walked down its distance table taking the lowest vertex id among
equally short next steps, so two agents heading the same way tend to claim the same vertices
within the horizon although an equally short way round exists (on 8-connected grids, almost
always). With ``ties`` every path is also offered walked the other way (highest id), at the
same length: the payoffs then let one of two such agents take the parallel way instead of
stopping or detouring.

*Keep right* (``lane``, the planner's ``keep_right``): the path down the agent's keep-right
distance table (first move free), so that the agent can follow the cost its payoffs charge.

*Merging.* Only the first ``horizon`` moves enter the pairwise payoffs, so candidates with the
same ``horizon``-prefix differ only in length; the shortest dominates (equal pairwise payoffs,
higher unary payoff) and the others are dropped. The max-plus argmax is unchanged by this, the
message vectors get much shorter.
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


def walk(
    roadmap: Roadmap, start: int, dist: npt.NDArray[np.int32], steps: int, high: bool = False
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
    roadmap: Roadmap,
    s: int,
    u: int,
    via: int,
    dist_via: npt.NDArray[np.int32],
    dist_goal: npt.NDArray[np.int32],
    horizon: int,
    high: bool = False,
) -> tuple[int, ...]:
    """``[s, u, ...]`` going to ``via`` then to the goal, padded to ``horizon + 1`` vertices by
    waiting at the last one."""
    seq = [s, u]
    if len(seq) < horizon + 1:
        seq += walk(roadmap, u, dist_via, horizon + 1 - len(seq), high)
    if len(seq) < horizon + 1:
        seq += walk(roadmap, seq[-1], dist_goal, horizon + 1 - len(seq), high)
    return _padded(seq, horizon)


def _padded(seq: list[int], horizon: int) -> tuple[int, ...]:
    """``seq`` cut or padded (waiting at its last vertex) to ``horizon + 1`` positions."""
    return tuple((seq + [seq[-1]] * (horizon + 1 - len(seq)))[: horizon + 1])


def candidate_paths(
    roadmap: Roadmap,
    s: int,
    goal: int,
    leaves: Sequence[int],
    leaf_dists: npt.NDArray[np.int32],
    goal_in_lng: bool,
    occupied: Collection[int],
    horizon: int,
    sidesteps: bool = True,
    waits: bool = True,
    park_radius: int = 0,
    ties: bool = False,
    wait_into: Collection[int] | None = None,
    parked: Collection[int] = (),
    lane: Lane | None = None,
) -> list[RawCandidate]:
    """The merged candidate set of an agent at ``s``; the zero path comes first.

    ``leaf_dists[k]`` is the distance table to ``leaves[k]`` (``leaf_dists.shape == (len(leaves),
    |V|)``); ``occupied`` the vertices other agents occupy now. ``wait_into``, when given,
    restricts the wait paths to the occupied successors in it. ``parked``: vertices where robots
    stand parked on their goals (``on_arrival: stay``); when the agent's shortest path runs into
    one within the horizon, the shortest path around them is a candidate too. ``lane``: the
    keep-right tables of the agent (the planner's ``keep_right``); the path down them is a
    candidate too.
    """
    dg = roadmap.dist_to(goal)
    zero = RawCandidate(prefix=(s,) * (horizon + 1), length=0)
    succ = list(roadmap.succ[s])
    if not succ:
        return [zero]
    fu = np.asarray(succ, dtype=np.int64)
    # cost[t, k] = 1 + d(u_k -> target_t) + d(target_t -> goal)
    rows: list[npt.NDArray[np.int64]] = []
    targets: list[int] = []
    tdists: list[npt.NDArray[np.int32]] = []
    if len(leaves):
        la = np.asarray(leaves, dtype=np.int64)
        rows.append(1 + leaf_dists[:, fu].astype(np.int64) + dg[la].astype(np.int64)[:, None])
        targets.extend(int(v) for v in leaves)
        tdists.extend(leaf_dists[k] for k in range(len(leaves)))
    if goal_in_lng:
        rows.append(1 + dg[fu].astype(np.int64)[None, :])
        targets.append(goal)
        tdists.append(dg)
    best: dict[tuple[int, ...], int] = {}
    if rows:
        cost = np.vstack(rows)
        cost[cost >= UNREACHABLE] = UNREACHABLE
        is_free = np.asarray([u not in occupied for u in succ], dtype=bool)
        free_cost = np.where(is_free[None, :], cost, UNREACHABLE)
        picks: set[tuple[int, int]] = set()
        for t in range(cost.shape[0]):
            k = int(np.argmin(free_cost[t]))
            if free_cost[t, k] < UNREACHABLE:
                picks.add((t, k))
        if sidesteps:
            for kk in np.flatnonzero(is_free):
                k = int(kk)
                t = int(np.argmin(cost[:, k]))
                if cost[t, k] < UNREACHABLE:
                    picks.add((t, k))
        for t, k in sorted(picks):
            length = int(cost[t, k])
            for high in (False, True) if ties else (False,):
                pre = _prefix(roadmap, s, succ[k], targets[t], tdists[t], dg, horizon, high)
                if pre not in best or length < best[pre]:
                    best[pre] = length
        if waits and horizon >= 2:
            col_best = cost.min(axis=0)
            wanted = {
                int(k)
                for k in np.flatnonzero(~is_free)
                if wait_into is None or succ[int(k)] in wait_into
            }
            if wait_into is None:
                wanted.add(int(np.argmin(col_best)))
            for k in sorted(wanted):
                if col_best[k] >= UNREACHABLE:
                    continue
                t = int(np.argmin(cost[:, k]))
                tail = _prefix(roadmap, s, succ[k], targets[t], tdists[t], dg, horizon - 1)
                pre = (s, *tail)
                length = 1 + int(col_best[k])
                if pre not in best or length < best[pre]:
                    best[pre] = length
    if parked:
        _add_detour(roadmap, s, goal, dg, parked, occupied, horizon, best)
    if lane is not None and s != goal:
        _add_lane(roadmap, s, goal, dg, lane, occupied, horizon, best)
    if park_radius > 0:
        _add_parks(roadmap, s, dg, occupied, min(park_radius, horizon), horizon, best)
    out = [zero]
    for pre, length in sorted(best.items(), key=lambda kv: (kv[1], kv[0])):
        out.append(RawCandidate(prefix=pre, length=length))
    return out


def _add_detour(
    roadmap: Roadmap,
    s: int,
    goal: int,
    dg: npt.NDArray[np.int32],
    parked: Collection[int],
    occupied: Collection[int],
    horizon: int,
    best: dict[tuple[int, ...], int],
) -> None:
    """The shortest path to ``goal`` that keeps off the ``parked`` vertices, when the agent's
    shortest path enters one of them within the horizon (first move into a free vertex)."""
    ahead = walk(roadmap, s, dg, horizon)
    if not any(v in parked and v != goal for v in ahead):
        return
    n = roadmap.n
    dist = np.full(n, UNREACHABLE, dtype=np.int32)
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
    free = [u for u in roadmap.succ[s] if u not in occupied and dist[u] < UNREACHABLE]
    if not free:
        return
    u = min(free, key=lambda v: (int(dist[v]), v))
    pre = _padded([s, u, *walk(roadmap, u, dist, horizon - 1)], horizon)
    length = 1 + int(dist[u])
    if pre not in best or length < best[pre]:
        best[pre] = length


def _add_lane(
    roadmap: Roadmap,
    s: int,
    goal: int,
    dg: npt.NDArray[np.int32],
    lane: Lane,
    occupied: Collection[int],
    horizon: int,
    best: dict[tuple[int, ...], int],
) -> None:
    """The path down the keep-right distance table (first move into a free vertex), its length
    that of the prefix and then the shortest path on. The other candidates are shortest paths,
    which may all run left; without this one, an agent would choose among them by a cost they
    do not minimise, and could circle. With it, an agent alone follows the table to its goal."""

    def step(u: int) -> tuple[float, int]:
        return (float(lane.dist[u]) + 1.0 + lane.weight * float(lane.left[u]), u)

    free = [u for u in roadmap.succ[s] if u not in occupied and np.isfinite(lane.dist[u])]
    if not free:
        return
    seq = [s, min(free, key=step)]
    while len(seq) < horizon + 1 and seq[-1] != goal:
        seq.append(min(roadmap.succ[seq[-1]], key=step))
    length = len(seq) - 1 + int(dg[seq[-1]])
    pre = _padded(seq, horizon)
    if pre not in best or length < best[pre]:
        best[pre] = length


def _add_parks(
    roadmap: Roadmap,
    s: int,
    dg: npt.NDArray[np.int32],
    occupied: Collection[int],
    radius: int,
    horizon: int,
    best: dict[tuple[int, ...], int],
) -> None:
    """Park candidates: breadth-first from ``s`` (first move into a free vertex only), lowest
    ids first, so each ``w`` gets one reproducible shortest way there."""
    parent: dict[int, int] = {s: s}
    frontier = [s]
    for depth in range(1, radius + 1):
        nxt: list[int] = []
        for x in frontier:
            for w in roadmap.succ[x]:
                if w in parent or (depth == 1 and w in occupied):
                    continue
                parent[w] = x
                nxt.append(w)
                if dg[w] >= UNREACHABLE or dg[w] < dg[s]:
                    continue
                way = [w]
                while way[-1] != s:
                    way.append(parent[way[-1]])
                way.reverse()
                pre = _padded(way, horizon)
                length = horizon + int(dg[w])
                if pre not in best or length < best[pre]:
                    best[pre] = length
        frontier = nxt
