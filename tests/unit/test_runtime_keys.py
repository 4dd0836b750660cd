"""The key scheme: building, parsing, links, and key-expression matching."""

from __future__ import annotations

import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from netguide.runtime.keys import Keys, KeySchemeError, link_of, parse_key, proc_name, split_proc
from netguide.runtime.transport import key_expr_intersects

pytestmark = pytest.mark.timeout(60)

K = Keys("run-7")


def test_keys_follow_the_scheme() -> None:
    assert K.inbox(4, 3, "maxplus") == "ng/run-7/n/4/from/3/maxplus"
    assert K.ping(4) == "ng/run-7/n/4/ping"
    assert K.report(4, 12) == "ng/run-7/n/4/report/12"
    assert K.action(12, 3) == "ng/run-7/r/12/action/3"
    assert K.state(12) == "ng/run-7/r/12/state"
    assert K.ctl("tick") == "ng/run-7/ctl/tick"
    assert K.metrics("node/4") == "ng/run-7/metrics/node.4"
    assert K.alive("robot", 12) == "@ng/run-7/alive/robot/12"


@pytest.mark.parametrize(
    ("key", "kind", "fields"),
    [
        (K.inbox(4, 3, "info"), "inbox", {"node": "4", "peer": "3", "name": "info"}),
        (K.ping(4), "ping", {"node": "4"}),
        (K.report(4, 12), "report", {"node": "4", "robot": "12"}),
        (K.action(12, 3), "action", {"robot": "12", "node": "3"}),
        (K.state(12), "state", {"robot": "12"}),
        (K.ctl("stop"), "ctl", {"name": "stop"}),
        (K.metrics("robot/5"), "metrics", {"name": "robot/5"}),
        (K.alive("node", 2), "alive", {"name": "node/2"}),
    ],
)
def test_parse_inverts_build(key: str, kind: str, fields: dict[str, str]) -> None:
    p = parse_key(key)
    assert p.kind == kind and p.run == "run-7"
    for k, v in fields.items():
        assert getattr(p, k) == v


@given(st.integers(0, 10**6), st.integers(0, 10**6), st.from_regex(r"[a-z_]{1,12}", fullmatch=True))
@settings(max_examples=100, deadline=None)
def test_inbox_round_trip_property(dst: int, src: int, phase: str) -> None:
    p = parse_key(K.inbox(dst, src, phase))
    assert (p.node, p.peer, p.name) == (str(dst), str(src), phase)


@pytest.mark.parametrize("bad", ["a/b", "*", "**", "", "x y", "$*", True])
def test_bad_chunks_are_refused(bad: object) -> None:
    with pytest.raises(KeySchemeError):
        K.ping(bad)  # type: ignore[arg-type]
    if isinstance(bad, str):
        with pytest.raises(KeySchemeError):
            Keys(bad)


@pytest.mark.parametrize(
    "key",
    [
        "ng/run-7",
        "ng/run-7/n/4",
        "ng/run-7/n/4/from/3",
        "ng/run-7/n/*/ping",
        "xx/run-7/n/4/ping",
        "ng/run-7/r/1/teleport",
        "ng/run-7/metrics/node",
        "@ng/run-7/alive/node",
        "ng//n/4/ping",
    ],
)
def test_parse_refuses_foreign_keys(key: str) -> None:
    with pytest.raises(KeySchemeError):
        parse_key(key)


def test_proc_names() -> None:
    assert proc_name("node", 3) == "node/3"
    assert split_proc("robot/12") == ("robot", "12")
    with pytest.raises(KeySchemeError):
        split_proc("robot")


def test_link_of_names_the_destination() -> None:
    assert link_of(K.inbox(4, 3, "info")) == "node/4"
    assert link_of(K.report(4, 12)) == "node/4"
    assert link_of(K.action(12, 3)) == "robot/12"
    assert link_of(K.ping(4)) == "*"
    assert link_of(K.ctl("tick")) == "*"
    assert link_of(K.metrics("node/1")) == "orchestrator/*"


def test_expressions_match_only_what_they_should() -> None:
    inbox = K.inbox_expr(4)
    assert key_expr_intersects(inbox, K.inbox(4, 3, "info"))
    assert not key_expr_intersects(inbox, K.inbox(5, 3, "info"))
    assert not key_expr_intersects(inbox, K.report(4, 1))
    assert key_expr_intersects(K.inbox_expr(4, src=3), K.inbox(4, 3, "select"))
    assert not key_expr_intersects(K.inbox_expr(4, src=3), K.inbox(4, 2, "select"))
    assert key_expr_intersects(K.report_expr(4), K.report(4, 9))
    assert key_expr_intersects(K.ctl_expr(), K.ctl("tick"))
    assert key_expr_intersects(K.everything_expr(), K.state(1))
    assert not key_expr_intersects(K.everything_expr(), K.alive("node", 1))
    assert not key_expr_intersects(Keys("other").everything_expr(), K.state(1))
    assert key_expr_intersects(K.alive_expr(), K.alive("node", 1))
    assert key_expr_intersects(K.alive_expr("node"), K.alive("node", 1))
    assert not key_expr_intersects(K.alive_expr("robot"), K.alive("node", 1))


@pytest.mark.parametrize(
    ("a", "b", "expected"),
    [
        ("a/b/c", "a/b/c", True),
        ("a/*/c", "a/b/c", True),
        ("a/*", "a/b/c", False),
        ("a/**", "a", True),
        ("a/**", "a/b/c", True),
        ("**", "a/b", True),
        ("a/**/c", "a/c", True),
        ("a/**/c", "a/x/y/c", True),
        ("a/**/c", "a/x/y/d", False),
        ("a/*/**", "a", False),
        ("**/c", "a/b/c", True),
        ("*/b", "**/b", True),
        ("**", "@a/b", False),
        ("*/b", "@a/b", False),
        ("@a/**", "@a/b", True),
        ("a/*", "a/*", True),
        ("a/*/c", "a/**/d", False),
    ],
)
def test_key_expr_intersects(a: str, b: str, expected: bool) -> None:
    assert key_expr_intersects(a, b) is expected
    assert key_expr_intersects(b, a) is expected


def test_unsupported_expressions_are_refused() -> None:
    with pytest.raises(ValueError):
        key_expr_intersects("a/b*", "a/bc")
    with pytest.raises(ValueError):
        key_expr_intersects("a//b", "a/b")


def test_peer_keys_between_robots() -> None:
    key = K.peer(4, 2, "ready")
    assert key == "ng/run-7/r/4/from/2/ready"
    p = parse_key(key)
    assert (p.kind, p.robot, p.peer, p.name) == ("peer", "4", "2", "ready")
    assert link_of(key) == "robot/4"
    assert parse_key(K.state(4)).kind == "state"


def test_token_of_names_the_process_of_a_liveliness_key() -> None:
    from netguide.runtime.keys import token_of

    assert token_of(K.alive("robot", 4), "robot") == 4
    assert token_of(K.alive("node", 4), "robot") is None
    assert token_of(K.alive("robot", "x"), "robot") is None
    assert token_of("not/a/key", "robot") is None
