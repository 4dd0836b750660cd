"""The deployment's monitor: the trace from the robots' own state messages, and collisions
counted independently of the planner (navigate.md "Metrics"; interfaces.md ``trace.jsonl``).

The monitor reads nothing but :class:`~netguide.runtime.wire.messages.State` messages (each robot's
telemetry on ``ng/<run>/r/<robot>/state``): the ``init`` state of every robot gives the first
frame, then each cycle's states the next one. A robot whose state of a cycle did not come is
shown where it was last seen (and counted in :attr:`Monitor.missing`) until that state comes
after all (:attr:`Monitor.late`: the frames are mended, so a state lost on the way is never
mistaken for a jump); a robot that has left the roadmap stays ``null``; a robot killed during
the run (:meth:`Monitor.lose`) lies where it was last seen and is not waited for. Collisions, illegal moves and appearances are counted by
:func:`~netguide.launch.validate.validate_plan` over those frames only.
"""

from __future__ import annotations

from collections.abc import Iterable
from dataclasses import dataclass, field
from typing import Any

from netguide.launch.navigation.simulate import monitor_collisions
from netguide.launch.scenarios import Problem
from netguide.launch.validate import PlanCheck
from netguide.runtime.wire.messages import State


@dataclass
class Seen:
    vertex: int | None
    prev: int | None
    goal: int
    status: str
    refused: int = 0


@dataclass
class Monitor:
    robots: tuple[int, ...]
    frames: list[dict[int, int | None]] = field(default_factory=list)
    last: dict[int, Seen] = field(default_factory=dict)
    missing: int = 0
    late: int = 0
    #: states of a closed cycle that were in already (repeated)
    repeated: int = 0
    _init: dict[int, Seen] = field(default_factory=dict)
    _by_cycle: dict[int, dict[int, Seen]] = field(default_factory=dict)
    #: cycle -> robots shown where last seen because their state had not come
    _carried: dict[int, set[int]] = field(default_factory=dict)
    #: robots killed during the run: shown where last seen, neither waited for nor stuck
    lost: set[int] = field(default_factory=set)

    def lose(self, robot: int) -> None:
        """``robot`` is dead: it lies where it was last seen for the rest of the run."""
        self.lost.add(robot)

    def take(self, msg: State) -> None:
        """File one state message."""
        seen = Seen(msg.vertex, msg.prev, msg.goal, msg.status, msg.refused)
        if msg.phase == "init":
            self._init[msg.robot] = seen
            return
        if msg.cycle < len(self.frames) - 1:  # its cycle is closed already
            self._mend(msg.cycle, msg.robot, seen)
            return
        self._by_cycle.setdefault(msg.cycle, {})[msg.robot] = seen

    def incomplete(self) -> bool:
        """Whether some closed cycle's state is still missing."""
        return any(self._carried.values())

    def gaps(self, since: int) -> dict[int, list[int]]:
        """Closed cycles from ``since`` on whose state is still missing, and for which robots."""
        return {c: sorted(rs) for c, rs in sorted(self._carried.items()) if rs and c >= since}

    def _mend(self, cycle: int, robot: int, seen: Seen) -> None:
        """A state of closed ``cycle``: put it into that cycle's frame, and show the robot
        there in the later frames that carried it too. Those stay missing (their own states
        may still come, each for its own frame): a state mends its own cycle only, else a
        state of an earlier cycle mended first would hide the moves of the later ones."""
        if robot not in self._carried.get(cycle, set()):
            self.repeated += 1
            return
        self.late += 1
        self._carried[cycle].discard(robot)
        self.frames[cycle + 1][robot] = seen.vertex
        c = cycle + 1
        while robot in self._carried.get(c, set()):
            self.frames[c + 1][robot] = seen.vertex
            c += 1
        if c >= len(self.frames) - 1:  # no later state came: this is the last known one
            self.last[robot] = seen

    # -- first frame -----------------------------------------------------------------------

    def initial_missing(self) -> set[int]:
        return set(self.robots) - self._init.keys()

    def open(self) -> dict[int, int | None]:
        """The first frame, from every robot's ``init`` state."""
        if self.initial_missing():
            raise ValueError(f"no initial state from robots {sorted(self.initial_missing())}")
        self.last = dict(self._init)
        frame = {r: self.last[r].vertex for r in self.robots}
        self.frames = [frame]
        return frame

    # -- cycles ----------------------------------------------------------------------------

    def has(self, cycle: int, robots: Iterable[int]) -> bool:
        got = self._by_cycle.get(cycle, {})
        return all(r in got for r in robots)

    def close(self, cycle: int) -> dict[int, int | None]:
        """The frame at the end of ``cycle`` (states that did not come: last seen)."""
        got = self._by_cycle.pop(cycle, {})
        for r in self.robots:
            s = got.get(r)
            if s is not None:
                self.last[r] = s
            elif self.last[r].status != "done" and r not in self.lost:
                self.missing += 1
                self._carried.setdefault(cycle, set()).add(r)
        frame = {r: self.last[r].vertex for r in self.robots}
        self.frames.append(frame)
        return frame

    def active(self) -> set[int]:
        """Robots not known to have left the roadmap, nor lost."""
        return {r for r in self.robots if self.last[r].status != "done" and r not in self.lost}

    def _alive(self) -> list[Seen]:
        return [s for r, s in self.last.items() if r not in self.lost]

    def finished(self, on_arrival: str) -> bool:
        """Whether every robot that is not lost has arrived."""
        if on_arrival == "exit":
            return all(s.status == "done" for s in self._alive())
        return all(s.vertex == s.goal for s in self._alive())

    def arrived(self) -> int:
        return sum(1 for s in self._alive() if s.status == "done" or s.vertex == s.goal)

    def unfinished(self) -> list[int]:
        """Robots not lost and not arrived."""
        return sorted(
            r
            for r, s in self.last.items()
            if s.status != "done" and s.vertex != s.goal and r not in self.lost
        )

    def refused(self) -> int:
        return sum(s.refused for s in self.last.values())

    def state_of(self, robot: int) -> dict[str, Any]:
        s = self.last[robot]
        return {
            "vertex": s.vertex,
            "prev": s.prev,
            "status": s.status,
            "waited": 0,
            "since": max(0, len(self.frames) - 1),
        }

    def shown_unseen(self, frame: int) -> set[int]:
        """The robots frame ``frame`` shows where they were last seen (their state of that
        cycle never came)."""
        return set(self._carried.get(frame - 1, ()))

    def unverified(self, check: PlanCheck) -> tuple[int, int]:
        """How many of ``check``'s collisions, and of its illegal moves and appearances, rest
        on a position the monitor never got (a robot shown where last seen: in the frame, for
        a robot on a vertex; in the frame or the one before, for a move): they may be the
        monitor's blindness, not the robots' doing."""

        def blind(t: int, robots: Iterable[int], *, move: bool) -> bool:
            unseen = self.shown_unseen(t) | (self.shown_unseen(t - 1) if move else set())
            return any(r in unseen for r in robots)

        coll = sum(1 for t, a, b, _v in check.vertex_conflicts if blind(t, (a, b), move=False))
        coll += sum(1 for t, a, b in check.swap_conflicts if blind(t, (a, b), move=True))
        bad = sum(1 for t, r, _u, _v in check.illegal_moves if blind(t, (r,), move=True))
        bad += sum(1 for t, r, _why in check.illegal_appearances if blind(t, (r,), move=True))
        return coll, bad

    def collisions(self, problem: Problem) -> int:
        """Collisions in the frames so far, by the independent validator."""
        n, _ = monitor_collisions(problem, self.frames)
        return n
