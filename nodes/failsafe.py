"""The fail-safe rule (navigate.md "Fail-safe under loss"): what the owner of a vertex
remembers about who may stand on it, so that no lost, late, duplicated or reordered message can
make it grant a move that meets another robot.

Every way onto a vertex goes through its owner: a move needs the owner's verdict, an
acceleration its grant, an entry its admission, and a robot that receives no action stays. So
the owner alone can tell, without any message from its neighbours, every robot that may stand
on one of its vertices. :class:`Occupancy` keeps, per robot, those of the node's vertices
where it may stand at the start of the current cycle:

* a fresh sighting of this cycle (the robot's own report, or a neighbour's info or selection
  about a robot it owns) pins the robot to its vertex;
* an own robot the node planned may, next cycle, stand on its vertex or on its action's target
  (the action may be lost); a robot leaving the roadmap at its goal (an exit) is gone;
* a robot the node let into one of its vertices (a won claim, an acceleration, an entry, a
  follow) may stand there next cycle;
* a robot's confirmation of the action it carries out pins it to the action's target for the
  next cycle (certain), or, for a confirmed exit, removes it;
* a robot not heard from keeps its vertices, except its goal when robots leave the roadmap at
  their goal (``on_arrival: exit``): a robot on its goal at the start of a cycle is off the
  roadmap from the next, whatever it hears;
* a robot that left the roadmap and says so (its report of status ``done`` to its goal's
  owner, navigate.md "Departures") is gone: certain, it never comes back.

A vertex where a robot not heard from this cycle may stand is *blocked*: no claim on it is
granted, no queued robot enters it, nobody accelerates or follows into it.

Robot faults (navigate.md "Robot faults"): a robot that carries a move out late reports the
move's target as pending, and is held on both vertices (:meth:`Occupancy.seen`); a sighting
from a neighbour's selection does not release a vertex the node let the robot into last cycle,
since that robot may still be on its way. A dead robot (:meth:`Occupancy.lose`) keeps every
vertex where it may stand for the rest of the run, even its goal: an obstacle.
"""

from __future__ import annotations

from collections.abc import Collection, Mapping
from dataclasses import dataclass, field


