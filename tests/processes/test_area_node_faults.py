"""``mission: area-patrol`` under ``netguide run`` with a node killed and restarted and another
paused (docs/area-patrol.md, "Node faults"): their cells are adopted, the restarted node takes
its region back, every event is detected and handled, its lateness reported, the patrol is the
one without faults, nothing is left behind."""

from __future__ import annotations

import csv
import os
from pathlib import Path
from typing import Any

import pytest
from conftest import children_of

from netguide.launch.cli.run import simulate_to
from netguide.launch.config.model import load_config
from netguide.launch.missions import run_deployment

#: an event at each corner of the 8x8 grid: whatever the lattice, each node owns one
CORNERS = [(0, 0), (7, 0), (0, 7), (7, 7)]
BASE: dict[str, Any] = {
    "mission": "area-patrol",
    "seed": 1,
    "sensors": {"count": 4},
    "area_patrol": {
        "grid": {"width": 8, "height": 8},
        "robots": {"count": 3},
        "events": [
            {"at": list(c), "time": 30 + 40 * i, "handle": 2, "deadline": 200}
            for i, c in enumerate(CORNERS)
        ],
        "laps": 1,
    },
    "planner": {"budget_ms": 600000},
    "runtime": {"phase_timeout_ms": 120000},
}
FAULTS = [
    {"kind": "kill", "target": "node/0", "cycle": 5},
    {"kind": "restart", "target": "node/0", "cycle": 45},
    {"kind": "pause", "target": "node/3", "cycles": [50, 60]},
]


def _visits(out: Path, t0: float) -> list[tuple[float, int, str]]:
    with (out / "visits.csv").open() as fh:
        rows = list(csv.DictReader(fh))
    return sorted(
        (round(float(r["time"]) - t0, 4), int(r["robot"]), r["cell_or_point"])
        for r in rows
        if float(r["time"]) >= t0 - 1e-9
    )


@pytest.mark.timeout(300)
def test_killed_restarted_and_paused_nodes_cost_no_event_and_no_visit(tmp_path: Path) -> None:
    faulty = load_config(None, [], None, defaults={**BASE, "faults": FAULTS})
    run = run_deployment(faulty, None, tmp_path / "run")
    sim = simulate_to(load_config(None, [], None, defaults=BASE), None, tmp_path / "sim")
    rt = run["runtime"]
    # both nodes went out: the killed one before the tick of its cycle, the paused one in the
    # first cycle of its pause, found silent
    outs = {o["node"]: o for o in run["failures"]}
    assert outs.keys() == {"node/0", "node/3"}
    assert outs["node/0"]["how"] == "kill" and outs["node/0"]["cycles_to_adopt"] == 0
    assert outs["node/0"]["back_cycle"] == 45
    assert outs["node/3"]["how"] == "pause" and outs["node/3"]["down_cycle"] == 50
    assert "back_cycle" not in outs["node/3"]  # a node out stays out until restarted
    assert run["faults"]["kill"] == 1 and run["faults"]["pause"] == 1
    assert run["faults"]["restart"] == 1
    # every event was detected by a live node, on time, and its lateness reported
    assert len(rt["detections"]) == 4
    late = rt["event_lateness"]
    assert sorted(e["order"] for e in late) == [0, 1, 2, 3]
    for e in late:
        assert e["lateness_cycles"] == 0 and e["lateness"] == pytest.approx(0.0)
    by = {d["order"]: d["node"] for d in rt["detections"]}
    assert by[0] != "node/0"  # node/0 was out when the first event fell due
    assert "node/3" not in {by[1], by[2], by[3]}  # nor node/3 when the others did
    assert all(e["handled_on_time"] for e in run["events"])
    # the patrol is the one without faults
    assert run["collisions"] == 0 and rt["refused_moves"] == 0 and rt["plan_deviations"] == 0
    assert _visits(tmp_path / "run", run["transit_time"]) == _visits(
        tmp_path / "sim", sim["transit_time"]
    )
    assert not children_of(os.getpid())
