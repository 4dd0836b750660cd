"""The keys and access rules that link a host's router to the orchestrator's (docs/runtime.md,
"Across hosts").

A host's daemon authenticates as ``host.<name>`` (the password every host and the orchestrator
share). Its keys are under ``ng/hosts/<name>``: the orchestrator puts its requests on
``.../fork`` and declares the liveliness token ``@ng/hosts/<name>/run/<run>`` while the run
lives; the host puts its events on ``.../event``.

:func:`host_grant` adds to the orchestrator's router what user ``host.<name>`` may do: read
the run (its router carries the subscriptions of its processes), put and declare tokens on the
keys of the processes placed on that host only, and speak on its own host keys. :func:`link_grant`
adds to a host's router that everything of the run may come and go over the link to the
orchestrator's router (matched by its Zenoh id), while each local process keeps its own rules.
"""

from __future__ import annotations

import copy
from collections.abc import Iterable, Mapping
from typing import Any

from netguide.runtime.keys import Keys

HOST_ROOT = "ng/hosts"
#: every message kind a router link carries
_LINK_MESSAGES = [
    "put",
    "delete",
    "declare_subscriber",
    "declare_queryable",
    "query",
    "reply",
    "liveliness_token",
    "declare_liveliness_subscriber",
    "liveliness_query",
]
_READ = ["declare_subscriber", "declare_liveliness_subscriber", "liveliness_query"]


def control_endpoint(join: str) -> str:
    """The endpoint a host's daemon reaches the orchestrator on: ``join`` itself, or over TCP
    on the same address and port when the router link is ``udp/`` (the control requests must
    not be lost; the run's messages may)."""
    proto, sep, rest = join.partition("/")
    return f"tcp/{rest}" if sep and proto == "udp" else join


def host_user(name: str) -> str:
    """The Zenoh user of host ``name``'s daemon and router link."""
    return f"host.{name}"


def fork_key(name: str) -> str:
    return f"{HOST_ROOT}/{name}/fork"


def event_key(name: str) -> str:
    return f"{HOST_ROOT}/{name}/event"


def run_token(name: str, run: str) -> str:
    return f"@{HOST_ROOT}/{name}/run/{run}"


def run_token_expr(name: str) -> str:
    return f"@{HOST_ROOT}/{name}/run/*"


def host_grant(
    acl: Mapping[str, Any], keys: Keys, hosts: Mapping[str, Iterable[str]]
) -> dict[str, Any]:
    """``acl`` (an ``access_control`` config) with the rules of every host of ``hosts``
    (name -> the processes placed there)."""
    out = copy.deepcopy(dict(acl))
    run_exprs = [keys.everything_expr(), keys.alive_root_expr()]
    for name, procs in sorted(hosts.items()):
        own = f"{HOST_ROOT}/{name}"
        writes = [e for p in sorted(procs) for e in keys.writes(p)]
        tokens = [e for p in sorted(procs) for e in keys.tokens(p)]
        rules = [
            ("read", ["ingress", "egress"], _READ, run_exprs),
            ("deliver", ["egress"], ["put", "delete", "liveliness_token"], run_exprs),
            ("puts", ["ingress"], ["put", "delete"], writes + [event_key(name)]),
            ("tokens", ["ingress"], ["liveliness_token"], tokens),
            ("ctl", ["ingress", "egress"], _READ, [f"{own}/**", f"@{own}/**"]),
            ("ctl-in", ["egress"], ["put", "liveliness_token"], [fork_key(name), f"@{own}/**"]),
        ]
        ids = []
        for tag, flows, messages, exprs in rules:
            rid = f"host-{name}-{tag}"
            ids.append(rid)
            out["rules"].append(
                {
                    "id": rid,
                    "permission": "allow",
                    "flows": flows,
                    "messages": messages,
                    "key_exprs": exprs,
                }
            )
        out["subjects"].append({"id": f"host-{name}", "usernames": [host_user(name)]})
        out["policies"].append({"rules": ids, "subjects": [f"host-{name}"]})
    return out


def link_grant(acl: Mapping[str, Any], keys: Keys, router_zid: str) -> dict[str, Any]:
    """``acl`` (a host router's ``access_control`` config) letting every message of the run
    pass the link to the router whose Zenoh id is ``router_zid``."""
    out = copy.deepcopy(dict(acl))
    out["rules"].append(
        {
            "id": "link",
            "permission": "allow",
            "flows": ["ingress", "egress"],
            "messages": _LINK_MESSAGES,
            "key_exprs": [keys.everything_expr(), keys.alive_root_expr()],
        }
    )
    out["subjects"].append({"id": "link", "zids": [router_zid]})
    out["policies"].append({"rules": ["link"], "subjects": ["link"]})
    return out
