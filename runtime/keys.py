"""The key scheme of a deployment (runtime.md, "Keys").

Every key lives under one deployment prefix ``ng/<run>``; process names are ``<role>/<id>``
(:func:`proc_name`). :class:`Keys` builds keys and key expressions for one run;
:func:`parse_key` turns a concrete key back into a :class:`ParsedKey`; :func:`link_of` names
the destination process of a key (for per-link fault injection).
"""

from __future__ import annotations

import re
from dataclasses import dataclass
from typing import Literal, TypeAlias

ROOT = "ng"
ALIVE_ROOT = "@ng"

#: one key chunk: letters, digits, ``_``, ``-`` and ``.``; never a wildcard or a ``/``
_CHUNK = re.compile(r"^[A-Za-z0-9_.\-]+$")

Ident: TypeAlias = int | str
KeyKind = Literal[
    "inbox", "ping", "report", "confirm", "action", "state", "peer", "ctl", "metrics", "alive"
]


class KeySchemeError(ValueError):
    """A key or key part that does not follow the scheme."""


def chunk(value: Ident, what: str = "key part") -> str:
    """Return ``value`` as one validated key chunk, or raise :class:`KeySchemeError`."""
    if isinstance(value, bool):
        raise KeySchemeError(f"{what}: a bool is not a key part ({value!r})")
    text = str(value)
    if not _CHUNK.match(text):
        raise KeySchemeError(f"{what}: {text!r} is not a key chunk (letters, digits, _ - . only)")
    return text


def proc_name(role: str, ident: Ident) -> str:
    """The process name ``<role>/<id>`` used as ``src`` in envelopes and in fault links."""
    return f"{chunk(role, 'role')}/{chunk(ident, 'id')}"


def split_proc(name: str) -> tuple[str, str]:
    """Split a process name ``<role>/<id>`` into its two parts."""
    parts = name.split("/")
    if len(parts) != 2:
        raise KeySchemeError(f"process name {name!r} is not <role>/<id>")
    return chunk(parts[0], "role"), chunk(parts[1], "id")


