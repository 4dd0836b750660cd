"""FOP's Algorithm 1 for one robot, written once (seed 001, §3.1; docs/fence-patrol.md, "FOP").

The segmentation (:class:`Layout`), the barrier's :class:`Decision` (:func:`decide`, steps 2
and 5), what a decision asks of a robot (:class:`Walker`: step 1 and 4's target, step 3's
neighbour, the leg and the turn) and the moment a robot leaving the fence end lets the next
one go (:func:`clear_time`). Pure, in patrol time: :func:`netguide.patrol.fence.simulate.simulate`
drives a :class:`Walker` for every robot in one process, the robot process
(:mod:`netguide.robots.fence.robot`) one for itself over the network. The decision's steps
are described in docs/fence-patrol.md, "Decisions".
"""

from __future__ import annotations

from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass, fields, replace
from typing import Any, Literal

from netguide.patrol.fence.model import POSITION_TOLERANCE, Patrol, Robot
from netguide.patrol.fence.trajectory import Leg, LegMotion, Stay
from netguide.runtime.wire.fence import DecisionWire

StepKind = Literal["forward", "back", "reposition", "finish"]


@dataclass(frozen=True)
class Layout:
    """FOP's segmentation for ``robots`` (ascending ids): rank ``k`` patrols from segment
    ``k``; ``patrol`` has ``len(robots)`` robots and overlap ``min(o, len(robots))``."""

    patrol: Patrol
    robots: tuple[Robot, ...]
    cuts: tuple[float, ...]

    @classmethod
    def of(cls, patrol: Patrol, robots: Sequence[Robot]) -> Layout:
        """The segmentation of ``patrol``'s fence for ``robots`` (overlap capped at their
        number)."""
        r = len(robots)
        lay = patrol.with_robots(r, min(patrol.overlap, r))
        return cls(lay, tuple(robots), lay.boundaries)

    def rank(self, robot: Robot) -> int:
        return self.robots.index(robot) + 1

    def base(self, robot: Robot) -> float:
        """The left end of the robot's base segment."""
        return self.cuts[self.rank(robot) - 1]

    def far(self, robot: Robot) -> float:
        """Where step 1 takes it: ``min(o, r − i + 1)`` segments to the right."""
        r, o = self.patrol.robots, self.patrol.overlap
        return self.cuts[min(self.rank(robot) - 1 + o, r)]

    @property
    def clear_point(self) -> float:
        """The last segment's left boundary (step 3: "one segment away")."""
        return self.cuts[self.patrol.robots - 1]


@dataclass(frozen=True)
class Decision:
    """The release of barrier ``barrier``: at ``release`` the ``members`` (ready at
    ``positions``) take step ``step`` of cycle ``cycle`` on the segmentation of ``layout``;
    the run finishes after cycle ``end_cycle - 1``."""

    barrier: int
    release: float
    members: tuple[Robot, ...]
    positions: tuple[float, ...]
    layout: tuple[Robot, ...]
    step: StepKind
    cycle: int
    end_cycle: int

    @classmethod
    def first(cls, patrol: Patrol, cycles: int) -> Decision:
        """The start of a run: every robot at its base left end, cycle 0 forward."""
        team = tuple(range(1, patrol.robots + 1))
        lay = Layout.of(patrol, team)
        return cls(-1, 0.0, team, tuple(lay.base(i) for i in team), team, "forward", 0, cycles)

    def position_of(self, robot: Robot) -> float:
        return self.positions[self.members.index(robot)]

    def to_wire(self) -> DecisionWire:
        return DecisionWire(
            **{f.name: _as(list, getattr(self, f.name)) for f in fields(self)},
        )

    @classmethod
    def from_wire(cls, w: DecisionWire) -> Decision:
        return cls(**{f.name: _as(tuple, getattr(w, f.name)) for f in fields(cls)})


def _as(kind: type, value: Any) -> Any:
    """A sequence field as ``kind`` (the wire has lists, the decision tuples)."""
    return kind(value) if isinstance(value, list | tuple) else value


