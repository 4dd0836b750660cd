"""``netguide stp``: the area-patrol planner (Spanning-Tree Patrolling) as a tool.

``stp plan`` prints the minimal STC cycle (or, with ``--exact``, the minimal directed
Hamiltonian cycle found by CP-SAT under a time limit) and, with ``--positions``, the optimal
start points and assignment; ``--json`` prints the object of interfaces.md. ``stp simulate``
runs the single-process patrol (transit, patrol, events, robot loss) and writes a run
directory with ``config.yaml``, ``visits.csv`` and ``summary.json``.
"""

from __future__ import annotations

import argparse
import csv
import datetime as _dt
import json
import math
import random
import time
from dataclasses import dataclass
from importlib import resources
from pathlib import Path
from typing import TYPE_CHECKING, Any, Literal, cast

import yaml
from pydantic import BaseModel, ConfigDict, Field, ValidationError

from netguide.launch.errors import InputError
from netguide.patrol.area.blocks import BlockGraph, Component, build_block_graph
from netguide.patrol.area.cycle import Cycle
from netguide.patrol.area.errors import STPError
from netguide.patrol.area.events import Event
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
from netguide.patrol.area.simulate import RobotLoss, SimulationResult, simulate_patrol
from netguide.patrol.area.stc import generate_cycle
from netguide.patrol.area.validate import validate_trajectories

if TYPE_CHECKING:
    from netguide.patrol.area.exact import ExactResult

DEFAULT_CONFIG = "stp-simulate.yaml"


# ---------------------------------------------------------------- shared pieces


def parse_positions(text: str, option: str = "--positions") -> list[Cell]:
    """``x,y;x,y;...`` -> cells."""
    out: list[Cell] = []
    for part in text.replace(" ", "").split(";"):
        if not part:
            continue
        try:
            x, y = (int(v) for v in part.split(","))
        except ValueError:
            raise InputError(f"{option}: {part!r} is not 'x,y' (integers)") from None
        out.append((x, y))
    if not out:
        raise InputError(f"{option}: no positions given")
    return out


def _parse_offset(text: str) -> Cell | Literal["auto"]:
    if text == "auto":
        return "auto"
    try:
        x, y = (int(v) for v in text.split(","))
    except ValueError:
        raise InputError(f"--offset: {text!r} is not 'auto' or 'x,y' with x, y in 0..1") from None
    if x not in (0, 1) or y not in (0, 1):
        raise InputError(f"--offset: {text!r}: x and y must be 0 or 1")
    return x, y


@dataclass(frozen=True)
class Plan:
    grid: Grid
    costs: CostLayers
    blocks: BlockGraph
    cycle: Cycle
    stc_length: float
    exact: ExactResult | None
    wall_s: float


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
    exact: bool = False,
    time_limit: float = 20.0,
    offset: Cell | Literal["auto"] = "auto",
    component: str = "error",
    workers: int = 2,
) -> Plan:
    start = time.perf_counter()
    try:
        if component not in ("error", "largest"):
            raise InputError(f"{source}: component must be 'error' or 'largest', not {component!r}")
        blocks = build_block_graph(grid, source, offset, cast(Component, component))
    except STPError as err:
        raise InputError(str(err)) from err
    stc = generate_cycle(blocks, costs)
    result = None
    cycle = stc.cycle
    if exact:
        from netguide.patrol.area.exact import exact_cycle  # OR-Tools loads slowly; only here

        result = exact_cycle(blocks, costs, stc.cycle, time_limit=time_limit, workers=workers)
        cycle = result.cycle
    return Plan(grid, costs, blocks, cycle, stc.cycle.length, result, time.perf_counter() - start)


def _cell(c: Cell) -> list[int]:
    return [int(c[0]), int(c[1])]


# ---------------------------------------------------------------- stp plan


