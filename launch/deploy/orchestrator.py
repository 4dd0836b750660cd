"""``netguide run``: a navigation deployment as real OS processes over Zenoh (runtime.md).

:func:`run_deployment` builds the problem and the sensor network once, then:

1. opens the deployment's router in this process (``tcp/127.0.0.1:<free port>``, scouting
   off) and subscribes to liveliness tokens, robot states and metrics;
2. starts the fork server (:class:`~netguide.launch.deploy.supervisor.Supervisor`), shares the world
   with it (so every child inherits the same roadmap, network and parameters), forks one
   process per sensor node, waits for their tokens, then one per robot and waits for theirs
   and for every robot's initial state: readiness is observed, never slept for;
3. runs cycles. ``lockstep``: tick cycle ``c``; the next tick comes when every robot on the
   roadmap has acknowledged its action and every node has sent its metrics, or when the
   cycle budget (``planner.budget_ms + 8 * runtime.phase_timeout_ms``) ran out.
   ``realtime``: one ``ctl/start`` with an epoch and ``runtime.period_ms``; every process
   keeps time itself and the orchestrator only watches. It stops exactly as
   ``simulate_navigation`` does: all arrived, ``limits.stall_cycles`` cycles without any
   robot moving (stuck), or the cycle limit;
4. writes the run directory (``write_navigation``) from the :class:`~netguide.launch.missions.navigate.monitor.Monitor`'s
   frames, which come only from the robots' own state messages, and the per-cycle metrics of
   the nodes aggregated into ``CycleRecord``s: ``planning_ms`` is the wall time from the tick to
   the last robot's acknowledgement as seen here, ``phase_ms`` the maximum over nodes of each
   phase's wall time (waiting included), messages and bytes the sums over nodes.

Supervision: a child that exits unexpectedly fails the run (exit status 1, the reason in
``summary.json``); so does a ``kill`` fault with no later ``restart`` of that process.
Ctrl-C and every other way out go through the supervisor's SIGINT -> SIGTERM -> SIGKILL
shutdown, and the children die with the orchestrator even if it is SIGKILLed.

Memory figures: ``pss_total_mib`` (proportional set size: pages shared after the fork split
among the processes sharing them; the honest total) and ``rss_total_mib`` (counts every
shared page once per process, so it overstates), both over every process of the deployment,
this one included, sampled at the end of cycle 2 and before stopping (the larger).
"""

from __future__ import annotations

import contextlib
import logging
import os
import queue
import secrets
import sys
import time
from collections import Counter
from collections.abc import Callable, Iterator, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from netguide.launch.bench.runtime import memory_kib
from netguide.launch.config.model import Config
from netguide.launch.deploy.supervisor import ChildExited, ExitEvent, NotReady, Supervisor
from netguide.launch.errors import InputError, RunFailed
from netguide.launch.missions.navigate.engine import CycleRecord
from netguide.launch.missions.navigate.monitor import Monitor
from netguide.launch.missions.navigate.outputs import write_navigation
from netguide.launch.missions.navigate.simulate import (
    NavResult,
    build_network,
    initial_robots,
    max_cycles,
    planner_params,
    terminal_progress,
)
from netguide.launch.scenarios import Problem, build_problem
from netguide.nodes.network import SensorNetwork
from netguide.nodes.protocol import PHASES, Status
from netguide.runtime.faults import FaultSpec, RestartFault, parse_faults, process_actions
from netguide.runtime.keys import Keys, parse_key
from netguide.runtime.session import Router
from netguide.runtime.transport import Delivery, LivelinessEvent
from netguide.runtime.wire.messages import (
    Ack,
    Heartbeat,
    MessageFactory,
    Metrics,
    Start,
    State,
    Stop,
)
from netguide.runtime.wire.messages import Tick as TickMsg
from netguide.runtime.world import WORLD_KEY, World

log = logging.getLogger(__name__)

NODE_TARGET = "netguide.nodes.shell:main"
ROBOT_TARGET = "netguide.robots.shell:main"
PRELOAD = (
    "netguide.nodes.shell",
    "netguide.robots.shell",
    "netguide.nodes.planner",
    "netguide.launch.scenarios",
    "scipy.sparse.csgraph",
)
READY_TIMEOUT_S = 120.0
STOP_TIMEOUT_S = 15.0


class _Failed(Exception):
    """The run cannot go on (a crashed child, a process that never became ready)."""


