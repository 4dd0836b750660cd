"""Static SVG charts (no plotting library). For a run's page (docs/interfaces.md "Report
pages"): a histogram, grouped bars with error bars, and a colour scale. For the benchmarks'
pages (docs/bench.md): a self-contained line chart, :func:`line_svg`, with an optional
log-scaled y axis, horizontal reference lines (a target, a floor) and single marked points
(the seed's figures), every point with its figures as a tooltip. Pure functions from values to SVG text; the shared formatting is
:mod:`.plots`'."""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field

from netguide.launch.output.plots import SERIES_COLOURS, esc, fmt

W, H, LEFT, RIGHT, TOP, BOTTOM = 360, 150, 46, 8, 20, 30


def _frame(title: str, lo: float, hi: float, *, x0: str, x1: str) -> list[str]:
    pw, ph = W - LEFT - RIGHT, H - TOP - BOTTOM
    return [
        f"<svg class='chart' viewBox='0 0 {W} {H}'>",
        f"<text x='{LEFT}' y='13' class='ptitle'>{esc(title)}</text>",
        f"<rect x='{LEFT}' y='{TOP}' width='{pw}' height='{ph}' class='frame'/>",
        f"<text x='{LEFT - 4}' y='{TOP + 4}' class='tick' text-anchor='end'>{esc(fmt(hi))}</text>",
        f"<text x='{LEFT - 4}' y='{TOP + ph}' class='tick' text-anchor='end'>{esc(fmt(lo))}</text>",
        f"<text x='{LEFT}' y='{H - 16}' class='tick'>{esc(x0)}</text>",
        f"<text x='{LEFT + pw}' y='{H - 16}' class='tick' text-anchor='end'>{esc(x1)}</text>",
    ]


def histogram_svg(title: str, values: Sequence[float], *, bins: int = 20, unit: str = "") -> str:
    """Counts of ``values`` in ``bins`` equal bins between their minimum and maximum."""
    if not values:
        return ""
    lo, hi = min(values), max(values)
    width = (hi - lo) / bins if hi > lo else 1.0
    counts = [0] * bins
    for v in values:
        counts[min(int((v - lo) / width), bins - 1)] += 1
    top = max(counts)
    pw, ph = W - LEFT - RIGHT, H - TOP - BOTTOM
    out = _frame(title, 0, top, x0=fmt(lo), x1=f"{fmt(lo + bins * width)} {unit}".strip())
    bw = pw / bins
    for i, c in enumerate(counts):
        h = c / top * ph
        out.append(
            f"<rect x='{LEFT + i * bw + 0.5:.1f}' y='{TOP + ph - h:.1f}' width='{bw - 1:.1f}'"
            f" height='{h:.1f}' fill='{SERIES_COLOURS[0]}'><title>{fmt(lo + i * width)} to "
            f"{fmt(lo + (i + 1) * width)}: {c}</title></rect>"
        )
    out.append(
        f"<text x='{LEFT + pw / 2}' y='{H - 4}' class='tick' text-anchor='middle'>"
        f"{len(values)} values, mean {fmt(math.fsum(values) / len(values))}</text></svg>"
    )
    return "".join(out)


