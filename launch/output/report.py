"""``report.html`` of a run directory (interfaces.md "Run directory"): one self-contained page.

The page replays ``trace.jsonl`` over ``roadmap.json`` (the roadmap and the sensors' partitions
are drawn in SVG by :mod:`.plots`; inline JavaScript moves the robots frame by frame), and shows
``summary.json`` as tables and ``metrics.csv`` as small SVG line plots. Every input is optional;
the page shows what the run directory holds. Nothing is loaded from the network: the CSS, the
script and the data are inline, and the data travel as one JSON block in which ``<``, ``>`` and
``&`` are escaped, so no name from the run can close the script element. The page is written
in ASCII (other characters as references or JSON escapes), whatever the locale.

:func:`load_run` is the only part that reads files; :func:`render_html` is a pure function of
what it read.
"""

from __future__ import annotations

import csv
import io
import json
import logging
import statistics
from collections import Counter, defaultdict
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from importlib import resources
from pathlib import Path
from typing import Any

from netguide.launch.errors import InputError
from netguide.launch.output.plots import Geometry, esc, fmt, map_svg, num, plots_html
from netguide.launch.output.rundir import RunDir

log = logging.getLogger(__name__)

#: summary keys that hold one figure per phase; they go into the per-phase table
PHASE_KEYS = ("phase_ms", "messages", "bytes")
#: summary keys shown as headline figures above the tables, when present
HEADLINE = (
    "mission",
    "robots",
    "sensors",
    "cycles",
    "makespan",
    "arrived",
    "soc_over_lb",
    "path_ratio",
    "collisions",
    "stuck",
)


@dataclass
class Run:
    """What a run directory holds (``None`` or empty where a file is missing)."""

    name: str = ""
    roadmap: dict[str, Any] | None = None
    header: dict[str, Any] | None = None
    frames: list[tuple[int, dict[str, Any]]] = field(default_factory=list)
    summary: dict[str, Any] | None = None
    metrics: list[dict[str, str]] = field(default_factory=list)
    robots: list[dict[str, str]] = field(default_factory=list)
    visits: list[dict[str, str]] = field(default_factory=list)


def write_report(run_dir: Path) -> Path:
    """Write ``run_dir/report.html`` from the files in ``run_dir``; return its path."""
    page = render_html(load_run(run_dir))
    out = RunDir(run_dir).write_text("report.html", page)
    log.debug("wrote %s (%d bytes)", out, len(page))
    return out


# ---------------------------------------------------------------------------------------------
# reading (the only I/O)


def load_run(run_dir: Path) -> Run:
    if not run_dir.is_dir():
        raise InputError(f"{run_dir}: not a run directory")
    run = Run(name=run_dir.name)
    p = run_dir / "roadmap.json"
    if p.is_file():
        run.roadmap = _json_object(p)
    p = run_dir / "summary.json"
    if p.is_file():
        run.summary = _json_object(p)
    p = run_dir / "trace.jsonl"
    if p.is_file():
        run.header, run.frames = _read_trace(p)
    for name, attr in (
        ("metrics.csv", "metrics"),
        ("robots.csv", "robots"),
        ("visits.csv", "visits"),
    ):
        p = run_dir / name
        if p.is_file():
            setattr(run, attr, list(csv.DictReader(io.StringIO(p.read_text(encoding="utf-8")))))
    return run


def _json_object(path: Path) -> dict[str, Any]:
    try:
        obj = json.loads(path.read_text(encoding="utf-8"))
    except json.JSONDecodeError as err:
        raise InputError(f"{path}: not JSON ({err.msg}, line {err.lineno})") from err
    if not isinstance(obj, dict):
        raise InputError(f"{path}: expected a JSON object")
    return obj


def _read_trace(path: Path) -> tuple[dict[str, Any] | None, list[tuple[int, dict[str, Any]]]]:
    header: dict[str, Any] | None = None
    frames: list[tuple[int, dict[str, Any]]] = []
    for no, line in enumerate(path.read_text(encoding="utf-8").splitlines(), 1):
        if not line.strip():
            continue
        try:
            d = json.loads(line)
        except json.JSONDecodeError as err:
            raise InputError(f"{path}:{no}: not JSON ({err.msg})") from err
        if isinstance(d, dict) and d.get("type") == "header":
            header = d
            continue
        if not isinstance(d, dict) or not isinstance(d.get("pos"), dict):
            raise InputError(f"{path}:{no}: a frame needs a 'pos' object")
        cycle = d.get("cycle", len(frames))
        if not isinstance(cycle, int):
            raise InputError(f"{path}:{no}: 'cycle' must be an integer, not {cycle!r}")
        frames.append((cycle, d["pos"]))
    return header, frames


# ---------------------------------------------------------------------------------------------
# the page


