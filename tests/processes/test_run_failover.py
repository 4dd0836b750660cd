"""``netguide run`` with a node killed mid-run (docs/runtime.md "Failover"): its neighbours
adopt its region (``summary.json`` ``failures``), every robot arrives, the monitor sees no
collision, the run exits 0 and nothing of the deployment is left behind."""

from __future__ import annotations

from pathlib import Path
from typing import Any

import pytest
from helpers_run import run_cli

KILLED: dict[str, Any] = {
    "mission": "navigate",
    "seed": 2,
    "roadmap": {"generator": "grid", "width": 6, "height": 6},
    "sensors": {"count": 4},
    "robots": {"count": 8, "scenario": "random", "on_arrival": "stay"},
    "planner": {"budget_ms": 300},
    "runtime": {"phase_timeout_ms": 200},
    "limits": {"max_cycles": 60, "stall_cycles": 30},
    "faults": [{"kind": "kill", "target": "node/0", "cycle": 2}],
}


@pytest.mark.timeout(240)
def test_a_node_killed_mid_run_is_adopted_and_every_robot_arrives(tmp_path: Path) -> None:
    p, s, _ = run_cli(tmp_path, KILLED)
    assert p.returncode == 0, p.stderr
    assert not s.get("failed"), s.get("failure")
    assert s["collisions"] == 0
    assert s["arrived"] == s["robots"] == 8
    assert s["faults"]["kill"] == 1
    (failure,) = s["failures"]
    assert failure["node"] == 0 and failure["died"] == 2
    assert failure["adopted"] is not None and failure["adopted"] >= 2
    assert failure["back"] is None
