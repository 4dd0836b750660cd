"""Supervision of a deployment's processes (runtime.md, "Supervision"; model: ros2/launch
``execute_local.py``).

A :class:`Supervisor` starts a fork server (:mod:`netguide.launch.deploy.forkserver`) in a process
group of its own, spawns named children through it, and knows every pid. Child exits arrive as
:class:`ExitEvent` on :attr:`Supervisor.events` (and on any queue registered with
:meth:`Supervisor.watch_exits`). :meth:`Supervisor.shutdown` escalates SIGINT -> SIGTERM ->
SIGKILL on timers until every child has exited, then stops the fork server and finally SIGKILLs
the whole process group, so nothing is left behind: not on success, not on Ctrl-C (the
``with`` block's exit runs the shutdown; a second Ctrl-C skips to SIGKILL), not when a child
crashes. If the orchestrator itself is SIGKILLed, the parent-death signal takes the fork server
and, through it, every child.

Readiness is observed, never slept for: children declare liveliness tokens
(``@ng/<run>/alive/<role>/<id>``) and :meth:`Supervisor.wait_ready` consumes a queue that
receives both the liveliness events and the exit events, failing fast if a child dies first.

The fork server is the parent of the children (its pdeath signal is tied to the thread that
created the supervisor: create it from a thread that lives as long as the deployment, normally
the main thread).
"""

from __future__ import annotations

import contextlib
import itertools
import logging
import os
import queue
import signal
import socket
import subprocess
import sys
import threading
import time
from collections.abc import Callable, Collection, Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from netguide.launch.deploy.forkserver import BLAS_ENV, recv_frame, send_frame

log = logging.getLogger(__name__)


class SupervisorError(RuntimeError):
    """The fork server failed, or a request to it did."""


class ChildExited(SupervisorError):
    """A child exited while the deployment was waiting for it to become ready."""

    def __init__(self, event: ExitEvent) -> None:
        super().__init__(f"{event.name} (pid {event.pid}) exited with {event.returncode}")
        self.event = event


class NotReady(SupervisorError):
    """Readiness did not come before the timeout."""

    def __init__(self, missing: Collection[str]) -> None:
        shown = sorted(missing)
        more = f" and {len(shown) - 10} more" if len(shown) > 10 else ""
        super().__init__(f"not ready: {', '.join(shown[:10])}{more}")
        self.missing = set(missing)


@dataclass(frozen=True)
class ExitEvent:
    """Child ``name`` (``pid``) exited with ``returncode`` (negative: killed by that signal).
    ``expected`` when the supervisor asked for it (shutdown, kill, restart)."""

    name: str
    pid: int
    returncode: int
    expected: bool


@dataclass
class _Child:
    name: str
    target: str
    cfg: Any
    log: str | None
    env: dict[str, str] | None
    pid: int
    returncode: int | None = None
    expected_exit: bool = False
    started: float = field(default_factory=time.monotonic)


def target_name(target: str | Callable[[Any], Any]) -> str:
    """``"module:function"`` for a module-level function (or that string itself)."""
    if isinstance(target, str):
        return target
    module = getattr(target, "__module__", None)
    qual = getattr(target, "__qualname__", "")
    if not module or module == "__main__" or "<" in qual:
        raise ValueError(
            f"child target {target!r} must be a module-level function of an importable module"
        )
    return f"{module}:{qual}"


class FaultSignals:
    """The node and robot faults as signals to a child, on whatever delivers them
    (:meth:`signal`: this host's fork server, or another host's)."""

    def signal(self, name: str, sig: int, *, expected: bool = True) -> bool:
        raise NotImplementedError

    def kill(self, name: str) -> bool:
        """SIGKILL child ``name`` (the ``kill`` fault)."""
        return self.signal(name, signal.SIGKILL)

    def pause(self, name: str) -> bool:
        """SIGSTOP child ``name`` (the ``pause`` fault)."""
        return self.signal(name, signal.SIGSTOP)

    def resume(self, name: str) -> bool:
        return self.signal(name, signal.SIGCONT)

    def stopped(self, name: str) -> bool:
        """Whether child ``name`` is seen stopped (SIGSTOP took effect); ``False`` when that
        cannot be told (navigate.md "Death certificates": only a confirmed stop certifies)."""
        return False


