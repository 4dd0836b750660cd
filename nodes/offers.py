"""What one sensor node knows in a cycle, and the candidate paths it offers its robots
(navigate.md "One planning cycle", step 3).

:class:`Offers` is the part of :class:`~netguide.nodes.planner.NodePlanner` that turns what the
node knows (:class:`CycleState`) into each own robot's candidates with their unary payoffs; the
paths themselves are :mod:`netguide.nodes.candidates`, the payoffs :mod:`netguide.nodes.payoffs`.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
import numpy.typing as npt

from netguide.nodes.candidates import Lane, Offer, candidate_paths
from netguide.nodes.maxplus import LocalMaxPlus
from netguide.nodes.network import SensorNetwork
from netguide.nodes.params import PlannerParams
from netguide.nodes.payoffs import keep_right_costs, stay_value, unary_payoffs
from netguide.nodes.protocol import Action, Candidate, NodeCycleStats, Report, Selection
from netguide.nodes.roadmap import Roadmap


@dataclass
class Known:
    """A robot this node knows of this cycle: its report and the node that owns it."""

    report: Report
    owner: int


@dataclass
class CycleState:
    """What one node knows and decided in the current cycle."""

    cycle: int = 0
    own: list[Report] = field(default_factory=list)
    queued: list[Report] = field(default_factory=list)
    known: dict[int, Known] = field(default_factory=dict)
    occupied: dict[int, int] = field(default_factory=dict)  # vertex -> robot
    blocked: set[int] = field(default_factory=set)  # own vertices a robot unheard of may hold
    obstacles: set[int] = field(default_factory=set)  # where dead robots lie (own and nbrs')
    cands: dict[int, tuple[Candidate, ...]] = field(default_factory=dict)
    mp: LocalMaxPlus | None = None
    active_nbrs: set[int] = field(default_factory=set)
    receivers: dict[int, frozenset[int]] = field(default_factory=dict)  # neighbour -> its robots
    #: neighbour -> whether its last max-plus batch of the cycle said ``settled``
    settled_nbrs: dict[int, bool] = field(default_factory=dict)
    received_delta: float = 0.0
    done: bool = False
    selections: dict[int, Selection] = field(default_factory=dict)
    granted: dict[int, bool] = field(default_factory=dict)  # own robot -> its move stands
    entering: dict[int, int] = field(default_factory=dict)  # robot -> entry vertex
    accel: dict[int, int] = field(default_factory=dict)  # own robot -> vertex it follows into
    actions: dict[int, Action] = field(default_factory=dict)  # own robot -> its action
    waiting: set[int] = field(default_factory=set)  # own robots told to wait for a follow
    released: dict[int, int] = field(default_factory=dict)  # own robot -> vertex released to it
    follow_round: int = 0  # the follow rounds done this cycle
    select_round: int = 0  # the selection rounds sent this cycle
    # the neighbours whose selections of a round before the last this node waits for: those
    # whose info names a robot next to this node's region (Planner.on_info)
    hear_select: frozenset[int] = frozenset()
    chained: set[int] = field(default_factory=set)  # own robots the last follow round moved
    #: own robot -> the vertex the progress rule sent its way round this cycle (its actions
    #: carry it as ``avoid``; navigate.md "Progress")
    avoiding: dict[int, int] = field(default_factory=dict)
    # robot -> (neighbour, sighting) relayed to this node this cycle, off its vertices: passed on
    forward: dict[int, tuple[int, Report]] = field(default_factory=dict)
    stats: NodeCycleStats = field(default_factory=NodeCycleStats)


class Offers:
    """The candidate offers of one node (mixed into the planner, which sets the fields)."""

    node: int
    roadmap: Roadmap
    network: SensorNetwork
    params: PlannerParams
    leaves: tuple[int, ...]
    leaf_dists: npt.NDArray[np.int32]
    bound: float
    s: CycleState
    #: the roadmap without the vertices of dead robots, and its leaf distances, per obstacle set
    _routes: (
        tuple[tuple[frozenset[int], tuple[int, ...]], Roadmap, npt.NDArray[np.int32]] | None
    ) = None

    def _routing(self) -> tuple[Roadmap, npt.NDArray[np.int32]]:
        """The roadmap candidates are made on: without the vertices where dead robots lie
        (navigate.md "Robot faults"), so paths go round them; with its leaf distances."""
        obs = frozenset(self.s.obstacles)
        if not obs:
            return self.roadmap, self.leaf_dists
        key = (obs, tuple(self.leaves))  # the leaves change with the partition (failover)
        if self._routes is None or self._routes[0] != key:
            rm = self.roadmap.without(obs)
            self._routes = (key, rm, rm.dist_table(self.leaves))
        return self._routes[1], self._routes[2]

    # -- what the node knows about its robots ------------------------------------------------

    def _parked(self) -> set[int]:
        """The vertices where a known robot stands parked on its goal (``on_arrival: stay``).

        A robot held up by one keeps its wait paths into that vertex for as long as it waits:
        they are how it tells the parked robot to step aside, and a parked robot never waits for
        it in turn. With ``detours`` a robot is also offered the shortest path around them."""
        if self.params.on_arrival != "stay":
            return set()
        return {v for v, rid in self.s.occupied.items() if self.s.known[rid].report.goal == v}

    def _flowing(self, r: Report) -> set[int]:
        """The successors of ``r``'s vertex on a shortest path to its goal whose robot moved in
        the last cycle or leaves the roadmap now (``follow_waits``): a robot that is likely to
        move on, so that waiting to follow it is worth offering again although ``r`` has
        waited already. A robot held up by robots that wait themselves gets no such path, so
        a chain of robots cannot put a conflict off for ever by waiting for each other."""
        v = r.vertex
        if v is None:
            return set()
        dg = self.roadmap.dist_to(r.goal)
        out: set[int] = set()
        for u in self.roadmap.succ[v]:
            rid = self.s.occupied.get(u)
            if rid is None or dg[u] >= dg[v]:
                continue
            rep = self.s.known[rid].report
            if rep.waited == 0 or self._exiting(rep):
                out.add(u)
        return out

    def _exiting(self, r: Report) -> bool:
        return self.params.on_arrival == "exit" and r.vertex == r.goal

    def _offer(self, r: Report, v: int, parked_all: set[int], lane: Lane | None) -> Offer:
        """The candidates ``r``, at ``v``, is offered besides its shortest paths."""
        p = self.params
        wait_into = {u for u in self.roadmap.succ[v] if u in parked_all}
        if p.follow_waits and r.waited > 0:
            wait_into |= self._flowing(r)
        return Offer(
            horizon=p.horizon,
            sidesteps=p.sidesteps,
            waits=p.waits and (r.waited == 0 or bool(wait_into)),
            park_radius=p.park_radius if r.waited >= p.park_after else 0,
            ties=p.ties,
            wait_into=None if r.waited == 0 else wait_into,
            parked=parked_all - {v} if p.detours else (),
            lane=lane,
        )

    def _candidates(self, r: Report, v: int, parked_all: set[int]) -> tuple[Candidate, ...]:
        """The candidate paths of own robot ``r`` at ``v``, with their unary payoffs."""
        p = self.params
        k = self.params.keep_right
        lane = Lane.keep_right(self.roadmap, r.start, r.goal, k) if k > 0 else None
        roadmap, leaf_dists = self._routing()
        raw = candidate_paths(
            roadmap,
            v,
            r.goal,
            leaves=self.leaves,
            leaf_dists=leaf_dists,
            goal_in_lng=r.goal in self.network.lng[self.node],
            occupied={u for u in (*self.s.occupied, *self.s.blocked, *self.s.obstacles) if u != v},
            offer=self._offer(r, v, parked_all, lane),
        )
        dg = roadmap.dist_to(r.goal)
        extra = keep_right_costs(raw, lane, dg) if lane is not None else None
        return tuple(
            unary_payoffs(
                raw,
                prev=r.prev,
                at_goal_stays=(v == r.goal),
                stay_value=stay_value(r, p, bound=self.bound, dist_goal=dg, lane=lane),
                bound=self.bound,
                backtrack_factor=p.backtrack_factor,
                noise=p.noise,
                seed=p.seed,
                cycle=self.s.cycle,
                robot=r.robot,
                extra=extra,
            )
        )
