"""``netguide bench faults``: the fault matrix, run in ``simulate`` and ``run``, as tables
(bench.md "netguide bench faults"; navigate.md "Fault simulation", "Fail-safe under loss").

Every run goes through the path ``netguide simulate`` or ``netguide run`` takes (the mission's
entry point writes a run directory under ``<out>/runs/``), in a worker process of its own, and
its row is read from that run's ``summary.json``. A config or a mission that refuses a cell's
faults gives a ``refused`` row with the error line. After each run the worker waits (bounded)
for every process the run started to be gone and counts those left behind. Rows go to
``bench-rows.jsonl`` as they finish; ``bench.csv``, ``bench.md`` and ``loss.svg`` at the end.
"""

from __future__ import annotations

import csv
import json
import os
import re
import time
from collections.abc import Sequence
from dataclasses import dataclass
from fnmatch import fnmatchcase
from pathlib import Path
from typing import Any

from netguide.launch.bench.faults_report import loss_svg, markdown
from netguide.launch.bench.matrix import CELLS, DEPLOYMENTS, Deployment
from netguide.launch.bench.pool import each_fresh
from netguide.launch.progress import reporter

COLUMNS = [
    "deployment", "mode", "cell", "seed", "status", "error", "robots", "arrived", "stuck",
    "stuck_reason", "lost", "cycles", "cycles_free", "cycles_ratio", "collisions", "illegal",
    "dropped", "dropped_by_cause", "faults_applied", "adoption_cycles", "patrol", "wall_s",
    "left_behind",
]  # fmt: skip


@dataclass(frozen=True)
class Job:
    dep: Deployment
    mode: str
    cell: str
    seed: int
    faults: list[dict[str, Any]]
    out: str


def plan(
    deployments: Sequence[str | Deployment],
    modes: Sequence[str],
    select: Sequence[str],
    seeds: Sequence[int],
) -> list[Job]:
    """The runs of the matrix restricted to ``deployments``, ``modes`` and the cells whose name
    matches one of the patterns ``select`` (``fnmatch``; all when empty; the fault-free cell always, as the
    reference). A patrol has one run a cell: its seed is its section's. A deployment is named
    (:data:`DEPLOYMENTS`) or given."""
    jobs = []
    for d in deployments:
        dep = d if isinstance(d, Deployment) else DEPLOYMENTS[d]
        for mode in (m for m in modes if m in dep.modes):
            for cell in CELLS:
                faults = cell.for_deployment(dep)
                if faults is None:
                    continue
                if (
                    select
                    and cell.name != "none"
                    and not any(fnmatchcase(cell.name, s) for s in select)
                ):
                    continue
                for s in seeds if dep.seeded else seeds[:1]:
                    slug = re.sub(r"[^a-z0-9]+", "-", cell.name.lower()).strip("-")
                    out = f"runs/{dep.name}-{mode}/{slug}/seed{s}"
                    jobs.append(Job(dep, mode, cell.name, s, faults, out))
    return jobs


def _descendants(pid: int) -> list[int]:
    """The live processes below ``pid`` (from /proc; zombies do not count)."""
    parent: dict[int, int] = {}
    for entry in os.listdir("/proc"):
        if not entry.isdigit():
            continue
        try:
            stat = Path(f"/proc/{entry}/stat").read_text()
        except OSError:
            continue
        fields = stat.rsplit(")", 1)[1].split()
        if fields[0] != "Z":
            parent[int(entry)] = int(fields[1])
    out, frontier = [], [pid]
    while frontier:
        p = frontier.pop()
        kids = [c for c, pp in parent.items() if pp == p]
        out += kids
        frontier += kids
    return out


def left_behind(bound_s: float = 10.0) -> int:
    """Processes this one started that are still alive after up to ``bound_s`` seconds."""
    end = time.monotonic() + bound_s
    while True:
        left = _descendants(os.getpid())
        if not left or time.monotonic() > end:
            return len(left)
        time.sleep(0.1)


