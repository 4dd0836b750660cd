"""The ``planner`` config section and the planner's parameters are one definition."""

import dataclasses
import typing

import pytest

from netguide.launch.config.model import Config, load_config
from netguide.launch.config.navigate import PlannerConfig
from netguide.launch.errors import InputError
from netguide.launch.navigation.simulate import planner_params
from netguide.nodes.params import KNOB, PlannerParams

HINTS = typing.get_type_hints(PlannerParams)
PARAMS = dataclasses.fields(PlannerParams)


def _model_field(model: type, dotted: str):
    *sections, name = dotted.split(".")
    for sec in sections:
        model = model.model_fields[sec].annotation
    return model.model_fields[name]


def test_every_planner_key_is_a_parameter_with_its_type_and_default():
    planner_keys = [f.name for f in PARAMS if f.metadata[KNOB].key is None]
    assert list(PlannerConfig.model_fields) == planner_keys
    for f in PARAMS:
        if f.metadata[KNOB].key is not None:
            continue
        mf = PlannerConfig.model_fields[f.name]
        assert mf.annotation == HINTS[f.name], f.name
        assert mf.default == f.default, f.name
        assert mf.description == (f.metadata[KNOB].doc or None), f.name


def test_parameters_read_from_other_keys_have_their_type():
    keyed = [f for f in PARAMS if f.metadata[KNOB].key is not None]
    assert {f.name: f.metadata[KNOB].key for f in keyed} == {
        "on_arrival": "robots.on_arrival",
        "seed": "seed",
    }
    for f in keyed:
        assert _model_field(Config, f.metadata[KNOB].key).annotation == HINTS[f.name]


def test_the_literal_types_are_kept():
    assert typing.get_args(HINTS["kind"]) == ("maxplus", "prioritized", "coupled")
    assert typing.get_args(HINTS["stay_payoff"]) == ("zero", "wait")
    assert typing.get_args(HINTS["on_arrival"]) == ("exit", "stay")


def test_the_config_becomes_the_parameters():
    cfg = load_config(
        overrides=["planner.horizon=5", "planner.stay_payoff=wait", "robots.on_arrival=stay"],
        seed=7,
    )
    params = planner_params(cfg)
    assert params == dataclasses.replace(
        PlannerParams(), horizon=5, stay_payoff="wait", on_arrival="stay", seed=7
    )
    assert planner_params(load_config()) == PlannerParams(seed=1)


@pytest.mark.parametrize(
    ("override", "message"),
    [
        ("planner.horizon=0", "field 'planner.horizon': Input should be greater than or equal"),
        ("planner.damping=1.0", "field 'planner.damping': Input should be less than 1"),
        ("planner.kind=astar", "field 'planner.kind': Input should be 'maxplus', 'prioritized'"),
        ("planner.stay_payoff=x", "field 'planner.stay_payoff': Input should be 'zero' or"),
        ("planner.on_arrival=stay", "field 'planner.on_arrival': unknown key"),
        ("planner.seed=3", "field 'planner.seed': unknown key"),
    ],
)
def test_a_bad_value_is_one_line_naming_the_field(override, message):
    with pytest.raises(InputError) as err:
        load_config(overrides=[override])
    text = str(err.value)
    assert message in text
    assert "\n" not in text