def pump(q: queue.Queue[Any], until: float, handle: Callable[[Any], None]) -> bool:
    """Hand one item of ``q`` to ``handle``, waiting until ``until`` (perf_counter); False
    when nothing came in time."""
    left = until - time.perf_counter()
    if left <= 0:
        return False
    try:
        item = q.get(timeout=left)
    except queue.Empty:
        return False
    handle(item)
    return True


@dataclass
class _Inbox:
    acks: dict[int, set[int]] = field(default_factory=dict)
    ack_t: dict[int, float] = field(default_factory=dict)
    metrics: dict[int, dict[str, Metrics]] = field(default_factory=dict)
    alive: set[str] = field(default_factory=set)
    received: Counter[str] = field(default_factory=Counter)
    exits: list[dict[str, Any]] = field(default_factory=list)


def _aggregate(metrics: dict[str, Metrics], planning_ms: float) -> CycleRecord:
    rec = CycleRecord()
    rec.planning_ms = planning_ms
    for m in metrics.values():
        for ph in PHASES:
            rec.phase_ms[ph] = max(rec.phase_ms[ph], m.phase_ms.get(ph, 0.0))
            rec.messages[ph] += m.messages.get(ph, 0)
            rec.bytes[ph] += m.bytes.get(ph, 0)
        rec.iterations = max(rec.iterations, m.iterations)
        rec.converged = rec.converged and m.converged
        rec.settled = rec.settled and m.settled
        rec.enforcements += m.counts.get("enforcements", 0)
        rec.accelerations += m.counts.get("accelerations", 0)
        rec.candidates += m.counts.get("candidates", 0)
        rec.edges += m.counts.get("edges", 0)
        rec.deadline_misses += sum(m.deadline_misses.values())
    return rec


@contextlib.contextmanager
def control_session(
    run_id: str,
    keys: Keys,
    q: queue.Queue[Any],
    ready_q: queue.Queue[Any],
    verbs: Sequence[str],
    alive_role: str | None = None,
) -> Iterator[tuple[dict[str, Any], Any]]:
    """The deployment's router on 127.0.0.1 and the orchestrator's session on it: liveliness
    tokens (of ``alive_role``, or every role) to ``ready_q`` (with history) and ``q``, robot
    states and metrics to ``q``, a publisher for each ``ctl/<verb>``. Yields the clients'
    session spec and the orchestrator's transport; both are closed on the way out."""
    with Router() as router:
        spec = router.client_spec().to_dict()
        orch = router.transport("orchestrator/0", run_id)
        try:
            orch.subscribe_liveliness(keys.alive_expr(alive_role), ready_q)
            orch.subscribe_liveliness(keys.alive_expr(alive_role), q, history=False)
            orch.subscribe(keys.state_expr(), q)
            orch.subscribe(keys.metrics_expr(), q)
            for verb in verbs:
                orch.declare_publisher(keys.ctl(verb))
            yield spec, orch
        finally:
            orch.close()


def stop_children(
    orch: Any, keys: Keys, make: MessageFactory, sup: Supervisor, verbs: Sequence[str] = ("stop",)
) -> None:
    """Publish ``Stop`` on each ``ctl/<verb>`` and wait (up to ``STOP_TIMEOUT_S`` in all) for
    the children to exit; the supervisor's shutdown deals with any that do not."""
    for verb in verbs:
        orch.publish(keys.ctl(verb), make(Stop, cycle=0, phase="ctl"))
    end = time.monotonic() + STOP_TIMEOUT_S
    for name in list(sup.running()):
        if sup.wait_exit(name, max(0.0, end - time.monotonic())) is None:
            break


def tidy_logs(logs: Path) -> None:
    """Remove the empty child logs, and the folder if nothing is left in it."""
    if not logs.is_dir():
        return
    for f in logs.iterdir():
        if f.is_file() and f.stat().st_size == 0:
            f.unlink()
    if not any(logs.iterdir()):
        logs.rmdir()