def bars_svg(
    title: str,
    labels: Sequence[str],
    series: Sequence[tuple[str, Sequence[float | None], Sequence[float | None] | None]],
) -> str:
    """One group of bars per label, one bar per series (``name, values, error bars or None``)."""
    vals = [
        (v or 0.0) + ((e[i] or 0.0) if e else 0.0)
        for _, vs, e in series
        for i, v in enumerate(vs)
        if v is not None
    ]
    if not labels or not vals:
        return ""
    hi = max(vals) or 1.0
    pw, ph = W - LEFT - RIGHT, H - TOP - BOTTOM
    out = _frame(title, 0, hi, x0="", x1="")
    gw = pw / len(labels)
    bw = gw * 0.8 / max(len(series), 1)
    for k, (name, vs, errs) in enumerate(series):
        colour = SERIES_COLOURS[k % len(SERIES_COLOURS)]
        out.append(
            f"<text x='{W - RIGHT - 60 * (len(series) - 1 - k)}' y='{H - 4}' class='tick'"
            f" text-anchor='end' style='fill:{colour}'>&#9632; {esc(name)}</text>"
        )
        for i, v in enumerate(vs):
            if v is None:
                continue
            x = LEFT + i * gw + gw * 0.1 + k * bw
            h = v / hi * ph
            out.append(
                f"<rect x='{x:.1f}' y='{TOP + ph - h:.1f}' width='{bw - 1:.1f}' height='{h:.1f}'"
                f" fill='{colour}'><title>{esc(labels[i])} {esc(name)}: {fmt(v)}</title></rect>"
            )
            e = errs[i] if errs else None
            if e:
                cx, y0, y1 = x + bw / 2, TOP + ph - (v - e) / hi * ph, TOP + ph - (v + e) / hi * ph
                out.append(
                    f"<path d='M{cx:.1f} {y0:.1f}V{y1:.1f}' stroke='#222' stroke-width='1'/>"
                )
    for i, lab in enumerate(labels):
        out.append(
            f"<text x='{LEFT + (i + 0.5) * gw:.1f}' y='{H - 16}' class='tick'"
            f" text-anchor='middle'>{esc(lab)}</text>"
        )
    out.append("</svg>")
    return "".join(out)


def heat_colour(x: float) -> str:
    """``x`` in [0, 1] from pale yellow (0) to dark red (1)."""
    x = min(max(x, 0.0), 1.0)
    return f"hsl({50 - 50 * x:.0f},90%,{88 - 50 * x:.0f}%)"


def scale_svg(lo: float, hi: float, label: str) -> str:
    """The colour scale of :func:`heat_colour` from ``lo`` to ``hi``."""
    stops = "".join(
        f"<rect x='{40 + i * 14}' y='4' width='14' height='12' fill='{heat_colour(i / 19)}'/>"
        for i in range(20)
    )
    return (
        f"<svg class='scale' viewBox='0 0 360 32'>{stops}"
        f"<text x='36' y='14' class='tick' text-anchor='end'>{esc(fmt(lo))}</text>"
        f"<text x='324' y='14' class='tick'>{esc(fmt(hi))}</text>"
        f"<text x='40' y='28' class='tick'>{esc(label)}</text></svg>"
    )


#: the line chart's colours: the pages' series colours, then two more
COLOURS = (*SERIES_COLOURS, "#ff7f0e", "#8c564b")
#: the marks' colours, one a mark (in turn), so that marks at one x are told apart
MARK_COLOURS = ("black", "#9467bd", "#17becf", "#e377c2", "#7f7f7f", "#bcbd22")


@dataclass
class Chart:
    """What :func:`line_svg` draws: ``series`` name -> points, ``x_ticks`` (value, label),
    ``lines`` name -> y of a dashed horizontal line, ``marks`` name -> one (x, y) point;
    ``zero``: the linear y axis starts at 0 (else a little below the lowest value)."""

    series: Mapping[str, Sequence[tuple[float, float]]]
    x_label: str
    y_label: str
    x_ticks: Sequence[tuple[float, str]] = ()
    lines: Mapping[str, float] = field(default_factory=dict)
    marks: Mapping[str, tuple[float, float]] = field(default_factory=dict)
    log_y: bool = False
    zero: bool = True
    width: int = 480
    height: int = 300


def _y_range(ch: Chart, ys: Sequence[float]) -> tuple[float, float]:
    """The y axis' ends, in the axis' own scale (log10 on a log axis)."""
    if ch.log_y:
        lo, hi = (math.log10(min(ys)), math.log10(max(ys))) if ys else (0.0, 1.0)
    else:
        top = max(ys, default=1.0)
        low = min(ys, default=0.0)
        lo, hi = (0.0, top) if ch.zero else (low - 0.08 * (top - low or abs(top) or 1.0), top)
    return lo, hi if hi > lo else lo + 1.0


