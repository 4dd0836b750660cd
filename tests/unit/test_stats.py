"""The one percentile of the summaries equals numpy's default (linear) percentile."""

from __future__ import annotations

import numpy as np
from hypothesis import given
from hypothesis import strategies as st

from netguide.launch.stats import percentile, spread

FLOATS = st.floats(min_value=-1e6, max_value=1e6, allow_nan=False)


@given(st.lists(FLOATS, min_size=1, max_size=60), st.sampled_from([0, 5, 50, 95, 100]))
def test_percentile_is_numpys_linear_percentile(values: list[float], q: int) -> None:
    assert abs(percentile(values, q) - float(np.percentile(values, q))) <= 1e-6 * (
        1 + max(abs(v) for v in values)
    )


def test_spread_of_nothing_is_the_empty_value() -> None:
    assert spread([]) == {"p50": 0.0, "p95": 0.0, "max": 0.0}
    assert spread([], empty=None) == {"p50": None, "p95": None, "max": None}


def test_spread_names_the_median_the_95th_and_the_largest() -> None:
    out = spread([4.0, 1.0, 3.0, 2.0, 5.0])
    assert out == {"p50": 3.0, "p95": 4.8, "max": 5.0}