@dataclass(frozen=True)
class Keys:
    """Keys and key expressions of one deployment ``run``."""

    run: str

    def __post_init__(self) -> None:
        chunk(self.run, "run")

    @property
    def prefix(self) -> str:
        return f"{ROOT}/{self.run}"

    # -- node inbox: node to neighbour node --------------------------------------------------
    def inbox(self, dst: Ident, src: Ident, phase: str) -> str:
        """``ng/<run>/n/<dst>/from/<src>/<phase>``: what node ``src`` sends node ``dst``."""
        return (
            f"{self.prefix}/n/{chunk(dst, 'dst')}/from/{chunk(src, 'src')}/{chunk(phase, 'phase')}"
        )

    def inbox_expr(self, dst: Ident, src: Ident | None = None, phase: str | None = None) -> str:
        """The inbox of ``dst``: from every sender (``*``) or one, in every phase or one."""
        s = "*" if src is None else chunk(src, "src")
        p = "*" if phase is None else chunk(phase, "phase")
        return f"{self.prefix}/n/{chunk(dst, 'dst')}/from/{s}/{p}"

    # -- node <-> its robots -----------------------------------------------------------------
    def ping(self, node: Ident) -> str:
        return f"{self.prefix}/n/{chunk(node, 'node')}/ping"

    def ping_expr(self) -> str:
        """Every node's ping (a robot that does not know its owner yet)."""
        return f"{self.prefix}/n/*/ping"

    def report(self, node: Ident, robot: Ident) -> str:
        return f"{self.prefix}/n/{chunk(node, 'node')}/report/{chunk(robot, 'robot')}"

    def report_expr(self, node: Ident) -> str:
        """All reports addressed to ``node``."""
        return f"{self.prefix}/n/{chunk(node, 'node')}/report/*"

    def confirm(self, node: Ident, robot: Ident) -> str:
        """``ng/<run>/n/<node>/confirm/<robot>``: the robot's confirmation of its action."""
        return f"{self.prefix}/n/{chunk(node, 'node')}/confirm/{chunk(robot, 'robot')}"

    def confirm_expr(self, node: Ident) -> str:
        """All confirmations addressed to ``node``."""
        return f"{self.prefix}/n/{chunk(node, 'node')}/confirm/*"

    def action(self, robot: Ident, node: Ident) -> str:
        """``ng/<run>/r/<robot>/action/<node>``: node ``node``'s action for ``robot`` (the
        writer is in the key, so the router's rules hold whoever owns the robot)."""
        return f"{self.prefix}/r/{chunk(robot, 'robot')}/action/{chunk(node, 'node')}"

    def action_expr(self, robot: Ident) -> str:
        """Every node's actions for ``robot`` (the robot checks the writer is its owner)."""
        return f"{self.prefix}/r/{chunk(robot, 'robot')}/action/*"

    def state(self, robot: Ident) -> str:
        return f"{self.prefix}/r/{chunk(robot, 'robot')}/state"

    def peer(self, dst: Ident, src: Ident, phase: str) -> str:
        """``ng/<run>/r/<dst>/from/<src>/<phase>``: what robot ``src`` sends robot ``dst``
        (the patrol missions' team protocols; navigation robots only talk to nodes)."""
        return (
            f"{self.prefix}/r/{chunk(dst, 'dst')}/from/{chunk(src, 'src')}/{chunk(phase, 'phase')}"
        )

    def peer_expr(self, dst: Ident) -> str:
        """Everything robots send robot ``dst``."""
        return f"{self.prefix}/r/{chunk(dst, 'dst')}/from/*/*"

    def state_expr(self) -> str:
        """Every robot's telemetry (the monitor's subscription)."""
        return f"{self.prefix}/r/*/state"

    # -- control, metrics, liveliness --------------------------------------------------------
    def ctl(self, verb: str) -> str:
        return f"{self.prefix}/ctl/{chunk(verb, 'verb')}"

    def ctl_expr(self) -> str:
        return f"{self.prefix}/ctl/**"

    def metrics(self, proc: str) -> str:
        """``ng/<run>/metrics/<role>.<id>`` for process name ``<role>/<id>``."""
        role, ident = split_proc(proc)
        return f"{self.prefix}/metrics/{role}.{ident}"

    def metrics_expr(self) -> str:
        return f"{self.prefix}/metrics/*"

    def alive(self, role: str, ident: Ident) -> str:
        return f"{ALIVE_ROOT}/{self.run}/alive/{chunk(role, 'role')}/{chunk(ident, 'id')}"

    def alive_expr(self, role: str | None = None) -> str:
        r = "*" if role is None else chunk(role, "role")
        return f"{ALIVE_ROOT}/{self.run}/alive/{r}/*"

    def everything_expr(self) -> str:
        """Every data key of the run (not liveliness)."""
        return f"{self.prefix}/**"

    def alive_root_expr(self) -> str:
        """Every liveliness key of the run."""
        return f"{ALIVE_ROOT}/{self.run}/**"

    # -- who may write what (the router's access rules) ------------------------------------
    def writes(self, proc: str) -> tuple[str, ...]:
        """The key expressions process ``proc`` (``<role>/<id>``) may put on: only keys that
        carry its own name (runtime.md, "Security"). A node writes its neighbours' inboxes
        ``n/*/from/<me>/*``, its own ``n/<me>/*`` (ping) and ``r/*/*/<me>`` (actions, and any
        other node-to-robot kind keyed ``r/<robot>/<kind>/<node>``); a robot writes
        ``n/*/*/<me>`` (reports, and any robot-to-node kind keyed ``n/<node>/<kind>/<robot>``),
        its own ``r/<me>/*`` (state) and ``r/*/from/<me>/*`` (peer messages). Every process
        writes its own metrics key. The orchestrator is the router's own session: nobody
        else may write ``ctl/**``."""
        role, me = split_proc(proc)
        p = self.prefix
        own = [f"{p}/metrics/{role}.{me}"]
        if role == "node":
            own += [f"{p}/n/*/from/{me}/*", f"{p}/n/{me}/*", f"{p}/r/*/*/{me}"]
        elif role == "robot":
            own += [f"{p}/n/*/*/{me}", f"{p}/r/{me}/*", f"{p}/r/*/from/{me}/*"]
        return tuple(own)

    def tokens(self, proc: str) -> tuple[str, ...]:
        """The liveliness token process ``proc`` may declare: its own."""
        role, me = split_proc(proc)
        return (self.alive(role, me),)


