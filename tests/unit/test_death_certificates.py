"""Death certificates (docs/navigate.md "Death certificates"): only a node its supervisor
stopped counts as dead, so a network partition that cuts a node's messages and its token is
no death, and no two nodes grant moves on one region."""

from __future__ import annotations

import queue
from pathlib import Path
from typing import Any

import pytest
from helpers_nav import simulate_text

from netguide.launch.deploy.skeleton import MissionDeployment
from netguide.nodes.failover import HEARTBEAT_BOUND, LiveNodes
from netguide.runtime.bounds import Bounds
from netguide.runtime.screen import ScreenedCall, ctl_check
from netguide.runtime.transport import Delivery, LivelinessEvent
from netguide.runtime.wire.messages import Down, MessageFactory

RUN = "r1"


def _live(certified: bool) -> tuple[LiveNodes, queue.Queue[LivelinessEvent]]:
    sink: queue.Queue[LivelinessEvent] = queue.Queue()
    for n in range(3):
        sink.put(LivelinessEvent(f"@ng/{RUN}/alive/node/{n}", True))
    return LiveNodes(sink, me="node/0", certified=certified), sink


@pytest.mark.parametrize("certified", [True, False])
def test_a_gone_silent_node_is_dead_only_once_certified(certified: bool) -> None:
    live, sink = _live(certified)
    live.take(0)
    sink.put(LivelinessEvent(f"@ng/{RUN}/alive/node/2", False))
    late = HEARTBEAT_BOUND + 1  # silent past the bound, its token gone
    live.take(late)
    assert live.dead == (frozenset() if certified else frozenset({2}))
    live.certify([2], late)
    live.take(late + 1)
    assert live.dead == frozenset({2})
    live.certify([], late + 9)  # dated past any cycle this process reached: forged
    live.take(late + 1)
    assert live.dead == frozenset({2})
    live.certify([], late - 1)  # an older word changes nothing
    live.take(late + 2)
    assert live.dead == frozenset({2})
    live.certify([], late + 2)  # resumed or restarted: no longer down, but not answering yet
    live.take(late + 3)
    assert live.dead == frozenset({2})
    live.heard(2, late + 3)  # it answers: alive
    live.take(late + 4)
    assert live.dead == frozenset()
    sink.put(LivelinessEvent(f"@ng/{RUN}/alive/node/1", False))
    live.take(late + 9)  # silent and its token gone, but not certified
    assert (1 in live.dead) is not certified


def test_an_adopter_may_grant_on_a_dead_nodes_vertices_only_with_that_cycles_certificate() -> None:
    from netguide.nodes.failsafe import Occupancy

    live, _ = _live(True)
    live.take(9)
    live.certify([2], 9)
    assert live.current(2, 9) and not live.current(1, 9)
    assert not live.current(2, 10)  # the word of cycle 10 has not come (lost, or withdrawn)
    live.certify([], 10)
    assert not live.current(2, 10)
    assert _live(False)[0].current(2, 10)  # without certificates nothing is fenced
    mem = Occupancy(frozenset({1, 2, 3}))
    mem.fenced = {3}
    assert mem.blocked() == {3}


def test_a_certificate_is_taken_from_the_orchestrator_only_and_within_bounds() -> None:
    got: list[Down] = []
    bounds = Bounds(vertices=10, robots=4, nodes=3, max_cycle=100, max_rounds=10)
    q = ScreenedCall(ctl_check(bounds), got.append)
    key = f"ng/{RUN}/ctl/down"
    orch = MessageFactory(RUN, "orchestrator/0")
    forger = MessageFactory(RUN, "node/1")
    q.put(Delivery(key, forger(Down, cycle=3, phase="ctl", nodes=[0]), 1))
    q.put(Delivery(key, orch(Down, cycle=3, phase="ctl", nodes=[7]), 1))
    q.put(Delivery(key, orch(Down, cycle=3, phase="ctl", nodes=[2]), 1))
    assert [m.nodes for m in got] == [[2]]
    assert q.rejected_snapshot() == {"spoofed": 1, "bound_node": 1}


