"""The run of every deployment (runtime.md, "Processes"), filled in by each mission.

:meth:`MissionDeployment.run` opens the deployment's router here (``tcp/127.0.0.1:<free
port>``, scouting off) with the orchestrator's subscriptions, starts the fork server
(:class:`~netguide.launch.deploy.supervisor.Supervisor`), shares the mission's read-only values
with it, forks the children stage by stage and waits for their liveliness tokens (one time-out,
:func:`~netguide.launch.deploy.scale.ready_timeout_s` of the deployment's size: readiness is
observed, never slept for), runs the mission's cycles,
stops the children (``ctl/stop``; the supervisor's SIGINT -> SIGTERM -> SIGKILL shutdown deals
with any left) and writes the run directory. A mission says what to share and fork
(:meth:`~MissionDeployment.shares`, :meth:`~MissionDeployment.stages`), what a message means
(:meth:`~MissionDeployment.handle`), how to tick (:meth:`~MissionDeployment.cycles`) and what
to record (:meth:`~MissionDeployment.write`).
"""

from __future__ import annotations

import contextlib
import functools
import logging
import os
import queue
import secrets
import time
from abc import ABC, abstractmethod
from collections import Counter
from collections.abc import Callable, Iterator, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from netguide.launch.deploy.capacity import cause_in_log, check_processes
from netguide.launch.deploy.control import STOP_TIMEOUT_S, control_session, stop_children
from netguide.launch.deploy.memory import memory_kib
from netguide.launch.deploy.remote import Spread
from netguide.launch.deploy.scale import READY_TIMEOUT_S, lease_ms, ready_timeout_s
from netguide.launch.deploy.supervisor import (
    ChildExited,
    ExitEvent,
    NotReady,
    Supervisor,
    SupervisorError,
)
from netguide.launch.progress import reporter
from netguide.runtime.access import Gate, Security
from netguide.runtime.faults import FaultSpec, process_actions
from netguide.runtime.hostlink import control_endpoint
from netguide.runtime.keys import Keys
from netguide.runtime.session import DEFAULT_LEASE_MS, Router, RouterLinks
from netguide.runtime.wire.messages import MessageFactory

log = logging.getLogger(__name__)


def _what(stage: Sequence[Child]) -> str:
    """What a stage's children are, for the progress line: ``nodes``, ``robots``, ..."""
    roles = sorted({_role_id(c.name)[0] for c in stage})
    return " and ".join(f"{r}s" for r in roles) or "processes"


class Failed(Exception):
    """The run cannot go on (a crashed child, a process that never became ready)."""


@dataclass(frozen=True)
class Child:
    """One process to fork: its name (``<role>/<id>``), ``module:function`` and its cfg."""

    name: str
    target: str
    cfg: dict[str, Any]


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


def tidy_logs(logs: Path) -> None:
    """Remove the empty child logs, and the folder if nothing is left in it."""
    if not logs.is_dir():
        return
    for f in logs.iterdir():
        if f.is_file() and f.stat().st_size == 0:
            f.unlink()
    if not any(logs.iterdir()):
        logs.rmdir()


def _role_id(name: str) -> tuple[str, int]:
    role, ident = name.split("/")
    return role, int(ident)


