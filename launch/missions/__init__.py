"""The missions: each one's ``simulate`` and ``run`` (deployment) entry points, in one table.

``netguide simulate`` and ``netguide run`` (and the bench) choose a mission through
:data:`MISSIONS`. A mission's modules are imported when it is chosen, so one command does not
pay for the others' imports.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING, Any

from netguide.launch.errors import InputError

if TYPE_CHECKING:  # the config models load slowly: ``netguide stp plan`` does without them
    from netguide.launch.config.model import Config

#: ``(cfg, base, out) -> summary``: run ``cfg`` and write the run directory ``out``
Entry = Callable[["Config", Path | None, Path], dict[str, Any]]


def _simulate_navigate(cfg: Config, base: Path | None, out: Path) -> dict[str, Any]:
    from netguide.launch.missions.navigate.simulate import simulate_mission

    return simulate_mission(cfg, base, out)


def _deploy_navigate(cfg: Config, base: Path | None, out: Path) -> dict[str, Any]:
    from netguide.launch.missions.navigate.deploy import run_mission

    return run_mission(cfg, base, out)


def _simulate_area(cfg: Config, base: Path | None, out: Path) -> dict[str, Any]:
    from netguide.launch.missions.area.simulate import simulate_mission

    return simulate_mission(cfg, base, out)


def _deploy_area(cfg: Config, base: Path | None, out: Path) -> dict[str, Any]:
    from netguide.launch.missions.area.deploy import run_mission

    return run_mission(cfg, base, out)


def _simulate_fence(cfg: Config, base: Path | None, out: Path) -> dict[str, Any]:
    from netguide.launch.missions.fence.simulate import simulate_mission

    return simulate_mission(cfg, base, out)


def _deploy_fence(cfg: Config, base: Path | None, out: Path) -> dict[str, Any]:
    from netguide.launch.missions.fence.deploy import run_mission

    return run_mission(cfg, base, out)


@dataclass(frozen=True)
class Mission:
    """What ``netguide simulate`` and ``netguide run`` call for one mission."""

    simulate: Entry
    deploy: Entry


MISSIONS: dict[str, Mission] = {
    "navigate": Mission(simulate=_simulate_navigate, deploy=_deploy_navigate),
    "area-patrol": Mission(simulate=_simulate_area, deploy=_deploy_area),
    "fence-patrol": Mission(simulate=_simulate_fence, deploy=_deploy_fence),
}


def mission_of(cfg: Config) -> Mission:
    """The entry points of ``cfg.mission`` (an unknown one is an :class:`InputError`)."""
    try:
        return MISSIONS[cfg.mission]
    except KeyError as err:
        known = ", ".join(sorted(MISSIONS))
        raise InputError(f"mission: unknown mission '{cfg.mission}' (known: {known})") from err


def simulate_mission(cfg: Config, base: Path | None, out: Path) -> dict[str, Any]:
    """``netguide simulate``: run ``cfg`` in one process and write the run directory ``out``."""
    return mission_of(cfg).simulate(cfg, base, out)


def run_deployment(cfg: Config, base: Path | None, out: Path) -> dict[str, Any]:
    """``netguide run``: launch ``cfg`` as processes and write the run directory ``out``; raise
    ``RunFailed`` when a process crashed (the run directory is written first)."""
    if cfg.hosts and cfg.mission != "navigate":
        raise InputError(f"field 'hosts': mission {cfg.mission} runs on one host only")
    return mission_of(cfg).deploy(cfg, base, out)
