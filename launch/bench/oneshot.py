"""``netguide bench navigate --suite oneshot``: the paper-analog one-shot MAPF instances, our
planner's solved fraction, soc/lb and makespan beside PIBT's and LaCAM3's (bench.md "The
one-shot suite").

Every robot is on its start at cycle 0 (``robots.entry: present``) and parks on its goal
(``on_arrival: stay``). An instance is *solved* when every robot is on its goal at the same
time within the cycle cap (200 on the paper-analog settings, 300 on random-32-32-10) with no
collision; the run stops there, so its makespan is that cycle. No stall cut-off: a run goes on
to the cap unless solved. Each instance is one ``simulate`` in a worker (``run_jobs``).
"""

from __future__ import annotations

import csv
import itertools
import json
import time
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import numpy as np

from netguide.launch.bench.anchors import ANALOG, ANCHORS_FILE, RANDOM32
from netguide.launch.bench.instances import mapf_config
from netguide.launch.bench.navigate import (
    ANALOG_AGENTS,
    Job,
    Options,
    run_jobs,
    shared_data,
)
from netguide.launch.errors import InputError

#: the optional MAPF setting: random-32-32-10 with 200 agents, instance k = scenario random-(k+1)
RANDOM = "random-32-32-10"
RANDOM_AGENTS = 200
RANDOM_SCENS = 5
SETTINGS = (*ANALOG_AGENTS, RANDOM)
#: the settings run when none is named (the paper-analog ones)
DEFAULT_SETTINGS = tuple(ANALOG_AGENTS)
CAP = {RANDOM: 300}
ANALOG_CAP = 200
#: the anchor solvers shown beside ours
SHOWN = ("PIBT", "LaCAM3 2 s")

#: a row's columns, in bench.csv's order
COLUMNS = (
    "setting",
    "instance",
    "robots",
    "solved",
    "home",
    "home_max",
    "makespan",
    "makespan_lb",
    "soc",
    "lb",
    "soc_over_lb",
    "moves_over_lb",
    "mean_cost_ratio",
    "cycles",
    "collisions",
    "planning_p50_ms",
    "planning_p95_ms",
    "wall_s",
    "error",
)


def parse_settings(items: Sequence[str]) -> tuple[str, ...]:
    """``--settings`` values (repeatable, comma-separated; ``all``: every setting); none
    named: the paper-analog settings."""
    names = [x.strip() for item in items for x in item.split(",") if x.strip()]
    if not names:
        return DEFAULT_SETTINGS
    out: list[str] = []
    for name in names:
        picked = SETTINGS if name == "all" else (name,)
        for p in picked:
            if p not in SETTINGS:
                raise InputError(
                    f"--settings {name}: unknown setting (one of {', '.join(SETTINGS)}, all)"
                )
            if p not in out:
                out.append(p)
    return tuple(out)


def _count(agents: Path) -> int:
    """The number of agents in an instance file (1 when it cannot be read: the run's row then
    says why)."""
    try:
        return max(1, len(json.loads(agents.read_text())["agents"]))
    except (OSError, ValueError, KeyError, TypeError):
        return 1


def one_config(setting: str, k: int, data: Path, opt: Options) -> dict[str, Any]:
    """The config of instance ``k`` of ``setting`` as the one-shot suite runs it."""
    if setting == RANDOM:
        mp_dir = data / "movingai"
        scen = mp_dir / "scen" / f"random-32-32-10-random-{k + 1}.scen"
        roadmap, sensors, robots = mp_dir / "maps" / "random-32-32-10.map", 36, RANDOM_AGENTS
        source = {"scen": str(scen)}
    else:
        pa = data / "paper-analog"
        agents = pa / setting / f"agents-{k:02d}.json"
        roadmap, sensors, robots = pa / f"{setting}.roadmap.json", 25, _count(agents)
        source = {"agents": str(agents)}
    cap = CAP.get(setting, ANALOG_CAP)
    return mapf_config(
        roadmap,
        source,
        seed=k + 1,
        sensors=opt.sensors[0] if opt.sensors else sensors,
        count=robots,
        planner=opt.planner,
        limits={"max_cycles": cap, "stall_cycles": cap},
    )


