"""One sensor node's share of a planning cycle (network-guided planning, navigate.md "One
planning cycle", steps 1-9).

:class:`NodePlanner` is the functional core of a node: each phase method takes what the node
received in that phase and returns what it sends, keyed by destination node. It does no I/O
and reads no clock, so ``netguide simulate`` (which hands the messages over in one process),
``netguide run`` (which moves them over Zenoh under phase deadlines) and the tests execute the
very same code. A phase whose messages did not all arrive is called with what did arrive.

Phase order per cycle::

    start_cycle(reports)          -> info to neighbours
    on_info(infos)                -> candidate sets to neighbours
    on_candidates(candidates)     -> max-plus batch (iteration 1) to neighbours
    on_maxplus(batches)           -> next batch, until ``maxplus_done``   (repeated)
    select()                      -> selections to neighbours
    on_reselect(selections)       -> the next round's selections    (select_rounds - 1 times)
    on_selections(selections)     -> verdicts to neighbours   (the collision check)
    on_verdicts(verdicts)         -> acceleration grants to neighbours
    on_grants(grants)             -> actions for own robots
    on_confirms(confirms)         -> releases to neighbours   (confirmed acceleration)
    on_release(releases)          -> follow actions for own robots told to wait
                                     (on_confirms and on_release: follow_rounds times)

The collision check and the acceleration (steps 7-8) are :mod:`netguide.nodes.arbitration`;
the confirmed acceleration behind a moving robot is :mod:`netguide.nodes.follow`.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence

import numpy as np

from netguide.nodes.arbitration import (
    EXIT,
    acceleration_grants,
    check_claims,
    follow_vertex,
    queue_heads,
    ring,
    wanted,
)
from netguide.nodes.custody import Custody
from netguide.nodes.failover import Sightings
from netguide.nodes.failsafe import Occupancy
from netguide.nodes.follow import Follow
from netguide.nodes.maxplus import LocalMaxPlus
from netguide.nodes.network import SensorNetwork
from netguide.nodes.offers import CycleState, Known, Offers
from netguide.nodes.params import PlannerParams
from netguide.nodes.payoffs import (
    pairwise_factors,
    payoff_bound,
    prefixes,
)
from netguide.nodes.progress import Progress
from netguide.nodes.protocol import (
    Action,
    CandidateSet,
    MaxPlusBatch,
    NodeCycleStats,
    Report,
    Selection,
    Status,
)
from netguide.nodes.roadmap import Roadmap

#: the statuses of the reports a node passes on for others (hand-overs and sightings)
_PASSED_ON = frozenset({Status.HANDED, Status.SEEN})


class NodePlanner(Offers, Follow, Custody, Progress):
    """The planning logic of sensor node ``node``.

    ``failsafe`` (on; off only in the tests that show what it prevents) enforces the fail-safe
    rule of :mod:`netguide.nodes.failsafe` (navigate.md "Fail-safe under loss"); ``flapsafe``
    (likewise) the hand-overs that survive a liveliness flap (navigate.md "Liveliness
    flaps")."""

    def __init__(
        self,
        node: int,
        roadmap: Roadmap,
        network: SensorNetwork,
        params: PlannerParams,
        *,
        failsafe: bool = True,
        flapsafe: bool = True,
    ) -> None:
        self.node = node
        self.failsafe = failsafe
        self.flapsafe = flapsafe
        self.roadmap = roadmap
        self.params = params
        self._use(network)
        self.bound = payoff_bound(roadmap.n)
        self.s = CycleState()
        self.mem = Occupancy(self.own_vertices, exits=params.on_arrival == "exit")
        #: where robots were last seen or sent (the suspects of an adopted region)
        self.sightings = Sightings()
        #: the robots heard of in the neighbours' infos, told on in the next cycle's info
        self.relay: tuple[tuple[int, Report], ...] = ()
        self.pushes = {}
        self.failed = {}
        self.last_own = {}

    def assume(self, frame: Mapping[int, int]) -> None:
        """Before the first cycle: robot -> the vertex it stands on (the fail-safe memory)."""
        for rid, v in sorted(frame.items()):
            self.mem.assume(rid, v)
            self.sightings.seen(rid, v)

    @property
    def maxplus_done(self) -> bool:
        return self.s.done

    @property
    def stats(self) -> NodeCycleStats:
        return self.s.stats

    # -- phase 1/2: reports and info ---------------------------------------------------------

    def start_cycle(self, cycle: int, reports: Sequence[Report]) -> dict[int, tuple[Report, ...]]:
        """Take the reports of the robots that answered this node's ping."""
        s = CycleState(cycle=cycle)
        left: list[int] = []
        for r in sorted(reports, key=lambda r: r.robot):
            if r.robot in self.mem.dead or not self._plausible(r):
                continue
            if r.status is Status.ACTIVE and r.vertex is not None:
                if r.vertex in self.own_vertices:
                    s.own.append(r)
            elif r.status is Status.QUEUED and r.start in self.own_vertices:
                s.queued.append(r)
            elif r.status is Status.DONE and r.goal in self.own_vertices:
                left.append(r.robot)
        self.mem.begin(cycle)
        self.s = s
        for rid in left:  # gone for good: the vertex it left is free (navigate.md "Departures")
            self.mem.seen(rid, None)
        for r in s.own:
            s.known[r.robot] = Known(r, self.node)
            self._sighted(r)
            self._saw(r)
        for r in s.queued:
            self.mem.seen(r.robot, None)
        s.obstacles = self.mem.obstacles()
        lying = tuple(Report(rid, v, None, v, v, Status.LOST) for rid, v in self.mem.lying())
        told = {r.robot for r in (*s.own, *lying)}
        handed = tuple(r for r in self.sightings.reports() if r.robot not in told)
        own = (*s.own, *lying, *handed)  # a robot once, but a dead one on each of its vertices
        return {n: (*own, *self._relay_to(n, {r.robot for r in own})) for n in self.neighbours}

    def on_info(self, infos: Mapping[int, Sequence[Report]]) -> dict[int, tuple[CandidateSet, ...]]:
        s = self.s
        # A sighting comes in the same from every neighbour that passes it on (navigate.md
        # "Node failover"). One equal to the report of its robot taken just before it is not
        # taken again: taking a hand-over or a sighting is idempotent (suspects, holds and
        # sightings are set, not counted; the newest sighting is kept), and it depends only
        # on its own robot's state, which nothing between the two changed. So the outcome is
        # the same, at one pass per robot instead of one per neighbour.
        last: dict[int, Report] = {}
        for src, reps in sorted(infos.items()):
            if src not in self.neighbours:
                continue
            self.mem.heard(src)
            for r in reps:
                before = last.get(r.robot)
                last[r.robot] = r
                if r.status in _PASSED_ON and (before is r or before == r):
                    continue
                if self._handed_or_relayed(r, src):
                    continue
                if r.vertex in self.own_vertices:  # held by a node that owned it
                    self.mem.suspect(r.robot, vertex=r.vertex if self.flapsafe else None)
                if (
                    r.vertex is None
                    or not 0 <= r.vertex < self.roadmap.n
                    or self.owner(r.vertex) != src
                ):
                    continue
                if r.status is Status.LOST:  # where a dead robot lies, on src's vertices
                    s.obstacles.add(r.vertex)
                elif r.robot not in s.known and r.robot not in self.mem.dead and self._plausible(r):
                    self._saw(r)
                    s.known[r.robot] = Known(r, src)
                    self._sighted(r)
        self.mem.settle_dark()
        s.hear_select = frozenset(
            n
            for n in self.neighbours
            if any(
                r.status is Status.ACTIVE and r.vertex in self.facing.get(n, ())
                for r in infos.get(n, ())
            )
        )
        self.relay = self._relayed(s)
        if self.failsafe:
            s.blocked = self.mem.blocked()
        for k in s.known.values():
            here = k.report.vertex
            if here is not None:
                s.occupied[here] = k.report.robot
        out: list[CandidateSet] = []
        parked_all = self._parked()
        for r in s.own:
            if self._exiting(r) or r.vertex is None or self._late(r):
                continue
            cands = self._candidates(r, r.vertex, parked_all)
            s.cands[r.robot] = cands
            out.append(CandidateSet(r.robot, cands))
            s.stats.candidates += len(cands)
        sets = tuple(out)
        return {n: sets for n in self.neighbours}

    # -- phase 3/4: candidates and max-plus --------------------------------------------------

    def on_candidates(self, sets: Mapping[int, Sequence[CandidateSet]]) -> dict[int, MaxPlusBatch]:
        s = self.s
        for src, lst in sorted(sets.items()):
            if src not in self.neighbours:
                continue
            for cs in lst:
                k = s.known.get(cs.robot)
                if k is not None and k.owner == src:
                    s.cands[cs.robot] = cs.candidates
        own_ids = [r.robot for r in s.own if r.robot in s.cands]
        pre = {rid: prefixes(c) for rid, c in s.cands.items()}
        unary = {rid: np.asarray([c.payoff for c in s.cands[rid]]) for rid in own_ids}
        factors = pairwise_factors(own_ids, pre)
        sizes = {rid: len(c) for rid, c in s.cands.items()}
        # a choice counts as settled by the move it selects (step 7 sends first moves only)
        firsts = {rid: [c.first for c in s.cands[rid]] for rid in own_ids}
        s.mp = LocalMaxPlus(
            unary, factors, sizes, self.params.damping, floor=2.0 * self.bound, labels=firsts
        )
        s.stats.edges = len(factors)
        s.active_nbrs = set(self.neighbours)
        return self._iterate()

    def _batches(self, done: bool) -> dict[int, MaxPlusBatch]:
        s = self.s
        mp = s.mp
        if mp is None:
            return {}
        out: dict[int, MaxPlusBatch] = {}
        for n in sorted(s.active_nbrs):
            receivers = s.receivers.get(n)
            if receivers is None:
                receivers = frozenset(rid for rid, k in s.known.items() if k.owner == n)
                s.receivers[n] = receivers
            pairs, values = mp.outgoing_to(receivers)
            out[n] = MaxPlusBatch(
                iteration=mp.iterations if not done else mp.iterations + 1,
                pairs=pairs,
                values=values,
                delta=0.0 if done else mp.delta,
                done=done,
                settled=done or mp.stable >= self.params.patience,
            )
        return out

    def _iterate(self) -> dict[int, MaxPlusBatch]:
        s = self.s
        mp = s.mp
        if mp is None:
            return {}
        if not mp.keys:
            # nothing to coordinate: done at once, but tell the neighbours
            s.done = True
            s.stats.iterations = 0
            return self._batches(done=True)
        mp.step()
        s.stats.iterations = mp.iterations
        return self._batches(done=False)

    def on_maxplus(self, batches: Mapping[int, MaxPlusBatch]) -> dict[int, MaxPlusBatch]:
        """Take the neighbours' batches of the last iteration; compute and return the next
        batches, or the final (``done``) batches when this node stops iterating: converged
        here and at every active neighbour, settled here and (by its last batch) at every
        active neighbour, or at ``max_iterations``. A neighbour whose batch is missing
        (deadline, loss) keeps its last messages (navigate.md "Step 6. Max-plus")."""
        s = self.s
        mp = s.mp
        if mp is None or s.done:
            return {}
        worst = 0.0
        for src, b in sorted(batches.items()):
            if src not in s.active_nbrs:
                continue
            mp.receive(b.pairs, b.values)
            worst = max(worst, b.delta)
            s.settled_nbrs[src] = b.settled
            if b.done:
                s.active_nbrs.discard(src)
        missing = any(src not in batches for src in s.active_nbrs)
        eps = self.params.eps
        converged = (not missing) and mp.delta < eps and worst < eps
        all_settled = all(s.settled_nbrs.get(n, False) for n in s.active_nbrs)
        settled = all_settled and mp.stable >= self.params.patience
        if converged or settled or mp.iterations >= self.params.max_iterations:
            s.done = True
            s.stats.converged = converged
            s.stats.settled = settled or converged
            out = self._batches(done=True)
            return out
        mp.step()
        s.stats.iterations = mp.iterations
        return self._batches(done=False)

    def stop_maxplus(self) -> dict[int, MaxPlusBatch]:
        """The anytime cut-off: stop iterating now (deadline) and say so to the neighbours."""
        s = self.s
        if s.done:
            return {}
        s.done = True
        s.stats.converged = False
        return self._batches(done=True)

    # -- phase 5-7: selection, check, acceleration -------------------------------------------

    def select(self) -> dict[int, tuple[Selection, ...]]:
        """This round's selections of this node's robots, to every neighbour in the last
        selection round, and in a round before it only to the neighbours next to one of them
        (:meth:`select_senders` is the other end)."""
        s = self.s
        s.select_round += 1
        choice = s.mp.choice() if s.mp is not None else {}
        sels: list[Selection] = []
        for r in s.own:
            v = r.vertex
            if v is None:
                continue
            target: int | None = None
            if self._exiting(r):
                target = None
            elif r.robot in choice:
                c = s.cands[r.robot][choice[r.robot]]
                target = c.first if c.first != v else None
            follow: int | None = None
            if (
                target is None
                and self.params.acceleration
                and not self._exiting(r)
                and not self._late(r)
            ):
                follow = follow_vertex(self.roadmap, v, r.goal, s.occupied)
            if self._exiting(r) or self._late(r):
                rank = self._rank_of(r)
            else:
                target, follow, rank = self._progress(r, target, follow)
            sels.append(Selection(r.robot, v, target, follow, rank))
        for sel in sels:
            s.selections[sel.robot] = sel
        out = tuple(sels)
        if s.select_round >= self.params.select_rounds:
            return {n: out for n in self.neighbours}
        return {
            n: out
            for n in self.neighbours
            if any(r.vertex in self.border.get(n, ()) for r in s.own)
        }

    def select_senders(self) -> set[int]:
        """The neighbours whose selections of the round this node sent last it waits for.
        In the last round every neighbour: its claims are checked. In a round before the last,
        whose selections only carry pushes and ranks ("Progress": the pushes on this node's
        robots, the failures of their pushes, the ranks of the robots on their successors, all
        selections of robots on a vertex next to this node's region), only the neighbours
        whose info names a robot of theirs on such a vertex: exactly those that send it one
        (:meth:`select`), when the info came. A neighbour whose info was lost is not waited
        for in these rounds (its rounds are taken when in): a lost info costs its pushes for
        a cycle, never a wait per round."""
        if self.s.select_round >= self.params.select_rounds:
            return set(self.neighbours)
        return set(self.s.hear_select)

    def on_reselect(
        self, selections: Mapping[int, Sequence[Selection]]
    ) -> dict[int, tuple[Selection, ...]]:
        """A selection round before the last (``select_rounds``): take the neighbours'
        selections, record the pushes they make on this node's robots, and select again, so
        that a pushed robot gives way in this cycle (navigate.md "Progress")."""
        self._forget_neighbours()
        s = self.s
        for src, lst in sorted(selections.items()):
            for sel in lst:
                if self._take(src, sel.robot):
                    s.selections[sel.robot] = sel
        self._record_pushes(fresh=True)
        return self.select()

    def _forget_neighbours(self) -> None:
        """Drop the neighbours' robots' selections of the round before: a round's claims are
        those of that round's messages only, so a lost one is a claim lost, never an older
        claim taken for the latest (a verdict is on a robot, not on a vertex)."""
        s = self.s
        for rid in [rid for rid in s.selections if s.known[rid].owner != self.node]:
            del s.selections[rid]

    def _take(self, src: int, robot: int) -> bool:
        """Whether ``src``, a neighbour, owns ``robot`` (what it sends about it counts)."""
        k = self.s.known.get(robot)
        return src in self.neighbours and k is not None and k.owner == src

    def _owned_by(self, node: int, robot: int) -> bool:
        return self.s.known[robot].owner == node

    def on_selections(
        self, selections: Mapping[int, Sequence[Selection]]
    ) -> dict[int, dict[int, bool]]:
        """Arbitrate the claims on this node's vertices; returns each neighbour's verdicts."""
        self._forget_neighbours()
        s = self.s
        for src, lst in sorted(selections.items()):
            for sel in lst:
                if (
                    src in self.neighbours
                    and 0 <= sel.vertex < self.roadmap.n
                    and self.owner(sel.vertex) == src
                ):
                    self.mem.seen_selecting(sel.robot, sel.vertex)
                if self._take(src, sel.robot):
                    s.selections[sel.robot] = sel
        for sel in s.selections.values():
            self.sightings.sent(sel.robot, (sel.target, sel.follow))
        self._record_pushes()
        deny: set[int] = set()
        if self.failsafe:
            s.blocked = self.mem.blocked()
            deny = s.blocked | set(s.occupied)
        verdicts = check_claims(s.selections.values(), self.own_vertices, deny=deny)
        s.stats.enforcements += verdicts.losers
        for v, q in sorted(queue_heads(s.queued).items()):
            if v not in verdicts.claimed and self._may_enter(v):
                s.entering[q.robot] = v
                self.mem.grant(q.robot, v, q.goal)
        for rid, ok in verdicts.ok.items():
            target = s.selections[rid].target
            if ok and target is not None:
                self.mem.grant(rid, target, s.known[rid].report.goal)
            if self._owned_by(self.node, rid):
                s.granted[rid] = ok
        out = {
            n: {rid: ok for rid, ok in verdicts.ok.items() if self._owned_by(n, rid)}
            for n in self.neighbours
        }
        # a neighbour none of whose robots claimed a vertex here waits for no verdicts
        # (verdict_senders): every claim has a verdict, so exactly the empty ones are left out
        return {n: vd for n, vd in out.items() if vd}

    def verdict_senders(self) -> set[int]:
        """The neighbours whose verdicts this node waits for: the owners of its robots'
        targets. Each one sends it the verdicts on the claims it got (:meth:`on_selections`);
        no other neighbour has a verdict for it."""
        return self._owning_neighbours(sel.target for sel in self._own_selections())

    def grant_senders(self) -> set[int]:
        """The neighbours whose acceleration grants this node waits for: the owners of the
        vertices its robots follow into. Each one sends it its grants, empty or not
        (:meth:`on_verdicts`, ``follower_nodes``)."""
        return self._owning_neighbours(sel.follow for sel in self._own_selections())

    def _own_selections(self) -> list[Selection]:
        """This cycle's selections of this node's robots."""
        s = self.s
        return [s.selections[r.robot] for r in s.own if r.robot in s.selections]

    def _may_enter(self, v: int) -> bool:
        """Whether a queued robot may enter at ``v`` (free, and clear with ``entry_clearance``
        and ``entry_yield``); ``v`` is claimed by no move."""
        s = self.s
        p = self.params
        if v in s.occupied or v in s.blocked:
            return False
        if p.entry_clearance:
            near = ring(self.roadmap, v, p.entry_clearance, self.network.lng[self.node])
            if any(u in s.occupied for u in near):
                return False
        return not (
            p.entry_yield
            and wanted(self.roadmap, v, s.occupied, lambda rid: s.known[rid].report.goal)
        )

    def _leaving_to(self, w: int) -> int | None:
        """Where the robot on ``w``, one of this node's, goes this cycle: its granted move's
        target, :data:`EXIT`, or ``None`` (it stays, or ``w`` is free or not ours to tell)."""
        s = self.s
        holder = s.occupied.get(w)
        if holder is None or not self._owned_by(self.node, holder) or w in s.blocked:
            return None
        if self._exiting(s.known[holder].report):
            return EXIT
        if self.failsafe:  # a move's departure is certain only once confirmed (on_confirms)
            return None
        hsel = s.selections.get(holder)
        if hsel is not None and hsel.target is not None and s.granted.get(holder):
            return hsel.target
        return None

    def on_verdicts(self, verdicts: Mapping[int, Mapping[int, bool]]) -> dict[int, tuple[int, ...]]:
        """Take the verdicts on our robots' moves; grant accelerations into our vertices."""
        s = self.s
        for src, vd in sorted(verdicts.items()):
            if src not in self.neighbours:
                continue
            for rid, ok in vd.items():
                if rid in s.selections and self._owned_by(self.node, rid):
                    sel = s.selections[rid]
                    if sel.target is not None and self.owner(sel.target) == src:
                        s.granted[rid] = ok
        grants: list[tuple[int, int]] = []
        if self.params.acceleration:
            grants = acceleration_grants(s.selections.values(), self.own_vertices, self._leaving_to)
        for rid, w in grants:
            self.mem.grant(rid, w, s.known[rid].report.goal)
            if self._owned_by(self.node, rid):
                s.accel[rid] = w
                s.stats.accelerations += 1
        return {
            n: tuple(rid for rid, _w in grants if self._owned_by(n, rid))
            for n in sorted(self.follower_nodes())
        }

    def on_grants(self, grants: Mapping[int, Sequence[int]]) -> dict[int, Action]:
        """Every own robot's action for the next cycle (and the entries of queued robots)."""
        s = self.s
        for src, lst in sorted(grants.items()):
            if src not in self.neighbours:
                continue
            for rid in lst:
                sel = s.selections.get(rid)
                if (
                    sel is not None
                    and sel.follow is not None
                    and self.owner(sel.follow) == src
                    and s.known[rid].owner == self.node
                ):
                    s.accel[rid] = sel.follow
                    s.stats.accelerations += 1
        actions: dict[int, Action] = {}
        for r in s.own:
            sel = s.selections.get(r.robot)
            if sel is None:
                continue
            if sel.target is not None and s.granted.get(r.robot, False):
                actions[r.robot] = Action(r.robot, sel.target, "move")
            elif r.robot in s.accel:
                actions[r.robot] = Action(r.robot, s.accel[r.robot], "accel")
            elif self._may_follow(sel):
                actions[r.robot] = Action(r.robot, None, "wait")
                s.waiting.add(r.robot)
            else:
                actions[r.robot] = Action(r.robot, None, "stay")
        for rid, v in sorted(s.entering.items()):
            actions[rid] = Action(rid, v, "enter")
        actions = self._with_avoids(actions)
        s.actions = dict(actions)
        self._remember(actions)
        return actions

    def _may_follow(self, sel: Selection) -> bool:
        """Whether a staying robot may be released into ``sel.follow`` this cycle: its robot
        was selected to move, and not onto the follower's vertex, or (with more than one follow
        round) it may follow in turn a robot so selected, at most ``follow_rounds - 1`` robots
        down the line (on_confirms decides)."""
        if not (self.failsafe and self.params.acceleration) or sel.follow is None:
            return False
        s = self.s
        seen = {sel.robot}
        cur = sel
        for step in range(self.params.follow_rounds):
            holder = None if cur.follow is None else s.occupied.get(cur.follow)
            hsel = None if holder is None else s.selections.get(holder)
            if hsel is None and step > 0:
                return True  # down the line, past what this node sees: it may move
            if hsel is None or hsel.robot in seen:
                return False
            if hsel.target is not None:
                return hsel.target != cur.vertex
            if hsel.follow is None or hsel.follow == cur.vertex:
                return False
            seen.add(hsel.robot)
            cur = hsel
        return False

    def _remember(self, actions: Mapping[int, Action]) -> None:
        """Where this node's robots may stand next cycle (navigate.md "Fail-safe under loss"):
        on their vertex, or on the target of the action they may or may not receive."""
        planned: dict[int, set[int]] = {}
        gone: list[int] = []
        for r in self.s.own:
            if r.vertex is None:
                continue
            if self._exiting(r):
                gone.append(r.robot)
                continue
            act = actions.get(r.robot)
            if act is not None:
                self.sightings.sent(r.robot, (act.target,))
            held = {r.vertex}
            if act is not None and act.target is not None:
                held.add(act.target)
            if self._late(r) and r.pending is not None:
                held.add(r.pending)
            planned[r.robot] = held
        self.mem.project(planned, gone)
