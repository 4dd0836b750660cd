"""The area patrol's result under ``netguide run`` from the robots' own telemetry
(docs/area-patrol.md, "In the runtime"): the measured visits, their figures and event reports,
and how far they are from the orchestrator's replica of the schedule."""

from __future__ import annotations

from collections.abc import Mapping, Sequence

from netguide.nodes.area_shell import AreaWorld
from netguide.patrol.area.grid import Cell
from netguide.patrol.area.metrics import Visit, cell_intervals, frequency_figures
from netguide.patrol.area.simulate import Schedule, SimulationResult, event_impacts


def measured_result(
    area: AreaWorld,
    replica: Schedule,
    *,
    ready: Sequence[float],
    measured: Mapping[int, Sequence[tuple[float, int]]],
    killed: Mapping[int, float],
    robots: int,
) -> tuple[SimulationResult, int]:
    """The result of the measured arrivals (``measured[r]``: robot ``r``'s ``(time, vertex)``
    after reaching its start point at ``ready[r]``), and the plan deviations: measured visits
    the replica does not have, or the reverse."""
    cycle, t0 = area.cycle, replica.t0
    model = replica.finish(area.laps)
    end = model.end
    paths: list[tuple[tuple[float, Cell], ...]] = []
    ends: list[float] = []
    visits: list[Visit] = []
    for r in range(robots):
        arr = [(ready[r], area.init.start_of(r).cell)]
        arr += [(t, area.cells[v]) for t, v in measured.get(r, []) if t > ready[r]]
        paths.append(tuple(arr))
        ends.append(killed[r] if r in killed else model.ends[r])
        visits.extend(Visit(t, r, c) for t, c in arr)
    visits.sort(key=lambda v: (v.time, v.robot))
    covered = list(cycle.cells)
    first = min(replica.first_disturbance, end)
    settled = min(replica.busy_until + cycle.length, end)
    figures = {
        "overall": frequency_figures(visits, covered, t0, end),
        "before": frequency_figures(visits, covered, t0, first),
        "during": frequency_figures(visits, covered, first, settled),
        "after": frequency_figures(visits, covered, settled, end),
    }
    events = event_impacts(
        model.events,
        windows=replica.state.windows,
        settles=replica.state.settles,
        visits=visits,
        cycle=cycle,
        t0=t0,
    )
    planned = {(round(v.time, 6), v.robot, v.cell) for v in model.visits}
    seen = {(round(v.time, 6), v.robot, v.cell) for v in visits}
    result = SimulationResult(
        cycle,
        area.init,
        t0,
        end,
        tuple(paths),
        tuple(ends),
        tuple(visits),
        tuple(events),
        model.losses,
        figures,
        cell_intervals(visits, t0, end),
    )
    return result, len(planned ^ seen)