def _config(dep: Deployment, job: Job) -> dict[str, Any]:
    data = {**dep.data, "faults": job.faults}
    if dep.seeded:
        data["seed"] = job.seed
    return data


def run_job(job: Job, root: Path) -> dict[str, Any]:
    """One run of the matrix: its row."""
    from netguide.launch.config.model import load_config
    from netguide.launch.errors import InputError
    from netguide.launch.missions import run_deployment, simulate_mission

    dep = job.dep
    row: dict[str, Any] = {k: None for k in COLUMNS}
    row.update(deployment=dep.name, mode=job.mode, cell=job.cell, seed=job.seed)
    out = root / job.out
    t0 = time.monotonic()
    try:
        cfg = load_config(None, defaults=_config(dep, job))
        entry = simulate_mission if job.mode == "simulate" else run_deployment
        summary = entry(cfg, None, out)
        row["status"] = "ok"
    except InputError as err:
        row.update(status="refused", error=str(err).splitlines()[0])
        summary = None
    except Exception as err:  # a crashed run is a row, not a crashed bench
        row.update(status="error", error=f"{type(err).__name__}: {str(err).splitlines()[:1]}")
        summary = None
    row["wall_s"] = round(time.monotonic() - t0, 1)
    if summary is None and (out / "summary.json").is_file():
        summary = json.loads((out / "summary.json").read_text())
    if summary is not None:
        row.update(figures(dep, summary))
    row["left_behind"] = left_behind() if job.mode == "run" else 0
    return row


def _count(d: Any) -> int:
    if isinstance(d, dict):
        return sum(_count(v) for v in d.values())
    return int(d) if isinstance(d, int | float) else 0


def adoption(summary: dict[str, Any]) -> str | None:
    """Cycles from a node's death to its region's adoption: ``cycles_to_adopt`` of every
    outage in ``summary.json`` ``failures`` (``-`` for one never adopted); ``None`` without
    outages."""
    failures = summary.get("failures")
    if not isinstance(failures, list) or not failures:
        return None
    out = []
    for f in failures:
        v = f.get("cycles_to_adopt") if isinstance(f, dict) else None
        out.append("-" if v is None else str(v))
    return " ".join(out)


def figures(dep: Deployment, s: dict[str, Any]) -> dict[str, Any]:
    """A row's figures from a run's ``summary.json``."""
    dropped = s.get("dropped") or s.get("lost") or {}
    lost = s.get("lost_robots")
    row: dict[str, Any] = {
        "robots": s.get("robots"),
        "collisions": s.get("collisions"),
        "illegal": s.get("illegal_moves", 0),
        "dropped": _count(dropped),
        "dropped_by_cause": " ".join(f"{k}={_count(v)}" for k, v in sorted(dropped.items())),
        "faults_applied": _count(s.get("faults") or {}),
        "adoption_cycles": adoption(s),
        "lost": len(lost) if isinstance(lost, list) else None,
    }
    if dep.mission == "navigate":
        row.update(
            arrived=s.get("arrived"),
            stuck=len(s.get("stuck_robots") or []),
            stuck_reason=s.get("stuck_reason"),
            cycles=s.get("cycles"),
        )
    elif dep.mission == "area-patrol":
        events = s.get("events") or []
        rt = s.get("runtime") or {}
        flood = rt.get("flood") or {}
        late = [e.get("lateness_cycles", 0) for e in rt.get("event_lateness") or []]
        row["cycles"] = rt.get("patrol_cycles")
        row["patrol"] = (
            f"events handled {sum(1 for e in events if e.get('handled') is not None)}/"
            f"{len(events)}, on time {sum(1 for e in events if e.get('handled_on_time'))}, "
            f"detected late by at most {max(late, default=0)} cycles, "
            f"late floods {len(flood.get('late') or [])}, "
            f"max lateness {flood.get('max_lateness_cycles')} cycles"
        )
    else:
        row["cycles"] = s.get("cycles_run")
        row["patrol"] = (
            f"overlaps {s.get('collisions')}, robots at the end {s.get('final_robots')}, "
            f"retries {s.get('retries_total')}"
        )
    return row


