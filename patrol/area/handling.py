"""Applying one disturbance to the patrol (STP §4, Algorithms 4-8 and IsolatedRecovery; robot
loss, §3.4): the passes at the event's cell, the leaver's collision-free detour (SIPP), the
re-spacing after it, and one report per event and loss (docs/area-patrol.md, "Events").
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from netguide.patrol.area.cycle import Cycle
from netguide.patrol.area.errors import InfeasibleError
from netguide.patrol.area.events import (
    Event,
    EventKind,
    cooperate_plan,
    patrol_event,
    single_round_helpers,
)
from netguide.patrol.area.finegraph import FineGraph
from netguide.patrol.area.grid import Cell
from netguide.patrol.area.respace import respace
from netguide.patrol.area.timeline import EPS, Arrival, Track
from netguide.patrol.area.transit import INF, Reservations, sipp


@dataclass(frozen=True)
class RobotLoss:
    """Robot ``robot`` leaves the area at patrol time ``time``."""

    robot: int
    time: float


@dataclass(frozen=True)
class Pass:
    robot: int
    arrival: float
    handled: float
    waited: float


@dataclass(frozen=True)
class EventReport:
    event: Event
    kind: EventKind
    robots: int
    d_min: float
    dn_min: float
    handled: float
    handled_on_time: bool
    finished_at: float | None
    recovery_time: float
    recovery_bound: float | None
    worst_interval_increase: float
    passes: tuple[Pass, ...]
    rounds: int | None = None
    seed_rounds: int | None = None
    helpers: int | None = None
    leaver: int | None = None
    deferred: float = 0.0
    note: str = ""


@dataclass(frozen=True)
class LossReport:
    robot: int
    time: float
    survivors: int
    reorganisation_time: float
    bound: float
    within_bound: bool
    deferred: float = 0.0


@dataclass
class TrackState:
    graph: FineGraph
    cycle: Cycle
    tracks: list[Track]
    patrol_start: float = 0.0
    windows: list[tuple[float, float, Cell]] = field(default_factory=list)
    #: (time, recovered) of every disturbance: robots are evenly spaced again after recovered
    settles: list[tuple[float, float]] = field(default_factory=list)

    def active(self) -> list[Track]:
        return [t for t in self.tracks if t.end is None]


def _existing_hold(tr: Track, idx: int) -> float:
    if idx + 1 < len(tr.arrivals):
        a, b = tr.arrivals[idx], tr.arrivals[idx + 1]
        return b.time - a.time - tr.cycle.costs[a.index]
    return tr.hold


def _apply_waits(state: TrackState, waits: dict[int, float], t: float) -> None:
    for tr in state.active():
        w = waits.get(tr.robot, 0.0)
        if w <= EPS:
            continue
        idx = tr.first_after(t)
        tr.truncate(idx, _existing_hold(tr, idx) + w)


def _next_at(
    state: TrackState, li: int, after: tuple[float, int], exclude: int | None = None
) -> tuple[float, int, int] | None:
    """The first arrival at cycle index ``li`` later than ``after`` = (time, robot)."""
    best: tuple[float, int, int] | None = None
    for tr in state.active():
        if tr.robot == exclude:
            continue
        idx = tr.cycle_arrival(li, after[0])
        while idx >= 0 and (tr.arrivals[idx].time, tr.robot) <= after:
            idx = tr.cycle_arrival(li, tr.arrivals[idx].time, strict=True)
        if idx < 0:
            continue
        cand = (tr.arrivals[idx].time, tr.robot, idx)
        if best is None or cand[:2] < best[:2]:
            best = cand
    return best


def _prev_at(state: TrackState, li: int, before: float, exclude: int) -> float | None:
    """The latest arrival of another robot at cycle index ``li`` at or before ``before``."""
    latest: float | None = None
    for tr in state.active():
        if tr.robot == exclude:
            continue
        tr.extend(before)
        for a in tr.arrivals:
            if a.index == li and a.time <= before + EPS and (latest is None or a.time > latest):
                latest = a.time
    return latest


def _passes(
    state: TrackState,
    li: int,
    start: float,
    total: float,
    *,
    per_pass: float,
    max_passes: int = 10_000,
) -> list[Pass]:
    """Robots arriving at ``li`` from ``start`` on handle up to ``per_pass`` each until
    ``total`` is done; each leaves ``l`` one longest move before the next robot arrives."""
    clearance = state.cycle.max_move
    remaining = total
    out: list[Pass] = []
    after = (start - EPS, -1)
    while remaining > EPS and len(out) < max_passes:
        nxt = _next_at(state, li, after)
        if nxt is None:
            break
        a, robot, idx = nxt
        tr = state.tracks[robot]
        follower = _next_at(state, li, (a, robot), exclude=robot)
        cap = INF if follower is None else follower[0] - clearance - a
        prev = _prev_at(state, li, a, robot)
        min_hold = 0.0 if prev is None else max(0.0, prev + clearance - a)
        h = max(0.0, min(remaining, per_pass, cap))
        hold = min(max(h, min_hold), max(cap, 0.0))
        if h > EPS or hold > EPS:
            tr.truncate(idx, _existing_hold(tr, idx) + hold)
        remaining -= h
        out.append(Pass(robot, a, h, hold))
        after = (a, robot)
    return out


def _leaver(
    state: TrackState, t: float, li: int, dist_to_l: np.ndarray
) -> tuple[Track, int, float] | None:
    """IsolatedEvent's robot: least shortest-path time to ``l``; ties: the one whose shortest
    path follows its own cycle path the longest."""
    cyc, g = state.cycle, state.graph
    target = cyc.cells[li]
    cands: list[tuple[float, int, Track, int]] = []
    for tr in state.active():
        idx = tr.first_after(t)
        a = tr.arrivals[idx]
        d = a.time - t + float(dist_to_l[g.node(a.cell)])
        cands.append((d, tr.robot, tr, idx))
    if not cands:
        return None
    d_min = min(c[0] for c in cands)
    tied = [c for c in cands if c[0] <= d_min + 1e-9]

    def overlap(c: tuple[float, int, Track, int]) -> int:
        tr, idx = c[2], c[3]
        a = tr.arrivals[idx]
        if a.index < 0 or a.cell == target:
            return 0
        path = g.shortest_path(a.cell, target)
        n, j = 0, a.index
        for cell in path[1:]:
            j = cyc.successor(j)
            if cyc.cells[j] != cell:
                break
            n += 1
        return n

    best = max(tied, key=lambda c: (overlap(c), -c[1]))
    return best[2], best[3], best[0]


def _refused(ev: Event, k: int, deferred: float, why: str) -> EventReport:
    return EventReport(
        ev,
        EventKind.REFUSED,
        k,
        INF,
        INF,
        0.0,
        False,
        None,
        0.0,
        None,
        0.0,
        (),
        deferred=deferred,
        note=f"cannot handle event: {why}",
    )


def _isolated(
    state: TrackState,
    ev: Event,
    t: float,
    li: int,
    *,
    leaver: tuple[Track, int, float],
    d_min: float,
) -> tuple[list[Pass], int | None, str]:
    """IsolatedEvent: the leaver's collision-free path to ``l`` (SIPP among the others'
    reservations), then the passes at ``l``; on the cycle when no such path exists."""
    cyc = state.cycle
    length = cyc.length
    l_cell = ev.at
    tr, idx, _ = leaver
    a = tr.arrivals[idx]
    res = Reservations()
    horizon = a.time + 2 * (d_min + length) + ev.handle
    for other in state.active():
        if other is tr:
            continue
        for cell, s, e, nxt in other.occupancy(horizon + length):
            res.add(cell, s, e if e < horizon + length else INF, nxt)
    clearance = cyc.max_move
    path = sipp(
        state.graph,
        res,
        a.cell,
        l_cell,
        t0=a.time,
        goal_ok=lambda arr, end: arr <= end - clearance + EPS,
        horizon=horizon,
    )
    if path is None:
        note = "no collision-free off-cycle path; handled on the cycle"
        return _passes(state, li, t, ev.handle, per_pass=INF), None, note
    tr.truncate(idx, 0.0)
    if len(path) > 1:
        for when, cell in path[1:-1]:
            tr.arrivals.append(Arrival(when, cell, -1))
        tr.arrivals.append(Arrival(path[-1][0], l_cell, li))
    return _passes(state, li, t, ev.handle, per_pass=INF), tr.robot, ""


def _recover(state: TrackState, passes: list[Pass], t: float) -> tuple[float, float]:
    """Re-space the robots once the last pass has left: (when handling ended, recovery time)."""
    if not passes:
        return t, 0.0
    done_at = max(p.arrival + p.waited for p in passes)
    rs = respace({tr.robot: tr.phase() for tr in state.active()}, state.cycle.length)
    _apply_waits(state, rs.waits, done_at)
    return done_at, rs.time


@dataclass(frozen=True)
class _Handling:
    """How an event is handled: its passes and the figures its report names."""

    passes: list[Pass]
    bound: float | None = None
    rounds: int | None = None
    seed_rounds: int | None = None
    helpers: int | None = None
    leaver: int | None = None
    note: str = ""


def _handling(
    state: TrackState,
    ev: Event,
    t: float,
    li: int,
    *,
    kind: EventKind,
    dn_min: float,
    d_min: float,
    lv: tuple[Track, int, float] | None,
) -> _Handling:
    """PatrolEvent's dispatch (Algorithm 8) to Cooperate, SingleRound or Isolated."""
    length = state.cycle.length
    k = len(state.active())
    deadline = ev.deadline
    if kind is EventKind.REFUSED:
        return _Handling([], note="cannot handle event")
    if kind is EventKind.COOPERATE:
        plan = cooperate_plan(length, k, dn_min=dn_min, t=ev.handle, deadline=deadline)
        note = ""
        if plan.r_reduced:
            note = f"seed's r={plan.seed_rounds} would overrun T; using r={plan.rounds}"
        passes = _passes(state, li, t, ev.handle, per_pass=plan.per_pass)
        return _Handling(passes, 0.0, plan.rounds, plan.seed_rounds, note=note)
    if kind is EventKind.SINGLE_ROUND:
        helpers = single_round_helpers(length, k, dn_min=dn_min, t=ev.handle, deadline=deadline)
        passes = _passes(state, li, t, ev.handle, per_pass=ev.handle / (helpers + 1))
        return _Handling(passes, length / k, helpers=helpers)
    if lv is None:
        return _Handling([], note="no robot can leave the cycle")
    passes, leaver, note = _isolated(state, ev, t, li, leaver=lv, d_min=d_min)
    return _Handling(passes, length / k, leaver=leaver, note=note)


