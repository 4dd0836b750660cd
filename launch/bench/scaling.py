"""``netguide bench runtime``: the runtime's scaling table (docs/bench.md, "`netguide bench
runtime`"). Each row is one ``netguide run`` of the paper suite's config of an environment
(the seed's dense grid or sparse random, sensors x robots, the first ``cycles`` cycles, as
processes over Zenoh): start-up, planning per cycle p50 / p95, messages/s, bytes per cycle,
PSS, and from its ``profile.csv`` the phase that held the cycles up most often. The page
draws planning time against robots and against sensors with the seed's figures and the
network floor (one hop through the local router) beside them.
"""

from __future__ import annotations

import csv
import io
import json
import logging
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from netguide.launch.bench.navigate import SEED_PLANNING_S, Options, paper_jobs
from netguide.launch.output.charts import Chart, line_svg

log = logging.getLogger(__name__)

#: a grid small enough for tests: a 6 x 6 grid roadmap
TINY_ENV: dict[str, Any] = {
    "roadmap": {"generator": "grid", "width": 6, "height": 6},
    "robots": {"scenario": "boundary"},
}


@dataclass(frozen=True)
class Row:
    env: str
    sensors: int
    robots: int


#: ``--grid`` name -> rows. ``seed``: robots 25 -> 250 at the seed's 25 sensors and sensors
#: 16 -> 64 at 100 robots on the dense grid, 64 / 250, and the seed's sparse random 36 / 100
GRIDS: dict[str, tuple[Row, ...]] = {
    "tiny": (Row("tiny", 4, 2), Row("tiny", 4, 4)),
    "seed": (
        *(Row("dense-grid", 25, n) for n in (25, 50, 100, 250)),
        *(Row("dense-grid", m, 100) for m in (16, 36, 64)),
        Row("dense-grid", 64, 250),
        Row("sparse-random", 36, 100),
    ),
}
COLUMNS = (
    "env",
    "sensors",
    "robots",
    "processes",
    "cycles",
    "startup_s",
    "planning_p50_ms",
    "planning_p95_ms",
    "messages_per_s",
    "bytes_per_cycle",
    "pss_mib",
    "maxplus_rounds_mean",
    "held_by_phase",
    "error",
)


def row_config(row: Row, *, cycles: int, seed: int) -> dict[str, Any]:
    """The config of ``row``: the paper suite's cell (penalty on), ``cycles`` at most."""
    if row.env == "tiny":
        cfg: dict[str, Any] = {
            **TINY_ENV,
            "sensors": {"count": row.sensors},
            "robots": {**TINY_ENV["robots"], "count": row.robots, "on_arrival": "exit"},
        }
    else:
        (job,) = paper_jobs(
            Options(seeds=1),
            [row.env],
            sensors=(row.sensors,),
            robots=(row.robots,),
            penalties=(True,),
            suite="runtime",
        )
        cfg = dict(job.config)
    return {**cfg, "mission": "navigate", "seed": seed, "limits": {"max_cycles": cycles}}


def run_row(row: Row, *, cycles: int, seed: int, out: Path) -> dict[str, Any]:
    """One row: a ``netguide run`` into ``out`` and its figures (an ``error`` on failure)."""
    from netguide.launch.config.model import load_config
    from netguide.launch.missions import run_deployment
    from netguide.launch.profile import load, profile

    res: dict[str, Any] = {"env": row.env, "sensors": row.sensors, "robots": row.robots}
    try:
        cfg = load_config(None, [], None, defaults=row_config(row, cycles=cycles, seed=seed))
        s = run_deployment(cfg, None, out)
        fig = profile(load(out))
    except Exception as err:  # a failed row is recorded and the table goes on
        log.exception("runtime bench row failed: %s", row)
        return {**res, "error": f"{type(err).__name__}: {err}"}
    n = max(1, s["cycles"])
    held = fig["critical_path"]["held_by_phase"]
    res.update(
        processes=s["processes"],
        cycles=s["cycles"],
        startup_s=round(s["startup_s"], 2),
        planning_p50_ms=round(s["planning_ms"]["p50"], 1),
        planning_p95_ms=round(s["planning_ms"]["p95"], 1),
        messages_per_s=round(s["messages_per_s"]),
        bytes_per_cycle=round(sum(s["bytes"].values()) / n),
        pss_mib=round(s.get("pss_total_mib", 0.0)),
        maxplus_rounds_mean=round(fig["maxplus"]["rounds"]["mean"], 1),
        held_by_phase=next(iter(held), ""),
        error="",
    )
    return res


def _series(rows: Sequence[dict[str, Any]], key: str, fixed: str, value: int) -> list[Any]:
    return sorted((r[key], r["planning_p50_ms"]) for r in rows if r.get(fixed) == value)


