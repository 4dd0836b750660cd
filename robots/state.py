"""A robot's own state and how it executes actions (network-guided planning, navigate.md steps
1 and 9, and "Entry, exit and deadlocks").

A robot waits in the FIFO queue of its entry vertex until its node lets it enter; it answers
every ping with a :class:`~netguide.nodes.protocol.Report`; it executes the action it receives,
and stays where it is without one. On reaching its goal it leaves the roadmap one cycle later
(``on_arrival: exit``) or stays there as an obstacle (``on_arrival: stay``). A move to a vertex
that is not a successor of the current one is refused (the robot stays), so a corrupted action
cannot make it jump. An action that moves it (a move, an entry, its exit at its goal) it
confirms to the node that sent it (:meth:`RobotState.confirmation`; navigate.md "Confirmed
acceleration").

An actuation fault (navigate.md "Robot faults") makes it skip a move (it stays, as without an
action) or carry it out one cycle late: it then reports the move's target as ``pending``, and
at the end of the next cycle carries out that move instead of whatever action came.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Sequence
from dataclasses import dataclass

from netguide.nodes.protocol import DONE_REPORTS, Action, Confirm, Report, Status


@dataclass
class RobotState:
    robot: int
    start: int
    goal: int
    on_arrival: str = "exit"
    status: Status = Status.QUEUED
    vertex: int | None = None
    prev: int | None = None
    queued_since: int = 0
    refused: int = 0
    waited: int = 0
    #: the target of a move to carry out at the end of the next cycle (late actuation)
    pending: int | None = None
    #: moves skipped or carried out late (actuation faults applied)
    faulted: int = 0
    #: cycles since the robot was last on its goal, counted from ``origin`` (its start, or
    #: its goal when it leaves it): what the progress rule ranks robots by
    away: int = 0
    origin: int | None = None
    #: the vertex its way home goes round, as an action of its node said, until it is home
    #: (navigate.md "Progress")
    avoid: int | None = None
    #: cycles since it left the roadmap at its goal (``on_arrival: exit``)
    left: int = 0

    def place(self) -> None:
        """Put the robot on its start vertex (the MAPF convention: present from cycle 0)."""
        self.status = Status.ACTIVE
        self.vertex = self.start
        self.origin = self.start

    def report(self) -> Report:
        return Report(
            robot=self.robot,
            vertex=self.vertex,
            prev=self.prev,
            goal=self.goal,
            start=self.start,
            status=self.status,
            queued_since=self.queued_since,
            waited=self.waited,
            pending=self.pending,
            away=self.away,
            origin=self.origin,
            avoid=self.avoid,
        )

    @property
    def announces(self) -> bool:
        """Whether it still reports its departure to its goal's owner (navigate.md
        "Departures")."""
        return self.status is Status.DONE and self.left < DONE_REPORTS

    @property
    def home_vertex(self) -> int:
        """The vertex whose owner this robot answers: where it is, or its entry."""
        return self.vertex if self.vertex is not None else self.start

    def confirmation(
        self, action: Action, succ: Sequence[Sequence[int]], fault: str | None = None
    ) -> Confirm | None:
        """What the robot confirms on receiving ``action`` of the action phase, before it
        carries it out: where it goes (``None``: off the roadmap), when the action moves it;
        ``None`` for a stay, a wait or an acceleration of the last follow round (which nobody
        follows; an earlier round's is confirmed: ``action.confirm``), and for a move
        an actuation ``fault`` (``skip``, ``late``) keeps from being carried out this cycle
        (navigate.md "Robot faults")."""
        if action.kind == "wait" or (action.kind == "accel" and not action.confirm):
            return None
        if fault is not None:
            return None
        after = dataclasses.replace(self)
        after.apply(action, succ)
        if after.vertex == self.vertex and after.status is self.status:
            return None
        return Confirm(self.robot, self.vertex, after.vertex)

    def apply(
        self, action: Action | None, succ: Sequence[Sequence[int]], fault: str | None = None
    ) -> None:
        """Execute one cycle's action (``None``: no action arrived, stay); ``fault``
        (``skip``, ``late``) is an actuation fault on a move of an active robot."""
        if self.status is Status.DONE:
            self.left += 1
            return
        was_active = self.status is Status.ACTIVE
        self._apply(action, succ, fault)
        if action is not None and action.avoid is not None and 0 <= action.avoid < len(succ):
            self.avoid = action.avoid
        if self.status is not Status.ACTIVE:
            self.avoid = None
            return
        if not was_active:  # entered: the count starts at the entry
            self.away, self.origin = 0, self.start
        elif self.vertex == self.goal:
            self.away, self.origin, self.avoid = 0, self.goal, None
        else:
            self.away += 1

    def _apply(
        self, action: Action | None, succ: Sequence[Sequence[int]], fault: str | None
    ) -> None:
        if self.pending is not None:  # the late move of the last cycle, whatever came now
            self.prev, self.vertex = self.vertex, self.pending
            self.pending = None
            self.waited = 0
            return
        if self.status is Status.ACTIVE and self.vertex == self.goal and self.on_arrival == "exit":
            self.status = Status.DONE
            self.vertex = None
            return
        if action is None or action.target is None:
            if self.status is Status.ACTIVE:
                self.waited += 1
            return
        if self.status is Status.QUEUED:
            if action.kind == "enter" and action.target == self.start:
                self.status = Status.ACTIVE
                self.vertex = self.start
            else:
                self.refused += 1
            return
        cur = self.vertex
        if cur is None or action.target not in succ[cur] or action.kind == "enter":
            self.refused += 1
            self.waited += 1
            return
        if fault is not None:
            self.faulted += 1
            self.waited += 1
            if fault == "late":
                self.pending = action.target
            return
        self.prev = cur
        self.vertex = action.target
        self.waited = 0
