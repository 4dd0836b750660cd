"""The fence patrol's page (docs/interfaces.md "Report pages"; the figures are
docs/fence-patrol.md's): a replay of the robots along the fence, the space-time diagram of the
seed's Figure 1, predicted against measured intervals per point, and every robot's visits,
the epochs and the points as tables.

Everything comes from ``trajectory.json`` (legs, stays, releases, when robots left, the team's
decisions), ``summary.json`` and ``visits.csv``. Within a leg a robot is drawn moving linearly
from its departure to its arrival (the file has the leg's ends, not its timing inside); between
legs it stands where the last one ended.
"""

from __future__ import annotations

import math
from collections import defaultdict
from collections.abc import Mapping, Sequence
from typing import Any

from netguide.launch.output.charts import bars_svg
from netguide.launch.output.plots import esc, fmt, num
from netguide.launch.output.tables import records_table

#: the replay samples the run this many times at most
FRAMES = 400
#: the map: the fence is drawn from X0 to X1 (map units), robots on lanes below it
X0, X1, MAP_W, LANE = 40.0, 960.0, 1000.0, 22.0


def _legs(traj: Mapping[str, Any]) -> dict[int, list[Mapping[str, Any]]]:
    out: defaultdict[int, list[Mapping[str, Any]]] = defaultdict(list)
    for g in traj.get("legs") or []:
        if isinstance(g, Mapping) and all(
            num(g.get(k)) is not None for k in ("start", "end", "depart", "arrive")
        ):
            out[int(g["robot"])].append(g)
    for legs in out.values():
        legs.sort(key=lambda g: float(g["depart"]))
    return out


def position(legs: Sequence[Mapping[str, Any]], rest: float | None, t: float) -> float | None:
    """A robot's position at ``t``: on a leg, linear from departure to arrival; between legs
    where the last one ended; before the first, at its start (or ``rest``, its first stay)."""
    where = legs[0]["start"] if legs else rest
    for g in legs:
        d, a = float(g["depart"]), float(g["arrive"])
        if t < d:
            break
        if t <= a and a > d:
            return float(g["start"]) + (float(g["end"]) - float(g["start"])) * (t - d) / (a - d)
        where = g["end"]
    return None if where is None else float(where)


def fence_data(traj: Mapping[str, Any], length: float) -> dict[str, Any]:
    """The replay: ``frames[f][i]`` is robot ``i``'s position in millimetres (-1: gone)."""
    legs = _legs(traj)
    count = int(num(traj.get("robots")) or 0)
    robots = sorted(set(range(1, count + 1)) | set(legs))
    rests: dict[int, float] = {}
    for s in traj.get("stays") or []:
        if isinstance(s, Mapping) and num(s.get("position")) is not None:
            rests.setdefault(int(s["robot"]), float(s["position"]))
    leave = {
        int(r): float(x)
        for r, x in (traj.get("leave") or {}).items()
        if str(r).isdigit() and num(x) is not None
    }
    end = max([float(g["arrive"]) for ls in legs.values() for g in ls] or [0.0])
    n = max(2, min(FRAMES, math.ceil(end) + 1))
    step = end / (n - 1) if end > 0 else 1.0
    times = [round(f * step, 6) for f in range(n)]
    frames = []
    for t in times:
        row = []
        for r in robots:
            x = position(legs.get(r, []), rests.get(r), t)
            gone = r in leave and t > leave[r]
            row.append(-1 if x is None or gone else round(x * 1000))
        frames.append(row)
    return {
        "ids": [str(r) for r in robots],
        "cycles": list(range(n)),
        "times": times,
        "frames": frames,
        "line": {"x0": X0, "x1": X1, "len": length, "y": 60.0, "lane": LANE},
        "r": 8.0,
    }


def fence_map_svg(length: float, robots: int, points: Sequence[float]) -> str:
    """The fence as a line with metre ticks and the sample points; the script adds robots."""
    h = 60 + LANE * (robots + 1)
    out = [
        f"<svg id='map' viewBox='0 0 {MAP_W} {h}' preserveAspectRatio='xMidYMid meet' class='fence'>",
        f"<path d='M{X0} 40H{X1}' stroke='#5b6069' stroke-width='4'/>",
    ]
    for m in range(int(length) + 1):
        x = X0 + (X1 - X0) * m / length
        out.append(
            f"<path d='M{x:.1f} 34V46' stroke='#5b6069'/><text x='{x:.1f}' y='28' class='tick'"
            f" text-anchor='middle'>{m} m</text>"
        )
    for p in points:
        x = X0 + (X1 - X0) * p / length
        out.append(
            f"<path class='point' d='M{x:.1f} 40V{h - 4}'><title>sample point {fmt(p)} m</title></path>"
        )
    out.append("<g id='trail'></g><g id='goals'></g><g id='robots'></g><g id='marks'></g></svg>")
    return "".join(out)


