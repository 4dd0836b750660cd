"""The actuation fault of the ``faults:`` grammar (interfaces.md "Faults"; navigate.md
"Fail-safe under loss", "Robot faults"): a robot that does not carry out its move
(``mode: skip``) or carries it out one cycle late (``mode: late``).

It is a fault of the robot, not of a link: the robot draws it when it executes an action
(``netguide.robots.actuation``), in ``netguide simulate`` and ``netguide run`` alike.
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import Annotated, Literal

from pydantic import BaseModel, ConfigDict, Field, model_validator

RobotIndex = Annotated[int, Field(ge=0)]


class ActuationFault(BaseModel):
    """``{kind: actuation, mode: skip | late, robots: "*" | [ids], probability, cycles}``:
    each move the robots of ``robots`` are sent within ``cycles`` is skipped or carried out one
    cycle late with ``probability``."""

    model_config = ConfigDict(extra="forbid", frozen=True)

    kind: Literal["actuation"]
    mode: Literal["skip", "late"]
    robots: Literal["*"] | list[RobotIndex] = "*"
    probability: Annotated[float, Field(ge=0.0, le=1.0)] = 1.0
    cycles: tuple[int, int] | None = None

    @model_validator(mode="after")
    def _check(self) -> ActuationFault:
        c = self.cycles
        if c is not None and (c[0] < 0 or c[1] < c[0]):
            raise ValueError(f"cycles {list(c)} is not [from, to] with 0 <= from <= to")
        return self

    def applies(self, robot: int, cycle: int) -> bool:
        """Whether ``robot``'s action of ``cycle`` is within this fault's robots and window."""
        if self.cycles is not None and not (self.cycles[0] <= cycle <= self.cycles[1]):
            return False
        return self.robots == "*" or robot in self.robots


def check_robots(faults: Sequence[object], robots: int) -> None:
    """Raise ``ValueError`` (one line naming the item) when an actuation fault names a robot
    the deployment does not have."""
    for i, f in enumerate(faults):
        if isinstance(f, ActuationFault) and f.robots != "*":
            bad = [r for r in f.robots if r >= robots]
            if bad:
                raise ValueError(
                    f"faults[{i}].robots: robot {bad[0]} is not one of 0..{robots - 1}"
                )
