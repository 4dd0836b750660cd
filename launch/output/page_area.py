"""The area patrol's part of a run's page (docs/interfaces.md "Report pages"; the figures are
docs/area-patrol.md's): the patrol cycle, events and losses for the replay, a timeline, the
intervals over time, a heat map of per-cell idleness and the intervals as compact tables.

Pure functions of what :func:`netguide.launch.output.report.load_run` read: ``summary.json``
(events, losses, phases, intervals), ``metrics.csv`` (the time of each frame), ``visits.csv``
and ``patrol_cycle.json`` (the cycle's vertices in order).
"""

from __future__ import annotations

import bisect
import math
import statistics
from collections import defaultdict
from collections.abc import Mapping, Sequence
from typing import Any

from netguide.launch.output.charts import heat_colour, histogram_svg, scale_svg
from netguide.launch.output.plots import Geometry, esc, fmt, num, plot_svg
from netguide.launch.output.tables import records_table

#: the intervals-over-time plot has this many time bins
TIME_BINS = 60


def frame_times(metrics: Sequence[Mapping[str, str]], n: int, step: float) -> list[float]:
    """The patrol time of each of ``n`` frames: ``metrics.csv``'s ``time``, else ``f * step``."""
    ts = [num(r.get("time")) for r in metrics]
    if len(ts) == n and all(t is not None for t in ts):
        return [t for t in ts if t is not None]
    return [f * step for f in range(n)]


def _frame_at(times: Sequence[float], t: float) -> int:
    return max(0, min(len(times) - 1, bisect.bisect_left(times, t - 1e-9)))


def area_data(
    summary: Mapping[str, Any],
    *,
    cycle: Mapping[str, Any] | None,
    times: Sequence[float],
    slot: Mapping[str, int],
    geo: Geometry,
) -> dict[str, Any]:
    """The replay's extras: the cycle (vertex indices), events and losses (frames)."""
    cells = {str(c): i for c, i in _cell_index(geo).items()}
    order = [geo.index[str(v)] for v in (cycle or {}).get("vertices", []) if str(v) in geo.index]
    events = []
    for e in summary.get("events") or []:
        if not isinstance(e, Mapping) or not isinstance(e.get("at"), list) or not times:
            continue
        v = cells.get(str(tuple(e["at"])))
        t0, t1 = num(e.get("time")), num(e.get("finished_at"))
        if v is None or t0 is None:
            continue
        f0 = _frame_at(times, t0)
        f1 = _frame_at(times, t1) if t1 is not None else len(times) - 1
        events.append({"v": v, "f0": f0, "f1": max(f1, f0), "kind": str(e.get("kind", ""))})
    losses = []
    for loss in summary.get("losses") or []:
        t = num(loss.get("time")) if isinstance(loss, Mapping) else None
        r = slot.get(str(loss.get("robot"))) if isinstance(loss, Mapping) else None
        if t is not None and r is not None and times:
            losses.append({"i": r, "f": _frame_at(times, t)})
    return {"cycle": order, "events": events, "losses": losses}


def _cell_index(geo: Geometry) -> dict[tuple[int, int], int]:
    out: dict[tuple[int, int], int] = {}
    for i, nd in enumerate(geo.nodes):
        c = nd.get("cell")
        if isinstance(c, list) and len(c) == 2:
            out[(int(c[0]), int(c[1]))] = i
    return out


def _intervals(visits: Sequence[Mapping[str, str]]) -> dict[str, list[tuple[float, float]]]:
    """Per cell, ``(end time, length)`` of every interval between successive visits."""
    times: defaultdict[str, list[float]] = defaultdict(list)
    for v in visits:
        t = num(v.get("time"))
        if t is not None:
            times[str(v.get("cell_or_point"))].append(t)
    out: dict[str, list[tuple[float, float]]] = {}
    for cell, ts in times.items():
        ts.sort()
        out[cell] = [(b, b - a) for a, b in zip(ts, ts[1:], strict=False) if b - a > 1e-9]
    return out


def idleness(intervals: Sequence[tuple[float, float]]) -> float | None:
    """Time-averaged idleness of a cell: ``sum(I^2) / (2 sum(I))`` over its intervals."""
    total = math.fsum(i for _, i in intervals)
    return math.fsum(i * i for _, i in intervals) / (2 * total) if total > 0 else None


def heat_map_svg(geo: Geometry, per_cell: Mapping[str, float]) -> str:
    """Every cell a square coloured by its idleness (``per_cell``: ``"x,y"`` -> idleness)."""
    if not per_cell:
        return ""
    lo, hi = min(per_cell.values()), max(per_cell.values())
    span = hi - lo if hi > lo else 1.0
    u = geo.unit
    out = [f"<svg id='heat' viewBox='0 0 {geo.width} {geo.height}'>"]
    for (x, y), i in _cell_index(geo).items():
        val = per_cell.get(f"{x},{y}")
        fill = heat_colour((val - lo) / span) if val is not None else "#d5d8dc"
        cx, cy = geo.xy[i]
        tip = f"cell {x},{y}: " + (f"idleness {fmt(val)}" if val is not None else "not patrolled")
        out.append(
            f"<rect x='{cx - u / 2:.1f}' y='{cy - u / 2:.1f}' width='{u:.1f}' height='{u:.1f}'"
            f" fill='{fill}'><title>{esc(tip)}</title></rect>"
        )
    out.append("</svg>")
    return "".join(out) + scale_svg(lo, hi, "time-averaged idleness per cell")


