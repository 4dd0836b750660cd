"""The plots of the navigate benches' pages (docs/bench.md, "Bench pages"): our means per
cell beside the seed's figures (its Table II) and the anchor solvers' (``ANCHORS.md``), drawn
with the shared charts of :mod:`netguide.launch.output.charts`. Pure functions from a bench's
rows to SVG text; the means are the tables' (over the runs without an error; soc/lb over the
solved runs only)."""

from __future__ import annotations

import itertools
from collections.abc import Callable, Sequence
from typing import Any

from netguide.launch.bench.anchors import ANALOG, RANDOM32
from netguide.launch.bench.navigate import SEED_FIGURES
from netguide.launch.bench.oneshot import SETTINGS, setting_summary
from netguide.launch.output.charts import Chart, bars_svg, line_svg

Row = dict[str, Any]


def mean(rows: Sequence[Row], key: str) -> float | None:
    """The mean of ``key`` over the rows that have it and no error (the tables' mean)."""
    vals = [float(r[key]) for r in rows if r.get(key) is not None and not r.get("error")]
    return sum(vals) / len(vals) if vals else None


def _points(rows: Sequence[Row], key: str) -> list[tuple[float, float]]:
    """``(robots, mean of key)`` per robot count."""
    out = []
    for n, grp in itertools.groupby(sorted(rows, key=lambda r: r["robots"]), lambda r: r["robots"]):
        m = mean(list(grp), key)
        if m is not None:
            out.append((float(n), m))
    return out


def _paper_chart(env: str, rows: Sequence[Row], key: str, seed_key: str, label: str) -> str:
    """``label`` against robots in ``env``: one line per sensors x penalty, the seed's
    figures of the same cells as marked points."""
    series: dict[str, list[tuple[float, float]]] = {}
    marks: dict[str, tuple[float, float]] = {}
    cell: Callable[[Row], tuple[int, bool]] = lambda r: (r["sensors"], not r["penalty"])  # noqa: E731
    for (m, nopen), grp in itertools.groupby(sorted(rows, key=cell), cell):
        pen = "on" if not nopen else "off"
        series[f"ours, {m} sensors, penalty {pen}"] = _points(list(grp), key)
        for (e, sm, n, p), fig in SEED_FIGURES.items():
            if e == env and sm == m and p == (not nopen):
                marks[f"seed {m}/{n} penalty {pen}"] = (float(n), fig[seed_key])
    robots = sorted({float(r["robots"]) for r in rows} | {x for x, _ in marks.values()})
    return line_svg(
        Chart(
            series,
            x_label=f"{env}: robots",
            y_label=label,
            x_ticks=[(n, f"{n:g}") for n in robots],
            marks=marks,
            zero=False,
        )
    )


def _random32_chart(rows: Sequence[Row]) -> str:
    """soc/lb on random-32-32-10 against the agents: ours (solved runs) and the anchors'."""
    solved = [r for r in rows if r.get("solved")]
    series = {"ours (solved runs)": _points(solved, "soc_over_lb")}
    counts = sorted({r["robots"] for r in rows})
    for solver, by_n in RANDOM32.items():
        pts = [(float(n), v) for n, v in sorted(by_n.items()) if n in counts]
        if pts:
            series[solver] = pts
    return line_svg(
        Chart(
            series,
            x_label="random-32-32-10: agents",
            y_label="soc / lb",
            x_ticks=[(float(n), str(n)) for n in counts],
            zero=False,
        )
    )


def _anchor_bars(groups: Sequence[str], ours: Sequence[float | None], what: str) -> str:
    """Bars per instance set: ours, PIBT and LaCAM3 (2 s) for ``what`` (``solved`` as a
    fraction, or ``soc_over_lb``)."""
    series: list[tuple[str, Sequence[float | None], Sequence[float | None] | None]] = [
        ("ours", ours, None)
    ]
    for solver in ("PIBT", "LaCAM3 2 s"):
        vals: list[float | None] = []
        for g in groups:
            a = next((x for x in ANALOG.get(g, []) if x.solver == solver), None)
            if a is None:
                vals.append(None)
            elif what == "solved":
                vals.append(a.solved / a.of)
            else:
                vals.append(a.soc_over_lb)
        series.append((solver, vals, None))
    title = "solved fraction" if what == "solved" else "soc / lb (solved instances)"
    return bars_svg(title, list(groups), series)


def navigate_plots(rows: Sequence[Row]) -> list[str]:
    """The plots of ``bench navigate --suite paper|mapf|scale|quick``."""
    out: list[str] = []
    paper = [r for r in rows if "env" in r and "robots" in r and not r.get("error")]
    for env in dict.fromkeys(r["env"] for r in paper):
        mine = [r for r in paper if r["env"] == env]
        out.append(_paper_chart(env, mine, "path_ratio", "path_ratio", "path ratio (mean)"))
        out.append(_paper_chart(env, mine, "makespan", "steps", "solution steps (mean)"))
    mapf = [r for r in rows if "map" in r and "robots" in r and not r.get("error")]
    random32 = [r for r in mapf if r.get("group") == "random-32-32-10"]
    if random32:
        out.append(_random32_chart(random32))
    analog = [r for r in mapf if r.get("group") in ANALOG]
    if analog:
        groups = list(dict.fromkeys(r["group"] for r in analog))
        per = {g: [r for r in analog if r["group"] == g] for g in groups}
        solved = [sum(1 for r in per[g] if r.get("solved")) / len(per[g]) for g in groups]
        soc = [mean([r for r in per[g] if r.get("solved")], "soc_over_lb") for g in groups]
        out += [_anchor_bars(groups, solved, "solved"), _anchor_bars(groups, soc, "soc")]
    return out


def oneshot_plots(rows: Sequence[Row]) -> list[str]:
    """The plots of ``bench navigate --suite oneshot``: per setting, solved fraction and
    soc/lb, ours beside PIBT's and LaCAM3's."""
    settings = [s for s in SETTINGS if any(r["setting"] == s for r in rows)]
    if not settings:
        return []
    sums = [setting_summary(s, [r for r in rows if r["setting"] == s]) for s in settings]

    def frac(text: str) -> float | None:
        a, _, b = str(text).partition("/")
        return int(a) / int(b) if a.isdigit() and b.isdigit() and int(b) else None

    solved = [
        ("ours", [s["solved"] / s["instances"] if s["instances"] else None for s in sums], None),
        *((k, [frac(s[f"{k}_solved"]) for s in sums], None) for k in ("PIBT", "LaCAM3")),
    ]
    soc = [
        ("ours", [s["soc_over_lb"] for s in sums], None),
        *((k, [s[f"{k}_soc_over_lb"] for s in sums], None) for k in ("PIBT", "LaCAM3")),
    ]
    return [
        bars_svg("solved fraction", settings, solved),
        bars_svg("soc / lb (solved instances)", settings, soc),
    ]
