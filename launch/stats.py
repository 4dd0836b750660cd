"""Percentiles of the summaries (p50 / p95 / max of planning times, phase walls, latencies).

One implementation, without numpy so that ``netguide profile`` starts fast: linear between the
closest ranks, numpy's default method.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from typing import TypeVar

E = TypeVar("E", float, None)


def percentile(values: Sequence[float], q: float) -> float:
    """The ``q``-th percentile of ``values`` (0 for none), linear between the closest ranks."""
    if not values:
        return 0.0
    s = sorted(values)
    k = (len(s) - 1) * q / 100.0
    lo = math.floor(k)
    hi = min(lo + 1, len(s) - 1)
    return float(s[lo] + (s[hi] - s[lo]) * (k - lo))


def spread(values: Sequence[float], empty: E = 0.0) -> dict[str, float | E]:  # type: ignore[assignment]
    """``{"p50", "p95", "max"}`` of ``values``; each ``empty`` when there are none."""
    if not values:
        return {"p50": empty, "p95": empty, "max": empty}
    return {
        "p50": percentile(values, 50),
        "p95": percentile(values, 95),
        "max": float(max(values)),
    }
