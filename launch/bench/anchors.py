"""The anchor solvers' figures that the bench tables show beside ours, in one place.

Every figure here is copied from ``shared/data/ANCHORS.md`` (the benchmark data's own notes,
measured on a 2-core machine like ours; bench.md "The one-shot suite"). That file gives means
over the instances each solver solves, not per-instance figures, so the tables compare means.
"""

from __future__ import annotations

from dataclasses import dataclass

#: where every figure of this module comes from (relative to the benchmark data folder)
ANCHORS_FILE = "ANCHORS.md"


@dataclass(frozen=True)
class Anchor:
    """One solver on one paper-analog setting: solved out of 25 and the means over its solved
    instances (``None`` where ANCHORS.md gives none)."""

    solver: str
    solved: int
    makespan: float | None
    makespan_lb: float | None
    soc_over_lb: float | None
    moves_over_lb: float | None
    mean_cost_ratio: float | None
    of: int = 25


#: ANCHORS.md, "paper-analog, the 25 instances in this folder"
ANALOG: dict[str, list[Anchor]] = {
    "dense8": [
        Anchor("PIBT", 23, 19.0, 18.1, 1.305, 1.193, 1.605),
        Anchor("LaCAM3 first", 25, 21.1, 18.2, 1.086, 1.083, 1.098),
        Anchor("LaCAM3 2 s", 25, 19.8, 18.2, 1.062, 1.046, 1.088),
    ],
    "dense4": [
        Anchor("PIBT", 24, 31.6, 28.6, 1.513, 1.301, 2.021),
        Anchor("LaCAM3 2 s", 25, 29.8, 28.5, 1.096, 1.052, 1.157),
        Anchor("EECBS", 25, 31.1, 28.5, 1.121, 1.085, 1.178),
    ],
    "sparse4": [
        Anchor("PIBT", 19, 30.5, 22.9, 1.992, 1.637, 2.806),
        Anchor("LaCAM3 2 s", 25, 28.2, 23.2, 1.417, 1.236, 1.730),
        Anchor("EECBS", 1, None, None, None, None, None),
    ],
    "roadmap2c": [
        Anchor("PIBT", 19, 83.8, 29.2, 3.702, 2.494, 5.728),
        Anchor("LaCAM3 2 s", 24, 73.2, 29.3, 3.148, 2.104, 4.599),
    ],
    "roadmap": [
        Anchor("PIBT", 1, None, None, None, None, None),
        Anchor("LaCAM3 2 s", 22, 140.7, 50.6, 4.265, 2.550, 7.949),
    ],
}

#: ANCHORS.md, "random-32-32-10, scenarios random-1..5": soc/lb by N (every solver 15/15)
RANDOM32: dict[str, dict[int, float]] = {
    "PIBT": {50: 1.21, 100: 1.33, 200: 1.60},
    "LaCAM (vanilla)": {50: 1.18, 100: 1.32, 200: 1.58},
    "LaCAM3 first": {50: 1.02, 100: 1.04, 200: 1.17},
    "LaCAM3, 10 s": {50: 1.008, 100: 1.021, 200: 1.095},
    "EECBS w=1.2": {50: 1.011, 100: 1.030, 200: 1.134},
}
