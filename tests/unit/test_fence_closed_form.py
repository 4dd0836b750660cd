"""The seed's closed form (Eq. 1-6, §3.3.2) against the exact event-driven FOP simulation."""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import assume, given, settings
from hypothesis import strategies as st

from netguide.patrol.fence import closed_form as cf
from netguide.patrol.fence.evaluate import Method, dense_points, figures, predict
from netguide.patrol.fence.model import (
    Fence,
    LinearDelay,
    Motion,
    NoDelay,
    Patrol,
    PowerDelay,
    QuadraticDelay,
    Stretch,
    TableDelay,
)
from netguide.patrol.fence.simulate import simulate, steady_series


def patrol(r, o, *, length=5.4, v=0.2, t=6.0, delay=None):
    return Patrol(Fence(length, v), r, o, Motion(t, delay or NoDelay()))


def exact_minus_closed(p: Patrol, points) -> float:
    worst = 0.0
    series, _ = steady_series(p, points)
    for at, exact in zip(points, series, strict=True):
        closed = cf.series(p, *p.locate(float(at)))
        assert len(exact) == len(closed)
        worst = max(worst, max(abs(a - b) for a, b in zip(exact, closed, strict=True)))
    return worst


@pytest.mark.parametrize("delay", [NoDelay(), LinearDelay(0.8)], ids=["none", "linear"])
def test_closed_form_is_exact_for_zero_and_linear_d_every_r_up_to_8_and_every_o(delay):
    for r in range(1, 9):
        for o in range(1, r + 1):
            p = patrol(r, o, delay=delay)
            assert exact_minus_closed(p, dense_points(p, 5)) < 1e-9, (r, o)


@settings(max_examples=40, deadline=None)
@given(
    r=st.integers(1, 8),
    data=st.data(),
    length=st.floats(0.5, 50.0),
    v=st.floats(0.05, 2.0),
    t=st.floats(0.0, 20.0),
    a=st.floats(0.0, 3.0),
    frac=st.floats(0.001, 0.999),
)
def test_closed_form_matches_simulation_for_linear_d_property(r, data, length, v, t, a, frac):
    # the closed form describes points inside a segment; on a border between two segments
    # both neighbouring robots turn there and the simulation sees the visits of both
    assume(abs(frac * r - round(frac * r)) > 1e-6)
    o = data.draw(st.integers(1, r))
    p = patrol(r, o, length=length, v=v, t=t, delay=LinearDelay(a))
    at = np.array([frac * length])
    scale = max(1.0, *steady_series(p, at)[0][0])
    assert exact_minus_closed(p, at) <= 1e-9 * scale


@pytest.mark.parametrize(
    "delay", [QuadraticDelay(0.5), PowerDelay(2.0, 0.5), TableDelay(((1.0, 0.2), (2.0, 3.0)))]
)
def test_o1_is_exact_for_any_d(delay):
    for r in (1, 3, 6):
        p = patrol(r, 1, delay=delay)
        assert exact_minus_closed(p, dense_points(p, 7)) < 1e-9


def test_convex_d_departs_on_the_way_back_and_in_the_rightmost_segments():
    """Quadratic d, r = 3, o = 2 (departures 1 and 2 of the closed_form docstring)."""
    a = 0.5
    p = patrol(3, 2, delay=QuadraticDelay(a))
    seg, v, t = p.segment_length, 0.2, 6.0

    def T(x):
        return x / v + a * x * x

    # middle segment 2 at p = 0.3: forward part and turns agree; the back-pass overlap
    # interval is T((o - s + 1 - p + 1)·L) - T((o - s + 1 - p)·L), not the forward term
    frac = 0.3
    exact = steady_series(p, np.array([seg * (1 + frac)]))[0][0]
    closed = cf.series(p, 2, frac)
    assert exact[:3] == pytest.approx(closed[:3], abs=1e-9)
    assert exact[3] == pytest.approx(T((2 - frac) * seg) - T((1 - frac) * seg), abs=1e-9)
    assert closed[3] == pytest.approx(T((1 + frac) * seg) - T(frac * seg), abs=1e-9)
    assert exact[3] - closed[3] == pytest.approx(2 * a * seg * seg * (1 - 2 * frac), abs=1e-9)
    # the period is unchanged (superadditive d: the waiting robots are early) ...
    assert simulate(p).period == pytest.approx(2 * (T(2 * seg) + t), abs=1e-9)
    # ... but in segment 3 robot 3 leaves the end T(L) after robot 2 with its error reset
    frac = 0.5
    exact = steady_series(p, np.array([seg * (2 + frac)]))[0][0]
    # forward visits: robot 3 at T(pL), robot 2 at T((1+p)L); back: robot 2 first
    assert exact[1] == pytest.approx(T((1 + frac) * seg) - T(frac * seg), abs=1e-9)
    back_robot2 = T(2 * seg) + t + T((1 - frac) * seg)
    back_robot3 = T(2 * seg) + t + T(seg) + T((1 - frac) * seg)
    assert exact[3] == pytest.approx(back_robot3 - back_robot2, abs=1e-9)
    assert cf.series(p, 3, frac)[3] == pytest.approx(T(1.5 * seg) - T(0.5 * seg), abs=1e-9)


