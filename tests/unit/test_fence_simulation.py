"""The event-driven FOP simulation: validity (no overlap), periodicity, waiting rule, noise."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from netguide.patrol.fence.experiment import DrawnNoise, Noise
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
from netguide.patrol.fence.simulate import cycle_intervals, simulate, visit_times
from netguide.patrol.fence.validate import validate

DELAYS = [
    NoDelay(),
    LinearDelay(0.5),
    QuadraticDelay(0.4),
    PowerDelay(3.0, 0.5),
    TableDelay(((0.5, 2.0), (1.0, 2.8), (2.0, 3.4), (4.0, 3.8))),
]


@settings(max_examples=25, deadline=None)
@given(
    r=st.integers(1, 6),
    data=st.data(),
    delay=st.sampled_from(DELAYS),
    t=st.floats(0.0, 10.0),
    v=st.floats(0.05, 1.0),
)
def test_robots_never_overlap_and_trajectories_chain(r, data, delay, t, v):
    o = data.draw(st.integers(1, r))
    p = Patrol(Fence(5.4, v), r, o, Motion(t, delay))
    assert validate(simulate(p, cycles=2)) == []


def test_robots_never_overlap_with_motion_noise():
    p = Patrol(Fence(5.4, 0.1), 4, 3, Motion(6.0, QuadraticDelay(0.3)))
    noise = DrawnNoise.draw(np.random.default_rng(3), 4, 6, turn=6.0, noise=Noise(0.05, 0.3, 0.2))
    assert validate(simulate(p, cycles=3, perturbation=noise)) == []


def test_validator_catches_an_overlap():
    p = Patrol(Fence(5.4, 0.2), 3, 1, Motion(2.0))
    traj = simulate(p, cycles=1)
    # move robot 1's first leg onto robot 2's segment
    legs = list(traj.legs)
    k = next(i for i, g in enumerate(legs) if g.robot == 1)
    legs[k] = dataclasses.replace(legs[k], start=2.0, end=3.6)
    bad = dataclasses.replace(traj, legs=tuple(legs))
    problems = validate(bad)
    assert any("overlap" in x for x in problems)
    assert any("jumps" in x for x in problems)


def test_waiting_rule_robots_leave_the_end_one_segment_apart():
    """o = r: everybody collects at the end; robot k leaves when robot k-1 reaches b_{r-1}."""
    p = Patrol(Fence(6.0, 0.5), 3, 3, Motion(1.0, QuadraticDelay(0.2)))
    traj = simulate(p, cycles=1)
    back = sorted((g for g in traj.legs if not g.forward), key=lambda g: g.robot)
    assert all(g.start == pytest.approx(6.0) for g in back)
    for left, right in zip(back, back[1:], strict=False):
        assert right.depart == pytest.approx(left.depart + p.travel_time(6.0, 4.0))
    assert [g.end for g in back] == pytest.approx([0.0, 2.0, 4.0])


def test_every_cycle_is_the_same_without_noise():
    p = Patrol(Fence(5.4, 0.2), 5, 3, Motion(4.0, PowerDelay(2.0, 0.5)))
    traj = simulate(p, cycles=4)
    periods = np.diff(traj.releases)
    assert np.ptp(periods) < 1e-9
    pts = np.array([0.3, 1.7, 2.9, 5.0])
    series = [cycle_intervals(traj, pts, c) for c in (1, 2, 3)]
    for a, b in zip(series, series[1:], strict=False):
        for x, y in zip(a, b, strict=True):
            assert x == pytest.approx(y, abs=1e-9)


def test_visits_count_two_per_robot_per_period():
    p = Patrol(Fence(8.0, 0.4), 4, 3, Motion(3.0, LinearDelay(0.1)))
    traj = simulate(p, cycles=2)
    pts = np.array([0.5, 2.5, 4.5, 7.5])
    counts = [len(s) for s in cycle_intervals(traj, pts)]
    assert counts == [2, 4, 6, 6]
    # turning points: arrival and departure both count
    at_base = visit_times(traj, np.array([2.0]))[0]
    assert len(at_base) > 0


def test_per_stretch_speeds_give_equal_time_segments_and_valid_patrol():
    fence = Fence.from_stretches((Stretch(2.0, 0.1), Stretch(2.0, 0.3), Stretch(1.4, 0.2)))
    p = Patrol(fence, 3, 2, Motion(5.0, LinearDelay(0.2)))
    traj = simulate(p, cycles=2)
    assert validate(traj) == []
    # the forward legs of robots 1 and 2 (two segments each, equal pure time) take equally long
    fwd = [g for g in traj.legs if g.forward and g.cycle == 0]
    pure = [fence.pure_between(g.start, g.end) for g in fwd]
    assert pure[0] == pytest.approx(pure[1])


def test_noise_is_reproducible_from_the_seed():
    p = Patrol(Fence(5.4, 0.1), 3, 2, Motion(6.0, QuadraticDelay(0.3)))

    def run(seed):
        noise = DrawnNoise.draw(np.random.default_rng(seed), 3, 4, turn=6.0, noise=Noise())
        return simulate(p, cycles=2, perturbation=noise).releases

    assert run(7) == run(7)
    assert run(7) != run(8)


def test_bad_parameters_are_refused():
    with pytest.raises(ValueError):
        Patrol(Fence(5.4, 0.1), 3, 4, Motion(6.0))
    with pytest.raises(ValueError):
        TableDelay(((1.0, 2.0), (2.0, 1.0)))
    with pytest.raises(ValueError):
        LinearDelay(-1.0)
    with pytest.raises(ValueError):
        Fence(0.0, 1.0)
