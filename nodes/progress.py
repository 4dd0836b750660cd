"""The progress rule (navigate.md "Progress"): priority inheritance across node boundaries,
carried by the selections, on top of max-plus.

A robot *lags* when it has been away from its goal for more cycles than it needed to come as
close as it is: ``lag = away + d(v, g) - d(origin, g)`` (``away``: cycles since it was last on
its goal or since it entered, ``origin``: where that count began). A move closer leaves the lag
as it is, a wait adds 1, a move away 2, so the lag never falls until the robot is home. Once it
reaches ``progress_after`` the robot is *in progress mode* until it is home:

- it ranks above every robot not in that mode, and among them by ``away`` (the longest away
  first: PIBT's dynamic priority), then by lower id;
- it moves only closer to its goal: max-plus's choice if that is such a move, else the free
  successor closest to its goal; with none free it stays and asks to follow into the occupied
  successor closest to its goal whose robot ranks below it (its ``follow``): a *push*; with no
  push left either it steps to the free successor closest to its goal, farther or not
  (``progress_aside``: PIBT's next vertex);
- the owner of a pushed robot's vertex records the push of highest rank; in the next cycle the
  pushed robot inherits the rank just below it (so a chain cannot close into a cycle) and must
  leave: max-plus's move if it has one (not back to
  its pusher), else a way out off the pusher's way (a free successor, else a push on), else
  one on it (likewise); onto the chain leader's goal only when nothing else is left;
- a push whose robot carries the rank inherited from its pusher and still has no way out has
  failed (PIBT's backtracking): the pusher's node sees it in that robot's selection and the
  pusher tries its next way; a robot whose every way failed starts over and has no way out
  itself, so the failure travels back up the chain one robot a round (or a cycle).

A pushed robot with no free successor pushes on towards the nearest free vertex its node
sees (``progress_holes``: the fewest robots to move, Push and Swap's clearing). A robot whose
push would move a robot home on its goal along a corridor onto the pusher's own goal goes
round that vertex instead, until it is home (its ``avoid``: its node tells it, it reports
it).

A push moves the robot in the way; the pusher follows it into the vacated vertex in the same
cycle by the confirmed acceleration (``nodes/follow.py``). With ``select_rounds`` the pushes of
a round are recorded (``fresh``) and given way to in the next round of the same cycle, so a
chain grows by one robot a round, and with ``follow_rounds`` it closes up in that cycle too. Every move is still a claim the vertex owner arbitrates under the fail-safe
rule: the progress rule only decides what is asked for and in which order.
"""

from __future__ import annotations

from collections.abc import Callable, Collection, Mapping
from dataclasses import dataclass

import numpy as np
import numpy.typing as npt

from netguide.nodes.arbitration import priority
from netguide.nodes.offers import CycleState
from netguide.nodes.params import PlannerParams
from netguide.nodes.protocol import Report, Selection
from netguide.nodes.roadmap import UNREACHABLE, Roadmap

Rank = tuple[int, int]
Dist = npt.NDArray[np.integer]


def lag(roadmap: Roadmap, r: Report) -> int:
    """Cycles ``r`` spent away from its goal beyond what coming as close as it is needed."""
    if r.vertex is None:
        return 0
    dg = roadmap.dist_to(r.goal)
    origin = r.origin if r.origin is not None else r.start
    return max(0, r.away + int(dg[r.vertex]) - int(dg[origin]))


def in_mode(roadmap: Roadmap, r: Report, after: int | None) -> bool:
    """Whether ``r`` follows the progress rule this cycle."""
    return after is not None and r.vertex != r.goal and lag(roadmap, r) >= after


def rank(roadmap: Roadmap, r: Report, mode: bool) -> Rank:
    """Higher wins. Not in progress mode: longer remaining distance to the goal, then lower id
    (the check's rule); in progress mode above all of those, by ``away``, then lower id: an
    order that moves cannot change (PIBT's), so two robots cannot take turns pushing. The id
    is scaled by ``n`` so that the ranks a chain inherits fit below its leader's."""
    if not mode:
        return priority(roadmap, r)
    return ((1 + r.away) * roadmap.n, -r.robot * roadmap.n)


