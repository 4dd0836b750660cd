"""The wire codec: round trips of every kind, and malformed input never crashes decode."""

from __future__ import annotations

import contextlib

import msgpack
import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from netguide.runtime.wire import area as am
from netguide.runtime.wire import fence as fm
from netguide.runtime.wire import messages as m

pytestmark = pytest.mark.timeout(60)

ENV = {"run": "r1", "cycle": 3, "phase": "info", "src": "node/2", "seq": 7}

SAMPLES: list[m.Envelope] = [
    m.Ping(**ENV),
    m.Report(**ENV, robot=4, vertex=10, prev=None, goal=20, status="active", start=3),
    m.Report(**ENV, robot=5, vertex=None, prev=None, goal=1, status="queued", queued_since=2),
    m.Action(**ENV, robot=4, next=None),
    m.Action(**ENV, robot=4, next=11, mode="accel"),
    m.Ack(**ENV, robot=4, vertex=11),
    m.Ack(**ENV, robot=4, vertex=None, account={"fault.drop": 2, "dropped.stale": 1}),
    m.Start(**ENV, epoch=12.5, period_ms=200.0),
    m.Tick(**ENV, budget_ms=500.0),
    m.Tick(**ENV, budget_ms=500.0, nodes=[0, 3]),
    m.Query(**ENV, robots=[1, 4]),
    m.Query(**ENV, robots=[2], init=True),
    m.Down(**ENV, nodes=[0, 3]),
    m.Stop(**ENV, reason="done"),
    m.Heartbeat(**ENV, busy_ms=1.5),
    m.Metrics(
        **ENV,
        phase_ms={"info": 1.0, "maxplus": 12.25},
        iterations=17,
        converged=False,
        messages={"info": 3},
        bytes={"info": 300},
        deadline_misses={"maxplus": 1},
        dropped={"schema": 2},
    ),
    m.Info(
        **ENV,
        reports=m.pack_reports([m.RobotReport(robot=1, vertex=2, prev=3, goal=4, status="active")]),
    ),
    m.Candidates(
        **ENV,
        sets=[m.CandidateSet(robot=1, paths=[[2, 3, 4], [2]], payoffs=[96.5, 0.0], lengths=[5, 0])],
    ),
    m.MaxPlus(
        **ENV,
        iteration=4,
        pairs=np.asarray([1, 9, 3], dtype="<i4").tobytes(),
        values=np.asarray([0.0, -1e6, -3.5], dtype="<f8").tobytes(),
        delta=0.25,
        settled=True,
        round=4,
    ),
    m.Selection(
        **ENV,
        choices={1: 0, 9: 2},
        moves=[m.SelectedMove(robot=1, vertex=2, target=3, follow=None, priority=[4, 1])],
    ),
    m.Selection(**ENV, moves=[m.SelectedMove(robot=2, vertex=5, target=None, follow=6)]),
    m.Verdicts(**ENV, verdicts={1: True, 9: False}),
    m.Grants(**ENV, robots=[3, 4]),
    m.Confirm(**ENV, robot=1, source=3, target=None),
    m.State(**ENV, robot=4, vertex=None, prev=10, goal=20, status="done"),
]

