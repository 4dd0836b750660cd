"""What a node holds as its region changes and robots fail (navigate.md "Node failover",
"Robot faults"): the partition it plans on, the vertices it gains after a failure (dark until
their robots are seen), its memory after a restart, dead robots (obstacles for good) and
robots that carry out a move late (held on both vertices, not planned). :class:`Custody` is
mixed into :class:`~netguide.nodes.planner.NodePlanner`.
"""

from __future__ import annotations

from collections.abc import Iterable

import numpy as np
import numpy.typing as npt

from netguide.nodes.failover import Sightings, changed_owners
from netguide.nodes.failsafe import Occupancy
from netguide.nodes.network import SensorNetwork, borders
from netguide.nodes.offers import CycleState
from netguide.nodes.params import PlannerParams
from netguide.nodes.protocol import Report, Status
from netguide.nodes.roadmap import Roadmap

#: how many cycles a relayed sighting is passed on for (a hop a cycle: it reaches that many
#: regions on), navigate.md "Node failover"
RELAY_CYCLES = 8


class Custody:
    """The region and the robot faults of one node (the planner sets the fields)."""

    node: int
    s: CycleState
    mem: Occupancy
    params: PlannerParams
    roadmap: Roadmap
    network: SensorNetwork
    neighbours: tuple[int, ...]
    own_vertices: frozenset[int]
    leaves: tuple[int, ...]
    leaf_dists: npt.NDArray[np.int32]
    sightings: Sightings
    failsafe: bool
    flapsafe: bool
    relay: tuple[tuple[int, Report], ...]

    #: neighbour -> this node's vertices with a move to or from its region
    border: dict[int, frozenset[int]]
    #: neighbour -> its vertices with a move to or from this node's region
    facing: dict[int, frozenset[int]]

    def _use(self, network: SensorNetwork) -> None:
        """Plan on ``network``'s partition: own vertices, neighbours, leaves."""
        self.network = network
        self.own_vertices = frozenset(network.vertices[self.node])
        self.neighbours = network.neighbours[self.node]
        self.leaves = network.leaves[self.node]
        self.leaf_dists = self.roadmap.dist_table(self.leaves)
        self.border, self.facing = borders(self.roadmap, network, self.node)
        #: its vertices and its neighbours': where it knows every robot
        self.seen_vertices = frozenset(
            {*self.own_vertices, *(u for n in self.neighbours for u in network.vertices[n])}
        )

    def repartition(self, network: SensorNetwork, exposed: Iterable[int] = ()) -> None:
        """Plan on a new partition from the next cycle on (navigate.md "Node failover"): the
        vertices this node gains start dark (blocked) until every robot last seen or sent
        there has been seen again in one cycle; so do the ``exposed`` ones, its own vertices
        that a node back from the dead may have adopted meanwhile (it may have taken this
        node as dead too: a liveliness flap both ways), until its info names what it left
        there."""
        bare = set(exposed) & set(network.vertices[self.node])
        if network is self.network and not bare:
            return
        gained = (set(network.vertices[self.node]) - self.own_vertices) | bare
        moved = {
            v for v, (_a, b) in changed_owners(self.network, network).items() if b != self.node
        }
        self.sightings.hand_over(moved, self.s.cycle + 1)
        self._use(network)
        self.mem.retarget(
            self.own_vertices,
            gained=gained,
            suspects=self.sightings.suspects(gained),
            awaiting=set(self.neighbours),
        )

    def hand_back(self, vertices: set[int]) -> None:
        """A neighbour restarted although this node never took it for dead (its token went
        and came back within ``HEARTBEAT_BOUND`` cycles): it lost its memory, so this node
        names to it, in every info until it sees them again, the robots it saw or sent onto
        its ``vertices`` (navigate.md "Node failover", "Liveliness flaps")."""
        if self.flapsafe:
            self.sightings.hand_over(vertices, self.s.cycle + 1)

    def restarted(self) -> None:
        """This node lost its memory (restarted, or back from a pause it was taken dead for):
        its whole region is dark until its robots report."""
        self.mem = Occupancy(self.own_vertices, exits=self.params.on_arrival == "exit")
        self.sightings = Sightings()
        own = self.own_vertices
        self.mem.retarget(own, gained=set(own), suspects=set(), awaiting=set(self.neighbours))

    def resumed(self) -> None:
        """This node is back from a pause (navigate.md "Node failover"): the robots it may
        hold (its memory may be stale) become suspects, and its region is dark until every
        neighbour's info has come, naming the robots handed back if the region was adopted
        meanwhile, and every suspect has been seen since, here or relayed (dead robots keep
        their vertices)."""
        own = self.own_vertices
        held = {rid for rid in self.mem.may if rid not in self.mem.dead}
        self.mem.may = {rid: vs for rid, vs in self.mem.may.items() if rid not in held}
        self.mem.retarget(own, gained=set(own), suspects=held, awaiting=set(self.neighbours))

    def lose(self, robot: int) -> None:
        """``robot`` is dead (its process is gone): it stays where it may stand, for good, an
        obstacle (navigate.md "Robot faults")."""
        self.mem.lose(robot)

    def revive(self, robot: int) -> None:
        """``robot`` is back (restarted): heard from again, it is planned again."""
        self.mem.dead.discard(robot)

    def _saw(self, r: Report) -> None:
        """Where ``r``'s robot stands now, for :class:`Sightings`; a robot on its goal that
        leaves the roadmap there (``on_arrival: exit``) is gone from the next cycle, so it
        is nobody's suspect."""
        if r.vertex is None:
            return
        if self.params.on_arrival == "exit" and r.vertex == r.goal and r.pending is None:
            self.sightings.gone(r.robot)
        else:
            self.sightings.seen(r.robot, r.vertex)

    def _handed_or_relayed(self, r: Report, src: int) -> bool:
        """Take a neighbour's hand-over or relayed sighting (navigate.md "Node failover");
        whether ``r`` was one. A hand-over on one of this node's vertices makes its robot a
        suspect unless it was seen since; a sighting relayed from the last cycle, off this
        node's vertices, accounts for a suspect."""
        if r.status is Status.HANDED:
            if r.vertex in self.own_vertices:
                held = r.vertex if self.flapsafe else None
                self.mem.suspect(r.robot, since=r.queued_since, vertex=held)
            return True
        if r.status is not Status.SEEN:
            return False
        mine = self.own_vertices
        if r.vertex in mine or r.pending in mine:
            if r.queued_since >= self.s.cycle - 1:  # one passed on from further is no news here
                where = r.vertex if r.vertex in mine else r.pending
                self.mem.suspect(r.robot, vertex=where if self.flapsafe else None)
        elif 0 <= r.queued_since < self.s.cycle and self._plausible(r) and r.vertex is not None:
            self.mem.seen_elsewhere(r.robot, r.queued_since)
            prior = self.s.forward.get(r.robot)
            if prior is None or prior[1].queued_since < r.queued_since:
                self.s.forward[r.robot] = (src, r)
            if r.robot not in self.s.known:  # where it may be now: one move on at most
                self._saw(r)
                if r.robot in self.sightings.where:
                    self.sightings.sent(r.robot, (*self.roadmap.succ[r.vertex], r.pending))
        return True

    def _relay_to(self, node: int, told: set[int]) -> tuple[Report, ...]:
        """The sightings to relay to neighbour ``node``: those not from it, of robots not
        otherwise in the info."""
        return tuple(r for src, r in self.relay if src != node and r.robot not in told)

    def _relayed(self, s: CycleState) -> tuple[tuple[int, Report], ...]:
        """The robots this node heard of this cycle on its neighbours' vertices, as sightings
        to relay in its next info (status ``seen``, ``queued_since`` this cycle), each with
        the neighbour it came from; and the sightings relayed to it this cycle of robots it
        did not hear of otherwise, passed on as they came (their cycle kept) while younger
        than :data:`RELAY_CYCLES`, so that a sighting goes as far as a suspect may have gone
        (navigate.md "Node failover")."""
        direct = tuple(
            (
                k.owner,
                Report(
                    k.report.robot,
                    k.report.vertex,
                    None,
                    k.report.goal,
                    k.report.start,
                    Status.SEEN,
                    queued_since=s.cycle,
                    pending=k.report.pending,
                ),
            )
            for _rid, k in sorted(s.known.items())
            if k.owner != self.node and k.report.vertex is not None
        )
        mine = {rid for rid, k in s.known.items() if k.owner == self.node}
        passed = tuple(
            (src, r)
            for rid, (src, r) in sorted(s.forward.items())
            if rid not in s.known and rid not in mine and s.cycle - r.queued_since < RELAY_CYCLES
        )
        return direct + passed

    def _plausible(self, r: Report) -> bool:
        """A pending move must be a move from the robot's vertex (else the report is not
        taken: the robot is not heard from)."""
        p = r.pending
        v = r.vertex
        return p is None or (
            v is not None and 0 <= v < self.roadmap.n and p in self.roadmap.succ[v]
        )

    def _late(self, r: Report) -> bool:
        """Whether ``r`` carries out a move late this cycle (so it is held on both vertices
        and not planned)."""
        return self.failsafe and r.pending is not None

    def _sighted(self, r: Report) -> None:
        """Take a fresh report into the fail-safe memory and this cycle's occupancy."""
        pending = r.pending if self._late(r) else None
        self.mem.seen(r.robot, r.vertex, r.goal, pending=pending)
        if pending is not None:
            self.s.occupied[pending] = r.robot