def render_html(run: Run) -> str:
    """The page for ``run``: a pure function of what :func:`load_run` read."""
    summary = run.summary or {}
    graph = (run.roadmap or {}).get("graph")
    map_name = graph.get("name") if isinstance(graph, dict) else None
    if map_name is None and isinstance(summary.get("roadmap"), dict):
        map_name = summary["roadmap"].get("name")
    mission = summary.get("mission")
    title = " - ".join(str(s) for s in (mission, map_name, run.name) if s not in (None, ""))
    geo = Geometry(run.roadmap, (run.header or {}).get("sensors"))
    data, robot_count = _replay_data(run, geo)
    n = len(run.frames)
    sub = [f"{n} frames", f"{robot_count} robots"] if n else ["no trace.jsonl"]
    if run.roadmap is None:
        sub.append("no roadmap.json")
    else:
        sub.append(f"{len(geo.ids)} vertices, {len(geo.edges)} edges")
    parts = [
        "<!DOCTYPE html>\n<html lang='en'><head><meta charset='utf-8'>",
        "<meta name='viewport' content='width=device-width, initial-scale=1'>",
        f"<title>netguide run {esc(title)}</title><style>{_CSS}</style></head><body>",
        f"<header><h1>netguide run <span>{esc(title)}</span></h1>",
        f"<p class='sub'>{esc(', '.join(sub))}</p></header>",
        _headline(summary),
        "<main>",
        _player_html(geo, n) if (n or run.roadmap is not None) else "",
        plots_html(run.metrics),
        _visits_html(run.visits),
        _summary_html(summary),
        "</main>",
        f"<script type='application/json' id='run-data'>{_json_for_script(data)}</script>",
        f"<script>{_JS}</script>",
        "</body></html>\n",
    ]
    return "".join(parts).encode("ascii", "xmlcharrefreplace").decode("ascii")


def _json_for_script(obj: object) -> str:
    """JSON that is safe inside a ``<script>`` element: no ``<``, ``>`` or ``&`` appear raw."""
    text = json.dumps(obj, separators=(",", ":"), ensure_ascii=True, allow_nan=False)
    return text.replace("<", "\\u003c").replace(">", "\\u003e").replace("&", "\\u0026")


def _player_html(geo: Geometry, n: int) -> str:
    controls = ""
    if n:
        controls = (
            "<div id='controls'>"
            "<button id='play' title='play / pause (space)'>&#9654; play</button>"
            "<button id='prev' title='step back (left arrow)'>&#9664;</button>"
            "<button id='next' title='step on (right arrow)'>&#9654;</button>"
            f"<input id='slider' type='range' min='0' max='{max(n - 1, 0)}' step='1' value='0'>"
            "<label>speed <select id='speed'>"
            + "".join(
                f"<option value='{v}'{' selected' if v == 4 else ''}>{v} cycles/s</option>"
                for v in (1, 2, 4, 10, 25, 60)
            )
            + "</select></label></div>"
            "<p id='status'></p>"
            "<div id='selection'><label>robot <select id='robot'><option value='-1'>none</option>"
            "</select></label> <label><input id='allgoals' type='checkbox'> all goals</label>"
            "<p id='robotinfo'>Click a robot, or pick one, to see its goal and its path.</p></div>"
        )
    hint = "wheel: zoom, drag: pan, double click: whole map"
    return (
        "<section id='replay'><h2>Replay</h2><div id='mapbox'>"
        + map_svg(geo)
        + f"</div>{controls}<p class='hint'>{hint}</p></section>"
    )


def _replay_data(run: Run, geo: Geometry) -> tuple[dict[str, Any], int]:
    """The trace as compact arrays: ``frames[f][i]`` is robot ``i``'s vertex index or -1."""
    header = run.header or {}
    robots: Mapping[str, Any] = (
        header["robots"] if isinstance(header.get("robots"), Mapping) else {}
    )
    ids: list[str] = [str(r) for r in robots]
    slot = {r: i for i, r in enumerate(ids)}
    for _, pos in run.frames:
        for r in pos:
            if str(r) not in slot:
                slot[str(r)] = len(ids)
                ids.append(str(r))
    unknown: set[str] = set()

    def where(v: object) -> int:
        if v is None:
            return -1
        i = geo.index.get(str(v))
        if i is None:
            unknown.add(str(v))
            return -1
        return i

    frames = []
    for _, pos in run.frames:
        row = [-1] * len(ids)
        for r, v in pos.items():
            row[slot[str(r)]] = where(v)
        frames.append(row)
    meta: list[Mapping[str, Any]] = [
        robots[r] if isinstance(robots.get(r), Mapping) else {} for r in ids
    ]
    starts = [m.get("start") for m in meta]
    goals = [m.get("goal") for m in meta]
    rows = {str(row.get("robot")): row for row in run.robots}
    info = [
        {k: v for k, v in rows.get(r, {}).items() if k not in ("robot", "start", "goal")}
        for r in ids
    ]
    if unknown:
        log.warning(
            "trace.jsonl: %d vertices not in roadmap.json, e.g. %s", len(unknown), min(unknown)
        )
    metric_cycles = [c for c in (num(r.get("cycle")) for r in run.metrics) if c is not None]
    data = {
        "ids": ids,
        "cycles": [c for c, _ in run.frames],
        "frames": frames,
        "xs": [p[0] for p in geo.xy],
        "ys": [p[1] for p in geo.xy],
        "vid": [str(v) for v in geo.ids],
        "start": [where(v) for v in starts],
        "goal": [where(v) for v in goals],
        "startv": [None if v is None else str(v) for v in starts],
        "goalv": [None if v is None else str(v) for v in goals],
        "info": info if run.robots else None,
        "r": round(max(0.3 * geo.unit, 1.5), 2),
        # metrics.csv row c is the cycle that produced frame c + 1 when it has a row fewer
        "moff": 1 if metric_cycles and len(metric_cycles) == len(run.frames) - 1 else 0,
    }
    return data, len(ids)


