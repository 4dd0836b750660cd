"""Coupled A* over the joint state of all robots, with operator decomposition (a navigate.md
baseline; exact, for tiny instances only).

Sources: the joint-state A* that the seed times on its small grid problem (navigate.md "The
seed's figures": 2 robots 0.00 s, 5 robots 0.21 s, hours for a handful more), and T. Standley,
"Finding Optimal Solutions to Cooperative Pathfinding Problems", AAAI 2010, for operator
decomposition (OD): a joint step is expanded one robot at a time, so a node has at most
``deg + 1`` children instead of ``(deg + 1) ** n``; the intermediate nodes record the moves
already chosen in this step and every new move is checked against them for vertex and swap
conflicts.

Cost (the MAPF sum of costs): the sum over robots of the cycle at which each reaches its goal
for the last time. With ``on_arrival="stay"`` a robot waiting on its goal costs nothing *unless
it leaves again*: the search keeps, per robot, how long it has been waiting on its goal and
charges those cycles plus one when it leaves, so the cost of every node is exact. Two nodes are
the same state when the positions, the moves chosen in the current step and the waiting counts
agree. With ``on_arrival="exit"`` a robot on its goal leaves the roadmap in the next cycle (it
is shown on its goal for one cycle) and its cost is its arrival cycle.

Heuristic: the sum of the exact distances ``roadmap.dist_to(goal)`` of the robots still on the
roadmap, admissible and consistent, so the first goal node taken from the queue is optimal.
The search stops at ``time_limit_s`` (wall clock) or after ``max_nodes`` generated nodes and
then reports :class:`~netguide.nodes.baselines.prioritized.PlanFailure` ``"timed out"`` / ``"node
limit"``; it does not prove infeasibility (the waiting counts make the state space unbounded),
so an unsolvable instance also ends at a limit.
"""

from __future__ import annotations

import heapq
import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from typing import TypeAlias

import numpy as np
import numpy.typing as npt

from netguide.nodes.baselines.prioritized import (
    OnArrival,
    Path,
    PlanFailure,
    prepare_instance,
)
from netguide.nodes.roadmap import UNREACHABLE, Roadmap

#: position of a robot that has left the roadmap (``on_arrival="exit"``)
EXITED = -1

Positions: TypeAlias = tuple[int, ...]
#: (positions, previous positions of the robots already moved in this step, next robot, waits)
Key: TypeAlias = tuple[Positions, Positions, int, Positions]

_CLOCK_EVERY = 256


def _paths_from_timeline(
    timeline: list[Positions], goals: Sequence[int], on_arrival: OnArrival
) -> list[Path]:
    """Cut each robot's column of the joint timeline where it reaches its goal for the last
    time (``stay``) or where it leaves (``exit``)."""
    paths: list[Path] = []
    for r, g in enumerate(goals):
        col = [p[r] for p in timeline]
        if on_arrival == "exit":
            end = col.index(g)
        else:
            end = len(col) - 1
            while end > 0 and col[end - 1] == g:
                end -= 1
        paths.append(col[: end + 1])
    return paths


@dataclass(frozen=True)
class _Joint:
    """The joint search space: every robot's successors and distance table to its goal."""

    succ: Sequence[Sequence[int]]
    dist: list[npt.NDArray[np.int32]]
    goals: Positions
    stay: bool

    def heuristic(self, pos: Positions) -> int:
        return sum(int(self.dist[r][v]) for r, v in enumerate(pos) if v != EXITED)

    def done(self, pos: Positions) -> bool:
        if self.stay:
            return pos == self.goals
        return all(v in (EXITED, g) for v, g in zip(pos, self.goals, strict=True))

    def options(self, key: Key) -> list[tuple[int, int, int]]:
        """The moves robot ``k`` of ``key`` may make, with their cost and its new waiting
        count."""
        pos, _old, k, waits = key
        here = pos[k]
        if here == EXITED or (not self.stay and here == self.goals[k]):
            return [(EXITED, 0, 0)]  # gone, or on its goal and leaving
        at_goal = here == self.goals[k]
        out: list[tuple[int, int, int]] = []
        for w in (here, *self.succ[here]):
            if w != here and self.dist[k][w] >= UNREACHABLE:
                continue
            if self.stay and at_goal:
                cost, wait = (0, waits[k] + 1) if w == here else (waits[k] + 1, 0)
            else:
                cost, wait = 1, 0
            out.append((w, cost, wait))
        return out

    def child(self, key: Key, w: int, wait: int) -> Key | None:
        """The node after robot ``k`` of ``key`` moves to ``w``; ``None`` on a vertex conflict
        or a swap with a robot already moved in this step."""
        pos, old, k, waits = key
        here = pos[k]
        if w != EXITED and any(pos[j] == w or (old[j] == w and pos[j] == here) for j in range(k)):
            return None
        npos = pos[:k] + (w,) + pos[k + 1 :]
        nwaits = waits[:k] + (wait,) + waits[k + 1 :] if self.stay else waits
        if k + 1 == len(pos):
            return (npos, (), 0, nwaits)
        return (npos, old + (here,), k + 1, nwaits)