def test_concave_d_stretches_the_period_through_the_barrier():
    """Concave d, o = r = 3: the robots leaving the end one by one come back late."""
    d = PowerDelay(4.0, 0.5)
    p = patrol(3, 3, delay=d)
    seg, v, t = p.segment_length, 0.2, 6.0

    def T(x):
        return x / v + d(x)

    # robot 3 leaves 2·T(L) after robot 1 and runs one segment
    assert simulate(p).period == pytest.approx(T(3 * seg) + t + 2 * T(seg) + T(seg) + t, abs=1e-9)
    # the closed form's period (Eq. 4 at the symmetric point) misses the barrier delay
    late = 3 * T(seg) - T(3 * seg)
    assert late > 1.0
    assert simulate(p).period - cf.sum_p(p, 3, 0.5) == pytest.approx(late, abs=1e-9)


def test_seed_section_3_1_single_robot_series():
    """§3.1: one robot, no turn time, no deviation: 2X, 2(L - X) at distance X."""
    p = patrol(1, 1, length=10.0, v=1.0, t=0.0)
    for x in (1.0, 2.5, 5.0, 7.0):
        series = steady_series(p, np.array([x]))[0][0]
        assert series == pytest.approx((2 * x, 2 * (10.0 - x)), abs=1e-12)
        assert cf.series(p, 1, x / 10.0) == pytest.approx(series, abs=1e-12)


def test_seed_worked_case_o2_three_robots_sample_points():
    """§4: 5.40 m, 3 robots, o = 2: the 45 cm point is in the edge segment (2 visits a
    period, s_1 = 1), the others in the middle segment (4 visits)."""
    p = patrol(3, 2, v=0.1, t=6.0)
    pred = predict(p, [0.45, 2.25, 2.55, 2.85], per_segment=4)
    lengths = [len(s.intervals) for s in pred.points]
    assert lengths == [2, 4, 4, 4]
    # τ = l / (r v) = 18 s; 45 cm, p = 1/4: 2pτ + t and 2(1-p)τ + 2(o - 1)τ + t
    assert pred.points[0].intervals == pytest.approx((9 + 6, 27 + 36 + 6))
    # 225 cm, p = 1/4 of segment 2: 2pτ + t, τ, 2(1 - p)τ + t, τ
    assert pred.points[1].intervals == pytest.approx((15, 18, 33, 18))
    assert pred.period == pytest.approx(2 * (36 + 6))


def test_sum_avg_and_period():
    for delay in (NoDelay(), LinearDelay(0.3)):
        p = patrol(5, 3, delay=delay)
        period = simulate(p).period
        for i in range(1, 6):
            for frac in (0.1, 0.5, 0.9):
                series = cf.series(p, i, frac)
                assert cf.sum_p(p, i, frac) == pytest.approx(sum(series), abs=1e-9)
                assert cf.sum_p(p, i, frac) == pytest.approx(period, abs=1e-9)
                assert cf.avg_p(p, i, frac) == pytest.approx(period / (2 * min(i, 3)))


def test_fence_sum_avg_and_mean_interval():
    p = patrol(4, 2, delay=LinearDelay(0.4))
    period = simulate(p).period
    assert cf.fence_sum(p) == pytest.approx(4 * period)
    assert cf.fence_avg(p) == pytest.approx(4 * period / 5.4)
    # sum_p is linear in p for linear d, so the midpoint samples integrate it exactly
    assert figures(p, per_segment=6).avg_interval == pytest.approx(cf.fence_mean_interval(p))
    assert figures(p, Method.CLOSED_FORM, per_segment=6).avg_interval == pytest.approx(
        cf.fence_mean_interval(p)
    )


def test_worst_interval_is_in_the_leftmost_segment():
    for o in (1, 2, 3, 4):
        p = patrol(4, o, delay=LinearDelay(0.2))
        worst = cf.worst_interval(p)
        f = figures(p, per_segment=200)
        assert f.max_interval <= worst + 1e-9
        assert f.max_interval == pytest.approx(worst, rel=0.01)
        if o > 1:
            assert cf.worst_interval_middle(p, 0.3) < cf.worst_interval_leftmost(p, 0.3)


def test_closed_form_refuses_per_stretch_speeds():
    fence = Fence.from_stretches((Stretch(2.0, 0.2), Stretch(3.4, 0.4)))
    p = Patrol(fence, 3, 2, Motion(6.0))
    with pytest.raises(cf.ClosedFormNotApplicable):
        cf.series(p, 1, 0.5)
    # the simulation handles it: segments have equal travel time
    cuts = p.boundaries
    times = [fence.pure_between(a, b) for a, b in zip(cuts, cuts[1:], strict=False)]
    assert max(times) - min(times) < 1e-9
    assert math.isfinite(simulate(p).period)
