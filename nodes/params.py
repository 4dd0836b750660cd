"""The planner's parameters (navigate.md "Parameters"): one frozen value, the single source of
every ``planner`` config key's name, type, default, bounds and meaning.

The launch layer builds its ``planner`` config model from these fields
(``netguide.launch.config.navigate``); a field whose :class:`Knob` names a ``key`` is read from
that config key instead (it is not a ``planner`` key).
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any, Literal

PlannerKind = Literal["maxplus", "prioritized", "coupled"]
StayPayoff = Literal["zero", "wait"]
OnArrival = Literal["exit", "stay"]


@dataclass(frozen=True)
class Knob:
    """What the config boundary checks of one parameter: its meaning and bounds, and ``key``,
    the config key it is read from when that is not ``planner.<name>``."""

    doc: str = ""
    ge: float | None = None
    gt: float | None = None
    le: float | None = None
    lt: float | None = None
    key: str | None = None


KNOB = "knob"
"""The ``dataclasses.field`` metadata entry holding a parameter's :class:`Knob`."""


def knob(
    default: Any,
    doc: str = "",
    *,
    ge: float | None = None,
    gt: float | None = None,
    le: float | None = None,
    lt: float | None = None,
    key: str | None = None,
) -> Any:
    """A parameter field with its default and :class:`Knob`."""
    return field(
        default=default, metadata={KNOB: Knob(doc=doc, ge=ge, gt=gt, le=le, lt=lt, key=key)}
    )


@dataclass(frozen=True)
class PlannerParams:
    """The knobs of navigate.md, in the order of the ``planner`` config section."""

    kind: PlannerKind = knob("maxplus", "the network-guided planner or a one-process baseline")
    horizon: int = knob(3, ge=1, le=16)
    max_iterations: int = knob(
        20, "max-plus iteration cap per cycle (the seed: 100)", ge=1, le=100000
    )
    budget_ms: float = knob(1500.0, "max-plus deadline per cycle", gt=0)
    backtrack_factor: float = knob(0.5, ge=0.0, le=1.0)
    damping: float = knob(0.5, ge=0.0, lt=1.0)
    noise: float = knob(0.05, ge=0.0, le=0.5)
    eps: float = knob(1e-3, "message change that counts as converged", gt=0)
    patience: int = knob(
        2, "stop max-plus once no selected move changed for this many iterations", ge=1
    )
    sidesteps: bool = knob(True)
    waits: bool = knob(True)
    ties: bool = knob(
        True,
        "also offer, for every first move, the shortest path that breaks distance ties the "
        "other way (highest vertex id), so equally short paths that avoid each other within "
        "the horizon are candidates too",
    )
    detours: bool = knob(
        False,
        "on_arrival stay: when a robot's shortest path runs into robots parked on their goals "
        "within the horizon, also offer the shortest path around them",
    )
    stay_payoff: StayPayoff = knob(
        "zero",
        "unary payoff of the zero path: 0 (the seed) or that of waiting stay_cost cycles and "
        "then taking the shortest path",
    )
    park_radius: int = knob(2, "park candidates up to this many moves away (0: off)", ge=0, le=8)
    park_after: int = knob(0, "offer park candidates once a robot waited this many cycles", ge=0)
    entry_clearance: int = knob(
        0,
        "let a queued robot enter only when no robot stands within this many moves of its "
        "entry vertex (0: when the vertex itself is free, the seed's rule)",
        ge=0,
        le=4,
    )
    entry_yield: bool = knob(
        False,
        "keep a queued robot out while a robot next to its entry vertex has that vertex on its "
        "shortest path (entries yield to traffic on the roadmap)",
    )
    stay_cost: float = knob(
        1.0,
        "with stay_payoff wait: the zero path is worth the shortest path plus this many moves",
        ge=0.0,
    )
    stay_patience: int | None = knob(
        None,
        "with stay_payoff wait: a robot that has waited this many cycles in a row values the "
        "zero path at 0 again (the seed's value), below any move, so a standoff where one "
        "robot must back away breaks (null: never)",
        ge=1,
    )
    follow_waits: bool = knob(
        False,
        "offer a robot that has waited the paths that wait and then follow a robot ahead on "
        "its shortest path, when that robot moved in the last cycle (else only a robot that "
        "moved in the last cycle gets wait paths)",
    )
    keep_right: float = knob(
        0.0,
        "keep right: entering a vertex left of the line from the robot's start to its goal "
        "costs 1 + keep_right moves in the payoffs (0: off)",
        ge=0.0,
    )
    acceleration: bool = knob(True)
    select_rounds: int = knob(
        4,
        "selection rounds per cycle: in each round before the last the nodes exchange their "
        "robots' selections and a robot pushed in it gives way in the next, so a chain of "
        "pushes grows by one robot a round instead of one a cycle (1: one round)",
        ge=1,
        le=8,
    )
    follow_rounds: int = knob(
        4,
        "rounds of confirm, release and follow per cycle: in round k a robot follows into the "
        "vertex of one that confirmed leaving it in round k - 1, so a line of up to this many "
        "robots closes up behind a granted move in one cycle (1: only the robot right behind)",
        ge=1,
        le=8,
    )
    progress_after: int | None = knob(
        8,
        "the progress rule: a robot whose lag (cycles it was away from its goal beyond its "
        "distance to it) reaches this many cycles only moves closer to its goal or pushes the "
        "robot in its way aside (or, with progress_aside, steps aside when neither is left), "
        "ranked by how long it has been away (null: off)",
        ge=1,
    )
    progress_aside: bool = knob(
        True,
        "progress mode: a robot with no closer move and no push left steps to a free "
        "successor farther from its goal instead of waiting (PIBT's next vertex)",
    )
    progress_holes: bool = knob(
        True,
        "progress mode: a pushed robot with no free successor pushes on toward the nearest "
        "free vertex its node sees (the fewest robots to move) before by the way-out order, the "
        "chain leader's goal included",
    )
    time_limit_s: float = knob(10.0, "coupled/prioritized baselines", gt=0)
    on_arrival: OnArrival = knob("exit", key="robots.on_arrival")
    seed: int = knob(0, key="seed")
