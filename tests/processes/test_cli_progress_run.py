"""``netguide run`` as a user sees it when its stderr is piped: "starting N processes", the
plain progress lines and the final pointers; and a child that cannot connect to the router
stops the start-up at once with its cause (docs/interfaces.md, "Progress"; docs/runtime.md,
"Capacity")."""

from __future__ import annotations

import os
import re
import subprocess
import sys
from pathlib import Path
from typing import Any

import pytest
import yaml
from conftest import children_of

from netguide.launch.config.model import load_config
from netguide.launch.deploy.skeleton import Child
from netguide.launch.errors import RunFailed
from netguide.launch.navigation.deploy import Deployment
from netguide.launch.navigation.simulate import build_network
from netguide.launch.scenarios import build_problem
from netguide.runtime.session import free_port

SMALL: dict[str, Any] = {"sensors": {"count": 4}, "robots": {"count": 4}}


def test_a_piped_run_prints_its_start_progress_and_pointers(tmp_path: Path) -> None:
    config = tmp_path / "small.yaml"
    config.write_text(yaml.safe_dump(SMALL))
    out = tmp_path / "run"
    before = children_of(os.getpid())
    p = subprocess.run(
        [sys.executable, "-m", "netguide.launch.cli.main", "run", str(config)]
        + ["--out", str(out), "--progress-every", "0"],
        capture_output=True,
        text=True,
        timeout=200,
    )
    assert children_of(os.getpid()) <= before
    assert p.returncode == 0, p.stderr
    err = p.stderr.splitlines()
    assert "starting 8 processes (4 nodes, 4 robots)" in err
    ready = [ln for ln in err if re.fullmatch(r"starting: \d/4 (node|robot)s ready  .*", ln)]
    assert any(ln.startswith("starting: 4/4 nodes ready") for ln in ready), p.stderr
    assert any(ln.startswith("starting: 4/4 robots ready") for ln in ready), p.stderr
    cycles = [
        ln for ln in err if re.fullmatch(r"cycle \d+/\d+  arrived \d/4  .* elapsed \d+ s", ln)
    ]
    assert cycles, p.stderr
    assert cycles[-1].startswith("cycle ") and " arrived 4/4 " in cycles[-1]
    assert "\r" not in p.stderr  # piped: plain lines, no terminal redraws
    lines = p.stdout.splitlines()
    assert lines[-2:] == [f"run directory: {out}", f"page: {out / 'report.html'}"]


def test_quiet_prints_no_progress_lines(tmp_path: Path) -> None:
    config = tmp_path / "small.yaml"
    config.write_text(yaml.safe_dump(SMALL))
    p = subprocess.run(
        [sys.executable, "-m", "netguide.launch.cli.main", "simulate", str(config)]
        + ["--out", str(tmp_path / "sim"), "--progress-every", "0", "-q"],
        capture_output=True,
        text=True,
        timeout=200,
    )
    assert p.returncode == 0, p.stderr
    assert "cycle" not in p.stderr
    assert p.stdout.splitlines()[-2] == f"run directory: {tmp_path / 'sim'}"


class _Unreachable(Deployment):
    """Robot 2 is given a router address nothing listens on."""

    def spawn(self, child: Child) -> None:
        if child.name != "robot/2":
            super().spawn(child)
            return
        good = self.spec
        self.spec = {**good, "connect": [f"tcp/127.0.0.1:{free_port()}"]}
        try:
            super().spawn(child)
        finally:
            self.spec = good


def test_a_child_that_cannot_connect_stops_the_run_with_its_cause(tmp_path: Path) -> None:
    cfg = load_config(None, [f"{k}.count={v['count']}" for k, v in SMALL.items()])
    problem = build_problem(cfg)
    network = build_network(cfg, problem)
    dep = _Unreachable(cfg, problem, network=network, faults=[], out=tmp_path / "run")
    before = children_of(os.getpid())
    with pytest.raises(RunFailed) as err:
        dep.run()
    assert children_of(os.getpid()) <= before
    failure = dep.failure or ""
    assert re.match(r"robot/2 \(pid \d+\) exited with 1 before it was ready: ", failure), failure
    assert "Unable to connect" in failure, failure
    assert "\n" not in failure and "robot/2" in str(err.value)
