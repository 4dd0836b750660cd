"""Converters between the planner's values and the wire: exact round trips through the codec
(floats bit for bit), every field of the domain types carried, and the screened inbox."""

from __future__ import annotations

import dataclasses
import random

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from netguide.nodes import protocol as p
from netguide.nodes import wire as convert
from netguide.runtime.keys import Keys
from netguide.runtime.screen import ScreenedQueue, inbox_check, report_check
from netguide.runtime.transport import InMemoryBus
from netguide.runtime.wire import messages as m

pytestmark = pytest.mark.timeout(60)

MAKE = m.MessageFactory("r1", "node/2")
finite = st.floats(allow_nan=False, allow_infinity=False, width=64)


def wire(msg: m.Envelope | m.Prepared) -> m.Envelope:
    return m.decode(m.encode(msg))


def test_every_report_field_travels() -> None:
    r = p.Report(
        robot=4,
        vertex=None,
        prev=7,
        goal=9,
        start=3,
        status=p.Status.QUEUED,
        queued_since=2,
        waited=5,
        away=6,
        origin=1,
        avoid=8,
    )
    back = convert.report_value(wire(convert.report_wire(r, MAKE, 1)))  # type: ignore[arg-type]
    assert back == r
    info = convert.info_value(wire(convert.info_wire([r, r], MAKE, 1)))  # type: ignore[arg-type]
    assert info == (r, r)
    # a field added to the domain type must be added to the wire too
    assert {f.name for f in dataclasses.fields(p.Report)} <= set(m.RobotReport.model_fields)
    assert {f.name for f in dataclasses.fields(p.Report)} == set(m.REPORT_COLUMNS)


optional = st.none() | st.integers(0, 2**31 - 1)
count = st.integers(0, 2**31 - 1)


@given(
    st.lists(
        st.builds(
            p.Report,
            robot=count,
            vertex=optional,
            prev=optional,
            goal=count,
            start=count,
            status=st.sampled_from(list(p.Status)),
            queued_since=count,
            waited=count,
            pending=optional,
            away=count,
            origin=optional,
            avoid=optional,
        ),
        max_size=12,
    )
)
@settings(max_examples=60, deadline=None)
def test_info_round_trips_exactly(reports: list[p.Report]) -> None:
    # twice: the second time every row comes from the packed and the decoded reports kept
    for _ in range(2):
        back = convert.info_value(wire(convert.info_wire(reports, MAKE, 1)))  # type: ignore[arg-type]
        assert back == tuple(reports)


def test_an_info_report_without_a_start_is_refused() -> None:
    row = m.report_row(m.RobotReport(robot=1, vertex=2, prev=None, goal=3, status="active"))
    msg = m.Info(run="r1", cycle=1, phase="info", src="node/2", reports=m.pack_rows([row]))
    with pytest.raises(ValueError, match="no start vertex"):
        convert.info_value(msg)


@given(
    st.lists(
        st.tuples(st.lists(st.integers(0, 500), min_size=1, max_size=4), finite),
        min_size=1,
        max_size=6,
    )
)
@settings(max_examples=50, deadline=None)
def test_candidates_round_trip_exactly(items: list[tuple[list[int], float]]) -> None:
    cs = p.CandidateSet(
        robot=3,
        candidates=tuple(p.Candidate(tuple(path), len(path) - 1, f) for path, f in items),
    )
    back = convert.candidates_value(wire(convert.candidates_wire([cs], MAKE, 2)))  # type: ignore[arg-type]
    assert back == (cs,)


@given(
    st.dictionaries(
        st.tuples(st.integers(0, 50), st.integers(0, 50)),
        st.lists(finite, min_size=1, max_size=12).map(tuple),
        max_size=8,
    ),
    st.floats(min_value=0, allow_nan=False, allow_infinity=False),
    st.booleans(),
    st.booleans(),
)
@settings(max_examples=80, deadline=None)
def test_maxplus_batches_round_trip_bit_for_bit(
    msgs: dict[tuple[int, int], tuple[float, ...]], delta: float, done: bool, settled: bool
) -> None:
    b = p.MaxPlusBatch.pack(7, msgs, delta, done, settled=settled)
    prepared = convert.maxplus_wire(b, MAKE, 4, 7)
    msg = wire(prepared)
    assert isinstance(msg, m.MaxPlus) and msg.round == 7 and msg.cycle == 4
    back = convert.maxplus_value(msg)
    assert back == b
    got = back.messages()
    assert list(got) == list(msgs)
    for k, vals in msgs.items():  # bit for bit, signed zeros included
        assert [x.hex() for x in got[k]] == [x.hex() for x in vals]


