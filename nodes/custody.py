"""What a node holds as its region changes and robots fail (navigate.md "Node failover",
"Robot faults"): the partition it plans on, the vertices it gains after a failure (dark until
their robots are seen), its memory after a restart, dead robots (obstacles for good) and
robots that carry out a move late (held on both vertices, not planned). :class:`Custody` is
mixed into :class:`~netguide.nodes.planner.NodePlanner`.
"""

from __future__ import annotations

import numpy as np
import numpy.typing as npt

from netguide.nodes.failover import Sightings, changed_owners
from netguide.nodes.failsafe import Occupancy
from netguide.nodes.network import SensorNetwork
from netguide.nodes.offers import CycleState
from netguide.nodes.params import PlannerParams
from netguide.nodes.protocol import Report
from netguide.nodes.roadmap import Roadmap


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

    def _use(self, network: SensorNetwork) -> None:
        """Plan on ``network``'s partition: own vertices, neighbours, leaves."""
        self.network = network
        self.own_vertices = frozenset(network.vertices[self.node])
        self.neighbours = network.neighbours[self.node]
        self.leaves = network.leaves[self.node]
        self.leaf_dists = self.roadmap.dist_table(self.leaves)

    def repartition(self, network: SensorNetwork) -> None:
        """Plan on a new partition from the next cycle on (navigate.md "Node failover"): the
        vertices this node gains start dark (blocked) until every robot last seen or sent
        there has been seen again in one cycle."""
        if network is self.network:
            return
        gained = set(network.vertices[self.node]) - self.own_vertices
        moved = {
            v for v, (_a, b) in changed_owners(self.network, network).items() if b != self.node
        }
        self.sightings.hand_over(moved)
        self._use(network)
        self.mem.retarget(
            self.own_vertices,
            gained=gained,
            suspects=self.sightings.suspects(gained),
            awaiting=set(self.neighbours),
        )

    def restarted(self) -> None:
        """This node lost its memory (restarted, or back from a pause it was taken dead for):
        its whole region is dark until its robots report."""
        self.mem = Occupancy(self.own_vertices, exits=self.params.on_arrival == "exit")
        self.sightings = Sightings()
        own = self.own_vertices
        self.mem.retarget(own, gained=set(own), suspects=set(), awaiting=set(self.neighbours))

    def resumed(self) -> None:
        """This node is back from a pause (navigate.md "Node failover"): it keeps its memory,
        so a robot it may hold stays where it may stand until it is seen again (it may be
        stale: such a vertex stays blocked, never the other way round); its region is dark
        until every neighbour's info has come, naming the robots handed back if the region
        was adopted meanwhile, and those robots have been seen."""
        own = self.own_vertices
        self.mem.retarget(own, gained=set(own), suspects=set(), awaiting=set(self.neighbours))

    def lose(self, robot: int) -> None:
        """``robot`` is dead (its process is gone): it stays where it may stand, for good, an
        obstacle (navigate.md "Robot faults")."""
        self.mem.lose(robot)

    def revive(self, robot: int) -> None:
        """``robot`` is back (restarted): heard from again, it is planned again."""
        self.mem.dead.discard(robot)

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
