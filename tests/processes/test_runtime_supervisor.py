"""Real multi-process deployments through the fork server: readiness from liveliness tokens,
exit events, escalation, and no process left behind (checked in /proc)."""

from __future__ import annotations

import json
import os
import queue
import signal
import subprocess
import sys
import textwrap
import threading
from pathlib import Path
from typing import Any

import pytest
from conftest import running, wait_gone

from netguide.launch.deploy.supervisor import ChildExited, ExitEvent, Supervisor
from netguide.runtime.keys import Keys
from netguide.runtime.session import Router, SessionSpec
from netguide.runtime.wire.messages import Heartbeat, MessageFactory, Stop, Tick
from netguide.runtime.zenoh_transport import ZenohTransport

HERE = str(Path(__file__).parent)
PROBE = "netguide.runtime.probe:probe"


# -- child targets (module level: the fork server imports this module) -----------------------


def crash(cfg: Any) -> None:
    raise RuntimeError("this child crashes on purpose")


def stubborn(cfg: dict[str, Any]) -> None:
    """Ignores SIGINT and SIGTERM; says so with a liveliness token; needs SIGKILL."""
    signal.signal(signal.SIGINT, signal.SIG_IGN)
    signal.signal(signal.SIGTERM, signal.SIG_IGN)
    t = ZenohTransport.open(SessionSpec.from_dict(cfg["spec"]), "stubborn/0")
    t.declare_token(Keys(cfg["run"]).alive("stubborn", 0))
    threading.Event().wait()


# -- helpers ---------------------------------------------------------------------------------


def probe_cfg(router: Router, run: str, i: int) -> dict[str, Any]:
    return {"spec": router.client_spec().to_dict(), "run": run, "role": "probe", "id": i}


class Deployment:
    def __init__(self, router: Router, run: str, **kw: Any) -> None:
        self.keys = Keys(run)
        self.run = run
        self.router = router
        self.orch = ZenohTransport.on_router(router, "orchestrator/0", run)
        self.inbox: queue.Queue[Any] = queue.Queue()
        self.orch.subscribe_liveliness(self.keys.alive_expr(), self.inbox)
        self.metrics = self.orch.subscribe(self.keys.metrics_expr())
        self.sup = Supervisor(sys_path=[HERE], **kw).start()
        self.sup.watch_exits(self.inbox)
        self.make = MessageFactory(run, "orchestrator/0")

    def spawn_probes(self, n: int) -> None:
        for i in range(n):
            self.sup.spawn(f"probe/{i}", PROBE, probe_cfg(self.router, self.run, i))
        self.sup.wait_ready(self.inbox, {self.keys.alive("probe", i) for i in range(n)}, 60)

    def tick(self, cycle: int, n: int) -> set[str]:
        self.orch.publish(self.keys.ctl("tick"), self.make(Tick, cycle=cycle, phase="ctl"))
        got = [self.metrics.get(timeout=30).msg for _ in range(n)]
        assert all(isinstance(m, Heartbeat) and m.cycle == cycle for m in got)
        return {m.src for m in got}

    def all_pids(self) -> set[int]:
        return set(self.sup.pids().values()) | {self.sup.server_pid or 0}

    def close(self) -> None:
        self.sup.shutdown()
        self.orch.close()


# -- tests -----------------------------------------------------------------------------------


@pytest.mark.timeout(60)
def test_twenty_probes_start_answer_and_stop_cleanly(router: Router) -> None:
    dep = Deployment(router, "s20")
    try:
        dep.spawn_probes(20)
        assert dep.tick(1, 20) == {f"probe/{i}" for i in range(20)}
        assert dep.tick(2, 20) == {f"probe/{i}" for i in range(20)}
        pids = dep.all_pids()
        assert len(running(pids)) == 21
        dep.orch.publish(dep.keys.ctl("stop"), dep.make(Stop, cycle=2, phase="ctl"))
        codes = {f"probe/{i}": dep.sup.wait_exit(f"probe/{i}", 30) for i in range(20)}
        assert set(codes.values()) == {0}
        events = [dep.sup.events.get(timeout=10) for _ in range(20)]
        assert all(isinstance(e, ExitEvent) and e.returncode == 0 for e in events)
    finally:
        dep.close()
    assert wait_gone(pids, 30) == set()


@pytest.mark.timeout(60)
def test_a_crashed_child_is_reported_and_nothing_is_left(router: Router) -> None:
    dep = Deployment(router, "crash")
    try:
        dep.spawn_probes(3)
        dep.sup.spawn("crash/0", crash, None)
        with pytest.raises(ChildExited) as info:
            dep.sup.wait_ready(dep.inbox, {dep.keys.alive("crash", 0)}, 30)
        assert info.value.event.name == "crash/0" and info.value.event.returncode == 1
        assert not info.value.event.expected
        assert dep.sup.running().keys() == {"probe/0", "probe/1", "probe/2"}
        pids = dep.all_pids()
    finally:
        codes = dep.sup.shutdown()
        dep.orch.close()
    assert codes["crash/0"] == 1 and codes["probe/0"] == 130  # SIGINT ended the probes
    assert wait_gone(pids, 30) == set()