def _changes(traj: Mapping[str, Any]) -> list[tuple[float, str]]:
    """Membership changes (a decision with other members than the one before) and leaves."""
    out: list[tuple[float, str]] = []
    prev = None
    for d in traj.get("decisions") or []:
        if not isinstance(d, Mapping):
            continue
        members = d.get("members")
        if prev is not None and members != prev and num(d.get("release")) is not None:
            out.append((float(d["release"]), f"members {members}"))
        prev = members
    for r, x in (traj.get("leave") or {}).items():
        if num(x) is not None:
            out.append((float(x), f"robot {r} leaves"))
    return sorted(out)


def space_time_svg(
    traj: Mapping[str, Any], data: Mapping[str, Any], points: Sequence[float]
) -> str:
    """Robot positions along the fence (y) against time (x): legs, turns (flat stretches at an
    end), the overlap bands, the releases, membership changes; a ``plot`` with a cursor."""
    w, h, left, right, top, bottom = 760, 300, 50, 10, 22, 26
    pw, ph = w - left - right, h - top - bottom
    times, n = data["times"], len(data["times"])
    end = times[-1] or 1.0
    length = float(data["line"]["len"]) or 1.0

    def px(t: float) -> float:
        return left + t / end * pw

    def py(x: float) -> float:
        return top + ph - x / length * ph

    legs = _legs(traj)
    out = [
        f"<svg class='plot' id='spacetime' viewBox='0 0 {w} {h}' data-c0='0' data-c1='{n - 1}'"
        f" data-left='{left}' data-width='{pw}' data-vw='{w}'>",
        f"<text x='{left}' y='13' class='ptitle'>space-time: position along the fence against time"
        " (shaded: ranges two robots share)</text>",
        f"<rect x='{left}' y='{top}' width='{pw}' height='{ph}' class='frame'/>",
    ]
    spans = {
        r: (min(min(g["start"], g["end"]) for g in ls), max(max(g["start"], g["end"]) for g in ls))
        for r, ls in legs.items()
    }
    rs = sorted(spans)
    for a, b in zip(rs, rs[1:], strict=False):
        lo, hi = max(spans[a][0], spans[b][0]), min(spans[a][1], spans[b][1])
        if hi > lo:
            out.append(
                f"<rect class='overlap' x='{left}' y='{py(hi):.1f}' width='{pw}' height='{py(lo) - py(hi):.1f}'>"
                f"<title>robots {a} and {b} share {fmt(lo)} to {fmt(hi)} m</title></rect>"
            )
    for t in traj.get("releases") or []:
        if num(t) is not None:
            out.append(f"<path class='release' d='M{px(float(t)):.1f} {top}v{ph}'/>")
    for p in points:
        out.append(f"<path class='point' d='M{left} {py(p):.1f}h{pw}'/>")
    for k, r in enumerate(data["ids"]):
        ls = legs.get(int(r), [])
        if not ls:
            continue
        colour = f"hsl({(k * 137.508) % 360:.1f},65%,42%)"
        d = f"M{px(float(ls[0]['depart'])):.1f} {py(float(ls[0]['start'])):.1f}"
        for g in ls:
            d += f"L{px(float(g['depart'])):.1f} {py(float(g['start'])):.1f}"
            d += f"L{px(float(g['arrive'])):.1f} {py(float(g['end'])):.1f}"
        out.append(
            f"<path d='{d}' fill='none' stroke='{colour}' stroke-width='1.6'><title>robot {esc(r)}</title></path>"
        )
    for t, what in _changes(traj):
        x = px(t)
        out.append(
            f"<path class='change' d='M{x:.1f} {top}v{ph}'/><text x='{x + 3:.1f}' y='{top + 10}'"
            f" class='tick'>{esc(what)}</text>"
        )
    out.append(
        f"<text x='{left - 4}' y='{top + 4}' class='tick' text-anchor='end'>{fmt(length)} m</text>"
        f"<text x='{left - 4}' y='{top + ph}' class='tick' text-anchor='end'>0 m</text>"
        f"<text x='{left}' y='{h - 8}' class='tick'>0 s</text>"
        f"<text x='{left + pw}' y='{h - 8}' class='tick' text-anchor='end'>{fmt(end)} s</text>"
        f"<line class='cursor' x1='{left}' x2='{left}' y1='{top}' y2='{top + ph}'/></svg>"
    )
    return "".join(out)


