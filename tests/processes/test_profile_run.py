"""``netguide run`` records ``profile.csv`` (one row per node and cycle) and ``netguide
profile`` reads it: its totals agree with the run's own ``summary.json``, each phase's CPU
fits in its wall time, and every cycle has a critical path."""

from __future__ import annotations

import csv
import json
from pathlib import Path

import pytest

from netguide.launch.cli.main import main
from netguide.nodes.protocol import PHASES

TINY = [
    *("--set", "roadmap.generator=grid", "--set", "roadmap.width=6", "--set", "roadmap.height=6"),
    *("--set", "sensors.count=4", "--set", "robots.count=4", "--set", "robots.scenario=boundary"),
]


@pytest.mark.timeout(120)
def test_a_run_profiles(tmp_path: Path, capsys) -> None:
    out = tmp_path / "run"
    assert main(["run", *TINY, "--seed", "2", "--out", str(out)]) == 0
    capsys.readouterr()
    summary = json.loads((out / "summary.json").read_text())
    with (out / "profile.csv").open(newline="") as fh:
        rows = list(csv.DictReader(fh))
    assert len(rows) == 4 * summary["cycles"]
    for ph in PHASES:  # the rows add up to what the summary counted
        assert sum(int(r[f"msgs_{ph}"]) for r in rows) == summary["messages"][ph], ph
    for r in rows:
        for ph in PHASES:  # one thread cannot compute longer than the phase lasted
            assert float(r[f"cpu_{ph}"]) <= float(r[f"wall_{ph}"]) + 1.0, (r["node"], ph)
        assert int(r["rounds"]) >= 1

    assert main(["profile", str(out), "--json"]) == 0
    fig = json.loads(capsys.readouterr().out)
    assert fig["cycles"] == summary["cycles"] and fig["nodes"] == 4
    assert set(fig["paths"]) == {str(c) for c in range(summary["cycles"])}
    for path in fig["paths"].values():
        assert path and path[-1]["phase"] == "report"  # it walks back to a cycle's start
    assert fig["maxplus"]["messages"] == summary["messages"]["maxplus"]
    assert main(["profile", str(out)]) == 0
    assert "held everyone up" in capsys.readouterr().out


@pytest.mark.timeout(180)
def test_the_runtime_bench_writes_its_table_and_plot(tmp_path: Path, capsys) -> None:
    out = tmp_path / "bench"
    assert main(["bench", "runtime", "--grid", "tiny", "--cycles", "3", "--out", str(out)]) == 0
    assert capsys.readouterr().out.count("planning p50") == 2
    with (out / "bench-runtime.csv").open(newline="") as fh:
        rows = list(csv.DictReader(fh))
    assert [(r["sensors"], r["robots"]) for r in rows] == [("4", "2"), ("4", "4")]
    for r in rows:
        assert r["error"] == "" and int(r["cycles"]) == 3 and int(r["processes"]) >= 6
        assert float(r["planning_p95_ms"]) >= float(r["planning_p50_ms"]) > 0
    floor = json.loads((out / "floor.json").read_text())["one_hop_ms"]
    assert 0 < floor < float(rows[0]["planning_p50_ms"])
    svg = (out / "planning.svg").read_text()
    assert svg.startswith("<svg") and "tiny: x = robots" in svg and "network floor" in svg
    assert "seed dense-grid 25/100: 2.07 s" in svg
    assert "| tiny | 4 | 4 |" in (out / "bench.md").read_text()