@dataclass
class Occupancy:
    """Of the node's vertices ``own``, those where each robot may stand at the start of the
    current cycle."""

    own: frozenset[int]
    #: robots leave the roadmap at their goal (``on_arrival: exit``)
    exits: bool = False
    may: dict[int, set[int]] = field(default_factory=dict)
    goals: dict[int, int] = field(default_factory=dict)
    fresh: set[int] = field(default_factory=set)
    #: robots this node let into one of its vertices this cycle, with the vertices
    let_in: dict[int, set[int]] = field(default_factory=dict)
    #: vertices adopted from a dead node (or all, after a restart) not yet accounted for
    dark: set[int] = field(default_factory=set)
    #: vertices adopted from a dead node whose death certificate this node does not hold for
    #: the current cycle: blocked for the cycle (navigate.md "Death certificates"; set by the
    #: process shell before the check)
    fenced: set[int] = field(default_factory=set)
    #: robots that must be seen in one cycle before the dark vertices clear
    suspects: set[int] = field(default_factory=set)
    #: neighbours whose info (which names the robots they handed over) has not come since
    awaiting: set[int] = field(default_factory=set)
    #: the first cycle planned with the dark vertices (``None``: not yet begun)
    dark_since: int | None = None
    #: the current cycle
    cycle: int = -1
    #: robot -> the last cycle it was seen (here, or relayed: navigate.md "Node failover")
    seen_at: dict[int, int] = field(default_factory=dict)

    #: robots the node let into one of its vertices last cycle
    let_in_before: dict[int, set[int]] = field(default_factory=dict)
    #: robots known dead: they keep their vertices for good
    dead: set[int] = field(default_factory=set)
    #: robot -> vertex -> cycle: held there by a hand-over to this node while nothing was dark,
    #: until seen at a cycle from that one on (navigate.md "Liveliness flaps")
    holds: dict[int, dict[int, int]] = field(default_factory=dict)

    def retarget(
        self, own: frozenset[int], *, gained: set[int], suspects: set[int], awaiting: set[int]
    ) -> None:
        """The node's vertices are now ``own`` (navigate.md "Node failover"): ``gained`` ones
        are dark, blocked, until an info came from every node of ``awaiting`` (they name the
        robots they may have sent there) and every robot of ``suspects`` and of those infos has
        been seen in one cycle (a robot standing on one reports and pins it); what it held on
        vertices it lost is forgotten."""
        self.own = own
        self.may = {rid: vs & own for rid, vs in self.may.items() if vs & own}
        self.goals = {rid: g for rid, g in self.goals.items() if rid in self.may}
        self.dark = (self.dark & own) | gained
        self.suspects |= suspects
        self.awaiting = set(awaiting) if self.dark else set()
        if gained:
            self.dark_since = None  # the next cycle's

    def heard(self, node: int) -> None:
        """An info came from ``node``."""
        self.awaiting.discard(node)

    def _accounted(self, robot: int, since: int) -> bool:
        """Whether ``robot`` was seen at a cycle from ``since`` on and from the darkening on:
        then it stood off the dark vertices, or on one and is held there, and nobody can have
        let it onto one since (only this node could, and it lets nobody in)."""
        at = self.seen_at.get(robot)
        return at is not None and self.dark_since is not None and at >= max(since, self.dark_since)

    def suspect(self, robot: int, since: int | None = None, vertex: int | None = None) -> None:
        """``robot`` may stand on a dark vertex (the node that had it says so; ``since``: the
        cycle the sender's knowledge is older than, for a hand-over; ``vertex``: where).

        A dead robot said to lie on ``vertex``, one of this node's, is held there for good (an
        obstacle). When nothing is dark (the sender took this node for dead, or its vertices
        for its own, while this node did not notice: navigate.md "Liveliness flaps"), a robot
        said to be on ``vertex`` is held there, as a robot not heard from, until it is seen
        here or elsewhere at a cycle from ``since`` (default: this cycle) on."""
        if robot in self.fresh:
            return
        v = vertex if vertex is not None and vertex in self.own else None
        if robot in self.dead and v is not None:
            self.may.setdefault(robot, set()).add(v)
            return
        if not self.dark:
            after = self.cycle if since is None else since
            if v is not None and robot not in self.dead and self.seen_at.get(robot, -1) < after:
                self.may.setdefault(robot, set()).add(v)
                held = self.holds.setdefault(robot, {})
                held[v] = max(held.get(v, after), after)
            return
        if since is not None and self._accounted(robot, since):
            return
        self.suspects.add(robot)

    def seen_elsewhere(self, robot: int, cycle: int) -> None:
        """A neighbour relays that ``robot`` stood at ``cycle`` on a vertex that is none of
        this node's (navigate.md "Node failover"): it accounts for it as a suspect, and
        releases the vertices it was held on by a hand-over older than that."""
        if cycle > self.seen_at.get(robot, -1):
            self.seen_at[robot] = cycle
        if self._accounted(robot, cycle):
            self.suspects.discard(robot)
        held = self.holds.get(robot)
        if held:
            for v in [v for v, since in held.items() if cycle >= since]:
                del held[v]
                self.may.get(robot, set()).discard(v)
            if not held:
                del self.holds[robot]
            if robot in self.may and not self.may[robot]:
                del self.may[robot]

    def settle_dark(self) -> None:
        """After this cycle's reports and infos: a suspect seen since the darkening is
        accounted for; the dark vertices clear once every suspect is and every awaited info
        has come."""
        self.suspects -= self.fresh
        if self.dark and not self.awaiting and not self.suspects:
            self.dark = set()
            self.dark_since = None

    def begin(self, cycle: int | None = None) -> None:
        """A new cycle: nobody is heard from yet."""
        if cycle is not None:
            self.cycle = cycle
            if self.dark and self.dark_since is None:
                self.dark_since = cycle
        self.fresh = set()
        self.let_in_before = self.let_in
        self.let_in = {}

    def seen(
        self,
        robot: int,
        vertex: int | None,
        goal: int | None = None,
        *,
        pending: int | None = None,
    ) -> None:
        """A sighting of this cycle: ``robot`` stands on ``vertex`` (``None``: off the roadmap,
        queued) and, when ``pending`` is given, moves on to it at the end of this cycle (a late
        move); ``goal``, when the sighting tells it."""
        if robot in self.dead:
            return
        self.fresh.add(robot)
        self.seen_at[robot] = self.cycle
        self.holds.pop(robot, None)
        if goal is not None:
            self.goals[robot] = goal
        held = {v for v in (vertex, pending) if v is not None and v in self.own}
        if held:
            self.may[robot] = held
        else:
            self.may.pop(robot, None)

    def seen_selecting(self, robot: int, vertex: int) -> None:
        """A neighbour's selection places ``robot`` on ``vertex``. A selection does not tell a
        late move, so a robot let into one of this node's vertices last cycle is not pinned by
        one (it may be on its way there)."""
        if robot not in self.let_in_before:
            self.seen(robot, vertex)

    def lose(self, robot: int) -> None:
        """``robot`` is dead: wherever it may stand now, it stays for good."""
        self.dead.add(robot)

    def obstacles(self) -> set[int]:
        """The node's vertices where a dead robot may stand."""
        return {v for rid in self.dead for v in self.may.get(rid, ())}

    def lying(self) -> list[tuple[int, int]]:
        """``(robot, vertex)`` for every dead robot and each of the node's vertices it may
        stand on, in order."""
        return sorted((rid, v) for rid in self.dead for v in self.may.get(rid, ()))

    def assume(self, robot: int, vertex: int) -> None:
        """What the node is told before the first cycle: ``robot`` stands on ``vertex``."""
        if vertex in self.own:
            self.may[robot] = {vertex}

    def unheard(self) -> set[int]:
        """The robots that may stand on one of the node's vertices but were not heard from
        this cycle (the node waits for their reports next cycle)."""
        return {rid for rid in self.may if rid not in self.fresh}

    def blocked(self) -> set[int]:
        """The node's vertices where a robot not heard from this cycle may stand."""
        held = {v for rid, vs in self.may.items() if rid not in self.fresh for v in vs}
        return held | self.dark | self.fenced

    def grant(self, robot: int, vertex: int, goal: int | None = None) -> None:
        """This node let ``robot`` into ``vertex``, one of its own, this cycle (``goal``: the
        robot's, when known, so that an exit from ``vertex`` is known to free it)."""
        if vertex in self.own:
            self.let_in.setdefault(robot, set()).add(vertex)
            if goal is not None:
                self.goals.setdefault(robot, goal)

    def settle(self, robot: int, vertex: int | None) -> None:
        """After :meth:`project`: ``robot`` confirmed it carries out its action and stands on
        ``vertex`` next cycle (``None``: it left the roadmap). Certain: its other vertices are
        free."""
        if vertex is not None and vertex in self.own:
            self.may[robot] = {vertex}
        else:
            self.may.pop(robot, None)

    def admit(self, robot: int, vertex: int, goal: int | None = None) -> None:
        """After :meth:`project`: this node let ``robot`` follow into ``vertex``, one of its
        own; it may stand there next cycle (or where it was, if the follow action is lost)."""
        if vertex in self.own:
            self.may.setdefault(robot, set()).add(vertex)
            if goal is not None:
                self.goals.setdefault(robot, goal)

    def project(self, planned: Mapping[int, Collection[int]], gone: Collection[int]) -> None:
        """The end of the cycle: where every robot may stand at the start of the next.

        ``planned``: own robots and the vertices their action may leave them on (their vertex
        and the action's target); ``gone``: robots certainly off the roadmap (exits)."""
        nxt: dict[int, set[int]] = {}
        for rid, held in self.may.items():
            goal = self.goals.get(rid) if self.exits and rid not in self.dead else None
            nxt[rid] = {v for v in held if v != goal}
        for rid, targets in planned.items():
            nxt[rid] = {v for v in targets if v in self.own} | (
                self.may.get(rid, set()) if rid in self.dead else set()
            )
        for rid, entered in self.let_in.items():
            nxt.setdefault(rid, set()).update(entered)
        for rid in gone:
            if rid not in self.dead:
                nxt.pop(rid, None)
        self.may = {rid: vs for rid, vs in nxt.items() if vs}
        self.goals = {rid: g for rid, g in self.goals.items() if rid in self.may}
