"""Robot faults in the one-process engine (navigate.md "Robot faults", "Fault simulation"):
``kill`` of a robot at a cycle (it stops reporting and acting and lies where it stands, and
every node hears of it, as ``run``'s nodes see its liveliness token go) and ``actuation``
faults (a move skipped or carried out a cycle late, drawn as the robot process draws them).
"""

from __future__ import annotations

from collections import Counter
from collections.abc import Sequence

from netguide.nodes.protocol import Action, Status
from netguide.robots.actuation import actuation_fault
from netguide.robots.state import RobotState
from netguide.runtime.actuation import check_robots
from netguide.runtime.faults import FaultSpec, KillFault


def robot_of(target: str, robots: int, where: str) -> int | None:
    """The robot id of a ``robot/<id>`` target (``None``: not a robot); raise ``ValueError``
    naming ``where`` when there is no such robot."""
    role, _, ident = target.partition("/")
    if role != "robot":
        return None
    if not ident.isdigit() or int(ident) >= robots:
        raise ValueError(f"{where}: target {target}: no such robot (0..{robots - 1})")
    return int(ident)


class RobotFaults:
    """The robot faults of one simulated run: who dies when, and each move's actuation."""

    def __init__(self, specs: Sequence[FaultSpec], seed: int, robots: int) -> None:
        check_robots(specs, robots)
        self.specs = list(specs)
        self.seed = seed
        self.kills: dict[int, list[int]] = {}
        for i, f in enumerate(specs):
            if isinstance(f, KillFault):
                rid = robot_of(f.target, robots, f"faults[{i}]")
                if rid is not None:
                    self.kills.setdefault(f.cycle, []).append(rid)
        self.applied: Counter[str] = Counter()

    def killed_at(self, cycle: int, robots: Sequence[RobotState]) -> list[int]:
        """The robots killed at the start of ``cycle`` (those still on the roadmap or queued:
        killing a robot that has left changes nothing)."""
        out = [
            r for r in sorted(set(self.kills.get(cycle, []))) if robots[r].status is not Status.DONE
        ]
        self.applied["kill"] += len(out)
        return out

    def mode(self, robot: int, cycle: int) -> str | None:
        """The actuation fault on ``robot``'s move of ``cycle`` (``None``: it makes it)."""
        return actuation_fault(self.specs, self.seed, robot, cycle)

    def execute(
        self, rb: RobotState, action: Action | None, succ: Sequence[Sequence[int]], cycle: int
    ) -> None:
        """``rb`` executes ``action`` of ``cycle`` under the actuation faults."""
        mode = None
        if action is not None and action.target is not None:
            mode = self.mode(rb.robot, cycle)
        before = rb.faulted
        rb.apply(action, succ, mode)
        self.applied["actuation"] += rb.faulted - before
