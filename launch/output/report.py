"""``report.html`` of a run directory (interfaces.md "Run directory"): one self-contained page.

The page replays ``trace.jsonl`` over ``roadmap.json`` (the roadmap and the sensors' partitions
are drawn in SVG here; inline JavaScript moves the robots frame by frame), and shows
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
import html
import io
import json
import logging
import math
import statistics
from collections import Counter, defaultdict
from collections.abc import Iterable, Mapping, Sequence
from dataclasses import dataclass, field
from importlib import resources
from pathlib import Path
from typing import Any

from netguide.launch.errors import InputError
from netguide.launch.output.rundir import RunDir

log = logging.getLogger(__name__)

#: the map's viewBox is this many units on its longer side
MAP_SIZE = 1000.0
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
#: the plots: title and the metrics.csv columns drawn in it (a plot with no column is left out)
PLOTS = (
    ("planning ms per cycle", ("planning_ms",)),
    ("max-plus iterations", ("iterations",)),
    ("robots on the roadmap / moved", ("on_roadmap", "moved")),
    ("enforcements", ("enforcements",)),
)
SERIES_COLOURS = ("#1f77b4", "#d62728", "#2ca02c", "#9467bd")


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
    geo = _Geometry(run.roadmap, (run.header or {}).get("sensors"))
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
        f"<title>netguide run {_esc(title)}</title><style>{_CSS}</style></head><body>",
        f"<header><h1>netguide run <span>{_esc(title)}</span></h1>",
        f"<p class='sub'>{_esc(', '.join(sub))}</p></header>",
        _headline(summary),
        "<main>",
        _player_html(geo, n) if (n or run.roadmap is not None) else "",
        _plots_html(run.metrics),
        _visits_html(run.visits),
        _summary_html(summary),
        "</main>",
        f"<script type='application/json' id='run-data'>{_json_for_script(data)}</script>",
        f"<script>{_JS}</script>",
        "</body></html>\n",
    ]
    return "".join(parts).encode("ascii", "xmlcharrefreplace").decode("ascii")


def _esc(value: object) -> str:
    return html.escape(str(value), quote=True)


def _json_for_script(obj: object) -> str:
    """JSON that is safe inside a ``<script>`` element: no ``<``, ``>`` or ``&`` appear raw."""
    text = json.dumps(obj, separators=(",", ":"), ensure_ascii=True, allow_nan=False)
    return text.replace("<", "\\u003c").replace(">", "\\u003e").replace("&", "\\u0026")


def _fmt(v: object) -> str:
    if isinstance(v, bool):
        return "yes" if v else "no"
    if isinstance(v, int):
        return f"{v:,}"
    if isinstance(v, float):
        if not math.isfinite(v):
            return str(v)
        return f"{v:,.0f}" if abs(v) >= 1e4 else f"{v:.4g}"
    if v is None:
        return "-"
    if isinstance(v, Mapping):
        return " \u00b7 ".join(f"{k} {_fmt(x)}" for k, x in v.items()) or "-"
    if isinstance(v, list | tuple):
        if not v:
            return "none"
        head = ", ".join(
            _fmt(x) if not isinstance(x, Mapping | list) else json.dumps(x) for x in v[:8]
        )
        return head + (f", ... ({len(v)} in all)" if len(v) > 8 else "")
    return str(v)


def _num(s: object) -> float | None:
    try:
        x = float(str(s))
    except ValueError:
        return None
    return x if math.isfinite(x) else None


def _sensor_colour(i: int, light: bool = False) -> str:
    """Sensor ``i``'s hue: the golden-angle sequence of the robots' colours, turned by 200 deg."""
    hue = (i * 137.508 + 200.0) % 360.0
    return f"hsl({hue:.1f},{'65%,82' if light else '55%,36'}%)"


class _Geometry:
    """The roadmap in map units (``MAP_SIZE`` on the longer side, y up), and the sizes to draw."""

    def __init__(self, roadmap: Mapping[str, Any] | None, sensors: object) -> None:
        rm = roadmap or {}
        nodes = [nd for nd in rm.get("nodes", []) if isinstance(nd, Mapping) and "id" in nd]
        raw_edges = rm.get("edges", rm.get("links", []))
        self.directed = bool(rm.get("directed", False))
        self.ids: list[Any] = [nd["id"] for nd in nodes]
        self.index: dict[str, int] = {str(v): i for i, v in enumerate(self.ids)}
        pts = [_node_xy(nd) for nd in nodes]
        if any(p is None for p in pts):
            log.warning("roadmap.json: nodes without x, y; drawing them on a circle")
            k = max(len(nodes), 1)
            pts = [(math.cos(2 * math.pi * i / k), math.sin(2 * math.pi * i / k)) for i in range(k)]
        xy: list[tuple[float, float]] = [p for p in pts if p is not None][: len(nodes)]
        self.sensors: list[tuple[str, tuple[float, float] | None, list[int]]] = []
        if isinstance(sensors, Mapping):
            for sid, s in sensors.items():
                s = s if isinstance(s, Mapping) else {}
                x, y = _num(s.get("x")), _num(s.get("y"))
                verts = [self.index[str(v)] for v in s.get("vertices", []) if str(v) in self.index]
                self.sensors.append(
                    (str(sid), (x, y) if x is not None and y is not None else None, verts)
                )
        edges: list[tuple[int, int]] = []
        seen: set[tuple[int, int]] = set()
        for e in raw_edges if isinstance(raw_edges, list) else []:
            if not isinstance(e, Mapping):
                continue
            a, b = self.index.get(str(e.get("source"))), self.index.get(str(e.get("target")))
            if a is None or b is None or a == b:
                continue
            key = (a, b) if self.directed else (min(a, b), max(a, b))
            if key not in seen:
                seen.add(key)
                edges.append(key)
        self.edges = edges
        allpts = xy + [p for _, p, _ in self.sensors if p is not None]
        lengths = sorted(math.dist(xy[a], xy[b]) for a, b in edges)
        unit = lengths[len(lengths) // 2] if lengths else 0.0
        if allpts:
            x0, x1 = min(p[0] for p in allpts), max(p[0] for p in allpts)
            y0, y1 = min(p[1] for p in allpts), max(p[1] for p in allpts)
        else:
            x0 = y0 = 0.0
            x1 = y1 = 1.0
        if unit <= 0.0:
            unit = max(x1 - x0, y1 - y0, 1e-9) / max(math.sqrt(len(xy)), 1.0)
        pad = 0.7 * unit
        span = max(x1 - x0, y1 - y0) + 2 * pad
        self.scale = MAP_SIZE / span
        self.width = round((x1 - x0 + 2 * pad) * self.scale, 1)
        self.height = round((y1 - y0 + 2 * pad) * self.scale, 1)
        self._x0, self._y1, self._pad = x0, y1, pad
        self.unit = unit * self.scale
        self.xy = [self.to_map(p) for p in xy]

    def to_map(self, p: tuple[float, float]) -> tuple[float, float]:
        return (
            round((p[0] - self._x0 + self._pad) * self.scale, 2),
            round((self._y1 - p[1] + self._pad) * self.scale, 2),
        )


def _node_xy(nd: Mapping[str, Any]) -> tuple[float, float] | None:
    x, y = _num(nd.get("x")), _num(nd.get("y"))
    if (x is None or y is None) and isinstance(nd.get("pos"), list | tuple) and len(nd["pos"]) >= 2:
        x, y = _num(nd["pos"][0]), _num(nd["pos"][1])
    return (x, y) if x is not None and y is not None else None


def _dots(points: Iterable[tuple[float, float]], r: float) -> str:
    """Path data for a circle of radius ``r`` around each point (one element for many)."""
    return "".join(
        f"M{x - r:.2f} {y:.2f}a{r:.2f} {r:.2f} 0 1 0 {2 * r:.2f} 0a{r:.2f} {r:.2f} 0 1 0 {-2 * r:.2f} 0"
        for x, y in points
    )


def _map_svg(geo: _Geometry) -> str:
    u = geo.unit
    sw = max(u * 0.045, 0.4)
    out = [
        f"<svg id='map' viewBox='0 0 {geo.width} {geo.height}' preserveAspectRatio='xMidYMid meet'>",
        "<defs><marker id='arrow' viewBox='0 0 10 10' refX='10' refY='5' markerWidth='5'",
        " markerHeight='5' orient='auto'><path d='M0 0L10 5L0 10z' fill='#8a8f98'/></marker></defs>",
        "<g id='partitions'>",
    ]
    for i, (sid, _, verts) in enumerate(geo.sensors):
        if verts:
            d = _dots((geo.xy[v] for v in verts), 0.5 * u)
            out.append(
                f"<path fill='{_sensor_colour(i, light=True)}' d='{d}'><title>sensor {_esc(sid)}</title></path>"
            )
    out.append("</g><g id='edges' stroke='#9aa0a8' fill='none'>")
    if geo.directed:
        pairs = set(geo.edges)
        shift, gap = 0.07 * u, 0.14 * u
        for a, b in geo.edges:
            (xa, ya), (xb, yb) = geo.xy[a], geo.xy[b]
            length = math.hypot(xb - xa, yb - ya) or 1.0
            ux, uy = (xb - xa) / length, (yb - ya) / length
            off = shift if (b, a) in pairs else 0.0
            xa, ya, xb, yb = xa - uy * off, ya + ux * off, xb - uy * off, yb + ux * off
            xb, yb = xb - ux * gap, yb - uy * gap
            out.append(
                f"<line x1='{xa:.2f}' y1='{ya:.2f}' x2='{xb:.2f}' y2='{yb:.2f}'"
                f" stroke-width='{sw:.2f}' marker-end='url(#arrow)'/>"
            )
    elif geo.edges:
        d = "".join(
            f"M{geo.xy[a][0]:.2f} {geo.xy[a][1]:.2f}L{geo.xy[b][0]:.2f} {geo.xy[b][1]:.2f}"
            for a, b in geo.edges
        )
        out.append(f"<path stroke-width='{sw:.2f}' d='{d}'/>")
    out.append("</g>")
    if geo.xy:
        out.append(f"<path id='vertices' fill='#5b6069' d='{_dots(geo.xy, max(0.09 * u, 0.6))}'/>")
    out.append("<g id='sensors'>")
    s = 0.36 * u
    for i, (sid, p, verts) in enumerate(geo.sensors):
        if p is None:
            continue
        x, y = geo.to_map(p)
        out.append(
            f"<path class='sensor' fill='{_sensor_colour(i)}' stroke-width='{sw:.2f}'"
            f" d='M{x:.2f} {y - s:.2f}L{x + s:.2f} {y:.2f}L{x:.2f} {y + s:.2f}L{x - s:.2f} {y:.2f}z'>"
            f"<title>sensor {_esc(sid)}: {len(verts)} vertices</title></path>"
        )
    out.append(
        "</g><g id='trail'></g><g id='goals'></g><g id='robots'></g><g id='marks'></g></svg>"
    )
    return "".join(out)


def _player_html(geo: _Geometry, n: int) -> str:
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
        + _map_svg(geo)
        + f"</div>{controls}<p class='hint'>{hint}</p></section>"
    )


def _replay_data(run: Run, geo: _Geometry) -> tuple[dict[str, Any], int]:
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
    metric_cycles = [c for c in (_num(r.get("cycle")) for r in run.metrics) if c is not None]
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
        f"<div><b>{_esc(_fmt(summary[k]))}</b><span>{_esc(k)}</span></div>"
        for k in HEADLINE
        if k in summary and not isinstance(summary[k], Mapping | list)
    ]
    return f"<div id='headline'>{''.join(cells)}</div>" if cells else ""


def _plot_svg(
    title: str, xs: Sequence[float], series: Sequence[tuple[str, list[float | None]]]
) -> str:
    w, h, left, right, top, bottom = 360, 130, 46, 8, 20, 20
    pw, ph = w - left - right, h - top - bottom
    vals = [v for _, ys in series for v in ys if v is not None]
    lo, hi = min(min(vals), 0.0), max(vals)
    if hi <= lo:
        hi = lo + 1.0
    c0, c1 = xs[0], xs[-1] if xs[-1] > xs[0] else xs[0] + 1.0

    def px(x: float) -> float:
        return left + (x - c0) / (c1 - c0) * pw

    def py(y: float) -> float:
        return top + ph - (y - lo) / (hi - lo) * ph

    out = [
        f"<svg class='plot' viewBox='0 0 {w} {h}' data-c0='{c0:g}' data-c1='{c1:g}'"
        f" data-left='{left}' data-width='{pw}' data-vw='{w}'>",
        f"<text x='{left}' y='13' class='ptitle'>{_esc(title)}</text>",
        f"<rect x='{left}' y='{top}' width='{pw}' height='{ph}' class='frame'/>",
        f"<text x='{left - 4}' y='{top + 4}' class='tick' text-anchor='end'>{_esc(_fmt(hi))}</text>",
        f"<text x='{left - 4}' y='{top + ph}' class='tick' text-anchor='end'>{_esc(_fmt(lo))}</text>",
        f"<text x='{left}' y='{h - 6}' class='tick'>{_esc(_fmt(c0))}</text>",
        f"<text x='{left + pw}' y='{h - 6}' class='tick' text-anchor='end'>cycle {_esc(_fmt(c1))}</text>",
    ]
    for k, (name, ys) in enumerate(series):
        colour = SERIES_COLOURS[k % len(SERIES_COLOURS)]
        pts = " ".join(
            f"{px(x):.1f},{py(y):.1f}" for x, y in zip(xs, ys, strict=True) if y is not None
        )
        out.append(f"<polyline fill='none' stroke='{colour}' stroke-width='1.3' points='{pts}'/>")
        if len(series) > 1:
            out.append(
                f"<text x='{left + pw - 4}' y='{top + 12 + 11 * k}' class='tick' text-anchor='end'"
                f" style='fill:{colour}'>{_esc(name)}</text>"
            )
    out.append(f"<line class='cursor' x1='{left}' x2='{left}' y1='{top}' y2='{top + ph}'/></svg>")
    return "".join(out)


def _plots_html(metrics: Sequence[Mapping[str, str]]) -> str:
    if not metrics:
        return ""
    xs = [_num(r.get("cycle")) for r in metrics]
    cycles: list[float] = [x if x is not None else float(i) for i, x in enumerate(xs)]
    plots = []
    for title, cols in PLOTS:
        series = [(c, [_num(r.get(c)) for r in metrics]) for c in cols if c in metrics[0]]
        series = [(c, ys) for c, ys in series if any(y is not None for y in ys)]
        if series:
            plots.append(_plot_svg(title, cycles, series))
    if not plots:
        return ""
    return (
        "<section id='plots'><h2>Per cycle</h2><div class='plots'>"
        + "".join(plots)
        + "</div><p class='hint'>from metrics.csv; click a plot to jump to that cycle</p></section>"
    )


def _visits_html(visits: Sequence[Mapping[str, str]]) -> str:
    if not visits:
        return ""
    per_robot: Counter[str] = Counter()
    cells_of: defaultdict[str, set[str]] = defaultdict(set)
    times_of: defaultdict[str, list[float]] = defaultdict(list)
    for v in visits:
        robot, cell, t = str(v.get("robot")), str(v.get("cell_or_point")), _num(v.get("time"))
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
        f"<tr><td>{_esc(r)}</td><td>{per_robot[r]:,}</td><td>{len(cells_of[r]):,}</td></tr>"
        for r in sorted(per_robot, key=lambda s: (len(s), s))
    )
    return (
        "<section id='visits'><h2>Visits</h2>"
        + _kv_table(figures)
        + "<table class='grid'><thead><tr><th>robot</th><th>visits</th><th>distinct cells</th>"
        + f"</tr></thead><tbody>{rows}</tbody></table></section>"
    )


def _kv_table(items: Mapping[str, Any]) -> str:
    rows = "".join(f"<tr><th>{_esc(k)}</th><td>{_esc(_fmt(v))}</td></tr>" for k, v in items.items())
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
        head = "".join(f"<th>{_esc(h)}</th>" for h, _, _ in cols)
        body = []
        for p in phases:
            cells = []
            for _, key, sub in cols:
                v = tables[key].get(p)
                if sub is not None:
                    v = v.get(sub) if isinstance(v, Mapping) else None
                cells.append(f"<td>{_esc(_fmt(v))}</td>")
            body.append(f"<tr><th>{_esc(p)}</th>{''.join(cells)}</tr>")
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
