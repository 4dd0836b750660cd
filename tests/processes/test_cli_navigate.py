"""`netguide simulate` end to end: the run directory of interfaces.md, and bad input."""

import json

import pytest
import yaml

from netguide.launch.bench.navigate import Job, Options, run_job, write_outputs
from netguide.launch.cli.main import main
from netguide.launch.output.rundir import read_trace
from netguide.launch.validate import validate_plan

SUMMARY_KEYS = [
    "mission",
    "robots",
    "sensors",
    "cycles",
    "makespan",
    "sum_of_costs",
    "soc_over_lb",
    "moves_over_lb",
    "path_ratio",
    "path_ratio_std",
    "arrived",
    "stuck",
    "stops",
    "backtracks",
    "enforcements",
    "deadlocks",
    "collisions",
    "planning_ms",
    "phase_ms",
    "maxplus_iterations",
    "converged_fraction",
    "messages",
    "bytes",
    "wall_s",
    "processes",
]

SMALL = [
    "--set",
    "roadmap.generator=grid",
    "--set",
    "roadmap.width=8",
    "--set",
    "roadmap.height=8",
    "--set",
    "sensors.count=4",
    "--set",
    "robots.count=8",
    "--set",
    "robots.scenario=boundary",
]


def test_simulate_writes_the_run_directory(tmp_path, capsys):
    out = tmp_path / "run"
    assert main(["simulate", *SMALL, "--out", str(out), "--seed", "3"]) == 0
    for name in (
        "config.yaml",
        "roadmap.json",
        "trace.jsonl",
        "summary.json",
        "metrics.csv",
        "report.html",
    ):
        assert (out / name).exists(), name
    summary = json.loads((out / "summary.json").read_text())
    for key in SUMMARY_KEYS:
        assert key in summary, key
    assert summary["collisions"] == 0 and summary["arrived"] == 8 and not summary["stuck"]
    assert set(summary["planning_ms"]) >= {"p50", "p95", "max"}
    cfg = yaml.safe_load((out / "config.yaml").read_text())
    assert cfg["seed"] == 3 and cfg["robots"]["count"] == 8 and "planner" in cfg
    header, frames = read_trace(out / "trace.jsonl")
    assert header["type"] == "header" and len(header["robots"]) == 8
    assert sum(len(s["vertices"]) for s in header["sensors"].values()) == 64
    rm = json.loads((out / "roadmap.json").read_text())
    edges = [(e["source"], e["target"]) for e in rm["edges"]]
    starts = {int(r): v["start"] for r, v in header["robots"].items()}
    goals = {int(r): v["goal"] for r, v in header["robots"].items()}
    assert validate_plan(edges, rm["directed"], frames, starts=starts, goals=goals).ok
    # every robot is shown on its goal once, then gone
    for r, g in goals.items():
        seen = [f[r] for f in frames]
        k = seen.index(g)
        assert all(v is None for v in seen[k + 1 :])
    rows = (out / "metrics.csv").read_text().splitlines()
    assert len(rows) == summary["cycles"] + 1


def test_rerunning_the_written_config_gives_the_same_trace(tmp_path):
    a, b = tmp_path / "a", tmp_path / "b"
    assert main(["simulate", *SMALL, "--out", str(a)]) == 0
    assert main(["simulate", str(a / "config.yaml"), "--out", str(b)]) == 0
    assert (a / "trace.jsonl").read_text() == (b / "trace.jsonl").read_text()


@pytest.mark.parametrize(
    ("text", "needle"),
    [
        ("robots: {count: -3}\n", "robots.count"),
        ("planner: {horizon: 3, bogus: 1}\n", "planner.bogus"),
        ("roadmap: {generator: moon}\n", "roadmap.generator"),
        ("sensors: [1, 2\n", "not valid YAML"),
        ("mission: navigate\nrobots: {scenario: random, count: 5000}\n", "robots.count"),
    ],
)
def test_bad_configs_give_one_line_and_exit_2(tmp_path, capsys, text, needle):
    p = tmp_path / "bad.yaml"
    p.write_text(text)
    assert main(["simulate", str(p), "--out", str(tmp_path / "o")]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and needle in err[0] and "Traceback" not in err[0]
    assert not (tmp_path / "o" / "summary.json").exists()


def test_missing_config_file_and_bad_override(tmp_path, capsys):
    assert main(["simulate", str(tmp_path / "nope.yaml")]) == 2
    assert "cannot read config" in capsys.readouterr().err
    assert main(["simulate", "--set", "robots.count"]) == 2
    assert "key.path=value" in capsys.readouterr().err


def test_too_many_sensors_is_a_clear_error(tmp_path, capsys):
    args = ["simulate", *SMALL, "--set", "sensors.count=4000", "--out", str(tmp_path / "o")]
    assert main(args) == 2
    assert "sensors.count" in capsys.readouterr().err


def test_bench_job_and_tables(tmp_path):
    job = Job(
        "quick",
        "dense-grid",
        {"env": "dense-grid", "sensors": 9, "robots": 10, "penalty": True, "seed": 1},
        {
            "seed": 1,
            "roadmap": {"generator": "dense-grid"},
            "sensors": {"count": 9},
            "robots": {"count": 10, "scenario": "boundary"},
        },
    )
    row = run_job(job)
    assert row["solved"] and row["collisions"] == 0 and row["path_ratio"] >= 1.0
    bad = Job("quick", "dense-grid", dict(job.label, seed=2), {"robots": {"count": -1}})
    err = run_job(bad)
    assert err["solved"] is False and "robots.count" in err["error"]
    write_outputs(tmp_path, "quick", [row, err], Options(seeds=1, jobs=1), 1.0)
    md = (tmp_path / "bench.md").read_text()
    assert "| dense-grid | 9 | 10 | on |" in md and "## Errors" in md
    assert (tmp_path / "bench.csv").read_text().count("\n") == 3


@pytest.mark.timeout(120)
def test_a_killed_bench_takes_its_workers_along(tmp_path):
    """SIGTERM to ``netguide bench`` with runs in flight: its pool workers exit too."""
    import os
    import signal
    import subprocess
    import sys
    import time

    from conftest import children_of, running, wait_gone

    proc = subprocess.Popen(
        [sys.executable, "-m", "netguide.launch.cli.main", "bench", "navigate", "--suite", "paper"]
        + ["--env", "sparse-random", "--sensors", "36", "--robots", "100", "--penalty", "on"]
        + ["--seeds", "4", "--jobs", "2", "--out", str(tmp_path / "b")],
        stdout=subprocess.DEVNULL,
        stderr=subprocess.DEVNULL,
    )
    workers: set[int] = set()
    try:
        for _ in range(600):  # until both workers exist (bounded: 60 s)
            workers = children_of(proc.pid)
            if len(workers) >= 2 or proc.poll() is not None:
                break
            time.sleep(0.1)
        assert len(workers) >= 2, "the bench did not start its workers"
        os.kill(proc.pid, signal.SIGTERM)
        proc.wait(timeout=30)
        assert wait_gone(workers, 30) == set()
    finally:
        if proc.poll() is None:
            proc.kill()
            proc.wait()
        for pid in running(workers):
            os.kill(pid, signal.SIGKILL)
