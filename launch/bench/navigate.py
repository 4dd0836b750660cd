"""``netguide bench navigate``: the seed's experiment grid and the MAPF benchmark, as tables.

Suites (interfaces.md "netguide bench"):

* ``paper``: the seed's environments (sparse urban, dense grid: boundary starts; sparse random:
  west-east) x sensors {16, 25, 36, 49, 64} x robots {25, 50, 75, 100} x backtrack penalty
  on/off x seeds, the seed's protocol (entry queues, ``on_arrival: exit``);
* ``mapf``: the movingai maps and scenarios and the paper-analog instances of
  ``shared/data`` with the agent counts of ``ANCHORS.md``, the MAPF protocol (every agent
  present from cycle 0, ``on_arrival: stay``);
* ``scale``: the dense grid with 25 sensors and up to 250 robots;
* ``quick``: a subset that runs in about a minute.

Every run is one ``simulate`` in a worker process; ``bench.csv`` has one row per run and
``bench.md`` the aggregated tables with the seed's and the anchors' figures beside ours.
Planning times measured with more than one job share the cores: use ``--jobs 1`` for timing.
"""

from __future__ import annotations

import csv
import itertools
import json
import logging
import multiprocessing as mp
import os
import time
from collections.abc import Iterable, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from netguide.launch.bench.anchors import ANALOG, RANDOM32
from netguide.launch.bench.cells import seeds_per_cell
from netguide.launch.bench.instances import mapf_config
from netguide.launch.bench.pool import init_worker
from netguide.launch.errors import InputError
from netguide.launch.progress import reporter

log = logging.getLogger(__name__)

PAPER_ENVS: dict[str, dict[str, Any]] = {
    "sparse-urban": {"roadmap": {"generator": "sparse-urban"}, "robots": {"scenario": "boundary"}},
    "dense-grid": {"roadmap": {"generator": "dense-grid"}, "robots": {"scenario": "boundary"}},
    "sparse-random": {
        "roadmap": {"generator": "sparse-random"},
        "robots": {"scenario": "west-east"},
        # two-way traffic on a roadmap of mean degree 4: opposite flows keep apart, and a robot
        # waits a few cycles rather than back away (on the dense grid and on the MAPF suite
        # keep_right and follow_waits cost more than they gain)
        # and the progress rule is off: robots exit at their goals, and with the rule on 2 of
        # seeds 1-5 got stuck (docs/bench.md "The paper suite")
        "planner": {
            "keep_right": 1.0,
            "follow_waits": True,
            "stay_payoff": "wait",
            "stay_cost": 6.0,
            "stay_patience": 3,
            "progress_after": None,
        },
    },
}

#: the seed's Table II (and its planning times), beside which our figures are shown
SEED_FIGURES: dict[tuple[str, int, int, bool], dict[str, float]] = {
    ("sparse-random", 36, 100, True): {"steps": 211.02, "path_ratio": 2.52, "deadlocks_per_50": 2},
    ("sparse-random", 36, 100, False): {"steps": 228.3, "path_ratio": 3.16, "deadlocks_per_50": 30},
    ("dense-grid", 25, 75, True): {"steps": 78.79, "path_ratio": 1.24, "deadlocks_per_50": 2},
    ("dense-grid", 25, 75, False): {"steps": 83.6, "path_ratio": 1.32, "deadlocks_per_50": 10},
}
SEED_PLANNING_S = {("dense-grid", 25, 100): 2.07, ("sparse-random", 36, 100): 0.75}

#: ANCHORS.md (anchors.py): soc/lb on random-32-32-10 by N; per paper-analog setting
#: (solver, solved/25, soc/lb, mean cost ratio)
ANCHOR_RANDOM32 = RANDOM32
ANCHOR_ANALOG: dict[str, list[tuple[str, str, float | None, float | None]]] = {
    k: [(a.solver, f"{a.solved}/{a.of}", a.soc_over_lb, a.mean_cost_ratio) for a in v]
    for k, v in ANALOG.items()
}
ANALOG_AGENTS = {"dense8": 75, "dense4": 75, "sparse4": 100, "roadmap2c": 100, "roadmap": 100}


