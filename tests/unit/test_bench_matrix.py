"""The fault matrix and the schedule generator of ``netguide bench faults`` as data: every
cell's faults are valid config items, a schedule
replays from its seed (bench.md "netguide bench faults")."""

from __future__ import annotations

import json
from pathlib import Path

import pytest

from netguide.launch.bench.faults import _visits, adoption, plan
from netguide.launch.bench.matrix import CELLS, DEPLOYMENTS, LOSS, PHASES
from netguide.launch.bench.schedules import RandomChooser, schedule
from netguide.runtime.faults import parse_faults

KNOWN = {
    "drop",
    "delay",
    "duplicate",
    "reorder",
    "garbage",
    "partition",
    "kill",
    "pause",
    "restart",
    "actuation",
    "flap",
}


@pytest.mark.parametrize("dep", list(DEPLOYMENTS))
def test_every_cell_is_a_fault_list(dep: str) -> None:
    d = DEPLOYMENTS[dep]
    for cell in CELLS:
        faults = cell.for_deployment(d)
        if faults is None:
            continue
        assert {f["kind"] for f in faults} <= KNOWN, cell.name
        assert len(parse_faults(faults)) == len(faults), cell.name


def test_the_matrix_rows() -> None:
    names = [c.name for c in CELLS]
    assert len(names) == len(set(names))
    assert [f"loss {p:.0%}" for p in LOSS] == names[1:6]
    assert {f"loss 10% {ph}" for ph in PHASES} <= set(names)
    grid = plan(["grid8-9-16"], ["simulate", "run"], [], [1, 2, 3])
    assert len(grid) == 2 * 3 * len(CELLS)
    # a patrol runs in run mode only, once a cell, on the cells that apply to it
    fence = plan(["fence-patrol"], ["simulate", "run"], ["loss 10%*"], [1, 2, 3])
    assert [(j.mode, j.cell, j.seed) for j in fence] == [("run", "none", 1), ("run", "loss 10%", 1)]
    # the area patrol's seed places its robots: three runs a cell
    area = plan(["area-patrol"], ["run"], ["duplicate*"], [1, 2, 3])
    assert [(j.cell, j.seed) for j in area] == [("none", s) for s in (1, 2, 3)] + [
        ("duplicate 10%", s) for s in (1, 2, 3)
    ]


def test_area_visits_are_compared_after_the_transit(tmp_path: Path) -> None:
    """Two runs whose transits took 7 and 9 time units and whose patrols are the same."""

    def write(name: str, t0: float, rows: list[tuple[float, str]]) -> None:
        out = tmp_path / name
        out.mkdir(exist_ok=True)
        (out / "summary.json").write_text(json.dumps({"transit_time": t0}))
        lines = ["time,robot,cell_or_point"] + [f'{t},0,"{c}"' for t, c in rows]
        (out / "visits.csv").write_text("\n".join(lines) + "\n")

    write("a", 7.0, [(5.0, "1,1"), (7.0, "2,2"), (8.0, "3,2")])
    write("b", 9.0, [(2.0, "0,1"), (9.0, "2,2"), (10.0, "3,2")])
    assert (
        _visits(tmp_path, "a") == _visits(tmp_path, "b") == [(0.0, "0", "2,2"), (1.0, "0", "3,2")]
    )
    write("b", 9.0, [(9.0, "2,2"), (10.0, "3,3")])
    assert _visits(tmp_path, "a") != _visits(tmp_path, "b")


def test_schedules_replay_from_their_seed() -> None:
    a, b = schedule(RandomChooser(7)), schedule(RandomChooser(7))
    assert a == b and a != schedule(RandomChooser(8))
    assert 1 <= len(a["faults"]) <= 3 and 4 <= a["sensors"]["count"] <= 9


def test_adoption_is_read_when_present() -> None:
    assert adoption({}) is None
    assert adoption({"failures": []}) is None
    failures = [{"node": 4, "cycles_to_adopt": 1}, {"node": 0, "cycles_to_adopt": None}]
    assert adoption({"failures": failures}) == "1 -"
