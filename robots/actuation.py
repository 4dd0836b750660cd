"""Whether a robot carries out the move it was sent (the actuation fault, navigate.md "Robot
faults"): drawn from ``(seed, fault index, robot, cycle)`` alone, so ``netguide simulate`` and
``netguide run`` skip or delay the same moves of the same schedule.
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import Literal

from netguide.runtime.actuation import ActuationFault
from netguide.runtime.faults import digest

Mode = Literal["skip", "late"]


def actuation_fault(faults: Sequence[object], seed: int, robot: int, cycle: int) -> Mode | None:
    """The mode of the first actuation fault of ``faults`` that hits ``robot``'s move of
    ``cycle`` (``None``: it carries the move out)."""
    for i, f in enumerate(faults):
        if not isinstance(f, ActuationFault) or not f.applies(robot, cycle):
            continue
        if digest(seed, i, "actuation", robot, cycle) / 2.0**64 < f.probability:
            return f.mode
    return None
