"""The overlap optimiser, the inverse questions and the seed's experiment."""

from __future__ import annotations

import pytest

from netguide.patrol.fence import experiment as fexp
from netguide.patrol.fence.evaluate import Method, figures
from netguide.patrol.fence.model import Fence, LinearDelay, Motion, NoDelay, Patrol, TableDelay
from netguide.patrol.fence.optimize import optimize, robots_for_overlap, turn_changes

SEED_D = TableDelay(
    ((0.36, 0.9), (0.72, 1.5), (1.08, 2.0), (1.44, 2.6), (1.8, 3.2), (2.16, 4.0), (2.52, 4.9),
     (2.88, 5.9), (3.24, 7.0), (3.6, 8.2))
)  # fmt: skip


def seed_patrol(robots=3, delay=SEED_D, turn=6.0):
    return Patrol(Fence(5.4, 0.1), robots, 1, Motion(turn, delay))


def test_seed_experiment_prefers_o1_for_every_criterion_old_and_new():
    answer = optimize(seed_patrol(), per_segment=12)
    for key in ("avg", "min_frequency", "uniformity"):
        assert answer.new.by_criterion[key] == 1
        assert answer.old.by_criterion[key] == 1
    assert [row.overlap for row in answer.new.table] == [1, 2, 3]


def test_o1_is_perfectly_uniform_in_frequency():
    """std_frequency is zero whenever every point has the same number of visitors."""
    f = figures(seed_patrol(), per_segment=8)
    assert f.std_frequency == pytest.approx(0.0, abs=1e-12)


def test_min_frequency_always_prefers_no_overlap():
    """§3.3.2: the leftmost segment is left alone longest when o > 1."""
    for r in (2, 4, 6):
        answer = optimize(seed_patrol(robots=r, delay=LinearDelay(0.3)), per_segment=6)
        assert answer.new.by_criterion["min_frequency"] == 1


def test_avg_prefers_overlap_when_turning_is_slow():
    """Old model, 3 robots: o = 2 halves the mean interval of two segments; it wins on avg
    exactly when the turn time exceeds the segment time l/(r v) (here 18 s)."""
    fast = optimize(seed_patrol(delay=NoDelay(), turn=10.0), per_segment=6).new
    slow = optimize(seed_patrol(delay=NoDelay(), turn=30.0), per_segment=6).new
    assert fast.by_criterion["avg"] == 1
    assert slow.by_criterion["avg"] == 2
    changes = turn_changes(seed_patrol(delay=NoDelay()), 0.0, 40.0, steps=8, tolerance=1e-3,
                           per_segment=6)  # fmt: skip
    avg = [c for c in changes.changes if c.criterion == "avg"]
    assert len(avg) == 1 and (avg[0].before, avg[0].after) == (1, 2)
    assert avg[0].turn == pytest.approx(18.0, abs=2e-3)
    assert changes.ranges_for("avg", 2) == [(avg[0].turn, 40.0)]


def test_robots_for_overlap_regularity_five_robots_fast_turns():
    """With quick turns, 5 robots on the seed's fence prefer o = 2 for the regularity of each
    point's visits, while 3 robots keep o = 1."""
    base = seed_patrol(delay=NoDelay(), turn=0.0)
    answer = robots_for_overlap(base, 2, 5, per_segment=8)
    assert answer.best_by_robots[3]["regularity"] == 1
    assert answer.best_by_robots[5]["regularity"] == 2
    assert 5 in answer.robots_where_best["regularity"]
    assert answer.robots_where_best["min_frequency"] == ()


def test_closed_form_and_simulation_optimise_alike_for_linear_d():
    p = seed_patrol(robots=4, delay=LinearDelay(0.5))
    a = optimize(p, Method.SIMULATION, per_segment=6).new
    b = optimize(p, Method.CLOSED_FORM, per_segment=6).new
    assert a.by_criterion == b.by_criterion
    for x, y in zip(a.table, b.table, strict=True):
        assert x.figures.std_interval == pytest.approx(y.figures.std_interval, abs=1e-9)


def test_seed_experiment_new_model_beats_old_model():
    exp = fexp.Experiment(
        seed_patrol(), (0.45, 2.25, 2.55, 2.85), (1, 2), {1: 4, 2: 3}, per_segment=6, seed=5
    )
    result = fexp.run(exp)
    for o in result.overlaps:
        assert o.overlaps_ok
        for point in o.points:
            assert point.error["new"] < point.error["old"]
            assert point.test["old"].p < 0.05
        assert o.fence_std["old"] < o.fence_std["new"]
        assert abs(o.fence_std["observed"] - o.fence_std["new"]) < abs(
            o.fence_std["observed"] - o.fence_std["old"]
        )
    one, two = result.overlaps
    assert [p.observations for p in one.points] == [8, 8, 8, 8]
    assert [p.observations for p in two.points] == [6, 12, 12, 12]
    # o = 1 is the more uniform patrol, observed as predicted (the seed: 10.945 vs 19.745)
    assert one.fence_std["observed"] < two.fence_std["observed"]
    assert fexp.run(exp) == result  # same seed, same result
