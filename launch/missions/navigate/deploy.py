"""``netguide run`` for the navigate mission: every node and robot as its own process
(docs/runtime.md, "Navigation deployment")."""

from __future__ import annotations

import os
from pathlib import Path
from typing import Any

from netguide.launch.config.model import Config
from netguide.launch.deploy.hostserver import SECRET_ENV
from netguide.launch.deploy.placement import place
from netguide.launch.errors import InputError
from netguide.launch.navigation.deploy import Deployment
from netguide.launch.navigation.robotfaults import RobotFaults
from netguide.launch.navigation.simulate import build_network
from netguide.launch.scenarios import build_problem
from netguide.runtime.faults import parse_faults


def run_mission(cfg: Config, base: Path | None, out: Path) -> dict[str, Any]:
    """Launch the navigation of ``cfg`` as a multi-process deployment and write the run
    directory ``out``; return the summary. Raise :class:`RunFailed` when a process crashed (the
    run directory and its ``summary.json``, with ``failure``, are written first)."""
    if cfg.planner.kind != "maxplus":
        raise InputError(
            f"planner.kind: '{cfg.planner.kind}' is a one-process baseline; use netguide simulate"
        )
    try:
        faults = parse_faults(cfg.faults)
    except ValueError as err:
        raise InputError(str(err)) from err
    problem = build_problem(cfg, base)
    try:
        RobotFaults(faults, cfg.seed, len(problem.starts))  # robot ids in range
    except ValueError as err:
        raise InputError(f"field 'faults': {err}") from err
    network = build_network(cfg, problem)
    dep = Deployment(cfg, problem, network=network, faults=faults, out=out)
    if cfg.hosts:
        spread_over_hosts(dep, cfg)
    return dep.run()


def spread_over_hosts(dep: Deployment, cfg: Config) -> None:
    """Place ``dep``'s processes on the hosts of ``cfg`` (docs/runtime.md, "Across hosts")."""
    if not (cfg.security.auth and cfg.security.acl):
        raise InputError(
            "field 'hosts': needs security.auth and security.acl (hosts join with credentials, "
            "and only the orchestrator may send them requests)"
        )
    if cfg.security.tls:
        raise InputError("field 'hosts': not supported with security.tls yet")
    secret = os.environ.get(SECRET_ENV)
    if not secret:
        raise InputError(f"field 'hosts': set ${SECRET_ENV} (the password the hosts share)")
    dep.hosts = tuple((h.name, h.endpoint) for h in cfg.hosts)
    dep.host_secret = secret
    dep.placement = place(dep.network.neighbours, dep.initial, [h.name for h in cfg.hosts])
