"""Simulation: Theorem 5, event lemmas on generated events, robot loss, no shared cells."""

from __future__ import annotations

import math
import random

import numpy as np
import pytest

from netguide.patrol.area.blocks import build_block_graph
from netguide.patrol.area.events import (
    EventKind,
    cooperate_plan,
    feasible,
    no_break,
    no_division,
    patrol_event,
    single_round_helpers,
)
from netguide.patrol.area.grid import CostLayers, grid_from_array, uniform_costs
from netguide.patrol.area.respace import respace
from netguide.patrol.area.simulate import Event, RobotLoss, simulate_patrol
from netguide.patrol.area.stc import generate_cycle
from netguide.patrol.area.validate import validate_trajectories


def setup(shape, k, seed, integer_costs=True, holes=()):
    rng = np.random.default_rng(seed)
    free = np.ones(shape, bool)
    for bx, by in holes:
        free[2 * by : 2 * by + 2, 2 * bx : 2 * bx + 2] = False
    grid = grid_from_array(free)
    if integer_costs:
        costs = CostLayers(*[rng.integers(1, 3, shape).astype(float) for _ in range(4)])
    else:
        costs = uniform_costs(shape)
    cycle = generate_cycle(build_block_graph(grid), costs).cycle
    cells = grid.free_cells()
    robots = [cells[i] for i in rng.choice(len(cells), k, replace=False)]
    return grid, costs, cycle, robots


def no_conflicts(grid, costs, res):
    conflicts = validate_trajectories(grid, costs, res.paths, res.ends)
    assert not conflicts, [str(c) for c in conflicts[:5]]


@pytest.mark.parametrize(
    ("shape", "k", "seed", "holes"),
    [((8, 8), 1, 0, ()), ((8, 8), 3, 1, ()), ((10, 8), 5, 2, ((1, 1),)), ((12, 12), 7, 3, ())],
)
def test_theorem5_every_cell_interval_is_L_over_k(shape, k, seed, holes):
    grid, costs, cycle, robots = setup(shape, k, seed, holes=holes)
    res = simulate_patrol(grid, costs, cycle, robots, laps=3)
    no_conflicts(grid, costs, res)
    want = cycle.length / k
    for cell in cycle.cells:
        iv = res.cell_intervals[cell]
        assert len(iv) >= 2
        assert iv == pytest.approx([want] * len(iv), abs=1e-6)
    fig = res.figures["overall"]
    assert fig.uniformity == pytest.approx(0.0, abs=1e-12)
    assert fig.minimum_frequency == pytest.approx(k / cycle.length)
    assert fig.average_idleness == pytest.approx(want / 2)  # time average = interval / 2
    assert fig.worst_idleness == pytest.approx(want)
    assert res.patrol_start >= res.init.bottleneck - 1e-9


def test_conditions_and_dispatch():
    L, k = 64.0, 4
    assert feasible(3, 5, 8) and not feasible(3, 5, 7.9)
    assert no_break(2, 5, 7) and not no_break(2.5, 5, 7)
    assert no_division(L, k, dn_min=2, t=5, deadline=54.9)
    assert not no_division(L, k, dn_min=2, t=5, deadline=55)
    assert patrol_event(10, 20, length=L, k=k, t=5, deadline=14) is EventKind.REFUSED
    assert patrol_event(3, 20, length=L, k=k, t=5, deadline=14) is EventKind.ISOLATED
    assert patrol_event(3, 4, length=L, k=k, t=5, deadline=14) is EventKind.SINGLE_ROUND
    assert patrol_event(3, 4, length=L, k=k, t=5, deadline=200) is EventKind.COOPERATE
    assert single_round_helpers(L, k, dn_min=4, t=5, deadline=37) == 1  # floor(4 * 28 / 64)
    plan = cooperate_plan(L, k, dn_min=4, t=8, deadline=200)  # seed r = floor(196 / 64) = 3
    assert (plan.rounds, plan.per_pass, plan.r_reduced) == (3, 8 / 12, False)
    # long handling: the seed's r would overrun T (last pass ends at dn + rL - L/k + t/k)
    # r = 3 would end at 3*64 - 16 + 35 = 211 > 194; r = 2 ends at 147
    assert patrol_event(0, 0, length=L, k=k, t=140, deadline=194) is EventKind.COOPERATE
    plan = cooperate_plan(L, k, dn_min=0, t=140, deadline=194)
    assert plan.seed_rounds == 3 and plan.rounds == 2 and plan.r_reduced


def test_respace_after_loss_is_within_L_over_6():
    for k in range(3, 12):
        L = 120.0
        phases = {r: r * L / k for r in range(1, k)}  # robot 0 lost
        rs = respace(phases, L)
        assert rs.time <= L / 6 + 1e-9
        after = sorted((phases[r] - rs.waits[r]) % L for r in phases)
        gaps = [(after[(i + 1) % (k - 1)] - after[i]) % L for i in range(k - 1)]
        assert gaps == pytest.approx([L / (k - 1)] * (k - 1))
    assert respace({0: 5.0}, 10.0).time == 0.0


