"""Zenoh session configuration for every process, and the deployment's router.

Topology (runtime.md, "Processes"): a star. The orchestrator opens a session in ``router`` mode
listening on ``tcp/127.0.0.1:<free port>``; every node and robot is a ``client`` connected to
it. Multicast and gossip scouting are off, so nothing is discovered that the config does not
name, and two deployments on one machine never meet.

:func:`zenoh_config` is the one config builder; :class:`SessionSpec` is the same thing as a
small frozen value that pickles (and turns into a plain dict) so it can travel to a forked
child, which calls :meth:`SessionSpec.to_config` itself (a session opened before a fork is
dead in the child). :class:`Router` starts the router session on a port the OS picked.

Authentication (optional): a client names ``user``/``password``; the router names a
``dictionary_file`` of ``user:password`` lines (``Router(credentials={...})`` writes one, mode
0600, in a private temporary directory, and removes it as soon as the router is open: Zenoh
reads it once). A wrong password, or none, is refused at ``open``. ``Router(access=...)``
adds the ``access_control`` rules of :func:`netguide.runtime.access.access_rules`
(docs/runtime.md, "Security").
"""

from __future__ import annotations

import json
import logging
import os
import re
import shutil
import socket
import tempfile
import time
from collections.abc import Mapping, Sequence
from dataclasses import asdict, dataclass, field
from typing import TYPE_CHECKING, Any, Literal

if TYPE_CHECKING:
    from netguide.runtime.tls import Authority

log = logging.getLogger(__name__)

Mode = Literal["router", "client", "peer"]
_ENDPOINT = re.compile(r"^(tcp|udp|tls|quic|unixsock-stream)/.+$")
#: a frozen process is declared dead after this lease (the Zenoh default is 10 s)
DEFAULT_LEASE_MS = 2000
#: how many sessions the router takes, and how many handshakes it holds at once (Zenoh's
#: defaults, 1,000 and 100, refuse the connection storm of a large deployment's start-up)
ROUTER_MAX_SESSIONS = 4096
ROUTER_ACCEPT_PENDING = 4096
#: how long the router gives one handshake (Zenoh's default 10 s is too short when hundreds
#: of processes connect at once on two cores)
ROUTER_ACCEPT_TIMEOUT_MS = 60_000
#: a client that cannot open its session tries again after these pauses (seconds), then gives
#: up with the last error: a refused password fails in about 1 s, a handshake lost in a
#: start-up storm gets two more chances
OPEN_RETRY_S = (0.25, 1.0)
#: Zenoh's runtimes of a client process, all handed over to one worker thread (Zenoh's default
#: is six: app, acc, tx, net and two rx). A deployment runs hundreds of clients on a few cores,
#: where the extra threads only add switches between them (runtime.md "Zenoh settings"). A
#: ``ZENOH_RUNTIME`` already in the environment is kept.
CLIENT_RUNTIME = (
    "(rx: (handover: app), acc: (handover: app), tx: (handover: app), net: (handover: app), "
    "app: (worker_threads: 1))"
)


def free_port(host: str = "127.0.0.1") -> int:
    """A TCP port the OS reports free on ``host`` now (it may be taken again later)."""
    with socket.socket(socket.AF_INET, socket.SOCK_STREAM) as s:
        s.bind((host, 0))
        port: int = s.getsockname()[1]
        return port


def _endpoints(what: str, endpoints: Sequence[str]) -> list[str]:
    out = []
    for e in endpoints:
        if not isinstance(e, str) or not _ENDPOINT.match(e):
            raise ValueError(f"{what} endpoint {e!r} is not <proto>/<address> (tcp/127.0.0.1:7447)")
        out.append(e)
    return out


