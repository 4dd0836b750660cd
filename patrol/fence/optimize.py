"""The overlap optimiser and the inverse questions.

Source: seed 001, §3.3 (the best ``o`` per criterion; the seed suggests derivatives, which a
measured ``d`` does not have, so every ``o`` in ``1..r`` is evaluated) and its §3.3 "Summary"
(the optimal number of robots for a given overlap, the turn time for which an overlap is
optimal: left there as future work, answered here by evaluation and bisection).

Criteria, over the fence-wide figures of :mod:`netguide.patrol.fence.evaluate`:

- ``avg``: the highest average frequency, i.e. the smallest ``avg_interval``;
- ``min_frequency``: the highest minimum frequency, i.e. the smallest ``max_interval``;
- ``uniformity``: the smallest ``std_interval`` (the seed's "standard deviation of visits");
- ``uniformity_frequency``: the smallest ``std_frequency`` (reported beside; degenerate, see
  :mod:`~netguide.patrol.fence.evaluate`);
- ``regularity``: the smallest ``point_std_interval`` (the irregularity of each point's own
  visits, averaged along the fence; reported beside).

Values within a relative ``1e-9`` are ties, resolved towards the smaller overlap. Every answer
comes with the old model's (``d ≡ 0``) answer beside it.
"""

from __future__ import annotations

from collections.abc import Callable, Mapping
from dataclasses import dataclass

from netguide.patrol.fence.evaluate import (
    SAMPLES_PER_SEGMENT,
    FenceFigures,
    Method,
    figures,
)
from netguide.patrol.fence.model import Patrol

#: criterion name -> the figure to minimise
CRITERIA: Mapping[str, Callable[[FenceFigures], float]] = {
    "avg": lambda f: f.avg_interval,
    "min_frequency": lambda f: f.max_interval,
    "uniformity": lambda f: f.std_interval,
    "uniformity_frequency": lambda f: f.std_frequency,
    "regularity": lambda f: f.point_std_interval,
}

TIE = 1e-9


@dataclass(frozen=True)
class OverlapRow:
    overlap: int
    figures: FenceFigures


@dataclass(frozen=True)
class Optimum:
    """The best overlap per criterion and the figures of every overlap."""

    by_criterion: Mapping[str, int]
    table: tuple[OverlapRow, ...]


@dataclass(frozen=True)
class Answer:
    """An answer under the realistic model with the old model's beside it."""

    new: Optimum
    old: Optimum


def _best(table: tuple[OverlapRow, ...], key: Callable[[FenceFigures], float]) -> int:
    best = table[0]
    for row in table[1:]:
        a, b = key(row.figures), key(best.figures)
        if a < b - TIE * max(abs(a), abs(b), 1e-300):
            best = row
    return best.overlap


def best_overlap(
    patrol: Patrol, method: Method = Method.SIMULATION, per_segment: int = SAMPLES_PER_SEGMENT
) -> Optimum:
    """Evaluate every ``o`` in ``1..r`` (``patrol.overlap`` is ignored)."""
    table = tuple(
        OverlapRow(o, figures(patrol.with_overlap(o), method, per_segment))
        for o in range(1, patrol.robots + 1)
    )
    return Optimum({name: _best(table, key) for name, key in CRITERIA.items()}, table)


def optimize(
    patrol: Patrol, method: Method = Method.SIMULATION, per_segment: int = SAMPLES_PER_SEGMENT
) -> Answer:
    """:func:`best_overlap` under the realistic model and under the old one."""
    return Answer(
        new=best_overlap(patrol, method, per_segment),
        old=best_overlap(patrol.old(), method, per_segment),
    )


@dataclass(frozen=True)
class RobotsAnswer:
    """For a given overlap: the best overlap for every team size, and the sizes at which the
    given overlap is the best (per criterion)."""

    overlap: int
    best_by_robots: Mapping[int, Mapping[str, int]]
    robots_where_best: Mapping[str, tuple[int, ...]]

    def smallest(self, criterion: str) -> int | None:
        sizes = self.robots_where_best[criterion]
        return sizes[0] if sizes else None