def _timeline(parent: dict[Key, Key | None], key: Key) -> list[Positions]:
    """The joint positions at the start of every step on the way to ``key``."""
    timeline: list[Positions] = []
    node: Key | None = key
    while node is not None:
        if node[2] == 0:
            timeline.append(node[0])
        node = parent[node]
    timeline.reverse()
    return timeline


def plan_coupled(
    roadmap: Roadmap,
    starts: Sequence[int],
    goals: Sequence[int],
    on_arrival: OnArrival,
    *,
    time_limit_s: float,
    max_nodes: int = 1_000_000,
    clock: Callable[[], float] = time.perf_counter,
) -> list[Path] | PlanFailure:
    """Optimal (minimum sum of costs) collision-free paths, ``paths[r][t]`` = robot ``r``'s
    vertex at cycle ``t``; or a :class:`PlanFailure` (``"timed out"``, ``"node limit"``, ``"no
    path"`` for a robot whose goal is unreachable, ``"shared goal"`` for two robots that would
    both stay on one vertex). Raises ``ValueError`` for a malformed instance."""
    unsolvable = prepare_instance(roadmap, starts, goals, on_arrival)
    if unsolvable is not None:
        return unsolvable
    dist = [roadmap.dist_to(g) for g in goals]
    for r, s in enumerate(starts):
        if dist[r][s] >= UNREACHABLE:
            return PlanFailure("no path", robot=r, detail=f"goal {goals[r]} is unreachable")
    if not starts:
        return []
    joint = _Joint(roadmap.succ, dist, tuple(goals), on_arrival == "stay")
    found = _search(joint, tuple(starts), clock() + time_limit_s, max_nodes=max_nodes, clock=clock)
    if isinstance(found, PlanFailure):
        return found
    return _paths_from_timeline(found, goals, on_arrival)


def _search(
    joint: _Joint,
    start_pos: Positions,
    deadline: float,
    *,
    max_nodes: int,
    clock: Callable[[], float],
) -> list[Positions] | PlanFailure:
    """A* with operator decomposition from ``start_pos``: the joint timeline to the goals."""
    zeros = (0,) * len(start_pos) if joint.stay else ()
    start: Key = (start_pos, (), 0, zeros)
    g_of: dict[Key, int] = {start: 0}
    parent: dict[Key, Key | None] = {start: None}
    closed: set[Key] = set()
    tie = 0
    h0 = joint.heuristic(start_pos)
    heap: list[tuple[int, int, int, Key]] = [(h0, h0, tie, start)]
    pops = 0
    while heap:
        _f, _h, _tie, key = heapq.heappop(heap)
        if key in closed:
            continue
        closed.add(key)
        if key[2] == 0 and joint.done(key[0]):
            return _timeline(parent, key)
        pops += 1
        if pops % _CLOCK_EVERY == 1 and clock() > deadline:
            return PlanFailure("timed out", detail=f"after {pops} expansions", expansions=pops)
        g = g_of[key]
        for w, cost, wait in joint.options(key):
            nkey = joint.child(key, w, wait)
            if nkey is None:
                continue
            ng = g + cost
            prev = g_of.get(nkey)
            if prev is not None and prev <= ng:
                continue
            if len(g_of) >= max_nodes:
                return PlanFailure(
                    "node limit", detail=f"{max_nodes} nodes generated", expansions=pops
                )
            g_of[nkey] = ng
            parent[nkey] = key
            nh = joint.heuristic(nkey[0])
            tie += 1
            heapq.heappush(heap, (ng + nh, nh, tie, nkey))
    return PlanFailure("no path", detail="the joint search space is exhausted", expansions=pops)