def points_plot(points: Sequence[Mapping[str, Any]]) -> str:
    """Predicted against measured mean and longest interval per sample point."""
    rows = [p for p in points if isinstance(p, Mapping)]
    labels = [f"{fmt(p.get('at'))} m" for p in rows]

    def col(key: str) -> list[float | None]:
        return [num(p.get(key)) for p in rows]

    mean = bars_svg(
        "mean interval per point (s): predicted, measured (+-1 sd)",
        labels,
        [
            ("predicted", col("predicted_mean"), None),
            ("measured", col("observed_mean"), col("observed_sd")),
        ],
    )
    worst = bars_svg(
        "longest interval per point (s)",
        labels,
        [("predicted", col("predicted_max"), None), ("measured", col("observed_max"), None)],
    )
    return mean + worst


def visits_tables(visits: Sequence[Mapping[str, str]], robots: Sequence[str]) -> str:
    """Per robot and point: visits, first and last time; every robot, visits or not."""
    by: defaultdict[tuple[str, str], list[float]] = defaultdict(list)
    for v in visits:
        t = num(v.get("time"))
        if t is not None:
            by[(str(v.get("robot")), str(v.get("cell_or_point")))].append(t)
    pts = sorted({p for _, p in by}, key=lambda s: num(s) or 0.0)
    rows: list[dict[str, Any]] = []
    for r in robots:
        row: dict[str, Any] = {"robot": r, "visits": sum(len(by[(r, p)]) for p in pts)}
        for p in pts:
            ts = by.get((r, p), [])
            row[f"at {p} m"] = f"{len(ts)} ({fmt(min(ts))} to {fmt(max(ts))} s)" if ts else "0"
        rows.append(row)
    return records_table(rows, table_id="robot-visits")


def fence_sections(
    summary: Mapping[str, Any], traj: Mapping[str, Any] | None, visits: Sequence[Mapping[str, str]]
) -> tuple[str, dict[str, Any] | None, list[str]]:
    """The replay section, its data (``None`` without ``trajectory.json``) and the other
    sections (diagram, per-point plots, tables)."""
    length = num(summary.get("length")) or 1.0
    points = [
        p
        for p in (num(p.get("at")) for p in summary.get("points") or [] if isinstance(p, Mapping))
        if p is not None
    ]
    out: list[str] = []
    data = None
    replay = ""
    if traj is not None:
        data = fence_data(traj, length)
        replay = fence_map_svg(length, len(data["ids"]), points)
        out.append(
            "<section id='diagram'><h2>Space-time diagram</h2><div class='wide'>"
            + space_time_svg(traj, data, points)
            + "</div><p class='hint'>legs from trajectory.json; dotted: sample points; grey"
            " lines: releases (cycle starts); red: membership changes; click to jump</p></section>"
        )
    plots = points_plot(summary.get("points") or [])
    if plots:
        out.append(
            f"<section id='points'><h2>Intervals per point</h2><div class='plots'>{plots}</div></section>"
        )
    count = int(num(summary.get("robots")) or 0)
    ids = data["ids"] if data else [str(r) for r in range(1, count + 1)]
    out.append("<section id='visits'><h2>Visits</h2>" + visits_tables(visits, ids) + "</section>")
    out.append(epochs_html(summary.get("epochs")))
    return replay, data, out


def epochs_html(epochs: object) -> str:
    """The epochs of a run (one per fleet): one row each, then each epoch's points."""
    if not isinstance(epochs, list) or not epochs:
        return ""
    rows = [
        {k: v for k, v in e.items() if k not in ("points", "measured", "predicted")}
        for e in epochs
        if isinstance(e, Mapping)
    ]
    parts = ["<section id='epochs'><h2>Epochs</h2>", records_table(rows)]
    for k, e in enumerate(epochs):
        if isinstance(e, Mapping) and e.get("points"):
            parts.append(f"<h3>epoch {k}: members {esc(fmt(e.get('members')))}, points</h3>")
            parts.append(records_table(e["points"]))
    parts.append("</section>")
    return "".join(parts)