@dataclass(frozen=True)
class Job:
    suite: str
    group: str  # environment or map/setting
    label: dict[str, Any]
    config: dict[str, Any]
    base: str | None = None


@dataclass
class Options:
    seeds: int = 10
    jobs: int = 2
    planner: dict[str, Any] = field(default_factory=dict)
    data: Path | None = None
    instances: tuple[int, ...] = tuple(range(25))
    settings: tuple[str, ...] = ()
    envs: tuple[str, ...] = ()
    sensors: tuple[int, ...] = ()
    robots: tuple[int, ...] = ()
    penalty: tuple[bool, ...] = ()


def shared_data(explicit: Path | None) -> Path | None:
    if explicit is not None:
        return explicit
    here = Path.cwd()
    for p in [here, *here.parents]:
        cand = p / "shared" / "data"
        if (cand / "ANCHORS.md").exists():
            return cand
        cand = p.parent / "shared" / "data"
        if (cand / "ANCHORS.md").exists():
            return cand
    root = Path(__file__).resolve().parents[1]
    cand = root.parent / "shared" / "data"
    return cand if cand.exists() else None


def _merge(a: dict[str, Any], b: dict[str, Any]) -> dict[str, Any]:
    out = dict(a)
    for k, v in b.items():
        out[k] = _merge(out[k], v) if isinstance(v, dict) and isinstance(out.get(k), dict) else v
    return out


def paper_jobs(
    opt: Options,
    envs: Iterable[str],
    *,
    sensors: Iterable[int],
    robots: Iterable[int],
    penalties: Iterable[bool] = (True, False),
    suite: str = "paper",
) -> list[Job]:
    out = []
    for env, m, n, pen in itertools.product(envs, sensors, robots, penalties):
        for seed in range(1, opt.seeds + 1):
            cfg = _merge(
                PAPER_ENVS[env],
                {
                    "seed": seed,
                    "sensors": {"count": m},
                    "robots": {"count": n, "on_arrival": "exit"},
                    "planner": {**opt.planner, "backtrack_factor": 0.5 if pen else 1.0},
                },
            )
            label = {"env": env, "sensors": m, "robots": n, "penalty": pen, "seed": seed}
            out.append(Job(suite, env, label, cfg))
    return out


def mapf_jobs(
    opt: Options, counts: Sequence[int] | None = None, scens: int = 5, analog: bool = True
) -> list[Job]:
    """random-32-32-10 with ``counts`` agents (default: ``--robots``, else 50, 100, 200) on
    ``scens`` scenarios, and the paper-analog instances (``--instances`` of each)."""
    data = shared_data(opt.data)
    if data is None:
        raise InputError("bench --suite mapf: cannot find shared/data (give --data DIR)")
    out = []
    mp_dir = data / "movingai"
    counts = counts or opt.robots or (50, 100, 200)
    for n, k in itertools.product(counts, range(1, scens + 1)):
        scen = mp_dir / "scen" / f"random-32-32-10-random-{k}.scen"
        cfg = mapf_config(
            mp_dir / "maps" / "random-32-32-10.map",
            {"scen": str(scen)},
            seed=k,
            sensors=36,
            count=n,
            planner=opt.planner,
            limits={"stall_cycles": 20, "max_cycles": 300},
        )
        out.append(
            Job("mapf", "random-32-32-10", {"map": "random-32-32-10", "scen": k, "robots": n}, cfg)
        )
    if analog:
        pa = data / "paper-analog"
        for setting, n in ANALOG_AGENTS.items():
            for k in opt.instances:
                agents = pa / setting / f"agents-{k:02d}.json"
                if not agents.exists():
                    continue
                cfg = mapf_config(
                    pa / f"{setting}.roadmap.json",
                    {"agents": str(agents)},
                    seed=k + 1,
                    sensors=25,
                    count=n,
                    planner=opt.planner,
                    limits={"stall_cycles": 20, "max_cycles": 200},
                )
                out.append(Job("mapf", setting, {"map": setting, "instance": k, "robots": n}, cfg))
    return out


