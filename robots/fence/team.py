"""The fence team's shared values and its barrier decision (docs/fence-patrol.md, "In the
runtime"; FOP: seed 001, §3.1 Algorithm 1, steps 2 and 5).

The barrier is *team-scoped and leader-based*: every robot that finished a step sends its
ready time and position to the leader, the lowest-id member it believes alive; the leader,
holding every member's, takes the :class:`Decision` of :func:`decide` and sends it to each.
:func:`decide` is a pure function of the previous decision and the ready robots, so whoever
takes it (a new leader after a death, a test) takes the same one.

A decision names the next *step*:

- ``forward`` / ``back``: FOP steps 1 and 3-4 on the segmentation of ``layout`` (``len(layout)``
  segments of equal travel time, overlap ``min(o, len(layout))``, robot rank in ``layout``
  = its segment);
- ``reposition``: the members differ from the layout at a step-5 barrier (robots at their base
  left ends): each moves to the base left end of its rank among the survivors, then a barrier,
  then FOP goes on with ``len(members)`` segments;
- ``finish``: the configured cycles are done.

After a forward step the back step keeps the old layout even if a member was lost (the dead
robot is off the line); the re-segmentation waits for the robots to be back at their bases.
A re-segmented team runs at least two more cycles (a warm-up and a measured one).

Everything here is in patrol time (seconds of the model's clock); wall time never enters.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from typing import Literal

from netguide.patrol.fence.model import POSITION_TOLERANCE, Patrol, Robot
from netguide.patrol.fence.simulate import Leg, LegMotion, Perturbation, Stay
from netguide.runtime.wire.fence import DecisionWire, LegWire, StayWire

StepKind = Literal["forward", "back", "reposition", "finish"]

#: the key the team is shared under in the fork server
TEAM_KEY = "fence-team"


@dataclass(frozen=True)
class FenceTeam:
    """What every robot of the team knows before the start: the patrol (its ``robots`` is the
    team size, its ``overlap`` the configured ``o``), the pre-drawn motion noise, how many FOP
    cycles to run, and the barrier's retry interval and timeout (wall seconds)."""

    patrol: Patrol
    noise: Perturbation
    cycles: int
    retry_s: float = 0.05
    timeout_s: float = 5.0

    @property
    def team(self) -> tuple[Robot, ...]:
        return tuple(range(1, self.patrol.robots + 1))

    @property
    def tolerance(self) -> float:
        return POSITION_TOLERANCE * self.patrol.fence.length

    def layout(self, robots: Sequence[Robot]) -> Layout:
        r = len(robots)
        patrol = self.patrol.with_robots(r, min(self.patrol.overlap, r))
        return Layout(patrol, tuple(robots), patrol.boundaries)

    def first(self) -> Decision:
        """The start of the run: every robot at its base left end, cycle 0 forward."""
        lay = self.layout(self.team)
        return Decision(
            barrier=-1,
            release=0.0,
            members=self.team,
            positions=tuple(lay.base(i) for i in self.team),
            layout=self.team,
            step="forward",
            cycle=0,
            end_cycle=self.cycles,
        )


@dataclass(frozen=True)
class Layout:
    """FOP's segmentation for ``robots`` (ascending ids): rank ``k`` patrols from segment
    ``k``; ``patrol`` has ``len(robots)`` robots and overlap ``min(o, len(robots))``."""

    patrol: Patrol
    robots: tuple[Robot, ...]
    cuts: tuple[float, ...]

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
    """The release of barrier ``barrier`` (see the module docstring)."""

    barrier: int
    release: float
    members: tuple[Robot, ...]
    positions: tuple[float, ...]
    layout: tuple[Robot, ...]
    step: StepKind
    cycle: int
    end_cycle: int

    def position_of(self, robot: Robot) -> float:
        return self.positions[self.members.index(robot)]

    def to_wire(self) -> DecisionWire:
        return DecisionWire(
            barrier=self.barrier,
            release=self.release,
            members=list(self.members),
            positions=list(self.positions),
            layout=list(self.layout),
            step=self.step,
            cycle=self.cycle,
            end_cycle=self.end_cycle,
        )

    @classmethod
    def from_wire(cls, w: DecisionWire) -> Decision:
        return cls(
            barrier=w.barrier,
            release=w.release,
            members=tuple(w.members),
            positions=tuple(w.positions),
            layout=tuple(w.layout),
            step=w.step,
            cycle=w.cycle,
            end_cycle=w.end_cycle,
        )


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


def leg_wire(leg: Leg) -> LegWire:
    return LegWire(
        robot=leg.robot,
        cycle=leg.cycle,
        forward=leg.forward,
        start=leg.start,
        end=leg.end,
        depart=leg.depart,
        arrive=leg.arrive,
        speed=leg.motion.speed,
        delay=leg.motion.delay,
    )


def leg_of(w: LegWire) -> Leg:
    return Leg(
        w.robot, w.cycle, w.forward, w.start, w.end, w.depart, w.arrive, LegMotion(w.speed, w.delay)
    )


def stay_wire(stay: Stay) -> StayWire:
    return StayWire(robot=stay.robot, position=stay.position, since=stay.since, until=stay.until)


def stay_of(w: StayWire) -> Stay:
    return Stay(w.robot, w.position, w.since, w.until)


def noise_columns(cycles: int, robots: int) -> int:
    """Legs (and turns) one robot can make in a run of ``cycles`` cycles: two per cycle, plus
    for each re-segmentation (at most ``robots − 1``) a reposition and two added cycles."""
    resegmentations = max(robots - 1, 0)
    return 2 * (cycles + 2 * resegmentations) + resegmentations