@dataclass(frozen=True)
class ParsedKey:
    """A concrete key taken apart. Unused fields are ``None``.

    ``node`` is the addressed node (inbox ``dst``, ping, report) or the writing node of an
    action key; ``peer`` the sending node of
    an inbox key or the sending robot of a peer key; ``robot`` the robot of a
    report/action/state key or the addressed robot of a peer key; ``name`` the ``phase`` of an
    inbox or peer key, the ``verb`` of a ctl key, the process of a metrics key (``role/id``) or
    the ``role/id`` of a liveliness key.
    """

    kind: KeyKind
    run: str
    node: str | None = None
    peer: str | None = None
    robot: str | None = None
    name: str | None = None


def parse_key(key: str) -> ParsedKey:
    """Parse a concrete key of the scheme; raise :class:`KeySchemeError` for anything else."""
    parts = key.split("/")
    if any(not p or "*" in p for p in parts):
        raise KeySchemeError(f"key {key!r} is not a concrete key")
    if len(parts) < 3:
        raise KeySchemeError(f"key {key!r} is too short for the scheme")
    root, run, area, *rest = parts
    chunk(run, "run")
    if root == ALIVE_ROOT:
        if area == "alive" and len(rest) == 2:
            return ParsedKey("alive", run, name=proc_name(rest[0], rest[1]))
        raise KeySchemeError(f"liveliness key {key!r} is not @ng/<run>/alive/<role>/<id>")
    if root != ROOT:
        raise KeySchemeError(f"key {key!r} is not under {ROOT}/")
    for p in rest:
        chunk(p)
    if area == "n" and rest:
        node = rest[0]
        if len(rest) == 4 and rest[1] == "from":
            return ParsedKey("inbox", run, node=node, peer=rest[2], name=rest[3])
        if len(rest) == 2 and rest[1] == "ping":
            return ParsedKey("ping", run, node=node)
        if len(rest) == 3 and rest[1] == "report":
            return ParsedKey("report", run, node=node, robot=rest[2])
        if len(rest) == 3 and rest[1] == "confirm":
            return ParsedKey("confirm", run, node=node, robot=rest[2])
    elif area == "r" and len(rest) == 4 and rest[1] == "from":
        return ParsedKey("peer", run, robot=rest[0], peer=rest[2], name=rest[3])
    elif area == "r" and len(rest) == 3 and rest[1] == "action":
        return ParsedKey("action", run, node=rest[2], robot=rest[0])
    elif area == "r" and len(rest) == 2 and rest[1] == "state":
        return ParsedKey("state", run, robot=rest[0])
    elif area == "ctl" and len(rest) == 1:
        return ParsedKey("ctl", run, name=rest[0])
    elif area == "metrics" and len(rest) == 1:
        role, dot, ident = rest[0].partition(".")
        if dot and role and ident:
            return ParsedKey("metrics", run, name=f"{role}/{ident}")
    raise KeySchemeError(f"key {key!r} does not follow the ng/<run>/... scheme")


def token_of(key: str, role: str) -> int | None:
    """The numeric id of the ``role`` process whose liveliness token ``key`` is, or None (not
    a token key of the scheme, another role, or an id that is not a number)."""
    try:
        name = parse_key(key).name
    except KeySchemeError:
        return None
    if name is None or not name.startswith(f"{role}/"):
        return None
    ident = name.split("/", 1)[1]
    return int(ident) if ident.isdigit() else None


def link_of(key: str) -> str:
    """The destination process of a key, for per-link faults.

    ``node/<dst>`` for inbox, report and confirm keys, ``robot/<id>`` for action and peer keys,
    ``monitor/*`` for state, ``orchestrator/*`` for metrics, and ``*`` for the broadcasts
    (ping, ctl) whose receivers the sender does not know.
    """
    p = parse_key(key)
    if p.kind in ("inbox", "report", "confirm"):
        return f"node/{p.node}"
    if p.kind in ("action", "peer"):
        return f"robot/{p.robot}"
    if p.kind == "state":
        return "monitor/*"
    if p.kind == "metrics":
        return "orchestrator/*"
    return "*"
