"""A self-contained SVG line chart (no plotting library) for the benchmarks' pages
(docs/bench.md): series of (x, y) points, an optional log-scaled y axis, and horizontal
reference lines (a target, a floor) and single marked points (the seed's figures)."""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field

from netguide.launch.output.plots import esc

COLOURS = ("#1f77b4", "#d62728", "#2ca02c", "#9467bd", "#ff7f0e", "#8c564b")


@dataclass
class Chart:
    """What :func:`line_svg` draws: ``series`` name -> points, ``x_ticks`` (value, label),
    ``lines`` name -> y of a dashed horizontal line, ``marks`` name -> one (x, y) point."""

    series: Mapping[str, Sequence[tuple[float, float]]]
    x_label: str
    y_label: str
    x_ticks: Sequence[tuple[float, str]] = ()
    lines: Mapping[str, float] = field(default_factory=dict)
    marks: Mapping[str, tuple[float, float]] = field(default_factory=dict)
    log_y: bool = False
    width: int = 480
    height: int = 300


def line_svg(ch: Chart) -> str:
    """``ch`` as an SVG document (one string)."""
    w, h, m = ch.width, ch.height, 40
    xs = [p[0] for pts in ch.series.values() for p in pts] + [x for x, _ in ch.x_ticks]
    xs += [x for x, _ in ch.marks.values()]
    ys = [p[1] for pts in ch.series.values() for p in pts if p[1] == p[1]]
    ys += [*ch.lines.values(), *(y for _, y in ch.marks.values())]
    ys = [y for y in ys if not ch.log_y or y > 0]
    x0, x1 = min(xs, default=0.0), max(xs, default=1.0)
    x1 = x1 if x1 > x0 else x0 + 1.0

    def ty(v: float) -> float:
        return math.log10(v) if ch.log_y else v

    y0 = ty(min(ys)) if ch.log_y and ys else 0.0
    y1 = ty(max(ys, default=1.0)) if ys else 1.0
    y1 = y1 if y1 > y0 else y0 + 1.0

    def px(x: float) -> float:
        return m + (x - x0) / (x1 - x0) * (w - 2 * m)

    def py(y: float) -> float:
        return h - m - (ty(y) - y0) / (y1 - y0) * (h - 2 * m)

    top = f"{max(ys, default=1.0):.3g}"
    parts = [
        f'<svg xmlns="http://www.w3.org/2000/svg" width="{w}" height="{h}" font-size="11">',
        f'<line x1="{m}" y1="{h - m}" x2="{w - m}" y2="{h - m}" stroke="black"/>',
        f'<line x1="{m}" y1="{m}" x2="{m}" y2="{h - m}" stroke="black"/>',
        f'<text x="{w / 2}" y="{h - 8}" text-anchor="middle">{esc(ch.x_label)}</text>',
        f'<text x="8" y="{m - 10}">{esc(ch.y_label)} (max {top}{", log scale" if ch.log_y else ""})'
        "</text>",
    ]
    for x, label in ch.x_ticks:
        parts.append(
            f'<text x="{px(x):.1f}" y="{h - m + 14}" text-anchor="middle">{esc(label)}</text>'
        )
    for i, (name, y) in enumerate(ch.lines.items()):
        parts.append(
            f'<line x1="{m}" y1="{py(y):.1f}" x2="{w - m}" y2="{py(y):.1f}" stroke="grey" '
            f'stroke-dasharray="4 3"/><text x="{m + 4 + 120 * i}" y="{py(y) - 3:.1f}" '
            f'fill="grey">{esc(name)}</text>'
        )
    for i, (name, pts) in enumerate(ch.series.items()):
        c = COLOURS[i % len(COLOURS)]
        xy = " ".join(f"{px(x):.1f},{py(y):.1f}" for x, y in pts if y == y)
        parts.append(f'<polyline fill="none" stroke="{c}" stroke-width="2" points="{xy}"/>')
        parts.append(f'<text x="{w - m - 140}" y="{m + 14 * i}" fill="{c}">{esc(name)}</text>')
    for name, (x, y) in ch.marks.items():
        parts.append(
            f'<circle cx="{px(x):.1f}" cy="{py(y):.1f}" r="4" fill="black"/>'
            f'<text x="{px(x) + 6:.1f}" y="{py(y) - 6:.1f}">{esc(name)}</text>'
        )
    parts.append("</svg>")
    return "\n".join(parts) + "\n"