def leader(rank_: Rank, n: int) -> int:
    """The robot whose progress-mode rank ``rank_`` is, or was inherited from (``n``: the
    roadmap's vertices)."""
    return (-rank_[1]) // n


def below_of(pusher: Rank) -> Rank:
    """The rank a robot pushed by one of rank ``pusher`` inherits in the same cycle: just
    below it, above every robot outside the chain (a progress-mode rank is
    ``(level, -id * n)``; a chain is shorter than ``n``, so its ranks keep the leader's id)."""
    return (pusher[0], pusher[1] - 1)


@dataclass(frozen=True)
class Push:
    """A robot on ``vertex`` asked to leave it by one on ``pusher`` of rank ``rank``."""

    vertex: int
    pusher: int
    rank: Rank
    #: made in this cycle's selection rounds (inherited as it is), not in the last cycle's
    #: (inherited one cycle older)
    fresh: bool = False


def inherited(push: Push, n: int) -> Rank:
    """The rank inherited from ``push``: one below its pusher's, whose rank grows by ``n`` a
    cycle (a push of the last cycle) or not (one of this cycle's selection rounds)."""
    level = push.rank[0] if push.fresh else push.rank[0] + n
    return below_of((level, push.rank[1]))


def _closest(
    roadmap: Roadmap, v: int, dg: Dist, keep: Callable[[int], bool], *, closer: bool
) -> int | None:
    """The successor ``u`` of ``v`` with ``keep(u)`` closest to the goal of ``dg`` (its
    distances; lowest id among equals); with ``closer`` only one closer to it than ``v``."""
    ok = [u for u in roadmap.succ[v] if keep(u) and (not closer or dg[u] < dg[v])]
    return min(ok, key=lambda u: (int(dg[u]), u)) if ok else None


def closest_free(
    roadmap: Roadmap, v: int, dg: Dist, taken: Collection[int], *, closer: bool
) -> int | None:
    """The successor of ``v`` not in ``taken`` closest to the goal of ``dg``; with ``closer``
    only one closer to it than ``v``."""
    return _closest(roadmap, v, dg, lambda u: u not in taken, closer=closer)


def push_target(
    roadmap: Roadmap,
    v: int,
    dg: Dist,
    below: Mapping[int, Rank],
    *,
    mine: Rank,
    closer: bool,
    avoid: Collection[int] = (),
) -> int | None:
    """The occupied successor of ``v`` closest to the goal of ``dg`` whose robot ranks below
    ``mine`` (``below``: vertex -> the rank of the robot on it), not in ``avoid``; with
    ``closer`` only one closer to the goal than ``v``."""
    return _closest(
        roadmap, v, dg, lambda u: u in below and below[u] < mine and u not in avoid, closer=closer
    )


def record_pushes(
    selections: Collection[Selection],
    occupants: Mapping[int, Selection],
    *,
    floor: int,
    fresh: bool = False,
) -> dict[int, Push]:
    """robot -> the push of highest rank on it: a staying selection of progress mode (or of a
    rank inherited from it: ``priority[0] >= floor``) that asks to follow into the vertex of a
    robot (``occupants``: vertex -> that robot's selection) ranking below it."""
    out: dict[int, Push] = {}
    for sel in sorted(selections, key=lambda x: x.priority, reverse=True):
        if sel.target is not None or sel.follow is None or sel.priority[0] < floor:
            continue
        occ = occupants.get(sel.follow)
        if occ is None or occ.robot in out or occ.priority > sel.priority:
            continue
        out[occ.robot] = Push(sel.follow, sel.vertex, sel.priority, fresh)
    return out


