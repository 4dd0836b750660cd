"""The exact event-driven simulation of FOP under the realistic motion model (seed 001, §3.1
Algorithm 1; §3.2 ``T(x) = x / v + d(x)``, the error reset at every halt).

Every robot runs the one FOP of :mod:`netguide.patrol.fence.fop`; this module only orders
their events (departure, end of turn) in time from a heap, ties broken by a counter, and
stands for the barrier. Nothing is sampled on a time grid; how visits are read and why the
last cycle is the steady state: docs/fence-patrol.md, "The exact simulation".
"""

from __future__ import annotations

import heapq
from enum import Enum

import numpy as np

from netguide.patrol.fence.fop import Decision, Layout, Walker, clear_time, decide
from netguide.patrol.fence.model import POSITION_TOLERANCE, FloatArray, Patrol, Robot
from netguide.patrol.fence.trajectory import Leg, LegMotion, Perturbation, Stay, Trajectory

__all__ = [
    "Trajectory",
    "cycle_intervals",
    "intervals_in",
    "simulate",
    "steady_series",
    "visit_times",
]


class _Kind(Enum):
    DEPART = 0
    TURNED = 1


def simulate(
    patrol: Patrol, cycles: int = 2, perturbation: Perturbation | None = None
) -> Trajectory:
    """Run FOP for ``cycles`` full cycles (right, turn, sync, back, turn, sync) from time 0."""
    if cycles < 1:
        raise ValueError(f"need at least one cycle, got {cycles}")
    d = Decision.first(patrol, cycles)
    lay = Layout.of(patrol, d.layout)
    robots = {i: Walker(i, lay.base(i)) for i in d.members}
    heap: list[tuple[float, int, _Kind, Robot]] = []
    counter = 0
    legs: list[Leg] = []
    stays: list[Stay] = []
    releases: list[float] = [0.0]
    waiting_on: dict[Robot, Robot] = {}  # step 3: provider -> the robot waiting for it
    ready: dict[Robot, tuple[float, float]] = {}

    def push(time: float, kind: _Kind, robot: Robot) -> None:
        nonlocal counter
        heapq.heappush(heap, (time, counter, kind, robot))
        counter += 1

    def start_step() -> None:
        for i, walker in robots.items():
            provider = walker.provider(patrol, d) if d.step == "back" else None
            if provider is not None:
                waiting_on[provider] = i
            else:
                push(d.release, _Kind.DEPART, i)

    def depart(walker: Walker, time: float) -> None:
        i = walker.robot
        motion = perturbation.leg(i, walker.legs) if perturbation else LegMotion()
        turn = perturbation.turn(i, walker.turns) if perturbation else patrol.motion.turn
        leg = walker.leg(lay, d, walker.target(lay, d), depart=time, motion=motion)
        stay, turned = walker.move(leg, turn)
        stays.append(stay)
        legs.append(leg)
        push(turned, _Kind.TURNED, i)
        follower = waiting_on.pop(i, None)
        if follower is not None:
            push(clear_time(lay, leg), _Kind.DEPART, follower)

    start_step()
    while heap:
        time, _, kind, i = heapq.heappop(heap)
        walker = robots[i]
        if kind is _Kind.DEPART:
            depart(walker, time)
            continue
        ready[i] = (time, walker.position)
        if len(ready) == len(robots):  # steps 2 and 5: the barrier releases everybody now
            d = decide(d, ready)
            ready = {}
            if d.step != "back":
                releases.append(d.release)
            if d.step != "finish":
                start_step()
    stays.extend(walker.stay_until(releases[-1]) for walker in robots.values())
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
    return intervals_in(visit_times(trajectory, points), lo, hi)


def intervals_in(visits: list[FloatArray], lo: float, hi: float) -> list[tuple[float, ...]]:
    """Per point, the times between successive visits that end in ``[lo, hi)``, the first
    measured from the visit before (the sorted ``visits`` of each point)."""
    out: list[tuple[float, ...]] = []
    for times in visits:
        first = int(np.searchsorted(times, lo, side="left"))
        last = int(np.searchsorted(times, hi, side="left"))
        if first == 0:
            out.append(())
            continue
        out.append(tuple(float(x) for x in np.diff(times[first - 1 : last])))
    return out


def steady_series(patrol: Patrol, points: FloatArray) -> tuple[list[tuple[float, ...]], float]:
    """The cyclic interval series at each point in steady state, and the period."""
    trajectory = simulate(patrol, cycles=2)
    return cycle_intervals(trajectory, points), trajectory.period
