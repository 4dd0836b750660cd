"""A rogue on the deployment's router (docs/runtime.md, "Security"), as real processes.

One small deployment per security setting; the rogue acts once every process is ready,
before the first cycle (``Deployment.on_ready``), and the run must then write the very
trace ``netguide simulate`` writes without it, with no collision.

- ``security`` on (the default): an anonymous session, or a wrong password, is refused; with
  a robot's or a node's own credentials the rogue cannot put as anyone else (a node's inbox,
  another robot's report, an action as the owning node, ``ctl/tick``, ``ctl/stop``, another
  process's liveliness token): the router drops it, which a spy on the router's own session
  shows, while what the rogue may say in its own name gets through.
- ``security`` off: the out-of-range vertex, the cycle-10^9 tick and the two floods (10,000
  selections for coming cycles, 10,000 garbage payloads) are dropped and counted by the
  bounds and the bounded buffers alone.
"""

from __future__ import annotations

import os
import queue
import time
from pathlib import Path
from typing import Any

import pytest
from conftest import children_of

from netguide.launch.cli.run import simulate_to
from netguide.launch.config.model import Config, load_config
from netguide.launch.navigation.deploy import Deployment
from netguide.launch.navigation.simulate import build_network
from netguide.launch.scenarios import build_problem
from netguide.runtime.faults import parse_faults
from netguide.runtime.session import SessionSpec
from netguide.runtime.transport import Delivery
from netguide.runtime.wire.messages import (
    Action,
    Info,
    Report,
    RobotReport,
    SelectedMove,
    Selection,
    Stop,
    Tick,
    pack_reports,
)
from netguide.runtime.zenoh_transport import ZenohTransport

#: the issue's deployment: an 8x8 grid, 9 nodes, 16 robots; budgets that never cut
SMALL: dict[str, Any] = {
    "mission": "navigate",
    "seed": 3,
    "roadmap": {"generator": "grid", "width": 8, "height": 8},
    "sensors": {"count": 9},
    "robots": {"count": 16, "scenario": "random", "on_arrival": "stay"},
    "planner": {"budget_ms": 600000},
    "runtime": {"phase_timeout_ms": 120000},
}
OFF = {"auth": False, "acl": False}
#: how long the spy waits for the rogue's own (allowed) probes
SPY_S = 20.0
FAR = 10**9


def _cfg(security: dict[str, bool] | None = None) -> Config:
    data = dict(SMALL)
    if security is not None:
        data["security"] = security
    return load_config(None, [], None, defaults=data)


def _deployment(cfg: Config, out: Path) -> Deployment:
    problem = build_problem(cfg, None)
    network = build_network(cfg, problem)
    return Deployment(cfg, problem, network=network, faults=parse_faults(cfg.faults), out=out)


def _pair(d: Deployment) -> tuple[int, int, int]:
    """A node, one of its neighbours, and a node that is neither."""
    nb = d.network.neighbours
    dst = next(n for n in range(d.network.m) if 0 < len(nb[n]) < d.network.m - 1)
    friend = int(nb[dst][0])
    other = next(n for n in range(d.network.m) if n not in (dst, friend))
    return dst, friend, other


def _run_and_compare(dep: Deployment, cfg: Config, tmp: Path) -> dict[str, Any]:
    before = children_of(os.getpid())
    summary = dep.run()
    simulate_to(cfg, None, tmp / "sim")
    assert (tmp / "run" / "trace.jsonl").read_bytes() == (tmp / "sim" / "trace.jsonl").read_bytes()
    assert summary["collisions"] == 0
    assert not summary.get("failed")
    assert children_of(os.getpid()) <= before
    return summary


def _refused(spec: SessionSpec) -> bool:
    import zenoh

    try:
        session = spec.open()
    except zenoh.ZError:
        return True
    session.close()
    return False