def zenoh_config(
    mode: Mode,
    *,
    connect: Sequence[str] = (),
    listen: Sequence[str] = (),
    lease_ms: int | None = DEFAULT_LEASE_MS,
    user: str | None = None,
    password: str | None = None,
    dictionary_file: str | None = None,
    multicast: bool = False,
    gossip: bool = False,
    shared_memory: bool = False,
    tls_root_ca: str | None = None,
    tls_listen: tuple[str, str] | None = None,
) -> Any:
    """Build the ``zenoh.Config`` of one process (the only place configs are made).

    ``tls_root_ca`` (a client's) is the base64 PEM of the CA to trust; ``tls_listen`` (the
    router's) the base64 PEM key and certificate it listens with.

    Shared memory is off unless asked for: every session that negotiates it takes 8 of the
    router's shared-memory counters, and the router has about 2,800, so from about the 350th
    client every handshake is refused (docs/runtime.md "Scale on one host"). A router holds
    :data:`ROUTER_ACCEPT_PENDING` handshakes for up to :data:`ROUTER_ACCEPT_TIMEOUT_MS` each
    and takes :data:`ROUTER_MAX_SESSIONS` sessions."""
    import zenoh

    if mode not in ("router", "client", "peer"):
        raise ValueError(f"zenoh mode {mode!r} is not router, client or peer")
    if mode == "client" and not connect:
        raise ValueError("a zenoh client needs a connect endpoint (the router's)")
    if (user is None) != (password is None):
        raise ValueError("zenoh authentication needs both user and password")
    if lease_ms is not None and lease_ms < 100:
        raise ValueError(f"zenoh lease_ms {lease_ms} is below 100 ms")
    conf = zenoh.Config()

    def put(key: str, value: Any) -> None:
        conf.insert_json5(key, json.dumps(value))

    put("mode", mode)
    put("connect/endpoints", _endpoints("connect", connect))
    put("listen/endpoints", _endpoints("listen", listen))
    put("scouting/multicast/enabled", multicast)
    put("scouting/gossip/enabled", gossip)
    if lease_ms is not None:
        put("transport/link/tx/lease", int(lease_ms))
    if user is not None:
        put("transport/auth/usrpwd/user", user)
        put("transport/auth/usrpwd/password", password)
    if dictionary_file is not None:
        put("transport/auth/usrpwd/dictionary_file", dictionary_file)
    put("transport/shared_memory/enabled", bool(shared_memory))
    if mode == "router":
        put("transport/unicast/max_sessions", ROUTER_MAX_SESSIONS)
        put("transport/unicast/accept_pending", ROUTER_ACCEPT_PENDING)
        put("transport/unicast/accept_timeout", ROUTER_ACCEPT_TIMEOUT_MS)
    if tls_root_ca is not None:
        put("transport/link/tls/root_ca_certificate_base64", tls_root_ca)
    if tls_listen is not None:
        put("transport/link/tls/listen_private_key_base64", tls_listen[0])
        put("transport/link/tls/listen_certificate_base64", tls_listen[1])
    return conf


@dataclass(frozen=True)
class SessionSpec:
    """The arguments of :func:`zenoh_config` as a value (picklable, ``to_dict``-able)."""

    mode: Mode = "client"
    connect: tuple[str, ...] = ()
    listen: tuple[str, ...] = ()
    lease_ms: int | None = DEFAULT_LEASE_MS
    user: str | None = None
    password: str | None = field(default=None, repr=False)
    dictionary_file: str | None = None
    multicast: bool = False
    gossip: bool = False
    shared_memory: bool = False
    tls_root_ca: str | None = field(default=None, repr=False)

    def to_config(self) -> Any:
        return zenoh_config(
            self.mode,
            connect=self.connect,
            listen=self.listen,
            lease_ms=self.lease_ms,
            user=self.user,
            password=self.password,
            dictionary_file=self.dictionary_file,
            multicast=self.multicast,
            gossip=self.gossip,
            shared_memory=self.shared_memory,
            tls_root_ca=self.tls_root_ca,
        )

    def open(self) -> Any:
        """Open a ``zenoh.Session`` with this spec; a failed open is tried again after each
        pause of :data:`OPEN_RETRY_S`, then its last error is raised."""
        import zenoh

        if self.mode == "client":  # read once, when the process's first session opens
            os.environ.setdefault("ZENOH_RUNTIME", CLIENT_RUNTIME)
        for pause in (*OPEN_RETRY_S, None):
            try:
                return zenoh.open(self.to_config())
            except zenoh.ZError as err:
                if pause is None:
                    raise
                log.debug("zenoh open failed (%s); again in %.2f s", err, pause)
                time.sleep(pause)
        raise AssertionError("unreachable")

    def to_dict(self) -> dict[str, Any]:
        d = asdict(self)
        d["connect"], d["listen"] = list(self.connect), list(self.listen)
        return d

    @classmethod
    def from_dict(cls, d: Mapping[str, Any]) -> SessionSpec:
        unknown = set(d) - set(cls.__dataclass_fields__)
        if unknown:
            raise ValueError(f"session spec: unknown fields {sorted(unknown)}")
        kw = dict(d)
        for k in ("connect", "listen"):
            if k in kw:
                kw[k] = tuple(kw[k])
        return cls(**kw)


