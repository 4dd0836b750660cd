"""An independent check of a fence trajectory: continuity, the fence's bounds, no overlap.

Source: spec ``fence-patrol.md`` ("trajectories overlap in space but not in time"; robots
collected at the fence's end "never overlap on the way back") and the project's habit of an
independent validator as the test oracle (CONVENTIONS.md, habit 6).

Written without the simulator's event logic: it only reads the legs and stays, rebuilds each
robot's position as a function of time (inverting each leg's travel time by bisection) and
checks, at every departure and arrival and at points in between, that the robots keep their
left-to-right order strictly. The one allowed contact is at rest at the fence's right end,
where FOP collects the robots that ran out of fence.

A robot is on the line from the start of its first recorded piece to the end of its last (the
whole run, for a simulated one); a robot that dies or leaves during a run (``netguide run``)
can be taken off earlier with ``leave``. Only the robots on the line are compared, each with
the next one to its right that is on the line too.
"""

from __future__ import annotations

import bisect
from collections.abc import Mapping

import numpy as np

from netguide.patrol.fence.model import POSITION_TOLERANCE, Patrol, Robot
from netguide.patrol.fence.trajectory import Leg, Stay, Trajectory

#: points per leg, besides its departure and arrival, at which the order is checked
SAMPLES_PER_LEG = 8


def _position_on(patrol: Patrol, leg: Leg, time: float) -> float:
    """Where the robot of ``leg`` is ``time`` (between departure and arrival), by bisection."""
    lo, hi = 0.0, 1.0  # fraction of the leg covered
    elapsed = time - leg.depart
    for _ in range(48):
        mid = (lo + hi) / 2
        at = leg.start + mid * (leg.end - leg.start)
        if leg.elapsed_to(patrol, at) < elapsed:
            lo = mid
        else:
            hi = mid
    return leg.start + (lo + hi) / 2 * (leg.end - leg.start)


class _Track:
    """One robot's piecewise trajectory (stays and legs in time order)."""

    def __init__(self, patrol: Patrol, legs: list[Leg], stays: list[Stay]) -> None:
        self.patrol = patrol
        pieces: list[tuple[float, float, Leg | Stay]] = []
        for leg in legs:
            pieces.append((leg.depart, leg.arrive, leg))
        for stay in stays:
            pieces.append((-np.inf if stay.since is None else stay.since, stay.until, stay))
        pieces.sort(key=lambda p: (p[0], p[1]))
        self.pieces = pieces
        self.starts = [p[0] for p in pieces]
        self.first = pieces[0][0] if pieces else np.inf
        self.last = max((p[1] for p in pieces), default=-np.inf)

    def on_line(self, time: float) -> bool:
        return self.first <= time <= self.last

    def at(self, time: float) -> float:
        k = max(bisect.bisect_right(self.starts, time) - 1, 0)
        _, end, piece = self.pieces[k]
        if isinstance(piece, Stay):
            return piece.position
        if time >= end:
            return piece.end
        return _position_on(self.patrol, piece, time)


def continuity_problems(trajectory: Trajectory) -> list[str]:
    """Each robot's stays and legs must chain up in time and in space, inside the fence."""
    problems: list[str] = []
    patrol = trajectory.patrol
    tol = POSITION_TOLERANCE * patrol.fence.length
    for robot in range(1, patrol.robots + 1):
        track = _Track(
            patrol,
            [g for g in trajectory.legs if g.robot == robot],
            [s for s in trajectory.stays if s.robot == robot],
        )
        position = None
        clock = -np.inf
        for start, end, piece in track.pieces:
            here = piece.position if isinstance(piece, Stay) else piece.start
            there = piece.position if isinstance(piece, Stay) else piece.end
            if abs(start - clock) > 1e-9 * max(1.0, abs(clock)) and np.isfinite(clock):
                problems.append(f"robot {robot}: gap or overlap in time at {start:.6g} s")
            if position is not None and abs(here - position) > tol:
                problems.append(f"robot {robot}: jumps from {position:.6g} to {here:.6g} m")
            if not (-tol <= here <= patrol.fence.length + tol and -tol <= there):
                problems.append(f"robot {robot}: off the fence at {start:.6g} s")
            if end < start:
                problems.append(f"robot {robot}: a piece ends before it starts at {start:.6g} s")
            position, clock = there, end
    return problems


def overlap_problems(
    trajectory: Trajectory, leave: Mapping[Robot, float] | None = None
) -> list[str]:
    """Neighbouring robots must keep a strict left-to-right order, except at rest together at
    the fence's right end. ``leave``: robots taken off the line at that time (see the module
    docstring)."""
    patrol = trajectory.patrol
    tol = POSITION_TOLERANCE * patrol.fence.length
    end = patrol.fence.length
    tracks: dict[Robot, _Track] = {
        robot: _Track(
            patrol,
            [g for g in trajectory.legs if g.robot == robot],
            [s for s in trajectory.stays if s.robot == robot],
        )
        for robot in range(1, patrol.robots + 1)
    }
    if leave:
        for robot, time in leave.items():
            if robot in tracks:
                tracks[robot].last = min(tracks[robot].last, time)
    times: set[float] = {0.0, trajectory.releases[-1]}
    for leg in trajectory.legs:
        times.update(np.linspace(leg.depart, leg.arrive, SAMPLES_PER_LEG + 2).tolist())
    problems: list[str] = []
    for time in sorted(times):
        where = [
            (robot, tracks[robot].at(time))
            for robot in range(1, patrol.robots + 1)
            if tracks[robot].on_line(time)
        ]
        for (a, left), (b, right) in zip(where, where[1:], strict=False):
            if right - left > tol:
                continue
            if abs(left - end) <= tol and abs(right - end) <= tol:
                continue  # collected at the fence's end
            problems.append(
                f"robots {a} and {b} overlap at {time:.6g} s ({left:.6g} m, {right:.6g} m)"
            )
    return problems


def validate(trajectory: Trajectory) -> list[str]:
    """All problems found (empty when the trajectory is a valid FOP patrol)."""
    return continuity_problems(trajectory) + overlap_problems(trajectory)