def generated(cycle, k, n, seed):
    rng = random.Random(seed)
    L = cycle.length
    out = []
    for i in range(n):
        cell = cycle.cells[rng.randrange(len(cycle))]
        t = rng.uniform(0.05, 0.7) * L / k
        kind = i % 3
        if kind == 0:
            deadline = t + L * rng.uniform(1.2, 3.0)
        elif kind == 1:
            deadline = t + L * rng.uniform(0.2, 0.7)
        else:
            deadline = t + rng.uniform(0.2, 0.9) * L / k
        out.append(Event(cell, 2 * L * (i + 1) + rng.uniform(0, 3), t, deadline))
    return out


@pytest.mark.parametrize(
    ("shape", "k", "seed", "integer"),
    [
        ((8, 8), 4, 0, False),
        ((12, 12), 4, 1, False),
        ((12, 12), 3, 2, True),
        ((10, 10), 5, 3, True),
    ],
)
def test_event_lemmas_on_generated_events(shape, k, seed, integer):
    grid, costs, cycle, robots = setup(shape, k, seed, integer_costs=integer)
    events = generated(cycle, k, 12, seed)
    res = simulate_patrol(grid, costs, cycle, robots, events=events)
    no_conflicts(grid, costs, res)
    kinds = {e.kind for e in res.events}
    assert {EventKind.COOPERATE, EventKind.SINGLE_ROUND, EventKind.ISOLATED} <= kinds
    L = cycle.length
    for e in res.events:
        if e.kind is EventKind.REFUSED:
            assert e.handled == 0
            continue
        assert e.handled == pytest.approx(e.event.handle)
        if e.kind is EventKind.COOPERATE:  # Lemmas 7 and 8
            assert e.handled_on_time
            assert e.recovery_time == pytest.approx(0.0, abs=1e-6)
        elif e.kind is EventKind.SINGLE_ROUND:  # Lemma 10
            assert e.handled_on_time
            assert e.recovery_time <= L / e.robots + 1e-6
        else:  # Lemmas 11 and 12
            assert e.recovery_time <= L / e.robots + 1e-6
            assert e.leaver is not None or e.note
    # after everything the patrol is uniform again
    after = res.figures["after"]
    assert after.intervals_min == pytest.approx(L / k) and after.intervals_max == pytest.approx(
        L / k
    )


@pytest.mark.parametrize("k", [2, 3, 4, 6])
def test_robot_loss_reorganisation_within_seed_bound(k):
    grid, costs, cycle, robots = setup((10, 10), k, k, integer_costs=False)
    L = cycle.length
    res = simulate_patrol(grid, costs, cycle, robots, losses=[RobotLoss(1, 1.5 * L)])
    no_conflicts(grid, costs, res)
    (loss,) = res.losses
    assert loss.survivors == k - 1
    assert loss.within_bound and loss.reorganisation_time <= L / 6 + 1e-9
    if k == 2:
        assert loss.reorganisation_time == 0.0
    after = res.figures["after"]
    assert after.intervals_max == pytest.approx(L / (k - 1))
    assert after.uniformity == pytest.approx(0.0, abs=1e-12)


def test_events_and_losses_together_keep_robots_apart():
    grid, costs, cycle, robots = setup((12, 10), 5, 9, integer_costs=True, holes=((2, 2),))
    events = generated(cycle, 5, 6, 9)
    res = simulate_patrol(
        grid, costs, cycle, robots, events=events, losses=[RobotLoss(2, 5 * cycle.length + 1)]
    )
    no_conflicts(grid, costs, res)
    assert math.isfinite(res.end)


def test_cooperate_with_capped_passes_and_reduced_rounds():
    grid, costs, cycle, robots = setup((8, 8), 4, 11, integer_costs=False)
    L = cycle.length  # 64, spacing 16, per-pass cap 16 - 1
    events = [
        Event(cycle.cells[5], 10.0, 200.0, 0.75 * L + 200 + 70),
        Event(cycle.cells[9], 600.0, 140.0, 194.0 + 16),
    ]
    res = simulate_patrol(grid, costs, cycle, robots, events=events)
    no_conflicts(grid, costs, res)
    capped, reduced = res.events
    assert capped.kind is EventKind.COOPERATE
    assert capped.handled == pytest.approx(200.0)
    assert max(p.handled for p in capped.passes) <= L / 4 - cycle.max_move + 1e-9
    assert reduced.kind is EventKind.COOPERATE
    assert reduced.rounds is not None and reduced.seed_rounds is not None
    if reduced.rounds < reduced.seed_rounds:
        assert "overrun" in reduced.note
    assert reduced.handled == pytest.approx(140.0)