def oneshot_jobs(opt: Options) -> list[Job]:
    """One job per (setting, instance) of ``opt.settings`` x ``opt.instances``."""
    data = shared_data(opt.data)
    if data is None:
        raise InputError("bench --suite oneshot: cannot find shared/data (give --data DIR)")
    if not opt.instances:
        raise InputError(
            "bench --suite oneshot: --instances selects no instance (N counts instances: "
            "instance 0 alone is --instances 0-0)"
        )
    if len(opt.sensors) > 1:
        raise InputError("bench --suite oneshot: give one --sensors count (default 25, 36)")
    out = []
    for setting in opt.settings or DEFAULT_SETTINGS:
        for k in opt.instances:
            if setting == RANDOM and k >= RANDOM_SCENS:
                continue  # random-32-32-10 has 5 instances, 0-4
            cfg = one_config(setting, k, data, opt)
            src = Path(cfg["robots"].get("agents") or cfg["robots"]["scen"])
            if not src.is_file():
                raise InputError(f"bench --suite oneshot: {setting} has no instance {k} ({src})")
            n = cfg["robots"]["count"]
            out.append(
                Job("oneshot", setting, {"setting": setting, "instance": k, "robots": n}, cfg)
            )
    return out


def oneshot_row(raw: dict[str, Any]) -> dict[str, Any]:
    """A bench row of ``run_job`` as the suite's row: makespan, soc and the ratios only for a
    solved instance (they are undefined while a robot is away from its goal)."""
    row: dict[str, Any] = {k: raw.get(k) for k in COLUMNS}
    solved = bool(raw.get("solved")) and not raw.get("error")
    row["solved"] = solved
    row["soc"] = raw.get("sum_of_costs")
    row["mean_cost_ratio"] = raw.get("path_ratio")
    if not solved:
        for k in ("makespan", "soc", "soc_over_lb", "moves_over_lb", "mean_cost_ratio"):
            row[k] = None
    return row


def _mean(rows: Sequence[dict[str, Any]], key: str) -> float | None:
    vals = [r[key] for r in rows if r.get(key) is not None]
    return float(np.mean(vals)) if vals else None


def _f(x: float | None, nd: int = 3) -> str:
    return "—" if x is None else f"{x:.{nd}f}"


def setting_summary(setting: str, rows: Sequence[dict[str, Any]]) -> dict[str, Any]:
    """One setting's figures: solved k/n, means over the solved instances, and the anchors."""
    solved = [r for r in rows if r["solved"]]
    left = [r for r in rows if not r["solved"] and not r.get("error")]
    out: dict[str, Any] = {
        "setting": setting,
        "robots": rows[0]["robots"] if rows else None,
        "instances": len(rows),
        "solved": len(solved),
        "makespan": _mean(solved, "makespan"),
        "makespan_lb": _mean(solved, "makespan_lb"),
        "soc_over_lb": _mean(solved, "soc_over_lb"),
        "moves_over_lb": _mean(solved, "moves_over_lb"),
        "mean_cost_ratio": _mean(solved, "mean_cost_ratio"),
        "home_unsolved": _mean(left, "home"),
        "collisions": sum(r.get("collisions") or 0 for r in rows),
        "errors": sum(1 for r in rows if r.get("error")),
        "wall_s": _mean(rows, "wall_s"),
    }
    for solver in SHOWN:
        out.update(_anchor(setting, solver))
    return out


def _anchor(setting: str, solver: str) -> dict[str, Any]:
    key = solver.split()[0]
    if setting == RANDOM:
        name = "LaCAM3, 10 s" if key == "LaCAM3" else solver
        return {
            f"{key}_solved": f"{RANDOM_SCENS}/{RANDOM_SCENS}",
            f"{key}_makespan": None,
            f"{key}_soc_over_lb": RANDOM32[name][RANDOM_AGENTS],
        }
    a = next(x for x in ANALOG[setting] if x.solver == solver)
    return {
        f"{key}_solved": f"{a.solved}/{a.of}",
        f"{key}_makespan": a.makespan,
        f"{key}_soc_over_lb": a.soc_over_lb,
    }


def settings_table(summaries: Sequence[dict[str, Any]]) -> list[str]:
    lines = [
        "| setting | robots | solved | robots home (unsolved, mean) | makespan (lb) | soc/lb | "
        "moves/lb | mean cost ratio | collisions | wall s / instance | PIBT: solved, makespan, "
        "soc/lb | LaCAM3: solved, makespan, soc/lb |",
        "|---|---|---|---|---|---|---|---|---|---|---|---|",
    ]
    for s in summaries:
        anchors = [
            f"{s[f'{k}_solved']}, {_f(s[f'{k}_makespan'], 1)}, {_f(s[f'{k}_soc_over_lb'])}"
            for k in ("PIBT", "LaCAM3")
        ]
        lines.append(
            f"| {s['setting']} | {s['robots']} | {s['solved']}/{s['instances']} | "
            f"{_f(s['home_unsolved'], 1)} | {_f(s['makespan'], 1)} ({_f(s['makespan_lb'], 1)}) | "
            f"{_f(s['soc_over_lb'])} | {_f(s['moves_over_lb'])} | {_f(s['mean_cost_ratio'])} | "
            f"{s['collisions']} | {_f(s['wall_s'], 1)} | {anchors[0]} | {anchors[1]} |"
        )
    return lines