def handle_event(
    state: TrackState, ev: Event, t: float, deferred: float
) -> tuple[EventReport, float]:
    """Handle ``ev`` at ``t`` (``deferred`` after its own time); the report and when the
    robots are evenly spaced again."""
    cyc = state.cycle
    active = state.active()
    k = len(active)
    if ev.at not in cyc.index or k == 0:
        why = "not a patrolled cell" if ev.at not in cyc.index else "no robot left"
        return _refused(ev, k, deferred, why), t
    li = cyc.index[ev.at]
    dist_to_l = state.graph.distances_to(ev.at)
    dns = []
    for tr in active:
        idx = tr.cycle_arrival(li, t)
        dns.append(tr.arrivals[idx].time - t if idx >= 0 else INF)
    dn_min = min(dns)
    lv = _leaver(state, t, li, dist_to_l)
    d_min = min(dn_min, lv[2] if lv is not None else INF)
    deadline = ev.deadline - deferred
    kind = patrol_event(d_min, dn_min, length=cyc.length, k=k, t=ev.handle, deadline=deadline)
    due = Event(ev.at, ev.time, ev.handle, deadline)
    h = _handling(state, due, t, li, kind=kind, dn_min=dn_min, d_min=d_min, lv=lv)
    passes = h.passes
    handled = sum(p.handled for p in passes)
    finished = max((p.arrival + p.handled for p in passes if p.handled > EPS), default=None)
    on_time = (
        kind is not EventKind.REFUSED
        and handled >= ev.handle - 1e-6
        and finished is not None
        and finished <= t + deadline + 1e-6
    )
    done_at, recovery = _recover(state, passes, t)
    recovered_at = done_at + recovery + cyc.max_move
    state.windows.append((t, recovered_at + cyc.length, ev.at))
    report = EventReport(
        ev,
        kind,
        k,
        d_min,
        dn_min,
        handled,
        on_time,
        None if finished is None else finished - state.patrol_start,
        recovery,
        h.bound,
        0.0,
        tuple(passes),
        h.rounds,
        h.seed_rounds,
        h.helpers,
        h.leaver,
        deferred,
        h.note,
    )
    return report, recovered_at


def handle_loss(
    state: TrackState, loss: RobotLoss, t: float, deferred: float
) -> tuple[LossReport, float]:
    if not 0 <= loss.robot < len(state.tracks) or state.tracks[loss.robot].end is not None:
        raise InfeasibleError(f"robot loss: no working robot {loss.robot}")
    k = len(state.active())
    state.tracks[loss.robot].remove(t)
    survivors = state.active()
    for tr in survivors:
        tr.extend(t)
    rs = respace({tr.robot: tr.phase() for tr in survivors}, state.cycle.length)
    _apply_waits(state, rs.waits, t)
    bound = state.cycle.length / 6 if k >= 3 else 0.0
    report = LossReport(
        loss.robot, loss.time, len(survivors), rs.time, bound, rs.time <= bound + 1e-6, deferred
    )
    return report, t + rs.time + state.cycle.max_move
