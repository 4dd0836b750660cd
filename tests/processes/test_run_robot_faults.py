"""``netguide run`` with a robot killed mid-run and late moves (docs/navigate.md "Robot
faults"): the nodes see the dead robot's liveliness token go and route round where it lies,
the others arrive, ``summary.json`` lists it lost (not stuck), and no process is left behind.
"""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any

import pytest
from helpers_run import run_cli

CONFIG: dict[str, Any] = {
    "mission": "navigate",
    "seed": 2,
    "roadmap": {"generator": "grid", "width": 6, "height": 6},
    "sensors": {"count": 4},
    "robots": {"count": 6, "scenario": "random", "on_arrival": "stay"},
    # deadlines roomy enough that a loaded machine does not turn into message loss
    "planner": {"budget_ms": 500},
    "runtime": {"phase_timeout_ms": 300},
    "limits": {"max_cycles": 60, "stall_cycles": 40},
    "faults": [
        {"kind": "kill", "target": "robot/0", "cycle": 2},
        {"kind": "actuation", "mode": "late", "robots": [1, 2, 3], "probability": 0.3},
    ],
}


@pytest.mark.timeout(240)
def test_a_robot_killed_mid_run_is_lost_and_the_others_arrive(tmp_path: Path) -> None:
    p, s, out = run_cli(tmp_path, CONFIG)
    assert p.returncode == 0, p.stderr
    assert s["lost_robots"] == [0]
    assert s["stuck"] is False and s["stuck_robots"] == [], s
    assert s["collisions"] == 0 and s["illegal_moves"] == 0
    assert s["faults"]["kill"] == 1 and s["faults"]["actuation"] > 0
    frames = [json.loads(x)["pos"] for x in (out / "trace.jsonl").read_text().splitlines()[1:]]
    header = json.loads((out / "trace.jsonl").read_text().splitlines()[0])
    goals = {int(r): v["goal"] for r, v in header["robots"].items()}
    # the dead robot lies where it was at the start of cycle 2; every other one arrived
    assert all(f["0"] == frames[2]["0"] for f in frames[2:])
    assert all(frames[-1][str(r)] == goals[r] for r in range(1, 6))
