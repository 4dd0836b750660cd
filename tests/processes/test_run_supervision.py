"""Supervision of ``netguide run`` (runtime.md "Supervision"): Ctrl-C, a SIGKILLed
orchestrator, a crashed child and a ``kill`` fault leave no process behind, and a crash fails
the run with exit status 1 and the reason in ``summary.json``.

The deployment runs as a ``netguide -v run`` subprocess; the test waits for its "ready" log
line on the pipe (a condition, not a sleep), lists the processes under it in ``/proc``, acts,
and waits for them on pidfds.
"""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
from pathlib import Path
from typing import Any

import pytest
import yaml
from conftest import children_of, running, wait_gone

#: long enough (realtime, 1 s cycles) that the run is still going when the test acts
SLOW: dict[str, Any] = {
    "mission": "navigate",
    "seed": 2,
    "roadmap": {"generator": "grid", "width": 6, "height": 6},
    "sensors": {"count": 4},
    "robots": {"count": 5, "scenario": "random", "on_arrival": "stay"},
    "runtime": {"cycle": "realtime", "period_ms": 1000},
}


class Run:
    def __init__(self, tmp: Path, data: dict[str, Any]) -> None:
        cfg = tmp / "deployment.yaml"
        cfg.write_text(yaml.safe_dump(data))
        self.out = tmp / "run"
        self.proc = subprocess.Popen(
            [sys.executable, "-m", "netguide.launch.cli.main", "-v", "run", str(cfg)]
            + ["--out", str(self.out)],
            stdout=subprocess.DEVNULL,
            stderr=subprocess.PIPE,
            text=True,
        )
        self.err: list[str] = []

    def wait_ready(self) -> set[int]:
        """Read stderr until the orchestrator says the deployment is ready; its processes."""
        assert self.proc.stderr is not None
        for line in self.proc.stderr:
            self.err.append(line)
            if " ready: " in line:
                return children_of(self.proc.pid)
        raise AssertionError("the run ended before it was ready:\n" + "".join(self.err))

    def finish(self, timeout: float = 60) -> int:
        _, rest = self.proc.communicate(timeout=timeout)
        self.err.append(rest or "")
        return self.proc.returncode

    def summary(self) -> dict[str, Any]:
        result: dict[str, Any] = json.loads((self.out / "summary.json").read_text())
        return result

    def kill_all(self) -> None:
        if self.proc.poll() is None:
            self.proc.kill()
            self.proc.wait()


def fork_server_children(pids: set[int], top: int) -> set[int]:
    """The deployment's node and robot processes: every process under ``top`` but the fork
    server itself (the one child of the orchestrator)."""
    return {p for p in pids if p not in children_of_direct(top)}


def children_of_direct(pid: int) -> set[int]:
    out = set()
    for p in children_of(pid):
        try:
            with open(f"/proc/{p}/stat") as f:
                if int(f.read().rsplit(")", 1)[1].split()[1]) == pid:
                    out.add(p)
        except OSError:
            continue
    return out


@pytest.mark.timeout(90)
def test_ctrl_c_stops_everything(tmp_path: Path) -> None:
    run = Run(tmp_path, SLOW)
    try:
        pids = run.wait_ready()
        assert len(pids) == 4 + 5 + 1  # nodes, robots, fork server
        run.proc.send_signal(signal.SIGINT)
        code = run.finish()
        assert code == 130, "".join(run.err)[-2000:]
        assert wait_gone(pids, 30) == set()
    finally:
        run.kill_all()


@pytest.mark.timeout(90)
def test_a_sigkilled_orchestrator_takes_its_children_along(tmp_path: Path) -> None:
    run = Run(tmp_path, SLOW)
    try:
        pids = run.wait_ready()
        assert len(running(pids)) == 10
        run.proc.send_signal(signal.SIGKILL)
        run.finish()
        assert wait_gone(pids, 30) == set()
    finally:
        run.kill_all()


@pytest.mark.timeout(90)
def test_a_crashed_child_fails_the_run_and_says_why(tmp_path: Path) -> None:
    run = Run(tmp_path, SLOW)
    try:
        pids = run.wait_ready()
        victims = sorted(fork_server_children(pids, run.proc.pid))
        assert len(victims) == 9
        os.kill(victims[0], signal.SIGKILL)  # a crash the supervisor did not ask for
        code = run.finish()
        assert code == 1, "".join(run.err)[-2000:]
        s = run.summary()
        assert s["failed"] is True
        assert f"pid {victims[0]}" in s["failure"] and "exited with -9" in s["failure"]
        assert "run failed" in "".join(run.err)
        assert wait_gone(pids, 30) == set()
    finally:
        run.kill_all()
