"""The faults an area patrol under ``netguide run`` takes (launch/missions/area/faults.py) and
the flood figures of its summary; the faults the fence patrol refuses."""

from __future__ import annotations

from typing import Any

import pytest

from netguide.launch.errors import InputError
from netguide.launch.missions.area.faults import flood_figures, patrol_faults
from netguide.runtime.faults import parse_faults


def _split(items: list[dict[str, Any]]) -> Any:
    return patrol_faults(parse_faults(items), nodes=4, robots=3)


def test_link_faults_on_node_links_and_robot_kills_are_taken() -> None:
    got = _split(
        [
            {"kind": "drop", "probability": 0.1},
            {"kind": "delay", "links": "node/1->node/*", "ms": 50, "cycles": [3, 9]},
            {"kind": "duplicate", "links": "*", "probability": 0.2, "phases": ["flood"]},
            {"kind": "reorder", "probability": 0.2},
            {"kind": "garbage", "rate_hz": 10},
            {"kind": "partition", "groups": [["node/0"], ["node/1", "node/2"]], "cycles": [1, 5]},
            {"kind": "kill", "target": "robot/2", "cycle": 40},
        ]
    )
    assert got.kills == [(40, 2)]
    assert [f["kind"] for f in got.links] == [
        "drop",
        "delay",
        "duplicate",
        "reorder",
        "garbage",
        "partition",
    ]
    assert parse_faults(got.links)[1].cycles == (3, 9)  # handed to the nodes as config items


def test_node_kills_and_pauses_are_taken() -> None:
    got = _split(
        [
            {"kind": "kill", "target": "node/1", "cycle": 3},
            {"kind": "pause", "target": "node/2", "cycles": [5, 9]},
            {"kind": "restart", "target": "node/1", "cycle": 8},
        ]
    )
    assert [(f.kind, f.target) for f in got.nodes] == [
        ("kill", "node/1"),
        ("pause", "node/2"),
        ("restart", "node/1"),
    ]
    assert got.kills == [] and got.links == []


@pytest.mark.parametrize(
    ("item", "named"),
    [
        ({"kind": "kill", "target": "node/4", "cycle": 3}, "no node/4"),
        ({"kind": "pause", "target": "robot/1", "cycles": [3, 5]}, "faults[0] (pause)"),
        ({"kind": "restart", "target": "robot/1", "cycle": 3}, "faults[0] (restart)"),
        ({"kind": "kill", "target": "robot/x", "cycle": 3}, "robot/x is not a robot"),
        ({"kind": "kill", "target": "robot/3", "cycle": 3}, "no robot/3"),
        ({"kind": "drop", "links": "robot/*->*", "probability": 0.1}, "no node-to-node link"),
        ({"kind": "drop", "links": "node/9->*", "probability": 0.1}, "no node-to-node link"),
        ({"kind": "drop", "probability": 0.1, "phases": ["info"]}, "phases ['info']"),
        (
            {"kind": "partition", "groups": [["node/0"], ["robot/1"]], "cycles": [1, 5]},
            "robot/1 is not a node",
        ),
        ({"kind": "partition", "groups": [["node/0"], ["node/1"]]}, "needs a 'cycles' window"),
        ({"kind": "drop", "probability": 1.0}, "needs a 'cycles' window"),
        ({"kind": "flap", "target": "node/1", "cycles": [1, 5]}, "faults[0] (flap)"),
    ],
)
def test_a_fault_the_patrol_cannot_apply_is_one_clear_error(
    item: dict[str, Any], named: str
) -> None:
    with pytest.raises(InputError, match="field 'faults'") as err:
        _split([item])
    assert named in str(err.value) and "\n" not in str(err.value)


def test_the_flood_figures_sum_the_nodes_and_report_each_late_flood() -> None:
    counts = {
        "node/0:retransmissions": 3,
        "node/1:retransmissions": 2,
        "node/1:fault_drop": 4,
        "node/2:fault_drop": 1,
        "node/2:fault_partition": 7,
        "node/2:itineraries": 99,
    }
    learned = [("node/1", 0, 0, 5, 5), ("node/2", 0, 0, 5, 8), ("node/3", 0, 0, 5, 4)]
    ticks = [float(t) for t in range(0, 20, 2)]  # cycle c ticks at patrol time 2c
    fig = flood_figures(counts, learned, ticks)
    assert fig["retransmissions"] == 5 and fig["faults"] == {"drop": 5, "partition": 7}
    assert fig["learned"] == 3 and fig["max_lateness_cycles"] == 3
    (late,) = fig["late"]
    assert late["node"] == "node/2" and late["lateness_cycles"] == 3 and late["lateness"] == 6.0


@pytest.mark.parametrize(
    ("item", "named"),
    [
        ({"kind": "flap", "target": "node/1", "cycles": [1, 5]}, "faults[0]: flap"),
        ({"kind": "restart", "target": "robot/1", "cycle": 3}, "faults[0]: restart"),
        ({"kind": "kill", "target": "node/1", "cycle": 3}, "faults[0].target"),
    ],
)
def test_the_fence_patrol_refuses_a_fault_it_has_nothing_for_in_one_line(
    item: dict[str, Any], named: str
) -> None:
    from netguide.launch.missions.fence.deploy import _check_faults

    with pytest.raises(InputError) as err:
        _check_faults(parse_faults([item]), robots=3)
    assert str(err.value).startswith(named) and "\n" not in str(err.value)
