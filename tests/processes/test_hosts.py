"""One deployment across three "hosts": Linux network namespaces made here, joined by a
bridge, a router in each (``netguide host --join`` in two of them, the orchestrator's in the
first), processes spread over them. The trace equals the one-process run's (lockstep, no
deadline cut), and every child is connected to its own namespace's router only.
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
from helpers_hosts import DIE_ENV, address, in_ns, namespaces, namespaces_unavailable, pids_in

from netguide.launch.cli.run import simulate_to
from netguide.launch.config.model import load_config

pytestmark = pytest.mark.timeout(240)

HELPER = str(Path(__file__).resolve().parent.parent / "helpers_hosts.py")
PORT = 7447
SECRET = "hosts-test-password"
NO_CUT = {"planner": {"budget_ms": 600000}, "runtime": {"phase_timeout_ms": 120000}}
SMALL: dict[str, Any] = {
    "mission": "navigate",
    "seed": 5,
    "roadmap": {"generator": "grid", "width": 8, "height": 8},
    "sensors": {"count": 9},
    "robots": {"count": 16, "scenario": "boundary", "on_arrival": "exit", "entry": "queue"},
    **NO_CUT,
}


@pytest.fixture(scope="module")
def can_make_namespaces() -> None:
    why = namespaces_unavailable()
    if why is not None:
        pytest.skip(f"network namespaces cannot be made here: {why}")


def hosts_section(proto: str, count: int) -> list[dict[str, str]]:
    return [{"name": f"h{i}", "endpoint": f"{proto}/{address(i)}:{PORT}"} for i in range(count)]


def run_across(
    tmp: Path,
    data: dict[str, Any],
    names: list[str],
    *,
    proto: str = "tcp",
    timeout: float = 200,
    env: dict[str, str] | None = None,
    expect: int = 0,
) -> tuple[dict[str, Any], list[int]]:
    """Start ``netguide host`` in every namespace but the first, drive the run in the first;
    return the driver's result and the hosts' exit codes. Every process started here is
    ended in the ``finally``."""
    cfg = tmp / "config.yaml"
    cfg.write_text(yaml.safe_dump({**data, "hosts": hosts_section(proto, len(names))}))
    env = {**os.environ, **(env or {}), "NETGUIDE_HOST_SECRET": SECRET}
    join = f"{proto}/{address(0)}:{PORT}"
    started: list[subprocess.Popen[bytes]] = []
    try:
        for i, ns in enumerate(names[1:], start=1):
            cmd = [sys.executable, "-m", "netguide.launch.cli.main", "host", "--join", join]
            cmd += ["--name", f"h{i}", "--logs", str(tmp / f"h{i}-logs"), "--wait", "120"]
            log = (tmp / f"h{i}.log").open("wb")
            started.append(
                subprocess.Popen(
                    in_ns(ns, *cmd), env=env, stdout=log, stderr=log, start_new_session=True
                )
            )
        result = tmp / "result.json"
        drive = in_ns(names[0], sys.executable, HELPER, str(cfg), str(tmp / "run"), str(result))
        with (tmp / "driver.log").open("wb") as out:
            code = subprocess.run(
                drive, env=env, stdout=out, stderr=out, timeout=timeout
            ).returncode
        assert code == expect, (tmp / "driver.log").read_text()[-2000:]
        codes = [p.wait(timeout=60) for p in started]
        return (json.loads(result.read_text()) if result.exists() else {}), codes
    finally:
        for p in started:
            if p.poll() is None:
                os.killpg(p.pid, signal.SIGKILL)
                p.wait(timeout=30)


def test_three_namespaces_give_the_one_host_trace(
    tmp_path: Path, can_make_namespaces: None
) -> None:
    with namespaces(3) as names:
        result, codes = run_across(tmp_path, SMALL, names)
        left = {ns: pids_in(ns) for ns in names}
    assert codes == [0, 0], "every host ends once the run has stopped"
    assert left == {ns: [] for ns in names}, "nothing is left behind in any namespace"
    simulate_to(load_config(None, defaults=SMALL), None, tmp_path / "sim")
    run_trace = (tmp_path / "run" / "trace.jsonl").read_text()
    assert run_trace == (tmp_path / "sim" / "trace.jsonl").read_text()

    children = result["children"]
    orchestrator_ns = children.pop("orchestrator")["netns"]
    by_host: dict[str, set[int]] = {}
    for name, c in children.items():
        by_host.setdefault(c["host"], set()).add(c["netns"])
        router = "127.0.0.1:" if c["host"] == "h0" else f"{address(int(c['host'][1:]))}:{PORT}"
        assert c["peers"], f"{name} has no connection"
        assert all(p.startswith(router) for p in c["peers"]), (name, c["peers"], router)
    assert set(by_host) == {"h0", "h1", "h2"}, "every host runs processes"
    assert by_host["h0"] == {orchestrator_ns}
    spaces = [next(iter(v)) for v in by_host.values() if len(v) == 1]
    assert len(spaces) == 3 and len(set(spaces)) == 3, "one namespace per host"


def test_hosts_end_their_children_when_the_orchestrator_is_killed(
    tmp_path: Path, can_make_namespaces: None
) -> None:
    tiny = {**SMALL, "sensors": {"count": 4}, "robots": {**SMALL["robots"], "count": 6}}
    with namespaces(3) as names:
        _, codes = run_across(tmp_path, tiny, names, env={DIE_ENV: "1"}, expect=-signal.SIGKILL)
        left = {ns: pids_in(ns) for ns in names}
    assert codes == [1, 1], "each host saw the orchestrator go and ended its children"
    assert left == {ns: [] for ns in names}, "nothing is left behind in any namespace"
