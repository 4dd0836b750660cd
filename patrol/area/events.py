"""Event handling conditions and dispatch (STP §4, Eqs. 1-4, Algorithms 4-8).

An event ``e = (l, t, T)``: at cell ``l``, needing ``t`` time units of handling, to be finished
within ``T`` from now. ``d_min`` is the least shortest-path time of any robot to ``l``,
``dN_min`` the time until the next robot arrives at ``l`` moving along the cycle, ``L`` the
cycle length, ``k`` the number of robots.

* ``Feasible = d_min + t <= T`` (Eq. 1), else "cannot handle event";
* ``NoBreak = dN_min + t <= T`` (Eq. 2);
* ``NoDivision = L·(1 − 1/k) + dN_min + t > T`` (Eq. 3);
* PatrolEvent (Algorithm 8): not Feasible -> refuse; not NoBreak -> IsolatedEvent; NoDivision
  -> SingleRoundEvent; otherwise CooperateEvent.

CooperateEvent (Algorithm 4): ``r = max(1, floor((T − dN_min) / L))`` rounds and
``x = t / (r·k)`` per pass. A robot pauses at ``l``, so a round lasts ``L + x`` and the last
pass ends at ``dN_min + r·L − L/k + t/k``; where the seed's ``r`` overruns ``T`` the largest
``r`` that fits is used instead (``r_reduced``). SingleRoundEvent (Algorithm 5, Eq. 4):
``n = floor(k·(T − t − dN_min) / L)``, the first robot and the ``n`` behind it share ``t``.

Per-pass cap (area-patrol.md: "if ``x > L/k`` each pass handles ``L/k``"): a robot handling at
``l`` must also be *gone* from ``l`` when the next robot arrives, and robots on the cycle must
stay at least one move apart (the longest move ``c_max``), else they share a cell. So a pass
ends at the latest ``c_max`` before the next robot's arrival at ``l``: with even spacing the cap
is ``L/k − c_max`` (the seed's ``L/k`` counts the hand-over instant as free); excess handling
goes on at later passes until ``t`` is done, as the spec says.
"""

from __future__ import annotations

import enum
import math
import random
from dataclasses import dataclass

from netguide.patrol.area.cycle import Cycle
from netguide.patrol.area.grid import Cell


class EventKind(enum.Enum):
    REFUSED = "refused"
    ISOLATED = "isolated"
    SINGLE_ROUND = "single_round"
    COOPERATE = "cooperate"


@dataclass(frozen=True)
class Event:
    """``at`` cell, occurring at ``time`` (patrol clock), ``handle`` = t, ``deadline`` = T."""

    at: Cell
    time: float
    handle: float
    deadline: float


def feasible(d_min: float, t: float, deadline: float) -> bool:
    return d_min + t <= deadline + 1e-9


def no_break(dn_min: float, t: float, deadline: float) -> bool:
    return dn_min + t <= deadline + 1e-9


def no_division(length: float, k: int, *, dn_min: float, t: float, deadline: float) -> bool:
    return length * (1 - 1 / k) + dn_min + t > deadline + 1e-9


def patrol_event(
    d_min: float, dn_min: float, *, length: float, k: int, t: float, deadline: float
) -> EventKind:
    """PatrolEvent (Algorithm 8): which procedure handles the event."""
    if not feasible(d_min, t, deadline):
        return EventKind.REFUSED
    if not no_break(dn_min, t, deadline):
        return EventKind.ISOLATED
    if no_division(length, k, dn_min=dn_min, t=t, deadline=deadline):
        return EventKind.SINGLE_ROUND
    return EventKind.COOPERATE


@dataclass(frozen=True)
class CooperatePlan:
    rounds: int
    seed_rounds: int
    per_pass: float

    @property
    def r_reduced(self) -> bool:
        return self.rounds < self.seed_rounds


def cooperate_plan(
    length: float, k: int, *, dn_min: float, t: float, deadline: float
) -> CooperatePlan:
    """Rounds and per-pass handling of CooperateEvent, ``r`` reduced where it would overrun."""
    seed_r = max(1, math.floor((deadline - dn_min) / length + 1e-12))
    # last pass ends at dn + r·L − L/k + t/k <= T
    fit = math.floor((deadline - dn_min + (length - t) / k) / length + 1e-12)
    r = max(1, min(seed_r, fit))
    return CooperatePlan(r, seed_r, t / (r * k))


def single_round_helpers(length: float, k: int, *, dn_min: float, t: float, deadline: float) -> int:
    """Eq. 4: ``n = floor(k·(T − t − dN_min) / L)`` robots behind the first can help."""
    return max(0, math.floor(k * (deadline - t - dn_min) / length + 1e-12))


def generated_events(
    cycle: Cycle, k: int, *, n: int, seed: int, every: float | None
) -> list[Event]:
    """``n`` events of mixed urgency at random cycle cells, one every ``every`` (default 2L):
    in turn one with plenty of time (cooperate), one with less than a round (single round)
    and an urgent one (isolated when some robot is nearer than the next along the cycle)."""
    rng = random.Random(seed)
    length = cycle.length
    gap = every if every is not None else 2 * length
    out = []
    for i in range(n):
        cell = cycle.cells[rng.randrange(len(cycle))]
        handle = rng.uniform(0.05, 0.8) * length / k
        kind = i % 3
        if kind == 0:
            deadline = length * rng.uniform(1.5, 3.0) + handle
        elif kind == 1:
            deadline = handle + length * rng.uniform(0.3, 0.7)
        else:
            deadline = handle + rng.uniform(0.3, 0.9) * length / k
        out.append(Event(cell, (i + 1) * gap, handle, deadline))
    return out