def cmd_plan(args: argparse.Namespace) -> int:
    if args.time_limit is not None and not args.exact:
        raise InputError("--time-limit: only with --exact")
    if args.time_limit is not None and args.time_limit <= 0:
        raise InputError(f"--time-limit: must be > 0, got {args.time_limit}")
    if args.robots is not None and args.robots < 1:
        raise InputError(f"--robots: must be >= 1, got {args.robots}")
    if args.bw <= 0:
        raise InputError(f"--bw: must be > 0, got {args.bw}")
    positions = parse_positions(args.positions) if args.positions is not None else None
    if positions is not None and args.robots is not None and args.robots != len(positions):
        raise InputError(f"--robots {args.robots} but --positions lists {len(positions)} cells")
    grid, costs = load_area(args.map, args.costs)
    plan = make_plan(
        grid,
        costs,
        args.map,
        args.exact,
        args.time_limit or 20.0,
        _parse_offset(args.offset),
        args.component,
        args.workers,
    )
    k = len(positions) if positions is not None else (args.robots or 1)
    cycle = plan.cycle
    out: dict[str, Any] = {
        "world": cycle.world.value,
        "method": "exact" if args.exact else "stc",
        "length": cycle.length,
        "cycle": [_cell(c) for c in cycle.cells],
        "stc_length": plan.stc_length,
        "lower_bound": plan.exact.lower_bound if plan.exact is not None else None,
        "covered_cells": plan.blocks.covered_cells,
        "free_cells": plan.blocks.free_cells,
        "frequency": k / cycle.length,
        "left_out_cells": plan.blocks.left_out,
        "block_offset": list(plan.blocks.offset),
        "robots": k,
        "plan_s": plan.wall_s,
    }
    if plan.exact is not None:
        out.update(gap=plan.exact.gap, optimal=plan.exact.optimal, solver=plan.exact.status)
    if positions is not None:
        start = time.perf_counter()
        for p in positions:
            if not grid.is_free(p):
                raise InputError(f"--positions: {list(p)} is not a free cell of {args.map}")
        try:
            init = initialize(FineGraph(grid, costs), cycle, positions, args.bw)
        except STPError as err:
            raise InputError(f"--positions: {err}") from err
        out["starts"] = [_cell(p.cell) for p in init.points]
        out["start_arcs"] = [p.arc for p in init.points]
        out["assignment"] = {str(r): _cell(init.start_of(r).cell) for r in range(k)}
        out["bottleneck"] = init.bottleneck
        out["travel_sum"] = init.total
        out["rotations"] = init.rotations
        out["spacing"] = init.spacing
        out["init_s"] = time.perf_counter() - start
    if args.json:
        print(json.dumps(out))
    else:
        print(
            f"{args.map}: {out['method']} cycle, world {out['world']}, length {cycle.length:g} "
            f"over {out['covered_cells']} of {out['free_cells']} free cells "
            f"(STC {plan.stc_length:g}, {plan.wall_s:.2f} s)"
        )
        if plan.exact is not None:
            print(
                f"  exact: bound {plan.exact.lower_bound:g}, gap {100 * plan.exact.gap:.2f}%, "
                f"{plan.exact.status}"
            )
        print(f"  {k} robot(s): every cell visited every {cycle.length / k:g}")
        if positions is not None:
            for r in range(k):
                print(f"  robot {r} {list(positions[r])} -> {out['assignment'][str(r)]}")
            print(f"  bottleneck {out['bottleneck']:g}, sum {out['travel_sum']:g}")
    return 0


# ---------------------------------------------------------------- stp simulate


class _Model(BaseModel):
    model_config = ConfigDict(extra="forbid")


class EventCfg(_Model):
    at: tuple[int, int]
    time: float = Field(ge=0)
    handle: float = Field(gt=0)
    deadline: float = Field(gt=0)


class GeneratedEvents(_Model):
    count: int = Field(ge=0, default=0)
    seed: int = 0
    every: float | None = Field(default=None, gt=0)


class LossCfg(_Model):
    robot: int = Field(ge=0)
    time: float = Field(ge=0)


class GridCfg(_Model):
    width: int = Field(ge=2)
    height: int = Field(ge=2)


class RobotsCfg(_Model):
    count: int | None = Field(default=None, ge=1)
    positions: list[tuple[int, int]] | None = None


class SimConfig(_Model):
    mission: str = "area-patrol"
    seed: int = 1
    map: str | None = None
    grid: GridCfg | None = None
    costs: str | None = None
    offset: str = "auto"
    component: str = "error"
    exact: bool = False
    time_limit: float = Field(default=20.0, gt=0)
    bw: float = Field(default=1.0, gt=0)
    laps: float = Field(default=3.0, gt=0)
    robots: RobotsCfg = RobotsCfg(count=4)
    events: list[EventCfg] = []
    generate_events: GeneratedEvents = GeneratedEvents()
    losses: list[LossCfg] = []
    #: ``netguide run`` only: patrol time per lockstep cycle (nodes send each robot its moves
    #: of the last ``tick``); ignored in one process
    tick: float = Field(default=1.0, gt=0)