@pytest.mark.timeout(60)
def test_escalation_reaches_sigkill_for_a_stubborn_child(router: Router) -> None:
    dep = Deployment(router, "esc", sigint_timeout=0.3, sigterm_timeout=0.3)
    try:
        dep.spawn_probes(1)
        dep.sup.spawn(
            "stubborn/0", stubborn, {"spec": router.client_spec().to_dict(), "run": "esc"}
        )
        dep.sup.wait_ready(dep.inbox, {dep.keys.alive("stubborn", 0)}, 30)
        pids = dep.all_pids()
    finally:
        codes = dep.sup.shutdown()
        dep.orch.close()
    assert codes == {"probe/0": 130, "stubborn/0": -signal.SIGKILL}
    assert wait_gone(pids, 30) == set()


@pytest.mark.timeout(60)
def test_kill_and_restart_hooks(router: Router) -> None:
    dep = Deployment(router, "hooks")
    try:
        dep.spawn_probes(2)
        old = dep.sup.pids()["probe/1"]
        assert dep.sup.pause("probe/1") and dep.sup.resume("probe/1")
        assert dep.sup.kill("probe/0")
        assert dep.sup.wait_exit("probe/0", 30) == -signal.SIGKILL
        ev = dep.inbox.get(timeout=30)
        while not isinstance(ev, ExitEvent):
            ev = dep.inbox.get(timeout=30)
        assert ev.name == "probe/0" and ev.expected
        new = dep.sup.restart("probe/1")
        assert new != old and wait_gone([old], 30) == set()
        dep.sup.wait_ready(dep.inbox, {dep.keys.alive("probe", 1)}, 30)
        assert dep.tick(5, 1) == {"probe/1"}
        pids = dep.all_pids() | {old}
    finally:
        dep.close()
    assert wait_gone(pids, 30) == set()


@pytest.mark.timeout(90)
def test_two_deployments_at_once_do_not_mix() -> None:
    with Router() as r1, Router() as r2:
        d1, d2 = Deployment(r1, "twin"), Deployment(r2, "twin")  # same run id on purpose
        try:
            d1.spawn_probes(3)
            d2.spawn_probes(4)
            assert d1.tick(1, 3) == {"probe/0", "probe/1", "probe/2"}
            assert d2.tick(2, 4) == {f"probe/{i}" for i in range(4)}  # none of cycle 1
            assert d1.tick(3, 3) == {"probe/0", "probe/1", "probe/2"}
            assert d1.metrics.empty() and d2.metrics.empty()
            pids = d1.all_pids() | d2.all_pids()
        finally:
            d1.close()
            d2.close()
    assert wait_gone(pids, 30) == set()


ORCHESTRATOR = textwrap.dedent(
    """
    import json, queue, sys
    from netguide.launch.deploy.supervisor import Supervisor
    from netguide.runtime.keys import Keys
    from netguide.runtime.session import Router
    from netguide.runtime.zenoh_transport import ZenohTransport

    run, n = sys.argv[1], int(sys.argv[2])
    keys = Keys(run)
    with Router() as router:
        orch = ZenohTransport.on_router(router, "orchestrator/0", run)
        inbox = queue.Queue()
        orch.subscribe_liveliness(keys.alive_expr(), inbox)
        with Supervisor() as sup:
            sup.watch_exits(inbox)
            for i in range(n):
                cfg = {"spec": router.client_spec().to_dict(), "run": run, "role": "probe", "id": i}
                sup.spawn(f"probe/{i}", "netguide.runtime.probe:probe", cfg)
            sup.wait_ready(inbox, {keys.alive("probe", i) for i in range(n)}, 60)
            pids = [sup.server_pid, *sup.pids().values()]
            print(json.dumps(pids), flush=True)
            sup.events.get()  # until interrupted
    """
)


def start_orchestrator(tmp_path: Path, run: str, n: int) -> tuple[subprocess.Popen[str], set[int]]:
    script = tmp_path / "orchestrator.py"
    script.write_text(ORCHESTRATOR)
    proc = subprocess.Popen(
        [sys.executable, str(script), run, str(n)],
        stdout=subprocess.PIPE,
        text=True,
        cwd=tmp_path,
    )
    lines: queue.Queue[str] = queue.Queue()
    assert proc.stdout is not None
    threading.Thread(target=lambda: lines.put(proc.stdout.readline()), daemon=True).start()
    try:
        pids = set(json.loads(lines.get(timeout=60)))
    except BaseException:
        proc.kill()
        proc.wait()
        raise
    assert len(pids) == n + 1 and len(running(pids)) == n + 1
    return proc, pids


@pytest.mark.timeout(60)
def test_ctrl_c_of_the_orchestrator_leaves_nothing(tmp_path: Path) -> None:
    proc, pids = start_orchestrator(tmp_path, "ctrlc", 6)
    try:
        proc.send_signal(signal.SIGINT)
        proc.wait(timeout=30)
    finally:
        if proc.poll() is None:  # it ignored Ctrl-C: end it (its children die with it)
            proc.kill()
            proc.wait()
    assert proc.returncode != 0  # KeyboardInterrupt
    assert wait_gone(pids | {proc.pid}, 30) == set()


@pytest.mark.timeout(60)
def test_sigkill_of_the_orchestrator_leaves_nothing(tmp_path: Path) -> None:
    proc, pids = start_orchestrator(tmp_path, "sigkill", 6)
    os.kill(proc.pid, signal.SIGKILL)
    proc.wait(timeout=30)
    assert proc.returncode == -signal.SIGKILL
    assert wait_gone(pids, 30) == set()


def test_targets_must_be_module_level() -> None:
    from netguide.launch.deploy.supervisor import target_name

    assert target_name(crash) == f"{crash.__module__}:crash"
    with pytest.raises(ValueError):
        target_name(lambda cfg: None)
