"""Semantic bounds on inbound messages (docs/runtime.md, "Security").

The schema (:mod:`netguide.runtime.wire.messages`) says a vertex is an ``int``; the world says
which ints are vertices. :class:`Bounds` checks every id, cycle, round and list length of a
navigation message against the world before anything uses it: :meth:`Bounds.violation`
returns the cause a message is dropped for (``vertex``, ``robot``, ``node``, ``cycle``,
``round``, ``length``), or ``None``. :class:`Horizon` is the newest cycle a process knows of,
so that its queues keep at most the current and the next cycle (``future`` beyond).
"""

from __future__ import annotations

import threading
from collections.abc import Callable, Iterable
from dataclasses import dataclass
from typing import Any

from netguide.runtime.wire import messages as m

Cause = str | None


class Horizon:
    """The newest cycle this process started or was told of (``-1``: none yet); messages of
    a cycle beyond ``cycle + 1`` are ``future`` and are not kept. Thread-safe."""

    def __init__(self) -> None:
        self._cycle = -1
        self._lock = threading.Lock()

    @property
    def cycle(self) -> int:
        return self._cycle

    def advance(self, cycle: int) -> None:
        with self._lock:
            if cycle > self._cycle:
                self._cycle = cycle

    def future(self, cycle: int) -> bool:
        return cycle > self._cycle + 1


@dataclass(frozen=True)
class Bounds:
    """The world's bounds: ``vertices``, ``robots`` and ``nodes`` are ids ``0..n-1``; cycles
    run up to ``max_cycle``; a max-plus exchange has at most ``max_rounds`` rounds, a cycle
    ``select_rounds`` selection rounds and ``follow_rounds`` follow rounds."""

    vertices: int
    robots: int
    nodes: int
    max_cycle: int
    max_rounds: int
    select_rounds: int = 1
    follow_rounds: int = 1

    def violation(self, msg: Any) -> Cause:
        """Why ``msg`` is out of the world's bounds, or ``None``."""
        if not 0 <= msg.cycle <= self.max_cycle:
            return "cycle"
        check = _CHECKS.get(type(msg))
        return None if check is None else check(self, msg)

    # -- the pieces ------------------------------------------------------------------------
    def _v(self, *vs: int | None) -> bool:
        return all(v is None or 0 <= v < self.vertices for v in vs)

    def _r(self, robots: Iterable[int]) -> bool:
        return all(0 <= r < self.robots for r in robots)

    def _entry(self, e: Any) -> Cause:
        if not self._r((e.robot,)):
            return "robot"
        # every vertex a report names: the planner indexes its tables by them
        if not self._v(e.vertex, e.prev, e.goal, e.start, e.pending, e.origin, e.avoid):
            return "vertex"
        return None

    def _many(self, n: int) -> bool:
        return n <= self.robots


#: the columns of a packed report that hold a vertex the bounds check (-1: ``None``)
_INFO_VERTICES = [
    m.REPORT_COLUMNS.index(c)
    for c in ("vertex", "prev", "goal", "start", "pending", "origin", "avoid")
]
_INFO_ROBOT = m.REPORT_COLUMNS.index("robot")


def _info(b: Bounds, msg: m.Info) -> Cause:
    rows = msg.rows()
    # every robot once, but a dead one on each vertex it may lie on
    if len(rows) > 2 * b.robots:
        return "length"
    if not len(rows):
        return None
    high = rows.max(axis=0).tolist()
    if high[_INFO_ROBOT] < b.robots and max(high[k] for k in _INFO_VERTICES) < b.vertices:
        return None
    # some row is out of bounds; as :meth:`Bounds._entry` row by row: the first bad row's
    # robot, else its vertices
    bad_robot = rows[:, _INFO_ROBOT] >= b.robots
    bad = bad_robot | (rows[:, _INFO_VERTICES] >= b.vertices).any(axis=1)
    return "robot" if bad_robot[int(bad.argmax())] else "vertex"


def _candidates(b: Bounds, msg: m.Candidates) -> Cause:
    if not b._many(len(msg.sets)):
        return "length"
    for cs in msg.sets:
        if not b._r((cs.robot,)):
            return "robot"
        n = len(cs.paths)
        lengths = cs.lengths
        if n > b.vertices or len(cs.payoffs) != n or (lengths is not None and len(lengths) != n):
            return "length"
        for path in cs.paths:
            if len(path) > b.vertices:
                return "length"
            if not b._v(*path):
                return "vertex"
    return None


def _maxplus(b: Bounds, msg: m.MaxPlus) -> Cause:
    if msg.round > b.max_rounds:
        return "round"
    return None


def _selection(b: Bounds, msg: m.Selection) -> Cause:
    if msg.round > b.select_rounds:
        return "round"
    if not b._many(len(msg.choices)) or not b._many(len(msg.moves)):
        return "length"
    if not b._r(msg.choices) or not b._r(s.robot for s in msg.moves):
        return "robot"
    if any(c > b.vertices for c in msg.choices.values()):
        return "length"
    if not all(b._v(s.vertex, s.target, s.follow) for s in msg.moves):
        return "vertex"
    return None


def _verdicts(b: Bounds, msg: m.Verdicts) -> Cause:
    if not b._many(len(msg.verdicts)):
        return "length"
    return None if b._r(msg.verdicts) else "robot"


def _grants(b: Bounds, msg: m.Grants) -> Cause:
    if msg.round > b.follow_rounds:
        return "round"
    if not b._many(len(msg.robots)):
        return "length"
    return None if b._r(msg.robots) else "robot"


def _action(b: Bounds, msg: m.Action) -> Cause:
    if not b._r((msg.robot,)):
        return "robot"
    return None if b._v(msg.next, msg.avoid) else "vertex"


def _confirm(b: Bounds, msg: m.Confirm) -> Cause:
    if not b._r((msg.robot,)):
        return "robot"
    return None if b._v(msg.source, msg.target) else "vertex"


def _tick(b: Bounds, msg: m.Tick) -> Cause:
    if msg.nodes is not None and (
        len(msg.nodes) > b.nodes or not all(0 <= n < b.nodes for n in msg.nodes)
    ):
        return "node"
    return None


def _down(b: Bounds, msg: m.Down) -> Cause:
    if len(msg.nodes) > b.nodes or not all(0 <= n < b.nodes for n in msg.nodes):
        return "node"
    return None


def _query(b: Bounds, msg: m.Query) -> Cause:
    if not b._many(len(msg.robots)):
        return "length"
    return None if b._r(msg.robots) else "robot"


def _state(b: Bounds, msg: m.State) -> Cause:
    # a state names no start, pending move or origin
    if not b._r((msg.robot,)):
        return "robot"
    return None if b._v(msg.vertex, msg.prev, msg.goal) else "vertex"


_CHECKS: dict[type, Callable[[Bounds, Any], Cause]] = {
    m.Report: Bounds._entry,
    m.State: _state,
    m.Info: _info,
    m.Candidates: _candidates,
    m.MaxPlus: _maxplus,
    m.Selection: _selection,
    m.Verdicts: _verdicts,
    m.Grants: _grants,
    m.Action: _action,
    m.Confirm: _confirm,
    m.Tick: _tick,
    m.Query: _query,
    m.Down: _down,
}


def default_max_cycle(vertices: int, robots: int) -> int:
    """The cycle bound when the deployment names none: twice the default run length
    (``10 x |V| + 10 x robots``, configs.md ``limits.max_cycles``)."""
    return 2 * (10 * vertices + 10 * robots)