def decide(prev: Decision, ready: Mapping[Robot, tuple[float, float]]) -> Decision:
    """The decision after ``prev``'s step, given each ready member's ``(time, position)``.

    The release is the latest ready time (the barrier waits for the slowest robot, as in the
    exact model); ``members`` are the robots in ``ready``.
    """
    if not ready:
        raise ValueError(f"barrier {prev.barrier + 1}: nobody is ready")
    members = tuple(sorted(ready))
    release = max(ready[m][0] for m in members)
    positions = tuple(ready[m][1] for m in members)
    layout, cycle, end = prev.layout, prev.cycle, prev.end_cycle
    step: StepKind
    if prev.step == "forward":
        step = "back"
    elif prev.step in ("back", "reposition"):
        if prev.step == "back":
            cycle += 1
        if members != prev.layout:
            step, layout = "reposition", members
            end = max(end, cycle + 2)
        else:
            step = "finish" if cycle >= end else "forward"
    else:
        raise ValueError(f"barrier {prev.barrier + 1}: the run already finished")
    return Decision(prev.barrier + 1, release, members, positions, layout, step, cycle, end)


def clear_time(layout: Layout, leg: Leg) -> float:
    """When a robot on ``leg`` back from the fence end is one segment away (step 3): the
    moment the robot waiting for it at the end departs."""
    return leg.depart + leg.elapsed_to(layout.patrol, layout.clear_point)


def _everyone(_robot: Robot) -> bool:
    return True


@dataclass
class Walker:
    """Robot ``robot``'s own progress through Algorithm 1: where it stands since when, and how
    many legs and turns it made (they index its motion noise)."""

    robot: Robot
    position: float
    since: float | None = None
    legs: int = 0
    turns: int = 0

    def target(self, layout: Layout, d: Decision) -> float:
        """Where ``d`` sends it: step 1's far end, or its base left end (steps 4, reposition)."""
        return layout.far(self.robot) if d.step == "forward" else layout.base(self.robot)

    def at_end(self, patrol: Patrol, x: float) -> bool:
        return x >= patrol.fence.length - POSITION_TOLERANCE * patrol.fence.length

    def provider(
        self, patrol: Patrol, d: Decision, alive: Callable[[Robot], bool] = _everyone
    ) -> Robot | None:
        """Step 3 of a back step: the member it waits for (the next one on its left, also at
        the fence end), or None."""
        if not self.at_end(patrol, self.position):
            return None
        left = [m for m in d.members if m < self.robot and alive(m)]
        if left and self.at_end(patrol, d.position_of(left[-1])):
            return left[-1]
        return None

    def follower(
        self, patrol: Patrol, d: Decision, alive: Callable[[Robot], bool] = _everyone
    ) -> Robot | None:
        """Step 3 seen from the other side: the member that waits for this one, or None."""
        if not self.at_end(patrol, self.position):
            return None
        right = [m for m in d.members if m > self.robot and alive(m)]
        if right and self.at_end(patrol, d.position_of(right[0])):
            return right[0]
        return None

    def leg(
        self, layout: Layout, d: Decision, target: float, *, depart: float, motion: LegMotion
    ) -> Leg:
        """The move ``d`` asks for, departing at ``depart`` (not yet made: see :meth:`move`)."""
        forward = d.step == "forward" or (d.step == "reposition" and target > self.position)
        cycle = d.cycle if d.step != "reposition" else max(d.cycle - 1, 0)
        leg = Leg(self.robot, cycle, forward, self.position, target, depart, depart, motion)
        return replace(leg, arrive=depart + leg.elapsed_to(layout.patrol, target))

    def move(self, leg: Leg, turn: float) -> tuple[Stay, float]:
        """Make ``leg`` and the turn after it (``turn`` seconds): the stay it ends, and when
        the robot is ready for the barrier."""
        stay = Stay(self.robot, self.position, self.since, leg.depart)
        self.legs += 1
        self.turns += 1
        self.position, self.since = leg.end, leg.arrive
        return stay, leg.arrive + turn

    def stay_until(self, until: float) -> Stay:
        """Its stay from the last arrival to ``until`` (the end of the run)."""
        return Stay(self.robot, self.position, self.since, until)
