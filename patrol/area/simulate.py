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

from netguide.patrol.area.cycle import Cycle
from netguide.patrol.area.events import Event
from netguide.patrol.area.finegraph import FineGraph
from netguide.patrol.area.grid import Cell, CostLayers, Grid
from netguide.patrol.area.handling import (
    EventReport,
    LossReport,
    Pass,
    RobotLoss,
    TrackState,
    handle_event,
    handle_loss,
)
from netguide.patrol.area.initialization import Initialization, initialize
from netguide.patrol.area.metrics import FrequencyFigures, Visit, cell_intervals, frequency_figures
from netguide.patrol.area.timeline import EPS, Arrival, Track
from netguide.patrol.area.transit import INF, PrioritizedSIPP, TransitPlanner

__all__ = [
    "Event",
    "EventReport",
    "LossReport",
    "Pass",
    "RobotLoss",
    "Schedule",
    "SimulationResult",
    "event_impacts",
    "simulate_patrol",
    "theorem5_interval",
]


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
        *,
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
        self.state = TrackState(self.graph, cycle, tracks, t0)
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
            report, self.busy_until = handle_event(state, what, t, deferred)
            self.event_reports.append(report)
        else:
            loss_report, self.busy_until = handle_loss(state, what, t, deferred)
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
        final_events = event_impacts(
            event_reports,
            windows=state.windows,
            settles=state.settles,
            visits=visits,
            cycle=cycle,
            t0=t0,
        )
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
    *,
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
    *,
    events: Sequence[Event] = (),
    losses: Sequence[RobotLoss] = (),
    bw: float = 1.0,
    laps: float = 3.0,
    planner: TransitPlanner | None = None,
) -> SimulationResult:
    """Run the patrol until ``laps`` cycle lengths after the last disturbance has settled."""
    graph = FineGraph(grid, costs)
    init = initialize(graph, cycle, list(robots), bw)
    goals = [init.start_of(r).cell for r in range(len(robots))]
    transit = (planner or PrioritizedSIPP()).plan(graph, list(robots), goals)
    schedule = Schedule(grid, costs, cycle, init, transit=transit)
    disturbances: list[Disturbance] = [*events, *losses]
    for i, what in enumerate(disturbances):
        schedule.offer(what, i)
    schedule.advance(INF)
    return schedule.finish(laps)


def theorem5_interval(cycle: Cycle, k: int) -> float:
    """Theorem 5: every cell is visited every ``L / k``."""
    return cycle.length / k if k else math.inf
