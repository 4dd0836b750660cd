"""Prioritised planning with space-time A* and a reservation table (a navigate.md baseline,
navigate.md "Baselines": the model, ``on_arrival``, the priority orders and the limits).

Source: D. Silver, "Cooperative Pathfinding", AIIDE 2005 (Cooperative A*: robots plan one after
another in priority order, each with A* in space-time around the moves that the robots before it
reserved); the heuristic is the exact distance table ``roadmap.dist_to(goal)``. A path is
``path[t]`` = the robot's vertex at cycle ``t``; it ends when the robot reaches its goal for the
last time. Priority order (``order``): ``"id"``, or ``"longest-first"`` (longest shortest path
first, ties by lower id). A robot that finds no path makes the whole instance fail; the failure
names it. The planner stops at ``time_limit_s`` (wall clock) and at ``max_expansions``.
"""

from __future__ import annotations

import heapq
import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from typing import Literal, TypeAlias

from netguide.nodes.roadmap import UNREACHABLE, Roadmap

Path: TypeAlias = list[int]
OnArrival: TypeAlias = Literal["stay", "exit"]
Order: TypeAlias = Literal["id", "longest-first"]

#: how many expansions pass between two looks at the wall clock
_CLOCK_EVERY = 256


@dataclass(frozen=True)
class PlanFailure:
    """Why a baseline planner returned no plan: ``reason`` is ``"timed out"``, ``"expansion
    limit"``, ``"no path"`` or ``"shared goal"``; ``robot`` names the robot the planner was
    working on (``None`` when the failure concerns the whole instance)."""

    reason: str
    robot: int | None = None
    detail: str = ""
    expansions: int = 0

    def describe(self) -> str:
        who = f"robot {self.robot}: " if self.robot is not None else ""
        more = f" ({self.detail})" if self.detail else ""
        return f"{who}{self.reason}{more}"


def check_instance(
    roadmap: Roadmap, starts: Sequence[int], goals: Sequence[int], on_arrival: str
) -> None:
    """Raise ``ValueError`` for a malformed instance (what no planner can be asked to solve)."""
    if on_arrival not in ("stay", "exit"):
        raise ValueError(f"on_arrival must be 'stay' or 'exit', not {on_arrival!r}")
    if len(starts) != len(goals):
        raise ValueError(f"{len(starts)} starts but {len(goals)} goals")
    for r, (s, g) in enumerate(zip(starts, goals, strict=True)):
        for what, v in (("start", s), ("goal", g)):
            if not 0 <= v < roadmap.n:
                raise ValueError(f"robot {r}: {what} {v} is outside 0..{roadmap.n - 1}")
    seen: dict[int, int] = {}
    for r, s in enumerate(starts):
        if s in seen:
            raise ValueError(f"robots {seen[s]} and {r} share the start vertex {s}")
        seen[s] = r


def prepare_instance(
    roadmap: Roadmap, starts: Sequence[int], goals: Sequence[int], on_arrival: OnArrival
) -> PlanFailure | None:
    """Check the instance (``ValueError`` when malformed), and the distance tables to the
    goals made; a :class:`PlanFailure` when two robots must both stay on one goal."""
    check_instance(roadmap, starts, goals, on_arrival)
    if on_arrival == "stay":
        clash = shared_goal(goals)
        if clash is not None:
            return clash
    roadmap.precompute_dist_to(goals)
    return None


def shared_goal(goals: Sequence[int]) -> PlanFailure | None:
    """Two robots that must both stay on one goal: no plan exists (``on_arrival="stay"``)."""
    seen: dict[int, int] = {}
    for r, g in enumerate(goals):
        if g in seen:
            return PlanFailure(
                "shared goal", robot=r, detail=f"robot {seen[g]} also stays on vertex {g}"
            )
        seen[g] = r
    return None


@dataclass
class Reservations:
    """The reservation table of Cooperative A*: what the robots planned so far occupy.

    ``vertex[t]`` are the vertices held at cycle ``t``; ``edge[t]`` the moves ``(u, v)`` made from
    cycle ``t`` to ``t + 1``; ``parked[v]`` the cycle from which a robot stays on ``v`` forever;
    ``last_at[v]`` the last cycle at which ``v`` is held by a path (not counting parking).
    """

    vertex: list[set[int]] = field(default_factory=list)
    edge: list[set[tuple[int, int]]] = field(default_factory=list)
    parked: dict[int, int] = field(default_factory=dict)
    last_at: dict[int, int] = field(default_factory=dict)

    @property
    def horizon(self) -> int:
        """The last cycle at which anything changes; the world is static after it."""
        return max([len(self.vertex) - 1, *self.parked.values(), 0])

    def blocked(self, v: int, t: int) -> bool:
        if t < len(self.vertex) and v in self.vertex[t]:
            return True
        p = self.parked.get(v)
        return p is not None and t >= p

    def swaps(self, u: int, v: int, t: int) -> bool:
        """Whether moving ``u -> v`` from cycle ``t`` to ``t + 1`` swaps with a reserved move."""
        return t < len(self.edge) and (v, u) in self.edge[t]

    def add(self, path: Path, on_arrival: OnArrival) -> None:
        end = len(path) - 1
        held = path if on_arrival == "exit" else path[:end]
        while len(self.vertex) < len(held):
            self.vertex.append(set())
            self.edge.append(set())
        for t, v in enumerate(held):
            self.vertex[t].add(v)
            self.last_at[v] = max(self.last_at.get(v, -1), t)
        for t in range(end):
            if path[t] != path[t + 1]:
                self.edge[t].add((path[t], path[t + 1]))
        if on_arrival == "stay":
            self.parked[path[end]] = end