def _load_config(path: str | None) -> tuple[SimConfig, Path]:
    if path is None:
        text = resources.files("netguide.launch").joinpath("defaults", DEFAULT_CONFIG).read_text()
        base = Path.cwd()
        name = f"<default {DEFAULT_CONFIG}>"
    else:
        try:
            text = Path(path).read_text()
        except OSError as err:
            raise InputError(f"{path}: cannot read config ({err.strerror})") from err
        base = Path(path).resolve().parent
        name = path
    try:
        raw = yaml.safe_load(text) or {}
    except yaml.YAMLError as err:
        raise InputError(f"{name}: not valid YAML ({str(err).splitlines()[0]})") from err
    try:
        cfg = SimConfig.model_validate(raw)
    except ValidationError as err:
        e = err.errors()[0]
        where = ".".join(str(p) for p in e["loc"])
        raise InputError(f"{name}: field {where!r}: {e['msg']}") from None
    if cfg.mission != "area-patrol":
        raise InputError(f"{name}: field 'mission': must be 'area-patrol' for stp simulate")
    return cfg, base


def generated_events(cycle: Cycle, k: int, n: int, seed: int, every: float | None) -> list[Event]:
    """``n`` events of mixed urgency at random cycle cells, one every ``every`` (default 2L)."""
    rng = random.Random(seed)
    length = cycle.length
    gap = every if every is not None else 2 * length
    out = []
    for i in range(n):
        cell = cycle.cells[rng.randrange(len(cycle))]
        handle = rng.uniform(0.05, 0.8) * length / k
        kind = i % 3
        if kind == 0:  # plenty of time: cooperate
            deadline = length * rng.uniform(1.5, 3.0) + handle
        elif kind == 1:  # less than a round: single round
            deadline = handle + length * rng.uniform(0.3, 0.7)
        else:  # urgent: isolated when some robot is nearer than the next one along the cycle
            deadline = handle + rng.uniform(0.3, 0.9) * length / k
        out.append(Event(cell, (i + 1) * gap, handle, deadline))
    return out


@dataclass(frozen=True)
class Setup:
    """What a patrol run starts from: the plan, the robots' cells, the disturbances."""

    plan: Plan
    positions: list[Cell]
    events: list[Event]
    losses: list[RobotLoss]


def prepare(cfg: SimConfig, base: Path, cfg_name: str) -> Setup:
    """Load the area, plan the cycle, place the robots and list the disturbances of ``cfg``."""
    if cfg.map is not None:
        map_path = str((base / cfg.map) if not Path(cfg.map).is_absolute() else cfg.map)
        costs_path = None
        if cfg.costs is not None:
            costs_path = str(base / cfg.costs) if not Path(cfg.costs).is_absolute() else cfg.costs
        grid, costs = load_area(map_path, costs_path, option=f"{cfg_name}: map")
    elif cfg.grid is not None:
        import numpy as np

        grid = grid_from_array(np.ones((cfg.grid.height, cfg.grid.width), dtype=bool))
        costs = uniform_costs((grid.height, grid.width))
        map_path = f"grid {cfg.grid.width}x{cfg.grid.height}"
    else:
        raise InputError(f"{cfg_name}: give 'map' (a .map file) or 'grid' {{width, height}}")
    plan = make_plan(
        grid,
        costs,
        map_path,
        cfg.exact,
        cfg.time_limit,
        _parse_offset(cfg.offset),
        cfg.component,
    )
    rng = random.Random(cfg.seed)
    if cfg.robots.positions is not None:
        positions: list[Cell] = [tuple(p) for p in cfg.robots.positions]  # type: ignore[misc]
        if cfg.robots.count is not None and cfg.robots.count != len(positions):
            raise InputError(f"{cfg_name}: field 'robots': count and positions disagree")
        for p in positions:
            if not grid.is_free(p):
                raise InputError(f"{cfg_name}: field 'robots.positions': {list(p)} is not free")
    else:
        free = grid.free_cells()
        count = cfg.robots.count or 1
        if count > len(free):
            raise InputError(f"{cfg_name}: field 'robots.count': more robots than free cells")
        positions = rng.sample(free, count)
    k = len(positions)
    events = [Event((e.at[0], e.at[1]), e.time, e.handle, e.deadline) for e in cfg.events]
    g = cfg.generate_events
    events += generated_events(plan.cycle, k, g.count, g.seed, g.every)
    for e in events:
        if e.at not in plan.cycle.index:
            raise InputError(f"{cfg_name}: field 'events': {list(e.at)} is not a patrolled cell")
    losses = [RobotLoss(x.robot, x.time) for x in cfg.losses]
    for x in losses:
        if x.robot >= k:
            raise InputError(f"{cfg_name}: field 'losses': no robot {x.robot} (k = {k})")
    return Setup(plan, positions, events, losses)