class Supervisor(FaultSignals):
    """Spawn and supervise child processes through a fork server.

    ``preload``: extra modules the fork server imports before forking (the child targets'
    modules are imported on the first spawn anyway). ``sys_path``: folders put first on the
    fork server's ``sys.path``. ``sigint_timeout``/``sigterm_timeout``/``sigkill_timeout``:
    the escalation timers of :meth:`shutdown`, in seconds.
    """

    def __init__(
        self,
        *,
        preload: Sequence[str] = (),
        sys_path: Sequence[str] = (),
        env: Mapping[str, str] | None = None,
        sigint_timeout: float = 5.0,
        sigterm_timeout: float = 3.0,
        sigkill_timeout: float = 5.0,
        start_timeout: float = 60.0,
    ) -> None:
        self.preload = list(preload)
        self.sys_path = [os.fspath(p) for p in sys_path]
        self.env = dict(env or {})
        self.sigint_timeout = sigint_timeout
        self.sigterm_timeout = sigterm_timeout
        self.sigkill_timeout = sigkill_timeout
        self.start_timeout = start_timeout
        self.events: queue.Queue[ExitEvent] = queue.Queue()
        self.preload_s: float | None = None
        self._watchers: list[queue.Queue[Any]] = [self.events]
        self._children: dict[str, _Child] = {}
        self._by_pid: dict[int, _Child] = {}
        self._early_exits: dict[int, int] = {}
        self._lock = threading.Lock()
        self._changed = threading.Condition(self._lock)
        self._replies: queue.Queue[dict[str, Any]] = queue.Queue()
        self._request = threading.Lock()
        self._ids = itertools.count(1)
        self._proc: subprocess.Popen[bytes] | None = None
        self._sock: socket.socket | None = None
        self._reader: threading.Thread | None = None
        self._server_gone = threading.Event()
        self._hurry = threading.Event()
        self._closed = False

    # -- fork server ---------------------------------------------------------------------------
    @property
    def server_pid(self) -> int | None:
        return self._proc.pid if self._proc is not None else None

    def start(self) -> Supervisor:
        """Start the fork server and wait until it has imported its modules."""
        if self._proc is not None:
            return self
        mine, theirs = socket.socketpair()
        env = dict(os.environ)
        env.update(BLAS_ENV)
        env.update(self.env)
        cmd = [sys.executable, "-m", "netguide.launch.deploy.forkserver"]
        cmd += ["--fd", str(theirs.fileno()), "--parent", str(os.getpid())]
        for m in self.preload:
            cmd += ["--preload", m]
        for p in self.sys_path:
            cmd += ["--sys-path", p]
        try:
            self._proc = subprocess.Popen(
                cmd, pass_fds=[theirs.fileno()], env=env, stdin=subprocess.DEVNULL, process_group=0
            )
        finally:
            theirs.close()
        self._sock = mine
        self._reader = threading.Thread(target=self._read, name="supervisor-reader", daemon=True)
        self._reader.start()
        try:
            ready = self._replies.get(timeout=self.start_timeout)
        except queue.Empty:
            self.close()
            raise SupervisorError("the fork server did not start in time") from None
        if ready.get("event") != "ready":
            self.close()
            raise SupervisorError(f"the fork server failed to start: {ready}")
        self.preload_s = float(ready.get("preload_s", 0.0))
        return self

    def _read(self) -> None:
        sock = self._sock
        if sock is None:
            return
        try:
            while True:
                try:
                    msg = recv_frame(sock)
                except (OSError, ValueError, EOFError) as err:
                    log.debug("fork server channel: %s", err)
                    msg = None
                if msg is None:
                    break
                if msg.get("event") == "exit":
                    self._on_exit(int(msg["pid"]), int(msg["returncode"]))
                else:
                    self._replies.put(msg)
        finally:
            self._server_gone.set()
            self._replies.put({"ok": False, "error": "the fork server is gone"})
            with self._lock:
                self._changed.notify_all()

    def _on_exit(self, pid: int, code: int) -> None:
        with self._lock:
            child = self._by_pid.pop(pid, None)
            if child is None:  # exited before spawn() recorded it
                self._early_exits[pid] = code
                return
            child.returncode = code
            self._changed.notify_all()
            event = ExitEvent(child.name, pid, code, child.expected_exit or self._closed)
            watchers = list(self._watchers)
        level = logging.DEBUG if event.expected or code == 0 else logging.WARNING
        log.log(level, "%s (pid %d) exited with %d", child.name, pid, code)
        for w in watchers:
            w.put(event)

    def _call(self, req: dict[str, Any], timeout: float = 30.0) -> dict[str, Any]:
        if self._sock is None:
            raise SupervisorError("the supervisor is not started")
        with self._request:
            if self._server_gone.is_set():
                raise SupervisorError("the fork server is gone")
            req["id"] = next(self._ids)
            try:
                send_frame(self._sock, req)
            except OSError as err:
                raise SupervisorError(f"the fork server is gone: {err}") from err
            try:
                reply = self._replies.get(timeout=timeout)
            except queue.Empty:
                raise SupervisorError(f"the fork server did not answer {req['op']}") from None
        if not reply.get("ok"):
            raise SupervisorError(str(reply.get("error", "request failed")))
        return reply

    # -- children ------------------------------------------------------------------------------
    def spawn(
        self,
        name: str,
        target: str | Callable[[Any], Any],
        cfg: Any = None,
        *,
        log_path: str | os.PathLike[str] | None = None,
        env: Mapping[str, str] | None = None,
    ) -> int:
        """Fork child ``name`` running ``target(cfg)``; return its pid. Names are unique
        among running children."""
        tname = target_name(target)
        with self._lock:
            old = self._children.get(name)
            if old is not None and old.returncode is None:
                raise SupervisorError(f"a child named {name!r} is already running")
        logp = os.fspath(log_path) if log_path is not None else None
        env_d = dict(env) if env else None
        reply = self._call(
            {"op": "spawn", "name": name, "target": tname, "cfg": cfg, "log": logp, "env": env_d}
        )
        pid = int(reply["pid"])
        child = _Child(name, tname, cfg, logp, env_d, pid)
        with self._lock:
            self._children[name] = child
            self._by_pid[pid] = child
            early = self._early_exits.pop(pid, None)
        if early is not None:
            self._on_exit(pid, early)
        return pid

    def share(self, key: str, value: Any) -> None:
        """Hand ``value`` to the fork server once; every child spawned afterwards inherits it
        and reads it with :func:`netguide.launch.deploy.forkserver.shared` (``key``)."""
        self._call({"op": "share", "key": key, "value": value}, timeout=60.0)

    def watch_exits(self, sink: queue.Queue[Any]) -> None:
        """Also put every :class:`ExitEvent` into ``sink``."""
        with self._lock:
            self._watchers.append(sink)

    def pids(self) -> dict[str, int]:
        """Every child ever spawned (latest incarnation): name -> pid."""
        with self._lock:
            return {n: c.pid for n, c in self._children.items()}

    def running(self) -> dict[str, int]:
        with self._lock:
            return {n: c.pid for n, c in self._children.items() if c.returncode is None}

    def returncodes(self) -> dict[str, int | None]:
        with self._lock:
            return {n: c.returncode for n, c in self._children.items()}

    def signal(self, name: str, sig: int, *, expected: bool = True) -> bool:
        """Send ``sig`` to child ``name``; False if it is not running."""
        with self._lock:
            child = self._children.get(name)
            if child is None or child.returncode is not None:
                return False
            if expected and sig in (signal.SIGINT, signal.SIGTERM, signal.SIGKILL):
                child.expected_exit = True
            pid = child.pid
        try:
            self._call({"op": "signal", "pid": pid, "sig": int(sig)})
        except SupervisorError as err:
            log.debug("signal %s to %s: %s", sig, name, err)
            return False
        return True

    def stopped(self, name: str, timeout: float = 1.0) -> bool:
        """Whether child ``name`` is in the stopped state (``T`` in ``/proc/<pid>/stat``),
        polled for up to ``timeout`` seconds: a SIGSTOP takes effect within microseconds, so
        this confirms the pause it followed."""
        with self._lock:
            child = self._children.get(name)
            if child is None or child.returncode is not None:
                return False
            pid = child.pid
        end = time.monotonic() + timeout
        while True:
            try:
                stat = Path(f"/proc/{pid}/stat").read_text()
            except OSError:
                return False
            if stat[stat.rfind(")") + 2 :].startswith(("T", "t")):
                return True
            if time.monotonic() >= end:
                return False
            time.sleep(0.005)

    def wait_exit(self, name: str, timeout: float) -> int | None:
        """Wait until child ``name`` has exited; its return code, or ``None`` on timeout."""
        end = time.monotonic() + timeout
        with self._lock:
            while True:
                child = self._children.get(name)
                if child is None:
                    raise KeyError(name)
                if child.returncode is not None:
                    return child.returncode
                left = end - time.monotonic()
                if left <= 0 or self._server_gone.is_set():
                    return None
                self._changed.wait(left)

    def restart(self, name: str, timeout: float = 10.0) -> int:
        """Kill child ``name`` if it runs, wait for its exit, spawn it again with the same
        target and config (the ``restart`` fault); return the new pid."""
        with self._lock:
            child = self._children.get(name)
        if child is None:
            raise KeyError(name)
        if child.returncode is None:
            self.kill(name)
            if self.wait_exit(name, timeout) is None:
                raise SupervisorError(f"{name} did not exit for its restart")
        return self.spawn(name, child.target, child.cfg, log_path=child.log, env=child.env)

    def wait_ready(
        self,
        q: queue.Queue[Any],
        expected: Collection[str],
        timeout: float,
        on_ready: Callable[[int], None] | None = None,
    ) -> set[str]:
        """Consume ``q`` (fed by a liveliness subscription and :meth:`watch_exits`) until a
        token has appeared for every key in ``expected``; return them. Raise
        :class:`ChildExited` if a child exits first, :class:`NotReady` on timeout.
        ``on_ready(n)`` is told how many of ``expected`` are up after each change."""
        from netguide.runtime.transport import LivelinessEvent

        want = set(expected)
        alive: set[str] = set()
        end = time.monotonic() + timeout
        while not want <= alive:
            left = end - time.monotonic()
            if left <= 0:
                raise NotReady(want - alive)
            try:
                item = q.get(timeout=left)
            except queue.Empty:
                continue
            if isinstance(item, ExitEvent) and not item.expected:
                raise ChildExited(item)
            if isinstance(item, LivelinessEvent):
                if item.alive:
                    alive.add(item.key)
                else:
                    alive.discard(item.key)
                if on_ready is not None and item.key in want:
                    on_ready(len(want & alive))
        return want

    # -- shutdown ------------------------------------------------------------------------------
    def _wait_all(self, timeout: float) -> bool:
        end = time.monotonic() + timeout
        with self._lock:
            while any(c.returncode is None for c in self._children.values()):
                left = end - time.monotonic()
                if left <= 0 or self._server_gone.is_set() or self._hurry.is_set():
                    return False
                self._changed.wait(min(left, 0.25))
            return True

    def _signal_all(self, sig: int) -> None:
        with self._lock:
            for c in self._children.values():
                if c.returncode is None:
                    c.expected_exit = True
        try:
            self._call({"op": "signal_all", "sig": int(sig)}, timeout=10.0)
        except SupervisorError as err:
            log.debug("signal_all %s: %s", sig, err)

    def shutdown(self) -> dict[str, int | None]:
        """Stop every child (SIGINT, then SIGTERM, then SIGKILL, each after its timer), stop
        the fork server, SIGKILL its process group; return the children's return codes."""
        restore = None
        if threading.current_thread() is threading.main_thread():
            restore = signal.signal(signal.SIGINT, lambda s, f: self._hurry.set())
        try:
            with self._lock:
                self._closed = True
            if self._proc is not None and not self._server_gone.is_set():
                for sig, wait in (
                    (signal.SIGINT, self.sigint_timeout),
                    (signal.SIGTERM, self.sigterm_timeout),
                    (signal.SIGKILL, self.sigkill_timeout),
                ):
                    if self._wait_all(0):
                        break
                    if self._hurry.is_set() and sig != signal.SIGKILL:
                        continue
                    log.debug("shutdown: %s to the children", signal.Signals(sig).name)
                    self._signal_all(sig)
                    if self._wait_all(wait):
                        break
            self._stop_server()
        finally:
            if restore is not None:
                signal.signal(signal.SIGINT, restore)
        return self.returncodes()

    def _stop_server(self) -> None:
        proc = self._proc
        if proc is None:
            return
        if self._sock is not None:
            with contextlib.suppress(OSError):
                send_frame(self._sock, {"op": "exit"})
            with contextlib.suppress(OSError):
                self._sock.shutdown(socket.SHUT_WR)
        try:
            proc.wait(timeout=self.sigkill_timeout)
        except subprocess.TimeoutExpired:
            proc.kill()
            proc.wait(timeout=self.sigkill_timeout)
        # anything still in the group (a child that escaped its server's reaping)
        with contextlib.suppress(ProcessLookupError, PermissionError):
            os.killpg(proc.pid, signal.SIGKILL)
        if self._reader is not None:
            self._reader.join(timeout=5)
        if self._sock is not None:
            self._sock.close()
            self._sock = None
        with self._lock:
            for c in self._children.values():
                if c.returncode is None:  # killed with the server, never reported
                    c.returncode = -signal.SIGKILL

    def close(self) -> None:
        self.shutdown()

    def __enter__(self) -> Supervisor:
        return self.start()

    def __exit__(self, *exc: object) -> None:
        self.shutdown()
