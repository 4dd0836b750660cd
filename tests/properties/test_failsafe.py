"""Random fault schedules on small deployments never make the planners collide
(docs/navigate.md "Fail-safe under loss", "Fault simulation").

Each example is a config from the generator ``netguide bench faults --schedules`` runs too
(launch/bench/schedules.py): a small grid, a few nodes and robots, and a random list of link
faults (drop, delay, duplicate, reorder, partition on random links, phases, probabilities and
windows) and robot faults (a robot killed at a cycle; moves skipped or carried out late). It
runs on the in-process engine and its frames go through the independent
``validate_plan()``. A failing example is written out as a config that replays it with
``netguide simulate``; the assertion names the file.
"""

from __future__ import annotations

import tempfile
from collections.abc import Sequence
from pathlib import Path
from typing import Any, TypeVar

from hypothesis import HealthCheck, Phase, find, given, settings
from hypothesis import strategies as st

from netguide.launch.bench.schedules import schedule
from netguide.launch.config.model import Config, dump_config, load_config
from netguide.launch.navigation.simulate import (
    NavResult,
    build_network,
    monitor_collisions,
    simulate_navigation,
)
from netguide.launch.scenarios import Problem, build_problem
from netguide.launch.validate import PlanCheck

T = TypeVar("T")


class HypothesisChooser:
    """The generator's choices drawn by hypothesis, so a failing schedule shrinks."""

    def __init__(self, draw: st.DrawFn) -> None:
        self.draw = draw

    def integer(self, lo: int, hi: int) -> int:
        return self.draw(st.integers(lo, hi))

    def real(self, lo: float, hi: float) -> float:
        return self.draw(st.floats(lo, hi))

    def choice(self, options: Sequence[T]) -> T:
        return self.draw(st.sampled_from(options))

    def flag(self) -> bool:
        return self.draw(st.booleans())

    def permutation(self, items: Sequence[T]) -> list[T]:
        return self.draw(st.permutations(list(items)))


@st.composite
def schedules(
    draw: st.DrawFn, *, link: bool = True, robot: bool = True, kills: bool = True
) -> dict[str, Any]:
    """One small deployment with a random fault schedule, as config data (the bench's
    generator, :func:`netguide.launch.bench.schedules.schedule`)."""
    return schedule(HypothesisChooser(draw), link=link, robot=robot, kills=kills)


def run(data: dict[str, Any], *, failsafe: bool) -> tuple[Config, Problem, NavResult, PlanCheck]:
    cfg = load_config(None, defaults=data)
    problem = build_problem(cfg, None)
    net = build_network(cfg, problem)
    res = simulate_navigation(cfg, problem, net, count_bytes=False, failsafe=failsafe)
    _, check = monitor_collisions(problem, res.frames)
    return cfg, problem, res, check


def replay_file(cfg: Config) -> Path:
    """The config that replays ``cfg`` with ``netguide simulate`` (in a fresh temp dir)."""
    path = Path(tempfile.mkdtemp(prefix="failsafe-")) / "replay.yaml"
    path.write_text(dump_config(cfg))
    return path


def arrived(problem: Problem, res: NavResult) -> set[int]:
    """Robots on their goal, or (``exit``) off the roadmap, in the last frame (every robot of
    these scenarios starts on the roadmap)."""
    last = res.frames[-1]
    gone_ok = problem.on_arrival == "exit"
    return {r for r, v in last.items() if v == problem.goals[r] or (gone_ok and v is None)}


@settings(
    max_examples=200,
    deadline=None,
    suppress_health_check=[HealthCheck.too_slow, HealthCheck.data_too_large],
)
@given(schedules())
def test_no_fault_schedule_makes_robots_meet(data: dict[str, Any]) -> None:
    cfg, problem, res, check = run(data, failsafe=True)
    if not check.ok:
        raise AssertionError(f"{check.describe()}; replay: netguide simulate {replay_file(cfg)}")
    lost = set(res.lost_robots)
    short = set(range(len(problem.starts))) - arrived(problem, res) - lost
    # a lost robot lies where it died (at the start of its first kill's cycle), for good
    kills = [f for f in data["faults"] if f["kind"] == "kill"]
    for r in lost:
        c = min(f["cycle"] for f in kills if f["target"] == f"robot/{r}")
        assert all(f[r] == res.frames[c][r] for f in res.frames[c:]), replay_file(cfg)
    # every robot not lost arrives, or the run is reported stuck naming exactly those that did not
    assert res.stuck or not short, replay_file(cfg)
    assert set(res.stuck_robots) == (short if res.stuck else set()), replay_file(cfg)


def test_the_same_schedules_collide_without_the_rule() -> None:
    """The generator finds a collision once the rule is off: the property can fail."""

    def collides(data: dict[str, Any]) -> bool:
        return run(data, failsafe=False)[3].collisions > 0

    found = find(
        schedules(robot=False),
        collides,
        settings=settings(max_examples=150, deadline=None, derandomize=True, database=None),
    )
    assert run(found, failsafe=False)[3].collisions > 0
    assert run(found, failsafe=True)[3].ok


def test_actuation_faults_alone_collide_without_the_rule() -> None:
    """Skipped and late moves alone make the planners collide once the rule is off (a late
    robot moves onto a vertex its owner believes it left alone): the rule is what holds it."""

    def collides(data: dict[str, Any]) -> bool:
        return run(data, failsafe=False)[3].collisions > 0

    found = find(
        schedules(link=False, kills=False),
        collides,
        settings=settings(
            max_examples=100,
            deadline=None,
            derandomize=True,
            database=None,
            phases=[Phase.generate],  # the first found will do: no shrinking
        ),
    )
    assert run(found, failsafe=False)[3].collisions > 0
    assert run(found, failsafe=True)[3].ok