def instance_table(rows: Sequence[dict[str, Any]]) -> list[str]:
    lines = [
        "| setting | instance | solved | home (most at once) | makespan (lb) | soc | lb | "
        "soc/lb | moves/lb | cycles | wall s |",
        "|---|---|---|---|---|---|---|---|---|---|---|",
    ]
    for r in rows:
        if r.get("error"):
            lines.append(f"| {r['setting']} | {r['instance']} | error | {r['error']} |||||||")
            continue
        ms = "—" if r["makespan"] is None else str(r["makespan"])
        lines.append(
            f"| {r['setting']} | {r['instance']} | {'yes' if r['solved'] else 'no'} | "
            f"{r['home']}/{r['robots']} ({r['home_max']}) | {ms} ({r['makespan_lb']}) | "
            f"{'—' if r['soc'] is None else r['soc']} | {r['lb']} | {_f(r['soc_over_lb'])} | "
            f"{_f(r['moves_over_lb'])} | {r['cycles']} | {_f(r['wall_s'], 1)} |"
        )
    return lines


def _csv(path: Path, rows: Sequence[dict[str, Any]]) -> None:
    with open(path, "w", newline="") as fh:
        w = csv.DictWriter(fh, fieldnames=list(rows[0]) if rows else list(COLUMNS))
        w.writeheader()
        w.writerows(rows)


def write_oneshot(out: Path, rows: list[dict[str, Any]], *, opt: Options, wall: float) -> None:
    """``bench.csv`` (one row per instance), ``summary.csv`` (one per setting, with the
    anchors) and ``bench.md`` (both tables)."""
    out.mkdir(parents=True, exist_ok=True)
    keyf = lambda r: SETTINGS.index(r["setting"])  # noqa: E731
    rows = sorted(rows, key=lambda r: (keyf(r), r["instance"]))
    summaries = [
        setting_summary(g[0]["setting"], g)
        for g in (list(x) for _, x in itertools.groupby(rows, key=keyf))
    ]
    _csv(out / "bench.csv", rows)
    _csv(out / "summary.csv", summaries)
    md = [
        "# netguide bench navigate --suite oneshot",
        "",
        f"{len(rows)} instances, {opt.jobs} jobs in parallel, {wall:.0f} s wall. Planner "
        f"overrides: {json.dumps(opt.planner) if opt.planner else 'none'}. Every robot present "
        "at cycle 0 and parked on its goal; solved: every robot on its goal at once within "
        f"{ANALOG_CAP} cycles ({CAP[RANDOM]} on {RANDOM}), no collision.",
        "",
        "## Per setting",
        "",
        *settings_table(summaries),
        "",
        f"Ours: solved k of the instances run; makespan, soc/lb, moves/lb and mean cost ratio "
        f"are means over our solved instances. The anchors' figures are from {ANCHORS_FILE} of "
        "the benchmark data: solved out of all 25 instances and means over the instances *that "
        "solver* solved (the file gives no per-instance figures, so where the solved sets "
        f"differ the means are over different instances). {RANDOM}: {RANDOM_AGENTS} agents, "
        "the LaCAM3 column is LaCAM3 with 10 s.",
        "",
        "## Per instance",
        "",
        *instance_table(rows),
        "",
        "home: robots on their goals in the last frame (most at once: the most on their goals "
        "in any one frame).",
    ]
    (out / "bench.md").write_text("\n".join(md) + "\n")


def oneshot(out: Path, opt: Options, progress: bool = True) -> list[dict[str, Any]]:
    """Run the suite into ``out`` and return its rows."""
    jobs = oneshot_jobs(opt)
    t0 = time.monotonic()
    out.mkdir(parents=True, exist_ok=True)
    raw = run_jobs(jobs, opt.jobs, progress, out / "bench-rows.jsonl")
    rows = [oneshot_row(r) for r in raw]
    write_oneshot(out, rows, opt=opt, wall=time.monotonic() - t0)
    return rows
