"""The robots' confirmations to a sensor node, under ``netguide run`` (navigate.md "Confirmed
acceleration"; runtime.md "One cycle, per node").

:class:`ConfirmDesk` takes a cycle's confirmations off the node's screened confirm
subscription (``ng/<run>/n/<node>/confirm/*``): one per robot, of the robots the node's
actions move, until all are in or the phase deadline. Every one counts: besides releasing a
vertex to a follower, a confirmation frees the fail-safe memory of the vertex the robot left.
"""

from __future__ import annotations

from collections.abc import Collection

from netguide.nodes import wire as convert
from netguide.nodes.protocol import Confirm
from netguide.runtime.bounds import Bounds
from netguide.runtime.deadlines import Clock, Deadline, Mailbox
from netguide.runtime.keys import proc_name
from netguide.runtime.screen import ScreenedQueue, confirm_check
from netguide.runtime.wire.messages import Confirm as WireConfirm


class ConfirmDesk:
    """The confirm side of node ``node``."""

    def __init__(
        self,
        node: int,
        clock: Clock,
        *,
        bounds: Bounds | None = None,
        per_sender: int | None = None,
    ) -> None:
        #: the subscription sink of ``ng/<run>/n/<node>/confirm/*``
        self.queue = ScreenedQueue(confirm_check(node, bounds), per_sender=per_sender)
        self.box = Mailbox(self.queue, clock, per_sender=per_sender)
        self.received = 0
        self.size = 0

    def collect(
        self, cycle: int, robots: Collection[int], deadline: Deadline
    ) -> tuple[list[Confirm], bool]:
        """The confirmations of ``cycle`` from ``robots``, until ``deadline``; and whether
        the deadline passed first."""
        names = {proc_name("robot", r): r for r in robots}
        got = self.box.collect(cycle, "confirm", names, deadline)
        out: list[Confirm] = []
        for src, msg in sorted(got.messages.items()):
            if isinstance(msg, WireConfirm) and msg.robot == names[src]:
                out.append(convert.confirm_value(msg))
                self.received += 1
                self.size += got.sizes.get(src, 0)
        return out, got.missed
