"""The read-only world of a navigation deployment, as every child process sees it.

The deployment builds the problem (roadmap, starts, goals), the sensor network and the
planner parameters once, in ``launch``, and shares them with the fork server
(:mod:`netguide.runtime.shared`) before any node or robot is forked: every child inherits the
very same objects (copy-on-write pages), so all processes plan on bit-identical data and none
pays for building it.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

from netguide.nodes.network import SensorNetwork
from netguide.nodes.planner import PlannerParams
from netguide.nodes.problem import Problem
from netguide.runtime.shared import shared

#: the key the world is shared under in the fork server
WORLD_KEY = "navigate-world"


@dataclass(frozen=True)
class World:
    problem: Problem
    network: SensorNetwork
    params: PlannerParams


def load_world(cfg: dict[str, Any]) -> World:
    """The world shared by the fork server under ``cfg["world"]``."""
    key = cfg.get("world")
    world = shared(key) if isinstance(key, str) else None
    if not isinstance(world, World):
        raise ValueError(f"no world shared under {key!r}: a deployment shares it before forking")
    return world
