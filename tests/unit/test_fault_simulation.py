"""Link faults in ``netguide simulate`` and the fail-safe rule (docs/navigate.md "Fault
simulation", "Fail-safe under loss")."""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any

import pytest
import yaml
from helpers_nav import config

from netguide.launch.bench.faults import COLUMNS
from netguide.launch.bench.faults_report import loss_svg, markdown
from netguide.launch.bench.matrix import CELLS, LOSS
from netguide.launch.cli.main import main
from netguide.launch.config.model import Config
from netguide.launch.errors import InputError
from netguide.launch.navigation.linkfaults import SimFaults
from netguide.launch.navigation.simulate import (
    NavResult,
    build_network,
    monitor_collisions,
    simulate_navigation,
)
from netguide.launch.scenarios import build_problem
from netguide.nodes.failsafe import Occupancy
from netguide.runtime.faults import parse_faults

#: the issue's case: 8x8 grid, 9 nodes, 16 robots that stay on their goals
CASE: dict[str, Any] = {
    "roadmap": {"generator": "grid", "width": 8, "height": 8, "obstacles": 0.0},
    "sensors": {"count": 9},
    "robots": {"count": 16, "scenario": "random", "on_arrival": "stay"},
    "planner": {"max_iterations": 40},
    "runtime": {"phase_timeout_ms": 300},
    "limits": {"max_cycles": 60, "stall_cycles": 30},
}
INFO_DROP = [{"kind": "drop", "links": "node/*->node/*", "phases": ["info"], "probability": 0.2}]


def sim(cfg: Config, *, failsafe: bool = True) -> tuple[NavResult, int]:
    problem = build_problem(cfg, None)
    res = simulate_navigation(
        cfg, problem, build_network(cfg, problem), count_bytes=False, failsafe=failsafe
    )
    return res, monitor_collisions(problem, res.frames)[0]


def case(faults: list[dict[str, Any]], seed: int = 1) -> Config:
    return config(**CASE, faults=faults, seed=seed)


def test_a_schedule_replays_exactly_and_its_faults_are_counted() -> None:
    a, _ = sim(case(INFO_DROP))
    b, _ = sim(case(INFO_DROP))
    assert a.frames == b.frames
    assert a.faults == b.faults
    assert a.faults is not None
    assert a.faults["faults"]["drop"] > 0
    assert set(a.faults["faults_by_phase"]) == {"drop/info"}
    assert a.faults["lost"] == {"drop": a.faults["faults"]["drop"]}
    other, _ = sim(case(INFO_DROP, seed=2))
    assert other.faults != a.faults


def test_the_issue_case_collides_without_the_rule_and_not_with_it() -> None:
    _, off = sim(case(INFO_DROP), failsafe=False)
    res, on = sim(case(INFO_DROP))
    assert off > 0
    assert on == 0
    assert res.faults is not None and res.faults["lost"]["drop"] > 0


def test_duplicates_and_short_delays_change_nothing() -> None:
    base, _ = sim(case([]))
    faults = [
        {"kind": "duplicate", "links": "*", "probability": 1.0},
        {"kind": "delay", "links": "*", "ms": 299.0},
    ]
    res, coll = sim(case(faults))
    assert res.frames == base.frames
    assert coll == 0
    assert res.faults is not None
    assert res.faults["faults"]["duplicate"] == res.faults["faults"]["delay"] > 0
    assert res.faults["lost"] == {}


def test_a_delay_past_the_phase_timeout_is_late() -> None:
    res, coll = sim(case([{"kind": "delay", "links": "*", "phases": ["select"], "ms": 300.0}]))
    assert res.faults is not None
    assert res.faults["lost"]["late"] == res.faults["faults"]["delay"] > 0
    assert coll == 0


def test_reordered_messages_are_late_only_when_nothing_overtakes_them() -> None:
    f = SimFaults(parse_faults([{"kind": "reorder", "links": "*", "probability": 1.0}]), 1, 300)
    assert f.copies("node/0", "node/1", cycle=3, phase="info", seq=0, last=False) == 1
    assert f.copies("node/0", "node/2", cycle=3, phase="info", seq=0, last=True) == 0
    assert f.lost == {"late": 1}
    assert f.applied == {"reorder": 2}


def test_a_partition_cuts_only_between_its_groups_in_its_window() -> None:
    spec = {"kind": "partition", "groups": [["node/0"], ["node/1", "node/2"]], "cycles": [2, 4]}
    f = SimFaults(parse_faults([spec]), 1, 300)
    assert f.copies("node/0", "node/1", cycle=3, phase="info", seq=0, last=True) == 0
    assert f.copies("node/1", "node/2", cycle=3, phase="info", seq=0, last=True) == 1
    assert f.copies("node/0", "node/1", cycle=5, phase="info", seq=0, last=True) == 1
    assert f.by_phase == {"partition/info": 1}


def test_all_loss_moves_nobody_and_meets_nobody() -> None:
    res, coll = sim(case([{"kind": "drop", "links": "*", "probability": 1.0}]))
    assert coll == 0
    assert res.stuck
    assert all(frame == res.frames[0] for frame in res.frames)


