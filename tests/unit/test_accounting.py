"""Honest accounting: faults counted by kind and phase, drops by cause, totals added up over
processes that may repeat or lose their reports; the monitor mends lost states; a run the
monitor saw collide exits 1 with one line."""

from __future__ import annotations

from pathlib import Path
from typing import Any

import pytest

from netguide.launch.cli import run as cli_run
from netguide.launch.config.model import load_config
from netguide.launch.navigation.monitor import Monitor
from netguide.launch.navigation.outputs import write_navigation
from netguide.launch.navigation.simulate import NavResult, build_network
from netguide.launch.output.account import Accounts, summary_counts
from netguide.launch.scenarios import build_problem
from netguide.launch.validate import validate_plan
from netguide.runtime.backoff import Backoff
from netguide.runtime.deadlines import ManualClock
from netguide.runtime.faults import FaultyTransport, fault_account, parse_faults, unfaulted
from netguide.runtime.keys import Keys
from netguide.runtime.transport import InMemoryBus
from netguide.runtime.wire.messages import MessageFactory, Ping, State

pytestmark = pytest.mark.timeout(60)

K = Keys("a1")


def test_faulty_transport_counts_by_kind_and_phase() -> None:
    bus = InMemoryBus()
    faults = parse_faults(
        [
            {"kind": "drop", "links": "*", "probability": 1.0, "phases": ["info"]},
            {"kind": "duplicate", "links": "*", "probability": 1.0, "phases": ["select"]},
        ]
    )
    inner = bus.transport("node/1", "a1")
    t = FaultyTransport(inner, faults, 3, ManualClock())
    rx = bus.transport("node/2", "a1").subscribe(K.inbox_expr(2))
    make = MessageFactory("a1", "node/1")
    for c in range(3):
        t.publish(K.inbox(2, 1, "info"), make(Ping, cycle=c, phase="info"))
        t.publish(K.inbox(2, 1, "select"), make(Ping, cycle=c, phase="select"))
    acc = fault_account(t)
    assert acc == {
        "fault.drop": 3,
        "fault.drop.info": 3,
        "fault.duplicate": 3,
        "fault.duplicate.select": 3,
    }
    assert rx.qsize() == 6  # no info; every selection twice
    assert unfaulted(t) is inner and fault_account(inner) == {}


def test_totals_keep_the_largest_count_per_process() -> None:
    acc = Accounts()
    acc.take("node/0", {"fault.drop": 2, "fault.drop.info": 2, "dropped.mailbox_stale": 1})
    acc.take("node/0", {"fault.drop": 5, "fault.drop.info": 5})  # a later report
    acc.take("node/0", {"fault.drop": 2, "fault.drop.info": 2})  # an old one, late or repeated
    acc.take("robot/3", {"fault.drop": 1, "fault.drop.ack": 1, "dropped.stale": 2})
    out = summary_counts(acc, process_faults={"kill": 1, "pause": 0})
    assert out["faults"] == {"drop": 6, "kill": 1}
    assert out["faults_by_phase"] == {"drop": {"ack": 1, "info": 5}}
    assert out["dropped"] == {"fault_drop": 6, "mailbox_stale": 1, "stale": 2}


def test_backoff_doubles_up_to_its_cap_and_starts_over() -> None:
    b = Backoff(base=0.1, cap=0.5)
    assert b.due() > 0
    waits = []
    for _ in range(5):
        b.fired(now=0.0)
        waits.append(b.due())
    assert waits == [0.2, 0.4, 0.5, 0.5, 0.5]
    b.reset(now=1.0)
    assert b.due() == pytest.approx(1.1)


def _state(robot: int, cycle: int, vertex: int | None, phase: str = "state") -> State:
    return State(
        run="a1",
        cycle=cycle,
        phase=phase,
        src=f"robot/{robot}",
        robot=robot,
        vertex=vertex,
        prev=None,
        goal=9,
        status="active",
    )


def test_a_late_state_mends_the_frames_it_was_missing_from() -> None:
    mon = Monitor((0, 1))
    for r, v in ((0, 0), (1, 5)):
        mon.take(_state(r, 0, v, "init"))
    mon.open()
    mon.take(_state(0, 0, 1))
    mon.take(_state(1, 0, 6))
    mon.close(0)
    mon.take(_state(0, 1, 2))  # robot 1's state of cycle 1 is lost on the way
    mon.close(1)
    mon.take(_state(0, 2, 3))
    mon.close(2)  # and of cycle 2 as well
    assert [f[1] for f in mon.frames] == [5, 6, 6, 6] and mon.missing == 2
    mon.take(_state(1, 1, 7))  # cycle 1's comes after all: frames 2 and 3 are mended
    assert [f[1] for f in mon.frames] == [5, 6, 7, 7] and mon.late == 1
    mon.take(_state(1, 1, 7))  # a repeat changes nothing
    assert mon.repeated == 1 and mon.last[1].vertex == 7


