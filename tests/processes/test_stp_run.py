"""``mission: area-patrol`` under ``netguide run``: real node and robot processes over Zenoh.

The transit is planned by the nodes (network-guided, max-plus); the patrol is driven by the
nodes' replicated schedule; the figures come from the robots' own telemetry. Checked against
the one-process simulation of the same config, with a robot process killed, and for bad input.
"""

from __future__ import annotations

import csv
import json
import os
import subprocess
import sys
from pathlib import Path
from typing import Any

import pytest
import yaml
from conftest import children_of

from netguide.launch.cli.run import simulate_to
from netguide.launch.config.model import load_config
from netguide.launch.missions import run_deployment

#: budgets so large that no deadline cuts the transit's planning
NO_CUT = {"planner": {"budget_ms": 600000}, "runtime": {"phase_timeout_ms": 120000}}

EVENTS: dict[str, Any] = {
    "mission": "area-patrol",
    "seed": 1,
    "sensors": {"count": 4},
    "area_patrol": {
        "grid": {"width": 8, "height": 8},
        "robots": {"count": 3},
        "generate_events": {"count": 2, "seed": 1},
        "laps": 1.5,
    },
    **NO_CUT,
}
LOSS: dict[str, Any] = {
    **EVENTS,
    "area_patrol": {
        **EVENTS["area_patrol"],
        "generate_events": {"count": 0},
        "losses": [{"robot": 0, "time": 100}],
        "laps": 3,
    },
}


def _summary(out: Path) -> dict[str, Any]:
    result: dict[str, Any] = json.loads((out / "summary.json").read_text())
    return result


def _visits(out: Path, t0: float) -> set[tuple[float, int, str]]:
    """Visits on the patrol clock (0 when the patrol starts), from the patrol start on."""
    with (out / "visits.csv").open() as fh:
        rows = list(csv.DictReader(fh))
    return {
        (round(float(r["time"]) - t0, 4), int(r["robot"]), r["cell_or_point"])
        for r in rows
        if float(r["time"]) >= t0 - 1e-9
    }


@pytest.mark.timeout(300)
def test_the_patrol_as_processes_is_the_simulated_patrol(tmp_path: Path) -> None:
    cfg = load_config(None, [], None, defaults=EVENTS)
    run = run_deployment(cfg, None, tmp_path / "run")
    sim = simulate_to(cfg, None, tmp_path / "sim")
    rt = run["runtime"]
    assert rt["nodes"] == 4 and rt["robots"] == 3
    assert run["collisions"] == 0 and rt["transit_collisions"] == 0
    assert rt["plan_deviations"] == 0 and rt["refused_moves"] == 0
    # every event was detected by the node owning its cell and spread to every node
    assert len(rt["detections"]) == 2
    assert {d["what"] for d in rt["detections"]} == {"event"}
    assert rt["disturbances_known_by_nodes"] == 2 * 4
    # the patrol itself is the one-process patrol, shifted by the transit time
    assert _visits(tmp_path / "run", run["transit_time"]) == _visits(
        tmp_path / "sim", sim["transit_time"]
    )
    for a, b in zip(run["events"], sim["events"], strict=True):
        assert a["kind"] == b["kind"] and a["handled_on_time"] == b["handled_on_time"]
        assert a["recovery_time"] == pytest.approx(b["recovery_time"], abs=1e-6)
    assert run["end_time"] - run["transit_time"] == pytest.approx(
        sim["end_time"] - sim["transit_time"], abs=1e-6
    )
    assert (tmp_path / "run" / "transit" / "trace.jsonl").is_file()
    assert not children_of(os.getpid())


LINK_FAULTS = {
    # draws depend on the run id: at 10 % about 3 drops are expected in a run of this size,
    # so some runs drew none; at 30 % about 10 (docs/area-patrol.md, "Faults `run` takes")
    "drop": [{"kind": "drop", "links": "node/*->node/*", "probability": 0.3}],
    "delay-duplicate-reorder": [
        {"kind": "delay", "links": "*", "ms": 50},
        {"kind": "duplicate", "links": "*", "probability": 0.3},
        {"kind": "reorder", "links": "*", "probability": 0.3},
    ],
}


