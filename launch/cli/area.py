"""``netguide stp``: the area-patrol planner (Spanning-Tree Patrolling) as a tool.

``stp plan`` prints the minimal STC cycle (or, with ``--exact``, the minimal directed
Hamiltonian cycle found by CP-SAT under a time limit) and, with ``--positions``, the optimal
start points and assignment; ``--json`` prints the object of interfaces.md. ``stp simulate``
runs the single-process patrol (transit, patrol, events, robot loss) and writes a run
directory with ``config.yaml``, ``visits.csv`` and ``summary.json``.
"""

from __future__ import annotations

import argparse
import datetime as _dt
import json
from pathlib import Path
from typing import Any, Literal

from pydantic import ValidationError

from netguide.launch.cli.final import final_lines
from netguide.launch.config.area import (
    DEFAULT_STP_CONFIG,
    AreaRobots,
    GeneratedEvents,
    LossConfig,
    load_stp_simulate,
    parse_offset,
)
from netguide.launch.errors import InputError
from netguide.launch.missions.area.plan import load_area, make_plan, plan_figures, start_figures
from netguide.launch.missions.area.summary import summary_of
from netguide.patrol.area.grid import Cell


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
    try:
        return parse_offset(text)
    except ValueError as err:
        raise InputError(f"--offset: {err}") from None


# ---------------------------------------------------------------- stp plan


def _check_plan_args(args: argparse.Namespace) -> list[Cell] | None:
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
    return positions


def cmd_plan(args: argparse.Namespace) -> int:
    positions = _check_plan_args(args)
    grid, costs = load_area(args.map, args.costs)
    plan = make_plan(
        grid,
        costs,
        args.map,
        exact=args.exact,
        time_limit=args.time_limit or 20.0,
        offset=_parse_offset(args.offset),
        component=args.component,
        workers=args.workers,
    )
    k = len(positions) if positions is not None else (args.robots or 1)
    out = plan_figures(plan, k, "exact" if args.exact else "stc")
    if positions is not None:
        out.update(start_figures(plan, positions, args.bw, args.map))
    if args.json:
        print(json.dumps(out))
        return 0
    cycle = plan.cycle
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


def _overrides(args: argparse.Namespace, losses: list[LossConfig], seed: int) -> dict[str, Any]:
    """The section's fields the command line sets."""
    updates: dict[str, Any] = {}
    if args.map is not None:
        updates.update(map=str(Path(args.map).resolve()), grid=None)
    if args.costs is not None:
        updates["costs"] = str(Path(args.costs).resolve())
    if args.exact:
        updates["exact"] = True
    if args.positions is not None:
        updates["robots"] = AreaRobots(positions=parse_positions(args.positions))
    elif args.robots is not None:
        if args.robots < 1:
            raise InputError(f"--robots: must be >= 1, got {args.robots}")
        updates["robots"] = AreaRobots(count=args.robots)
    if args.events is not None:
        if args.events < 0:
            raise InputError(f"--events: must be >= 0, got {args.events}")
        updates["generate_events"] = GeneratedEvents(count=args.events, seed=seed)
    if args.lose is not None:
        try:
            r, t = args.lose.split("@")
            updates["losses"] = [*losses, LossConfig(robot=int(r), time=float(t))]
        except (ValueError, ValidationError):
            raise InputError(f"--lose: {args.lose!r} is not ROBOT@TIME") from None
    return updates


def cmd_simulate(args: argparse.Namespace) -> int:
    # the simulation's modules (and the navigation config they check) only for this command
    from netguide.launch.missions.area.simulate import run_simulation, write_stp_run

    head, section, base, name = load_stp_simulate(args.config)
    # generated events take the file's seed; --seed draws the random start cells
    section = section.model_copy(update=_overrides(args, section.losses, head.seed))
    if args.seed is not None:
        head = head.model_copy(update={"seed": args.seed})
    result, plan, wall = run_simulation(section, head.seed, base, name)
    summary = summary_of(result, plan, wall)
    stamp = _dt.datetime.now().strftime("%Y%m%d-%H%M%S-%f")
    out = Path(args.out) if args.out else Path("runs") / f"{stamp}-area-patrol"
    write_stp_run(out, head, section, result=result, summary=summary)
    final_lines(
        f"area patrol: {summary['robots']} robots, cycle {summary['cycle_length']:g}, interval "
        f"{summary['theorem5_interval']:g}, {len(summary['events'])} events, "
        f"{len(summary['losses'])} losses, {summary['collisions']} collisions -> {out}",
        out,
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
    sim.add_argument("config", nargs="?", help=f"YAML config (default: {DEFAULT_STP_CONFIG})")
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
