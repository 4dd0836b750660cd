"""``summary.json`` of an area patrol (interfaces.md "Run directory"; docs/area-patrol.md): the
cycle, Theorem 5's interval, the frequency and idleness figures, one report per event and loss,
and the independent check of the trajectories.
"""

from __future__ import annotations

import math
from typing import Any

from netguide.launch.missions.area.plan import Plan, cell_json
from netguide.patrol.area.simulate import EventReport, LossReport, SimulationResult
from netguide.patrol.area.validate import validate_trajectories

IDLENESS_NOTE = (
    "time-averaged idleness of a cell = sum(I^2) / (2 sum(I)) over its "
    "intervals I, i.e. half the interval when intervals are constant; worst idleness = "
    "largest interval"
)


def _num(x: float | None) -> float | None:
    if x is None or (isinstance(x, float) and not math.isfinite(x)):
        return None
    return x


def event_row(e: EventReport) -> dict[str, Any]:
    return {
        "at": cell_json(e.event.at),
        "time": e.event.time,
        "handle": e.event.handle,
        "deadline": e.event.deadline,
        "kind": e.kind.value,
        "robots": e.robots,
        "d_min": _num(e.d_min),
        "dn_min": _num(e.dn_min),
        "handled": e.handled,
        "handled_on_time": e.handled_on_time,
        "finished_at": _num(e.finished_at),
        "recovery_time": e.recovery_time,
        "recovery_bound": e.recovery_bound,
        "worst_interval_increase": e.worst_interval_increase,
        "rounds": e.rounds,
        "seed_rounds": e.seed_rounds,
        "helpers": e.helpers,
        "leaver": e.leaver,
        "passes": len(e.passes),
        "deferred": e.deferred,
        "note": e.note,
    }


def loss_row(x: LossReport) -> dict[str, Any]:
    return {
        "robot": x.robot,
        "time": x.time,
        "survivors": x.survivors,
        "reorganisation_time": x.reorganisation_time,
        "bound": x.bound,
        "within_bound": x.within_bound,
        "deferred": x.deferred,
    }


def summary_of(result: SimulationResult, plan: Plan, wall: float) -> dict[str, Any]:
    cyc = result.cycle
    k = len(result.paths)
    conflicts = validate_trajectories(plan.grid, plan.costs, result.paths, result.ends)
    overall = result.figures["overall"]
    per_cell = {
        f"{c[0]},{c[1]}": {"mean": sum(iv) / len(iv), "min": min(iv), "max": max(iv), "n": len(iv)}
        for c, iv in sorted(result.cell_intervals.items())
        if iv and c in cyc.index
    }
    return {
        "mission": "area-patrol",
        "robots": k,
        "method": plan.cycle.method,
        "world": plan.cycle.world.value,
        "cycle_length": cyc.length,
        "stc_length": plan.stc_length,
        "lower_bound": plan.exact.lower_bound if plan.exact is not None else None,
        "covered_cells": plan.blocks.covered_cells,
        "free_cells": plan.blocks.free_cells,
        "left_out_cells": plan.blocks.left_out,
        "theorem5_interval": cyc.length / k,
        "bottleneck": result.init.bottleneck,
        "transit_time": result.patrol_start,
        "end_time": result.end,
        "uniformity": overall.uniformity,
        "average_frequency": overall.average_frequency,
        "minimum_frequency": overall.minimum_frequency,
        "average_idleness": _num(overall.average_idleness),
        "worst_idleness": _num(overall.worst_idleness),
        "exploration_time": _num(overall.exploration_time),
        "idleness_note": IDLENESS_NOTE,
        "phases": {
            name: {k2: _num(v) for k2, v in f.as_dict().items()}
            for name, f in result.figures.items()
        },
        "intervals": per_cell,
        "events": [event_row(e) for e in result.events],
        "losses": [loss_row(x) for x in result.losses],
        "collisions": len(conflicts),
        "conflicts": [str(c) for c in conflicts[:20]],
        "stuck": False,
        "wall_s": wall,
        "processes": 1,
    }