def test_prepared_maxplus_is_what_the_model_would_encode() -> None:
    b = p.MaxPlusBatch.pack(2, {(1, 9): (0.0, -1e6, 0.25)}, delta=0.5, done=False)
    prepared = convert.maxplus_wire(b, m.MessageFactory("r1", "node/2"), 3, 2)
    model = m.MaxPlus(
        run="r1",
        cycle=3,
        phase="maxplus",
        src="node/2",
        seq=0,
        iteration=2,
        round=2,
        pairs=np.asarray([1, 9, 3], dtype="<i4").tobytes(),
        values=np.asarray([0.0, -1e6, 0.25], dtype="<f8").tobytes(),
        delta=0.5,
    )
    assert m.decode(prepared.payload) == model


def test_selection_verdicts_grants_actions_round_trip() -> None:
    sels = (
        p.Selection(robot=1, vertex=4, target=5, follow=None, priority=(12, -1)),
        p.Selection(robot=2, vertex=6, target=None, follow=7, priority=(3, -2)),
    )
    assert convert.selection_value(wire(convert.selection_wire(sels, MAKE, 0))) == sels  # type: ignore[arg-type]
    vd = {1: True, 2: False}
    assert convert.phase_value("check", wire(convert.phase_wire("check", vd, MAKE, 0))) == vd
    g = (4, 8)
    assert convert.phase_value("accel", wire(convert.phase_wire("accel", g, MAKE, 0))) == g
    for a in (
        p.Action(3, 5, "move"),
        p.Action(3, None, "stay"),
        p.Action(3, 2, "enter"),
        p.Action(3, 5, "move", avoid=9),
    ):
        assert convert.action_value(wire(convert.action_wire(a, MAKE, 1))) == a  # type: ignore[arg-type]


def test_a_message_of_the_wrong_kind_for_its_phase_is_refused() -> None:
    msg = wire(convert.phase_wire("accel", (1,), MAKE, 0))
    with pytest.raises(ValueError):
        convert.phase_value("check", msg)


def test_the_inbox_screen_drops_and_counts_strangers_and_liars() -> None:
    bus = InMemoryBus()
    keys = Keys("r1")
    me = bus.transport("node/1", "r1")
    inbox = ScreenedQueue(inbox_check(1, [2, 3]))
    me.subscribe(keys.inbox_expr(1), inbox)
    reports = ScreenedQueue(report_check(1))
    me.subscribe(keys.report_expr(1), reports)
    other = bus.transport("x/0", "r1")
    for src in (2, 5):  # a neighbour, then a stranger
        make = m.MessageFactory("r1", f"node/{src}")
        other.publish(
            keys.inbox(1, src, "accel"), make(m.Grants, cycle=0, phase="accel", robots=[])
        )
    liar = m.MessageFactory("r1", "node/5")
    other.publish(keys.inbox(1, 3, "accel"), liar(m.Grants, cycle=0, phase="accel", robots=[]))
    wrong_phase = m.MessageFactory("r1", "node/3")
    other.publish(
        keys.inbox(1, 3, "check"), wrong_phase(m.Grants, cycle=0, phase="accel", robots=[])
    )
    rep = m.MessageFactory("r1", "robot/8")
    fields = {"vertex": 1, "prev": None, "goal": 2, "status": "active", "start": 1}
    other.publish(keys.report(1, 8), rep(m.Report, cycle=0, phase="report", robot=8, **fields))
    other.publish(keys.report(1, 9), rep(m.Report, cycle=0, phase="report", robot=9, **fields))
    assert inbox.qsize() == 1 and inbox.get_nowait().msg.src == "node/2"
    assert inbox.rejected_snapshot() == {"non_neighbour": 1, "spoofed": 2}
    assert reports.qsize() == 1 and reports.rejected_snapshot() == {"spoofed": 1}


