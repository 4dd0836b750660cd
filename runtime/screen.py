"""Screening at the door: a queue that only lets in the messages a process may act on.

A node subscribes to its whole inbox (``ng/<run>/n/<me>/from/*/*``), so anyone can write
there. :class:`ScreenedQueue` is the sink of such a subscription: every delivery passes a
check first; what fails is dropped at once and counted by cause (runtime.md: "A node drops
(and counts) any message on its inbox from a non-neighbour"). Nothing rejected ever reaches
the shell's phase logic, so a node never acts on it.

:func:`inbox_check` and :func:`report_check` are the checks of the node shell.
"""

from __future__ import annotations

import queue
import threading
from collections import Counter
from collections.abc import Callable, Collection, Sequence

from netguide.runtime.keys import KeySchemeError, parse_key, proc_name
from netguide.runtime.transport import Delivery
from netguide.runtime.wire.messages import Confirm, Report

#: a check returns ``None`` to accept a delivery, or the cause it is dropped for
Check = Callable[[Delivery], str | None]


class ScreenedQueue(queue.Queue[Delivery]):
    """A :class:`queue.Queue` of deliveries that drops (and counts in :attr:`rejected`) every
    item its ``check`` refuses. Safe to fill from Zenoh callback threads."""

    def __init__(self, check: Check, maxsize: int = 0) -> None:
        super().__init__(maxsize)
        self.check = check
        self.rejected: Counter[str] = Counter()
        self._count_lock = threading.Lock()

    def put(self, item: Delivery, block: bool = True, timeout: float | None = None) -> None:
        cause = self.check(item)
        if cause is not None:
            with self._count_lock:
                self.rejected[cause] += 1
            return
        super().put(item, block, timeout)

    def rejected_snapshot(self) -> dict[str, int]:
        with self._count_lock:
            return dict(self.rejected)


def inbox_check(node: int | str, neighbours: Collection[int | str]) -> Check:
    """Accept on node ``node``'s inbox only messages of a neighbour: the key's ``from/<src>``
    must be a neighbour (else ``non_neighbour``) and the envelope's ``src`` must be that
    node (else ``spoofed``); a key outside the inbox is ``misrouted``."""
    allowed = {str(n) for n in neighbours}
    me = str(node)

    def check(d: Delivery) -> str | None:
        try:
            k = parse_key(d.key)
        except KeySchemeError:
            return "misrouted"
        if k.kind != "inbox" or k.node != me or k.peer is None:
            return "misrouted"
        if k.peer not in allowed:
            return "non_neighbour"
        if d.msg.src != proc_name("node", k.peer) or d.msg.phase != k.name:
            return "spoofed"
        return None

    return check


def report_check(node: int | str) -> Check:
    """Accept on ``ng/<run>/n/<node>/report/<robot>`` only a :class:`Report` sent by
    ``robot/<robot>`` about robot ``<robot>``."""
    me = str(node)

    def check(d: Delivery) -> str | None:
        try:
            k = parse_key(d.key)
        except KeySchemeError:
            return "misrouted"
        if k.kind != "report" or k.node != me or k.robot is None:
            return "misrouted"
        m = d.msg
        if not isinstance(m, Report) or str(m.robot) != k.robot:
            return "spoofed"
        if m.src != proc_name("robot", k.robot):
            return "spoofed"
        return None

    return check


def confirm_check(node: int | str) -> Check:
    """Accept on ``ng/<run>/n/<node>/confirm/<robot>`` only a :class:`Confirm` sent by
    ``robot/<robot>`` about robot ``<robot>``."""
    me = str(node)

    def check(d: Delivery) -> str | None:
        try:
            k = parse_key(d.key)
        except KeySchemeError:
            return "misrouted"
        if k.kind != "confirm" or k.node != me or k.robot is None:
            return "misrouted"
        m = d.msg
        if not isinstance(m, Confirm) or str(m.robot) != k.robot:
            return "spoofed"
        if m.src != proc_name("robot", k.robot):
            return "spoofed"
        return None

    return check


class Whereabouts:
    """Where each robot last reported to this node, to reject reports that teleport
    (runtime.md, "Security": a vertex not adjacent to the last one is rejected and counted).

    A robot that reported to this node in cycle ``c − 1`` from vertex ``u`` must report from
    ``u`` or a successor of ``u`` in cycle ``c``. A robot new to this node (it came from a
    neighbour's area, or entered) has no history here and passes; ownership is checked
    separately.
    """

    def __init__(self, succ: Sequence[Collection[int]]) -> None:
        self.succ = succ
        self.last: dict[int, tuple[int, int | None]] = {}

    def plausible(self, robot: int, cycle: int, vertex: int | None) -> bool:
        seen = self.last.get(robot)
        if vertex is None or seen is None or seen[0] != cycle - 1 or seen[1] is None:
            return True
        u = seen[1]
        return vertex == u or vertex in self.succ[u]

    def saw(self, robot: int, cycle: int, vertex: int | None) -> None:
        self.last[robot] = (cycle, vertex)
