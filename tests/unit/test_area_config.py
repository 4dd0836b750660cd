"""The typed ``area_patrol`` section (launch/config/area.py): keys, defaults, bounds and the
one-line errors of a bad value."""

from __future__ import annotations

import pytest

from netguide.launch.config.area import AreaPatrolConfig, parse_offset
from netguide.launch.config.model import load_config
from netguide.launch.errors import InputError

KEYS = [
    "map",
    "grid",
    "costs",
    "offset",
    "component",
    "exact",
    "time_limit",
    "bw",
    "laps",
    "robots",
    "events",
    "generate_events",
    "losses",
    "tick",
]


def test_the_section_dumps_every_key_with_its_default_and_nothing_else() -> None:
    dumped = AreaPatrolConfig().model_dump(mode="json")
    assert list(dumped) == KEYS
    assert dumped["robots"] == {"count": 4, "positions": None}
    assert dumped["offset"] == "auto" and dumped["component"] == "error"


def test_the_config_holds_the_typed_section() -> None:
    cfg = load_config(None, ["mission=area-patrol", "area_patrol.grid={width: 4, height: 6}"])
    assert isinstance(cfg.area_patrol, AreaPatrolConfig)
    assert cfg.area_patrol.grid is not None and cfg.area_patrol.grid.height == 6


@pytest.mark.parametrize(
    ("setting", "line"),
    [
        (
            "area_patrol.seed=3",
            "field 'area_patrol.seed': not allowed here; set the top-level 'seed'",
        ),
        ("area_patrol.mission=x", "field 'area_patrol.mission': not allowed here"),
        ("area_patrol.robts=3", "field 'area_patrol.robts': unknown key"),
        ("area_patrol.offset=2,0", "field 'area_patrol.offset': '2,0': x and y must be 0 or 1"),
        ("area_patrol.component=all", "field 'area_patrol.component': Input should be"),
        ("area_patrol.bw=0", "field 'area_patrol.bw': Input should be greater than 0"),
    ],
)
def test_a_bad_value_is_one_line_naming_the_field(setting: str, line: str) -> None:
    with pytest.raises(InputError) as err:
        load_config(
            None, ["mission=area-patrol", "area_patrol.grid={width: 4, height: 4}", setting]
        )
    assert line in str(err.value) and "\n" not in str(err.value)


def test_offsets() -> None:
    assert parse_offset("auto") == "auto" and parse_offset("1,0") == (1, 0)
    with pytest.raises(ValueError, match="is not 'auto'"):
        parse_offset("x")
