"""``report.html`` of a run directory (interfaces.md "Run directory"): one self-contained page,
drawn per mission as docs/interfaces.md "Report pages" describes (the area and fence patrols'
parts are :mod:`.page_area` and :mod:`.page_fence`).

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
import math
import statistics
from collections import Counter, defaultdict
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from importlib import resources
from pathlib import Path
from typing import Any

from netguide.launch.errors import InputError
from netguide.launch.output.charts import histogram_svg
from netguide.launch.output.page_area import area_data, area_sections, frame_times
from netguide.launch.output.page_fence import fence_sections
from netguide.launch.output.plots import Geometry, esc, map_svg, num, plots_html
from netguide.launch.output.rundir import RunDir
from netguide.launch.output.tables import headline, kv_table, summary_html

log = logging.getLogger(__name__)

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
    #: ``trajectory.json`` of a fence patrol; ``patrol_cycle.json`` of an area patrol
    trajectory: dict[str, Any] | None = None
    patrol_cycle: dict[str, Any] | None = None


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
    for name, attr in (("trajectory.json", "trajectory"), ("patrol_cycle.json", "patrol_cycle")):
        p = run_dir / name
        if p.is_file():
            setattr(run, attr, _json_object(p))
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

#: replay speeds offered (cycles or frames per second); the default fits the run's length
SPEEDS = (1, 2, 4, 10, 25, 60, 100, 250, 600)
#: the default speed plays the whole replay in about this many seconds
REPLAY_S = 40.0


def default_speed(n: int) -> int:
    """The offered speed closest (in ratio) to playing ``n`` frames in ``REPLAY_S`` seconds."""
    want = max(n, 1) / REPLAY_S
    return min(SPEEDS, key=lambda v: abs(math.log(v / want)))


def render_html(run: Run) -> str:
    """The page for ``run``: a pure function of what :func:`load_run` read."""
    summary = run.summary or {}
    graph = (run.roadmap or {}).get("graph")
    map_name = graph.get("name") if isinstance(graph, dict) else None
    if map_name is None and isinstance(summary.get("roadmap"), dict):
        map_name = summary["roadmap"].get("name")
    mission = summary.get("mission")
    title = " - ".join(str(s) for s in (mission, map_name, run.name) if s not in (None, ""))
    if mission == "fence-patrol":
        sub, body, data = _fence_body(run, summary)
    else:
        sub, body, data = _graph_body(run, summary, mission)
    parts = [
        "<!DOCTYPE html>\n<html lang='en'><head><meta charset='utf-8'>",
        "<meta name='viewport' content='width=device-width, initial-scale=1'>",
        f"<title>netguide run {esc(title)}</title><style>{_CSS}</style></head><body>",
        f"<header><h1>netguide run <span>{esc(title)}</span></h1>",
        f"<p class='sub'>{esc(', '.join(sub))}</p></header>",
        headline(summary, HEADLINE),
        "<main>",
        *body,
        "</main>",
        f"<script type='application/json' id='run-data'>{_json_for_script(data)}</script>",
        "<pre id='drawn' hidden></pre>",
        f"<script>{_JS}</script>",
        "</body></html>\n",
    ]
    return "".join(parts).encode("ascii", "xmlcharrefreplace").decode("ascii")


def _graph_body(
    run: Run, summary: Mapping[str, Any], mission: object
) -> tuple[list[str], list[str], dict[str, Any]]:
    """A navigation or area patrol page: the replay over the roadmap, plots, tables."""
    geo = Geometry(run.roadmap, (run.header or {}).get("sensors"))
    data, robot_count = _replay_data(run, geo)
    n = len(run.frames)
    sub = [f"{n} frames", f"{robot_count} robots"] if n else ["no trace.jsonl"]
    if run.roadmap is None:
        sub.append("no roadmap.json")
    else:
        sub.append(f"{len(geo.ids)} vertices, {len(geo.edges)} edges")
    data["mission"] = str(mission) if mission is not None else ""
    data["speed"] = default_speed(n)
    extra: list[str] = []
    tail: list[str] = []
    skip: tuple[str, ...] = ()
    if mission == "area-patrol":
        step = num(summary.get("trace_step")) or 1.0
        times = frame_times(run.metrics, n, step)
        slot = {r: i for i, r in enumerate(data["ids"])}
        data.update(area_data(summary, cycle=run.patrol_cycle, times=times, slot=slot, geo=geo))
        data["times"] = [round(t, 3) for t in times]
        extra, intervals = area_sections(summary, run.visits, data=data, times=times, geo=geo)
        tail.append(intervals)
        skip = ("intervals", "phases")
    else:
        extra = [_path_ratio_svg(run.robots)] if run.robots else []
        extra = [e for e in extra if e]
    kind = "area" if mission == "area-patrol" else "navigate"
    body = [
        _player_html(map_svg(geo), n, speed=data["speed"], legend=_legend(kind))
        if (n or run.roadmap is not None)
        else "",
        plots_html(run.metrics, extra),
        *tail,
        _visits_html(run.visits),
        summary_html(summary, skip=skip),
    ]
    return sub, body, data


def _fence_body(
    run: Run, summary: Mapping[str, Any]
) -> tuple[list[str], list[str], dict[str, Any]]:
    """A fence patrol page: the replay along the fence, the space-time diagram, tables."""
    replay, data, sections = fence_sections(summary, run.trajectory, run.visits)
    if data is None:
        sub = ["no trajectory.json"]
        data = {"ids": [], "cycles": [], "frames": []}
        player = ""
    else:
        n = len(data["frames"])
        sub = [f"{n} frames", f"{len(data['ids'])} robots", f"{num(summary.get('length'))} m fence"]
        data["mission"] = "fence-patrol"
        data["speed"] = default_speed(n)
        data["moff"] = 0
        player = _player_html(replay, n, speed=data["speed"], legend=_legend("fence"))
    body = [player, *sections, summary_html(summary, skip=("epochs",))]
    return sub, body, data


#: the legend's entries: (swatch SVG, label) per kind of page
_SWATCH = {
    "vertex": "<circle cx='9' cy='7' r='2.5' fill='#5b6069'/>",
    "edge": "<path d='M1 7H17' stroke='#9aa0a8' stroke-width='1.5'/>",
    "sensor": "<path d='M9 1L15 7L9 13L3 7z' fill='hsl(200,55%,36%)' stroke='#fff'/>",
    "region": "<circle cx='9' cy='7' r='6' fill='hsl(200,65%,82%)'/>",
    "robot": "<circle cx='9' cy='7' r='5' fill='hsl(137,65%,42%)' stroke='#fff'/>",
    "stop": "<circle cx='9' cy='7' r='5' fill='hsl(137,65%,42%)' stroke='#111' stroke-width='2'/>",
    "queue": "<rect x='2' y='1' width='14' height='12' rx='3' fill='#333'/><text x='9' y='11'"
    " font-size='10' fill='#fff' text-anchor='middle'>3</text>",
    "goal": "<path d='M4 2L14 12M4 12L14 2' stroke='hsl(137,65%,42%)' stroke-width='2'/>",
    "trail": "<path d='M1 7H17' stroke='hsl(137,65%,42%)' stroke-width='3'/>",
    "cycle": "<path d='M1 7H17' stroke='#f0a020' stroke-width='2' stroke-dasharray='4 2'/>",
    "event": "<path d='M9 1L11 6L16 6L12 9L13 14L9 11L5 14L6 9L2 6L7 6z' fill='#e0206a'/>",
    "loss": "<path d='M3 1L15 13M3 13L15 1' stroke='#000' stroke-width='2.5'/>",
    "fence": "<path d='M1 7H17' stroke='#5b6069' stroke-width='3'/>",
    "point": "<path d='M9 1V13' stroke='#2ca02c' stroke-dasharray='2 2' stroke-width='1.5'/>",
}
_LEGEND = {
    "navigate": (
        ("vertex", "vertex"),
        ("edge", "edge"),
        ("sensor", "sensor node"),
        ("region", "its region (the vertices it plans for)"),
        ("robot", "robot (click: its path)"),
        ("stop", "robot that stayed this cycle, off its goal (a stop)"),
        ("queue", "robots queued to enter at a start vertex"),
        ("goal", "goal of the selected robot"),
        ("trail", "path so far of the selected robot"),
    ),
    "area": (
        ("vertex", "cell"),
        ("edge", "move"),
        ("cycle", "the patrol cycle"),
        ("robot", "robot (click: its path)"),
        ("event", "event (bright while it is handled)"),
        ("loss", "robot lost here"),
        ("trail", "path so far of the selected robot"),
    ),
    "fence": (
        ("fence", "the fence (metres from the left end)"),
        ("point", "sample point"),
        ("robot", "robot, on its own lane"),
    ),
}


def _legend(kind: str) -> str:
    items = "".join(
        f"<span><svg viewBox='0 0 18 14' width='18' height='14'>{_SWATCH[key]}</svg>"
        f"{esc(label)}</span>"
        for key, label in _LEGEND[kind]
    )
    return f"<div id='legend'>{items}</div>"


def _path_ratio_svg(robots: Sequence[Mapping[str, str]]) -> str:
    """The histogram of ``steps / lb`` over the arrived robots (``robots.csv``)."""
    ratios = []
    for r in robots:
        steps, lb = num(r.get("steps")), num(r.get("lb"))
        if steps is not None and lb is not None and lb > 0:
            ratios.append(steps / lb)
    return histogram_svg("path ratio (steps / shortest path) of arrived robots", ratios)


def _json_for_script(obj: object) -> str:
    """JSON that is safe inside a ``<script>`` element: no ``<``, ``>`` or ``&`` appear raw."""
    text = json.dumps(obj, separators=(",", ":"), ensure_ascii=True, allow_nan=False)
    return text.replace("<", "\\u003c").replace(">", "\\u003e").replace("&", "\\u0026")


def _player_html(svg: str, n: int, *, speed: int, legend: str) -> str:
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
                f"<option value='{v}'{' selected' if v == speed else ''}>{v} per s</option>"
                for v in SPEEDS
            )
            + "</select></label></div>"
            "<p id='status'></p>"
            "<div id='selection'><label>robot <select id='robot'><option value='-1'>none</option>"
            "</select></label> <label><input id='allgoals' type='checkbox'> all goals</label>"
            "<p id='robotinfo'>Click a robot, or pick one, to see its goal and its path.</p></div>"
        )
    hint = "wheel: zoom, drag: pan, double click: whole map"
    return (
        "<section id='replay'><h2>Replay</h2>"
        + legend
        + "<div id='mapbox'>"
        + svg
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
    # metrics.csv row c is the cycle that produced frame c + 1 when it has a row fewer
    moff = 1 if metric_cycles and len(metric_cycles) == len(run.frames) - 1 else 0
    data: dict[str, Any] = {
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
        "moff": moff,
        "first": next((f for f, row in enumerate(frames) if any(v >= 0 for v in row)), 0),
    }
    data["enf"] = _per_frame(run, "enforcements", moff)
    return data, len(ids)


def _per_frame(run: Run, column: str, moff: int) -> list[float | None] | None:
    """``metrics.csv``'s ``column`` per frame (the row of the cycle that produced the frame)."""
    if not run.metrics or column not in run.metrics[0]:
        return None
    by_cycle = {num(r.get("cycle")): num(r.get(column)) for r in run.metrics}
    return [by_cycle.get(float(c - moff)) for c, _ in run.frames]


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
        + kv_table(figures)
        + "<table class='grid'><thead><tr><th>robot</th><th>visits</th><th>distinct cells</th>"
        + f"</tr></thead><tbody>{rows}</tbody></table></section>"
    )


def _asset(name: str) -> str:
    """A file of the page's styling or script, shipped as package data (``assets/``)."""
    return "\n" + resources.files("netguide.launch.output").joinpath("assets", name).read_text(
        encoding="utf-8"
    )


_CSS = _asset("report.css")
_JS = _asset("report.js")
