"""Random node kills, pauses and restarts, with link faults beside them, never make the planners
collide, and the survivors go on (docs/navigate.md "Node failover", "Fault simulation").

Each example is a small deployment of :mod:`test_failsafe` with one or two node faults added
to its random link faults. Its frames go through the independent ``validate_plan()``; every
robot arrives or the run is reported stuck naming exactly those that did not. A failing example
is written out as a config that replays it.
"""

from __future__ import annotations

from typing import Any

from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st
from test_failsafe import arrived, link_fault, replay_file, run


@st.composite
def node_faults(draw: st.DrawFn, nodes: int, cycles: int) -> list[dict[str, Any]]:
    """One outage of a node: killed, killed and restarted, or paused for a window."""
    target = f"node/{draw(st.integers(0, nodes - 1))}"
    at = draw(st.integers(0, cycles // 2))
    kind = draw(st.sampled_from(["kill", "restart", "pause"]))
    if kind == "pause":
        return [{"kind": "pause", "target": target, "cycles": [at, at + draw(st.integers(0, 8))]}]
    out: list[dict[str, Any]] = [{"kind": "kill", "target": target, "cycle": at}]
    if kind == "restart":
        out.append({"kind": "restart", "target": target, "cycle": at + draw(st.integers(1, 8))})
    return out


@st.composite
def outages(draw: st.DrawFn) -> dict[str, Any]:
    """A small deployment with one or two node outages and up to two link faults."""
    side = draw(st.integers(6, 8))
    nodes = draw(st.integers(4, 9).filter(lambda n: (side, n) != (6, 7)))
    cycles = 30
    faults: list[dict[str, Any]] = []
    for _ in range(draw(st.integers(1, 2))):
        faults += draw(node_faults(nodes, cycles))
    faults += draw(st.lists(link_fault(nodes, cycles), max_size=2))
    return {
        "seed": draw(st.integers(1, 10_000)),
        "roadmap": {"generator": "grid", "width": side, "height": side, "obstacles": 0.0},
        "sensors": {"count": nodes},
        "robots": {
            "count": draw(st.integers(6, 12)),
            "scenario": "random",
            "on_arrival": draw(st.sampled_from(["stay", "exit"])),
        },
        "planner": {"max_iterations": 8},
        "runtime": {"phase_timeout_ms": 300.0},
        "limits": {"max_cycles": cycles, "stall_cycles": 15},
        "faults": faults,
    }


@settings(
    max_examples=80,
    deadline=None,
    suppress_health_check=[HealthCheck.too_slow, HealthCheck.data_too_large],
)
@given(outages())
def test_no_node_outage_makes_robots_meet(data: dict[str, Any]) -> None:
    cfg, problem, res, check = run(data, failsafe=True)
    if not check.ok:
        raise AssertionError(f"{check.describe()}; replay: netguide simulate {replay_file(cfg)}")
    short = set(range(len(problem.starts))) - arrived(problem, res)
    assert res.stuck or not short, replay_file(cfg)
    assert set(res.stuck_robots) == (short if res.stuck else set()), replay_file(cfg)
    failures = (res.faults or {}).get("failures", [])
    assert all(f["adopted"] is None or f["adopted"] > f["died"] for f in failures), failures
