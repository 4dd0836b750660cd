"""``mission: fence-patrol`` under ``netguide run``: every robot its own process.

Real processes over a loopback Zenoh router. Without faults and with lost robot-to-robot
messages the run's trajectory is the one ``netguide simulate`` computes (the robots run FOP on
the model's clock, so only wall time grows); a robot killed mid-run, the leader included,
leaves a team that re-segments the fence and finishes, with no two robots ever overlapping
(the independent validator) and, after the re-segmentation, the intervals of the exact model
of ``r − 1`` robots. Nothing is left running. Every wait is on a process exit or a message,
never a sleep.
"""

from __future__ import annotations

import csv
import json
import os
import signal
import subprocess
import sys
from importlib import resources
from pathlib import Path
from typing import Any

import pytest
import yaml
from conftest import children_of, wait_gone

from netguide.launch.cli.main import main
from netguide.launch.cli.run import simulate_to
from netguide.launch.config.model import Config, load_config
from netguide.launch.missions import run_deployment
from netguide.launch.missions.fence.simulate import fence_config, run_trajectory
from netguide.patrol.fence.trajectory import Leg, LegMotion, Stay, Trajectory
from netguide.patrol.fence.validate import continuity_problems, overlap_problems

DEFAULTS = resources.files("netguide.launch").joinpath("defaults")
FENCE: dict[str, Any] = yaml.safe_load(DEFAULTS.joinpath("fence-patrol.yaml").read_text())
DROP = {"kind": "drop", "links": "robot/*->robot/*", "probability": 0.2}
EXACT = 1e-9


def config(overlap: int = 2, noise: bool = True, faults: list[Any] | None = None) -> Config:
    section = {**FENCE["fence_patrol"], "overlap": overlap}
    if not noise:
        section.pop("noise")
    data = {**FENCE, "fence_patrol": section, "faults": faults or []}
    return load_config(None, [], None, defaults=data)


def deploy(cfg: Config, out: Path) -> dict[str, Any]:
    before = children_of(os.getpid())
    summary = run_deployment(cfg, None, out)
    assert children_of(os.getpid()) <= before  # nothing of the deployment is left
    assert summary["processes"] == 3 + 2  # robots, the fork server, the orchestrator
    assert not summary.get("failed"), summary.get("failure")
    return summary


def recorded(out: Path, cfg: Config) -> tuple[Trajectory, dict[int, float]]:
    """The trajectory the run's monitor assembled (``trajectory.json``)."""
    sec, exp = fence_config(cfg, None, deployed=True)
    data = json.loads((out / "trajectory.json").read_text())
    legs = tuple(
        Leg(
            g["robot"],
            g["cycle"],
            g["forward"],
            g["start"],
            g["end"],
            g["depart"],
            g["arrive"],
            LegMotion(g["speed"], g["delay"]),
        )
        for g in data["legs"]
    )
    stays = tuple(Stay(s["robot"], s["position"], s["since"], s["until"]) for s in data["stays"])
    patrol = exp.patrol.with_overlap(sec.overlap)
    leave = {int(r): (t if t is not None else float("-inf")) for r, t in data["leave"].items()}
    return Trajectory(patrol, legs, stays, tuple(data["releases"])), leave


def assert_same(run: Trajectory, sim: Trajectory) -> None:
    """Legs, stays and releases equal to ``EXACT`` (they are computed by the same arithmetic)."""
    assert len(run.releases) == len(sim.releases)
    assert all(abs(a - b) <= EXACT for a, b in zip(run.releases, sim.releases, strict=True))

    def legs(t: Trajectory) -> list[Leg]:
        return sorted(t.legs, key=lambda g: (g.robot, g.depart))

    assert len(run.legs) == len(sim.legs)
    for a, b in zip(legs(run), legs(sim), strict=True):
        assert (a.robot, a.cycle, a.forward) == (b.robot, b.cycle, b.forward)
        for f in ("start", "end", "depart", "arrive"):
            assert abs(getattr(a, f) - getattr(b, f)) <= EXACT, (a, b)
        assert a.motion == b.motion

    def stays(t: Trajectory) -> list[Stay]:
        return sorted(t.stays, key=lambda s: (s.robot, s.until))

    assert len(run.stays) == len(sim.stays)
    for s, u in zip(stays(run), stays(sim), strict=True):
        assert s.robot == u.robot and abs(s.until - u.until) <= EXACT
        assert (s.since is None) == (u.since is None)


