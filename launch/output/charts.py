"""Static SVG charts of a run's page (docs/interfaces.md "Report pages"): a histogram, grouped
bars with error bars, and a colour scale. Pure functions from values to SVG text; the shared
formatting is :mod:`.plots`'."""

from __future__ import annotations

import math
from collections.abc import Sequence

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