@pytest.mark.timeout(300)
@pytest.mark.parametrize("name", sorted(LINK_FAULTS))
def test_under_loss_on_node_links_the_patrol_visits_are_the_fault_free_ones(
    tmp_path: Path, name: str
) -> None:
    cfg = load_config(None, [], None, defaults=EVENTS)
    faulty = load_config(None, [], None, defaults={**EVENTS, "faults": LINK_FAULTS[name]})
    run = run_deployment(faulty, None, tmp_path / "run")
    sim = simulate_to(cfg, None, tmp_path / "sim")
    rt = run["runtime"]
    flood = rt["flood"]
    assert sum(flood["faults"].values()) > 0 and run["faults"] == flood["faults"]
    assert flood["echo_timeouts"] == 0 and flood["late"] == []
    if name == "drop":
        assert flood["retransmissions"] > 0
    assert rt["disturbances_known_by_nodes"] == 2 * 4 and flood["learned"] == 2 * 3
    assert run["collisions"] == 0 and rt["plan_deviations"] == 0
    assert _visits(tmp_path / "run", run["transit_time"]) == _visits(
        tmp_path / "sim", sim["transit_time"]
    )
    assert [e["handled_on_time"] for e in run["events"]] == [
        e["handled_on_time"] for e in sim["events"]
    ]
    assert not children_of(os.getpid())


KILL_FAULT: dict[str, Any] = {
    **LOSS,
    "area_patrol": {k: v for k, v in LOSS["area_patrol"].items() if k != "losses"},
    "faults": [{"kind": "kill", "target": "robot/1", "cycle": 60}],
}


@pytest.mark.timeout(300)
@pytest.mark.parametrize(
    ("data", "robot"), [(LOSS, 0), (KILL_FAULT, 1)], ids=["losses", "kill-fault"]
)
def test_a_killed_robot_is_detected_by_its_node_and_the_survivors_respace(
    tmp_path: Path, data: dict[str, Any], robot: int
) -> None:
    cfg = load_config(None, [], None, defaults=data)
    run = run_deployment(cfg, None, tmp_path / "run")
    rt = run["runtime"]
    assert list(rt["killed"]) == [str(robot)]
    losses = [d for d in rt["detections"] if d["what"] == "loss"]
    assert len(losses) == 1 and losses[0]["robot"] == robot
    assert losses[0]["node"].startswith("node/")
    assert rt["disturbances_known_by_nodes"] == 4
    (loss,) = run["losses"]
    assert loss["survivors"] == 2 and loss["within_bound"]
    assert run["collisions"] == 0
    length = run["cycle_length"]
    after = run["phases"]["after"]
    assert after["intervals_max"] == pytest.approx(length / 2, abs=1e-6)
    assert after["intervals_min"] == pytest.approx(length / 2, abs=1e-6)
    before = run["phases"]["before"]
    assert before["intervals_max"] == pytest.approx(length / 3, abs=1e-6)
    assert not children_of(os.getpid())


@pytest.mark.parametrize(
    ("over", "named"),
    [
        ({"area_patrol": {**EVENTS["area_patrol"], "tick": 0}}, "tick"),
        ({"faults": [{"kind": "restart", "target": "robot/1", "cycle": 3}]}, "(restart)"),
        ({"faults": [{"kind": "drop", "links": "robot/*->*", "probability": 0.1}]}, "robot/*"),
        ({"faults": [{"kind": "kill", "target": "robot/7", "cycle": 3}]}, "robot/7"),
    ],
    ids=["tick", "robot-restart", "robot-link", "no-such-robot"],
)
def test_a_bad_area_patrol_config_is_one_line(
    tmp_path: Path, over: dict[str, Any], named: str
) -> None:
    bad = {**EVENTS, **over}
    path = tmp_path / "bad.yaml"
    path.write_text(yaml.safe_dump(bad))
    p = subprocess.run(
        [
            sys.executable,
            "-m",
            "netguide.launch.cli.main",
            "run",
            str(path),
            "--out",
            str(tmp_path),
        ],
        capture_output=True,
        text=True,
        timeout=120,
    )
    assert p.returncode == 2
    lines = p.stderr.strip().splitlines()
    assert len(lines) == 1 and named in lines[0]
    assert not (tmp_path / "summary.json").exists()
