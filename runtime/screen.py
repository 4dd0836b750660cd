"""Screening at the door: a queue that only lets in the messages a process may act on.

A node subscribes to its whole inbox (``ng/<run>/n/<me>/from/*/*``), so anyone can write
there. :class:`ScreenedQueue` is the sink of such a subscription: every delivery passes a
check first; what fails is dropped at once and counted by cause (runtime.md: "A node drops
(and counts) any message on its inbox from a non-neighbour"). Nothing rejected ever reaches
the shell's phase logic, so a node never acts on it.

The queue is bounded per sender (``per_sender``: a flood costs the flooder, dropped as
``flood``) and, given a :class:`~netguide.runtime.bounds.Horizon`, keeps nothing beyond the
next cycle (``future``). The checks also hold every message to the world's
:class:`~netguide.runtime.bounds.Bounds` (causes ``bound_<what>``; docs/runtime.md,
"Security").

:func:`inbox_check`, :func:`report_check` and :func:`ctl_check` are the checks of the node
shell, :func:`robot_check` that of the robot shell.
"""

from __future__ import annotations

import queue
import threading
from collections import Counter
from collections.abc import Callable, Collection, Sequence
from typing import Any

from netguide.runtime.bounds import Bounds, Horizon
from netguide.runtime.keys import KeySchemeError, parse_key, proc_name
from netguide.runtime.transport import Copies, Delivery
from netguide.runtime.wire.messages import Action, Confirm, Report, Tick

#: the one process that writes ``ctl/**``
ORCHESTRATOR = "orchestrator/0"

#: a check returns ``None`` to accept a delivery, or the cause it is dropped for
Check = Callable[[Delivery], str | None]


class ScreenedQueue(queue.Queue[Delivery]):
    """A :class:`queue.Queue` of deliveries that drops (and counts in :attr:`rejected`) every
    item its ``check`` refuses. Safe to fill from Zenoh callback threads."""

    def __init__(
        self,
        check: Check,
        maxsize: int = 0,
        *,
        per_sender: int | None = None,
        horizon: Horizon | None = None,
        copies: bool = False,
    ) -> None:
        super().__init__(maxsize)
        self.check = check
        #: with ``copies``: a copy of the message last taken on a key is dropped by the
        #: transport before it is validated (:class:`~netguide.runtime.transport.Copies`)
        self.copies = Copies() if copies else None
        self.per_sender = per_sender
        self.horizon = horizon
        self.rejected: Counter[str] = Counter()
        self._count_lock = threading.Lock()
        #: deliveries queued now, by sender
        self._held: Counter[str] = Counter()

    def _refuse(self, item: Delivery) -> str | None:
        cause = self.check(item)
        if cause is None and self.horizon is not None and self.horizon.future(item.msg.cycle):
            cause = "future"
        if cause is None and self.per_sender is not None:
            src = item.msg.src
            if self._held[src] >= self.per_sender:
                cause = "flood"
            else:
                self._held[src] += 1
        if cause is not None:
            self.rejected[cause] += 1
            if self.copies is not None:  # its copy is screened again, not taken for a copy
                self.copies.forget(item.key)
        return cause

    def put(self, item: Delivery, block: bool = True, timeout: float | None = None) -> None:
        with self._count_lock:
            if self._refuse(item) is not None:
                return
        super().put(item, block, timeout)

    def _get(self) -> Delivery:
        item = super()._get()
        if self.per_sender is not None:
            with self._count_lock:
                self._held[item.msg.src] -= 1
        return item

    def rejected_snapshot(self) -> dict[str, int]:
        with self._count_lock:
            return dict(self.rejected)


class ScreenedCall(ScreenedQueue):
    """A sink that keeps nothing: each delivery its ``check`` accepts goes to ``call`` at once,
    from the transport's thread (for a message whose newest copy is all that counts, such as
    ``ctl/down``: nothing piles up while the process is stopped)."""

    def __init__(self, check: Check, call: Callable[[Any], None]) -> None:
        super().__init__(check)
        self.call = call

    def put(self, item: Delivery, block: bool = True, timeout: float | None = None) -> None:
        with self._count_lock:
            if self._refuse(item) is not None:
                return
        self.call(item.msg)


def _bounded(bounds: Bounds | None, d: Delivery) -> str | None:
    if bounds is None:
        return None
    cause = bounds.violation(d.msg)
    return None if cause is None else f"bound_{cause}"


