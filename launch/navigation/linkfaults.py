"""Link faults in the one-process engine (navigate.md "Fault simulation"): the config's
``faults:`` list applied to the messages :class:`~netguide.launch.navigation.engine.InProcessNetwork`
hands between nodes and robots, per link, phase and cycle, seeded.

Processes are named as in ``netguide run`` (``node/<id>``, ``robot/<id>``). Every message's
fate is drawn from a generator seeded by ``(seed, fault index, src, dst, cycle, phase, seq)``
(``seq``: the max-plus round), so one schedule replays exactly. A message is *on time*, or
*lost for its phase*:

* ``drop`` loses it; ``partition`` loses every message between two groups in its window;
* ``delay`` of ``ms`` makes it ``ms // runtime.phase_timeout_ms`` phases late: 0 is on time,
  one or more is past its phase's deadline, so the receiver's mailbox finds it stale when it
  arrives (its cycle or phase is over) and drops it, as ``nodes/shell.py``'s mailbox does;
* ``reorder`` holds it back until the sender's next message: on time when the sender has
  another message in the same phase, late otherwise;
* ``duplicate`` delivers it twice; the receiver keeps one copy per sender and phase (the
  engine's inboxes, like the run's mailbox, are keyed by sender), so a duplicate changes
  nothing.

A lost ping loses the reports of every robot of that node; a lost report is a robot the node
does not hear from; a lost action is a robot that stays. ``kill``, ``pause`` and ``restart``
of a node are node faults (:mod:`~netguide.launch.navigation.nodefaults`); the robot faults
(``kill`` of a robot, ``actuation``) are the simulation's
(:mod:`~netguide.launch.navigation.robotfaults`); ``garbage`` (a wire-level fault: simulate
hands typed values) is refused.
"""

from __future__ import annotations

import random
from collections import Counter
from collections.abc import Sequence
from typing import Any

from netguide.runtime.faults import (
    DelayFault,
    DropFault,
    DuplicateFault,
    FaultSpec,
    PartitionFault,
    ReorderFault,
    digest,
    parse_faults,
)

#: fault kinds ``netguide simulate`` cannot apply, with the reason
REFUSED = {
    "garbage": "malformed messages are a wire fault; simulate hands typed values (use run)",
}


def _draw(*parts: object) -> float:
    """A uniform number in ``[0, 1)`` that depends on ``parts`` alone."""
    return digest(*parts) / 2.0**64


class SimFaults:
    """The link faults of one simulated run, and what they did.

    ``applied`` counts every applied fault by kind, ``by_phase`` by ``kind/phase``,
    ``lost`` the messages lost for their phase by cause (``drop``, ``partition``, ``late``)."""

    def __init__(self, specs: Sequence[FaultSpec], seed: int, phase_timeout_ms: float) -> None:
        for i, f in enumerate(specs):
            if f.kind in REFUSED:
                raise ValueError(f"faults[{i}]: kind {f.kind!r}: {REFUSED[f.kind]}")
        #: every spec, robot faults included (``kill`` of a robot, ``actuation``)
        self.all: list[FaultSpec] = list(specs)
        self.specs: list[DropFault | DelayFault | DuplicateFault | ReorderFault | PartitionFault]
        self.specs = [
            f
            for f in specs
            if isinstance(
                f, DropFault | DelayFault | DuplicateFault | ReorderFault | PartitionFault
            )
        ]
        self.seed = seed
        self.phase_timeout_ms = phase_timeout_ms
        self.applied: Counter[str] = Counter()
        self.by_phase: Counter[str] = Counter()
        self.lost: Counter[str] = Counter()

    @classmethod
    def from_config(
        cls, items: Sequence[Any], seed: int, phase_timeout_ms: float
    ) -> SimFaults | None:
        """The faults of a config's ``faults:`` list, ``None`` when it is empty; raise
        ``ValueError`` (one line naming the item) for a bad or refused item."""
        if not items:
            return None
        return cls(parse_faults(items), seed, phase_timeout_ms)

    def _count(self, kind: str, phase: str) -> None:
        self.applied[kind] += 1
        self.by_phase[f"{kind}/{phase}"] += 1

    def copies(self, src: str, dst: str, *, cycle: int, phase: str, seq: int, last: bool) -> int:
        """How many copies of one message arrive on time (0: lost for its phase).

        ``last``: the sender sends nothing more in this phase (a held-back message is then
        late)."""
        copies, late_ms, held = 1, 0.0, False
        for i, f in enumerate(self.specs):
            if isinstance(f, PartitionFault):
                if f.separates(src, dst, cycle):
                    self._count("partition", phase)
                    self.lost["partition"] += 1
                    return 0
                continue
            if not f.applies(src, dst, cycle, phase):
                continue
            u = _draw(self.seed, i, src, dst, cycle, phase, seq)
            if u >= getattr(f, "probability", 1.0):
                continue
            self._count(f.kind, phase)
            if isinstance(f, DropFault):
                self.lost["drop"] += 1
                return 0
            if isinstance(f, DuplicateFault):
                copies += 1
            elif isinstance(f, DelayFault):
                late_ms += f.draw_s(random.Random(u)) * 1000.0
            elif isinstance(f, ReorderFault):
                held = True
        if late_ms >= self.phase_timeout_ms or (held and last):
            self.lost["late"] += 1
            return 0
        return copies

    def summary(self) -> dict[str, Any]:
        """What ``summary.json`` says of the faults (``faults``, ``faults_by_phase``,
        ``lost``)."""
        return {
            "faults": dict(sorted(self.applied.items())),
            "faults_by_phase": dict(sorted(self.by_phase.items())),
            "lost": dict(sorted(self.lost.items())),
        }
