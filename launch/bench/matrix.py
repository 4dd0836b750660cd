"""The matrix of ``netguide bench faults``: named deployments and fault cells, as data
(bench.md "netguide bench faults").

A :class:`Deployment` is a config (without ``seed`` and ``faults``) and the modes it runs in:
navigation in ``simulate`` and ``run``, the patrols in ``run``. A :class:`Cell` is one row of
the matrix: a name and the ``faults:`` list it gives each mission (``None``: the row does not
apply to that mission). A new fault kind is one more row; a kind the config or the mission
refuses makes its cells ``refused`` with the error line, not a failed bench.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass, field
from importlib import resources
from typing import Any

import yaml

from netguide.nodes.protocol import PHASES as CYCLE_PHASES

LOSS = (0.01, 0.05, 0.10, 0.20, 0.30)
PHASES = ("ping", *CYCLE_PHASES)
MODES = ("simulate", "run")


@dataclass(frozen=True)
class Deployment:
    name: str
    mission: str
    modes: tuple[str, ...]
    data: dict[str, Any]
    nodes: int
    #: the robots' process names, in order
    robots: tuple[str, ...]
    #: seeds are the config's ``seed`` (navigation); a patrol draws its own from its section
    seeded: bool = True


def _default(name: str) -> dict[str, Any]:
    text = resources.files("netguide.launch").joinpath("defaults", f"{name}.yaml").read_text()
    data: dict[str, Any] = yaml.safe_load(text)
    data.pop("seed", None)
    return data


def _deployments() -> dict[str, Deployment]:
    grid = {
        "mission": "navigate",
        "roadmap": {"generator": "grid", "width": 8, "height": 8},
        "sensors": {"count": 9},
        "robots": {"count": 16, "scenario": "random", "on_arrival": "stay"},
        "planner": {"budget_ms": 500},
        "runtime": {"phase_timeout_ms": 300},
    }
    dense = {
        "mission": "navigate",
        "roadmap": {"generator": "dense-grid"},
        "sensors": {"count": 25},
        "robots": {"count": 50, "scenario": "boundary", "on_arrival": "exit"},
        "runtime": {"phase_timeout_ms": 300},
    }
    robots = tuple(f"robot/{i}" for i in range(50))
    return {
        "grid8-9-16": Deployment("grid8-9-16", "navigate", MODES, grid, 9, robots[:16]),
        "dense-25-50": Deployment("dense-25-50", "navigate", MODES, dense, 25, robots),
        # 16x16 grid, 4 robots, 25 nodes, 3 events, robot 0 lost at patrol time 1500; the
        # seed places the robots (and draws the link faults)
        "area-patrol": Deployment(
            "area-patrol", "area-patrol", ("run",), _default("area-patrol"), 25, robots[:4]
        ),
        # 5.40 m fence, 3 robots (robot/1 .. robot/3), the seed's delay table and noise
        "fence-patrol": Deployment(
            "fence-patrol",
            "fence-patrol",
            ("run",),
            _default("fence-patrol"),
            0,
            ("robot/1", "robot/2", "robot/3"),
            False,
        ),
    }


DEPLOYMENTS: dict[str, Deployment] = _deployments()

Faults = list[dict[str, Any]] | None


@dataclass(frozen=True)
class Cell:
    name: str
    faults: Callable[[Deployment], Faults]
    #: the missions the row applies to
    missions: tuple[str, ...] = field(default=("navigate", "area-patrol", "fence-patrol"))

    def for_deployment(self, dep: Deployment) -> Faults:
        return self.faults(dep) if dep.mission in self.missions else None


def _links(dep: Deployment) -> str:
    """Where a link fault goes: every link (navigation, the area patrol's node links), the
    robots' links to each other (the fence patrol has no nodes)."""
    return "robot/*->robot/*" if dep.mission == "fence-patrol" else "*"


def _link(kind: str, **more: Any) -> Callable[[Deployment], Faults]:
    return lambda dep: [{"kind": kind, "links": _links(dep), **more}]


def _window(dep: Deployment, n: int) -> list[int]:
    """``n`` cycles from cycle 5 (navigation) or patrol cycle 500 (area patrol; a patrol cycle
    is one time unit), where the fault starts mid-run."""
    first = 500 if dep.mission == "area-patrol" else 5
    return [first, first + n - 1]


def _partition(dep: Deployment) -> Faults:
    if dep.mission == "fence-patrol":
        half = list(dep.robots[:1])
        return [{"kind": "partition", "groups": [half, list(dep.robots[1:])], "cycles": [1, 2]}]
    return [{"kind": "partition", "groups": _halves(dep), "cycles": _window(dep, 20)}]


def _mid(dep: Deployment) -> str:
    return f"node/{dep.nodes // 2}"


def _halves(dep: Deployment) -> list[list[str]]:
    """The nodes in two halves, by id, as process names."""
    names = [f"node/{n}" for n in range(dep.nodes)]
    return [names[: dep.nodes // 2], names[dep.nodes // 2 :]]


def _flaps_between(halves: list[list[str]], window: list[int]) -> list[dict[str, Any]]:
    """Each half missing the other's liveliness tokens for ``window``."""
    return [
        {"kind": "flap", "target": n, "observers": halves[other], "cycles": window}
        for mine, other in ((0, 1), (1, 0))
        for n in halves[mine]
    ]


def _split_flap(dep: Deployment) -> Faults:
    """The nodes in two halves missing each other's liveliness tokens for 5 cycles, with 5 %
    loss on every link beside it (as across two hosts whose routers lose their link while
    messages still find a way: navigate.md "Liveliness flaps")."""
    drop = {"kind": "drop", "links": "*", "probability": 0.05}
    return [drop, *_flaps_between(_halves(dep), _window(dep, 5))]


def _split(dep: Deployment) -> Faults:
    """A real split for 5 cycles: the two halves' messages cut (a partition) and each half
    missing the other's tokens, as across two hosts whose routers lose their link for a few
    seconds (navigate.md "Death certificates": nobody is taken for dead, the robots wait)."""
    halves, window = _halves(dep), _window(dep, 5)
    return [
        {"kind": "partition", "groups": halves, "cycles": window},
        *_flaps_between(halves, window),
    ]


def _robot_kill(dep: Deployment) -> Faults:
    at = {"area-patrol": 1000, "fence-patrol": 2}.get(dep.mission, 5)
    return [{"kind": "kill", "target": dep.robots[1], "cycle": at}]


NAV = ("navigate",)
CELLS: list[Cell] = [
    Cell("none", lambda dep: []),
    *[Cell(f"loss {p:.0%}", _link("drop", probability=p)) for p in LOSS],
    *[Cell(f"loss 10% {ph}", _link("drop", phases=[ph], probability=0.1), NAV) for ph in PHASES],
    Cell("duplicate 10%", _link("duplicate", probability=0.1)),
    Cell("reorder 10%", _link("reorder", probability=0.1)),
    Cell("delay 50 ms", _link("delay", ms=50)),
    Cell("delay 200 ms", _link("delay", ms=200)),
    Cell("delay 400 ms 10%", _link("delay", ms=400, probability=0.1)),
    Cell("partition 20 cycles", _partition),
    Cell("garbage 20 Hz", _link("garbage", rate_hz=20)),
    Cell(
        "node kill",
        lambda d: [{"kind": "kill", "target": _mid(d), "cycle": 5}],
        NAV + ("area-patrol",),
    ),
    Cell(
        "node pause 10 cycles",
        lambda d: [{"kind": "pause", "target": _mid(d), "cycles": [5, 14]}],
        NAV + ("area-patrol",),
    ),
    Cell(
        "node restart",
        lambda d: [
            {"kind": "kill", "target": _mid(d), "cycle": 5},
            {"kind": "restart", "target": _mid(d), "cycle": 15},
        ],
        NAV + ("area-patrol",),
    ),
    Cell(
        "flap 5 cycles",
        lambda d: [{"kind": "flap", "target": _mid(d), "cycles": _window(d, 5)}],
        NAV,
    ),
    Cell("split flap 5 cycles + loss 5%", _split_flap, NAV),
    Cell("split 5 cycles (messages and tokens)", _split, NAV),
    Cell("robot kill", _robot_kill),
    Cell(
        "actuation skip 10%",
        lambda d: [{"kind": "actuation", "mode": "skip", "probability": 0.1}],
        NAV,
    ),
    Cell(
        "actuation late 10%",
        lambda d: [{"kind": "actuation", "mode": "late", "probability": 0.1}],
        NAV,
    ),
]


def cell_names() -> list[str]:
    return [c.name for c in CELLS]