class _Spy:
    """Everything the router forwards on the run's keys, as its own session sees it."""

    def __init__(self, d: Deployment) -> None:
        self.d = d
        self.q: queue.Queue[Delivery] = queue.Queue()
        self.expr = d.keys.everything_expr()
        d.orch.subscribe(self.expr, self.q)
        self.seen: list[Delivery] = []

    def until(self, keys: set[str]) -> None:
        """Take deliveries until every key of ``keys`` was seen (bounded)."""
        end = time.monotonic() + SPY_S
        while not keys <= {s.key for s in self.seen}:
            left = end - time.monotonic()
            assert left > 0, f"the rogue's own probes {sorted(keys)} never arrived"
            try:
                self.seen.append(self.q.get(timeout=left))
            except queue.Empty:
                continue

    def close(self) -> None:
        self.d.orch.unsubscribe(self.expr, self.q)


@pytest.mark.timeout(300)
def test_a_rogue_gets_nothing_in_and_cannot_speak_as_another(tmp_path: Path) -> None:
    cfg = _cfg()
    dep = _deployment(cfg, tmp_path / "run")
    outcome: dict[str, Any] = {}

    def rogue(d: Deployment) -> None:
        k, run = d.keys, d.run_id
        dst, friend, other = _pair(d)
        gate = d.gate
        assert gate is not None
        outcome["anonymous_refused"] = _refused(SessionSpec.from_dict(d.spec))
        wrong = {**gate.spec_for(d.spec, "robot/0"), "password": "not-it"}
        outcome["wrong_password_refused"] = _refused(SessionSpec.from_dict(wrong))
        spy = _Spy(d)
        forged: set[str] = set()
        probes: set[str] = set()
        with ZenohTransport.open(
            SessionSpec.from_dict(gate.spec_for(d.spec, "robot/3")), "robot/3", run
        ) as bot:
            empty = Info(run=run, cycle=0, phase="info", src=f"node/{friend}", reports=b"")
            for c in range(360):  # well-formed empty infos as a real neighbour
                bot.publish(k.inbox(dst, friend, "info"), empty.model_copy(update={"cycle": c}))
            forged.add(k.inbox(dst, friend, "info"))
            lie = Report(
                run=run, cycle=0, phase="report", src="robot/5", robot=5, vertex=0, prev=None,
                goal=1, status="active", start=0,
            )  # fmt: skip
            bot.publish(k.report(dst, 5), lie)
            forged.add(k.report(dst, 5))
            act = Action(run=run, cycle=0, phase="action", src=f"node/{dst}", robot=5, next=0)
            for _ in range(12):
                bot.publish(k.action(5, dst), act)
            forged.add(k.action(5, dst))
            bot.publish(k.ctl("tick"), Tick(run=run, cycle=FAR, phase="ctl", src="orchestrator/0"))
            bot.publish(k.ctl("stop"), Stop(run=run, cycle=0, phase="ctl", src="orchestrator/0"))
            forged |= {k.ctl("tick"), k.ctl("stop")}
            probe = k.peer(3, 3, "probe")  # a key in its own name: allowed
            bot.publish(probe, empty.model_copy(update={"src": "robot/3"}))
            probes.add(probe)
            spy.until(probes)
        with ZenohTransport.open(
            SessionSpec.from_dict(gate.spec_for(d.spec, f"node/{other}")), "rogue", run
        ) as node:
            sel = Selection(run=run, cycle=0, phase="select", src=f"node/{friend}")
            node.publish(k.inbox(dst, friend, "select"), sel)
            node.publish(k.action(5, friend), act.model_copy(update={"src": f"node/{friend}"}))
            node.publish(k.ctl("tick"), Tick(run=run, cycle=FAR, phase="ctl", src="orchestrator/0"))
            forged |= {k.inbox(dst, friend, "select"), k.action(5, friend)}
            # in its own name: held to the bounds and buffers like anyone's
            mate = int(d.network.neighbours[other][0])
            far = RobotReport(robot=0, vertex=10**6, prev=None, goal=1, status="active", start=0)
            own = Info(
                run=run, cycle=0, phase="info", src=f"node/{other}", reports=pack_reports([far])
            )
            node.publish(k.inbox(mate, other, "info"), own)
            _flood_selections(d, node, mate, other)
            probe = f"{k.prefix}/n/{other}/probe"
            node.publish(probe, sel.model_copy(update={"src": f"node/{other}"}))
            probes.add(probe)
            spy.until(probes)
        spy.close()
        # before the first cycle nobody else writes these keys: whatever the spy saw on
        # them would be the rogue's
        outcome["forwarded"] = sorted({s.key for s in spy.seen if s.key in forged})
        outcome["probes"] = sorted({s.key for s in spy.seen if s.key in probes})

    dep.on_ready = rogue
    dropped = _run_and_compare(dep, cfg, tmp_path)["dropped"]
    assert dropped.get("bound_vertex") == 1
    assert dropped["future"] + dropped["bound_cycle"] == 10_000
    assert "ctl_bound_cycle" not in dropped and "spoofed" not in dropped  # never got in
    assert outcome["anonymous_refused"] and outcome["wrong_password_refused"]
    assert outcome["forwarded"] == []
    assert len(outcome["probes"]) == 2