def line_svg(ch: Chart) -> str:
    """``ch`` as an SVG document (one string): the axes with their end values, the lines and
    marks, and the legend below the plot."""
    w, h, m = ch.width, ch.height, 40
    xs = [p[0] for pts in ch.series.values() for p in pts] + [x for x, _ in ch.x_ticks]
    xs += [x for x, _ in ch.marks.values()]
    ys = [p[1] for pts in ch.series.values() for p in pts if p[1] == p[1]]
    ys += [*ch.lines.values(), *(y for _, y in ch.marks.values())]
    ys = [y for y in ys if not ch.log_y or y > 0]
    x0, x1 = min(xs, default=0.0), max(xs, default=1.0)
    if x1 <= x0:  # one x value: in the middle
        x0, x1 = x0 - 1.0, x0 + 1.0
    y0, y1 = _y_range(ch, ys)

    def px(x: float) -> float:
        return m + (x - x0) / (x1 - x0) * (w - 2 * m)

    def py(y: float) -> float:
        v = math.log10(y) if ch.log_y else y
        return h - m - (v - y0) / (y1 - y0) * (h - 2 * m)

    def ytick(v: float) -> str:
        return f"{10**v if ch.log_y else v:.3g}"

    legend = [*ch.series, *ch.marks]
    full = h + 14 * len(legend)
    parts = [
        f'<svg xmlns="http://www.w3.org/2000/svg" width="{w}" height="{full}" '
        f'viewBox="0 0 {w} {full}" font-size="11">',
        f'<line x1="{m}" y1="{h - m}" x2="{w - m}" y2="{h - m}" stroke="black"/>',
        f'<line x1="{m}" y1="{m}" x2="{m}" y2="{h - m}" stroke="black"/>',
        f'<text x="{w / 2}" y="{h - 8}" text-anchor="middle">{esc(ch.x_label)}</text>',
        f'<text x="8" y="{m - 10}">{esc(ch.y_label)}{" (log scale)" if ch.log_y else ""}</text>',
        f'<text x="{m - 3}" y="{m + 4}" text-anchor="end" font-size="9">{ytick(y1)}</text>',
        f'<text x="{m - 3}" y="{h - m}" text-anchor="end" font-size="9">{ytick(y0)}</text>',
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
        shown = [(x, y) for x, y in pts if y == y and (not ch.log_y or y > 0)]
        xy = " ".join(f"{px(x):.1f},{py(y):.1f}" for x, y in shown)
        parts.append(f'<polyline fill="none" stroke="{c}" stroke-width="2" points="{xy}"/>')
        parts += [
            f'<circle class="pt" cx="{px(x):.1f}" cy="{py(y):.1f}" r="2.5" fill="{c}">'
            f"<title>{esc(name)}: {fmt(x)}, {fmt(y)}</title></circle>"
            for x, y in shown
        ]
        parts.append(f'<text x="{m}" y="{h + 14 * i + 4}" fill="{c}">&#9632; {esc(name)}</text>')
    for j, (name, (x, y)) in enumerate(ch.marks.items()):
        i, c = len(ch.series) + j, MARK_COLOURS[j % len(MARK_COLOURS)]
        parts.append(
            f'<circle class="mark" cx="{px(x):.1f}" cy="{py(y):.1f}" r="4" fill="{c}">'
            f"<title>{esc(name)}: {fmt(x)}, {fmt(y)}</title></circle>"
            f'<text x="{m}" y="{h + 14 * i + 4}" fill="{c}">&#9679; {esc(name)}: {fmt(y)}</text>'
        )
    parts.append("</svg>")
    return "\n".join(parts) + "\n"