class Deployment:
    """One ``netguide run`` (see the module docstring)."""

    #: what the fork server runs for a node and for a robot (``module:function``)
    node_target = NODE_TARGET
    robot_target = ROBOT_TARGET

    def __init__(
        self,
        cfg: Config,
        base: Path | None,
        problem: Problem,
        network: SensorNetwork,
        faults: list[FaultSpec],
        out: Path,
    ) -> None:
        self.cfg = cfg
        self.base = base
        self.problem = problem
        self.network = network
        self.faults = faults
        self.out = out
        self.run_id = f"ng{os.getpid()}{secrets.token_hex(3)}"
        self.keys = Keys(self.run_id)
        self.make = MessageFactory(self.run_id, "orchestrator/0")
        self.q: queue.Queue[Any] = queue.Queue()
        self.ready_q: queue.Queue[Any] = queue.Queue()
        self.inbox = _Inbox()
        robots = initial_robots(problem)
        self.placed = {rb.robot: rb.status is Status.ACTIVE for rb in robots}
        self.initial: dict[int, list[int]] = {n: [] for n in range(network.m)}
        for rb in robots:
            self.initial[int(network.owner[rb.home_vertex])].append(rb.robot)
        self.monitor = Monitor(tuple(rb.robot for rb in robots))
        self.nodes = [f"node/{n}" for n in range(network.m)]
        self.robots = [f"robot/{rb.robot}" for rb in robots]
        self.failure: str | None = None
        self.applied: Counter[str] = Counter()
        self.memory: dict[str, float] = {}
        self.processes = 0
        self.pings = 0
        self.dropped: Counter[str] = Counter()
        #: called once every process is ready, before the first cycle (tests inject here)
        self.on_ready: Callable[[Deployment], None] | None = None
        self.sup: Supervisor | None = None
        self.orch: Any = None
        self.spec: dict[str, Any] = {}
        self.logs = out / "logs"

    # -- children --------------------------------------------------------------------------

    def _base_cfg(self, ident: int) -> dict[str, Any]:
        return {
            "spec": self.spec,
            "run": self.run_id,
            "id": ident,
            "world": WORLD_KEY,
            "config": self.cfg.model_dump(mode="json"),
            "base": str(self.base) if self.base is not None else None,
            "faults": list(self.cfg.faults),
            "seed": self.cfg.seed,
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

    def _spawn(self, name: str, cfg: dict[str, Any]) -> None:
        assert_sup = self.sup
        if assert_sup is None:
            raise RuntimeError("no supervisor")
        role, ident = name.split("/")
        target = self.node_target if role == "node" else self.robot_target
        assert_sup.spawn(name, target, cfg, log_path=self.logs / f"{role}-{ident}.log")

    # -- the queue -------------------------------------------------------------------------

    def _handle(self, item: Any) -> None:
        ib = self.inbox
        if isinstance(item, Delivery):
            msg = item.msg
            ib.received[msg.kind] += 1
            if isinstance(msg, State):
                self.monitor.take(msg)
            elif isinstance(msg, Ack):
                ib.acks.setdefault(msg.cycle, set()).add(msg.robot)
                ib.ack_t[msg.cycle] = time.perf_counter()
            elif isinstance(msg, Metrics) and msg.src.startswith("node/"):
                ib.metrics.setdefault(msg.cycle, {})[msg.src] = msg
            elif isinstance(msg, Heartbeat):
                pass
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
                self.failure = f"{item.name} (pid {item.pid}) exited with {item.returncode}"
                raise _Failed(self.failure)

    def _pump(self, until: float) -> bool:
        return pump(self.q, until, self._handle)

    # -- faults ----------------------------------------------------------------------------

    def _restart_later(self, target: str, cycle: int) -> bool:
        return any(
            isinstance(f, RestartFault) and f.target == target and f.cycle > cycle
            for f in self.faults
        )

    def _process_faults(self, cycle: int) -> None:
        sup = self.sup
        if sup is None:
            return
        for action, target in process_actions(self.faults, cycle):
            if target not in self.nodes and target not in self.robots:
                log.warning("fault %s: no process %s", action, target)
                continue
            self.applied[action] += 1
            if action == "kill":
                sup.kill(target)
                if not self._restart_later(target, cycle):
                    self.failure = f"{target} was killed (fault kill at cycle {cycle})"
                    raise _Failed(self.failure)
            elif action == "pause":
                sup.pause(target)
            elif action == "resume":
                sup.resume(target)
            elif action == "restart":
                self._restart(target)

    def _restart(self, name: str) -> None:
        sup = self.sup
        if sup is None:
            return
        if name in sup.running():
            sup.kill(name)
            if sup.wait_exit(name, 10.0) is None:
                raise _Failed(f"{name} did not exit for its restart")
        role, ident = name.split("/")
        self.inbox.alive.discard(name)
        if role == "node":
            self._spawn(name, self.node_cfg(int(ident), None))
        else:
            r = int(ident)
            self._spawn(name, self.robot_cfg(r, self.monitor.state_of(r)))
        end = time.perf_counter() + READY_TIMEOUT_S
        while name not in self.inbox.alive:
            if not self._pump(end):
                raise _Failed(f"{name} did not come back after its restart")

    # -- running ---------------------------------------------------------------------------

    def _sample_memory(self) -> None:
        sup = self.sup
        if sup is None:
            return
        pids = list(sup.running().values()) + [sup.server_pid or 0, os.getpid()]
        mem = memory_kib(pids)
        self.processes = max(self.processes, len(pids))
        self.memory["rss_total_mib"] = max(
            self.memory.get("rss_total_mib", 0.0), mem["rss_kib"] / 1024
        )
        self.memory["pss_total_mib"] = max(
            self.memory.get("pss_total_mib", 0.0), mem["pss_kib"] / 1024
        )

    def _start(self, t_begin: float) -> float:
        sup = self.sup
        if sup is None:
            raise RuntimeError("no supervisor")
        try:
            for n in range(self.network.m):
                self._spawn(f"node/{n}", self.node_cfg(n, self.initial[n]))
            sup.wait_ready(
                self.ready_q,
                {self.keys.alive("node", n) for n in range(self.network.m)},
                READY_TIMEOUT_S,
            )
            for r in self.monitor.robots:
                self._spawn(f"robot/{r}", self.robot_cfg(r))
            sup.wait_ready(
                self.ready_q,
                {self.keys.alive("robot", r) for r in self.monitor.robots},
                READY_TIMEOUT_S,
            )
        except ChildExited as err:
            self.failure = f"{err} before it was ready"
            raise _Failed(self.failure) from err
        except NotReady as err:
            self.failure = str(err)
            raise _Failed(self.failure) from err
        end = time.perf_counter() + READY_TIMEOUT_S
        while self.monitor.initial_missing():
            if not self._pump(end):
                missing = sorted(self.monitor.initial_missing())
                self.failure = f"no initial state from robots {missing[:10]}"
                raise _Failed(self.failure)
        self.monitor.open()
        took = time.perf_counter() - t_begin
        log.info(
            "deployment %s ready: %d nodes, %d robots in %.2f s",
            self.run_id,
            len(self.nodes),
            len(self.robots),
            took,
        )
        if self.on_ready is not None:
            self.on_ready(self)
        return took

    def _cycles(self, records: list[CycleRecord]) -> tuple[bool, float]:
        """Run cycles until done; returns (stuck, wall seconds of the loop)."""
        cfg, mon = self.cfg, self.monitor
        on_arrival = self.problem.on_arrival
        limit = max_cycles(cfg, self.problem)
        progress = terminal_progress(limit)
        realtime = cfg.runtime.cycle == "realtime"
        period = cfg.runtime.period_ms / 1000.0
        budget = (cfg.planner.budget_ms + 8 * cfg.runtime.phase_timeout_ms) / 1000.0
        still = 0
        stuck = False
        t_loop = time.perf_counter()
        epoch = 0.0
        if realtime:
            lead = 0.25
            epoch = time.perf_counter() + lead
            self.orch.publish(
                self.keys.ctl("start"),
                self.make(
                    Start,
                    cycle=0,
                    phase="ctl",
                    epoch=time.time() + lead,
                    period_ms=cfg.runtime.period_ms,
                ),
            )
        for cycle in range(limit):
            if mon.finished(on_arrival):
                break
            self._process_faults(cycle)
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
            ib = self.inbox
            while True:
                acks = ib.acks.get(cycle, set())
                robots_in = mon.has(cycle, want_robots) and (realtime or want_robots <= acks)
                if robots_in and want_nodes <= ib.metrics.get(cycle, {}).keys():
                    break
                if not self._pump(end):
                    break
            got = ib.metrics.pop(cycle, {})
            for m in got.values():
                self.pings += m.messages.get("ping", 0)
                self.dropped.update(m.dropped)
            if realtime:
                planning_ms = max((m.busy_ms for m in got.values()), default=0.0)
            else:
                last = ib.ack_t.pop(cycle, None)
                planning_ms = 1000.0 * ((last if last is not None else time.perf_counter()) - t0)
            ib.acks.pop(cycle, None)
            frame = mon.close(cycle)
            records.append(_aggregate(got, planning_ms))
            changed = frame != mon.frames[-2]
            still = 0 if changed else still + 1
            if progress is not None:
                progress(cycle + 1, mon.arrived(), len(mon.robots), planning_ms)
            if cycle == 2:
                self._sample_memory()
            if still >= cfg.limits.stall_cycles:
                stuck = True
                break
        else:
            stuck = not mon.finished(on_arrival)
        if not stuck and not mon.finished(on_arrival):
            stuck = True
        return stuck, time.perf_counter() - t_loop

    def _stop(self) -> None:
        if self.sup is not None and self.orch is not None:
            stop_children(self.orch, self.keys, self.make, self.sup)

    def run(self) -> dict[str, Any]:
        t_begin = time.perf_counter()
        self.logs.mkdir(parents=True, exist_ok=True)
        records: list[CycleRecord] = []
        stuck = False
        startup_s = 0.0
        loop_s = 0.0
        params = planner_params(self.cfg)
        verbs = ("tick", "start", "stop")
        with control_session(self.run_id, self.keys, self.q, self.ready_q, verbs) as session:
            self.spec, self.orch = session
            with Supervisor(preload=PRELOAD) as sup:
                self.sup = sup
                sup.watch_exits(self.ready_q)
                sup.watch_exits(self.q)
                sup.share(WORLD_KEY, World(self.problem, self.network, params))
                try:
                    startup_s = self._start(t_begin)
                    stuck, loop_s = self._cycles(records)
                    self._sample_memory()
                except _Failed:
                    pass
                finally:
                    if terminal_progress(1) is not None:
                        sys.stderr.write("\n")
                self._stop()
            self.sup = None
        tidy_logs(self.logs)
        return self._write(records, stuck, startup_s, loop_s, time.perf_counter() - t_begin)

    def _write(
        self,
        records: list[CycleRecord],
        stuck: bool,
        startup_s: float,
        loop_s: float,
        wall_s: float,
    ) -> dict[str, Any]:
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
        )
        extra: dict[str, Any] = {
            "runtime": {
                "cycle": self.cfg.runtime.cycle,
                "run_id": self.run_id,
                "nodes": len(self.nodes),
                "robots": len(self.robots),
            },
            "startup_s": startup_s,
            "cycles_wall_s": loop_s,
            "messages_per_s": protocol / loop_s if loop_s > 0 else 0.0,
            "received_by_orchestrator": control,
            "missing_states": mon.missing,
            "late_states": mon.late,
            "process_exits": ib.exits,
            "faults": dict(self.applied),
            "dropped": dict(self.dropped),
        }
        extra["pings"] = self.pings
        extra.update(self.memory)
        if self.failure is not None:
            extra["failed"] = True
            extra["failure"] = self.failure
        processes = self.processes or (2 + len(self.nodes) + len(self.robots))
        summary = write_navigation(
            self.cfg, self.problem, self.network, result, self.out, processes=processes, extra=extra
        )
        if self.failure is not None:
            raise RunFailed(f"{self.failure} (run directory {self.out})")
        return summary