def _flood_selections(d: Deployment, bus: ZenohTransport, dst: int, friend: int) -> None:
    k, run = d.keys, d.run_id
    move = SelectedMove(robot=0, vertex=0, target=1)
    for c in range(1, 10_001):  # coming cycles, in a neighbour's name
        sel = Selection(run=run, cycle=c, phase="select", src=f"node/{friend}", moves=[move])
        bus.publish(k.inbox(dst, friend, "select"), sel)


@pytest.mark.timeout(300)
def test_bounds_and_buffers_hold_without_authentication(tmp_path: Path) -> None:
    cfg = _cfg(OFF)
    dep = _deployment(cfg, tmp_path / "run")
    aimed: dict[str, int] = {}

    def rogue(d: Deployment) -> None:
        k, run = d.keys, d.run_id
        dst, friend, _ = _pair(d)
        anon = SessionSpec.from_dict(d.spec)
        with ZenohTransport.open(anon, "rogue", run) as bus:
            far = RobotReport(robot=0, vertex=10**6, prev=None, goal=1, status="active", start=0)
            info = Info(
                run=run, cycle=0, phase="info", src=f"node/{friend}", reports=pack_reports([far])
            )
            bus.publish(k.inbox(dst, friend, "info"), info)
            bus.publish(k.ctl("tick"), Tick(run=run, cycle=FAR, phase="ctl", src="orchestrator/0"))
            _flood_selections(d, bus, dst, friend)
            for i in range(10_000):
                bus.publish_bytes(k.inbox(dst, friend, "select"), os.urandom(8 + i % 64))
            act = Action(run=run, cycle=0, phase="action", src="node/0", robot=99, next=0)
            bus.publish(k.action(0, 0), act)  # a robot id out of range
            aimed["dst"] = dst

    dep.on_ready = rogue
    summary = _run_and_compare(dep, cfg, tmp_path)
    dropped = summary["dropped"]
    assert dropped.get("bound_vertex") == 1
    assert dropped.get("ctl_bound_cycle") == len(dep.nodes)
    # the 10,000 selections of coming cycles never reach a collect: those past the run's
    # last cycle are out of bounds, the others beyond the next cycle
    assert dropped["future"] > 0 and dropped["bound_cycle"] > 0
    assert dropped["future"] + dropped["bound_cycle"] == 10_000
    garbage = sum(dropped.get(c, 0) for c in ("msgpack", "schema", "kind", "version"))
    assert garbage == 10_000
    assert dropped.get("foreign", 0) >= 1  # the robot counts what it drops
