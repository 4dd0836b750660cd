"""Semantic bounds and bounded buffers (docs/runtime.md, "Security"), in process."""

from __future__ import annotations

import pytest

from netguide.runtime.bounds import Bounds, Horizon
from netguide.runtime.deadlines import Deadline, Mailbox, ManualClock
from netguide.runtime.screen import ScreenedQueue, ctl_check, inbox_check, robot_check
from netguide.runtime.transport import Delivery
from netguide.runtime.wire.messages import (
    Action,
    Candidates,
    CandidateSet,
    Grants,
    Info,
    Ping,
    Report,
    RobotReport,
    SelectedMove,
    Selection,
    State,
    Tick,
    Verdicts,
    pack_reports,
)

B = Bounds(vertices=64, robots=16, nodes=9, max_cycle=100, max_rounds=102)
RUN = "r1"


def _report(**kw: int | None) -> RobotReport:
    base: dict[str, int | None] = {"robot": 0, "vertex": 3, "prev": None, "goal": 5, "start": 3}
    base.update(kw)
    return RobotReport(status="active", **base)  # type: ignore[arg-type]


@pytest.mark.parametrize(
    ("msg", "cause"),
    [
        (Info(run=RUN, cycle=0, phase="info", src="node/1", reports=pack_reports([_report()])), None),
        (Info(run=RUN, cycle=0, phase="info", src="node/1", reports=pack_reports([_report(vertex=10**6)])), "vertex"),
        (Info(run=RUN, cycle=0, phase="info", src="node/1", reports=pack_reports([_report(robot=16)])), "robot"),
        (State(run=RUN, cycle=0, phase="info", src="node/1", robot=1, vertex=3, prev=None, goal=5, status="active"), None),
        (State(run=RUN, cycle=0, phase="info", src="node/1", robot=1, vertex=64, prev=None, goal=5, status="active"), "vertex"),
        (State(run=RUN, cycle=0, phase="info", src="node/1", robot=16, vertex=3, prev=None, goal=5, status="active"), "robot"),
        (Report(run=RUN, cycle=0, phase="report", src="robot/1", robot=1, vertex=3, prev=None, goal=5, status="active", start=3, origin=99), "vertex"),
        (Report(run=RUN, cycle=0, phase="report", src="robot/1", robot=1, vertex=3, prev=None, goal=5, status="active", start=3, avoid=64), "vertex"),
        (Action(run=RUN, cycle=0, phase="action", src="node/1", robot=1, next=3, avoid=64), "vertex"),
        (Info(run=RUN, cycle=0, phase="info", src="node/1", reports=pack_reports([_report(avoid=64)])), "vertex"),
        # the progress rule indexes the distance tables by a report's origin
        (Info(run=RUN, cycle=0, phase="info", src="node/1", reports=pack_reports([_report(origin=64)])), "vertex"),
        (Info(run=RUN, cycle=0, phase="info", src="node/1", reports=pack_reports([_report(pending=64)])), "vertex"),
        (Info(run=RUN, cycle=101, phase="info", src="node/1", reports=b""), "cycle"),
        (Info(run=RUN, cycle=0, phase="info", src="node/1", reports=pack_reports([_report()]) * 33), "length"),
        (
            Candidates(
                run=RUN, cycle=0, phase="candidates", src="node/1",
                sets=[CandidateSet(robot=1, paths=[[1, 99]], payoffs=[0.0])],
            ),
            "vertex",
        ),
        (
            Candidates(
                run=RUN, cycle=0, phase="candidates", src="node/1",
                sets=[CandidateSet(robot=1, paths=[[1] * 65], payoffs=[0.0])],
            ),
            "length",
        ),
        (
            Selection(
                run=RUN, cycle=0, phase="select", src="node/1",
                moves=[SelectedMove(robot=2, vertex=1, target=64)],
            ),
            "vertex",
        ),
        (Selection(run=RUN, cycle=0, phase="select", src="node/1", choices={-1: 0}), "robot"),
        (Selection(run=RUN, cycle=0, phase="select", src="node/1", round=1), None),
        (Selection(run=RUN, cycle=0, phase="select", src="node/1", round=2), "round"),
        (Grants(run=RUN, cycle=0, phase="release", src="node/1", robots=[3], round=1), None),
        (Grants(run=RUN, cycle=0, phase="release", src="node/1", robots=[3], round=2), "round"),
        (Verdicts(run=RUN, cycle=0, phase="check", src="node/1", verdicts={20: True}), "robot"),
        (Grants(run=RUN, cycle=0, phase="accel", src="node/1", robots=[3, 16]), "robot"),
        (Action(run=RUN, cycle=0, phase="action", src="node/1", robot=1, next=64), "vertex"),
        (Tick(run=RUN, cycle=10**9, phase="ctl", src="orchestrator/0"), "cycle"),
        (Tick(run=RUN, cycle=3, phase="ctl", src="orchestrator/0", nodes=[9]), "node"),
        (Tick(run=RUN, cycle=3, phase="ctl", src="orchestrator/0", nodes=[8]), None),
    ],
)  # fmt: skip
def test_bounds_name_the_cause(msg: object, cause: str | None) -> None:
    assert B.violation(msg) == cause


