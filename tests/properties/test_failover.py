"""Random node kills, pauses and restarts, and liveliness flaps, with link faults beside them,
never make the planners collide, and the survivors go on (docs/navigate.md "Node failover",
"Liveliness flaps", "Fault simulation").

Each example is a small deployment of the schedule generator (launch/bench/schedules.py) with
one or two node outages and up to two link faults. Its frames go through the independent ``validate_plan()``; every
robot arrives or the run is reported stuck naming exactly those that did not. A failing example
is written out as a config that replays it.
"""

from __future__ import annotations

from typing import Any

from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st
from test_failsafe import HypothesisChooser, arrived, replay_file, run

from netguide.launch.bench.schedules import CYCLES, flaps, link_fault, outage, schedule
from netguide.launch.navigation.simulate import NavResult


def _no_collision_and_every_robot_accounted_for(data: dict[str, Any]) -> NavResult:
    """Run ``data``: the validator sees no collision, and every robot not lost arrives or the
    run is reported stuck naming exactly those that did not (a failure names its replay)."""
    cfg, problem, res, check = run(data, failsafe=True)
    if not check.ok:
        raise AssertionError(f"{check.describe()}; replay: netguide simulate {replay_file(cfg)}")
    short = set(range(len(problem.starts))) - arrived(problem, res) - set(res.lost_robots)
    assert res.stuck or not short, replay_file(cfg)
    assert set(res.stuck_robots) == (short if res.stuck else set()), replay_file(cfg)
    return res


@st.composite
def outages(draw: st.DrawFn) -> dict[str, Any]:
    """A small deployment with one or two node outages, up to two link faults and at most
    one robot fault (a robot killed, or actuation faults)."""
    c = HypothesisChooser(draw)
    data = schedule(c)
    nodes = data["sensors"]["count"]
    faults: list[dict[str, Any]] = []
    for _ in range(c.integer(1, 2)):
        faults += outage(c, nodes, CYCLES)
    faults += [link_fault(c, nodes, CYCLES) for _ in range(c.integer(0, 2))]
    robot = [f for f in data["faults"] if f["kind"] in ("kill", "actuation")][:1]
    return {**data, "faults": faults + robot}


@settings(
    max_examples=80,
    deadline=None,
    suppress_health_check=[HealthCheck.too_slow, HealthCheck.data_too_large],
)
@given(outages())
def test_no_node_outage_makes_robots_meet(data: dict[str, Any]) -> None:
    res = _no_collision_and_every_robot_accounted_for(data)
    failures = (res.faults or {}).get("failures", [])
    assert all(f["adopted"] is None or f["adopted"] > f["died"] for f in failures), failures


@st.composite
def flapping(draw: st.DrawFn) -> dict[str, Any]:
    """A small deployment with one or two liveliness flaps (a node's token missed by some
    observers, or two groups of nodes missing each other's, their messages sometimes cut
    too: a real partition), up to two link faults (partitions among them) and at most one
    node outage."""
    c = HypothesisChooser(draw)
    data = schedule(c, robot=False)
    nodes, robots = data["sensors"]["count"], data["robots"]["count"]
    faults: list[dict[str, Any]] = []
    for _ in range(c.integer(1, 2)):
        faults += flaps(c, nodes, robots, CYCLES)
    faults += [link_fault(c, nodes, CYCLES) for _ in range(c.integer(0, 2))]
    if c.flag():
        faults += outage(c, nodes, CYCLES)
    return {**data, "faults": faults}


@settings(
    max_examples=60,
    deadline=None,
    suppress_health_check=[HealthCheck.too_slow, HealthCheck.data_too_large],
)
@given(flapping())
def test_no_liveliness_flap_makes_robots_meet(data: dict[str, Any]) -> None:
    _no_collision_and_every_robot_accounted_for(data)