# the fence team's kinds (runtime/fence_messages.py)
_GO = fm.DecisionWire(
    barrier=3,
    release=120.5,
    members=[1, 3],
    positions=[0.0, 5.4],
    layout=[1, 2, 3],
    step="back",
    cycle=1,
    end_cycle=4,
)
_LEG = fm.LegWire(
    robot=3,
    cycle=1,
    forward=False,
    start=5.4,
    end=3.6,
    depart=120.5,
    arrive=141.0,
    speed=0.98,
    delay=1.1,
)
_STAY = fm.StayWire(robot=3, position=5.4, since=None, until=120.5)
SAMPLES += [
    fm.FopReady(**ENV, barrier=4, time=99.5, position=3.6, last=_GO, dead=[2]),
    fm.FopGo(**ENV, decision=_GO),
    fm.FopClearRequest(**ENV, step=3, last=_GO),
    fm.FopClear(**ENV, step=3, time=130.25, last=_GO, dead=[2]),
    fm.FopClearAck(**ENV, step=3, via=None),
    fm.FopTrack(
        **ENV,
        robot=3,
        pieces=[fm.PieceWire(index=7, leg=_LEG), fm.PieceWire(index=8, decision=_GO)],
    ),
    fm.FopGate(**ENV, robot=3, decision=_GO),
    fm.FopLog(
        **ENV,
        robot=3,
        state="left",
        total=1,
        pieces=[fm.PieceWire(index=0, stay=_STAY)],
        stats=fm.TeamStats(sent={"ready": 4}, retries={"ready": 1}, latencies_ms=[5.5]),
    ),
    am.PatrolStart(**ENV, ready=[3.0, -1.0]),
    am.PatrolTick(**ENV, time=12.5),
    am.PatrolTick(**ENV, time=13.5, down=[2], gone=[1]),
    am.PatrolHistory(
        **ENV,
        node=2,
        ready=[3.0, 4.0],
        disturbances=[am.Disturbance(what="loss", order=4, time=9.0, robot=1)],
        prev=12.5,
    ),
    am.PatrolReady(**ENV),
    am.Itinerary(**ENV, robot=1, times=[12.5, 13.0], vertices=[4, 5]),
    am.PatrolState(**ENV, robot=1, vertex=5, times=[13.0], vertices=[5], refused=0),
    am.Flood(
        **ENV,
        origin=2,
        disturbance=am.Disturbance(what="loss", order=4, time=9.0, robot=1),
        detected=3,
    ),
    am.Echo(**ENV, origin=2, order=4),
    am.FloodAck(**ENV, what="echo", origin=2, order=4),
    am.PatrolMetrics(**ENV, end_time=80.0, counts={"itineraries": 2}, learned=[[2, 4, 3, 5]]),
]


def test_every_kind_has_a_sample() -> None:
    assert {s.kind for s in SAMPLES} == set(m.KINDS)


@pytest.mark.parametrize("msg", SAMPLES, ids=lambda s: s.kind)
def test_round_trip(msg: m.Envelope) -> None:
    data = m.encode(msg)
    back = m.decode(data)
    assert back == msg
    assert type(back) is type(msg)
    assert back.v == m.SCHEMA_VERSION


def test_wire_layout_is_a_map_of_field_names() -> None:
    raw = msgpack.unpackb(m.encode(SAMPLES[1]), strict_map_key=False)
    assert raw["kind"] == "report"
    assert {"v", "run", "cycle", "phase", "src", "seq", "robot", "vertex", "prev", "goal"} <= set(
        raw
    )


@st.composite
def reports(draw: st.DrawFn) -> m.Report:
    return m.Report(
        run=draw(st.from_regex(r"[a-z0-9]{1,8}", fullmatch=True)),
        cycle=draw(st.integers(0, 10**6)),
        phase="report",
        src=f"robot/{draw(st.integers(0, 999))}",
        seq=draw(st.integers(0, 2**40)),
        robot=draw(st.integers(0, 10**4)),
        vertex=draw(st.none() | st.integers(0, 10**5)),
        prev=draw(st.none() | st.integers(0, 10**5)),
        goal=draw(st.integers(0, 10**5)),
        status=draw(st.sampled_from(["queued", "active", "done"])),
    )


@given(reports())
@settings(max_examples=50, deadline=None)
def test_report_round_trip_property(msg: m.Report) -> None:
    assert m.decode(m.encode(msg)) == msg


@given(
    st.lists(st.floats(allow_nan=False, allow_infinity=False, width=64), min_size=1, max_size=20)
)
@settings(max_examples=50, deadline=None)
def test_maxplus_values_round_trip_exactly(values: list[float]) -> None:
    packed = np.asarray(values, dtype="<f8").tobytes()
    msg = m.MaxPlus(
        **ENV,
        iteration=1,
        pairs=np.asarray([1, 2, len(values)], dtype="<i4").tobytes(),
        values=packed,
    )
    back = m.decode(m.encode(msg))
    assert isinstance(back, m.MaxPlus) and back.values == packed
    assert np.frombuffer(back.values, dtype="<f8").tolist() == values


def _info_raw(reports: object) -> bytes:
    base = {"kind": "info", "v": m.SCHEMA_VERSION, **ENV, "reports": reports}
    return msgpack.packb(base, use_bin_type=True)