def _d(key: str, msg: object) -> Delivery:
    return Delivery(key, msg, 10)  # type: ignore[arg-type]


def test_the_inbox_door_drops_out_of_bounds_future_and_floods() -> None:
    horizon = Horizon()
    q = ScreenedQueue(inbox_check(0, [1], B), per_sender=3, horizon=horizon)
    key = "ng/r1/n/0/from/1/info"
    bad = Info(
        run=RUN, cycle=0, phase="info", src="node/1", reports=pack_reports([_report(vertex=10**6)])
    )
    q.put(_d(key, bad))
    for c in range(0, 10):
        q.put(_d(key, Info(run=RUN, cycle=c, phase="info", src="node/1", reports=b"")))
    # horizon -1: cycle 0 is the next one; beyond it everything is future
    assert q.qsize() == 1 and q.rejected == {"bound_vertex": 1, "future": 9}
    horizon.advance(5)
    for _ in range(5):
        q.put(_d(key, Info(run=RUN, cycle=6, phase="info", src="node/1", reports=b"")))
    assert q.qsize() == 3 and q.rejected["flood"] == 3  # at most 3 queued per sender
    q.get_nowait()
    q.put(_d(key, Info(run=RUN, cycle=6, phase="info", src="node/1", reports=b"")))
    assert q.qsize() == 3  # taking one makes room for one


def test_the_mailbox_keeps_only_the_current_and_next_cycle() -> None:
    clock = ManualClock()
    q: ScreenedQueue = ScreenedQueue(lambda d: None)
    box = Mailbox(q, clock, per_sender=4)
    key = "ng/r1/n/0/from/1/select"
    for c in range(1, 10_001):
        q.put(_d(key, Selection(run=RUN, cycle=c, phase="select", src="node/1")))
    q.put(_d(key, Selection(run=RUN, cycle=0, phase="select", src="node/1")))
    got = box.collect(0, "select", ["node/1"], Deadline.after(clock, 1.0))
    assert set(got.messages) == {"node/1"} and not got.missed
    assert box.dropped["future"] == 9_999  # cycle 1 is kept, 2..10,000 are not
    got = box.collect(1, "select", ["node/1"], Deadline.after(clock, 1.0))
    assert got.messages["node/1"].cycle == 1
    assert box.dropped["future"] == 9_999


def test_ctl_and_robot_checks() -> None:
    horizon = Horizon()
    ctl = ctl_check(B, horizon)
    assert ctl(_d("ng/r1/ctl/tick", Tick(run=RUN, cycle=7, phase="ctl", src="node/1"))) == "spoofed"
    tick = Tick(run=RUN, cycle=10**9, phase="ctl", src="orchestrator/0")
    assert ctl(_d("ng/r1/ctl/tick", tick)) == "bound_cycle"
    assert horizon.cycle == -1
    assert ctl(_d("ng/r1/ctl/tick", tick.model_copy(update={"cycle": 7}))) is None
    assert horizon.cycle == 7
    rc = robot_check(2, B)
    act = Action(run=RUN, cycle=0, phase="action", src="node/1", robot=2, next=3)
    assert rc(_d("ng/r1/r/2/action/1", act)) is None
    assert rc(_d("ng/r1/r/2/action/4", act)) == "spoofed"  # the key names another writer
    assert rc(_d("ng/r1/r/3/action/1", act)) == "foreign"
    far = act.model_copy(update={"next": 10**6})
    assert rc(_d("ng/r1/r/2/action/1", far)) == "bound_vertex"
    ping = Ping(run=RUN, cycle=0, phase="ping", src="node/3")
    assert rc(_d("ng/r1/n/1/ping", ping)) == "spoofed"
    assert rc(_d("ng/r1/n/3/ping", ping)) is None
