"""``netguide bench faults`` on tiny cells: one run each in ``simulate`` and ``run`` (real
processes) and a fence patrol in ``run``; rows, refusals, the tables and the loss curve, and no
process left behind (bench.md "netguide bench faults")."""

from __future__ import annotations

import csv
import dataclasses
import json
import subprocess
import sys
from pathlib import Path

import pytest

from netguide.launch.bench.matrix import CELLS, DEPLOYMENTS, Deployment
from netguide.launch.cli.main import main

TINY = Deployment(
    "tiny",
    "navigate",
    ("simulate", "run"),
    {
        "mission": "navigate",
        "roadmap": {"generator": "grid", "width": 4, "height": 4},
        "sensors": {"count": 2},
        "robots": {"count": 3, "scenario": "random", "on_arrival": "stay"},
        "runtime": {"phase_timeout_ms": 300},
        "limits": {"max_cycles": 30},
    },
    2,
    ("robot/0", "robot/1", "robot/2"),
)


#: the bench in a process of its own: its worker pool's semaphore tracker stays out of the
#: test process (whose children other tests count)
DRIVER = """
import json, sys
from pathlib import Path
from netguide.launch.bench.faults import bench_faults, plan
from netguide.launch.bench.matrix import Deployment
dep = Deployment(**json.loads(sys.argv[1]))
jobs = plan([dep], ["simulate", "run"], ["loss 10%*", "garbage*"], [1])
print(json.dumps(sorted({j.cell for j in jobs})))
keep = [j for j in jobs if j.cell in ("none", "loss 10%") or (j.cell, j.mode) == ("garbage 20 Hz", "simulate")]
bench_faults(Path(sys.argv[2]), keep, workers=2)
"""


def _cli(*args: str) -> subprocess.CompletedProcess[str]:
    cmd = [sys.executable, "-m", "netguide.launch.cli.main", *args]
    return subprocess.run(cmd, capture_output=True, text=True, timeout=300)


def test_tiny_cells_in_simulate_and_run(tmp_path: Path) -> None:
    spec = json.dumps(dataclasses.asdict(TINY))
    done = subprocess.run(
        [sys.executable, "-c", DRIVER, spec, str(tmp_path)],
        capture_output=True,
        text=True,
        timeout=300,
    )
    assert done.returncode == 0, done.stderr
    # the fault-free reference, 10 % loss on every link and in each phase, a garbage flood
    assert set(json.loads(done.stdout.splitlines()[0])) == {"none", "loss 10%", "garbage 20 Hz"} | {
        c.name for c in CELLS if c.name.startswith("loss 10% ")
    }
    with (tmp_path / "bench.csv").open() as fh:
        rows = list(csv.DictReader(fh))
    by = {(r["mode"], r["cell"]): r for r in rows}
    assert len(rows) == 5
    assert all(r["collisions"] == "0" and r["illegal"] == "0" for r in rows if r["status"] == "ok")
    for mode in ("simulate", "run"):
        free, lossy = by[(mode, "none")], by[(mode, "loss 10%")]
        assert free["status"] == lossy["status"] == "ok", (free, lossy)
        assert free["robots"] == "3" and int(free["cycles"]) > 0 and free["cycles_ratio"] == "1.0"
        assert int(lossy["faults_applied"]) > 0 and int(lossy["dropped"]) > 0
        assert lossy["cycles_free"] == free["cycles"]
        assert free["left_behind"] == lossy["left_behind"] == "0"
    assert (tmp_path / "runs/tiny-run/none/seed1/summary.json").is_file()
    refused = by[("simulate", "garbage 20 Hz")]  # a wire fault: simulate hands typed values
    assert refused["status"] == "refused" and "garbage" in refused["error"]
    md = (tmp_path / "bench.md").read_text()
    assert "## tiny, run" in md and "refused: " in md
    assert "tiny simulate" in (tmp_path / "loss.svg").read_text()


def test_fence_patrol_cell_in_run(tmp_path: Path) -> None:
    out = tmp_path / "bench"
    args = ["bench", "faults", "--out", str(out), "--deployment", "fence-patrol"]
    done = _cli(*args, "--select", "loss 10%", "--select", "delay 50 ms", "--seeds", "1")
    assert done.returncode == 0, done.stderr
    with (out / "bench.csv").open() as fh:
        rows = {r["cell"]: r for r in csv.DictReader(fh)}
    assert set(rows) == {"none", "loss 10%", "delay 50 ms"}
    for r in rows.values():
        assert r["status"] == "ok" and r["collisions"] == "0" and r["left_behind"] == "0"
        assert r["patrol"].startswith("overlaps 0")
    # a short patrol sends a few dozen robot-to-robot messages, so 10 % loss may drop none of
    # them; the delay applies to every one, so its count shows the faults reached the robots
    assert int(rows["none"]["faults_applied"]) == 0
    assert int(rows["delay 50 ms"]["faults_applied"]) > 0
    assert DEPLOYMENTS["fence-patrol"].modes == ("run",)


def test_schedules_bench_and_bad_options(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    done = _cli("bench", "faults", "--schedules", "4", "--jobs", "1", "--out", str(tmp_path))
    assert done.returncode == 0, done.stderr
    assert '"schedules": 4' in (tmp_path / "schedules.json").read_text()
    assert main(["bench", "faults", "--seeds", "x"]) == 2
    assert "--seeds x" in capsys.readouterr().err