#: found by the partition search of docs/navigate.md "Death certificates" (schedule 5): node 1
#: cut off from the others for cycles 0-6, its token and theirs lost both ways, as over a lost
#: link between two hosts' routers
PARTITION = """
seed: 1179
roadmap: {generator: grid, width: 8, height: 8, obstacles: 0.0}
sensors: {count: 6}
robots: {count: 11, scenario: random, on_arrival: stay}
planner: {max_iterations: 8}
runtime: {phase_timeout_ms: 300.0}
limits: {max_cycles: 25, stall_cycles: 15}
faults:
  - {kind: duplicate, links: "*", probability: 0.5454952704628424, phases: [candidates, check]}
  - {kind: reorder, links: "node/*->node/*", probability: 0.5539899544947036, cycles: [6, 23]}
  - kind: partition
    groups: [[node/1], [node/0, node/2, node/3, node/4, node/5]]
    cycles: [0, 6]
  - {kind: flap, target: node/1, observers: [node/0, node/2, node/3, node/4, node/5],
     cycles: [0, 6]}
""" + "".join(
    f"  - {{kind: flap, target: node/{n}, observers: [node/1], cycles: [0, 6]}}\n"
    for n in (0, 2, 3, 4, 5)
)


@pytest.mark.parametrize("certified", [True, False])
def test_a_real_partition_collides_without_the_certificates_only(
    tmp_path: Path, certified: bool
) -> None:
    _, res, check = simulate_text(tmp_path / "partition.yaml", PARTITION, certified=certified)
    assert res.faults is not None and res.faults["faults"]["partition"] > 0
    if certified:
        assert check.ok, check.describe()
    else:
        assert check.collisions > 0  # the certificates are what holds it


class _Sup:
    """A supervisor that only records: ``confirm``: whether a pause is seen to take."""

    def __init__(self, names: list[str], confirm: bool = True) -> None:
        self.live = set(names)
        self.confirm = confirm
        self.log: list[tuple[str, str]] = []

    def running(self) -> dict[str, int]:
        return {n: 1 for n in self.live}

    def kill(self, name: str) -> bool:
        self.log.append(("kill", name))
        self.live.discard(name)
        return True

    def wait_exit(self, name: str, timeout: float) -> int:
        return -9

    def pause(self, name: str) -> bool:
        self.log.append(("pause", name))
        return True

    def stopped(self, name: str) -> bool:
        return self.confirm

    def resume(self, name: str) -> bool:
        self.log.append(("resume", name))
        return True


class _Orch:
    def __init__(self) -> None:
        self.sent: list[tuple[int, list[int]]] = []

    def publish(self, key: str, msg: Down) -> None:
        assert key.endswith("/ctl/down")
        self.sent.append((msg.cycle, list(msg.nodes)))


def _deployment(faults: list[dict[str, object]], sup: _Sup) -> tuple[Any, _Orch]:
    from netguide.launch.navigation.deploy import Deployment
    from netguide.launch.navigation.nodefaults import OutageLog
    from netguide.runtime.faults import parse_faults

    dep: Any = object.__new__(Deployment)  # the fault handling alone, no processes
    MissionDeployment.__init__(dep, parse_faults(faults), Path("."), Path("."))
    dep.outages, dep.down, dep.sup, dep.orch = OutageLog(), None, sup, _Orch()
    dep.restarted = []
    dep.restart = lambda target, cycle: (sup.live.add(target), dep.restarted.append(cycle))
    dep.children = {"node/1": None}
    return dep, dep.orch


def test_the_orchestrator_certifies_only_confirmed_stops_and_withdraws_before_a_return() -> None:
    sup = _Sup(["node/0", "node/1"])
    dep, orch = _deployment(
        [
            {"kind": "pause", "target": "node/1", "cycles": [2, 3]},
            {"kind": "kill", "target": "node/1", "cycle": 6},
            {"kind": "restart", "target": "node/1", "cycle": 8},
        ],
        sup,
    )
    for c in range(10):
        dep.process_faults(c)
    assert (2, [1]) in orch.sent and (3, [1]) in orch.sent
    resumed = orch.sent.index((4, []))  # withdrawn in cycle 4, before the SIGCONT
    assert orch.sent[resumed - 1] == (3, [1])
    assert (6, [1]) in orch.sent and (7, [1]) in orch.sent
    assert (8, []) in orch.sent and dep.restarted == [8]
    assert orch.sent[-1] == (9, [])  # sent every cycle from the first stop on


def test_an_unconfirmed_pause_and_a_resume_after_a_kill_certify_nothing_wrong() -> None:
    sup = _Sup(["node/0", "node/1"], confirm=False)
    dep, orch = _deployment([{"kind": "pause", "target": "node/1", "cycles": [1, 2]}], sup)
    for c in range(4):
        dep.process_faults(c)
    assert orch.sent == []  # the stop was not seen: no certificate
    sup = _Sup(["node/0", "node/1"])
    dep, orch = _deployment(
        [
            {"kind": "pause", "target": "node/1", "cycles": [2, 6]},
            {"kind": "kill", "target": "node/1", "cycle": 4},
        ],
        sup,
    )
    for c in range(9):
        dep.process_faults(c)
    assert orch.sent[-1] == (8, [1])  # the resume of a dead node does not bring it back