@given(
    st.lists(
        st.builds(
            m.RobotReport,
            robot=st.integers(0, 2**31 - 1),
            vertex=st.none() | st.integers(0, 2**31 - 1),
            prev=st.none() | st.integers(0, 2**31 - 1),
            goal=st.integers(0, 2**31 - 1),
            status=st.sampled_from(m.STATUSES),
            start=st.none() | st.integers(0, 2**31 - 1),
            queued_since=st.integers(0, 2**31 - 1),
            waited=st.integers(0, 2**31 - 1),
            pending=st.none() | st.integers(0, 2**31 - 1),
            away=st.integers(0, 2**31 - 1),
            origin=st.none() | st.integers(0, 2**31 - 1),
            avoid=st.none() | st.integers(0, 2**31 - 1),
        ),
        max_size=20,
    )
)
@settings(max_examples=50, deadline=None)
def test_info_reports_round_trip_exactly(entries: list[m.RobotReport]) -> None:
    msg = m.Info(**ENV, reports=m.pack_reports(entries))
    back = m.decode(m.encode(msg))
    assert isinstance(back, m.Info) and back == msg
    rows = back.rows()
    assert rows.shape == (len(entries), len(m.REPORT_COLUMNS))
    assert [m.report_row(e) for e in entries] == [tuple(r) for r in rows.tolist()]


def _row(**kw: int) -> tuple[int, ...]:
    base = {c: 0 for c in m.REPORT_COLUMNS}
    base.update(kw)
    return tuple(base[c] for c in m.REPORT_COLUMNS)


@pytest.mark.parametrize(
    "reports",
    [
        m.pack_rows([_row()])[:-1],  # not whole rows
        m.pack_rows([_row(robot=-1)]),
        m.pack_rows([_row(goal=-1)]),  # no goal
        m.pack_rows([_row(waited=-1)]),
        m.pack_rows([_row(status=-1)]),
        m.pack_rows([_row(status=len(m.STATUSES))]),  # no such status
        m.pack_rows([_row(vertex=-2)]),  # -1 is None, below it nothing
        [m.report_row(m.RobotReport(robot=1, vertex=2, prev=None, goal=3, status="active"))],
        b"\0" * (m.REPORT_BYTES * (m.MAX_INFO_REPORTS + 1)),  # too many reports
    ],
)
def test_malformed_info_reports_are_schema_errors(reports: object) -> None:
    with pytest.raises(m.DecodeError) as info:
        m.decode(_info_raw(reports))
    assert info.value.cause == "schema"


def _maxplus_raw(pairs: object, values: object) -> bytes:
    base = {
        "kind": "maxplus",
        "v": m.SCHEMA_VERSION,
        **ENV,
        "iteration": 1,
        "pairs": pairs,
        "values": values,
    }
    return msgpack.packb(base, use_bin_type=True)


def _i32(*xs: int) -> bytes:
    return np.asarray(xs, dtype="<i4").tobytes()


def _f64(*xs: float) -> bytes:
    return np.asarray(xs, dtype="<f8").tobytes()


@pytest.mark.parametrize(
    ("pairs", "values"),
    [
        (_i32(1, 2, 2)[:-1], _f64(0.0, 1.0)),  # not whole triplets
        (_i32(1, 2, 3), _f64(0.0, 1.0)),  # widths want more values
        (_i32(1, 2, 1), _f64(0.0, 1.0)),  # and fewer
        (_i32(1, 2, 2), _f64(0.0, 1.0)[:-3]),  # not whole floats
        (_i32(-1, 2, 2), _f64(0.0, 1.0)),  # negative robot id
        (_i32(1, 2, -2), b""),  # negative width
        (_i32(1, 2, 2, 3, 4, -2), b""),  # widths adding up to zero, one negative
        (_i32(1, 2, 2), _f64(0.0, float("nan"))),
        (_i32(1, 2, 2), _f64(float("inf"), 1.0)),
        (_i32(1, 2, 2), _f64(0.0, float("-inf"))),
        ([1, 2, 2], _f64(0.0, 1.0)),  # not bin
        (_i32(1, 2, 2), [0.0, 1.0]),
        (_i32(1, 2, 1 << 30), b""),  # too wide
        (b"\0" * (12 * (m.MAX_MAXPLUS_PAIRS + 1)), b""),  # too many messages
    ],
)
def test_malformed_maxplus_is_a_schema_error(pairs: object, values: object) -> None:
    with pytest.raises(m.DecodeError) as err:
        m.decode(_maxplus_raw(pairs, values))
    assert err.value.cause == "schema"


