"""``netguide bench faults`` on tiny cells: one run each in ``simulate`` and ``run`` (real
processes) and a fence patrol in ``run``; rows, refusals, the tables and the loss curve, and no
process left behind (bench.md "netguide bench faults")."""

from __future__ import annotations

import csv
from pathlib import Path

from netguide.launch.bench.faults import bench_faults, plan, unsafe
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


def test_tiny_cells_in_simulate_and_run(tmp_path: Path) -> None:
    jobs = plan([TINY], ["simulate", "run"], ["loss 10%*", "node kill"], [1])
    # the fault-free reference, 10 % loss on every link and in each phase, a node kill
    assert {j.cell for j in jobs} == {"none", "loss 10%", "node kill"} | {
        c.name for c in CELLS if c.name.startswith("loss 10% ")
    }
    keep = [
        j
        for j in jobs
        if j.cell in ("none", "loss 10%") or (j.cell, j.mode) == ("node kill", "simulate")
    ]
    rows = bench_faults(tmp_path, keep, workers=2)
    by = {(r["mode"], r["cell"]): r for r in rows}
    assert len(rows) == 5 and unsafe(rows) == 0
    for mode in ("simulate", "run"):
        free, lossy = by[(mode, "none")], by[(mode, "loss 10%")]
        assert free["status"] == lossy["status"] == "ok", (free, lossy)
        assert free["robots"] == 3 and free["cycles"] > 0 and free["cycles_ratio"] == 1.0
        assert lossy["faults_applied"] > 0 and lossy["dropped"] > 0
        assert lossy["cycles_free"] == free["cycles"]
        assert free["left_behind"] == lossy["left_behind"] == 0
    assert (tmp_path / "runs/tiny-run/none/seed1/summary.json").is_file()
    refused = by[("simulate", "node kill")]
    assert refused["status"] == "refused" and "kill" in refused["error"]
    with (tmp_path / "bench.csv").open() as fh:
        assert len(list(csv.DictReader(fh))) == 5
    md = (tmp_path / "bench.md").read_text()
    assert "## tiny, run" in md and "refused: " in md
    assert "tiny simulate" in (tmp_path / "loss.svg").read_text()


def test_fence_patrol_cell_in_run(tmp_path: Path) -> None:
    out = tmp_path / "bench"
    args = ["bench", "faults", "--out", str(out), "--deployment", "fence-patrol"]
    assert main([*args, "--select", "loss 10%", "--seeds", "1"]) == 0
    with (out / "bench.csv").open() as fh:
        rows = {r["cell"]: r for r in csv.DictReader(fh)}
    assert set(rows) == {"none", "loss 10%"}
    for r in rows.values():
        assert r["status"] == "ok" and r["collisions"] == "0" and r["left_behind"] == "0"
        assert r["patrol"].startswith("overlaps 0")
    assert int(rows["loss 10%"]["faults_applied"]) > 0
    assert DEPLOYMENTS["fence-patrol"].modes == ("run",)


def test_schedules_bench_and_bad_options(tmp_path: Path, capsys) -> None:
    assert main(["bench", "faults", "--schedules", "4", "--jobs", "1", "--out", str(tmp_path)]) == 0
    assert '"schedules": 4' in (tmp_path / "schedules.json").read_text()
    assert main(["bench", "faults", "--seeds", "x"]) == 2
    assert "--seeds x" in capsys.readouterr().err