def run_job(job: Job) -> dict[str, Any]:
    """One simulate run; returns its row (never raises: a failure is a row with ``error``)."""
    from netguide.launch.config.model import load_config
    from netguide.launch.navigation.simulate import (
        build_network,
        monitor_collisions,
        simulate_navigation,
    )
    from netguide.launch.output.metrics import summarize
    from netguide.launch.scenarios import build_problem

    row: dict[str, Any] = {"suite": job.suite, "group": job.group, **job.label}
    row.setdefault("seed", job.config.get("seed"))
    t0 = time.perf_counter()
    try:
        cfg = load_config(None, defaults=job.config)
        problem = build_problem(cfg)
        net = build_network(cfg, problem)
        res = simulate_navigation(cfg, problem, net, count_bytes=False)
        col, _ = monitor_collisions(problem, res.frames)
        s, _figs = summarize(
            mission="navigate",
            frames=res.frames,
            starts=problem.starts,
            goals=problem.goals,
            roadmap=problem.roadmap,
            sensors=net.m,
            records=res.records,
            collisions=col,
            stuck=res.stuck,
            wall_s=res.wall_s,
            processes=1,
        )
    except Exception as err:  # a bench row records the failure and the suite goes on
        log.exception("bench job failed: %s", job.label)
        row.update({"error": f"{type(err).__name__}: {err}", "solved": False})
        return row
    lbs = [
        int(problem.roadmap.dist_to(g)[s0])
        for s0, g in zip(problem.starts, problem.goals, strict=True)
    ]
    home = [sum(f.get(r) == g for r, g in enumerate(problem.goals)) for f in res.frames]
    row.update(
        {
            "solved": (not s["stuck"])
            and s["collisions"] == 0
            and s["arrived"] == len(problem.starts),
            "stuck": s["stuck"],
            "arrived": s["arrived"],
            "cycles": s["cycles"],
            "makespan": s["makespan"],
            "makespan_lb": max(lbs) if lbs else 0,
            "home": home[-1],
            "home_max": max(home),
            "sum_of_costs": s["sum_of_costs"],
            "lb": sum(lbs),
            "path_ratio": s["path_ratio"],
            "soc_over_lb": s["soc_over_lb"],
            "moves_over_lb": s["moves_over_lb"],
            "deadlocks": s["deadlocks"],
            "enforcements": s["enforcements"],
            "collisions": s["collisions"],
            "planning_p50_ms": s["planning_ms"]["p50"],
            "planning_p95_ms": s["planning_ms"]["p95"],
            "iterations_mean": s["maxplus_iterations"]["mean"],
            "converged_fraction": s["converged_fraction"],
            "wall_s": time.perf_counter() - t0,
        }
    )
    return row


def run_jobs(
    jobs: Sequence[Job], n_jobs: int, progress: bool, log_path: Path | None = None
) -> list[dict[str, Any]]:
    """Run every job; each finished row is also appended to ``log_path`` (JSON lines) at once,
    so an interrupted suite keeps what it measured."""
    rows: list[dict[str, Any]] = []
    sink = open(log_path, "a") if log_path is not None else None  # noqa: SIM115
    if n_jobs <= 1:
        it: Iterable[dict[str, Any]] = map(run_job, jobs)
        pool = None
    else:
        pool = mp.get_context("fork").Pool(n_jobs, initializer=init_worker, initargs=(os.getpid(),))
        it = pool.imap(run_job, jobs)
    try:
        for k, row in enumerate(it, 1):
            rows.append(row)
            if sink is not None:
                sink.write(json.dumps(row, default=str) + "\n")
                sink.flush()
            if progress:
                reporter().step(f"bench: {k}/{len(jobs)} runs", force=k == len(jobs))
    finally:
        if sink is not None:
            sink.close()
        if pool is not None:
            pool.terminate()
            pool.join()
    reporter().done()
    return rows


def _mean(rows: Sequence[dict[str, Any]], key: str) -> float | None:
    vals = [r[key] for r in rows if r.get(key) is not None and not r.get("error")]
    return float(np.mean(vals)) if vals else None