class MissionDeployment(ABC):
    """One ``netguide run``: the skeleton of the module docstring.

    ``failure`` is the first reason the run failed (``None``: it did not); ``applied`` counts
    the process faults applied; ``startup_s`` is the wall time until every child was ready.
    """

    #: the ``ctl/<verb>`` publishers the orchestrator declares
    verbs: tuple[str, ...] = ("tick", "stop")
    #: the verbs :meth:`stop` publishes ``Stop`` on
    stop_verbs: tuple[str, ...] = ("stop",)
    #: the role whose liveliness tokens are watched (``None``: every role)
    alive_role: str | None = None
    #: modules the fork server imports before the first fork
    preload: tuple[str, ...] = ()
    #: whether the config's link faults apply to the orchestrator's own messages too (a
    #: mission whose control survives their loss)
    faulty_control: bool = False
    #: the seed of the faults drawn on the orchestrator's messages
    seed: int = 0
    #: authentication and access rules (a mission sets it from its config)
    security: Security = Security()
    #: the hosts of a run across hosts, ``(name, endpoint)``, the orchestrator's first (empty:
    #: one host), where each process runs (process -> host name) and the hosts' password
    #: (docs/runtime.md, "Across hosts"); a mission that supports hosts sets them
    hosts: tuple[tuple[str, str], ...] = ()
    placement: dict[str, str] = {}  # noqa: RUF012 (replaced, never mutated)
    host_secret: str | None = None

    def __init__(self, faults: list[FaultSpec], out: Path, logs: Path) -> None:
        self.faults = faults
        self.out = out
        self.logs = logs
        self.run_id = f"ng{os.getpid()}{secrets.token_hex(3)}"
        self.keys = Keys(self.run_id)
        self.make = MessageFactory(self.run_id, "orchestrator/0")
        self.q: queue.Queue[Any] = queue.Queue()
        self.ready_q: queue.Queue[Any] = queue.Queue()
        self.failure: str | None = None
        self.applied: Counter[str] = Counter()
        self.memory: dict[str, float] = {}
        self.processes = 0
        self.startup_s = 0.0
        self.sup: Supervisor | None = None
        self.orch: Any = None
        self.spec: dict[str, Any] = {}
        #: each readiness wait's bound and the sessions' lease (of the deployment's size)
        self.ready_s = READY_TIMEOUT_S
        self.lease_ms = DEFAULT_LEASE_MS
        #: every child forked so far, by name
        self.children: dict[str, Child] = {}
        self.gate: Gate | None = None
        #: exit events, looked at between two forks of the start-up (a child that cannot
        #: connect stops the start-up at once)
        self.exit_events: queue.Queue[Any] = queue.Queue()

    # -- what a mission fills in -----------------------------------------------------------

    @abstractmethod
    def shares(self) -> dict[str, Any]:
        """The read-only values every child inherits (key -> value)."""

    @abstractmethod
    def stages(self) -> list[list[Child]]:
        """The children to fork, stage by stage: a stage is forked once the one before is
        ready."""

    @abstractmethod
    def handle(self, item: Any) -> None:
        """Take one item of the orchestrator's queue (a delivery, a liveliness or exit event);
        raise :class:`Failed` (through :meth:`fail`) when the run cannot go on."""

    @abstractmethod
    def cycles(self) -> None:
        """Run the mission once every child is ready (its ticks, faults and waiting)."""

    @abstractmethod
    def write(self, wall_s: float) -> dict[str, Any]:
        """Write the run directory and return the summary (raise ``RunFailed`` on a failure)."""

    def describe(self) -> str:
        """What the deployment is made of, for the log (``"4 nodes, 5 robots"``)."""
        return f"{len(self.children)} processes"

    @staticmethod
    def describe_planned(names: Sequence[str]) -> str:
        """The processes ``names`` by role (``"25 nodes, 50 robots"``)."""
        roles = Counter(name.split("/")[0] for name in names)
        return ", ".join(f"{n} {role}{'s' if n != 1 else ''}" for role, n in roles.items())

    def after_ready(self) -> None:
        """Wait for whatever else the mission needs before its first cycle."""
        return

    def drain(self) -> None:
        """Handle what is still queued once the children were told to stop (default: nothing)."""
        return

    def closing(self) -> None:
        """The fork server is gone, the orchestrator's session still open (default: nothing)."""
        return

    def restart(self, target: str, cycle: int) -> None:
        """Fork ``target`` again (a ``restart`` fault); missions without restarts fail."""
        self.fail(f"{target}: restart faults are not supported by this mission")

    def on_killed(self, target: str, cycle: int) -> None:
        """``target`` was SIGKILLed by a ``kill`` fault at ``cycle``."""
        return

    # -- the skeleton ----------------------------------------------------------------------

    def fail(self, reason: str) -> None:
        """Record ``reason`` (the first one counts) and end the run."""
        if self.failure is None:
            self.failure = reason
        raise Failed(reason)

    def pump(self, until: float) -> bool:
        """Handle one queued item, waiting until ``until`` (perf_counter); False on time-out."""
        return pump(self.q, until, self.handle)

    def principals(self) -> list[str]:
        """Every process that may join the run (the children of :meth:`stages`)."""
        return [child.name for stage in self.stages() for child in stage]

    def wait_for(self, done: Callable[[], bool], what: str, timeout: float) -> None:
        """Handle queued items until ``done()``; fail if ``what`` takes over ``timeout`` s."""
        end = time.perf_counter() + timeout
        while not done():
            if not self.pump(end):
                self.fail(f"{what} did not come within {timeout:.0f} s")

    def spawn(self, child: Child) -> None:
        if self.sup is None:
            raise RuntimeError("no supervisor")
        self.children[child.name] = child
        role, ident = child.name.split("/")
        cfg = {**child.cfg, "ready_s": self.ready_s}
        if self.gate is not None:  # its own credentials, in memory through the fork server
            cfg["spec"] = self.gate.spec_for(self.spec, child.name)
        self.sup.spawn(child.name, child.target, cfg, log_path=self.logs / f"{role}-{ident}.log")

    def sample_memory(self) -> None:
        """Keep the largest RSS and PSS totals over every process of the deployment."""
        sup = self.sup
        if sup is None:
            return
        pids = list(sup.running().values()) + [sup.server_pid or 0, os.getpid()]
        if isinstance(sup, Spread):  # the other hosts report their own
            pids = [*sup.local_pids(), os.getpid()]
        mem = memory_kib(pids)
        if isinstance(sup, Spread):
            remote = sup.memory()
            mem = {k: v + remote[k] for k, v in mem.items()}
            pids += [0] * remote["processes"]
        self.processes = max(self.processes, len(pids))
        for key, kib in (("rss_total_mib", mem["rss_kib"]), ("pss_total_mib", mem["pss_kib"])):
            self.memory[key] = max(self.memory.get(key, 0.0), kib / 1024)

    def process_faults(self, cycle: int) -> None:
        """Apply the process faults of ``cycle`` (``kill``, ``pause``, ``resume``, ``restart``)."""
        sup = self.sup
        if sup is None:
            return
        for action, target in process_actions(self.faults, cycle):
            if target not in sup.running() and not (
                action == "restart" and target in self.children
            ):
                log.warning("fault %s at cycle %d: %s is not running", action, cycle, target)
                continue
            self.applied[action] += 1
            if action == "kill":
                sup.kill(target)
                if sup.wait_exit(target, STOP_TIMEOUT_S) is None:
                    self.fail(f"{target} did not exit after SIGKILL (fault at cycle {cycle})")
                self.stopped(target, cycle)
                self.on_killed(target, cycle)
            elif action == "pause":
                if sup.pause(target) and sup.stopped(target):
                    self.stopped(target, cycle)
            elif action == "resume":
                self.starting(target, cycle)
                sup.resume(target)
            elif action == "restart":
                self.starting(target, cycle)
                self.restart(target, cycle)

    def stopped(self, target: str, cycle: int) -> None:
        """``target`` is stopped for sure (seen to exit, or seen in the stopped state): the
        missions that certify deaths hear of it here (navigate.md "Death certificates")."""
        return

    def starting(self, target: str, cycle: int) -> None:
        """``target`` is about to run again (resumed, restarted): called before it does."""
        return

    def exited_early(self, event: ExitEvent) -> None:
        """Fail the start-up on ``event``, with the cause its child's log ends with."""
        role, ident = event.name.split("/")
        cause = cause_in_log(self.logs / f"{role}-{ident}.log")
        self.fail(
            f"{event.name} (pid {event.pid}) exited with {event.returncode} before it was ready"
            + (f": {cause}" if cause else "")
            + f" (log {self.logs / f'{role}-{ident}.log'})"
        )

    def _forked(self, done: int, total: int) -> None:
        """Between two forks: stop at the first child that exited; the progress line."""
        while True:
            try:
                item = self.exit_events.get_nowait()
            except queue.Empty:
                break
            if isinstance(item, ExitEvent) and not item.expected:
                self.exited_early(item)
        reporter().step(f"starting: {done}/{total} processes forked", force=done == total)

    def _ready(self, n: int, *, total: int, what: str) -> None:
        """The progress line while a stage shows its tokens."""
        reporter().step(f"starting: {n}/{total} {what} ready", force=n == total)

    def _start(self, t_begin: float) -> None:
        sup = self.sup
        if sup is None:
            raise RuntimeError("no supervisor")
        stages = self.stages()
        total = sum(len(stage) for stage in stages)
        done = 0
        try:
            for stage in stages:
                for child in stage:
                    self.spawn(child)
                    done += 1
                    self._forked(done, total)
                want = {self.keys.alive(*_role_id(child.name)) for child in stage}
                sup.wait_ready(
                    self.ready_q,
                    want,
                    self.ready_s,
                    on_ready=functools.partial(self._ready, total=len(want), what=_what(stage)),
                )
        except ChildExited as err:
            self.exited_early(err.event)
        except NotReady as err:
            self.fail(str(err))
        self.after_ready()
        self.startup_s = time.perf_counter() - t_begin
        reporter().done()
        log.info("deployment %s ready: %s in %.2f s", self.run_id, self.describe(), self.startup_s)

    def router_links(self) -> RouterLinks | None:
        """Where the orchestrator's router listens for the other hosts (``None``: one host)."""
        if not self.hosts:
            return None
        link = self.hosts[0][1]
        return RouterLinks(listen=tuple(dict.fromkeys((link, control_endpoint(link)))))

    @contextlib.contextmanager
    def spread(self, local: Supervisor, router: Router) -> Iterator[Any]:
        """``local``, or on several hosts a :class:`Spread` over them (its hosts end their
        children on the way out)."""
        if not self.hosts:
            yield local
            return
        spread = Spread(
            local,
            router.session,
            keys=self.keys,
            gate=self.gate or Gate(self.security, self.keys, ()),
            hosts=dict(self.hosts[1:]),
            placement=self.placement,
        )
        try:
            yield spread
        finally:
            spread.shutdown()

    def join_hosts(self) -> None:
        """Have the other hosts join and set up (a no-op on one host)."""
        if isinstance(self.sup, Spread):
            try:
                self.sup.start(preload=self.preload, lease_ms=self.lease_ms)
            except SupervisorError as err:
                self.fail(str(err))

    def run(self) -> dict[str, Any]:
        """Start, run, stop and write (see the module docstring); returns the summary."""
        t_begin = time.perf_counter()
        principals = self.principals()
        planned = self.describe_planned(principals)
        here = (
            [p for p in principals if self.placement.get(p, "") in ("", self.hosts[0][0])]
            if self.hosts
            else principals
        )
        check_processes(len(here), planned)
        self.ready_s = ready_timeout_s(len(principals))
        self.lease_ms = lease_ms(len(principals))
        reporter().note(f"starting {len(principals)} processes ({planned})")
        self.logs.mkdir(parents=True, exist_ok=True)
        remote = {
            name: [p for p, h in self.placement.items() if h == name] for name, _ in self.hosts[1:]
        }
        self.gate = Gate(
            self.security, self.keys, principals, hosts=remote, host_secret=self.host_secret
        )
        with control_session(
            self.run_id,
            self.keys,
            q=self.q,
            ready_q=self.ready_q,
            verbs=self.verbs,
            alive_role=self.alive_role,
            faults=self.faults if self.faulty_control else (),
            seed=self.seed,
            gate=self.gate,
            lease_ms=self.lease_ms,
            links=self.router_links(),
        ) as session:
            self.spec, self.orch, router = session
            with Supervisor(preload=self.preload) as local, self.spread(local, router) as sup:
                self.sup = sup
                sup.watch_exits(self.ready_q)
                sup.watch_exits(self.q)
                sup.watch_exits(self.exit_events)
                try:
                    self.join_hosts()
                    for key, value in self.shares().items():
                        sup.share(key, value)
                    self._start(t_begin)
                    self.cycles()
                except Failed:
                    pass
                stop_children(self.orch, self.keys, self.make, sup=sup, verbs=self.stop_verbs)
                self.drain()
            self.sup = None
            self.closing()
        tidy_logs(self.logs)
        return self.write(time.perf_counter() - t_begin)