def interval_plot(
    per_cell: Mapping[str, Sequence[tuple[float, float]]], times: Sequence[float]
) -> str:
    """Mean and longest interval ending in each time bin, against the frame (a ``plot``)."""
    ends = [(t, i) for ivs in per_cell.values() for t, i in ivs]
    if not ends or len(times) < 2:
        return ""
    t0, t1 = times[0], times[-1]
    width = (t1 - t0) / TIME_BINS or 1.0
    bins: list[list[float]] = [[] for _ in range(TIME_BINS)]
    for t, i in ends:
        bins[min(max(int((t - t0) / width), 0), TIME_BINS - 1)].append(i)
    xs = [float(_frame_at(times, t0 + (b + 0.5) * width)) for b in range(TIME_BINS)]
    mean = [statistics.fmean(b) if b else None for b in bins]
    worst = [max(b) if b else None for b in bins]
    return plot_svg("intervals ending in each time bin", xs, [("mean", mean), ("max", worst)])


def timeline_svg(data: Mapping[str, Any], n: int) -> str:
    """Events (spans from detection to done) and losses on the frame axis (a ``plot``)."""
    w, left, right, top = 360, 46, 8, 20
    pw = w - left - right
    rows = max(len(data["events"]), 1) + 1
    h = top + 14 * rows + 22
    c1 = max(n - 1, 1)

    def px(f: float) -> float:
        return left + f / c1 * pw

    out = [
        f"<svg class='plot' id='timeline' viewBox='0 0 {w} {h}' data-c0='0' data-c1='{c1}'"
        f" data-left='{left}' data-width='{pw}' data-vw='{w}'>",
        f"<text x='{left}' y='13' class='ptitle'>timeline: events and robot losses</text>",
        f"<rect x='{left}' y='{top}' width='{pw}' height='{14 * rows}' class='frame'/>",
    ]
    for k, e in enumerate(data["events"]):
        y = top + 4 + 14 * k
        out.append(
            f"<rect class='event' x='{px(e['f0']):.1f}' y='{y}' width='{max(px(e['f1']) - px(e['f0']), 2):.1f}'"
            f" height='8'><title>event {k + 1} ({esc(e['kind'])}): frames {e['f0']} to {e['f1']}</title></rect>"
            f"<text x='{left - 4}' y='{y + 8}' class='tick' text-anchor='end'>event {k + 1}</text>"
        )
    y = top + 14 * (rows - 1) + 4
    out.append(f"<text x='{left - 4}' y='{y + 8}' class='tick' text-anchor='end'>losses</text>")
    for loss in data["losses"]:
        x = px(loss["f"])
        out.append(
            f"<path class='loss' d='M{x - 4:.1f} {y}l8 8m0 -8l-8 8'><title>robot slot {loss['i']}"
            f" lost at frame {loss['f']}</title></path>"
        )
    out.append(
        f"<text x='{left}' y='{h - 6}' class='tick'>0</text>"
        f"<text x='{left + pw}' y='{h - 6}' class='tick' text-anchor='end'>frame {c1}</text>"
        f"<line class='cursor' x1='{left}' x2='{left}' y1='{top}' y2='{top + 14 * rows}'/></svg>"
    )
    return "".join(out)


def intervals_html(
    summary: Mapping[str, Any], per_cell: Mapping[str, Sequence[tuple[float, float]]], geo: Geometry
) -> str:
    """The intervals as compact tables (per phase, and the per-cell distribution), the
    histogram of per-cell mean intervals and the idleness heat map."""
    phases = summary.get("phases")
    rows = (
        [{"phase": k, **v} for k, v in phases.items() if isinstance(v, Mapping)]
        if isinstance(phases, Mapping)
        else []
    )
    means = [statistics.fmean(i for _, i in ivs) for ivs in per_cell.values() if ivs]
    idle = {c: x for c, ivs in per_cell.items() if (x := idleness(ivs)) is not None}
    dist: list[dict[str, Any]] = []
    for name, vals in (("mean interval", means), ("idleness", list(idle.values()))):
        if vals:
            q = statistics.quantiles(vals, n=20) if len(vals) > 1 else [vals[0]] * 19
            dist.append(
                {
                    "per cell": name,
                    "cells": len(vals),
                    "min": min(vals),
                    "p50": q[9],
                    "p95": q[18],
                    "max": max(vals),
                }
            )
    return (
        "<section id='intervals'><h2>Intervals and idleness</h2><div class='cols'><div>"
        + "<h3>per phase (from summary.json)</h3>"
        + records_table(rows)
        + "<h3>per cell (from visits.csv)</h3>"
        + records_table(dist)
        + histogram_svg("mean interval per cell", means)
        + "</div><div><h3>idleness heat map</h3>"
        + heat_map_svg(geo, idle)
        + "</div></div></section>"
    )


def area_sections(
    summary: Mapping[str, Any],
    visits: Sequence[Mapping[str, str]],
    *,
    data: Mapping[str, Any],
    times: Sequence[float],
    geo: Geometry,
) -> tuple[list[str], str]:
    """The extra plots (timeline, intervals over time) and the intervals section."""
    per_cell = _intervals(visits)
    plots = [timeline_svg(data, len(times)), interval_plot(per_cell, times)]
    return [p for p in plots if p], intervals_html(summary, per_cell, geo)
