"""``netguide host --join ENDPOINT``: one host's router and fork server (docs/runtime.md,
"Across hosts").

The daemon opens a client session to the orchestrator's router (as ``host.<name>``, with the
hosts' shared password), listens on ``ng/hosts/<name>/fork`` and on the orchestrator's token
``@ng/hosts/<name>/run/<run>``; when that token appears it says ``joined``. The orchestrator
then asks, in order: ``setup`` (open this host's
router with the dictionary and access rules of the processes placed here, linked to the
orchestrator's router, and start a fork server), ``share``, ``spawn``, ``signal``, ``sample``
and ``stop``. The daemon answers on ``ng/hosts/<name>/event`` (JSON: ``joined``, ``ready``, ``spawned``, ``exit``,
``memory``, ``done``, ``error``). Every process it forks is a client of this host's router only.

It ends its children (SIGINT -> SIGTERM -> SIGKILL, the fork server's shutdown) on ``stop``,
when the orchestrator's token ``@ng/hosts/<name>/run/<run>`` has been gone for
:data:`RUN_GRACE_S` (the orchestrator ended, crashed or lost its link), on SIGINT/SIGTERM, and, through the parent-death signal, when the
daemon itself is killed. It serves one run, then exits.
"""

from __future__ import annotations

import json
import logging
import os
import pickle
import queue
import signal
import time
from pathlib import Path
from typing import Any

from netguide.launch.deploy.capacity import cause_in_log
from netguide.launch.deploy.memory import memory_kib
from netguide.launch.deploy.supervisor import ExitEvent, Supervisor, SupervisorError
from netguide.runtime.hostlink import (
    control_endpoint,
    event_key,
    fork_key,
    host_user,
    run_token,
    run_token_expr,
)
from netguide.runtime.session import Router, RouterLinks, SessionSpec

log = logging.getLogger(__name__)

#: the environment variable holding the password every host and the orchestrator share
SECRET_ENV = "NETGUIDE_HOST_SECRET"
#: seconds between two attempts to reach the orchestrator's router
JOIN_RETRY_S = 1.0
#: the control session's lease (ms): Zenoh's default, so a loaded machine does not lose it
CONTROL_LEASE_MS = 10_000
#: seconds the orchestrator's run token may be gone before the host ends its children (the
#: control session reconnects and sees it again when only the session was lost)
RUN_GRACE_S = 10.0


class HostError(Exception):
    """The host cannot serve (bad arguments, no orchestrator in time)."""


def join(endpoint: str, name: str, secret: str, wait_s: float) -> Any:
    """The daemon's control session on the orchestrator's router, tried again every
    :data:`JOIN_RETRY_S` until ``wait_s`` has passed."""
    import zenoh

    spec = SessionSpec(
        connect=(control_endpoint(endpoint),),
        user=host_user(name),
        password=secret,
        lease_ms=CONTROL_LEASE_MS,
    )
    end = time.monotonic() + wait_s
    while True:
        try:
            return spec.open()
        except zenoh.ZError as err:
            if time.monotonic() + JOIN_RETRY_S > end:
                raise HostError(
                    f"no orchestrator router at {endpoint} within {wait_s:.0f} s: {err}"
                ) from err
            time.sleep(JOIN_RETRY_S)


