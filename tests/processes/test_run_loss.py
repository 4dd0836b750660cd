"""``netguide run`` with loss on every link from the first message on (the orchestrator's
control messages and the robots' initial states included): start-up, ticks, queries and the
stop are repeated until answered, the run starts and finishes, and ``summary.json`` counts
the faults by kind and phase and the drops by cause.

Collisions are not asserted here: keeping the plan safe under loss is the planner's part.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

import pytest
from helpers_run import run_cli

LOSSY: dict[str, Any] = {
    "mission": "navigate",
    "seed": 2,
    "roadmap": {"generator": "grid", "width": 6, "height": 6},
    "sensors": {"count": 4},
    "robots": {"count": 6, "scenario": "random", "on_arrival": "stay"},
    "planner": {"budget_ms": 200},
    "runtime": {"phase_timeout_ms": 100},
    "limits": {"max_cycles": 12},
    "faults": [
        {"kind": "drop", "links": "*", "probability": 0.3},
        {"kind": "delay", "links": "*", "ms": 20},
        # more loss on the initial states, so that (almost surely) some must be asked again
        {"kind": "drop", "links": "robot/*->*", "phases": ["init"], "probability": 0.8},
    ],
}


@pytest.mark.timeout(240)
def test_a_run_with_loss_on_every_link_starts_finishes_and_counts(tmp_path: Path) -> None:
    p, s, _ = run_cli(tmp_path, LOSSY)
    assert not s.get("failed"), s.get("failure")
    assert s["cycles"] >= 1  # every initial state came, the cycles ran
    # exit 1 only with a line saying why (a collision seen, or stuck)
    if p.returncode != 0:
        assert p.returncode == 1
        assert p.stderr.strip().splitlines()[-1].startswith("netguide: run failed: ")
    faults, phases, dropped = s["faults"], s["faults_by_phase"], s["dropped"]
    assert faults["drop"] > 0 and faults["delay"] > 0
    assert sum(phases["drop"].values()) == faults["drop"]
    # the loss reached the control messages and the start-up, which survived it
    assert phases["drop"].get("ctl", 0) > 0
    assert phases["drop"].get("init", 0) > 0
    assert {"info", "report", "tick", "state"} <= phases["drop"].keys()
    assert dropped["fault_drop"] == faults["drop"]
