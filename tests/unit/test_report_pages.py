"""The mission parts of ``report.html`` (docs/interfaces.md "Report pages"): the navigate
page's legend, start frame, speed and path-ratio histogram; the area patrol's cycle, events,
losses and interval tables; the fence patrol's replay positions, diagram and tables."""

from __future__ import annotations

import json
import re
from pathlib import Path
from typing import Any

import pytest

from netguide.launch.output.page_area import idleness
from netguide.launch.output.page_fence import position
from netguide.launch.output.report import REPLAY_S, SPEEDS, default_speed, write_report

DATA_RE = re.compile(r"<script type='application/json' id='run-data'>(.*?)</script>", re.S)


def embedded(page: str) -> dict[str, Any]:
    m = DATA_RE.search(page)
    assert m is not None
    data: dict[str, Any] = json.loads(m.group(1))
    return data


def grid(d: Path, side: int = 3) -> None:
    nodes = [
        {"id": y * side + x, "x": float(x), "y": float(side - 1 - y), "cell": [x, y]}
        for y in range(side)
        for x in range(side)
    ]
    edges = [{"source": v, "target": v + 1} for v in range(side * side) if v % side < side - 1]
    edges += [{"source": v, "target": v + side} for v in range(side * (side - 1))]
    (d / "roadmap.json").write_text(json.dumps({"directed": False, "nodes": nodes, "edges": edges}))


def trace(d: Path, robots: dict[str, dict[str, int]], frames: list[dict[str, int | None]]) -> None:
    lines = [json.dumps({"type": "header", "robots": robots, "sensors": {}})]
    lines += [json.dumps({"cycle": t, "pos": p}) for t, p in enumerate(frames)]
    (d / "trace.jsonl").write_text("\n".join(lines) + "\n")


@pytest.mark.parametrize("n", [1, 30, 300, 2384, 20000])
def test_default_speed_plays_the_run_in_about_forty_seconds(n: int) -> None:
    v = default_speed(n)
    assert v in SPEEDS
    if SPEEDS[0] * REPLAY_S <= n <= SPEEDS[-1] * REPLAY_S:
        assert REPLAY_S / 2.5 <= n / v <= REPLAY_S * 2.5


def test_navigate_page_legend_start_and_histogram(tmp_path: Path) -> None:
    grid(tmp_path)
    robots = {"0": {"start": 0, "goal": 2}, "1": {"start": 0, "goal": 8}}
    frames: list[dict[str, int | None]] = [
        {"0": None, "1": None},
        {"0": 0, "1": None},
        {"0": 1, "1": 0},
        {"0": 2, "1": 0},
    ]
    trace(tmp_path, robots, frames)
    (tmp_path / "summary.json").write_text(json.dumps({"mission": "navigate"}))
    (tmp_path / "robots.csv").write_text(
        "robot,start,goal,entered,arrived,steps,lb,moves,stops,backtracks\n"
        "0,0,2,1,3,2,2,2,0,0\n1,0,8,2,,,4,0,1,0\n"
    )
    (tmp_path / "metrics.csv").write_text("cycle,enforcements\n0,0\n1,2\n2,1\n")
    page = write_report(tmp_path).read_text()
    data = embedded(page)
    assert data["first"] == 1  # the replay opens on the first frame with a robot
    assert data["enf"] == [None, 0, 2, 1]  # metrics row c produced frame c + 1
    assert "id='legend'" in page and "robots queued to enter" in page
    # one arrived robot, ratio 2 / 2: one bar of one
    assert "path ratio (steps / shortest path)" in page and "1 values, mean 1" in page
    assert page.count("</script>") == 2
    assert "http" not in page