def _headline(summary: Mapping[str, Any]) -> str:
    cells = [
        f"<div><b>{esc(fmt(summary[k]))}</b><span>{esc(k)}</span></div>"
        for k in HEADLINE
        if k in summary and not isinstance(summary[k], Mapping | list)
    ]
    return f"<div id='headline'>{''.join(cells)}</div>" if cells else ""


def _visits_html(visits: Sequence[Mapping[str, str]]) -> str:
    if not visits:
        return ""
    per_robot: Counter[str] = Counter()
    cells_of: defaultdict[str, set[str]] = defaultdict(set)
    times_of: defaultdict[str, list[float]] = defaultdict(list)
    for v in visits:
        robot, cell, t = str(v.get("robot")), str(v.get("cell_or_point")), num(v.get("time"))
        per_robot[robot] += 1
        cells_of[robot].add(cell)
        if t is not None:
            times_of[cell].append(t)
    gaps = []
    for ts in times_of.values():
        ts.sort()
        gaps += [b - a for a, b in zip(ts, ts[1:], strict=False)]
    figures = {
        "visits": len(visits),
        "cells or points": len(times_of),
        "mean revisit interval": statistics.fmean(gaps) if gaps else None,
        "max revisit interval": max(gaps) if gaps else None,
    }
    rows = "".join(
        f"<tr><td>{esc(r)}</td><td>{per_robot[r]:,}</td><td>{len(cells_of[r]):,}</td></tr>"
        for r in sorted(per_robot, key=lambda s: (len(s), s))
    )
    return (
        "<section id='visits'><h2>Visits</h2>"
        + _kv_table(figures)
        + "<table class='grid'><thead><tr><th>robot</th><th>visits</th><th>distinct cells</th>"
        + f"</tr></thead><tbody>{rows}</tbody></table></section>"
    )


def _kv_table(items: Mapping[str, Any]) -> str:
    rows = "".join(f"<tr><th>{esc(k)}</th><td>{esc(fmt(v))}</td></tr>" for k, v in items.items())
    return f"<table class='kv'>{rows}</table>"


def _summary_html(summary: Mapping[str, Any]) -> str:
    if not summary:
        return "<section id='summary'><h2>Summary</h2><p>no summary.json</p></section>"
    main = {k: v for k, v in summary.items() if not (k in PHASE_KEYS and isinstance(v, Mapping))}
    out = ["<section id='summary'><h2>Summary</h2>", _kv_table(main)]
    tables = {k: summary[k] for k in PHASE_KEYS if isinstance(summary.get(k), Mapping)}
    if tables:
        phases: list[str] = []
        for t in tables.values():
            phases += [str(p) for p in t if str(p) not in phases]
        cols: list[tuple[str, str, str | None]] = []  # (heading, table, sub key)
        for key, t in tables.items():
            subs: list[str] = []
            for v in t.values():
                if isinstance(v, Mapping):
                    subs += [str(s) for s in v if str(s) not in subs]
            label = "ms" if key == "phase_ms" else key
            cols += [(f"{label} {s}", key, s) for s in subs] if subs else [(label, key, None)]
        head = "".join(f"<th>{esc(h)}</th>" for h, _, _ in cols)
        body = []
        for p in phases:
            cells = []
            for _, key, sub in cols:
                v = tables[key].get(p)
                if sub is not None:
                    v = v.get(sub) if isinstance(v, Mapping) else None
                cells.append(f"<td>{esc(fmt(v))}</td>")
            body.append(f"<tr><th>{esc(p)}</th>{''.join(cells)}</tr>")
        out.append(
            f"<h3>Per phase</h3><table class='grid'><thead><tr><th>phase</th>{head}</tr></thead>"
            f"<tbody>{''.join(body)}</tbody></table>"
        )
    out.append("</section>")
    return "".join(out)


def _asset(name: str) -> str:
    """A file of the page's styling or script, shipped as package data (``assets/``)."""
    return "\n" + resources.files("netguide.launch.output").joinpath("assets", name).read_text(
        encoding="utf-8"
    )


_CSS = _asset("report.css")
_JS = _asset("report.js")