def _std(rows: Sequence[dict[str, Any]], key: str) -> float | None:
    vals = [r[key] for r in rows if r.get(key) is not None and not r.get("error")]
    return float(np.std(vals)) if vals else None


def _f(x: float | None, nd: int = 3) -> str:
    return "—" if x is None else f"{x:.{nd}f}"


def paper_table(rows: Sequence[dict[str, Any]]) -> list[str]:
    lines = [
        "| environment | sensors | robots | penalty | runs | solution steps | path ratio | "
        "deadlock episodes (per 50 runs) | stuck | collisions | planning ms p50 / p95 | "
        "seed: steps / ratio / deadlocks |",
        "|---|---|---|---|---|---|---|---|---|---|---|---|",
    ]
    keyf = lambda r: (r["group"], r["sensors"], r["robots"], not r["penalty"])  # noqa: E731
    for key, grp in itertools.groupby(sorted(rows, key=keyf), key=keyf):
        g = list(grp)
        env, m, n, nopen = key
        pen = not nopen
        ok = [r for r in g if not r.get("error")]
        dl = sum(r["deadlocks"] for r in ok)
        per50 = 50.0 * sum(1 for r in ok if r["deadlocks"] > 0) / len(ok) if ok else 0.0
        seed = SEED_FIGURES.get((env, m, n, pen))
        seed_s = (
            f"{seed['steps']} / {seed['path_ratio']} / {int(seed['deadlocks_per_50'])}"
            if seed
            else ""
        )
        lines.append(
            f"| {env} | {m} | {n} | {'on' if pen else 'off'} | {len(g)} | "
            f"{_f(_mean(ok, 'makespan'), 2)} ± {_f(_std(ok, 'makespan'), 1)} | "
            f"{_f(_mean(ok, 'path_ratio'))} ± {_f(_std(ok, 'path_ratio'), 2)} | "
            f"{dl} in {len(ok)} runs ({per50:.1f} runs with one, per 50) | "
            f"{sum(1 for r in ok if r['stuck'])} | {sum(r['collisions'] for r in ok)} | "
            f"{_f(_mean(ok, 'planning_p50_ms'), 1)} / {_f(_mean(ok, 'planning_p95_ms'), 1)} | {seed_s} |"
        )
    return lines


def mapf_table(rows: Sequence[dict[str, Any]]) -> list[str]:
    lines = [
        "| instance set | N | solved | soc/lb | moves/lb | mean cost ratio | makespan (lb) | "
        "planning ms p50 / p95 | anchors (solver: solved, soc/lb, mean cost ratio) |",
        "|---|---|---|---|---|---|---|---|---|",
    ]
    keyf = lambda r: (r["group"], r["robots"])  # noqa: E731
    for (grp_name, n), grp in itertools.groupby(sorted(rows, key=keyf), key=keyf):
        g = list(grp)
        solved = [r for r in g if r.get("solved")]
        if grp_name == "random-32-32-10":
            anchors = "; ".join(f"{k}: {v[n]}" for k, v in ANCHOR_RANDOM32.items() if n in v)
        else:
            anchors = "; ".join(
                f"{s}: {sv}, {_f(a)}, {_f(b)}" for s, sv, a, b in ANCHOR_ANALOG.get(grp_name, [])
            )
        lines.append(
            f"| {grp_name} | {n} | {len(solved)}/{len(g)} | {_f(_mean(solved, 'soc_over_lb'))} | "
            f"{_f(_mean(solved, 'moves_over_lb'))} | {_f(_mean(solved, 'path_ratio'))} | "
            f"{_f(_mean(solved, 'makespan'), 1)} ({_f(_mean(solved, 'makespan_lb'), 1)}) | "
            f"{_f(_mean(g, 'planning_p50_ms'), 1)} / {_f(_mean(g, 'planning_p95_ms'), 1)} | {anchors} |"
        )
    return lines


