"""The orchestrator's view of a fence team under ``netguide run`` (docs/fence-patrol.md, "In
the runtime"): when to tick the next cycle (:class:`Pacer`), and the monitor that rebuilds the
run from the robots' own records (:class:`TeamRecord`), never from the protocol.

Every robot numbers the pieces of its record (a stay, a leg, a decision it acted on) and
publishes the newest ones with each piece, so a lost telemetry message is made up by the next;
a robot that ends well sends its whole record once more. The monitor keeps, per robot, every
piece it got, and assembles one :class:`~netguide.patrol.fence.simulate.Trajectory` with the
robots' original ids (the configured patrol), the cycle starts as ``releases``, and, for each
robot that did not reach the end, when it left the line: the end of its last recorded piece or
the release of the first decision that went on without it, whichever is earlier (the team
stops counting on a robot from that release; a robot that died records no move it did not
make, see :mod:`netguide.robots.fence.robot`).

Cycles and epochs: cycle ``c`` starts at the release of the forward decision of ``c``. It is
*clean* when the members equal the layout at its three barriers (no robot lost), and
*measured* when it and the cycle before it are clean on the same layout (the first interval
of a point is measured from a visit of the same fleet). An *epoch* is a run of cycles on one
layout; without losses the run is one epoch whose measured cycles are those of ``netguide
simulate`` (all but the first).
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass, field

import numpy as np

from netguide.patrol.fence.fop import Decision
from netguide.patrol.fence.model import FloatArray, Patrol, Robot
from netguide.patrol.fence.trajectory import Leg, Stay, Trajectory
from netguide.robots.fence.team import leg_of, stay_of
from netguide.runtime.wire.fence import FopLog, FopTrack, PieceWire


class Pacer:
    """Cycle ticks: cycle ``c`` is ticked once every robot the decision leading into ``c``
    lists, and that is still alive, waits at the gate of ``c``, or ``patience`` seconds after
    the first of them got there (a hung robot does not hold the team up; the team's barrier
    deals with it)."""

    def __init__(self, patience: float = math.inf) -> None:
        self.patience = patience
        self.ticked = -1
        self.waiting: dict[int, set[Robot]] = {}
        self.entry: dict[int, Decision] = {}
        self.first: dict[int, float] = {}

    def at_gate(self, robot: Robot, d: Decision, now: float = 0.0) -> bool:
        """Record a gate message; True when the robot waits for a cycle already ticked (the
        tick must be sent again)."""
        self.waiting.setdefault(d.cycle, set()).add(robot)
        self.entry.setdefault(d.cycle, d)
        self.first.setdefault(d.cycle, now)
        return d.cycle <= self.ticked

    def due(self, alive: set[Robot], now: float = 0.0) -> int | None:
        """The next cycle to tick, if everyone expected is at its gate (or waited long)."""
        c = self.ticked + 1
        d = self.entry.get(c)
        if d is None:
            return None
        expected = {m for m in d.members if m in alive}
        here = self.waiting.get(c, set())
        if expected and expected <= here:
            return c
        if here & alive and now - self.first[c] >= self.patience:
            return c
        return None

    def deadline(self) -> float:
        """When :meth:`due` turns true for want of stragglers."""
        first = self.first.get(self.ticked + 1)
        return math.inf if first is None else first + self.patience

    def missing(self, alive: set[Robot]) -> list[Robot]:
        c = self.ticked + 1
        d = self.entry.get(c)
        if d is None:
            return sorted(alive)
        return sorted(m for m in d.members if m in alive and m not in self.waiting.get(c, set()))


@dataclass
class Assembled:
    """The run as the monitor saw it (see the module docstring)."""

    trajectory: Trajectory
    leave: dict[Robot, float]
    decisions: list[Decision]
    finished: Decision | None
    conflicts: int
    missing_pieces: dict[Robot, int]


@dataclass
class Cycle:
    cycle: int
    start: float
    end: float
    layout: tuple[Robot, ...]
    clean: bool
    measured: bool = False


@dataclass
class Epoch:
    layout: tuple[Robot, ...]
    cycles: list[Cycle] = field(default_factory=list)

    @property
    def measured(self) -> list[int]:
        return [c.cycle for c in self.cycles if c.measured]


@dataclass
class TeamRecord:
    """Every piece of every robot's record, from telemetry and final logs."""

    pieces: dict[Robot, dict[int, PieceWire]] = field(default_factory=dict)
    logs: dict[Robot, FopLog] = field(default_factory=dict)
    totals: dict[Robot, int] = field(default_factory=dict)
    tracks: int = 0

    def take_track(self, msg: FopTrack) -> None:
        self.tracks += 1
        mine = self.pieces.setdefault(msg.robot, {})
        for p in msg.pieces:
            mine.setdefault(p.index, p)

    def take_log(self, msg: FopLog) -> None:
        self.logs[msg.robot] = msg
        self.totals[msg.robot] = msg.total
        mine = self.pieces.setdefault(msg.robot, {})
        for p in msg.pieces:
            mine[p.index] = p

    def complete(self, robot: Robot) -> bool:
        """Every piece of the robot's record is in (it sent its log)."""
        total = self.totals.get(robot)
        return total is not None and len(self.pieces.get(robot, {})) >= total

    def final_decision(self, robot: Robot) -> Decision | None:
        """The robot's last decision acted on, if its record is complete and ends the run."""
        if not self.complete(robot):
            return None
        mine = self.pieces[robot]
        last = next(
            (mine[i].decision for i in sorted(mine, reverse=True) if mine[i].decision), None
        )
        return Decision.from_wire(last) if last is not None and last.step == "finish" else None

    def decisions(self) -> tuple[list[Decision], int]:
        """One decision per barrier, and how many barriers had a robot listed in it act on
        another. Chosen is the decision most robots that reached the end acted on, then the
        one most robots acted on (a leader that died just after deciding may have acted on a
        decision nobody else saw)."""
        actors: dict[int, dict[Decision, set[Robot]]] = {}
        for robot, mine in self.pieces.items():
            for p in mine.values():
                if p.decision is not None:
                    d = Decision.from_wire(p.decision)
                    actors.setdefault(d.barrier, {}).setdefault(d, set()).add(robot)
        ended = {r for r, lg in self.logs.items() if lg.state == "finished"}
        chosen: list[Decision] = []
        conflicts = 0
        for b in sorted(actors):
            seen = actors[b]
            best = max(seen, key=lambda d: (len(seen[d] & ended), len(seen[d])))
            chosen.append(best)
            if any(seen[d] & set(best.members) for d in seen if d != best):
                conflicts += 1
        return chosen, conflicts

    def assemble(self, patrol: Patrol, first: Decision) -> Assembled:
        decisions, conflicts = self.decisions()
        decisions = [first] + [d for d in decisions if d.barrier > first.barrier]
        finished = next((d for d in decisions if d.step == "finish"), None)
        legs: list[Leg] = []
        stays: list[Stay] = []
        missing: dict[Robot, int] = {}
        ends: dict[Robot, float] = {}
        for robot, mine in self.pieces.items():
            if mine:
                missing[robot] = max(mine) + 1 - len(mine)
            for p in mine.values():
                if p.leg is not None:
                    leg = leg_of(p.leg)
                    legs.append(leg)
                    ends[robot] = max(ends.get(robot, -math.inf), leg.arrive)
                elif p.stay is not None:
                    stay = stay_of(p.stay)
                    stays.append(stay)
                    ends[robot] = max(ends.get(robot, -math.inf), stay.until)
        legs.sort(key=lambda g: (g.depart, g.robot))
        stays.sort(key=lambda s: (s.until, s.robot))
        starts = {d.cycle: d.release for d in decisions if d.step == "forward"}
        releases = []
        for c in range(len(starts)):
            if c not in starts:
                break
            releases.append(starts[c])
        last = finished.release if finished is not None else decisions[-1].release
        if not releases or last > releases[-1]:
            releases.append(last)
        leave: dict[Robot, float] = {}
        for robot in range(1, patrol.robots + 1):
            if finished is not None and robot in finished.members:
                continue
            dropped = next((d.release for d in decisions if robot not in d.members), math.inf)
            leave[robot] = min(ends.get(robot, -math.inf), dropped)
        trajectory = Trajectory(patrol, tuple(legs), tuple(stays), tuple(releases))
        return Assembled(trajectory, leave, decisions, finished, conflicts, missing)


