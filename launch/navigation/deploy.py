"""``netguide run`` of a navigation: one process per sensor node and per robot over Zenoh.

The deployment (docs/runtime.md, "Navigation deployment") fills in the skeleton of
:mod:`netguide.launch.deploy.skeleton`: it shares the :class:`~netguide.nodes.world.World`, forks
the nodes, then the robots, waits for every robot's initial state, ticks cycles (``lockstep``)
or starts the clock (``realtime``), stops as ``simulate_navigation`` does, and writes the run
directory from the robots' own states and the nodes' metrics.
"""

from __future__ import annotations

import logging
import time
from collections.abc import Callable
from pathlib import Path
from typing import Any

from netguide.launch.config.model import Config
from netguide.launch.deploy.scale import READY_TIMEOUT_S
from netguide.launch.deploy.skeleton import Child, MissionDeployment
from netguide.launch.deploy.supervisor import ExitEvent
from netguide.launch.errors import RunFailed
from netguide.launch.navigation.engine import CycleRecord
from netguide.launch.navigation.inbox import Inbox, aggregate
from netguide.launch.navigation.monitor import Monitor
from netguide.launch.navigation.nodefaults import OutageLog
from netguide.launch.navigation.outputs import write_navigation
from netguide.launch.navigation.simulate import (
    NavResult,
    initial_robots,
    max_cycles,
    planner_params,
    terminal_progress,
)
from netguide.launch.output.account import summary_counts
from netguide.launch.output.profile_log import NodeLog
from netguide.launch.output.rundir import RunDir
from netguide.launch.progress import reporter
from netguide.launch.validate import PlanCheck
from netguide.nodes.network import SensorNetwork
from netguide.nodes.problem import Problem
from netguide.nodes.protocol import Status
from netguide.nodes.world import WORLD_KEY, World
from netguide.runtime.access import Security
from netguide.runtime.backoff import Backoff
from netguide.runtime.faults import FaultSpec, FaultyTransport, RestartFault, process_actions
from netguide.runtime.keys import parse_key
from netguide.runtime.transport import Delivery, LivelinessEvent
from netguide.runtime.wire.messages import (
    QUERY_WINDOW,
    Ack,
    Down,
    Heartbeat,
    Metrics,
    Query,
    Start,
    State,
)
from netguide.runtime.wire.messages import Tick as TickMsg

log = logging.getLogger(__name__)

NODE_TARGET = "netguide.nodes.shell:main"
ROBOT_TARGET = "netguide.robots.shell:main"
#: the longest the monitor asks for missing states after the last cycle (seconds), and how
#: many passes of asking for all of them in a row may bring nothing back before it stops
MEND_S = 10.0
MEND_IDLE = 2
PRELOAD: tuple[str, ...] = (
    "netguide.nodes.shell",
    "netguide.robots.shell",
    "netguide.nodes.planner",
    "netguide.launch.scenarios",
    "scipy.sparse.csgraph",
)