def robots_for_overlap(
    patrol: Patrol,
    overlap: int,
    max_robots: int,
    *,
    method: Method = Method.SIMULATION,
    per_segment: int = SAMPLES_PER_SEGMENT,
) -> RobotsAnswer:
    """Which team sizes ``r`` in ``overlap..max_robots`` make ``overlap`` the best choice.

    More robots always shorten the intervals, so "the best ``r``" is read as the team sizes
    for which the given overlap is optimal (the seed: "with 5 robots ``o = 2`` would have been
    better").
    """
    if not 1 <= overlap <= max_robots:
        raise ValueError(f"overlap {overlap} must be in 1..max_robots ({max_robots})")
    best: dict[int, Mapping[str, int]] = {}
    for r in range(overlap, max_robots + 1):
        best[r] = best_overlap(patrol.with_robots(r, 1), method, per_segment).by_criterion
    where = {c: tuple(r for r, b in best.items() if b[c] == overlap) for c in CRITERIA}
    return RobotsAnswer(overlap, best, where)


@dataclass(frozen=True)
class TurnChange:
    """The best overlap for ``criterion`` changes from ``before`` to ``after`` at ``turn``."""

    criterion: str
    turn: float
    before: int
    after: int


@dataclass(frozen=True)
class TurnAnswer:
    """Change points of the best overlap over a range of turn times."""

    low: float
    high: float
    changes: tuple[TurnChange, ...]
    best_at_low: Mapping[str, int]

    def ranges_for(self, criterion: str, overlap: int) -> list[tuple[float, float]]:
        """Turn-time intervals within ``[low, high]`` over which ``overlap`` is the best."""
        out: list[tuple[float, float]] = []
        current, start = self.best_at_low[criterion], self.low
        for change in (c for c in self.changes if c.criterion == criterion):
            if current == overlap:
                out.append((start, change.turn))
            current, start = change.after, change.turn
        if current == overlap:
            out.append((start, self.high))
        return out


def turn_changes(
    patrol: Patrol,
    low: float,
    high: float,
    *,
    steps: int = 24,
    tolerance: float = 1e-3,
    method: Method = Method.SIMULATION,
    per_segment: int = SAMPLES_PER_SEGMENT,
) -> TurnAnswer:
    """The turn times in ``[low, high]`` at which the best overlap changes, per criterion.

    A scan over ``steps + 1`` evenly spaced turn times finds the grid cells where the best
    overlap differs at the two ends; bisection then narrows each change to ``tolerance``
    seconds. Two changes inside one grid cell show as one (a finer ``steps`` separates them).
    """
    if not (0 <= low < high) or steps < 1 or tolerance <= 0:
        raise ValueError("need 0 <= low < high, steps >= 1 and tolerance > 0")

    def best(turn: float) -> Mapping[str, int]:
        return best_overlap(patrol.with_turn(turn), method, per_segment).by_criterion

    grid = [low + (high - low) * k / steps for k in range(steps + 1)]
    bests = [best(t) for t in grid]
    changes: list[TurnChange] = []
    for name in CRITERIA:
        for (t0, b0), (t1, b1) in zip(
            zip(grid, bests, strict=True), zip(grid[1:], bests[1:], strict=True), strict=False
        ):
            if b0[name] == b1[name]:
                continue
            lo, hi, before, after = t0, t1, b0[name], b1[name]
            while hi - lo > tolerance:
                mid = (lo + hi) / 2
                if best(mid)[name] == before:
                    lo = mid
                else:
                    hi = mid
            changes.append(TurnChange(name, (lo + hi) / 2, before, after))
    changes.sort(key=lambda c: (c.criterion, c.turn))
    return TurnAnswer(low, high, tuple(changes), bests[0])
