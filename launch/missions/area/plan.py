"""The area patrol's set-up (docs/area-patrol.md): load the area, plan the cycle (Generate_Cycle,
STP §3.2, or the exact cycle), place the robots and list the disturbances of a config section.
"""

from __future__ import annotations

import random
import time
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING, Any, Literal

from netguide.launch.config.area import AreaPatrolConfig, Component
from netguide.launch.errors import InputError
from netguide.patrol.area.blocks import BlockGraph, build_block_graph
from netguide.patrol.area.cycle import Cycle
from netguide.patrol.area.errors import STPError
from netguide.patrol.area.events import Event, generated_events
from netguide.patrol.area.finegraph import FineGraph
from netguide.patrol.area.grid import (
    Cell,
    CostLayers,
    Grid,
    grid_from_array,
    load_costs_npz,
    load_grid,
    uniform_costs,
)
from netguide.patrol.area.initialization import initialize
from netguide.patrol.area.simulate import RobotLoss
from netguide.patrol.area.stc import generate_cycle

if TYPE_CHECKING:
    from netguide.patrol.area.exact import ExactResult


@dataclass(frozen=True)
class Plan:
    grid: Grid
    costs: CostLayers
    blocks: BlockGraph
    cycle: Cycle
    stc_length: float
    exact: ExactResult | None
    wall_s: float


@dataclass(frozen=True)
class Setup:
    """What a patrol run starts from: the plan, the robots' cells, the disturbances."""

    plan: Plan
    positions: list[Cell]
    events: list[Event]
    losses: list[RobotLoss]


def cell_json(c: Cell) -> list[int]:
    return [int(c[0]), int(c[1])]


def load_area(
    map_path: str, costs_path: str | None, option: str = "--map"
) -> tuple[Grid, CostLayers]:
    try:
        grid = load_grid(map_path)
    except STPError as err:
        raise InputError(f"{option} {map_path}: {err}") from err
    if costs_path is None:
        return grid, uniform_costs((grid.height, grid.width))
    try:
        return grid, load_costs_npz(costs_path, (grid.height, grid.width))
    except STPError as err:
        raise InputError(f"--costs {costs_path}: {err}") from err


def make_plan(
    grid: Grid,
    costs: CostLayers,
    source: str,
    *,
    exact: bool = False,
    time_limit: float = 20.0,
    offset: Cell | Literal["auto"] = "auto",
    component: Component = "error",
    workers: int = 2,
) -> Plan:
    start = time.perf_counter()
    try:
        blocks = build_block_graph(grid, source, offset, component)
    except STPError as err:
        raise InputError(str(err)) from err
    stc = generate_cycle(blocks, costs).cycle
    result = None
    cycle = stc
    if exact:
        from netguide.patrol.area.exact import exact_cycle  # OR-Tools loads slowly; only here

        result = exact_cycle(blocks, costs, stc, time_limit=time_limit, workers=workers)
        cycle = result.cycle
    return Plan(grid, costs, blocks, cycle, stc.length, result, time.perf_counter() - start)


def plan_figures(plan: Plan, robots: int, method: str) -> dict[str, Any]:
    """The cycle part of ``stp plan --json`` (interfaces.md "netguide stp")."""
    cycle = plan.cycle
    out: dict[str, Any] = {
        "world": cycle.world.value,
        "method": method,
        "length": cycle.length,
        "cycle": [cell_json(c) for c in cycle.cells],
        "stc_length": plan.stc_length,
        "lower_bound": plan.exact.lower_bound if plan.exact is not None else None,
        "covered_cells": plan.blocks.covered_cells,
        "free_cells": plan.blocks.free_cells,
        "frequency": robots / cycle.length,
        "left_out_cells": plan.blocks.left_out,
        "block_offset": list(plan.blocks.offset),
        "robots": robots,
        "plan_s": plan.wall_s,
    }
    if plan.exact is not None:
        out.update(gap=plan.exact.gap, optimal=plan.exact.optimal, solver=plan.exact.status)
    return out


def start_figures(plan: Plan, positions: list[Cell], bw: float, source: str) -> dict[str, Any]:
    """The start points and assignment of ``stp plan --positions`` (Initialization, STP §3.3)."""
    start = time.perf_counter()
    for p in positions:
        if not plan.grid.is_free(p):
            raise InputError(f"--positions: {list(p)} is not a free cell of {source}")
    try:
        init = initialize(FineGraph(plan.grid, plan.costs), plan.cycle, positions, bw)
    except STPError as err:
        raise InputError(f"--positions: {err}") from err
    return {
        "starts": [cell_json(p.cell) for p in init.points],
        "start_arcs": [p.arc for p in init.points],
        "assignment": {str(r): cell_json(init.start_of(r).cell) for r in range(len(positions))},
        "bottleneck": init.bottleneck,
        "travel_sum": init.total,
        "rotations": init.rotations,
        "spacing": init.spacing,
        "init_s": time.perf_counter() - start,
    }


def _area_of(section: AreaPatrolConfig, base: Path, source: str) -> tuple[Grid, CostLayers, str]:
    if section.map is not None:
        map_path = section.map if Path(section.map).is_absolute() else str(base / section.map)
        costs_path = None
        if section.costs is not None:
            costs = section.costs
            costs_path = costs if Path(costs).is_absolute() else str(base / costs)
        grid, layers = load_area(map_path, costs_path, option=f"{source}: map")
        return grid, layers, map_path
    if section.grid is not None:
        import numpy as np

        width, height = section.grid.width, section.grid.height
        grid = grid_from_array(np.ones((height, width), dtype=bool))
        return grid, uniform_costs((height, width)), f"grid {width}x{height}"
    raise InputError(f"{source}: give 'map' (a .map file) or 'grid' {{width, height}}")


def _positions(section: AreaPatrolConfig, grid: Grid, seed: int, source: str) -> list[Cell]:
    robots = section.robots
    if robots.positions is not None:
        positions: list[Cell] = [(p[0], p[1]) for p in robots.positions]
        if robots.count is not None and robots.count != len(positions):
            raise InputError(f"{source}: field 'robots': count and positions disagree")
        for p in positions:
            if not grid.is_free(p):
                raise InputError(f"{source}: field 'robots.positions': {list(p)} is not free")
        return positions
    free = grid.free_cells()
    count = robots.count or 1
    if count > len(free):
        raise InputError(f"{source}: field 'robots.count': more robots than free cells")
    return random.Random(seed).sample(free, count)


def prepare(section: AreaPatrolConfig, seed: int, base: Path, source: str) -> Setup:
    """Load the area, plan the cycle, place the robots and list the disturbances of
    ``section`` (``seed`` draws the random start cells)."""
    grid, costs, map_path = _area_of(section, base, source)
    plan = make_plan(
        grid,
        costs,
        map_path,
        exact=section.exact,
        time_limit=section.time_limit,
        offset=section.block_offset,
        component=section.component,
    )
    positions = _positions(section, grid, seed, source)
    k = len(positions)
    events = [Event((e.at[0], e.at[1]), e.time, e.handle, e.deadline) for e in section.events]
    g = section.generate_events
    events += generated_events(plan.cycle, k, n=g.count, seed=g.seed, every=g.every)
    for e in events:
        if e.at not in plan.cycle.index:
            raise InputError(f"{source}: field 'events': {list(e.at)} is not a patrolled cell")
    losses = [RobotLoss(x.robot, x.time) for x in section.losses]
    for x in losses:
        if x.robot >= k:
            raise InputError(f"{source}: field 'losses': no robot {x.robot} (k = {k})")
    return Setup(plan, positions, events, losses)