def failed_pushes(
    own: Collection[Selection],
    selections: Mapping[int, Selection],
    occupied: Mapping[int, int],
    *,
    floor: int,
) -> dict[int, int]:
    """robot -> the vertex it pushed into whose robot cannot leave (PIBT's failed inheritance):
    that robot carries at least the rank inherited from the pusher and stays with no way out
    (``follow=None``).
    ``own``: the selections of this node's robots, this cycle's and the last (the push is
    inherited a cycle after it is made), ``selections``: every known robot's this cycle."""
    out: dict[int, int] = {}
    for sel in own:
        if sel.target is not None or sel.follow is None or sel.priority[0] < floor:
            continue
        rid = occupied.get(sel.follow)
        occ = None if rid is None else selections.get(rid)
        if occ is None or occ.target is not None or occ.follow is not None:
            continue
        if occ.priority >= below_of(sel.priority):
            out[sel.robot] = sel.follow
    return out


class Progress:
    """The progress rule's share of a node's cycle (mixed into the planner)."""

    node: int
    roadmap: Roadmap
    params: PlannerParams
    own_vertices: frozenset[int]
    seen_vertices: frozenset[int]
    s: CycleState
    #: robot -> the push on it recorded in the last cycle's check (own robots on own vertices)
    pushes: dict[int, Push]
    #: robot -> (the vertex it stands on, the vertices its pushes from there failed into)
    failed: dict[int, tuple[int, frozenset[int]]]
    #: this node's robots' selections in the last cycle
    last_own: dict[int, Selection]

    def pushes_failed(self, r: Report) -> frozenset[int]:
        """The vertices ``r``'s pushes from where it stands failed into (tried again once every
        other way has failed too)."""
        got = self.failed.get(r.robot)
        return got[1] if got is not None and got[0] == r.vertex else frozenset()

    def _rank_of(self, r: Report) -> Rank:
        return rank(self.roadmap, r, in_mode(self.roadmap, r, self.params.progress_after))

    def _held_rank(self, robot: int) -> Rank:
        """The rank ``robot`` holds: its own, or the one it inherited in its last selection of
        this cycle if higher. A pushed robot inherits one below its pusher's rank, so each robot
        down a chain holds less than the one before it and more than any robot outside it: a
        robot is pushed by the one before it only, and a chain cannot close into a cycle, which
        no move could resolve."""
        own = self._rank_of(self.s.known[robot].report)
        sel = self.s.selections.get(robot)
        return own if sel is None else max(own, sel.priority)

    def _push_on(self, r: Report) -> Push | None:
        """The push ``r`` must give way to this cycle, if any: it still stands where it was
        pushed (it ranked below its pusher then)."""
        push = self.pushes.get(r.robot)
        if push is None or r.vertex != push.vertex:
            return None
        return push

    def _progress(
        self, r: Report, target: int | None, follow: int | None
    ) -> tuple[int | None, int | None, Rank]:
        """``r``'s move (``target``), push or follow vertex and rank under the progress rule,
        given max-plus's ``target`` and the acceleration's ``follow``."""
        rm = self.roadmap
        mode = in_mode(rm, r, self.params.progress_after)
        mine = rank(rm, r, mode)
        v = r.vertex
        push = self._push_on(r)
        if v is None or (push is None and not mode):
            return target, follow, mine
        s = self.s
        taken = {*s.occupied, *s.blocked, *s.obstacles}
        below = {  # the rank of the robot on each occupied successor
            u: self._held_rank(s.occupied[u]) for u in rm.succ[v] if u in s.occupied
        }
        if push is not None:  # one below the pusher's rank (one cycle older: a cycle adds n)
            mine = max(mine, inherited(push, rm.n))
            if target is not None and target != push.pusher:
                return target, None, mine
            taken.add(push.pusher)
            target, way = self._way_out(r, push, taken, below, mine)
            return target, way, mine
        dg = self._goal_dist(r)
        if target is not None and dg[target] < dg[v]:
            return target, None, mine
        free = closest_free(rm, v, dg, taken, closer=True)
        if free is not None:
            return free, None, mine
        failed = self.pushes_failed(r)
        way = push_target(rm, v, dg, below, mine=mine, closer=True, avoid=failed)
        if way is not None and not self._going_round(r) and self._walled(r, way):
            d_round = rm.dist_round(r.goal, way)  # go round ``way`` from now until home
            if d_round[v] < UNREACHABLE:
                s.avoiding[r.robot] = way
                dg = d_round
                free = closest_free(rm, v, dg, taken, closer=True)
                if free is not None:
                    return free, None, mine
                way = push_target(rm, v, dg, below, mine=mine, closer=True, avoid=failed)
        if way is None and self.params.progress_aside:
            aside = closest_free(rm, v, dg, taken, closer=False)
            if aside is not None:  # its failures from here are forgotten: back, it tries anew
                self.failed.pop(r.robot, None)
                return aside, None, mine
        if way is None and failed:  # every way failed: start over (and say so upstream)
            self.failed.pop(r.robot, None)
            return None, None, mine
        if way is None and follow not in failed and follow != self._avoided(r):
            way = follow
        return None, way, mine

    def _goal_dist(self, r: Report) -> Dist:
        """The distances by which ``r`` in progress mode moves closer to its goal: round its
        ``avoid`` (:meth:`_avoided`), if it has one, else plain."""
        x = self._avoided(r)
        rm = self.roadmap
        return rm.dist_to(r.goal) if x is None else rm.dist_round(r.goal, x)

    def _avoided(self, r: Report) -> int | None:
        """The vertex ``r``'s way home goes round: this cycle's, else the one it
        reports, while it does not stand on it and can get home that way."""
        x = self.s.avoiding.get(r.robot, r.avoid)
        v = r.vertex
        if x is None or v is None or x in (v, r.goal):
            return None
        return x if self.roadmap.dist_round(r.goal, x)[v] < UNREACHABLE else None

    def _going_round(self, r: Report) -> bool:
        """Whether ``r`` has a vertex to go round already, in effect or not (one a trip, until
        it is home: a second could send it back round the first)."""
        return self.s.avoiding.get(r.robot, r.avoid) is not None

    def _walled(self, r: Report, w: int) -> bool:
        """Whether pushing the robot on ``w``, home there, would push it along a corridor (no
        vertex on the way to step aside to) onto ``r``'s goal: it could come back only
        through that goal, and would push ``r`` off it in turn ("Going round a goal in a
        corridor")."""
        s = self.s
        rm = self.roadmap
        if self.params.on_arrival == "exit":  # a robot home leaves the roadmap next cycle
            return False
        rid = s.occupied.get(w)
        k = None if rid is None else s.known.get(rid)
        if k is None or k.report.goal != w or k.report.vertex != w:
            return False
        prev, x = r.vertex, w
        for _ in range(rm.n):
            if x == r.goal:
                return True
            nxt = [u for u in rm.succ[x] if u != prev]
            if len(nxt) != 1:
                return False
            prev, x = x, nxt[0]
        return False

    def _way_out(
        self, r: Report, push: Push, taken: Collection[int], below: Mapping[int, Rank], mine: Rank
    ) -> tuple[int | None, int | None]:
        """A pushed robot's move (``target``) or push on (``follow``): off the pusher's way
        before on it, and there a free successor before a push; the pusher's goal only when
        nothing else is left; with no free successor and ``progress_holes``, the push nearest
        a free vertex first, whatever its place in that order (navigate.md "Progress")."""
        rm = self.roadmap
        v = r.vertex
        assert v is not None
        dg = self._escape(r, push)
        last = 4 * rm.n  # the escape cost of the pusher's goal
        free = closest_free(rm, v, dg, taken, closer=False)
        failed = self.pushes_failed(r)
        avoid = {push.pusher, *failed}
        ways = [u for u in rm.succ[v] if u in below and below[u] < mine and u not in avoid]
        if free is None and ways and self.params.progress_holes:
            # the fewest robots to move first, before the whole order above (the leader's
            # goal too: kept last of all, instances were lost; docs/bench.md)
            h = self._holes(v, push.pusher, taken, mine, ways)
            dg = dg + h * (8 * rm.n)
        way = push_target(rm, v, dg, below, mine=mine, closer=False, avoid=avoid)
        off = 2 * rm.n  # the escape cost from which a vertex is on the pusher's way
        if free is not None and way is not None and dg[free] >= off and dg[way] < off:
            return None, way  # a push off the pusher's way before a free vertex on it
        if free is not None and (dg[free] < last or way is None):
            return free, None
        if way is None and failed:  # every way failed: start over (and say so upstream)
            self.failed.pop(r.robot, None)
        return None, way

    def _holes(
        self, v: int, pusher: int, taken: Collection[int], mine: Rank, ways: Collection[int]
    ) -> Dist:
        """Per vertex, how many robots a chain of pushes from it must move to reach a free
        vertex of this node's or its neighbours' regions (Push and Swap's clearing, in the
        region the node sees): a breadth-first search back from the free vertices through
        the vertices of robots ranking below ``mine``, not through ``v`` nor ``pusher``
        (``taken``: the vertices that are not free), until every vertex of ``ways`` has its
        count (``rm.n``: none)."""
        rm = self.roadmap
        s = self.s
        far = rm.n
        h = np.full(rm.n, far, dtype=np.int64)
        seen = self.seen_vertices
        frontier = [u for u in seen if u not in taken and u != v]
        for u in frontier:
            h[u] = 0
        k = 0
        left = {u for u in ways if h[u] == far}
        while frontier and left and k < far:
            k += 1
            nxt: list[int] = []
            for x in frontier:
                for p in rm.pred[x]:
                    if h[p] <= k or p in (v, pusher) or p not in s.occupied:
                        continue
                    if p not in seen or self._held_rank(s.occupied[p]) >= mine:
                        continue
                    h[p] = k
                    left.discard(p)
                    nxt.append(p)
            frontier = nxt
        return h

    def _escape(self, r: Report, push: Push) -> Dist:
        """How a pushed robot ranks the ways out: off the pusher's way first (a vertex that
        brings the chain's leader no closer to its goal), then on it, the leader's goal last;
        among equals closer to its own goal."""
        rm = self.roadmap
        dg = rm.dist_to(r.goal).astype(np.int64)
        k = self.s.known.get(leader(push.rank, rm.n))
        if k is None:
            return dg
        goal = k.report.goal
        dp = rm.dist_to(goal)
        on_way = dp < dp[push.pusher]
        cost = dg + on_way * (2 * rm.n)
        cost[goal] = dg[goal] + 4 * rm.n
        return cost

    def _record_pushes(self, *, fresh: bool = False) -> None:
        """After the selections: the pushes on this node's robots, for the next cycle (for the
        next selection round of this cycle: ``fresh``)."""
        s = self.s
        occupants = {
            v: s.selections[rid]
            for v, rid in s.occupied.items()
            if v in self.own_vertices and rid in s.selections
        }
        self.pushes = record_pushes(
            list(s.selections.values()), occupants, floor=self.roadmap.n, fresh=fresh
        )
        own = {rid: sel for rid, sel in s.selections.items() if s.known[rid].owner == self.node}
        last = [x for rid, x in self.last_own.items() if rid in own and x.vertex == own[rid].vertex]
        tried = [*last, *own.values()]
        for rid, u in failed_pushes(tried, s.selections, s.occupied, floor=self.roadmap.n).items():
            v = own[rid].vertex
            got = self.pushes_failed(s.known[rid].report)
            if u not in got:
                self.failed[rid] = (v, got | {u})
        self.last_own = own