def run_simulation(
    cfg: SimConfig, base: Path, cfg_name: str
) -> tuple[SimulationResult, Plan, float]:
    start = time.perf_counter()
    setup = prepare(cfg, base, cfg_name)
    plan = setup.plan
    try:
        result = simulate_patrol(
            plan.grid,
            plan.costs,
            plan.cycle,
            setup.positions,
            setup.events,
            setup.losses,
            bw=cfg.bw,
            laps=cfg.laps,
        )
    except STPError as err:
        raise InputError(f"{cfg_name}: {err}") from err
    return result, plan, time.perf_counter() - start


def _num(x: float | None) -> float | None:
    if x is None or (isinstance(x, float) and not math.isfinite(x)):
        return None
    return x


def summary_of(result: SimulationResult, plan: Plan, wall: float) -> dict[str, Any]:
    cyc = result.cycle
    k = len(result.paths)
    conflicts = validate_trajectories(plan.grid, plan.costs, result.paths, result.ends)
    overall = result.figures["overall"]
    per_cell = {
        f"{c[0]},{c[1]}": {"mean": sum(iv) / len(iv), "min": min(iv), "max": max(iv), "n": len(iv)}
        for c, iv in sorted(result.cell_intervals.items())
        if iv and c in cyc.index
    }
    t0 = result.patrol_start
    return {
        "mission": "area-patrol",
        "robots": k,
        "method": plan.cycle.method,
        "world": plan.cycle.world.value,
        "cycle_length": cyc.length,
        "stc_length": plan.stc_length,
        "lower_bound": plan.exact.lower_bound if plan.exact is not None else None,
        "covered_cells": plan.blocks.covered_cells,
        "free_cells": plan.blocks.free_cells,
        "left_out_cells": plan.blocks.left_out,
        "theorem5_interval": cyc.length / k,
        "bottleneck": result.init.bottleneck,
        "transit_time": t0,
        "end_time": result.end,
        "uniformity": overall.uniformity,
        "average_frequency": overall.average_frequency,
        "minimum_frequency": overall.minimum_frequency,
        "average_idleness": _num(overall.average_idleness),
        "worst_idleness": _num(overall.worst_idleness),
        "exploration_time": _num(overall.exploration_time),
        "idleness_note": "time-averaged idleness of a cell = sum(I^2) / (2 sum(I)) over its "
        "intervals I, i.e. half the interval when intervals are constant; worst idleness = "
        "largest interval",
        "phases": {
            name: {k2: _num(v) for k2, v in f.as_dict().items()}
            for name, f in result.figures.items()
        },
        "intervals": per_cell,
        "events": [
            {
                "at": _cell(e.event.at),
                "time": e.event.time,
                "handle": e.event.handle,
                "deadline": e.event.deadline,
                "kind": e.kind.value,
                "robots": e.robots,
                "d_min": _num(e.d_min),
                "dn_min": _num(e.dn_min),
                "handled": e.handled,
                "handled_on_time": e.handled_on_time,
                "finished_at": _num(e.finished_at),
                "recovery_time": e.recovery_time,
                "recovery_bound": e.recovery_bound,
                "worst_interval_increase": e.worst_interval_increase,
                "rounds": e.rounds,
                "seed_rounds": e.seed_rounds,
                "helpers": e.helpers,
                "leaver": e.leaver,
                "passes": len(e.passes),
                "deferred": e.deferred,
                "note": e.note,
            }
            for e in result.events
        ],
        "losses": [
            {
                "robot": x.robot,
                "time": x.time,
                "survivors": x.survivors,
                "reorganisation_time": x.reorganisation_time,
                "bound": x.bound,
                "within_bound": x.within_bound,
                "deferred": x.deferred,
            }
            for x in result.losses
        ],
        "collisions": len(conflicts),
        "conflicts": [str(c) for c in conflicts[:20]],
        "stuck": False,
        "wall_s": wall,
        "processes": 1,
    }


def write_run(out: Path, cfg: SimConfig, result: SimulationResult, summary: dict[str, Any]) -> None:
    out.mkdir(parents=True, exist_ok=True)
    (out / "config.yaml").write_text(yaml.safe_dump(cfg.model_dump(mode="json"), sort_keys=False))
    with (out / "visits.csv").open("w", newline="") as fh:
        w = csv.writer(fh)
        w.writerow(["time", "robot", "cell_or_point"])
        for v in result.visits:
            w.writerow([f"{v.time:.6g}", v.robot, f"{v.cell[0]},{v.cell[1]}"])
    (out / "summary.json").write_text(json.dumps(summary, indent=2) + "\n")