def write_outputs(
    out: Path, suite: str, rows: list[dict[str, Any]], *, opt: Options, wall: float
) -> None:
    out.mkdir(parents=True, exist_ok=True)
    keys: list[str] = []
    for r in rows:
        for k in r:
            if k not in keys:
                keys.append(k)
    with open(out / "bench.csv", "w", newline="") as fh:
        w = csv.DictWriter(fh, fieldnames=keys)
        w.writeheader()
        w.writerows(rows)
    md = [f"# netguide bench navigate --suite {suite}", ""]
    md.append(
        f"{len(rows)} runs; seeds per cell: {seeds_per_cell(rows)}; "
        f"{opt.jobs} jobs in parallel, {wall:.0f} s wall. Planner overrides: "
        f"{json.dumps(opt.planner) if opt.planner else 'none'}. Per-environment planner "
        "settings (paper suite): "
        + "; ".join(
            f"{e}: {json.dumps(c['planner'])}" for e, c in PAPER_ENVS.items() if "planner" in c
        )
        + ". Planning times are per cycle, "
        "all nodes in one process (`simulate`)"
        + (" and shared cores" if opt.jobs > 1 else "")
        + "."
    )
    paper = [r for r in rows if r["suite"] in ("paper", "scale", "quick") and "env" in r]
    mapf = [r for r in rows if "map" in r]
    errors = [r for r in rows if r.get("error")]
    if paper:
        md += [
            "",
            "## The seed's protocol (entry queues, exit at the goal)",
            "",
            *paper_table(paper),
        ]
        md += [
            "",
            "Deadlock episode: a maximal run of cycles in which no robot moves although one on the "
            "roadmap is not at its goal. The seed counts deadlocks per 50 runs.",
        ]
    if mapf:
        md += [
            "",
            "## MAPF protocol (all agents present at cycle 0, stay at the goal)",
            "",
            *mapf_table(mapf),
        ]
        md += [
            "",
            "soc/lb and mean cost ratio over solved instances only, as in ANCHORS.md; anchors measured "
            "on a 2-core machine like this one.",
        ]
    if errors:
        md += ["", "## Errors", ""] + [f"- {r['group']}: {r['error']}" for r in errors]
    (out / "bench.md").write_text("\n".join(md) + "\n")


def navigate(suite: str, out: Path, opt: Options, progress: bool = True) -> list[dict[str, Any]]:
    if suite == "paper":
        jobs = paper_jobs(
            opt,
            opt.envs or tuple(PAPER_ENVS),
            sensors=opt.sensors or (16, 25, 36, 49, 64),
            robots=opt.robots or (25, 50, 75, 100),
            penalties=opt.penalty or (True, False),
        )
    elif suite == "scale":
        jobs = paper_jobs(
            opt,
            ["dense-grid"],
            sensors=(25,),
            robots=(100, 150, 200, 250),
            penalties=(True,),
            suite="scale",
        )
    elif suite == "mapf":
        jobs = mapf_jobs(opt)
    elif suite == "quick":
        q = Options(
            seeds=min(opt.seeds, 2),
            jobs=opt.jobs,
            planner=opt.planner,
            data=opt.data,
            instances=(0,),
        )
        jobs = paper_jobs(
            q, ["dense-grid"], sensors=(25,), robots=(25, 50), penalties=(True,), suite="quick"
        )
        jobs += paper_jobs(
            Options(seeds=1, planner=opt.planner),
            ["sparse-urban"],
            sensors=(16,),
            robots=(25,),
            penalties=(True,),
            suite="quick",
        )
        try:
            jobs += mapf_jobs(q, counts=(50,), scens=1, analog=False)
        except Exception:  # no shared data: the quick suite still runs the generated parts
            log.info("no shared data for the mapf part of the quick suite")
    else:
        raise InputError(f"bench navigate --suite: unknown suite '{suite}'")
    t0 = time.monotonic()
    out.mkdir(parents=True, exist_ok=True)
    rows = run_jobs(jobs, opt.jobs, progress, out / "bench-rows.jsonl")
    write_outputs(out, suite, rows, opt=opt, wall=time.monotonic() - t0)
    return rows
