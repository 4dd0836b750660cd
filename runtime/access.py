"""Who may join a deployment and what each process may say (runtime.md, "Security";
docs/runtime.md "Security").

:func:`fresh_credentials` makes one Zenoh user/password per process of a run; the router
gets them as its dictionary, each child only its own (handed over in memory by the fork
server). :func:`access_rules` turns the key scheme's :meth:`~netguide.runtime.keys.Keys.writes`
into the router's ``access_control`` config: by default nothing is allowed; every
authenticated process may subscribe to the run's keys and receive them, and may put (and
declare a liveliness token) only on the keys that carry its own name. The orchestrator is
the router's own session, which the rules do not filter: it alone writes ``ctl/**``.
"""

from __future__ import annotations

import secrets
from collections.abc import Iterable, Mapping
from dataclasses import dataclass, field
from typing import Any

from netguide.runtime.keys import Keys, split_proc

#: what any authenticated process of the run may do on every key of the run
_READ = ["declare_subscriber", "declare_liveliness_subscriber", "liveliness_query"]
_DELIVER = ["put", "delete", "liveliness_token"]


def user_of(proc: str) -> str:
    """The Zenoh user name of process ``<role>/<id>``: ``<role>.<id>``."""
    role, ident = split_proc(proc)
    return f"{role}.{ident}"


@dataclass(frozen=True)
class Credential:
    user: str
    password: str = field(repr=False)


def fresh_credentials(procs: Iterable[str]) -> dict[str, Credential]:
    """A new user/password for every process name (128 random bits each)."""
    return {p: Credential(user_of(p), secrets.token_urlsafe(16)) for p in procs}


def dictionary(creds: Mapping[str, Credential]) -> dict[str, str]:
    """The router's ``{user: password}``."""
    return {c.user: c.password for c in creds.values()}


def access_rules(keys: Keys, procs: Iterable[str]) -> dict[str, Any]:
    """The router's ``access_control`` config for the processes ``procs`` of run ``keys``."""
    procs = sorted(set(procs))
    users = [user_of(p) for p in procs]
    run_exprs = [keys.everything_expr(), keys.alive_root_expr()]
    rules: list[dict[str, Any]] = [
        {
            "id": "read",
            "permission": "allow",
            "flows": ["ingress", "egress"],
            "messages": _READ,
            "key_exprs": run_exprs,
        },
        {
            "id": "deliver",
            "permission": "allow",
            "flows": ["egress"],
            "messages": _DELIVER,
            "key_exprs": run_exprs,
        },
    ]
    subjects: list[dict[str, Any]] = [{"id": "members", "usernames": users}]
    policies: list[dict[str, Any]] = [{"rules": ["read", "deliver"], "subjects": ["members"]}]
    for i, (proc, user) in enumerate(zip(procs, users, strict=True)):
        rules.append(
            {
                "id": f"own{i}",
                "permission": "allow",
                "flows": ["ingress"],
                "messages": ["put", "delete"],
                "key_exprs": list(keys.writes(proc)),
            }
        )
        rules.append(
            {
                "id": f"token{i}",
                "permission": "allow",
                "flows": ["ingress"],
                "messages": ["liveliness_token"],
                "key_exprs": list(keys.tokens(proc)),
            }
        )
        subjects.append({"id": f"u{i}", "usernames": [user]})
        policies.append({"rules": [f"own{i}", f"token{i}"], "subjects": [f"u{i}"]})
    return {
        "enabled": True,
        "default_permission": "deny",
        "rules": rules,
        "subjects": subjects,
        "policies": policies,
    }


@dataclass(frozen=True)
class Security:
    """The ``security`` section of a config: authentication, access rules, TLS."""

    auth: bool = True
    acl: bool = True
    tls: bool = False
    #: paths of a CA certificate and key to sign the router's certificate (default: a CA
    #: made for the run)
    tls_ca: str | None = None
    tls_ca_key: str | None = None

    def __post_init__(self) -> None:
        if self.acl and not self.auth:
            raise ValueError("security: acl needs auth (the rules name authenticated users)")


class Gate:
    """The door of one run: the credentials of its processes ``procs`` and the router that
    checks them (:meth:`router`), and each child's own session spec (:meth:`spec_for`).

    A process not named at start-up cannot join an authenticated run (the router reads its
    dictionary once); a restarted process gets the credentials it had.
    """

    def __init__(
        self,
        security: Security,
        keys: Keys,
        procs: Iterable[str],
        *,
        hosts: Mapping[str, Iterable[str]] | None = None,
        host_secret: str | None = None,
    ) -> None:
        self.security = security
        self.keys = keys
        self.procs = tuple(sorted(set(procs)))
        self._creds = fresh_credentials(self.procs) if security.auth else {}
        #: other hosts (name -> the processes placed there) and their shared password
        #: (docs/runtime.md, "Across hosts")
        self.hosts = {name: tuple(p) for name, p in (hosts or {}).items()}
        self._host_secret = host_secret
        if self.hosts and not (security.auth and host_secret):
            raise ValueError("hosts need security.auth and the hosts' shared password")

    def credentials(self, procs: Iterable[str]) -> dict[str, str]:
        """The ``{user: password}`` of the processes ``procs`` (a host router's dictionary)."""
        return dictionary({p: self._creds[p] for p in procs if p in self._creds})

    def router(self, **kw: Any) -> Any:
        """Open the run's router (a :class:`~netguide.runtime.session.Router`)."""
        from netguide.runtime.session import Router

        sec = self.security
        tls = None
        if sec.tls:
            from netguide.runtime.tls import run_authority

            given = None if sec.tls_ca is None else (sec.tls_ca, sec.tls_ca_key or "")
            tls = run_authority(ca=given)
        creds = dictionary(self._creds) if sec.auth else None
        access = access_rules(self.keys, self.procs) if sec.acl else None
        if self.hosts:
            from netguide.runtime.hostlink import host_grant, host_user

            creds = {**(creds or {}), **{host_user(h): str(self._host_secret) for h in self.hosts}}
            if access is not None:
                access = host_grant(access, self.keys, self.hosts)
        return Router(credentials=creds, access=access, tls=tls, **kw)

    def spec_for(self, spec: Mapping[str, Any], proc: str) -> dict[str, Any]:
        """``spec`` (a client spec as a dict) with the credentials of ``proc``."""
        out = dict(spec)
        cred = self._creds.get(proc)
        if self.security.auth:
            if cred is None:
                raise ValueError(f"{proc} has no credentials in this run")
            out["user"], out["password"] = cred.user, cred.password
        return out