@dataclass(frozen=True)
class RouterLinks:
    """How a router joins other hosts' routers (docs/runtime.md, "Across hosts"): the
    endpoints it also listens on for them, those it connects to, and the
    ``user``/``password`` it authenticates with where it connects; ``local``, when given, is
    the endpoint its own clients connect to (instead of ``tcp/<host>:<port>``)."""

    local: str | None = None
    listen: tuple[str, ...] = ()
    connect: tuple[str, ...] = ()
    user: str | None = None
    password: str | None = field(default=None, repr=False)


class Router:
    """The deployment's router: a Python Zenoh session in ``router`` mode.

    It listens on ``tcp/<host>:<port>`` (a free port from the OS unless ``port`` is given) with
    scouting off. ``credentials`` (``{user: password}``) turns user/password authentication on;
    ``access`` is an ``access_control`` config; ``tls`` (the run's
    :class:`~netguide.runtime.tls.Authority`) makes it listen on ``tls/<host>:<port>`` and
    hands its clients the CA to trust. ``links`` (:class:`RouterLinks`) links it to the routers
    of other hosts.
    Use :meth:`client_spec` for the spec every client gets, and
    :meth:`netguide.runtime.zenoh_transport.ZenohTransport.on_router` to use the
    router's own session as a transport (the orchestrator's subscriptions).
    """

    def __init__(
        self,
        host: str = "127.0.0.1",
        port: int | None = None,
        *,
        credentials: Mapping[str, str] | None = None,
        access: Mapping[str, Any] | None = None,
        tls: Authority | None = None,
        lease_ms: int | None = DEFAULT_LEASE_MS,
        attempts: int = 5,
        links: RouterLinks | None = None,
    ) -> None:
        import zenoh

        self.host = host
        self.lease_ms = lease_ms
        self.tls = tls
        proto = "tls" if tls is not None else "tcp"
        self._tmp: str | None = None
        dictionary = None
        if credentials:
            self._tmp = tempfile.mkdtemp(prefix="ng-router-")
            dictionary = os.path.join(self._tmp, "credentials")
            fd = os.open(dictionary, os.O_WRONLY | os.O_CREAT | os.O_EXCL, 0o600)
            with os.fdopen(fd, "w") as f:
                for user, pw in credentials.items():
                    if ":" in user or "\n" in user + pw:
                        raise ValueError(f"router credentials: bad user name {user!r}")
                    f.write(f"{user}:{pw}\n")
        last: Exception | None = None
        links = links or RouterLinks()
        for _ in range(1 if port is not None or links.local else attempts):
            p = port if port is not None else free_port(host)
            local = links.local or f"{proto}/{host}:{p}"
            conf = zenoh_config(
                "router",
                listen=(local, *links.listen),
                connect=links.connect,
                user=links.user,
                password=links.password,
                lease_ms=lease_ms,
                dictionary_file=dictionary,
                tls_listen=None
                if tls is None
                else (tls.b64(tls.router_key_pem), tls.b64(tls.router_cert_pem)),
            )
            if access is not None:
                conf.insert_json5("access_control", json.dumps(dict(access)))
            try:
                self.session = zenoh.open(conf)
            except zenoh.ZError as err:  # the port was taken between asking and binding
                last = err
                log.debug("router on port %s: %s", p, err)
                continue
            self.port = p
            self.endpoint = local
            break
        else:
            self._cleanup()
            raise RuntimeError(f"could not start a zenoh router on {host}: {last}")
        self._cleanup()  # the router has read its dictionary: no copy of it stays on disk

    def client_spec(
        self, user: str | None = None, password: str | None = None, **kw: Any
    ) -> SessionSpec:
        """The spec of a client of this router."""
        return SessionSpec(
            mode="client",
            connect=(self.endpoint,),
            lease_ms=self.lease_ms,
            user=user,
            password=password,
            tls_root_ca=None if self.tls is None else self.tls.b64(self.tls.ca_pem),
            **kw,
        )

    def _cleanup(self) -> None:
        if self._tmp is not None:
            shutil.rmtree(self._tmp, ignore_errors=True)
            self._tmp = None

    def close(self) -> None:
        import zenoh

        session = getattr(self, "session", None)
        try:
            if session is not None and not session.is_closed():
                session.close()
        except zenoh.ZError as err:  # a linked router that does not answer (a lossy link)
            log.debug("router close: %s", err)
        finally:
            self._cleanup()

    def __enter__(self) -> Router:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()
