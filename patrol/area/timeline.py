"""Robot tracks: timed arrivals at cells, free-running along the cycle (simulation state).

A robot's motion is the list of its arrivals ``(time, cell)``; it occupies a cell from its
arrival there until its arrival at the next cell (waiting and the move itself included), so
two robots share a cell exactly when these intervals overlap. A robot *free-running* on the
cycle moves on from its last arrival (cycle index ``j``) after ``hold`` and then takes every
cycle move at its cost; its *phase* ``(arc[j] − arrival − hold) mod L`` is its arc position
extrapolated to time 0, so robots spaced ``L/k`` in phase are spaced ``L/k`` along the cycle.
This is the imperative state of the simulation; the algorithms decide, the tracks record.
"""

from __future__ import annotations

from dataclasses import dataclass, field

from netguide.patrol.area.cycle import Cycle
from netguide.patrol.area.grid import Cell

EPS = 1e-9


@dataclass(frozen=True)
class Arrival:
    time: float
    cell: Cell
    #: cycle index when the robot follows the cycle from here, −1 on an off-cycle leg
    index: int


@dataclass
class Track:
    robot: int
    cycle: Cycle
    arrivals: list[Arrival] = field(default_factory=list)
    free: bool = False
    hold: float = 0.0
    #: time the robot leaves the area (removed), None while it works
    end: float | None = None

    def extend(self, until: float) -> None:
        """Materialize free-running arrivals up to the first one after ``until``."""
        if not self.free or self.end is not None:
            return
        cyc = self.cycle
        last = self.arrivals[-1]
        while last.time <= until:
            j = last.index
            nxt = cyc.successor(j)
            last = Arrival(last.time + self.hold + cyc.costs[j], cyc.cells[nxt], nxt)
            self.hold = 0.0
            self.arrivals.append(last)

    def phase(self) -> float:
        last = self.arrivals[-1]
        return (self.cycle.arc[last.index] - last.time - self.hold) % self.cycle.length

    def truncate(self, idx: int, hold: float) -> None:
        """Keep arrivals ``[: idx + 1]``; free-run from there after ``hold``."""
        if self.arrivals[idx].index < 0:
            raise ValueError("can only free-run from a cycle cell")
        del self.arrivals[idx + 1 :]
        self.free = True
        self.hold = hold

    def first_after(self, t: float) -> int:
        """Index of the first arrival strictly after ``t`` (materializing as needed)."""
        self.extend(t)
        for i in range(len(self.arrivals) - 1, -1, -1):
            if self.arrivals[i].time <= t:
                return i + 1 if i + 1 < len(self.arrivals) else -1
        return 0

    def current(self, t: float) -> int:
        """Index of the last arrival at or before ``t``."""
        self.extend(t)
        for i in range(len(self.arrivals) - 1, -1, -1):
            if self.arrivals[i].time <= t:
                return i
        return 0

    def cycle_arrival(self, index: int, not_before: float, strict: bool = False) -> int:
        """List index of the first arrival at cycle index ``index`` at/after ``not_before``
        (strictly after with ``strict``), or −1 if there is none (off-cycle or removed)."""
        i = self.current(not_before)
        budget = 3 * len(self.cycle) + len(self.arrivals)
        while budget > 0:
            budget -= 1
            if i >= len(self.arrivals):
                if not self.free or self.end is not None:
                    return -1
                self.extend(self.arrivals[-1].time)
            a = self.arrivals[i]
            after = a.time > not_before + EPS if strict else a.time >= not_before - EPS
            if a.index == index and after:
                return i
            i += 1
        return -1

    def remove(self, t: float) -> None:
        """The robot leaves the area at ``t``: later arrivals are dropped."""
        self.extend(t)
        while len(self.arrivals) > 1 and self.arrivals[-1].time > t:
            self.arrivals.pop()
        self.end = t
        self.free = False

    def occupancy(self, horizon: float) -> list[tuple[Cell, float, float, Cell | None]]:
        """``(cell, from, to, next cell)`` for every stay up to ``horizon``."""
        self.extend(horizon)
        out = []
        stop = horizon if self.end is None else min(self.end, horizon)
        for a, b in zip(self.arrivals, self.arrivals[1:], strict=False):
            if a.time >= stop:
                break
            out.append((a.cell, a.time, min(b.time, stop), b.cell if b.time <= stop else None))
        last = self.arrivals[-1]
        if last.time < stop:
            out.append((last.cell, last.time, stop, None))
        return out
