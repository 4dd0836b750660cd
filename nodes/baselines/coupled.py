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
from typing import TypeAlias

from netguide.nodes.baselines.prioritized import (
    OnArrival,
    Path,
    PlanFailure,
    check_instance,
    shared_goal,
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


def plan_coupled(
    roadmap: Roadmap,
    starts: Sequence[int],
    goals: Sequence[int],
    on_arrival: OnArrival,
    time_limit_s: float,
    *,
    max_nodes: int = 1_000_000,
    clock: Callable[[], float] = time.perf_counter,
) -> list[Path] | PlanFailure:
    """Optimal (minimum sum of costs) collision-free paths, ``paths[r][t]`` = robot ``r``'s
    vertex at cycle ``t``; or a :class:`PlanFailure` (``"timed out"``, ``"node limit"``, ``"no
    path"`` for a robot whose goal is unreachable, ``"shared goal"`` for two robots that would
    both stay on one vertex). Raises ``ValueError`` for a malformed instance."""
    check_instance(roadmap, starts, goals, on_arrival)
    n = len(starts)
    if on_arrival == "stay":
        clash = shared_goal(goals)
        if clash is not None:
            return clash
    roadmap.precompute_dist_to(goals)
    dist = [roadmap.dist_to(g) for g in goals]
    for r in range(n):
        if dist[r][starts[r]] >= UNREACHABLE:
            return PlanFailure("no path", robot=r, detail=f"goal {goals[r]} is unreachable")
    if n == 0:
        return []
    stay = on_arrival == "stay"
    succ = roadmap.succ
    goal_t = tuple(goals)

    def heuristic(pos: Positions) -> int:
        return sum(int(dist[r][v]) for r, v in enumerate(pos) if v != EXITED)

    def done(pos: Positions) -> bool:
        if stay:
            return pos == goal_t
        return all(v in (EXITED, g) for v, g in zip(pos, goal_t, strict=True))

    deadline = clock() + time_limit_s
    start_pos = tuple(starts)
    zeros = (0,) * n if stay else ()
    start: Key = (start_pos, (), 0, zeros)
    g_of: dict[Key, int] = {start: 0}
    parent: dict[Key, Key | None] = {start: None}
    closed: set[Key] = set()
    tie = 0
    h0 = heuristic(start_pos)
    heap: list[tuple[int, int, int, Key]] = [(h0, h0, tie, start)]
    pops = 0
    while heap:
        _f, _h, _tie, key = heapq.heappop(heap)
        if key in closed:
            continue
        closed.add(key)
        pos, old, k, waits = key
        g = g_of[key]
        if k == 0 and done(pos):
            timeline: list[Positions] = []
            node: Key | None = key
            while node is not None:
                if node[2] == 0:
                    timeline.append(node[0])
                node = parent[node]
            timeline.reverse()
            return _paths_from_timeline(timeline, goals, on_arrival)
        pops += 1
        if pops % _CLOCK_EVERY == 1 and clock() > deadline:
            return PlanFailure("timed out", detail=f"after {pops} expansions", expansions=pops)
        here = pos[k]
        # the moves this robot may make, with their cost and its new waiting count
        options: list[tuple[int, int, int]] = []
        if here == EXITED or (not stay and here == goal_t[k]):
            options.append((EXITED, 0, 0))  # gone, or on its goal and leaving
        else:
            at_goal = here == goal_t[k]
            for w in (here, *succ[here]):
                if w != here and dist[k][w] >= UNREACHABLE:
                    continue
                if stay and at_goal:
                    cost, wait = (0, waits[k] + 1) if w == here else (waits[k] + 1, 0)
                else:
                    cost, wait = 1, 0
                options.append((w, cost, wait))
        for w, cost, wait in options:
            if w != EXITED and any(
                pos[j] == w or (old[j] == w and pos[j] == here) for j in range(k)
            ):
                continue  # vertex conflict, or a swap with a robot already moved
            npos = pos[:k] + (w,) + pos[k + 1 :]
            nwaits = waits[:k] + (wait,) + waits[k + 1 :] if stay else waits
            if k + 1 == n:
                nkey: Key = (npos, (), 0, nwaits)
            else:
                nkey = (npos, old + (here,), k + 1, nwaits)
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
            nh = heuristic(npos)
            tie += 1
            heapq.heappush(heap, (ng + nh, nh, tie, nkey))
    return PlanFailure("no path", detail="the joint search space is exhausted", expansions=pops)
