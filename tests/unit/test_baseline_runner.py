"""The baselines' runner (navigate.md, "Baselines"): plans turned into frames, metrics and the
run's summary, failures and time-outs reported; every plan checked by ``validate_plan``."""

from __future__ import annotations

import pytest

from netguide.launch.config.model import Config, load_config
from netguide.launch.errors import InputError
from netguide.launch.missions.navigate.baselines import paths_to_frames, run_baseline
from netguide.launch.navigation.outputs import metrics_rows
from netguide.launch.output.metrics import summarize
from netguide.launch.scenarios import Problem
from netguide.launch.validate import validate_plan
from netguide.nodes.baselines.prioritized import OnArrival
from netguide.nodes.roadmap import Roadmap
from tests.fixtures_fig2c import FIG2C_OPTIMAL_SOC, fig2c
from tests.helpers_nav import grid


def test_paths_to_frames() -> None:
    assert paths_to_frames([[0, 1, 2], [5]], "stay") == [
        {0: 0, 1: 5},
        {0: 1, 1: 5},
        {0: 2, 1: 5},
    ]
    assert paths_to_frames([[0, 1, 2], [5]], "exit") == [
        {0: 0, 1: 5},
        {0: 1, 1: None},
        {0: 2, 1: None},
        {0: None, 1: None},
    ]


def config(kind: str, on_arrival: str, *more: str) -> Config:
    return load_config(
        None,
        [f"planner.kind={kind}", f"robots.on_arrival={on_arrival}", *more],
        defaults={
            "roadmap": {"generator": "grid", "width": 4, "height": 4},
            "robots": {"count": 2, "scenario": "random", "entry": "present"},
        },
    )


def problem_of(
    rm: Roadmap, starts: tuple[int, ...], goals: tuple[int, ...], on_arrival: str
) -> Problem:
    return Problem(roadmap=rm, starts=starts, goals=goals, queue=False, on_arrival=on_arrival)


def small_problem(on_arrival: str) -> Problem:
    # a 3 x 2 grid by hand: 0 1 2 / 3 4 5, three robots crossing
    xy = [(0, 0), (1, 0), (2, 0), (0, 1), (1, 1), (2, 1)]
    rm = Roadmap.from_edges(xy, [(0, 1), (1, 2), (3, 4), (4, 5), (0, 3), (1, 4), (2, 5)],
                            directed=False, name="hand-3x2")  # fmt: skip
    return problem_of(rm, (0, 2, 4), (2, 0, 1), on_arrival)


@pytest.mark.parametrize("on_arrival", ["stay", "exit"])
@pytest.mark.parametrize("kind", ["prioritized", "coupled"])
def test_run_baseline(kind: str, on_arrival: OnArrival) -> None:
    problem = small_problem(on_arrival)
    result, extra = run_baseline(config(kind, on_arrival), problem)
    assert not result.stuck and result.stuck_robots == []
    assert extra["baseline"]["kind"] == kind and "baseline_failed" not in extra
    verdict = validate_plan(
        problem.roadmap.edges(),
        problem.roadmap.directed,
        result.frames,
        starts=dict(enumerate(problem.starts)),
        goals=dict(enumerate(problem.goals)) if on_arrival == "exit" else None,
    )
    assert verdict.ok, verdict.describe()
    assert result.frames[0] == dict(enumerate(problem.starts))
    last = result.frames[-1]
    if on_arrival == "stay":
        assert last == dict(enumerate(problem.goals))
    else:
        assert all(v is None for v in last.values())
        # each robot is shown on its goal exactly one frame before it leaves
        for r, g in enumerate(problem.goals):
            seen = [t for t, f in enumerate(result.frames) if f[r] is not None]
            assert result.frames[seen[-1]][r] == g and seen == list(range(len(seen)))
    assert len(result.records) == len(result.frames) - 1
    assert result.records[0].planning_ms > 0.0
    assert all(rec.planning_ms == 0.0 for rec in result.records[1:])
    # the run's metrics accept the result
    assert len(metrics_rows(result)) == len(result.records)
    summary, _ = summarize(
        mission="navigate",
        frames=result.frames,
        starts=problem.starts,
        goals=problem.goals,
        roadmap=problem.roadmap,
        sensors=0,
        records=result.records,
        collisions=verdict.collisions,
        stuck=result.stuck,
        wall_s=result.wall_s,
        processes=1,
        extra=extra,
    )
    assert summary["arrived"] == 3 and summary["collisions"] == 0


def test_run_baseline_coupled_is_optimal_on_fig2c() -> None:
    rm, starts, goals = fig2c()
    result, extra = run_baseline(config("coupled", "stay"), problem_of(rm, starts, goals, "stay"))
    assert not result.stuck
    # each robot's cost: the frame from which it stays on its goal
    costs = []
    for r, g in enumerate(goals):
        t = len(result.frames) - 1
        while t > 0 and result.frames[t - 1][r] == g:
            t -= 1
        costs.append(t)
    assert sum(costs) == FIG2C_OPTIMAL_SOC


def test_run_baseline_failure_keeps_the_initial_frame() -> None:
    rm, starts, goals = fig2c()
    problem = problem_of(rm, starts, goals, "stay")
    result, extra = run_baseline(config("prioritized", "stay"), problem)
    assert result.stuck and result.stuck_robots == [0, 1]
    assert result.frames == [{0: starts[0], 1: starts[1]}] and result.records == []
    assert "robot 1" in extra["baseline_failed"] and "no path" in extra["baseline_failed"]
    assert extra["baseline"]["order"] == "id"
    assert metrics_rows(result) == []


def test_run_baseline_timeout_is_reported() -> None:
    rm = grid(5, 5)
    starts, goals = (0, 4, 20, 24, 12, 2), (24, 20, 4, 0, 2, 12)
    problem = problem_of(rm, starts, goals, "stay")
    result, extra = run_baseline(config("coupled", "stay", "planner.time_limit_s=0.05"), problem)
    assert result.stuck and len(result.frames) == 1
    assert extra["baseline_failed"].startswith(("timed out", "node limit"))
    assert "coupled" in extra["stuck_reason"]


def test_run_baseline_needs_present_robots() -> None:
    rm, starts, goals = fig2c()
    problem = Problem(roadmap=rm, starts=starts, goals=goals, queue=True, on_arrival="exit")
    with pytest.raises(InputError) as err:
        run_baseline(config("prioritized", "exit"), problem)
    assert str(err.value) == (
        "planner.kind prioritized needs every robot present at cycle 0 (robots.entry: present)"
    )
    with pytest.raises(InputError, match="not a baseline"):
        run_baseline(config("maxplus", "exit"), problem_of(rm, starts, goals, "exit"))


def test_run_baseline_plan_longer_than_max_cycles() -> None:
    rm, starts, goals = fig2c()
    problem = problem_of(rm, starts, goals, "stay")
    result, extra = run_baseline(config("coupled", "stay", "limits.max_cycles=3"), problem)
    assert result.stuck and len(result.frames) == 1
    assert "limits.max_cycles is 3" in extra["baseline_failed"]
