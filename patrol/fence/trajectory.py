"""The values a FOP run is made of (seed 001, §3.1-3.2): legs, stays, the motion noise of a
leg and a turn, and the whole trajectory. Shared by the simulation, the robots and the
scoring of a run."""

from __future__ import annotations

from dataclasses import dataclass
from typing import Protocol

import numpy as np

from netguide.patrol.fence.model import FloatArray, Patrol, Robot


@dataclass(frozen=True)
class LegMotion:
    """Scales of one leg's motion: speed (``v·speed``) and deviation (``d·delay``)."""

    speed: float = 1.0
    delay: float = 1.0


class Perturbation(Protocol):
    """Per-leg motion and per-turn duration, indexed by robot and by that robot's counter."""

    def leg(self, robot: Robot, index: int) -> LegMotion: ...

    def turn(self, robot: Robot, index: int) -> float: ...


@dataclass(frozen=True)
class Leg:
    """One monotone move of a robot from a standstill at ``start`` to a standstill at ``end``."""

    robot: Robot
    cycle: int
    forward: bool
    start: float
    end: float
    depart: float
    arrive: float
    motion: LegMotion

    def elapsed(self, patrol: Patrol, x: FloatArray) -> FloatArray:
        """Seconds from departure until the robot is at each ``x`` (on the leg's range)."""
        pure = patrol.fence.pure_times(self.start, x)
        dist = np.abs(x - self.start)
        if self.motion.speed != 1.0:
            pure = pure / self.motion.speed
        dev = patrol.motion.delay.many(dist)
        if self.motion.delay != 1.0:
            dev = dev * self.motion.delay
        return np.asarray(pure + dev, dtype=np.float64)

    def elapsed_to(self, patrol: Patrol, x: float) -> float:
        """:meth:`elapsed` for one point."""
        pure = patrol.fence.pure_between(self.start, x)
        dev = patrol.motion.delay(abs(x - self.start))
        return pure / self.motion.speed + dev * self.motion.delay


@dataclass(frozen=True)
class Stay:
    """A robot at rest at ``position`` from ``since`` (``None``: from the start) to ``until``."""

    robot: Robot
    position: float
    since: float | None
    until: float


@dataclass(frozen=True)
class Trajectory:
    """Everything the robots did; ``releases[c]`` starts cycle ``c`` (``releases[-1]`` ends)."""

    patrol: Patrol
    legs: tuple[Leg, ...]
    stays: tuple[Stay, ...]
    releases: tuple[float, ...]

    @property
    def cycles(self) -> int:
        return len(self.releases) - 1

    @property
    def period(self) -> float:
        """Duration of the last cycle (the steady-state period when there is no noise)."""
        return self.releases[-1] - self.releases[-2]