def inbox_check(
    node: int | str,
    neighbours: Collection[int | str],
    bounds: Bounds | None = None,
    heard: Callable[[int, int], None] | None = None,
) -> Check:
    """Accept on node ``node``'s inbox only messages of a neighbour: the key's ``from/<src>``
    must be a neighbour (else ``non_neighbour``) and the envelope's ``src`` must be that
    node (else ``spoofed``); a key outside the inbox is ``misrouted``; a message out of the
    world's ``bounds`` is ``bound_<what>``. ``heard(src, cycle)`` is told of every message
    that its sender wrote, within bounds, a non-neighbour's included: evidence that the
    sender is alive (navigate.md "Node failover")."""
    allowed = {str(n) for n in neighbours}
    me = str(node)

    def check(d: Delivery) -> str | None:
        try:
            k = parse_key(d.key)
        except KeySchemeError:
            return "misrouted"
        if k.kind != "inbox" or k.node != me or k.peer is None:
            return "misrouted"
        if d.msg.src != proc_name("node", k.peer) or d.msg.phase != k.name:
            return "non_neighbour" if k.peer not in allowed else "spoofed"
        cause = _bounded(bounds, d)
        if cause is None and heard is not None and k.peer.isdigit():
            heard(int(k.peer), int(d.msg.cycle))
        if k.peer not in allowed:
            return "non_neighbour"
        return cause

    return check


def _from_robot(
    node: int | str, kind: str, cls: type[Report] | type[Confirm], bounds: Bounds | None
) -> Check:
    """Accept on ``ng/<run>/n/<node>/<kind>/<robot>`` only a ``cls`` message sent by
    ``robot/<robot>`` about robot ``<robot>``, within the world's ``bounds``."""
    me = str(node)

    def check(d: Delivery) -> str | None:
        try:
            k = parse_key(d.key)
        except KeySchemeError:
            return "misrouted"
        if k.kind != kind or k.node != me or k.robot is None:
            return "misrouted"
        m = d.msg
        if not isinstance(m, cls) or str(m.robot) != k.robot:
            return "spoofed"
        if m.src != proc_name("robot", k.robot):
            return "spoofed"
        return _bounded(bounds, d)

    return check


def report_check(node: int | str, bounds: Bounds | None = None) -> Check:
    """Accept on ``ng/<run>/n/<node>/report/<robot>`` only a :class:`Report` sent by
    ``robot/<robot>`` about robot ``<robot>``, within the world's ``bounds``."""
    return _from_robot(node, "report", Report, bounds)


def ctl_check(bounds: Bounds | None = None, horizon: Horizon | None = None) -> Check:
    """Accept on ``ctl/**`` only the orchestrator's messages within ``bounds`` (a tick of a
    cycle past the run's last is ``bound_cycle``); an accepted tick advances ``horizon``."""

    def check(d: Delivery) -> str | None:
        if d.msg.src != ORCHESTRATOR:
            return "spoofed"
        cause = _bounded(bounds, d)
        if cause is None and horizon is not None and isinstance(d.msg, Tick):
            horizon.advance(d.msg.cycle)
        return cause

    return check


def robot_check(robot: int | str, bounds: Bounds | None = None) -> Check:
    """Accept on robot ``robot``'s queue: actions on ``r/<robot>/action/<node>`` written
    by that node (``spoofed`` otherwise) for this robot (``foreign``), pings of the node
    of the key, the orchestrator's control messages; all within the world's ``bounds``. Which
    node may act for the robot (its current owner) is the shell's check."""
    me = str(robot)

    def check(d: Delivery) -> str | None:
        try:
            k = parse_key(d.key)
        except KeySchemeError:
            return "misrouted"
        m = d.msg
        if k.kind == "action":
            if not isinstance(m, Action) or k.robot != me or str(m.robot) != me:
                return "foreign"
            if k.node is None or m.src != proc_name("node", k.node):
                return "spoofed"
        elif k.kind == "ping":
            if k.node is None or m.src != proc_name("node", k.node):
                return "spoofed"
        elif k.kind == "ctl":
            if m.src != ORCHESTRATOR:
                return "spoofed"
        else:
            return "misrouted"
        return _bounded(bounds, d)

    return check


def confirm_check(node: int | str, bounds: Bounds | None = None) -> Check:
    """Accept on ``ng/<run>/n/<node>/confirm/<robot>`` only a :class:`Confirm` sent by
    ``robot/<robot>`` about robot ``<robot>``, within the world's ``bounds``."""
    return _from_robot(node, "confirm", Confirm, bounds)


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