def test_well_formed_maxplus_decodes() -> None:
    msg = m.decode(_maxplus_raw(_i32(1, 2, 2, 3, 4, 0, 5, 6, 1), _f64(0.0, -0.0, 2.5)))
    assert isinstance(msg, m.MaxPlus) and msg.values == _f64(0.0, -0.0, 2.5)
    empty = m.decode(_maxplus_raw(b"", b""))
    assert isinstance(empty, m.MaxPlus) and empty.pairs == b""


@given(st.binary(max_size=200))
@settings(max_examples=300, deadline=None)
def test_random_bytes_raise_only_decode_error(data: bytes) -> None:
    try:
        m.decode(data)
    except m.DecodeError as err:
        assert err.cause in ("msgpack", "schema", "kind", "version")


@given(
    st.dictionaries(
        st.sampled_from(["kind", "v", "run", "cycle", "phase", "src", "seq", "robot", "x"]),
        st.none()
        | st.integers(-(2**63), 2**64 - 1)
        | st.text(max_size=5)
        | st.floats()
        | st.lists(st.integers(-(2**63), 2**63)),
    )
)
@settings(max_examples=300, deadline=None)
def test_random_maps_raise_only_decode_error(obj: dict) -> None:
    with contextlib.suppress(m.DecodeError):
        m.decode(msgpack.packb(obj))


def _raw(**over: object) -> bytes:
    base = {"kind": "action", "v": m.SCHEMA_VERSION, **ENV, "robot": 1, "next": 2}
    base.update(over)
    return msgpack.packb(base)


@pytest.mark.parametrize(
    ("payload", "cause"),
    [
        (b"\xc1", "msgpack"),
        (b"", "msgpack"),
        (msgpack.packb([1, 2]), "schema"),
        (_raw(kind="teleport"), "kind"),
        (_raw(kind=None), "kind"),
        (_raw(v=99), "version"),
        (_raw(robot="1"), "schema"),  # strict: no coercion
        (_raw(robot=True), "schema"),
        (_raw(cycle=-1), "schema"),
        (_raw(src="node3"), "schema"),
        (_raw(phase="a/b"), "schema"),
        (_raw(extra=1), "schema"),
        (_raw(next=1.5), "schema"),
        (
            msgpack.packb(
                {
                    "kind": "maxplus",
                    "v": m.SCHEMA_VERSION,
                    **ENV,
                    "iteration": 0,
                    "edges": [{"from_robot": 1, "to_robot": 2, "values": [float("nan")]}],
                }
            ),
            "schema",
        ),
        (
            msgpack.packb(
                {
                    "kind": "candidates",
                    "v": m.SCHEMA_VERSION,
                    **ENV,
                    "sets": [{"robot": 1, "paths": [[1]], "payoffs": [1.0, 2.0]}],
                }
            ),
            "schema",
        ),
        (m.encode(SAMPLES[3])[:-2], "msgpack"),
    ],
)
def test_malformed_payloads(payload: bytes, cause: str) -> None:
    with pytest.raises(m.DecodeError) as info:
        m.decode(payload)
    assert info.value.cause == cause


def test_oversized_payload_is_refused_unread() -> None:
    big = m.Info(
        **ENV,
        reports=m.pack_reports(
            [
                m.RobotReport(robot=i, vertex=i, prev=None, goal=i, status="active")
                for i in range(2000)
            ]
        ),
    )
    data = m.encode(big)
    with pytest.raises(m.DecodeError) as info:
        m.decode(data, max_bytes=len(data) - 1)
    assert info.value.cause == "oversized"
    assert m.decode(data, max_bytes=len(data)) == big


def test_factory_fills_envelope_and_counts() -> None:
    make = m.MessageFactory("r9", "robot/3")
    a = make(m.Ping, cycle=1, phase="ping")
    b = make(m.Ack, cycle=1, phase="ack", robot=3, vertex=None)
    assert (a.run, a.src, a.seq, b.seq) == ("r9", "robot/3", 0, 1)


def test_register_refuses_duplicates() -> None:
    with pytest.raises(TypeError):
        m.register(m.Ping)