def test_a_report_that_teleports_is_implausible() -> None:
    from netguide.runtime.screen import Whereabouts

    succ = [(1,), (0, 2), (1, 3), (2,)]  # a path 0 - 1 - 2 - 3
    w = Whereabouts(succ)
    assert w.plausible(7, 0, 3)  # new here: nothing to compare with
    w.saw(7, 0, 1)
    assert w.plausible(7, 1, 1) and w.plausible(7, 1, 2) and w.plausible(7, 1, 0)
    assert not w.plausible(7, 1, 3)  # two edges away in one cycle
    assert w.plausible(7, 2, 3)  # no report in cycle 1: no history to hold it to
    assert w.plausible(7, 1, None)  # left the roadmap


def test_malformed_maxplus_is_dropped_and_counted_on_receipt() -> None:
    """A max-plus payload whose packed fields do not add up, or carry a non-finite value, never
    reaches the inbox (nor crashes the receiver): the transport counts it under ``schema``."""
    bus = InMemoryBus()
    keys = Keys("r1")
    me = bus.transport("node/1", "r1")
    inbox = ScreenedQueue(inbox_check(1, [2]))
    me.subscribe(keys.inbox_expr(1), inbox)
    other = bus.transport("node/2", "r1")
    key = keys.inbox(1, 2, "maxplus")
    make = m.MessageFactory("r1", "node/2")
    good = p.MaxPlusBatch.pack(1, {(4, 5): (0.0, -2.5)}, delta=0.1, done=False)
    bad = [
        dataclasses.replace(good, pairs=good.pairs[:-4]),  # not whole triplets
        dataclasses.replace(good, values=good.values[:8]),  # widths want 16 bytes
        dataclasses.replace(good, values=np.asarray([0.0, np.nan]).tobytes()),
        dataclasses.replace(good, values=np.asarray([np.inf, 0.0]).tobytes()),
    ]
    for b in [*bad, good]:
        other.publish_bytes(key, convert.maxplus_wire(b, make, 0, 1).payload)
    assert me.stats.snapshot()["dropped"] == {"schema": len(bad)}
    assert inbox.qsize() == 1
    msg = inbox.get_nowait().msg
    assert isinstance(msg, m.MaxPlus)
    assert convert.maxplus_value(msg) == good


@given(
    st.lists(
        st.tuples(st.integers(0, 2**31 - 1), st.integers(0, 2**31 - 1), st.integers(0, 40)),
        max_size=10,
        unique_by=lambda t: t[:2],
    ),
    st.randoms(use_true_random=False),
)
@settings(max_examples=50, deadline=None)
def test_packed_batch_helpers_invert_each_other(
    shape: list[tuple[int, int, int]], rnd: random.Random
) -> None:
    msgs = {(i, j): tuple(rnd.uniform(-1e6, 1e6) for _ in range(w)) for i, j, w in shape}
    b = p.MaxPlusBatch.pack(3, msgs, delta=0.0, done=True)
    assert len(b.pairs) == p.PAIR_BYTES * len(msgs)
    assert b.triplets().tolist() == [[i, j, len(v)] for (i, j), v in msgs.items()]
    assert b.messages() == msgs
    with pytest.raises(ValueError):
        dataclasses.replace(b, values=b.values + b"\0" * 8).messages()


def test_a_prepared_copy_is_the_same_message_with_a_seq_of_its_own() -> None:
    """The node-to-node phases go out prepared (no model built); their copies (navigate.md
    "Repeated messages") decode to the first message but for ``seq``."""
    sels = (p.Selection(robot=3, vertex=4, target=5, follow=None, priority=(7, -3)),)
    make = m.MessageFactory("r1", "node/2")
    first = convert.selection_wire(sels, make, 6, 2)
    copy = make.again(first)
    a, b = wire(first), wire(copy)
    assert isinstance(copy, m.Prepared) and copy.seq == b.seq != a.seq == first.seq
    assert a.model_dump(exclude={"seq"}) == b.model_dump(exclude={"seq"})
    assert convert.selection_value(b) == sels  # type: ignore[arg-type]