def cycles_of(run: Assembled) -> list[Cycle]:
    """Every started cycle with its layout and whether it is clean and measured."""
    by_barrier = {d.barrier: d for d in run.decisions}
    out: list[Cycle] = []
    releases = run.trajectory.releases
    for d in run.decisions:
        if d.step != "forward" or d.cycle + 1 >= len(releases):
            continue
        back = by_barrier.get(d.barrier + 1)
        after = by_barrier.get(d.barrier + 2)
        clean = (
            back is not None
            and after is not None
            and d.members == d.layout
            and back.members == d.layout
            and after.members == d.layout
        )
        out.append(Cycle(d.cycle, releases[d.cycle], releases[d.cycle + 1], d.layout, clean))
    for prev, cur in zip(out, out[1:], strict=False):
        cur.measured = (
            cur.clean and prev.clean and prev.layout == cur.layout and prev.cycle + 1 == cur.cycle
        )
    return out


def epochs_of(run: Assembled) -> list[Epoch]:
    epochs: list[Epoch] = []
    for c in cycles_of(run):
        if not epochs or epochs[-1].layout != c.layout:
            epochs.append(Epoch(c.layout))
        epochs[-1].cycles.append(c)
    return epochs


def visit_lists(
    trajectory: Trajectory, points: FloatArray, leave: Mapping[Robot, float]
) -> list[FloatArray]:
    """Sorted visit times at each point, of the robots on the line at the time."""
    from dataclasses import replace

    from netguide.patrol.fence.simulate import visit_times

    found: list[list[FloatArray]] = [[] for _ in points]
    for robot in range(1, trajectory.patrol.robots + 1):
        own = replace(
            trajectory,
            legs=tuple(g for g in trajectory.legs if g.robot == robot),
            stays=tuple(s for s in trajectory.stays if s.robot == robot),
        )
        until = leave.get(robot, math.inf)
        for k, times in enumerate(visit_times(own, points)):
            found[k].append(times[times <= until])
    return [np.sort(np.concatenate(f)) if f else np.zeros(0) for f in found]
