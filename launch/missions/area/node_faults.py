"""The area patrol orchestrator's handling of node faults under ``netguide run``
(docs/area-patrol.md, "Node faults"): kills, pauses and restarts of nodes at patrol cycles,
the ticks that name the nodes out, the re-tick when a node stays silent, and a restarted
node's catch-up (``PatrolHistory``) before it takes its region back.
"""

from __future__ import annotations

import time
from collections import Counter
from typing import Any

from netguide.launch.deploy.scale import READY_TIMEOUT_S
from netguide.launch.missions.area.outages import SILENT_S, Outages
from netguide.launch.navigation.deploy import Deployment
from netguide.runtime.faults import FaultSpec, process_actions
from netguide.runtime.wire.area import Disturbance, PatrolHistory, PatrolTick

#: wall seconds a patrol cycle may take before the run fails
CYCLE_TIMEOUT_S = 60.0


class NodeFaults(Deployment):
    """The node-fault half of the area patrol's deployment (see the module docstring)."""

    node_faults: list[FaultSpec]
    nodes_out: Outages
    report_rounds: Counter[tuple[int, str]]
    patrol_acks: dict[int, set[int]]
    ready_from: set[str]
    ready: list[float]
    #: every disturbance the nodes detected, in the order they were reported
    known: list[Disturbance]
    #: a node spawned now is restarted in the patrol (no transit)
    patrol_only: bool

    def node_cfg(self, n: int, initial: list[int] | None) -> dict[str, Any]:
        c = super().node_cfg(n, initial)
        c["patrol_only"] = self.patrol_only
        return c

    def node_faults_at(self, n: int, prev: float) -> None:
        """Kill, pause, resume or restart the nodes whose fault falls at patrol cycle ``n``
        (``prev``: when cycle ``n - 1`` was ticked); a killed node is out once its token is
        gone, a restarted one is back once it has the patrol's history."""
        sup = self.sup
        for action, target in process_actions(self.node_faults, n):
            node = int(target.split("/")[1])
            if action == "restart":
                self._restart(node, n, prev)
            elif sup is None or target not in sup.running():
                continue
            elif action == "kill":
                if self.end_process(target):
                    self.nodes_out.killed(node, n)
            elif action == "pause":
                self.applied[action] += 1
                sup.pause(target)
                self.nodes_out.paused[node] = n
            else:
                self.applied[action] += 1
                sup.resume(target)

    def _restart(self, node: int, n: int, prev: float) -> None:
        target = f"node/{node}"
        if self.end_process(target):  # a restart of a running node kills it first
            self.nodes_out.killed(node, n)
        self.applied["restart"] += 1
        self.ready_from.discard(target)
        self.inbox.alive.discard(target)
        self.patrol_only = True
        try:
            self.spawn(self.node(node, None))
        finally:
            self.patrol_only = False
        self.wait_for(
            lambda: target in self.inbox.alive and target in self.ready_from,
            f"{target}'s patrol readiness after its restart",
            READY_TIMEOUT_S,
        )
        history = self.make(
            PatrolHistory,
            cycle=max(0, n - 1),
            phase="ctl",
            node=node,
            ready=self.ready,
            disturbances=self.known,
            prev=prev,
        )
        self.orch.publish(self.keys.ctl("patrol"), history)
        self.nodes_out.back(node, n)

    def answers(self, n: int, now: float, want: set[int]) -> None:
        """Tick cycle ``n`` and wait for the robots ``want`` and a report of every live node
        to each tick; a node silent past ``SILENT_S`` is out and the cycle is ticked again
        without it."""
        keys, rounds = self.keys, 0

        def complete() -> bool:
            return want <= self.patrol_acks.get(n, set()) and all(
                self.report_rounds[(n, m)] >= rounds for m in self.live_nodes()
            )

        while True:
            rounds += 1
            down = sorted(self.nodes_out.down)
            gone = sorted(int(r.split("/")[1]) for r in self.robots if r not in self.inbox.alive)
            tick = self.make(PatrolTick, cycle=n, phase="ctl", time=now, down=down, gone=gone)
            self.orch.publish(keys.ctl("patrol"), tick)
            began = time.perf_counter()
            end = began + SILENT_S
            while not complete() and self.pump(end):
                pass
            if complete():
                return
            silent = [m for m in self.live_nodes() if self.report_rounds[(n, m)] < rounds]
            if not silent:
                break
            for m in silent:
                self.nodes_out.silent(int(m.split("/")[1]), n, time.perf_counter() - began)
        end = time.perf_counter() + CYCLE_TIMEOUT_S
        while not complete():
            if not self.pump(end):
                robots = sorted(want - self.patrol_acks.get(n, set()))
                nodes = sorted(m for m in self.live_nodes() if self.report_rounds[(n, m)] < rounds)
                self.fail(
                    f"patrol cycle {n}'s answers did not come within {CYCLE_TIMEOUT_S:.0f} s "
                    f"(robots {robots}, nodes {nodes})"
                )

    def live_nodes(self) -> set[str]:
        return {m for m in self.nodes if int(m.split("/")[1]) not in self.nodes_out.down}

    def end_process(self, name: str) -> bool:
        """SIGKILL ``name`` and wait until its token is gone; False if it was not running."""
        sup = self.sup
        if sup is None or name not in sup.running():
            return False
        sup.kill(name)
        self.applied["kill"] += 1
        self.wait_for(lambda: name not in self.inbox.alive, f"the end of {name}", 30.0)
        return True
