"""The ``planner`` config section (interfaces.md "Config"), built from
:class:`~netguide.nodes.params.PlannerParams`: one pydantic field per parameter, with its type,
default, bounds and meaning, so the section and the planner's parameters cannot drift apart.
"""

from __future__ import annotations

import dataclasses
from typing import TYPE_CHECKING, Any, get_type_hints

from pydantic import BaseModel, ConfigDict, Field, create_model

from netguide.nodes.params import KNOB, Knob, OnArrival, PlannerParams


class PlannerSection(BaseModel):
    """What every ``planner`` section model has; its fields are those of
    :class:`PlannerParams` that are ``planner`` keys."""

    model_config = ConfigDict(extra="forbid")

    if TYPE_CHECKING:
        # the fields are made from PlannerParams at import time; they read as PlannerParams's
        def __getattr__(self, name: str) -> Any: ...

    def params(self, *, on_arrival: OnArrival, seed: int) -> PlannerParams:
        """The planner's parameters: this section, and the values read from other keys."""
        return PlannerParams(**dict(self), on_arrival=on_arrival, seed=seed)


def _knob(f: dataclasses.Field[Any]) -> Knob:
    k = f.metadata.get(KNOB)
    if not isinstance(k, Knob):
        raise TypeError(f"PlannerParams.{f.name} is not declared with knob()")
    return k


def section_fields() -> dict[str, tuple[Any, Any]]:
    """The ``planner`` keys, in order, as ``create_model`` field definitions."""
    hints = get_type_hints(PlannerParams)
    out: dict[str, tuple[Any, Any]] = {}
    for f in dataclasses.fields(PlannerParams):
        k = _knob(f)
        if k.key is not None:
            continue
        info = Field(
            default=f.default, ge=k.ge, gt=k.gt, le=k.le, lt=k.lt, description=k.doc or None
        )
        out[f.name] = (hints[f.name], info)
    return out


if TYPE_CHECKING:
    PlannerConfig = PlannerSection
else:
    PlannerConfig = create_model(
        "PlannerConfig",
        __base__=PlannerSection,
        __module__=__name__,
        __doc__="The ``planner`` section: every key of PlannerParams that is not read elsewhere.",
        **section_fields(),
    )