def test_states_mended_late_in_cycle_order_each_keep_their_cycle() -> None:
    """Robot 1 goes 5 -> 6 -> 7 -> 8 over cycles 0-2; its states of cycles 0 and 1 are lost,
    and come back late, in cycle order (cycle 0's first): cycle 1's state still mends its own
    frame, so the frames show one move a cycle, not a jump."""
    mon = Monitor((0, 1))
    for r, v in ((0, 0), (1, 5)):
        mon.take(_state(r, 0, v, "init"))
    mon.open()
    for c in range(3):
        mon.take(_state(0, c, c + 1))
        if c == 2:
            mon.take(_state(1, 2, 8))
        mon.close(c)
    assert [f[1] for f in mon.frames] == [5, 5, 5, 8] and mon.missing == 2
    mon.take(_state(1, 0, 6))  # cycle 0's: frame 1, and frame 2 shows it there until ...
    assert [f[1] for f in mon.frames] == [5, 6, 6, 8]
    mon.take(_state(1, 1, 7))  # ... cycle 1's comes too, and is not taken for a repeat
    assert [f[1] for f in mon.frames] == [5, 6, 7, 8]
    assert mon.late == 2 and mon.repeated == 0 and not mon.gaps(0)
    assert mon.last[1].vertex == 8


def test_a_collision_on_a_state_that_never_came_is_counted_as_unverified() -> None:
    """Robot 1's state of cycle 0 never comes: frame 1 shows it on 5, where robot 0 went. The
    validator counts the collision; the monitor says it rests on a missing state. A collision
    between two robots whose states both came is verified."""
    mon = Monitor((0, 1, 2))
    for r, v in ((0, 4), (1, 5), (2, 7)):
        mon.take(_state(r, 0, v, "init"))
    mon.open()
    mon.take(_state(0, 0, 5))
    mon.take(_state(2, 0, 7))
    mon.close(0)
    mon.take(_state(0, 1, 7))  # onto robot 2, both seen: a real collision
    mon.take(_state(1, 1, 6))
    mon.take(_state(2, 1, 7))
    mon.close(1)
    edges = [(4, 5), (5, 6), (5, 7), (6, 7)]
    check = validate_plan(edges, False, mon.frames)
    assert check.collisions == 2
    assert mon.unverified(check) == (1, 0)
    assert mon.shown_unseen(1) == {1} and not mon.shown_unseen(2)


def test_a_collision_both_robots_were_seen_in_is_verified_whatever_came_before() -> None:
    """Robot 1's state of cycle 0 never comes, its state of cycle 1 does: a collision in frame
    2 rests on states that came (a vertex is a frame's alone), a move from frame 1 does not."""
    mon = Monitor((0, 1))
    for r, v in ((0, 4), (1, 6)):
        mon.take(_state(r, 0, v, "init"))
    mon.open()
    mon.take(_state(0, 0, 5))
    mon.close(0)
    mon.take(_state(0, 1, 7))
    mon.take(_state(1, 1, 7))
    mon.close(1)
    check = validate_plan([(4, 5), (5, 7), (6, 7)], False, mon.frames)
    assert check.collisions == 1 and not check.illegal_moves
    assert mon.unverified(check) == (0, 0)
    jump = validate_plan([(4, 5), (5, 7)], False, mon.frames)  # no edge 6 - 7: a jump
    assert len(jump.illegal_moves) == 1 and mon.unverified(jump) == (0, 1)


TINY: dict[str, Any] = {
    "mission": "navigate",
    "seed": 1,
    "roadmap": {"generator": "grid", "width": 4, "height": 4},
    "sensors": {"count": 2},
    "robots": {"count": 2, "scenario": "random", "on_arrival": "stay"},
}


def _colliding_run(out: Path) -> dict[str, Any]:
    """A run directory written from a monitor whose robots' own states put both robots on
    one vertex: the summary's collisions come from the independent validator."""
    cfg = load_config(None, [], None, defaults=TINY)
    problem = build_problem(cfg)
    network = build_network(cfg, problem)
    a, b = problem.starts[0], problem.starts[1]
    mon = Monitor((0, 1))
    mon.take(_state(0, 0, a, "init"))
    mon.take(_state(1, 0, b, "init"))
    mon.open()
    step = next(v for v in problem.roadmap.succ[b] if v != b)
    mon.take(_state(0, 0, step))
    mon.take(_state(1, 0, step))
    mon.close(0)
    result = NavResult(frames=mon.frames, records=[], stuck=False, stuck_robots=[], wall_s=0.0)
    return write_navigation(cfg, problem, network=network, result=result, out=out, processes=4)


def test_a_run_the_monitor_saw_collide_exits_1_with_one_line(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    summary = _colliding_run(tmp_path / "run")
    assert summary["collisions"] > 0  # both robots on one vertex, by validate_plan
    assert (tmp_path / "run" / "summary.json").exists()
    assert cli_run._status(summary, tmp_path / "run") == 1
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and err[0].startswith("netguide: run failed: the monitor saw ")
    clean = {**summary, "collisions": 0, "illegal_moves": 0}
    assert cli_run._status(clean, tmp_path / "run") == 0


def test_simulate_exits_1_when_the_monitor_saw_a_collision(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch, capsys: pytest.CaptureFixture[str]
) -> None:
    monkeypatch.setattr(cli_run, "simulate_mission", lambda cfg, base, out: _colliding_run(out))
    args = cli_run.argparse.Namespace(config=None, set=[], seed=None, out=tmp_path / "sim")
    assert cli_run.cmd_simulate(args) == 1
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "the monitor saw" in err[0]
