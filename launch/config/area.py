"""The ``area_patrol`` section of a config and of a ``netguide stp simulate`` file
(docs/area-patrol.md, docs/configs.md): every key with its type, default and bounds; unknown
keys are an error.
"""

from __future__ import annotations

from importlib import resources
from pathlib import Path
from typing import Any, Literal

import yaml
from pydantic import (
    BaseModel,
    ConfigDict,
    Field,
    ValidationError,
    ValidationInfo,
    field_validator,
)
from pydantic_core import PydanticCustomError

from netguide.launch.errors import InputError

#: the file ``netguide stp simulate`` runs when it is given none (in launch/defaults/)
DEFAULT_STP_CONFIG = "stp-simulate.yaml"

Cell = tuple[int, int]
Component = Literal["error", "largest"]


class _Strict(BaseModel):
    model_config = ConfigDict(extra="forbid")


def parse_offset(text: str) -> Cell | Literal["auto"]:
    """``auto`` or ``x,y`` with ``x, y`` in 0..1 (the 2x2 block alignment); ValueError if not."""
    if text == "auto":
        return "auto"
    try:
        x, y = (int(v) for v in text.split(","))
    except ValueError:
        raise ValueError(f"{text!r} is not 'auto' or 'x,y' with x, y in 0..1") from None
    if x not in (0, 1) or y not in (0, 1):
        raise ValueError(f"{text!r}: x and y must be 0 or 1")
    return x, y


class EventConfig(_Strict):
    """An event at cell ``at``, ``time`` on the patrol clock, ``handle`` long, due ``deadline``
    after ``time``."""

    at: tuple[int, int]
    time: float = Field(ge=0)
    handle: float = Field(gt=0)
    deadline: float = Field(gt=0)


class GeneratedEvents(_Strict):
    """``count`` events of mixed urgency at random cycle cells, one every ``every`` (default
    twice the cycle length)."""

    count: int = Field(ge=0, default=0)
    seed: int = 0
    every: float | None = Field(default=None, gt=0)


class LossConfig(_Strict):
    robot: int = Field(ge=0)
    time: float = Field(ge=0)


class GridConfig(_Strict):
    """An open grid of ``width`` x ``height`` free cells."""

    width: int = Field(ge=2)
    height: int = Field(ge=2)


class AreaRobots(_Strict):
    """``count`` robots on seeded random free cells, or robots on the cells ``positions``."""

    count: int | None = Field(default=None, ge=1)
    positions: list[tuple[int, int]] | None = None


class AreaPatrolConfig(_Strict):
    """The ``area_patrol`` section: the area, the cycle, the robots and the disturbances."""

    map: str | None = Field(default=None, description="movingai .map (relative to the config)")
    grid: GridConfig | None = None
    costs: str | None = Field(default=None, description=".npz cost layers")
    offset: str = Field(default="auto", description="2x2 block alignment: auto or x,y")
    component: Component = "error"
    exact: bool = False
    time_limit: float = Field(default=20.0, gt=0, description="seconds for exact")
    bw: float = Field(default=1.0, gt=0, description="start point resolution BW")
    laps: float = Field(default=3.0, gt=0)
    robots: AreaRobots = Field(default_factory=lambda: AreaRobots(count=4))
    events: list[EventConfig] = Field(default_factory=list)
    generate_events: GeneratedEvents = Field(default_factory=GeneratedEvents)
    losses: list[LossConfig] = Field(default_factory=list)
    tick: float = Field(
        default=1.0,
        gt=0,
        description="netguide run only: patrol time per lockstep cycle (nodes send each robot "
        "its moves of the last tick); ignored in one process",
    )
    #: the top-level ``mission`` and ``seed`` apply; naming them in the section is an error
    mission: None = Field(default=None, exclude=True)
    seed: None = Field(default=None, exclude=True)

    @field_validator("offset")
    @classmethod
    def _offset(cls, value: str) -> str:
        try:
            parse_offset(value)
        except ValueError as err:
            raise PydanticCustomError("offset", str(err)) from None
        return value

    @field_validator("mission", "seed", mode="before")
    @classmethod
    def _top_level_only(cls, value: object, info: ValidationInfo) -> None:
        raise PydanticCustomError(
            "top_level_only",
            "not allowed here; set the top-level '{key}'",
            {"key": info.field_name},
        )

    @property
    def block_offset(self) -> Cell | Literal["auto"]:
        return parse_offset(self.offset)


class StpSimulateHead(BaseModel):
    """The two top-level keys of a ``netguide stp simulate`` file besides the section's."""

    model_config = ConfigDict(extra="ignore")

    mission: str = "area-patrol"
    seed: int = 1


def _validated(model: type[Any], raw: dict[str, Any], name: str) -> Any:
    try:
        return model.model_validate(raw)
    except ValidationError as err:
        e = err.errors()[0]
        where = ".".join(str(p) for p in e["loc"])
        raise InputError(f"{name}: field {where!r}: {e['msg']}") from None


def load_stp_simulate(path: str | None) -> tuple[StpSimulateHead, AreaPatrolConfig, Path, str]:
    """A ``netguide stp simulate`` file (the built-in one when ``path`` is None): its
    ``mission`` and ``seed``, its section, the folder its paths are relative to, its name."""
    if path is None:
        defaults = resources.files("netguide.launch").joinpath("defaults", DEFAULT_STP_CONFIG)
        text = defaults.read_text()
        base = Path.cwd()
        name = f"<default {DEFAULT_STP_CONFIG}>"
    else:
        try:
            text = Path(path).read_text()
        except OSError as err:
            raise InputError(f"{path}: cannot read config ({err.strerror})") from err
        base = Path(path).resolve().parent
        name = path
    try:
        raw = yaml.safe_load(text) or {}
    except yaml.YAMLError as err:
        raise InputError(f"{name}: not valid YAML ({str(err).splitlines()[0]})") from err
    head: StpSimulateHead = _validated(StpSimulateHead, raw, name)
    body = {k: v for k, v in raw.items() if k not in StpSimulateHead.model_fields}
    section: AreaPatrolConfig = _validated(AreaPatrolConfig, body, name)
    if head.mission != "area-patrol":
        raise InputError(f"{name}: field 'mission': must be 'area-patrol' for stp simulate")
    return head, section, base, name