def line(r: dict[str, Any]) -> str:
    """One row as a progress line."""
    what = f"{r['env']} {r['sensors']}/{r['robots']}"
    if r.get("error"):
        skipped = r["error"].startswith("skipped")
        return f"{what}: {'' if skipped else 'failed: '}{r['error']}"
    return (
        f"{what}: {r['processes']} processes, start-up {r['startup_s']} s, planning p50 "
        f"{r['planning_p50_ms']} ms p95 {r['planning_p95_ms']} ms, {r['messages_per_s']} msgs/s, "
        f"{r['bytes_per_cycle']} B/cycle, PSS {r['pss_mib']} MiB"
    )


def plot(rows: Sequence[dict[str, Any]], floor_ms: float) -> str:
    """Planning per cycle (p50) against robots (25 sensors) and against sensors (100
    robots) on the dense grid, the seed's figures and the network floor drawn in."""
    ok = [r for r in rows if not r.get("error")]
    dense = [r for r in ok if r["env"] == "dense-grid"]
    series = {
        "dense grid, 25 sensors: x = robots": _series(dense, "robots", "sensors", 25),
        "dense grid, 100 robots: x = sensors": _series(dense, "sensors", "robots", 100),
    }
    for env in sorted({r["env"] for r in ok} - {"dense-grid", "sparse-random"}):
        series[f"{env}: x = robots"] = sorted(
            (r["robots"], r["planning_p50_ms"]) for r in ok if r["env"] == env
        )
    marks = {
        f"seed {env} {m}/{n}: {s:.2f} s": (float(n), 1000.0 * s)
        for (env, m, n), s in SEED_PLANNING_S.items()
    }
    for r in rows:  # the rows on neither line: the sparse random, the dense grid 64 / 250
        on_line = r["env"] == "dense-grid" and (r["sensors"] == 25 or r["robots"] == 100)
        if not on_line and not r.get("error") and r["env"] != "tiny":
            name = r["env"].replace("-", " ")
            marks[f"{name} {r['sensors']}/{r['robots']}"] = (
                float(r["robots"]),
                r["planning_p50_ms"],
            )
    chart = Chart(
        {k: v for k, v in series.items() if v},
        x_label="robots (or sensors)",
        y_label="planning per cycle p50, ms",
        x_ticks=[(x, str(x)) for x in (16, 25, 64, 100, 250)],
        lines={
            f"network floor: one hop {floor_ms:.2f} ms": floor_ms,
            "target 100 ms": 100.0,
        },
        marks=marks,
        log_y=True,
        width=640,
        height=400,
    )
    return line_svg(chart)


def markdown(rows: Sequence[dict[str, Any]], *, floor_ms: float, cycles: int) -> str:
    head = [
        "# `netguide bench runtime`",
        "",
        f"Each row one `netguide run` (processes over Zenoh), the first {cycles} cycles; "
        f"network floor (one hop through the local router, median): {floor_ms:.3f} ms.",
        "",
        "| " + " | ".join(COLUMNS) + " |",
        "|" + "---|" * len(COLUMNS),
    ]
    body = ["| " + " | ".join(str(r.get(c, "")) for c in COLUMNS) + " |" for r in rows]
    seed = [f"- seed {e} {m}/{n}: {s} s per cycle" for (e, m, n), s in SEED_PLANNING_S.items()]
    return "\n".join([*head, *body, "", "The seed (C++/MPI, one core per node):", *seed]) + "\n"


def bench(
    grid: str,
    out: Path,
    *,
    cycles: int = 12,
    seed: int = 1,
    max_processes: int | None = None,
    progress: Callable[[dict[str, Any]], None] | None = None,
) -> list[dict[str, Any]]:
    """Run the rows of ``grid`` one after the other (a row of more than ``max_processes``
    processes is listed as skipped); write ``bench-runtime.csv``, ``bench.md`` and
    ``planning.svg`` into ``out`` (after every row, so a stopped bench keeps what it
    measured)."""
    from netguide.launch.bench.runtime import network_floor

    out.mkdir(parents=True, exist_ok=True)
    floor = network_floor()
    rows: list[dict[str, Any]] = []
    for row in GRIDS[grid]:
        name = f"{row.env}-{row.sensors}-{row.robots}"
        procs = row.sensors + row.robots + 2
        if max_processes is not None and procs > max_processes:
            rows.append(
                {
                    "env": row.env,
                    "sensors": row.sensors,
                    "robots": row.robots,
                    "error": f"skipped: {procs} processes > --max-processes {max_processes}",
                }
            )
        else:
            rows.append(run_row(row, cycles=cycles, seed=seed, out=out / "runs" / name))
        if progress is not None:
            progress(rows[-1])
        buf = io.StringIO()
        w = csv.DictWriter(buf, fieldnames=list(COLUMNS), extrasaction="ignore")
        w.writeheader()
        w.writerows(rows)
        (out / "bench-runtime.csv").write_text(buf.getvalue())
        (out / "bench.md").write_text(markdown(rows, floor_ms=floor, cycles=cycles))
        (out / "planning.svg").write_text(plot(rows, floor))
    (out / "floor.json").write_text(json.dumps({"one_hop_ms": floor}) + "\n")
    return rows
