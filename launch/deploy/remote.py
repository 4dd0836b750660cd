"""The orchestrator's side of a deployment across hosts (docs/runtime.md, "Across hosts").

:class:`Spread` stands where the :class:`~netguide.launch.deploy.supervisor.Supervisor` stands
in the run's skeleton: it forks a child on this host through the local fork server, or asks
the child's host (``netguide host``, :mod:`netguide.launch.deploy.hostserver`) over Zenoh: a
request on ``ng/hosts/<name>/fork``, the answers on ``ng/hosts/<name>/event``. Exits reported by
a host become :class:`~netguide.launch.deploy.supervisor.ExitEvent` on the same queues as the
local ones, so the skeleton and the missions see one set of children. No socket of netguide's
own crosses hosts: only the linked Zenoh routers.
"""

from __future__ import annotations

import json
import logging
import pickle
import queue
import threading
import time
from collections.abc import Callable, Collection, Mapping, Sequence
from dataclasses import dataclass, field
from typing import Any

from netguide.launch.deploy.supervisor import (
    ExitEvent,
    FaultSignals,
    Supervisor,
    SupervisorError,
)
from netguide.runtime.access import Gate, access_rules
from netguide.runtime.hostlink import event_key, fork_key, link_grant, run_token
from netguide.runtime.keys import Keys

log = logging.getLogger(__name__)

#: wall seconds the other hosts have to join and to set up their router and fork server
JOIN_TIMEOUT_S = 120.0
#: wall seconds a host has to end its children and answer ``stop``
HOST_STOP_TIMEOUT_S = 30.0


@dataclass
class _Host:
    name: str
    endpoint: str
    procs: list[str]
    ready: bool = False
    done: bool = False
    error: str | None = None
    memory: dict[str, int] = field(default_factory=dict)


