"""``netguide run`` as real processes: the same trace as ``netguide simulate``, nothing left
behind, screened inboxes, and twin deployments that do not mix.

Every deployment here is small (a grid, a handful of nodes, a dozen robots) and every wait is
on a condition (a process exit, a pipe, a pidfd), never a sleep.
"""

from __future__ import annotations

import os
import subprocess
import sys
from pathlib import Path
from typing import Any

import pytest
import yaml
from conftest import children_of

from netguide.launch.bench.navigate import PAPER_ENVS
from netguide.launch.cli.run import simulate_to
from netguide.launch.config.model import Config, load_config
from netguide.launch.missions import run_deployment
from netguide.launch.navigation.deploy import Deployment
from netguide.launch.navigation.simulate import build_network
from netguide.launch.scenarios import build_problem
from netguide.runtime.faults import parse_faults
from netguide.runtime.wire.messages import Info, RobotReport, Selection, pack_reports

#: budgets so large that no deadline ever cuts: the run must equal simulate bit for bit
NO_CUT = {"planner": {"budget_ms": 600000}, "runtime": {"phase_timeout_ms": 120000}}

RANDOM_STAY: dict[str, Any] = {
    "mission": "navigate",
    "seed": 3,
    "roadmap": {"generator": "grid", "width": 8, "height": 8},
    "sensors": {"count": 6},
    "robots": {"count": 12, "scenario": "random", "on_arrival": "stay"},
    **NO_CUT,
}
QUEUED_EXIT: dict[str, Any] = {
    "mission": "navigate",
    "seed": 5,
    "roadmap": {"generator": "grid", "width": 8, "height": 8},
    "sensors": {"count": 9},
    "robots": {"count": 14, "scenario": "boundary", "on_arrival": "exit", "entry": "queue"},
    **NO_CUT,
}

#: the traffic settings of the paper suite's sparse random cells (the keep-right tables are
#: built in each node process)
QUEUED_EXIT_TRAFFIC: dict[str, Any] = {
    **QUEUED_EXIT,
    "planner": {**NO_CUT["planner"], **PAPER_ENVS["sparse-random"]["planner"]},
}


#: a crowded grid where robots push (the progress rule from a lag of 2) through selection
#: rounds and close up behind each other through follow rounds
CROWDED_ROUNDS: dict[str, Any] = {
    **RANDOM_STAY,
    "seed": 4,
    "robots": {"count": 26, "scenario": "random", "on_arrival": "stay"},
    "planner": {**NO_CUT["planner"], "select_rounds": 3, "follow_rounds": 3, "progress_after": 2},
}


def _cfg(data: dict[str, Any], **over: Any) -> Config:
    merged = {**data, **over}
    return load_config(None, [], None, defaults=merged)


def _write(tmp: Path, data: dict[str, Any]) -> Path:
    p = tmp / "deployment.yaml"
    p.write_text(yaml.safe_dump(data))
    return p


def _summary(out: Path) -> dict[str, Any]:
    import json

    result: dict[str, Any] = json.loads((out / "summary.json").read_text())
    return result


@pytest.mark.timeout(300)
@pytest.mark.parametrize(
    "data",
    [RANDOM_STAY, QUEUED_EXIT, QUEUED_EXIT_TRAFFIC, CROWDED_ROUNDS],
    ids=["random-stay", "queued-exit", "queued-exit-traffic", "crowded-rounds"],
)
def test_run_writes_the_same_trace_as_simulate(tmp_path: Path, data: dict[str, Any]) -> None:
    cfg = _cfg(data)
    before = children_of(os.getpid())
    summary = run_deployment(cfg, None, tmp_path / "run")
    simulate_to(cfg, None, tmp_path / "sim")
    run_trace = (tmp_path / "run" / "trace.jsonl").read_bytes()
    sim_trace = (tmp_path / "sim" / "trace.jsonl").read_bytes()
    assert run_trace == sim_trace
    sensors, robots = cfg.sensors.count, cfg.robots.count
    assert sensors >= 6 and robots >= 12
    assert summary["processes"] == sensors + robots + 2  # + orchestrator and fork server
    assert summary["collisions"] == 0
    assert summary["deadline_misses"] == 0
    assert summary["missing_states"] == 0
    assert not summary.get("failed")
    sim = _summary(tmp_path / "sim")
    assert summary["cycles"] == sim["cycles"] and summary["stuck"] == sim["stuck"]
    # the same planner figures: iterations per cycle are the planner's, not the transport's
    assert summary["maxplus_iterations"] == sim["maxplus_iterations"]
    assert summary["enforcements"] == sim["enforcements"]
    # confirmed accelerations (behind moving robots: random-stay has no exits) happen alike
    assert summary["accelerations"] == sim["accelerations"] > 0
    assert children_of(os.getpid()) <= before  # nothing of the deployment is left


