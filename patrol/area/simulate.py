"""Single-process patrol simulation: transit, uniform patrol (Theorem 5), events, robot loss.

The imperative shell around the pure STP algorithms (STP §3.3-§4): robots travel to the start
points found by Initialization (collision-free, by an injected :class:`TransitPlanner`), wait
there until the last one is ready and then all move along the cycle at the cost of each move.
Events (PatrolEvent, Algorithm 8) and robot losses are applied in time order, one at a time: a
disturbance that arrives while another is being handled or recovered from is deferred until
the system is uniform again (``deferred`` in its report; its deadline still counts from its
own time). Times in the inputs are on the *patrol clock*, 0 when patrol starts; results carry
both clocks (``patrol_start`` is the transit time).
"""

from __future__ import annotations

import math
from collections.abc import Sequence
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
from netguide.patrol.area.grid import Cell, CostLayers, Grid
from netguide.patrol.area.initialization import Initialization, initialize
from netguide.patrol.area.metrics import FrequencyFigures, Visit, cell_intervals, frequency_figures
from netguide.patrol.area.respace import respace
from netguide.patrol.area.timeline import EPS, Arrival, Track
from netguide.patrol.area.transit import INF, PrioritizedSIPP, Reservations, TransitPlanner, sipp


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


@dataclass(frozen=True)
class SimulationResult:
    cycle: Cycle
    init: Initialization
    patrol_start: float
    end: float
    #: ``paths[r]``: robot ``r``'s arrivals ``(time, cell)`` on the absolute clock
    paths: tuple[tuple[tuple[float, Cell], ...], ...]
    ends: tuple[float, ...]
    visits: tuple[Visit, ...]
    events: tuple[EventReport, ...]
    losses: tuple[LossReport, ...]
    figures: dict[str, FrequencyFigures]
    cell_intervals: dict[Cell, list[float]] = field(repr=False)


@dataclass
class _State:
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


def _apply_waits(state: _State, waits: dict[int, float], t: float) -> None:
    for tr in state.active():
        w = waits.get(tr.robot, 0.0)
        if w <= EPS:
            continue
        idx = tr.first_after(t)
        tr.truncate(idx, _existing_hold(tr, idx) + w)


def _next_at(
    state: _State, li: int, after: tuple[float, int], exclude: int | None = None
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


def _prev_at(state: _State, li: int, before: float, exclude: int) -> float | None:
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
    state: _State, li: int, start: float, total: float, per_pass: float, max_passes: int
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
    state: _State, t: float, li: int, dist_to_l: np.ndarray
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


def _handle_event(state: _State, ev: Event, t: float, deferred: float) -> tuple[EventReport, float]:
    cyc = state.cycle
    active = state.active()
    k = len(active)
    length = cyc.length
    l_cell = ev.at
    if l_cell not in cyc.index or k == 0:
        why = "not a patrolled cell" if l_cell not in cyc.index else "no robot left"
        return (
            EventReport(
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
            ),
            t,
        )
    li = cyc.index[l_cell]
    dist_to_l = state.graph.distances_to(l_cell)
    dns = []
    for tr in active:
        idx = tr.cycle_arrival(li, t)
        dns.append(tr.arrivals[idx].time - t if idx >= 0 else INF)
    dn_min = min(dns)
    lv = _leaver(state, t, li, dist_to_l)
    d_min = min(dn_min, lv[2] if lv is not None else INF)
    deadline = ev.deadline - deferred
    kind = patrol_event(d_min, dn_min, length, k, ev.handle, deadline)
    g = length / k
    note = ""
    rounds = seed_rounds = helpers = leaver = None
    bound: float | None = None
    passes: list[Pass] = []
    if kind is EventKind.REFUSED:
        note = "cannot handle event"
    elif kind is EventKind.COOPERATE:
        plan = cooperate_plan(length, k, dn_min, ev.handle, deadline)
        rounds, seed_rounds = plan.rounds, plan.seed_rounds
        if plan.r_reduced:
            note = f"seed's r={plan.seed_rounds} would overrun T; using r={plan.rounds}"
        passes = _passes(state, li, t, ev.handle, plan.per_pass, 10_000)
        bound = 0.0
    elif kind is EventKind.SINGLE_ROUND:
        helpers = single_round_helpers(length, k, dn_min, ev.handle, deadline)
        passes = _passes(state, li, t, ev.handle, ev.handle / (helpers + 1), 10_000)
        bound = g
    elif lv is None:
        note = "no robot can leave the cycle"
    else:
        bound = g
        tr, idx, _ = lv
        a = tr.arrivals[idx]
        res = Reservations()
        horizon = a.time + 2 * (d_min + length) + ev.handle
        for other in active:
            if other is tr:
                continue
            for cell, s, e, nxt in other.occupancy(horizon + length):
                res.add(cell, s, e if e < horizon + length else INF, nxt)
        clearance = cyc.max_move
        path = sipp(
            state.graph,
            res,
            a.cell,
            a.time,
            l_cell,
            goal_ok=lambda arr, end: arr <= end - clearance + EPS,
            horizon=horizon,
        )
        if path is None:
            note = "no collision-free off-cycle path; handled on the cycle"
            passes = _passes(state, li, t, ev.handle, INF, 10_000)
        else:
            leaver = tr.robot
            tr.truncate(idx, 0.0)
            if len(path) > 1:
                for when, cell in path[1:-1]:
                    tr.arrivals.append(Arrival(when, cell, -1))
                tr.arrivals.append(Arrival(path[-1][0], l_cell, li))
            passes = _passes(state, li, t, ev.handle, INF, 10_000)
    handled = sum(p.handled for p in passes)
    finished = max((p.arrival + p.handled for p in passes if p.handled > EPS), default=None)
    on_time = (
        kind is not EventKind.REFUSED
        and handled >= ev.handle - 1e-6
        and finished is not None
        and finished <= t + deadline + 1e-6
    )
    recovery = 0.0
    done_at = t
    if passes:
        done_at = max(p.arrival + p.waited for p in passes)
        rs = respace({tr.robot: tr.phase() for tr in state.active()}, length)
        _apply_waits(state, rs.waits, done_at)
        recovery = rs.time
    recovered_at = done_at + recovery + cyc.max_move
    state.windows.append((t, recovered_at + length, l_cell))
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
        bound,
        0.0,
        tuple(passes),
        rounds,
        seed_rounds,
        helpers,
        leaver,
        deferred,
        note,
    )
    return report, recovered_at