#: the multi-process deployment of each patrol mission (a module with ``run_mission``)
PATROL_DEPLOYMENTS = {
    "area-patrol": "netguide.launch.missions.area.deploy",
    "fence-patrol": "netguide.launch.missions.fence.deploy",
}


def _run_patrol(cfg: Config, base: Path | None, out: Path) -> dict[str, Any]:
    import importlib

    name = PATROL_DEPLOYMENTS.get(cfg.mission)
    try:
        module = importlib.import_module(name) if name else None
    except ModuleNotFoundError as err:
        if err.name != name:
            raise
        module = None
    if module is None:
        raise InputError(
            f"mission: netguide run cannot deploy '{cfg.mission}' yet; run it with "
            "netguide simulate"
        )
    summary: dict[str, Any] = module.run_mission(cfg, base, out)
    return summary


def run_deployment(cfg: Config, base: Path | None, out: Path) -> dict[str, Any]:
    """Launch ``cfg`` as a multi-process deployment and write the run directory ``out``;
    return the summary. Raise :class:`RunFailed` when a process crashed (the run directory and
    its ``summary.json``, with ``failure``, are written first)."""
    if cfg.mission != "navigate":
        return _run_patrol(cfg, base, out)
    if cfg.planner.kind != "maxplus":
        raise InputError(
            f"planner.kind: '{cfg.planner.kind}' is a one-process baseline; use netguide simulate"
        )
    try:
        faults = parse_faults(cfg.faults)
    except ValueError as err:
        raise InputError(str(err)) from err
    problem = build_problem(cfg, base)
    network = build_network(cfg, problem)
    return Deployment(cfg, base, problem, network, faults, out).run()