class Spread(FaultSignals):
    """The children of a run on every host (see the module docstring).

    ``hosts`` maps each other host's name to its router's endpoint; ``placement`` each process
    to its host's name (the processes of none of ``hosts`` run here, on ``local``).
    """

    def __init__(
        self,
        local: Supervisor,
        session: Any,
        *,
        keys: Keys,
        gate: Gate,
        hosts: Mapping[str, str],
        placement: Mapping[str, str],
    ) -> None:
        import zenoh

        self.local = local
        self.session = session
        self.keys = keys
        self.gate = gate
        self.placement = dict(placement)
        self.hosts = {
            name: _Host(name, ep, sorted(p for p, h in placement.items() if h == name))
            for name, ep in hosts.items()
        }
        self._lock = threading.Lock()
        self._changed = threading.Condition(self._lock)
        self._sinks: list[queue.Queue[Any]] = []
        #: remote children: name -> pid (0 until the host reported it) and return codes
        self._pids: dict[str, int] = {}
        self._codes: dict[str, int | None] = {}
        self._pubs = {
            name: session.declare_publisher(
                fork_key(name), congestion_control=zenoh.CongestionControl.BLOCK
            )
            for name in self.hosts
        }
        self._subs = [
            session.declare_subscriber(event_key(name), self._on_event(name)) for name in self.hosts
        ]
        self._joined: set[str] = set()
        self._tokens = [
            session.liveliness().declare_token(run_token(name, keys.run)) for name in self.hosts
        ]

    # -- events of the hosts -------------------------------------------------------------------

    def _on_event(self, host: str) -> Any:
        def on_event(sample: Any) -> None:
            try:
                ev = json.loads(sample.payload.to_bytes())
                self._take(host, ev)
            except (ValueError, KeyError, TypeError) as err:
                log.warning("host %s: unreadable event: %s", host, err)

        return on_event

    def _take(self, host: str, ev: dict[str, Any]) -> None:
        op = ev["op"]
        h = self.hosts[host]
        event = None
        with self._lock:
            if op == "joined" and ev["run"] == self.keys.run:
                self._joined.add(host)
            elif op == "ready":
                h.ready = True
            elif op == "done":
                h.done = True
            elif op == "memory":
                h.memory = {k: int(ev[k]) for k in ("rss_kib", "pss_kib", "processes")}
            elif op == "error":
                h.error = str(ev["error"])
                log.warning("host %s: %s", host, h.error)
            elif op == "spawned" and self.placement.get(str(ev["name"])) == host:
                self._pids[str(ev["name"])] = int(ev["pid"])
            elif op == "exit" and self.placement.get(str(ev["name"])) == host:
                name = str(ev["name"])
                self._codes[name] = int(ev["returncode"])
                if ev.get("cause"):
                    log.warning("%s on host %s: %s", name, host, ev["cause"])
                event = ExitEvent(name, int(ev["pid"]), int(ev["returncode"]), bool(ev["expected"]))
            self._changed.notify_all()
            sinks = list(self._sinks)
        if event is not None:
            for s in sinks:
                s.put(event)

    def _send(self, host: str, **req: Any) -> None:
        self._pubs[host].put(pickle.dumps(req, protocol=pickle.HIGHEST_PROTOCOL))

    def _wait(self, done: Any, timeout: float) -> bool:
        end = time.monotonic() + timeout
        with self._lock:
            while not done():
                left = end - time.monotonic()
                if left <= 0:
                    return False
                self._changed.wait(min(left, 0.5))
            return True

    # -- start ---------------------------------------------------------------------------------

    def start(self, *, preload: Sequence[str], lease_ms: int | None) -> None:
        """Wait for every host to join, then have each open its router and fork server."""
        if not self._wait(lambda: self._joined >= set(self.hosts), JOIN_TIMEOUT_S):
            missing = sorted(set(self.hosts) - self._joined)
            raise SupervisorError(
                f"hosts {', '.join(missing)} did not join within {JOIN_TIMEOUT_S:.0f} s "
                "(start `netguide host --join ...` there)"
            )
        zid = str(self.session.info.zid())
        for name, h in self.hosts.items():
            access = None
            if self.gate.security.acl:
                access = link_grant(access_rules(self.keys, h.procs), self.keys, zid)
            self._send(
                name,
                op="setup",
                run=self.keys.run,
                local=h.endpoint,
                dictionary=self.gate.credentials(h.procs) or None,
                access=access,
                preload=tuple(preload),
                lease_ms=lease_ms,
            )

        def all_ready() -> bool:
            return all(h.ready or h.error for h in self.hosts.values())

        ok = self._wait(all_ready, JOIN_TIMEOUT_S)
        bad = [f"{h.name}: {h.error}" for h in self.hosts.values() if h.error]
        if bad or not ok:
            raise SupervisorError("hosts not set up: " + ("; ".join(bad) or "no answer in time"))

    # -- what the skeleton calls -----------------------------------------------------------------

    @property
    def server_pid(self) -> int | None:
        return self.local.server_pid

    def host_of(self, name: str) -> str | None:
        """The other host ``name`` runs on (``None``: this one)."""
        host = self.placement.get(name)
        return host if host in self.hosts else None

    def watch_exits(self, sink: queue.Queue[Any]) -> None:
        self.local.watch_exits(sink)
        with self._lock:
            self._sinks.append(sink)

    def share(self, key: str, value: Any) -> None:
        self.local.share(key, value)
        for name in self.hosts:
            self._send(name, op="share", key=key, value=value)

    def spawn(
        self, name: str, target: str, cfg: Any = None, *, log_path: Any = None, env: Any = None
    ) -> int:
        host = self.host_of(name)
        if host is None:
            return self.local.spawn(name, target, cfg, log_path=log_path, env=env)
        if isinstance(cfg, dict) and isinstance(cfg.get("spec"), dict):
            cfg = {**cfg, "spec": {**cfg["spec"], "connect": [self.hosts[host].endpoint]}}
        with self._lock:
            self._pids[name] = 0
            self._codes[name] = None
        self._send(host, op="spawn", name=name, target=target, cfg=cfg)
        return 0

    def wait_ready(
        self,
        q: queue.Queue[Any],
        expected: Collection[str],
        timeout: float,
        on_ready: Callable[[int], None] | None = None,
    ) -> set[str]:
        """As :meth:`Supervisor.wait_ready`: the tokens of every host come through the routers."""
        return self.local.wait_ready(q, expected, timeout, on_ready)

    def pids(self) -> dict[str, int]:
        """Every child ever spawned, on every host: name -> pid (0: not reported yet)."""
        out = self.local.pids()
        with self._lock:
            out.update(self._pids)
        return out

    def running(self) -> dict[str, int]:
        out = self.local.running()
        with self._lock:
            out.update({n: self._pids[n] for n, c in self._codes.items() if c is None})
        return out

    def wait_exit(self, name: str, timeout: float) -> int | None:
        if self.host_of(name) is None:
            return self.local.wait_exit(name, timeout)
        self._wait(lambda: self._codes.get(name) is not None, timeout)
        with self._lock:
            return self._codes.get(name)

    def stopped(self, name: str) -> bool:
        """A child on this host: whether it is seen stopped; on another host the stop cannot
        be confirmed (the signal request may be lost with the link), so ``False``."""
        if self.host_of(name) is None:
            return self.local.stopped(name)
        return False

    def signal(self, name: str, sig: int, *, expected: bool = True) -> bool:
        host = self.host_of(name)
        if host is None:
            return self.local.signal(name, sig, expected=expected)
        with self._lock:
            if self._codes.get(name, 0) is not None:
                return False
        self._send(host, op="signal", name=name, sig=int(sig))
        return True

    def local_pids(self) -> list[int]:
        """This host's children, its fork server (the other hosts report by :meth:`memory`)."""
        return list(self.local.running().values()) + [self.local.server_pid or 0]

    def memory(self) -> dict[str, int]:
        """The other hosts' last reported memory (KiB, summed), and ask them again."""
        with self._lock:
            out = {
                k: sum(h.memory.get(k, 0) for h in self.hosts.values())
                for k in ("rss_kib", "pss_kib", "processes")
            }
        for name in self.hosts:
            self._send(name, op="sample")
        return out

    def shutdown(self) -> None:
        """Have every host end its children, then end this host's (the skeleton's ``with``)."""
        for name, h in self.hosts.items():
            if h.ready and not h.done:
                self._send(name, op="stop")
        if not self._wait(
            lambda: all(h.done or not h.ready for h in self.hosts.values()), HOST_STOP_TIMEOUT_S
        ):
            log.warning(
                "hosts did not report their children ended: %s",
                sorted(n for n, h in self.hosts.items() if h.ready and not h.done),
            )
        for token in self._tokens:
            token.undeclare()
        for sub in self._subs:
            sub.undeclare()
        with self._lock:
            for n, c in self._codes.items():
                if c is None:
                    self._codes[n] = -9