def test_area_page_cycle_events_losses(tmp_path: Path) -> None:
    grid(tmp_path)
    robots = {"0": {"start": 0, "goal": 0}, "1": {"start": 4, "goal": 4}}
    frames: list[dict[str, int | None]] = [{"0": 0, "1": 4}, {"0": 1, "1": 5}, {"0": 2, "1": None}]
    trace(tmp_path, robots, frames)
    (tmp_path / "patrol_cycle.json").write_text(json.dumps({"vertices": [0, 1, 2, 5, 4, 3]}))
    summary = {
        "mission": "area-patrol",
        "trace_step": 1.0,
        "events": [{"at": [2, 0], "time": 1.0, "finished_at": 2.0, "kind": "single_round"}],
        "losses": [{"robot": 1, "time": 2.0}],
        "phases": {"overall": {"cells": 6, "intervals_mean": 3.0}},
        "intervals": {"0,0": {"mean": 3.0}},
    }
    (tmp_path / "summary.json").write_text(json.dumps(summary))
    (tmp_path / "metrics.csv").write_text(
        "cycle,time,average_idleness,worst_idleness\n0,0,0,0\n1,1,1,1\n2,2,1,2\n"
    )
    (tmp_path / "visits.csv").write_text(
        'time,robot,cell_or_point\n0,0,"0,0"\n1,0,"1,0"\n2,0,"0,0"\n6,0,"0,0"\n'
    )
    page = write_report(tmp_path).read_text()
    data = embedded(page)
    assert data["cycle"] == [0, 1, 2, 5, 4, 3]
    assert data["events"] == [{"v": 2, "f0": 1, "f1": 2, "kind": "single_round"}]
    assert data["losses"] == [{"i": 1, "f": 2}]
    assert "timeline: events and robot losses" in page and "id='heat'" in page
    assert "Intervals and idleness" in page
    assert ">intervals<" not in page  # the per-cell raw figures are not dumped
    # cell 0,0: intervals 2 and 4 -> idleness (4 + 16) / (2 * 6)
    assert idleness([(2.0, 2.0), (6.0, 4.0)]) == pytest.approx(20 / 12)


LEGS = [
    {"robot": 1, "start": 0.0, "end": 1.0, "depart": 0.0, "arrive": 10.0},
    {"robot": 1, "start": 1.0, "end": 0.0, "depart": 16.0, "arrive": 26.0},
]


def test_fence_positions_along_legs_and_between_them() -> None:
    assert position(LEGS, None, 5.0) == pytest.approx(0.5)
    assert position(LEGS, None, 12.0) == pytest.approx(1.0)  # turning at the end
    assert position(LEGS, None, 21.0) == pytest.approx(0.5)
    assert position(LEGS, None, 40.0) == pytest.approx(0.0)
    assert position([], 2.5, 3.0) == 2.5


def test_fence_page_replay_diagram_and_tables(tmp_path: Path) -> None:
    legs = LEGS + [{"robot": 2, "start": 1.0, "end": 2.0, "depart": 0.0, "arrive": 10.0}]
    traj = {
        "robots": 3,
        "releases": [0.0, 26.0],
        "legs": legs,
        "stays": [{"robot": 3, "position": 2.0, "since": None, "until": 0.0}],
        "leave": {"2": 20.0},
        "decisions": [{"members": [1, 2, 3], "release": 0.0}, {"members": [1, 3], "release": 20.0}],
    }
    (tmp_path / "trajectory.json").write_text(json.dumps(traj))
    summary = {
        "mission": "fence-patrol",
        "robots": 3,
        "length": 2.0,
        "points": [
            {"at": 0.5, "observed_mean": 10.0, "predicted_mean": 9.0, "error": {"new": 1.0}}
        ],
        "epochs": [{"members": [1, 2, 3], "points": [{"at": 0.5, "observed_mean": 10.0}]}],
    }
    (tmp_path / "summary.json").write_text(json.dumps(summary))
    (tmp_path / "visits.csv").write_text("time,robot,cell_or_point\n5,1,0.5\n21,1,0.5\n")
    page = write_report(tmp_path).read_text()
    data = embedded(page)
    assert data["ids"] == ["1", "2", "3"]
    assert data["frames"][0] == [0, 1000, 2000]
    f = data["times"].index(5.0)
    assert data["frames"][f][:2] == [500, 1500]
    assert data["frames"][-1][1] == -1  # robot 2 left the line at 20 s
    assert "id='spacetime'" in page and "robot 2 leaves" in page and "members [1, 3]" in page
    assert "mean interval per point" in page
    visits = page[page.index("id='robot-visits'") :]
    assert "<td>3</td><td>0</td>" in visits  # robot 3, no visits, still listed
    assert "<h2>Epochs</h2>" in page and "epoch 0: members" in page
    assert "{&quot;" not in page  # no raw JSON in the tables
