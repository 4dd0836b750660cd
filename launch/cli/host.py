"""``netguide host --join ENDPOINT --name NAME``: serve one host of a deployment across hosts
(docs/runtime.md, "Across hosts")."""

from __future__ import annotations

import argparse
import os
import re
from pathlib import Path
from typing import Any

from netguide.launch.deploy.hostserver import SECRET_ENV, HostError, serve_host
from netguide.launch.errors import InputError, RunFailed

_JOIN = re.compile(r"^(tcp|udp)/.+:[0-9]{1,5}$")


def register(sub: Any) -> None:
    p = sub.add_parser(
        "host",
        help="serve one host of a deployment across hosts: its router and fork server",
        description="Joins the orchestrator's router (the first host's endpoint of the run's "
        "`hosts:` config), then runs this host's Zenoh router, linked to it, and a fork server "
        f"for the processes placed here. The password is read from ${SECRET_ENV} (the same on "
        "every host and for `netguide run`). Serves one run, then exits.",
    )
    p.add_argument("--join", required=True, metavar="ENDPOINT", help="tcp/ADDR:PORT or udp/...")
    p.add_argument("--name", required=True, help="this host's name in the run's `hosts:`")
    p.add_argument("--logs", type=Path, default=None, help="the children's logs (default ./logs)")
    p.add_argument(
        "--wait", type=float, default=600.0, help="seconds to wait for the orchestrator and a run"
    )
    p.set_defaults(func=cmd_host)


def cmd_host(args: argparse.Namespace) -> int:
    if not _JOIN.match(args.join):
        raise InputError(f"--join {args.join!r}: not tcp/<address>:<port> or udp/<address>:<port>")
    if not re.match(r"^[a-z][a-z0-9-]{0,31}$", args.name):
        raise InputError(f"--name {args.name!r}: lower-case letters, digits and '-'")
    secret = os.environ.get(SECRET_ENV)
    if not secret:
        raise InputError(f"${SECRET_ENV} is not set (the password the hosts share)")
    if args.wait <= 0:
        raise InputError(f"--wait {args.wait}: must be above 0")
    logs = args.logs if args.logs is not None else Path("logs") / f"host-{args.name}"
    try:
        return serve_host(args.join, args.name, secret=secret, logs=logs, wait_s=args.wait)
    except HostError as err:
        raise RunFailed(f"host {args.name}: {err}") from err
