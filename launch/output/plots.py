"""The SVG drawings of a run's page (interfaces.md "Run directory"): the map and the plots.

:class:`Geometry` puts the roadmap and the sensors in map units; :func:`map_svg` draws it with
the sensors' partitions (the page's script adds the robots); :func:`plots_html` draws
``metrics.csv`` as small line plots. :func:`esc`, :func:`fmt` and :func:`num` are the value
formatting the drawings share with the page's tables.
"""

from __future__ import annotations

import html
import json
import logging
import math
from collections.abc import Iterable, Mapping, Sequence
from typing import Any

log = logging.getLogger(__name__)

#: the map's viewBox is this many units on its longer side
MAP_SIZE = 1000.0
#: the plots: title and the metrics.csv columns drawn in it (a plot with no column is left out)
PLOTS = (
    ("planning ms per cycle", ("planning_ms",)),
    ("max-plus iterations", ("iterations",)),
    ("robots on the roadmap / moved", ("on_roadmap", "moved")),
    ("enforcements", ("enforcements",)),
    ("idleness (time since the last visit)", ("average_idleness", "worst_idleness")),
)
SERIES_COLOURS = ("#1f77b4", "#d62728", "#2ca02c", "#9467bd")


def esc(value: object) -> str:
    return html.escape(str(value), quote=True)


def fmt(v: object) -> str:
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
        return " \u00b7 ".join(f"{k} {fmt(x)}" for k, x in v.items()) or "-"
    if isinstance(v, list | tuple):
        if not v:
            return "none"
        head = ", ".join(
            fmt(x) if not isinstance(x, Mapping | list) else json.dumps(x) for x in v[:8]
        )
        return head + (f", ... ({len(v)} in all)" if len(v) > 8 else "")
    return str(v)


def num(s: object) -> float | None:
    try:
        x = float(str(s))
    except ValueError:
        return None
    return x if math.isfinite(x) else None


def _sensor_colour(i: int, light: bool = False) -> str:
    """Sensor ``i``'s hue: the golden-angle sequence of the robots' colours, turned by 200 deg."""
    hue = (i * 137.508 + 200.0) % 360.0
    return f"hsl({hue:.1f},{'65%,82' if light else '55%,36'}%)"


class Geometry:
    """The roadmap in map units (``MAP_SIZE`` on the longer side, y up), and the sizes to draw."""

    def __init__(self, roadmap: Mapping[str, Any] | None, sensors: object) -> None:
        rm = roadmap or {}
        nodes = [nd for nd in rm.get("nodes", []) if isinstance(nd, Mapping) and "id" in nd]
        raw_edges = rm.get("edges", rm.get("links", []))
        self.directed = bool(rm.get("directed", False))
        self.nodes: list[Mapping[str, Any]] = nodes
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
                x, y = num(s.get("x")), num(s.get("y"))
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
    x, y = num(nd.get("x")), num(nd.get("y"))
    if (x is None or y is None) and isinstance(nd.get("pos"), list | tuple) and len(nd["pos"]) >= 2:
        x, y = num(nd["pos"][0]), num(nd["pos"][1])
    return (x, y) if x is not None and y is not None else None


def _dots(points: Iterable[tuple[float, float]], r: float) -> str:
    """Path data for a circle of radius ``r`` around each point (one element for many)."""
    return "".join(
        f"M{x - r:.2f} {y:.2f}a{r:.2f} {r:.2f} 0 1 0 {2 * r:.2f} 0a{r:.2f} {r:.2f} 0 1 0 {-2 * r:.2f} 0"
        for x, y in points
    )


def map_svg(geo: Geometry) -> str:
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
                f"<path fill='{_sensor_colour(i, light=True)}' d='{d}'><title>sensor {esc(sid)}</title></path>"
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
            f"<title>sensor {esc(sid)}: {len(verts)} vertices</title></path>"
        )
    out.append(
        "</g><g id='trail'></g><g id='goals'></g><g id='robots'></g><g id='marks'></g></svg>"
    )
    return "".join(out)


def plot_svg(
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
        f"<text x='{left}' y='13' class='ptitle'>{esc(title)}</text>",
        f"<rect x='{left}' y='{top}' width='{pw}' height='{ph}' class='frame'/>",
        f"<text x='{left - 4}' y='{top + 4}' class='tick' text-anchor='end'>{esc(fmt(hi))}</text>",
        f"<text x='{left - 4}' y='{top + ph}' class='tick' text-anchor='end'>{esc(fmt(lo))}</text>",
        f"<text x='{left}' y='{h - 6}' class='tick'>{esc(fmt(c0))}</text>",
        f"<text x='{left + pw}' y='{h - 6}' class='tick' text-anchor='end'>cycle {esc(fmt(c1))}</text>",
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
                f" style='fill:{colour}'>{esc(name)}</text>"
            )
    out.append(f"<line class='cursor' x1='{left}' x2='{left}' y1='{top}' y2='{top + ph}'/></svg>")
    return "".join(out)


def plots_html(metrics: Sequence[Mapping[str, str]], extra: Sequence[str] = ()) -> str:
    """``metrics.csv`` as line plots, after the ``extra`` ones (SVG drawn by the caller)."""
    if not metrics:
        return ""
    xs = [num(r.get("cycle")) for r in metrics]
    cycles: list[float] = [x if x is not None else float(i) for i, x in enumerate(xs)]
    plots = []
    for title, cols in PLOTS:
        series = [(c, [num(r.get(c)) for r in metrics]) for c in cols if c in metrics[0]]
        series = [(c, ys) for c, ys in series if any(y is not None for y in ys)]
        if series:
            plots.append(plot_svg(title, cycles, series))
    plots = [*extra, *plots]
    if not plots:
        return ""
    return (
        "<section id='plots'><h2>Per cycle</h2><div class='plots'>"
        + "".join(plots)
        + "</div><p class='hint'>from metrics.csv; click a plot to jump to that cycle</p></section>"
    )
