"""An exact event-driven simulation of FOP under the realistic motion model.

Source: seed 001, §3.1 Algorithm 1 (FOP), with the steps as ``spec/fence-patrol.md`` states
them; motion model of §3.2 (``T(x) = x / v + d(x)``, the error reset at every halt).

Robot ``i`` (1 = leftmost) starts at rest at the left end of segment ``i``. Every robot runs:

1. move right ``min(o, r − i + 1)`` segments;
2. turn in place (``t``) and wait at a barrier for all robots;
3. a robot that stopped at the fence's right end waits until its left neighbour has cleared
   the last segment (is at or left of its left boundary, "one segment away"), so the robots
   collected at the end leave one after another;
4. move back to the left end of its base segment;
5. turn in place and wait at the barrier;
6. repeat.

Events (arrival, end of turn, barrier release, departure, "neighbour cleared") are processed in
time order from a heap, ties broken by a counter. Nothing is sampled on a time grid: a visit
to a point is the instant a moving robot passes it (its departure time plus the travel time of
the covered distance), or the arrival and the departure of a robot that stops on it. The
barrier releases every robot at the same instant, so the state at every forward release is
the initial one and the visit pattern is periodic from the start; the steady-state series is
read from the last simulated cycle (the first needs the previous cycle's last visit).

An optional :class:`Perturbation` scales each leg's speed and deviation and sets each turn's
duration, for runs with random motion noise (:mod:`netguide.patrol.fence.experiment`).
"""

from __future__ import annotations

import heapq
from dataclasses import dataclass, replace
from enum import Enum
from typing import Protocol

import numpy as np

from netguide.patrol.fence.model import POSITION_TOLERANCE, FloatArray, Patrol, Robot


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


class _Kind(Enum):
    DEPART = 0
    ARRIVE = 1
    TURNED = 2


@dataclass
class _Robot:
    position: float
    since: float | None
    legs: int = 0
    turns: int = 0
    target: float = 0.0


def simulate(
    patrol: Patrol, cycles: int = 2, perturbation: Perturbation | None = None
) -> Trajectory:
    """Run FOP for ``cycles`` full cycles (right, turn, sync, back, turn, sync) from time 0."""
    if cycles < 1:
        raise ValueError(f"need at least one cycle, got {cycles}")
    r, o = patrol.robots, patrol.overlap
    cuts = patrol.boundaries
    end = cuts[-1]
    tol = POSITION_TOLERANCE * patrol.fence.length
    base = {i: cuts[i - 1] for i in range(1, r + 1)}
    far = {i: cuts[min(i - 1 + o, r)] for i in range(1, r + 1)}
    robots = {i: _Robot(position=base[i], since=None) for i in range(1, r + 1)}

    heap: list[tuple[float, int, _Kind, Robot]] = []
    counter = 0
    legs: list[Leg] = []
    stays: list[Stay] = []
    releases: list[float] = [0.0]
    waiting_on: dict[Robot, Robot] = {}  # left neighbour -> robot waiting for it to clear
    ready = 0
    phase = 0  # even: moving right, odd: moving back

    def push(time: float, kind: _Kind, robot: Robot) -> None:
        nonlocal counter
        heapq.heappush(heap, (time, counter, kind, robot))
        counter += 1

    def start_phase(time: float) -> None:
        forward = phase % 2 == 0
        for i in range(1, r + 1):
            state = robots[i]
            state.target = far[i] if forward else base[i]
            at_end = state.position >= end - tol
            left_at_end = i > 1 and robots[i - 1].position >= end - tol
            if not forward and at_end and left_at_end:
                waiting_on[i - 1] = i  # step 3: wait for the left neighbour to clear
            else:
                push(time, _Kind.DEPART, i)

    def depart(i: Robot, time: float) -> None:
        state = robots[i]
        stays.append(Stay(i, state.position, state.since, time))
        motion = perturbation.leg(i, state.legs) if perturbation else LegMotion()
        state.legs += 1
        leg = Leg(i, phase // 2, phase % 2 == 0, state.position, state.target, time, time, motion)
        leg = replace(leg, arrive=time + leg.elapsed_to(patrol, state.target))
        legs.append(leg)
        push(leg.arrive, _Kind.ARRIVE, i)
        follower = waiting_on.pop(i, None)
        if follower is not None:
            clear = cuts[r - 1]
            push(time + leg.elapsed_to(patrol, clear), _Kind.DEPART, follower)

    start_phase(0.0)
    while heap:
        time, _, kind, i = heapq.heappop(heap)
        state = robots[i]
        if kind is _Kind.DEPART:
            depart(i, time)
        elif kind is _Kind.ARRIVE:
            state.position, state.since = state.target, time
            turn = perturbation.turn(i, state.turns) if perturbation else patrol.motion.turn
            state.turns += 1
            push(time + turn, _Kind.TURNED, i)
        else:
            ready += 1
            if ready == r:  # steps 2 and 5: the barrier releases everybody now
                ready = 0
                phase += 1
                if phase % 2 == 0:
                    releases.append(time)
                if phase < 2 * cycles:
                    start_phase(time)
    for i, state in robots.items():
        stays.append(Stay(i, state.position, state.since, releases[-1]))
    return Trajectory(patrol, tuple(legs), tuple(stays), tuple(releases))


def visit_times(trajectory: Trajectory, points: FloatArray) -> list[FloatArray]:
    """Sorted visit times at each point: passes of moving robots, arrivals and departures."""
    patrol = trajectory.patrol
    tol = POSITION_TOLERANCE * patrol.fence.length
    found: list[list[FloatArray]] = [[] for _ in range(len(points))]
    index = np.arange(len(points))
    for leg in trajectory.legs:
        lo, hi = min(leg.start, leg.end), max(leg.start, leg.end)
        inside = (points > lo + tol) & (points < hi - tol)
        if not inside.any():
            continue
        times = leg.depart + leg.elapsed(patrol, points[inside])
        for k, time in zip(index[inside], times, strict=True):
            found[k].append(np.array([time]))
    for stay in trajectory.stays:
        here = np.abs(points - stay.position) <= tol
        moments = [stay.until] if stay.since is None else [stay.since, stay.until]
        for k in index[here]:
            found[k].append(np.array(moments))
    return [np.sort(np.concatenate(f)) if f else np.zeros(0) for f in found]


def cycle_intervals(
    trajectory: Trajectory, points: FloatArray, cycle: int | None = None
) -> list[tuple[float, ...]]:
    """Per point, the times between successive visits that end within ``cycle`` (default: the
    last), the first measured from the previous cycle's last visit."""
    c = trajectory.cycles - 1 if cycle is None else cycle
    if not 1 <= c < trajectory.cycles:
        raise ValueError(f"cycle must be in 1..{trajectory.cycles - 1} (needs the one before)")
    lo, hi = trajectory.releases[c], trajectory.releases[c + 1]
    result: list[tuple[float, ...]] = []
    for times in visit_times(trajectory, points):
        first = int(np.searchsorted(times, lo, side="left"))
        last = int(np.searchsorted(times, hi, side="left"))
        if first == 0:
            result.append(())
            continue
        result.append(tuple(float(x) for x in np.diff(times[first - 1 : last])))
    return result


def steady_series(patrol: Patrol, points: FloatArray) -> tuple[list[tuple[float, ...]], float]:
    """The cyclic interval series at each point in steady state, and the period."""
    trajectory = simulate(patrol, cycles=2)
    return cycle_intervals(trajectory, points), trajectory.period