def visits(out: Path) -> list[dict[str, str]]:
    with (out / "visits.csv").open(newline="") as fh:
        return list(csv.DictReader(fh))


@pytest.mark.timeout(120)
def test_without_faults_the_run_is_the_simulation(tmp_path: Path) -> None:
    cfg = config(overlap=2)
    s = deploy(cfg, tmp_path / "run")
    sec, exp = fence_config(cfg, None, deployed=True)
    run, leave = recorded(tmp_path / "run", cfg)
    assert_same(run, run_trajectory(exp, sec.overlap))
    assert leave == {} and overlap_problems(run) == [] and continuity_problems(run) == []
    simulate_to(cfg.model_copy(update={"faults": []}), None, tmp_path / "sim")
    assert visits(tmp_path / "run") == visits(tmp_path / "sim")
    sim = json.loads((tmp_path / "sim" / "summary.json").read_text())
    assert s["collisions"] == 0 and s["membership_changes"] == 0
    assert s["cycles"] == sim["cycles"] and len(s["epochs"]) == 1
    for mine, theirs in zip(s["points"], sim["points"], strict=True):
        assert mine["error"] == pytest.approx(theirs["error"], abs=EXACT)
        assert mine["within_noise"] and mine["replay_max_error"] <= EXACT
    assert s["barrier_latency_ms"]["p50"] is not None and s["messages_total"] > 0
    for name in ("config.yaml", "metrics.csv", "report.html", "summary.json"):
        assert (tmp_path / "run" / name).is_file()
    rows = list(csv.DictReader((tmp_path / "run" / "metrics.csv").open()))
    assert rows and all(float(r["wall_s"]) > 0 for r in rows)  # the last cycle's too


@pytest.mark.timeout(120)
def test_lost_messages_cost_wall_time_only(tmp_path: Path) -> None:
    cfg = config(overlap=2, faults=[DROP])
    s = deploy(cfg, tmp_path / "run")
    sec, exp = fence_config(cfg, None, deployed=True)
    run, _ = recorded(tmp_path / "run", cfg)
    assert_same(run, run_trajectory(exp, sec.overlap))
    # the drops are drawn per run id: a few may hit only messages no robot waits for (a
    # duplicate, a message to a teammate that already moved on), so retries are not asserted
    assert s["faults"].get("drop", 0) > 0
    assert s["membership_changes"] == 0 and s["collisions"] == 0


def _after_a_death(s: dict[str, Any], out: Path, cfg: Config, survivors: list[int]) -> None:
    run, leave = recorded(out, cfg)
    assert overlap_problems(run, leave) == [] and continuity_problems(run) == []
    assert s["collisions"] == 0 and s["illegal_moves"] == 0
    assert s["conflicting_decisions"] == 0 and s["membership_changes"] == 1
    assert s["final_robots"] == len(survivors)
    last = s["epochs"][-1]
    assert last["members"] == survivors and last["robots"] == len(survivors)
    assert last["measured_cycles"]  # the survivors ran the configured cycles on r - 1 segments
    for p in last["points"]:  # no noise: the model of r - 1 robots, exactly
        assert p["intervals"] > 0 and p["aligned"]
        assert p["error"]["new"] <= 1e-6 and p["max_error"] <= 1e-6
        assert p["within_noise"]
    cycles = [c for e in s["epochs"] for c in range(e["cycles"][0], e["cycles"][1] + 1)]
    assert cycles == list(range(len(cycles))) and len(cycles) >= cfg.fence_patrol.cycles + 1


@pytest.mark.timeout(120)
def test_a_robot_killed_mid_run_the_survivors_resegment(tmp_path: Path) -> None:
    cfg = config(overlap=2, noise=False, faults=[{"kind": "kill", "target": "robot/2", "cycle": 1}])
    s = deploy(cfg, tmp_path / "run")
    assert s["killed"] == {"robot/2": 1} and s["faults"]["kill"] == 1
    _after_a_death(s, tmp_path / "run", cfg, [1, 3])
    first = s["epochs"][0]
    assert first["members"] == [1, 2, 3]