class Deployment(MissionDeployment):
    """One ``netguide run`` of a navigation (see the module docstring)."""

    #: what the fork server runs for a node and for a robot (``module:function``)
    node_target = NODE_TARGET
    robot_target = ROBOT_TARGET
    verbs: tuple[str, ...] = ("tick", "start", "stop", "query")
    preload: tuple[str, ...] = PRELOAD
    faulty_control = True

    def __init__(
        self,
        cfg: Config,
        problem: Problem,
        *,
        network: SensorNetwork,
        faults: list[FaultSpec],
        out: Path,
        logs: Path | None = None,
    ) -> None:
        super().__init__(faults, out, logs if logs is not None else out / "logs")
        self.cfg = cfg
        self.seed = cfg.seed
        self.security = Security(**cfg.security.model_dump())
        self.problem = problem
        self.network = network
        self.inbox = Inbox()
        self.outages = OutageLog()
        robots = initial_robots(problem)
        self.placed = {rb.robot: rb.status is Status.ACTIVE for rb in robots}
        self.initial: dict[int, list[int]] = {n: [] for n in range(network.m)}
        for rb in robots:
            self.initial[int(network.owner[rb.home_vertex])].append(rb.robot)
        self.monitor = Monitor(tuple(rb.robot for rb in robots))
        self.nodes = [f"node/{n}" for n in range(network.m)]
        self.robots = [f"robot/{rb.robot}" for rb in robots]
        self.pings = 0
        #: the realtime ``ctl/start`` (``None``: lockstep)
        self.start_msg: Start | None = None
        #: the nodes whose process this orchestrator stopped for sure (killed and gone, or
        #: paused): their death certificates, ``ctl/down`` (``None``: none stopped yet)
        self.down: set[int] | None = None
        self.records: list[CycleRecord] = []
        self.stuck = False
        self.loop_s = 0.0
        #: called once every process is ready, before the first cycle (tests inject here)
        self.on_ready: Callable[[Deployment], None] | None = None
        #: every node's metrics, cycle by cycle, for ``profile.csv``
        self.node_log = NodeLog(network.neighbours)

    # -- children --------------------------------------------------------------------------

    def shares(self) -> dict[str, Any]:
        return {WORLD_KEY: World(self.problem, self.network, planner_params(self.cfg))}

    def _base_cfg(self, ident: int) -> dict[str, Any]:
        return {
            "spec": self.spec,
            "run": self.run_id,
            "id": ident,
            "world": WORLD_KEY,
            "faults": list(self.cfg.faults),
            "seed": self.cfg.seed,
            "max_cycles": max_cycles(self.cfg, self.problem),
        }

    def node_cfg(self, n: int, initial: list[int] | None) -> dict[str, Any]:
        c = self._base_cfg(n)
        c["timing"] = {
            "phase_timeout_ms": self.cfg.runtime.phase_timeout_ms,
            "budget_ms": self.cfg.planner.budget_ms,
        }
        c["initial"] = initial
        return c

    def robot_cfg(self, r: int, resume: dict[str, Any] | None = None) -> dict[str, Any]:
        c = self._base_cfg(r)
        c["placed"] = self.placed[r]
        c["resume"] = resume
        return c

    def node(self, n: int, initial: list[int] | None) -> Child:
        return Child(f"node/{n}", self.node_target, self.node_cfg(n, initial))

    def robot(self, r: int, resume: dict[str, Any] | None = None) -> Child:
        return Child(f"robot/{r}", self.robot_target, self.robot_cfg(r, resume))

    def stages(self) -> list[list[Child]]:
        return [
            [self.node(n, self.initial[n]) for n in range(self.network.m)],
            [self.robot(r) for r in self.monitor.robots],
        ]

    def describe(self) -> str:
        return f"{len(self.nodes)} nodes, {len(self.robots)} robots"

    def after_ready(self) -> None:
        """Wait for every robot's initial state, asking the missing ones again with a bounded
        back-off (docs/runtime.md, "Loss-tolerant control")."""
        end = time.perf_counter() + self.ready_s
        backoff = Backoff()
        while self.monitor.initial_missing():
            if not self.pump(min(backoff.due(), end)):
                if time.perf_counter() >= end:
                    self.fail(
                        f"no initial state from robots {sorted(self.monitor.initial_missing())}"
                        f" within {self.ready_s:.0f} s"
                    )
                missing = sorted(self.monitor.initial_missing())
                self.orch.publish(
                    self.keys.ctl("query"),
                    self.make(Query, cycle=0, phase="ctl", robots=missing, init=True),
                )
                backoff.fired()
        self.monitor.open()
        if self.on_ready is not None:
            self.on_ready(self)

    # -- the queue -------------------------------------------------------------------------

    def handle(self, item: Any) -> None:
        ib = self.inbox
        if isinstance(item, Delivery):
            msg = item.msg
            ib.received[msg.kind] += 1
            if isinstance(msg, State):
                self.monitor.take(msg)
                if msg.phase != "init":
                    ib.started.add(msg.src)
            elif isinstance(msg, Ack):
                ib.accounts.take(msg.src, msg.account)
                if msg.robot not in ib.acks.setdefault(msg.cycle, set()):
                    ib.acks[msg.cycle].add(msg.robot)
                    ib.ack_t[msg.cycle] = time.perf_counter()
            elif isinstance(msg, Metrics):
                ib.accounts.take(msg.src, msg.account)
                if msg.phase != "final" and msg.src.startswith("node/"):
                    ib.metrics.setdefault(msg.cycle, {})[msg.src] = msg
                    ib.ticked.setdefault(msg.cycle, set()).add(msg.src)
                    ib.started.add(msg.src)
            elif isinstance(msg, Heartbeat):
                if msg.phase == "tick":
                    ib.ticked.setdefault(msg.cycle, set()).add(msg.src)
                elif msg.phase == "start":
                    ib.started.add(msg.src)
        elif isinstance(item, LivelinessEvent):
            try:
                name = parse_key(item.key).name
            except ValueError:
                return
            if name is None:
                return
            if item.alive:
                ib.alive.add(name)
            else:
                ib.alive.discard(name)
        elif isinstance(item, ExitEvent):
            ib.exits.append(
                {"name": item.name, "returncode": item.returncode, "expected": item.expected}
            )
            if not item.expected:
                self.fail(f"{item.name} (pid {item.pid}) exited with {item.returncode}")

    # -- faults ----------------------------------------------------------------------------

    def process_faults(self, cycle: int) -> None:
        for what, target in process_actions(self.faults, cycle):
            self.outages.fault(what, target, cycle)
        super().process_faults(cycle)
        if self.down is not None:  # every cycle from the first stop on: a lost one is replaced
            self._send_down(cycle)

    def stopped(self, target: str, cycle: int) -> None:
        """A node killed and seen to exit, or seen paused, is certified down until it is
        resumed or restarted (navigate.md "Death certificates")."""
        role, _, ident = target.partition("/")
        if role == "node":
            self.down = (self.down or set()) | {int(ident)}
            self._send_down(cycle)

    def starting(self, target: str, cycle: int) -> None:
        """The certificate is withdrawn before the node runs again."""
        role, _, ident = target.partition("/")
        if role == "node" and self.down is not None and int(ident) in self.down:
            self.down = self.down - {int(ident)}
            self._send_down(cycle)

    def _send_down(self, cycle: int) -> None:
        msg = self.make(Down, cycle=cycle, phase="ctl", nodes=sorted(self.down or ()))
        self.orch.publish(self.keys.ctl("down"), msg)

    def on_killed(self, target: str, cycle: int) -> None:
        if target.startswith("node/"):
            return  # its neighbours adopt its region (runtime.md "Failover")
        later = any(
            isinstance(f, RestartFault) and f.target == target and f.cycle > cycle
            for f in self.faults
        )
        if later:
            return
        role, _, ident = target.partition("/")
        if role == "robot" and ident.isdigit() and int(ident) in self.monitor.robots:
            self.monitor.lose(int(ident))  # an obstacle from now on (navigate.md "Robot faults")
            return
        self.fail(f"{target} was killed (fault kill at cycle {cycle})")

    def restart(self, target: str, cycle: int) -> None:
        sup = self.sup
        if sup is None:
            return
        if target in sup.running():
            sup.kill(target)
            if sup.wait_exit(target, 10.0) is None:
                self.fail(f"{target} did not exit for its restart")
        role, ident = target.split("/")
        self.inbox.alive.discard(target)
        if role == "node":
            self.spawn(self.node(int(ident), None))
        else:
            r = int(ident)
            self.spawn(self.robot(r, self.monitor.state_of(r)))
        self.wait_for(
            lambda: target in self.inbox.alive, f"{target} after its restart", READY_TIMEOUT_S
        )

    # -- running ---------------------------------------------------------------------------

    def cycles(self) -> None:
        try:
            self.stuck, self.loop_s = self._cycles(self.records)
            self.sample_memory()
            self._mend_gaps()
        finally:
            reporter().done()

    def _cycles(self, records: list[CycleRecord]) -> tuple[bool, float]:
        """Run cycles until done; returns (stuck, wall seconds of the loop)."""
        cfg, mon = self.cfg, self.monitor
        on_arrival = self.problem.on_arrival
        limit = max_cycles(cfg, self.problem)
        progress = terminal_progress(limit)
        realtime = cfg.runtime.cycle == "realtime"
        period = cfg.runtime.period_ms / 1000.0
        budget = (cfg.planner.budget_ms + 10 * cfg.runtime.phase_timeout_ms) / 1000.0
        still = 0
        stuck = False
        t_loop = time.perf_counter()
        epoch = 0.0
        if realtime:
            lead = 0.25
            epoch = time.perf_counter() + lead
            self.start_msg = self.make(
                Start,
                cycle=0,
                phase="ctl",
                epoch=time.time() + lead,
                period_ms=cfg.runtime.period_ms,
            )
            self.orch.publish(self.keys.ctl("start"), self.start_msg)
        for cycle in range(limit):
            if mon.finished(on_arrival):
                break
            self.process_faults(cycle)
            want_robots = mon.active()
            sup = self.sup
            running = sup.running() if sup is not None else {}
            want_nodes = {n for n in self.nodes if n in running}
            t0 = time.perf_counter()
            if realtime:
                t0 = epoch + cycle * period
                end = epoch + (cycle + 1.5) * period
            else:
                self.orch.publish(
                    self.keys.ctl("tick"),
                    self.make(TickMsg, cycle=cycle, phase="ctl", budget_ms=1000.0 * budget),
                )
                end = t0 + budget
                self._ask_gaps(cycle)
            ib = self.inbox
            self._await(cycle, want_robots, want_nodes, end=end, budget=budget)
            got = ib.metrics.pop(cycle, {})
            for m in got.values():
                self.pings += m.messages.get("ping", 0)
            if realtime:
                planning_ms = max((m.busy_ms for m in got.values()), default=0.0)
            else:
                last = ib.ack_t.pop(cycle, None)
                planning_ms = 1000.0 * ((last if last is not None else time.perf_counter()) - t0)
            ib.acks.pop(cycle, None)
            frame = mon.close(cycle)
            records.append(aggregate(got, planning_ms))
            self.node_log.add(cycle, got, planning_ms)
            self.outages.observe(cycle, [m.counts.get("adopting", 0) for m in got.values()])
            changed = frame != mon.frames[-2]
            still = 0 if changed else still + 1
            if progress is not None:
                progress(cycle + 1, mon.arrived(), len(mon.robots), planning_ms)
            if cycle == 2:
                self.sample_memory()
            if still >= cfg.limits.stall_cycles:
                stuck = True
                break
        else:
            stuck = not mon.finished(on_arrival)
        if not stuck and not mon.finished(on_arrival):
            stuck = True
        return stuck, time.perf_counter() - t_loop

    def _await(
        self, cycle: int, robots: set[int], nodes: set[str], *, end: float, budget: float
    ) -> None:
        """Handle what comes in until cycle ``cycle`` is in (every robot's state and, in
        lockstep, ack; every node's metrics) or ``end``; what is missing is asked for again
        with a bounded back-off, which starts over when the cycle ends at a first node and
        when it has ended at every node (docs/runtime.md, "Loss-tolerant control")."""
        ib, mon = self.inbox, self.monitor
        realtime = self.start_msg is not None
        backoff = Backoff()
        stage = 0
        while True:
            got = ib.metrics.get(cycle, {}).keys()
            robots_in = mon.has(cycle, robots) and (realtime or robots <= ib.acks.get(cycle, set()))
            if robots_in and nodes <= got:
                return
            now_stage = 2 if nodes <= got else int(bool(got))
            if now_stage != stage:
                stage = now_stage
                backoff.reset()
            if self.pump(min(backoff.due(), end)):
                continue
            if time.perf_counter() >= end:
                return
            self._repeat(cycle, robots, nodes, budget=budget)
            backoff.fired()

    def _repeat(self, cycle: int, robots: set[int], nodes: set[str], *, budget: float) -> None:
        """Send again what was not answered: the start (realtime), the tick to the nodes that
        did not answer it or (once the cycle ended somewhere) did not send their metrics, and,
        once every node is done, the query to the robots whose state or ack is missing."""
        ib, mon, k = self.inbox, self.monitor, self.keys
        if self.start_msg is not None:
            late = sorted(n for n in nodes | {f"robot/{r}" for r in robots} if n not in ib.started)
            if late:
                self.orch.publish(k.ctl("start"), self.make.again(self.start_msg))
            return
        got = ib.metrics.get(cycle, {}).keys()
        again = {n for n in nodes if n not in ib.ticked.get(cycle, set())}
        if got:
            again |= nodes - got
        if again:
            ids = sorted(int(n.split("/")[1]) for n in again)
            tick = self.make(
                TickMsg, cycle=cycle, phase="ctl", budget_ms=1000.0 * budget, nodes=ids
            )
            self.orch.publish(k.ctl("tick"), tick)
        if nodes <= got:
            acks = ib.acks.get(cycle, set())
            missing = sorted(r for r in robots if r not in acks or not mon.has(cycle, (r,)))
            if missing:
                self.orch.publish(
                    k.ctl("query"), self.make(Query, cycle=cycle, phase="ctl", robots=missing)
                )

    def _ask_gaps(self, cycle: int) -> int:
        """Ask again for the states of closed cycles still missing within the robots' window;
        returns how many cycles were asked for."""
        gaps = self.monitor.gaps(cycle - QUERY_WINDOW + 1)
        return self._ask(list(gaps.items()))

    def _ask(self, gaps: list[tuple[int, list[int]]]) -> int:
        for c, robots in gaps:
            q = self.make(Query, cycle=c, phase="ctl", robots=robots)
            self.orch.publish(self.keys.ctl("query"), q)
        return len(gaps)

    def _mend_gaps(self) -> None:
        """After the last cycle: ask for every missing state of the run (the robots keep
        their trail), at most :data:`QUERY_WINDOW` cycles a round (a robot's inbox holds
        64 messages from the orchestrator), going round the missing cycles with a bounded
        back-off, for at most :data:`MEND_S`, and no longer once :data:`MEND_IDLE` passes
        over all of them in a row brought no state back (a state that never will: a dead
        robot's, or one from before a robot's restart). What still misses then is
        ``unverified_states``."""
        mon = self.monitor
        end = time.perf_counter() + MEND_S
        backoff = Backoff()
        at, idle, late = 0, 0, mon.late
        while mon.incomplete() and time.perf_counter() < end and idle < MEND_IDLE:
            if self.pump(min(backoff.due(), end)):
                continue
            gaps = list(mon.gaps(0).items())
            if at >= len(gaps):  # a pass over every missing cycle is done
                at = 0
                idle = idle + 1 if mon.late == late else 0
                late = mon.late
            self._ask(gaps[at : at + QUERY_WINDOW])
            at += QUERY_WINDOW
            backoff.fired()

    def accounting(self) -> dict[str, Any]:
        """``faults``, ``faults_by_phase`` and ``dropped`` of the whole deployment."""
        accounts = self.inbox.accounts
        orch = self.orch
        if isinstance(orch, FaultyTransport):
            accounts.take("orchestrator/0", orch.account())
        drops = orch.stats.snapshot()["dropped"] if orch is not None else {}
        accounts.take("orchestrator/0", {f"dropped.{c}": n for c, n in drops.items()})
        return summary_counts(accounts, process_faults=self.applied)

    # -- the run directory -----------------------------------------------------------------

    def _blind_spots(self, check: PlanCheck) -> dict[str, int]:
        """Of the collisions and illegal moves the validator found, those that rest on a
        state that never came (docs/runtime.md "Loss-tolerant control"): counted in
        ``collisions`` and ``illegal_moves`` all the same."""
        coll, bad = self.monitor.unverified(check)
        return {"unverified_collisions": coll, "unverified_illegal_moves": bad}

    def write(self, wall_s: float) -> dict[str, Any]:
        records, stuck, loop_s = self.records, self.stuck, self.loop_s
        mon = self.monitor
        if not mon.frames:  # failed before the first frame
            mon.frames = [{r: None for r in mon.robots}]
        frames = mon.frames[: len(records) + 1]
        protocol = sum(sum(r.messages.values()) for r in records)
        ib = self.inbox
        control = dict(ib.received)
        result = NavResult(
            frames=frames,
            records=records,
            stuck=stuck or self.failure is not None,
            stuck_robots=mon.unfinished() if stuck else [],
            wall_s=wall_s,
            refused=mon.refused() if mon.last else 0,
            lost_robots=sorted(mon.lost),
        )
        extra: dict[str, Any] = {
            "runtime": {
                "cycle": self.cfg.runtime.cycle,
                "run_id": self.run_id,
                "nodes": len(self.nodes),
                "robots": len(self.robots),
            },
            "startup_s": self.startup_s,
            "cycles_wall_s": loop_s,
            "messages_per_s": protocol / loop_s if loop_s > 0 else 0.0,
            "received_by_orchestrator": control,
            "missing_states": mon.missing,
            "late_states": mon.late,
            "unverified_states": sum(len(rs) for rs in mon.gaps(0).values()),
            "repeated_states": mon.repeated,
            "process_exits": ib.exits,
            "failures": self.outages.summary(),
            **self.accounting(),
        }
        extra["pings"] = self.pings
        extra.update(self.memory)
        if self.failure is not None:
            extra["failed"] = True
            extra["failure"] = self.failure
        processes = self.processes or (2 + len(self.nodes) + len(self.robots))
        self.node_log.write(RunDir(self.out))
        summary = write_navigation(
            self.cfg,
            self.problem,
            network=self.network,
            result=result,
            out=self.out,
            processes=processes,
            extra=extra,
            blind=self._blind_spots,
        )
        if self.failure is not None:
            raise RunFailed(f"{self.failure} (run directory {self.out})")
        return summary
