"""A self-contained SVG of the visit-interval series along the fence, one panel per overlap.

Presentation only (no seed algorithm): renders to a string, the command line writes the file.
Every interval of a point's cyclic series is a dot above that point; the line is the point's
mean interval; dashed verticals are the segment boundaries.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass
from html import escape

from netguide.patrol.fence.evaluate import PointSeries

WIDTH, PANEL_HEIGHT = 760, 220
LEFT, RIGHT, TOP, BOTTOM = 64, 16, 28, 36


@dataclass(frozen=True)
class Panel:
    title: str
    series: Sequence[PointSeries]
    boundaries: Sequence[float]
    old: Sequence[PointSeries] = ()


def _ticks(high: float, count: int = 5) -> list[float]:
    """Round tick values from 0 to at least ``high``."""
    if not high > 0:
        return [0.0]
    raw = high / count
    unit = 10.0 ** math.floor(math.log10(raw))
    step = next(m * unit for m in (1, 2, 5, 10) if m * unit >= raw)
    return [k * step for k in range(math.ceil(high / step - 1e-9) + 1)]


def interval_plot(panels: Sequence[Panel], length: float, heading: str = "") -> str:
    """The SVG document for ``panels`` over a fence of ``length`` metres."""
    top_all = max(
        (x for p in panels for s in (*p.series, *p.old) for x in s.intervals), default=1.0
    )
    y_ticks = _ticks(top_all)
    y_max = max(y_ticks[-1], top_all)
    height = 24 + PANEL_HEIGHT * len(panels)
    out = [
        f'<svg xmlns="http://www.w3.org/2000/svg" width="{WIDTH}" height="{height}" '
        f'viewBox="0 0 {WIDTH} {height}" font-family="sans-serif" font-size="11">',
        '<rect width="100%" height="100%" fill="white"/>',
        f'<text x="{WIDTH / 2}" y="16" text-anchor="middle" font-size="13">{escape(heading)}</text>',
    ]
    plot_w = WIDTH - LEFT - RIGHT
    plot_h = PANEL_HEIGHT - TOP - BOTTOM

    for n, panel in enumerate(panels):
        y0 = 24 + n * PANEL_HEIGHT + TOP

        def sx(x: float) -> float:
            return LEFT + plot_w * x / length

        def sy(y: float, base: float = y0) -> float:
            return base + plot_h * (1 - y / y_max)

        out.append(f'<text x="{LEFT}" y="{y0 - 8}" font-weight="bold">{escape(panel.title)}</text>')
        out.append(
            f'<rect x="{LEFT}" y="{y0}" width="{plot_w}" height="{plot_h}" fill="none" stroke="#444"/>'
        )
        for tick in y_ticks:
            y = sy(tick)
            out.append(
                f'<line x1="{LEFT - 4}" x2="{LEFT}" y1="{y:.1f}" y2="{y:.1f}" stroke="#444"/>'
            )
            out.append(f'<text x="{LEFT - 6}" y="{y + 4:.1f}" text-anchor="end">{tick:g}</text>')
        for tick in (x for x in _ticks(length, 6) if x <= length * (1 + 1e-9)):
            x = sx(tick)
            out.append(
                f'<text x="{x:.1f}" y="{y0 + plot_h + 14}" text-anchor="middle">{tick:g}</text>'
            )
        for b in panel.boundaries[1:-1]:
            out.append(
                f'<line x1="{sx(b):.1f}" x2="{sx(b):.1f}" y1="{y0}" y2="{y0 + plot_h}" '
                'stroke="#999" stroke-dasharray="4 3"/>'
            )
        for series, colour in ((panel.old, "#d62728"), (panel.series, "#1f77b4")):
            dots = "".join(
                f'<circle cx="{sx(s.at):.1f}" cy="{sy(x):.1f}" r="1.4"/>'
                for s in series
                for x in s.intervals
            )
            if dots:
                out.append(f'<g fill="{colour}" fill-opacity="0.55">{dots}</g>')
            if series:
                line = " ".join(f"{sx(s.at):.1f},{sy(s.avg):.1f}" for s in series)
                out.append(f'<polyline points="{line}" fill="none" stroke="{colour}"/>')
        out.append(
            f'<text x="{LEFT + plot_w / 2}" y="{y0 + plot_h + 28}" text-anchor="middle">'
            "position along the fence (m); dots: intervals (s), line: mean"
            + ("; red: old model (d = 0)" if panel.old else "")
            + "</text>"
        )
        out.append(
            f'<text transform="translate(14 {y0 + plot_h / 2}) rotate(-90)" '
            'text-anchor="middle">interval (s)</text>'
        )
    out.append("</svg>")
    return "\n".join(out) + "\n"