def cmd_simulate(args: argparse.Namespace) -> int:
    cfg, base = _load_config(args.config)
    name = args.config or f"<default {DEFAULT_CONFIG}>"
    updates: dict[str, Any] = {}
    if args.map is not None:
        updates.update(map=str(Path(args.map).resolve()), grid=None)
    if args.costs is not None:
        updates["costs"] = str(Path(args.costs).resolve())
    if args.seed is not None:
        updates["seed"] = args.seed
    if args.exact:
        updates["exact"] = True
    if args.positions is not None:
        updates["robots"] = RobotsCfg(positions=parse_positions(args.positions))
    elif args.robots is not None:
        if args.robots < 1:
            raise InputError(f"--robots: must be >= 1, got {args.robots}")
        updates["robots"] = RobotsCfg(count=args.robots)
    if args.events is not None:
        if args.events < 0:
            raise InputError(f"--events: must be >= 0, got {args.events}")
        updates["generate_events"] = GeneratedEvents(count=args.events, seed=cfg.seed)
    if args.lose is not None:
        try:
            r, t = args.lose.split("@")
            updates["losses"] = [*cfg.losses, LossCfg(robot=int(r), time=float(t))]
        except (ValueError, ValidationError):
            raise InputError(f"--lose: {args.lose!r} is not ROBOT@TIME") from None
    cfg = cfg.model_copy(update=updates)
    result, plan, wall = run_simulation(cfg, base, name)
    summary = summary_of(result, plan, wall)
    stamp = _dt.datetime.now().strftime("%Y%m%d-%H%M%S-%f")
    out = Path(args.out) if args.out else Path("runs") / f"{stamp}-area-patrol"
    write_run(out, cfg, result, summary)
    print(
        f"area patrol: {summary['robots']} robots, cycle {summary['cycle_length']:g}, interval "
        f"{summary['theorem5_interval']:g}, {len(summary['events'])} events, "
        f"{len(summary['losses'])} losses, {summary['collisions']} collisions -> {out}"
    )
    return 0


# ---------------------------------------------------------------- registration


def register(sub: Any) -> None:
    p = sub.add_parser("stp", help="area patrol by spanning trees (plan, simulate)")
    stp = p.add_subparsers(dest="stp_command", metavar="STP_COMMAND", parser_class=type(p))
    p.set_defaults(func=lambda _a: (p.print_help(), 2)[1])

    plan = stp.add_parser("plan", help="patrol cycle, start points and assignment")
    plan.add_argument("--map", required=True, help="movingai .map (or text / .npy) grid")
    plan.add_argument("--costs", help=".npz with north, south, east, west (or elevation)")
    plan.add_argument("--robots", type=int, help="number of robots K (default 1)")
    plan.add_argument("--positions", help="robot cells 'x,y;x,y;...' (gives starts/assignment)")
    plan.add_argument("--exact", action="store_true", help="minimal Hamiltonian cycle (CP-SAT)")
    plan.add_argument("--time-limit", type=float, help="seconds for --exact (default 20)")
    plan.add_argument("--json", action="store_true", help="print one JSON object")
    plan.add_argument("--bw", type=float, default=1.0, help="start point resolution BW")
    plan.add_argument("--offset", default="auto", help="2x2 block alignment: auto or x,y")
    plan.add_argument(
        "--component",
        choices=("error", "largest"),
        default="error",
        help="disconnected blocks: fail (default) or patrol the largest connected part",
    )
    plan.add_argument("--workers", type=int, default=2, help="CP-SAT workers for --exact")
    plan.set_defaults(func=cmd_plan)

    sim = stp.add_parser("simulate", help="single-process patrol run (writes a run directory)")
    sim.add_argument("config", nargs="?", help=f"YAML config (default: {DEFAULT_CONFIG})")
    sim.add_argument("--out", help="run directory (default runs/<timestamp>-area-patrol)")
    sim.add_argument("--map", help="movingai .map (overrides the config)")
    sim.add_argument("--costs", help=".npz cost layers (overrides the config)")
    sim.add_argument("--robots", type=int, help="number of robots, random free starts")
    sim.add_argument("--positions", help="robot cells 'x,y;x,y;...'")
    sim.add_argument("--seed", type=int, help="seed for random starts and events")
    sim.add_argument("--exact", action="store_true", help="patrol the exact cycle")
    sim.add_argument("--events", type=int, help="generate N events of mixed urgency")
    sim.add_argument("--lose", help="remove a robot: ROBOT@TIME (patrol clock)")
    sim.set_defaults(func=cmd_simulate)
