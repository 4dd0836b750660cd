"""The collision check and the acceleration (navigate.md "One planning cycle", steps 7-8):
how the owner of a vertex arbitrates the moves into it, admits queued robots, and lets a
waiting robot follow one that leaves.

*The collision check.* By the stop-safety rule no first move enters an occupied vertex, so
the only conflicts left are two agents entering the same free vertex ``v``. Every agent that
can enter ``v`` stands next to it, hence is owned by ``v``'s owner or one of its neighbours:
the owner of ``v`` sees every claim and decides by one deterministic rule (highest priority
wins: longer remaining distance to the goal, then lower id). Entry: the head of an entry queue
enters when its vertex is free and claimed by nobody.

*Acceleration.* An agent that stays because the vertex ``w`` on its shortest path is occupied
may move into ``w`` now if the agent on ``w`` is leaving it and not towards the follower's
vertex (no swap). The owner of ``w`` grants ``w`` to the follower of highest priority. Here
the leaving agent's move is never itself an acceleration; the follow rounds behind confirmed
accelerations are ``nodes/follow.py``.
"""

from __future__ import annotations

from collections.abc import Callable, Collection, Iterable, Mapping
from dataclasses import dataclass

from netguide.nodes.protocol import Report, Selection
from netguide.nodes.roadmap import Roadmap

#: ``leaving_to`` of a robot that leaves the roadmap (an exit): no vertex
EXIT = -1


@dataclass(frozen=True)
class Verdicts:
    """The owner's decision on the claims on its vertices: who may move (``ok``), and the
    vertices claimed at all."""

    ok: dict[int, bool]
    claimed: frozenset[int]

    @property
    def losers(self) -> int:
        return sum(1 for won in self.ok.values() if not won)


def priority(roadmap: Roadmap, r: Report) -> tuple[int, int]:
    """Higher wins: longer remaining distance to the goal, then lower id."""
    home = r.vertex if r.vertex is not None else r.start
    return (int(roadmap.dist_to(r.goal)[home]), -r.robot)


def by_priority(sels: Iterable[Selection]) -> list[Selection]:
    """Highest priority first; equal priorities keep their order."""
    return sorted(sels, key=lambda x: x.priority, reverse=True)


def check_claims(
    selections: Iterable[Selection],
    vertices: Collection[int],
    deny: Collection[int] = (),
) -> Verdicts:
    """Arbitrate every move into one of ``vertices``: the claim of highest priority wins;
    every claim on a vertex of ``deny`` (one a robot may hold: navigate.md "Fail-safe under
    loss") loses."""
    claims: dict[int, list[Selection]] = {}
    for sel in selections:
        if sel.target is not None and sel.target in vertices:
            claims.setdefault(sel.target, []).append(sel)
    ok: dict[int, bool] = {}
    for v, lst in sorted(claims.items()):
        first, *rest = by_priority(lst)
        ok[first.robot] = v not in deny
        for loser in rest:
            ok[loser.robot] = False
    return Verdicts(ok=ok, claimed=frozenset(claims))


def queue_heads(queued: Iterable[Report]) -> dict[int, Report]:
    """The head of every entry queue, by entry vertex: first queued, then lowest id."""
    heads: dict[int, Report] = {}
    for q in queued:
        h = heads.get(q.start)
        if h is None or (q.queued_since, q.robot) < (h.queued_since, h.robot):
            heads[q.start] = q
    return heads


def ring(roadmap: Roadmap, v: int, radius: int, inside: Collection[int]) -> set[int]:
    """Vertices within ``radius`` moves of ``v`` (either direction) among ``inside``."""
    seen = {v}
    frontier = [v]
    for _ in range(radius):
        nxt = []
        for x in frontier:
            for u in (*roadmap.succ[x], *roadmap.pred[x]):
                if u not in seen and u in inside:
                    seen.add(u)
                    nxt.append(u)
        frontier = nxt
    seen.discard(v)
    return seen


def wanted(
    roadmap: Roadmap, v: int, occupied: Mapping[int, int], goal_of: Callable[[int], int]
) -> bool:
    """Whether a robot next to ``v`` has ``v`` on a shortest path to its goal (an entering
    robot yields to such traffic, as a car merging yields to the road)."""
    for u in roadmap.pred[v]:
        rid = occupied.get(u)
        if rid is None:
            continue
        dg = roadmap.dist_to(goal_of(rid))
        if dg[v] < dg[u]:
            return True
    return False


def follow_vertex(roadmap: Roadmap, v: int, goal: int, occupied: Collection[int]) -> int | None:
    """The occupied next vertex on the shortest path from ``v`` to ``goal`` (lowest id among
    equals) that a staying robot asks to follow into, or ``None``."""
    dg = roadmap.dist_to(goal)
    if dg[v] <= 0:
        return None
    w = min(roadmap.succ[v], key=lambda u: (int(dg[u]), u))
    if w in occupied and dg[w] < dg[v]:
        return w
    return None


def acceleration_grants(
    selections: Iterable[Selection],
    vertices: Collection[int],
    leaving_to: Callable[[int], int | None],
) -> list[tuple[int, int]]:
    """``(robot, vertex)``: the follower of highest priority into each of ``vertices`` whose
    robot leaves it. ``leaving_to(vertex)`` is where that vertex's robot goes (:data:`EXIT`
    when it leaves the roadmap), ``None`` when it is free, its robot stays, or it is not this
    owner's to tell."""
    followers: dict[int, list[Selection]] = {}
    for sel in selections:
        if sel.target is None and sel.follow is not None and sel.follow in vertices:
            followers.setdefault(sel.follow, []).append(sel)
    grants: list[tuple[int, int]] = []
    for w, lst in sorted(followers.items()):
        dest = leaving_to(w)
        if dest is None:
            continue
        able = [f for f in lst if f.vertex != dest]
        if able:
            grants.append((by_priority(able)[0].robot, w))
    return grants