@pytest.mark.timeout(120)
def test_the_leader_killed_under_message_loss(tmp_path: Path) -> None:
    kill = {"kind": "kill", "target": "robot/1", "cycle": 2}
    cfg = config(overlap=2, noise=False, faults=[kill, DROP])
    s = deploy(cfg, tmp_path / "run")
    assert s["killed"] == {"robot/1": 2} and s["retries_total"] > 0
    _after_a_death(s, tmp_path / "run", cfg, [2, 3])
    first = s["epochs"][0]
    assert first["measured_cycles"] == [1]  # cycles 0 and 1 ran clean with three robots
    for p in first["points"]:
        assert p["max_error"] <= 1e-6


@pytest.mark.parametrize(
    ("section", "faults", "words"),
    [
        ({}, [{"kind": "kill", "target": "robot/7", "cycle": 1}], "faults[0].target"),
        ({}, [{"kind": "restart", "target": "robot/2", "cycle": 1}], "restart"),
        ({"barrier": {"retry_ms": 0}}, [], "fence_patrol.barrier.retry_ms"),
        ({"barrier": {"retries": 3}}, [], "fence_patrol.barrier.retries"),
    ],
)
def test_bad_config_is_one_line_and_exit_2(
    tmp_path: Path,
    capsys: pytest.CaptureFixture[str],
    section: dict[str, Any],
    faults: list[Any],
    words: str,
) -> None:
    data = {**FENCE, "fence_patrol": {**FENCE["fence_patrol"], **section}, "faults": faults}
    path = tmp_path / "fence.yaml"
    path.write_text(yaml.safe_dump(data))
    assert main(["run", str(path), "--out", str(tmp_path / "run")]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and err.startswith("netguide: error: ") and words in err
    assert "Traceback" not in err and not (tmp_path / "run").exists()


class _Cli:
    """``netguide -v run`` of a long fence patrol as a subprocess (for signals)."""

    def __init__(self, tmp: Path) -> None:
        data = {**FENCE, "fence_patrol": {**FENCE["fence_patrol"], "cycles": 100_000}}
        path = tmp / "long.yaml"
        path.write_text(yaml.safe_dump(data))
        self.proc = subprocess.Popen(
            [sys.executable, "-m", "netguide.launch.cli.main", "-v", "run", str(path)]
            + ["--out", str(tmp / "run")],
            stdout=subprocess.DEVNULL,
            stderr=subprocess.PIPE,
            text=True,
        )

    def ready(self) -> set[int]:
        assert self.proc.stderr is not None
        lines = []
        for line in self.proc.stderr:
            lines.append(line)
            if " ready: " in line:
                return children_of(self.proc.pid)
        raise AssertionError("the run ended before it was ready:\n" + "".join(lines))

    def finish(self) -> int:
        self.proc.communicate(timeout=60)
        return self.proc.returncode

    def kill(self) -> None:
        if self.proc.poll() is None:
            self.proc.kill()
            self.proc.wait()


@pytest.mark.timeout(120)
@pytest.mark.parametrize("sig", [signal.SIGINT, signal.SIGKILL], ids=["ctrl-c", "sigkill"])
def test_a_stopped_orchestrator_leaves_no_robot_behind(tmp_path: Path, sig: int) -> None:
    cli = _Cli(tmp_path)
    try:
        pids = cli.ready()
        assert len(pids) == 3 + 1  # the robots and the fork server
        cli.proc.send_signal(sig)
        code = cli.finish()
        assert code == (130 if sig == signal.SIGINT else -signal.SIGKILL)
        assert wait_gone(pids, 30) == set()
    finally:
        cli.kill()


@pytest.mark.timeout(120)
def test_a_robot_that_crashes_fails_the_run_and_says_why(tmp_path: Path) -> None:
    cli = _Cli(tmp_path)
    try:
        pids = cli.ready()
        server = {p for p in pids if _parent(p) == cli.proc.pid}
        victim = min(pids - server)
        os.kill(victim, signal.SIGKILL)  # not a fault the orchestrator applied
        assert cli.finish() == 1
        s = json.loads((tmp_path / "run" / "summary.json").read_text())
        assert s["failed"] is True
        assert f"pid {victim}" in s["failure"] and "exited with -9" in s["failure"]
        assert wait_gone(pids, 30) == set()
    finally:
        cli.kill()


def _parent(pid: int) -> int:
    with open(f"/proc/{pid}/stat") as f:
        return int(f.read().rsplit(")", 1)[1].split()[1])