def test_wire_faults_are_refused_with_one_line() -> None:
    item = {"kind": "garbage", "links": "*", "rate_hz": 10}
    with pytest.raises(InputError) as err:
        sim(case([{"kind": "drop", "links": "*", "probability": 0.1}, item]))
    assert str(err.value).startswith("field 'faults': faults[1]: kind 'garbage'")
    assert "\n" not in str(err.value)


@pytest.mark.parametrize(
    ("item", "start"),
    [
        ({"kind": "pause", "target": "robot/1", "cycles": [3, 5]}, "pause of 'robot/1'"),
        ({"kind": "restart", "target": "robot/1", "cycle": 3}, "restart of 'robot/1'"),
        ({"kind": "kill", "target": "node/9", "cycle": 3}, "kill of 'node/9'"),
    ],
)
def test_process_faults_simulate_cannot_apply_are_refused_with_one_line(
    item: dict[str, object], start: str
) -> None:
    with pytest.raises(InputError) as err:
        sim(case([item]))
    assert str(err.value).startswith(f"field 'faults': faults[0]: {start}")
    assert "\n" not in str(err.value)


def test_a_bad_fault_is_one_line() -> None:
    with pytest.raises(InputError, match=r"^field 'faults': faults\[0\.drop\.probability\]"):
        sim(case([{"kind": "drop", "probability": 2}]))


def test_the_owner_keeps_an_unheard_robot_where_it_may_stand() -> None:
    w = Occupancy(frozenset({1, 2, 3}))
    w.assume(7, 1)
    w.assume(8, 9)  # not ours: nothing to remember
    w.begin()
    assert w.blocked() == {1}  # robot 7 not heard from yet
    w.seen(7, 1)
    assert w.blocked() == set()
    w.grant(5, 3)  # a neighbour's robot let into vertex 3
    w.project({7: {1, 2}}, gone=())  # robot 7 was sent to 2; the action may be lost
    w.begin()
    assert w.blocked() == {1, 2, 3}
    w.seen(5, 4)  # robot 5 is seen on a neighbour's vertex: it never came in
    w.seen(7, 2)
    assert w.blocked() == set()
    w.project({}, gone=[7])  # robot 7 left the roadmap
    w.begin()
    assert w.may == {}


def test_simulate_writes_the_fault_counts_and_refuses_a_robot_pause(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    cfg = tmp_path / "faults.yaml"
    data = {**CASE, "limits": {"max_cycles": 8}, "faults": INFO_DROP}
    cfg.write_text(yaml.safe_dump(data))
    main(["simulate", str(cfg), "--out", str(tmp_path / "run")])
    summary = json.loads((tmp_path / "run" / "summary.json").read_text())
    assert summary["faults"]["drop"] == summary["faults_by_phase"]["drop/info"] > 0
    assert summary["collisions"] == 0
    data["faults"] = [{"kind": "pause", "target": "robot/1", "cycles": [2, 4]}]
    cfg.write_text(yaml.safe_dump(data))
    capsys.readouterr()
    assert main(["simulate", str(cfg), "--out", str(tmp_path / "run2")]) != 0
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "pause of 'robot/1'" in err[0]
    assert not (tmp_path / "run2" / "summary.json").exists()


def test_the_bench_matrix_and_its_tables() -> None:
    names = [c.name for c in CELLS]
    assert names[0] == "none" and "partition 20 cycles" in names
    assert {"loss 1%", "loss 30%", "loss 10% action", "duplicate 10%"} <= set(names)
    rows = [
        {
            **{k: None for k in COLUMNS},
            "deployment": "d",
            "mode": "simulate",
            "cell": c,
            "seed": 1,
            "status": "ok",
            "robots": 4,
            "arrived": 4,
            "stuck": 0,
            "cycles": 10 + i,
            "cycles_ratio": 1.0,
            "collisions": 0,
            "illegal": 0,
            "dropped_by_cause": f"drop={i}",
            "wall_s": 1.0,
            "left_behind": 0,
        }
        for i, c in enumerate(["none", *[f"loss {p:.0%}" for p in LOSS]])
    ]
    rows.append({**rows[1], "cell": "garbage", "status": "refused", "error": "no garbage"})
    md = markdown(rows)
    assert "| loss 30% | 1 | 4.0 / 4 | 0 |  | 15.0 | 1.00 | 0 | 0 | drop=5 |  | 1 | 0 |  |" in md
    assert "| garbage | 1 | refused: no garbage |" in md
    assert "| 30% | 15.0 |" in md
    assert loss_svg(rows).startswith("<svg")


def test_a_robot_on_its_goal_is_gone_a_cycle_later_when_robots_exit() -> None:
    w = Occupancy(frozenset({1, 2}), exits=True)
    w.begin()
    w.seen(7, 1, goal=2)
    w.project({7: {1, 2}}, gone=())  # sent onto its goal; the action may be lost
    w.begin()
    assert w.blocked() == {1, 2}  # not heard from: on 1, or on its goal 2
    w.project({}, gone=())
    w.begin()
    assert w.blocked() == {1}  # had it reached 2, it left the roadmap at the cycle's end