class _Budget:
    """Wall clock and expansion count shared by all searches of one call."""

    def __init__(self, time_limit_s: float, max_expansions: int, clock: Callable[[], float]):
        self.clock = clock
        self.deadline = clock() + time_limit_s
        self.left = max_expansions
        self.used = 0

    def spend(self) -> str | None:
        """Count one expansion; the reason to stop, if any."""
        self.used += 1
        self.left -= 1
        if self.left < 0:
            return "expansion limit"
        if self.used % _CLOCK_EVERY == 0 and self.clock() > self.deadline:
            return "timed out"
        return None


def space_time_astar(
    roadmap: Roadmap,
    start: int,
    goal: int,
    res: Reservations,
    *,
    on_arrival: OnArrival,
    budget: _Budget,
) -> Path | str:
    """A shortest path from ``start`` to ``goal`` around ``res`` (waits allowed), or the reason
    there is none (``"no path"``, ``"timed out"``, ``"expansion limit"``)."""
    h = roadmap.dist_to(goal)
    if h[start] >= UNREACHABLE:
        return "no path"
    if res.blocked(start, 0):
        return "no path"
    cap = res.horizon + 1
    # for "stay" the robot may only finish after the last reservation on its goal
    finish_after = res.last_at.get(goal, -1) if on_arrival == "stay" else -1
    goal_parked = goal in res.parked
    succ = roadmap.succ
    parent: dict[tuple[int, int], tuple[int, int] | None] = {(start, 0): None}
    best: dict[tuple[int, int], int] = {(start, 0): 0}
    tie = 0
    heap: list[tuple[int, int, int, int, int]] = [(int(h[start]), int(h[start]), tie, start, 0)]
    while heap:
        _f, _h, _tie, v, t = heapq.heappop(heap)
        key = (v, min(t, cap))
        if best.get(key, -1) != t:
            continue  # a stale heap entry
        if v == goal and t > finish_after and not goal_parked:
            out = [v]
            node = parent[key]
            while node is not None:
                out.append(node[0])
                node = parent[node]
            out.reverse()
            return out
        stop = budget.spend()
        if stop is not None:
            return stop
        nt = t + 1
        for w in (v, *succ[v]):
            hw = int(h[w])
            if hw >= UNREACHABLE or res.blocked(w, nt) or (w != v and res.swaps(v, w, t)):
                continue
            nkey = (w, min(nt, cap))
            old = best.get(nkey)
            if old is not None and old <= nt:
                continue
            best[nkey] = nt
            parent[nkey] = key
            tie += 1
            heapq.heappush(heap, (nt + hw, hw, tie, w, nt))
    return "no path"


def priority_order(
    roadmap: Roadmap, starts: Sequence[int], goals: Sequence[int], order: Order
) -> list[int]:
    """The robots in planning order (see the module docstring)."""
    ids = list(range(len(starts)))
    if order == "id":
        return ids
    if order == "longest-first":
        return sorted(ids, key=lambda r: (-int(roadmap.dist_to(goals[r])[starts[r]]), r))
    raise ValueError(f"order must be 'id' or 'longest-first', not {order!r}")


def plan_prioritized(
    roadmap: Roadmap,
    starts: Sequence[int],
    goals: Sequence[int],
    on_arrival: OnArrival,
    *,
    time_limit_s: float,
    order: Order = "id",
    max_expansions: int = 2_000_000,
    clock: Callable[[], float] = time.perf_counter,
) -> list[Path] | PlanFailure:
    """Plan every robot in priority order with space-time A*; ``paths[r]`` is robot ``r``'s path
    (its vertex at cycles ``0 .. len - 1``; after that it stays on its goal or leaves).

    Returns a :class:`PlanFailure` naming the robot that found no path, or the limit that
    stopped the planner. Raises ``ValueError`` for a malformed instance.
    """
    unsolvable = prepare_instance(roadmap, starts, goals, on_arrival)
    if unsolvable is not None:
        return unsolvable
    budget = _Budget(time_limit_s, max_expansions, clock)
    res = Reservations()
    paths: dict[int, Path] = {}
    for r in priority_order(roadmap, starts, goals, order):
        if clock() > budget.deadline:
            return PlanFailure("timed out", robot=r, expansions=budget.used)
        found = space_time_astar(
            roadmap, starts[r], goals[r], res, on_arrival=on_arrival, budget=budget
        )
        if isinstance(found, str):
            detail = (
                "no collision-free path around the robots planned before it"
                if found == "no path"
                else f"after {budget.used} expansions"
            )
            return PlanFailure(found, robot=r, detail=detail, expansions=budget.used)
        res.add(found, on_arrival)
        paths[r] = found
    return [paths[r] for r in range(len(starts))]