def _visits(root: Path, job_out: str) -> list[tuple[float, str, str]] | None:
    """The area patrol's visits after the transit, on the patrol clock (0 at the patrol start:
    the transit's length depends on the planner's deadlines, the patrol does not)."""
    path, summary = root / job_out / "visits.csv", root / job_out / "summary.json"
    if not path.is_file() or not summary.is_file():
        return None
    t0 = float(json.loads(summary.read_text()).get("transit_time") or 0.0)
    with path.open() as fh:
        rows = list(csv.DictReader(fh))
    return sorted(
        (round(float(r["time"]) - t0, 6), r["robot"], r["cell_or_point"])
        for r in rows
        if float(r["time"]) >= t0 - 1e-9
    )


def _compare(
    rows: list[dict[str, Any]], jobs: dict[tuple[str, str, str, int], Job], root: Path
) -> None:
    """Cycles against the same seed's fault-free run; the area patrol's visits against it."""
    free = {
        (r["deployment"], r["mode"], r["seed"]): r
        for r in rows
        if r["cell"] == "none" and r["status"] == "ok"
    }
    for r in rows:
        base = free.get((r["deployment"], r["mode"], r["seed"]))
        if base is None or r["status"] != "ok":
            continue
        r["cycles_free"] = base["cycles"]
        if r["cycles"] is not None and base["cycles"]:
            r["cycles_ratio"] = round(r["cycles"] / base["cycles"], 3)
        job = jobs[(r["deployment"], r["mode"], r["cell"], r["seed"])]
        if job.dep.mission == "area-patrol" and r["cell"] != "none":
            key = (r["deployment"], r["mode"], "none", r["seed"])
            mine = _visits(root, job.out)
            same = mine is not None and mine == _visits(root, jobs[key].out)
            r["patrol"] = f"visits {'same' if same else 'differ'}; {r['patrol']}"


def _job(args: tuple[Job, str]) -> dict[str, Any]:
    job, root = args
    return run_job(job, Path(root))


def bench_faults(
    out: Path, jobs: list[Job], *, workers: int, progress: bool = False
) -> list[dict[str, Any]]:
    """Run ``jobs`` (simulate runs ``workers`` at a time, run-mode runs one at a time, each in a
    fresh process) and write ``bench-rows.jsonl``, ``bench.csv``, ``bench.md`` and
    ``loss.svg`` into ``out``."""
    out.mkdir(parents=True, exist_ok=True)
    rows: list[dict[str, Any]] = []
    sim = [j for j in jobs if j.mode == "simulate"]
    real = [j for j in jobs if j.mode != "simulate"]
    with (out / "bench-rows.jsonl").open("w") as log:
        for batch, n in ((sim, workers), (real, 1)):
            for row in each_fresh(_job, [(j, str(out)) for j in batch], n):
                rows.append(row)
                log.write(json.dumps(row) + "\n")
                log.flush()
                if progress:  # every run's line: a run takes seconds
                    reporter().step(
                        f"bench: {len(rows)}/{len(jobs)} {row['deployment']} {row['mode']} "
                        f"{row['cell']} seed {row['seed']}: {row['status']} "
                        f"arrived {row['arrived']} cycles {row['cycles']} "
                        f"collisions {row['collisions']} wall {row['wall_s']} s",
                        force=True,
                    )
    _compare(rows, {(j.dep.name, j.mode, j.cell, j.seed): j for j in jobs}, out)
    with (out / "bench.csv").open("w", newline="") as fh:
        w = csv.DictWriter(fh, fieldnames=COLUMNS)
        w.writeheader()
        w.writerows(rows)
    (out / "bench.md").write_text(markdown(rows))
    (out / "loss.svg").write_text(loss_svg(rows))
    return rows


def unsafe(rows: list[dict[str, Any]]) -> int:
    """Collisions and illegal moves over every row."""
    return sum((r["collisions"] or 0) + (r["illegal"] or 0) for r in rows)
