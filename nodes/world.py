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
from netguide.runtime.bounds import Bounds, default_max_cycle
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


def world_bounds(world: World, max_cycles: int | None = None) -> Bounds:
    """The bounds every inbound message of ``world``'s processes is held to (docs/runtime.md,
    "Security"): its vertices, robots and nodes, cycles up to ``max_cycles`` (the run's
    limit; by default :func:`~netguide.runtime.bounds.default_max_cycle`), and max-plus rounds
    up to the planner's iteration limit (plus the first batch and the cut-off)."""
    p = world.problem
    vertices, robots = p.roadmap.n, len(p.starts)
    limit = max_cycles if max_cycles is not None else default_max_cycle(vertices, robots)
    return Bounds(
        vertices=vertices,
        robots=robots,
        nodes=world.network.m,
        max_cycle=int(limit),
        max_rounds=world.params.max_iterations + 2,
        select_rounds=world.params.select_rounds,
        follow_rounds=world.params.follow_rounds,
    )