class HostServer:
    """One host of a deployment (see the module docstring)."""

    def __init__(self, name: str, endpoint: str, secret: str, logs: Path) -> None:
        self.name = name
        self.endpoint = endpoint
        self.secret = secret
        self.logs = logs
        self.q: queue.Queue[Any] = queue.Queue()
        self.session: Any = None
        self.router: Router | None = None
        self.sup: Supervisor | None = None
        self.run: str | None = None
        self.done = False
        #: when the run's token went (``None``: it is there)
        self.gone_at: float | None = None
        self._pub: Any = None

    # -- the control session -------------------------------------------------------------------

    def open(self, wait_s: float) -> None:
        import zenoh

        self.session = join(self.endpoint, self.name, self.secret, wait_s)
        self.session.declare_subscriber(
            fork_key(self.name), lambda s: self.q.put(("req", s.payload.to_bytes()))
        )
        self.session.liveliness().declare_subscriber(
            run_token_expr(self.name),
            lambda s: self.q.put(("run", str(s.key_expr), s.kind == zenoh.SampleKind.PUT)),
            history=True,
        )
        self._pub = self.session.declare_publisher(
            event_key(self.name), congestion_control=zenoh.CongestionControl.BLOCK
        )
        log.info("host %s joined %s", self.name, self.endpoint)

    def emit(self, **event: Any) -> None:
        try:
            self._pub.put(json.dumps(event).encode())
        except Exception as err:  # the orchestrator's router is gone: nobody to tell
            log.debug("host %s: event %s not sent: %s", self.name, event.get("op"), err)

    # -- requests --------------------------------------------------------------------------------

    def setup(self, req: dict[str, Any]) -> None:
        if self.router is not None:
            raise HostError("setup came twice")
        if req["run"] != self.run:
            raise HostError(f"setup for run {req['run']!r}, joined {self.run!r}")
        self.router = Router(
            credentials=req.get("dictionary"),
            access=req.get("access"),
            lease_ms=req.get("lease_ms"),
            links=RouterLinks(
                local=str(req["local"]),
                connect=(self.endpoint,),
                user=host_user(self.name),
                password=self.secret,
            ),
        )
        self.sup = Supervisor(preload=tuple(req.get("preload", ()))).start()
        self.sup.watch_exits(self.q)
        self.logs.mkdir(parents=True, exist_ok=True)
        self.emit(op="ready", pid=os.getpid())

    def spawn(self, req: dict[str, Any]) -> None:
        name = str(req["name"])
        role, ident = name.split("/")
        try:
            pid = self._sup().spawn(
                name, str(req["target"]), req["cfg"], log_path=self.logs / f"{role}-{ident}.log"
            )
        except SupervisorError as err:
            self.emit(op="exit", name=name, pid=0, returncode=1, expected=False, cause=str(err))
            return
        self.emit(op="spawned", name=name, pid=pid)

    def sample(self) -> None:
        sup = self._sup()
        pids = list(sup.running().values()) + [sup.server_pid or 0, os.getpid()]
        mem = memory_kib(pids)
        self.emit(op="memory", processes=len(pids), **mem)

    def _sup(self) -> Supervisor:
        if self.sup is None:
            raise HostError("no setup yet")
        return self.sup

    def request(self, raw: bytes) -> None:
        """One request of the orchestrator; a bad one is answered with ``error``."""
        try:
            req = pickle.loads(raw)
            op = req["op"]
            if op == "setup":
                self.setup(req)
            elif op == "share":
                self._sup().share(str(req["key"]), req["value"])
            elif op == "spawn":
                self.spawn(req)
            elif op == "signal":
                self._sup().signal(str(req["name"]), int(req["sig"]))
            elif op == "sample":
                self.sample()
            elif op == "stop":
                self.stop()
            else:
                raise HostError(f"unknown request {op!r}")
        except Exception as err:  # a bad request is reported, never fatal
            log.warning("host %s: request failed: %s", self.name, err)
            self.emit(op="error", error=f"{type(err).__name__}: {err}")

    def exited(self, event: ExitEvent) -> None:
        role, ident = event.name.split("/")
        cause = None
        if event.returncode != 0 and not event.expected:
            cause = cause_in_log(self.logs / f"{role}-{ident}.log")
        self.emit(
            op="exit",
            name=event.name,
            pid=event.pid,
            returncode=event.returncode,
            expected=event.expected,
            cause=cause,
        )

    def stop(self) -> None:
        """End every child and the router; tell the orchestrator (``done``)."""
        codes = self.sup.shutdown() if self.sup is not None else {}
        self.sup = None
        if self.router is not None:
            self.router.close()
            self.router = None
        self.done = True
        with_codes = {n: c for n, c in codes.items() if c is not None}
        self.emit(op="done", returncodes=with_codes)

    # -- the loop --------------------------------------------------------------------------------

    def serve(self, wait_s: float) -> int:
        """Serve one run: 0 once stopped, 1 when the orchestrator went away first."""
        end = time.monotonic() + wait_s
        while not self.done:
            if self.gone_at is not None and time.monotonic() - self.gone_at > RUN_GRACE_S:
                log.warning("host %s: the orchestrator of %s is gone", self.name, self.run)
                self.stop()
                return 1
            try:
                item = self.q.get(timeout=1.0)
            except queue.Empty:
                if self.run is None and time.monotonic() > end:
                    raise HostError(f"no run came within {wait_s:.0f} s") from None
                continue
            if isinstance(item, ExitEvent):
                self.exited(item)
            elif item[0] == "req":
                self.request(item[1])
            elif item[0] == "run" and item[2] and self.run is None:
                self.run = item[1].rsplit("/", 1)[-1]
                self.emit(op="joined", run=self.run)
            elif item[0] == "run" and item[1] == self._token():
                self.gone_at = None if item[2] else time.monotonic()
        return 0

    def _token(self) -> str | None:
        return None if self.run is None else run_token(self.name, self.run)

    def close(self) -> None:
        if self.sup is not None:
            self.sup.shutdown()
            self.sup = None
        if self.router is not None:
            self.router.close()
            self.router = None
        if self.session is not None and not self.session.is_closed():
            self.session.close()


def _terminate(signum: int, frame: object) -> None:
    raise KeyboardInterrupt


def serve_host(endpoint: str, name: str, *, secret: str, logs: Path, wait_s: float = 600.0) -> int:
    """Join the orchestrator's router at ``endpoint`` as host ``name`` and serve one run."""
    signal.signal(signal.SIGTERM, _terminate)
    server = HostServer(name, endpoint, secret, logs)
    try:
        server.open(wait_s)
        return server.serve(wait_s)
    finally:
        server.close()
