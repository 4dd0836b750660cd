"""What every fence robot knows before the start, and the wire form of its record
(docs/fence-patrol.md, "In the runtime"; the barrier and its decisions:
:mod:`netguide.patrol.fence.fop`, docs/fence-patrol.md, "The team's barrier").
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

from netguide.patrol.fence.fop import Decision, Layout
from netguide.patrol.fence.model import POSITION_TOLERANCE, Patrol, Robot
from netguide.patrol.fence.trajectory import Leg, LegMotion, Perturbation, Stay
from netguide.runtime.wire.fence import LegWire, StayWire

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
        return Layout.of(self.patrol, robots)

    def first(self) -> Decision:
        """The start of the run: every robot at its base left end, cycle 0 forward."""
        return Decision.first(self.patrol, self.cycles)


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