@pytest.mark.timeout(300)
def test_a_node_never_acts_on_a_non_neighbours_message(tmp_path: Path) -> None:
    cfg = _cfg(RANDOM_STAY)
    problem = build_problem(cfg, None)
    network = build_network(cfg, problem)
    dst = next(n for n in range(network.m) if len(network.neighbours[n]) < network.m - 1)
    stranger = next(n for n in range(network.m) if n != dst and n not in network.neighbours[dst])
    friend = network.neighbours[dst][0]
    dep = Deployment(
        cfg, problem, network=network, faults=parse_faults(cfg.faults), out=tmp_path / "run"
    )

    def inject(d: Deployment) -> None:
        k = d.keys
        lie = RobotReport(robot=0, vertex=0, prev=None, goal=1, status="active", start=0)
        forged = Info(
            run=d.run_id, cycle=0, phase="info", src=f"node/{stranger}", reports=pack_reports([lie])
        )
        d.orch.publish(k.inbox(dst, stranger, "info"), forged)
        # a neighbour's key, but the envelope names someone else
        spoof = Selection(run=d.run_id, cycle=0, phase="select", src=f"node/{stranger}")
        d.orch.publish(k.inbox(dst, friend, "select"), spoof)

    dep.on_ready = inject
    summary = dep.run()
    simulate_to(cfg, None, tmp_path / "sim")
    assert summary["dropped"].get("non_neighbour") == 1
    assert summary["dropped"].get("spoofed") == 1
    run_trace = (tmp_path / "run" / "trace.jsonl").read_bytes()
    assert run_trace == (tmp_path / "sim" / "trace.jsonl").read_bytes()


@pytest.mark.timeout(300)
def test_two_deployments_at_once_do_not_mix(tmp_path: Path) -> None:
    variants = {"a": RANDOM_STAY, "b": {**RANDOM_STAY, "seed": 4}}
    configs = {}
    for name, data in variants.items():
        (tmp_path / name).mkdir()
        configs[name] = _write(tmp_path / name, data)
    procs = {
        name: subprocess.Popen(
            [
                sys.executable,
                "-m",
                "netguide.launch.cli.main",
                "run",
                str(c),
                "--out",
                str(c.parent / "run"),
            ],
            stdout=subprocess.DEVNULL,
            stderr=subprocess.PIPE,
        )
        for name, c in configs.items()
    }
    for name, p in procs.items():
        _, err = p.communicate(timeout=100)
        sim = simulate_to(_cfg(variants[name]), None, tmp_path / name / "sim")
        # exit status 1 only when the scenario itself gets stuck (as in simulate)
        assert p.returncode == (1 if sim["stuck"] else 0), err.decode()[-2000:]
        run_dir = tmp_path / name / "run"
        assert (run_dir / "trace.jsonl").read_bytes() == (
            tmp_path / name / "sim" / "trace.jsonl"
        ).read_bytes()
        s = _summary(run_dir)
        assert not s.get("failed") and s["missing_states"] == 0 and s["deadline_misses"] == 0
    ids = {_summary(tmp_path / n / "run")["runtime"]["run_id"] for n in variants}
    assert len(ids) == 2


@pytest.mark.timeout(300)
def test_realtime_mode_moves_the_robots_at_the_period(tmp_path: Path) -> None:
    """``runtime.cycle: realtime``: cycles start on the clock and robots move whether or not
    planning finished; the run stays collision-free, robots make progress, and the monitor's
    trace is a legal plan (arrival is not asserted: it depends on how fast the machine is)."""
    from netguide.launch.output.rundir import read_trace
    from netguide.launch.validate import validate_plan

    data = {
        **RANDOM_STAY,
        "runtime": {"cycle": "realtime", "period_ms": 400, "phase_timeout_ms": 300},
        # bounded in wall time however loaded the machine is (80 periods of 0.4 s)
        "limits": {"max_cycles": 80},
    }
    cfg = _cfg(data)
    summary = run_deployment(cfg, None, tmp_path / "rt")
    assert summary["collisions"] == 0
    header, frames = read_trace(tmp_path / "rt" / "trace.jsonl")
    assert any(f != frames[0] for f in frames[1:])
    problem = build_problem(cfg)
    chk = validate_plan(
        problem.roadmap.edges(),
        problem.roadmap.directed,
        frames,
        starts=dict(enumerate(problem.starts)),
    )
    assert chk.ok, chk.describe()
