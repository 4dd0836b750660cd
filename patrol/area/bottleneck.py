"""Exact bottleneck assignment, then least sum (replaces the seed's PMPM, STP §3.3, Alg. 3).

The seed's PMPM gives the ``i``-th smallest cost a weight ``|V|^i`` before running the Hungarian
algorithm; those weights overflow any float beyond a handful of robots (area-patrol.md). Here
the bottleneck ``b*`` (the least possible largest cost) is found exactly by a binary search over
the sorted distinct costs, each step checking whether the edges of cost ``<= b`` hold a perfect
bipartite matching (Hopcroft-Karp, ``scipy.sparse.csgraph.maximum_bipartite_matching``). Then a
min-sum assignment among the edges of cost ``<= b*`` (the Hungarian method,
``scipy.optimize.linear_sum_assignment``) breaks ties by the least sum.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import numpy.typing as npt
from scipy.sparse import csr_matrix
from scipy.sparse.csgraph import maximum_bipartite_matching

from netguide.patrol.area.errors import InfeasibleError


@dataclass(frozen=True)
class Assignment:
    """``columns[r]`` is the column (target) given to row (robot) ``r``."""

    columns: tuple[int, ...]
    bottleneck: float
    total: float


def has_perfect_matching(allowed: npt.NDArray[np.bool_]) -> bool:
    """Whether the bipartite graph of ``allowed[r, c]`` matches every row (square matrix)."""
    if not allowed.any(axis=1).all() or not allowed.any(axis=0).all():
        return False
    match = maximum_bipartite_matching(csr_matrix(allowed.astype(np.int8)), perm_type="column")
    return bool((match >= 0).all())


def bottleneck_value(cost: npt.NDArray[np.float64], upper: float = np.inf) -> float | None:
    """The least ``b`` such that the costs ``<= b`` hold a perfect matching.

    Returns None when ``b > upper`` (lets a caller skip a configuration that cannot win) or no
    finite assignment exists.
    """
    n = cost.shape[0]
    if cost.shape != (n, n):
        raise ValueError(f"cost matrix must be square, got {cost.shape}")
    # no assignment beats the largest row minimum or column minimum
    low = max(float(cost.min(axis=1).max()), float(cost.min(axis=0).max()))
    if low > upper:
        return None
    values = np.unique(cost[np.isfinite(cost) & (cost >= low) & (cost <= upper)])
    if values.size == 0:
        return None
    lo, hi = 0, values.size - 1
    if not has_perfect_matching(cost <= values[hi]):
        return None
    while lo < hi:
        mid = (lo + hi) // 2
        if has_perfect_matching(cost <= values[mid]):
            hi = mid
        else:
            lo = mid + 1
    return float(values[lo])


def min_sum_assignment(cost: npt.NDArray[np.float64]) -> npt.NDArray[np.intp]:
    """``cols[r]`` of a least-sum perfect assignment of the square ``cost`` (``inf``: not
    allowed); raise :class:`InfeasibleError` when no finite assignment exists.

    The Hungarian method of :func:`scipy.optimize.linear_sum_assignment`, imported here so
    that commands which never assign do not load ``scipy.optimize``.
    """
    from scipy.optimize import linear_sum_assignment

    n = cost.shape[0]
    if cost.shape != (n, n):
        raise ValueError(f"cost matrix must be square, got {cost.shape}")
    try:
        rows, cols = linear_sum_assignment(cost)
    except ValueError as err:
        raise InfeasibleError("no assignment with finite costs") from err
    out = np.empty(n, dtype=np.intp)
    out[rows] = cols
    return out


def min_sum_under(cost: npt.NDArray[np.float64], threshold: float) -> Assignment:
    """The least-sum assignment that uses only costs ``<= threshold``."""
    masked = np.where(cost <= threshold, cost, np.inf)
    try:
        cols = min_sum_assignment(masked)
    except InfeasibleError as err:
        raise InfeasibleError(f"no assignment with every cost <= {threshold}") from err
    chosen = cost[np.arange(len(cols)), cols]
    return Assignment(tuple(int(c) for c in cols), float(chosen.max()), float(chosen.sum()))


def bottleneck_assignment(cost: npt.ArrayLike) -> Assignment:
    """The assignment minimising the largest cost, then the sum (rows = robots)."""
    matrix = np.asarray(cost, dtype=float)
    b = bottleneck_value(matrix)
    if b is None:
        raise InfeasibleError("no assignment with finite costs (a target is unreachable)")
    return min_sum_under(matrix, b)