def _handle_loss(
    state: _State, loss: RobotLoss, t: float, deferred: float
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


Disturbance = Event | RobotLoss


class Schedule:
    """The patrol's state as a deterministic state machine (what :func:`simulate_patrol` runs,
    and what every process of a multi-process deployment replicates).

    Built from the robots' transit paths; disturbances are *offered* with their patrol time
    and an order key, and *applied* in ``(time, order)`` order, each at
    ``max(patrol_start + time, busy_until)`` (a disturbance that comes while another is being
    handled waits until the robots are evenly spaced again). :meth:`advance` applies every
    offered disturbance due by ``now``; offering everything first and advancing to infinity is
    :func:`simulate_patrol`. Replicas fed the same offers by the same times stay identical.
    """

    def __init__(
        self,
        grid: Grid,
        costs: CostLayers,
        cycle: Cycle,
        init: Initialization,
        transit: Sequence[Sequence[tuple[float, Cell]]],
    ) -> None:
        self.graph = FineGraph(grid, costs)
        self.cycle = cycle
        self.init = init
        k = len(transit)
        ready = max(p[-1][0] for p in transit)
        t0 = ready + max(init.start_of(r).offset for r in range(k))
        tracks = []
        for r, path in enumerate(transit):
            pt = init.start_of(r)
            if path[-1][1] != pt.cell:
                raise ValueError(f"robot {r}'s transit ends at {path[-1][1]}, not its start point")
            arrivals = [Arrival(when, cell, -1) for when, cell in path[:-1]]
            arrivals.append(Arrival(path[-1][0], path[-1][1], pt.index))
            tracks.append(Track(r, cycle, arrivals, free=True, hold=t0 - pt.offset - path[-1][0]))
        self.state = _State(self.graph, cycle, tracks, t0)
        self.t0 = t0
        self.busy_until = t0
        self.first_disturbance = INF
        self.pending: list[tuple[float, int, Disturbance]] = []
        self.applied: list[tuple[float, int, Disturbance]] = []
        self.event_reports: list[EventReport] = []
        self.loss_reports: list[LossReport] = []

    def offer(self, what: Disturbance, order: int) -> None:
        """Queue a disturbance (its ``time`` on the patrol clock); ``order`` breaks ties."""
        self.pending.append((what.time, order, what))
        self.pending.sort(key=lambda d: (d[0], d[1]))

    def due(self) -> float | None:
        """When the next queued disturbance will be applied (absolute clock), or None."""
        if not self.pending:
            return None
        return max(self.t0 + self.pending[0][0], self.busy_until)

    def advance(self, now: float) -> int:
        """Apply every queued disturbance due at or before ``now``; returns how many."""
        done = 0
        while self.pending:
            t = max(self.t0 + self.pending[0][0], self.busy_until)
            if t > now + EPS:
                break
            when, order, what = self.pending.pop(0)
            self._apply(what, t, t - (self.t0 + when))
            self.applied.append((t, order, what))
            done += 1
        return done

    def _apply(self, what: Disturbance, t: float, deferred: float) -> None:
        state = self.state
        self.first_disturbance = min(self.first_disturbance, t)
        for tr in state.active():
            tr.extend(t)
        if isinstance(what, Event):
            report, self.busy_until = _handle_event(state, what, t, deferred)
            self.event_reports.append(report)
        else:
            loss_report, self.busy_until = _handle_loss(state, what, t, deferred)
            self.loss_reports.append(loss_report)
        state.settles.append((t, self.busy_until))

    def working(self, robot: int) -> bool:
        return self.state.tracks[robot].end is None

    def arrivals(self, robot: int, after: float, until: float) -> list[tuple[float, Cell]]:
        """Robot ``robot``'s arrivals in ``(after, until]`` (absolute clock)."""
        tr = self.state.tracks[robot]
        tr.extend(until)
        stop = until if tr.end is None else min(until, tr.end)
        return [(a.time, a.cell) for a in tr.arrivals if after + EPS < a.time <= stop + EPS]

    def cell_at(self, robot: int, t: float) -> Cell | None:
        """Where ``robot`` is at ``t`` (None once it has left the area)."""
        tr = self.state.tracks[robot]
        if tr.end is not None and t >= tr.end - EPS:
            return None
        return tr.arrivals[tr.current(t)].cell

    def end_time(self, laps: float) -> float:
        """When the run ends: ``laps`` cycle lengths after the last disturbance settled."""
        return max(self.busy_until, self.t0) + laps * self.cycle.length

    def finish(self, laps: float) -> SimulationResult:
        """The result of the run up to :meth:`end_time` (the schedule is not changed after)."""
        state, cycle, t0 = self.state, self.cycle, self.t0
        tracks = state.tracks
        busy_until = self.busy_until
        end = self.end_time(laps)
        first_disturbance = self.first_disturbance
        event_reports = self.event_reports
        paths: list[tuple[tuple[float, Cell], ...]] = []
        ends: list[float] = []
        visits: list[Visit] = []
        for tr in tracks:
            tr.extend(end)
            stop = end if tr.end is None else tr.end
            arr = [(a.time, a.cell) for a in tr.arrivals if a.time <= stop + EPS]
            paths.append(tuple(arr))
            ends.append(stop)
            visits.extend(Visit(when, tr.robot, cell) for when, cell in arr)
        visits.sort(key=lambda v: (v.time, v.robot))
        covered = list(cycle.cells)
        figures = {
            "overall": frequency_figures(visits, covered, t0, end),
            "before": frequency_figures(visits, covered, t0, min(first_disturbance, end)),
            "during": frequency_figures(
                visits,
                covered,
                min(first_disturbance, end),
                min(busy_until + cycle.length, end),
            ),
            "after": frequency_figures(visits, covered, min(busy_until + cycle.length, end), end),
        }
        intervals = cell_intervals(visits, t0, end)
        final_events = event_impacts(event_reports, state.windows, state.settles, visits, cycle, t0)
        return SimulationResult(
            cycle,
            self.init,
            t0,
            end,
            tuple(paths),
            tuple(ends),
            tuple(visits),
            tuple(final_events),
            tuple(self.loss_reports),
            figures,
            intervals,
        )


def event_impacts(
    event_reports: Sequence[EventReport],
    windows: Sequence[tuple[float, float, Cell]],
    settles: Sequence[tuple[float, float]],
    visits: Sequence[Visit],
    cycle: Cycle,
    t0: float,
) -> list[EventReport]:
    """Each event's report with ``worst_interval_increase`` measured on ``visits``: the worst
    excess over ``L/k`` of an interval of another cell that ends during the event's window,
    begins after the previous disturbance was recovered from and ends before the next one."""
    covered = list(cycle.cells)
    by_cell_visits: dict[Cell, list[float]] = {}
    for v in visits:
        by_cell_visits.setdefault(v.cell, []).append(v.time)
    final_events = []
    for rep, (w0, w1, l_cell) in zip(event_reports, windows, strict=True):
        w1 = min([w1] + [s for s, _ in settles if s > w0 + EPS])
        floor = max([t0] + [z for s, z in settles if s < w0 - EPS])
        nominal = cycle.length / rep.robots if rep.robots else INF
        worst = 0.0
        for c in covered:
            if c == l_cell:
                continue
            ts = by_cell_visits.get(c, [])
            for a, b in zip(ts, ts[1:], strict=False):
                if w0 <= b <= w1 and a >= floor - EPS:
                    worst = max(worst, b - a - nominal)
        final_events.append(
            EventReport(**{**rep.__dict__, "worst_interval_increase": max(0.0, worst)})
        )
    return final_events


def simulate_patrol(
    grid: Grid,
    costs: CostLayers,
    cycle: Cycle,
    robots: Sequence[Cell],
    events: Sequence[Event] = (),
    losses: Sequence[RobotLoss] = (),
    *,
    bw: float = 1.0,
    laps: float = 3.0,
    planner: TransitPlanner | None = None,
) -> SimulationResult:
    """Run the patrol until ``laps`` cycle lengths after the last disturbance has settled."""
    graph = FineGraph(grid, costs)
    init = initialize(graph, cycle, list(robots), bw)
    goals = [init.start_of(r).cell for r in range(len(robots))]
    transit = (planner or PrioritizedSIPP()).plan(graph, list(robots), goals)
    schedule = Schedule(grid, costs, cycle, init, transit)
    disturbances: list[Disturbance] = [*events, *losses]
    for i, what in enumerate(disturbances):
        schedule.offer(what, i)
    schedule.advance(INF)
    return schedule.finish(laps)


def theorem5_interval(cycle: Cycle, k: int) -> float:
    """Theorem 5: every cell is visited every ``L / k``."""
    return cycle.length / k if k else math.inf
