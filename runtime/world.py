"""The read-only world of a navigation deployment, as every child process sees it.

The orchestrator builds the problem (roadmap, starts, goals), the sensor network and the
planner parameters once, and hands them to the fork server (``Supervisor.share``) before any
node or robot is forked: every child inherits the very same objects (copy-on-write pages), so
all processes plan on bit-identical data and none pays for building it. A child started any
other way (a test calling a shell directly) rebuilds the world from the config it was given.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING, Any

if TYPE_CHECKING:
    from netguide.launch.scenarios import Problem
    from netguide.nodes.network import SensorNetwork
    from netguide.nodes.planner import PlannerParams

#: the key the world is shared under in the fork server
WORLD_KEY = "navigate-world"


@dataclass(frozen=True)
class World:
    problem: Problem
    network: SensorNetwork
    params: PlannerParams


def build_world(config: dict[str, Any], base: str | None) -> World:
    """Build the world from a config (``Config.model_dump(mode="json")``)."""
    from netguide.launch.config.model import Config
    from netguide.launch.missions.navigate.simulate import build_network, planner_params
    from netguide.launch.scenarios import build_problem

    cfg = Config.model_validate(config)
    problem = build_problem(cfg, Path(base) if base else None)
    return World(problem, build_network(cfg, problem), planner_params(cfg))


def load_world(cfg: dict[str, Any]) -> World:
    """The world shared by the fork server under ``cfg["world"]``, or one built from
    ``cfg["config"]`` (and ``cfg["base"]``) when nothing was shared."""
    from netguide.launch.deploy.forkserver import shared

    key = cfg.get("world")
    world = shared(key) if isinstance(key, str) else None
    if isinstance(world, World):
        return world
    if "config" not in cfg:
        raise ValueError("no shared world and no config to build one from")
    return build_world(cfg["config"], cfg.get("base"))
