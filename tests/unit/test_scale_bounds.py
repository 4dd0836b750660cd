"""The deployment-size bounds of the start-up (docs/runtime.md "Scale on one host")."""

from __future__ import annotations

from netguide.launch.deploy.scale import (
    LEASE_FREE_CHILDREN,
    READY_TIMEOUT_S,
    lease_ms,
    ready_timeout_s,
)
from netguide.launch.deploy.skeleton import Child, _what
from netguide.runtime.session import DEFAULT_LEASE_MS


def test_small_deployments_keep_the_default_lease() -> None:
    assert lease_ms(0) == DEFAULT_LEASE_MS
    assert lease_ms(LEASE_FREE_CHILDREN) == DEFAULT_LEASE_MS


def test_the_lease_grows_with_the_children_past_the_free_ones() -> None:
    assert lease_ms(LEASE_FREE_CHILDREN + 1) > DEFAULT_LEASE_MS
    assert lease_ms(1000) == 10_000  # the Zenoh default lease at 1,000 children
    assert all(lease_ms(n) <= lease_ms(n + 1) for n in range(0, 3000, 7))


def test_the_readiness_bound_grows_with_the_children() -> None:
    assert ready_timeout_s(0) == READY_TIMEOUT_S
    assert ready_timeout_s(1000) > ready_timeout_s(100) > READY_TIMEOUT_S
    assert ready_timeout_s(-5) == READY_TIMEOUT_S


def test_a_stage_is_named_by_its_roles() -> None:
    def child(name: str) -> Child:
        return Child(name, "x:y", {})

    assert _what([child("node/0"), child("node/1")]) == "nodes"
    assert _what([child("robot/3")]) == "robots"
    assert _what([child("robot/3"), child("node/1")]) == "nodes and robots"
    assert _what([]) == "processes"
