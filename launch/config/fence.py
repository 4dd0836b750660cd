"""The fence patrol's configs (docs/fence-patrol.md): the ``fence_patrol`` section of a run
config, and the config of ``netguide fop experiment`` (``launch/defaults/fop-seed.yaml``).

The section, every key with its default (the top-level ``seed`` seeds the noise, and a
top-level ``robots.count`` stands in for ``fence_patrol.robots``)::

    fence_patrol:
      length: 5.40            # m
      robots: 3
      overlap: 1              # 1..robots
      velocity: 0.10          # m/s
      turn: 6.0               # s
      delay: none             # none | linear:A | quadratic:A | power:A:K | table:FILE.csv |
                              # [[distance m, extra s], ...]
      points: [0.45, 2.25]    # sample points (m); default: the middle of every segment
      cycles: 3               # measured cycles (one more is simulated before them)
      noise: {speed: 0.03, delay: 0.2, turn: 0.1}   # optional; default: no noise
      samples_per_segment: 24 # points per segment for the fence-wide figures
      barrier: {retry_ms: 50, timeout_ms: 5000}   # netguide run only (the team's barrier)
"""

from __future__ import annotations

from typing import Any

from pydantic import (
    BaseModel,
    ConfigDict,
    Field,
    SerializerFunctionWrapHandler,
    model_serializer,
    model_validator,
)
from pydantic_core import PydanticCustomError

SECTION = "fence_patrol"


class NoiseConfig(BaseModel):
    """Motion noise (relative standard deviations): per leg of the speed and the deviation
    ``d``, per turn of its duration."""

    model_config = ConfigDict(extra="forbid")
    speed: float = 0.03
    delay: float = 0.2
    turn: float = 0.1


class BarrierConfig(BaseModel):
    """``fence_patrol.barrier``: how the robots' barrier waits under ``netguide run`` (wall
    milliseconds): re-send every ``retry_ms``, drop a silent member after ``timeout_ms``."""

    model_config = ConfigDict(extra="forbid")
    retry_ms: float = Field(default=50.0, ge=1.0, le=10_000.0)
    timeout_ms: float = Field(default=5000.0, ge=10.0, le=600_000.0)


class FencePatrolConfig(BaseModel):
    """The ``fence_patrol`` section (see the module docstring). ``mission`` and ``seed`` are
    top-level keys only; ``barrier`` is left out of a dump when not given."""

    model_config = ConfigDict(extra="forbid")
    length: float = Field(gt=0)
    robots: int | None = Field(default=None, ge=1)
    overlap: int = Field(default=1, ge=1)
    velocity: float = Field(gt=0)
    turn: float = Field(ge=0)
    delay: str | list[tuple[float, float]] = "none"
    points: list[float] | None = None
    cycles: int = Field(default=3, ge=1)
    noise: NoiseConfig | None = None
    samples_per_segment: int = Field(default=24, ge=1)
    barrier: BarrierConfig | None = None

    @model_validator(mode="before")
    @classmethod
    def _no_top_level_keys(cls, data: Any) -> Any:
        if isinstance(data, dict):
            for key in ("mission", "seed"):
                if key in data:
                    raise PydanticCustomError(
                        "top_level_key",
                        "'{key}' is not allowed here; set the top-level '{key}'",
                        {"key": key},
                    )
        return data

    @model_serializer(mode="wrap")
    def _dump(self, handler: SerializerFunctionWrapHandler) -> dict[str, Any]:
        data: dict[str, Any] = handler(self)
        if self.barrier is None:
            data.pop("barrier", None)
        return data


class ExperimentConfig(BaseModel):
    """The experiment config of ``netguide fop experiment`` (``launch/defaults/fop-seed.yaml``)."""

    model_config = ConfigDict(extra="forbid")
    length: float = Field(gt=0)
    robots: int = Field(ge=1)
    velocity: float = Field(gt=0)
    turn: float = Field(ge=0)
    delay: str | list[tuple[float, float]] = "none"
    points: list[float]
    overlaps: list[int]
    runs: dict[int, int]
    cycles: int = Field(default=1, ge=1)
    noise: NoiseConfig = NoiseConfig()
    seed: int = 1
    samples_per_segment: int = Field(default=24, ge=1)
