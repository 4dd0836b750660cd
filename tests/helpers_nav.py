"""Small navigation problems shared by the planner tests."""

from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path
from typing import Any

from netguide.launch.config.model import Config, load_config
from netguide.launch.navigation.simulate import (
    NavResult,
    build_network,
    monitor_collisions,
    simulate_navigation,
)
from netguide.launch.scenarios import Problem, build_problem
from netguide.launch.validate import PlanCheck, validate_plan
from netguide.nodes.network import SensorNetwork
from netguide.nodes.roadmap import Roadmap


def config(**sections: Any) -> Config:
    base: dict[str, Any] = {
        "roadmap": {"generator": "grid", "width": 8, "height": 8, "obstacles": 0.1},
        "sensors": {"count": 4},
        "robots": {"count": 10, "scenario": "random", "on_arrival": "stay"},
        "planner": {"max_iterations": 40},
        "limits": {"max_cycles": 200, "stall_cycles": 40},
    }
    for k, v in sections.items():
        if isinstance(v, dict) and isinstance(base.get(k), dict):
            base[k] = {**base[k], **v}
        else:
            base[k] = v
    return load_config(None, defaults=base)


def run(cfg: Config) -> tuple[Problem, SensorNetwork, NavResult]:
    problem = build_problem(cfg)
    net = build_network(cfg, problem)
    return problem, net, simulate_navigation(cfg, problem, net, count_bytes=False)


def simulate_text(path: Path, text: str, **switches: bool) -> tuple[Problem, NavResult, PlanCheck]:
    """Write ``text`` to ``path``, load it as ``netguide simulate`` does and run it with the
    engine's test-only ``switches`` (``failsafe``, ``flapsafe``, ``certified``); the
    independent monitor's check of its frames."""
    path.write_text(text)
    cfg = load_config(path)
    problem = build_problem(cfg, None)
    net = build_network(cfg, problem)
    res = simulate_navigation(cfg, problem, net, count_bytes=False, **switches)
    return problem, res, monitor_collisions(problem, res.frames)[1]


def check(problem: Problem, res: NavResult) -> None:
    rm: Roadmap = problem.roadmap
    chk = validate_plan(
        rm.edges(),
        rm.directed,
        res.frames,
        starts=dict(enumerate(problem.starts)),
        goals=dict(enumerate(problem.goals)) if problem.on_arrival == "exit" else None,
    )
    assert chk.ok, chk.describe()


def ring(n: int) -> Roadmap:
    """A ring of ``n`` vertices, ``i`` next to ``i + 1`` (mod ``n``): every vertex a corridor."""
    return Roadmap.from_edges(
        [(float(i), 0.0) for i in range(n)], [(i, (i + 1) % n) for i in range(n)], directed=False
    )


def grid(width: int, height: int, blocked: Sequence[tuple[int, int]] = ()) -> Roadmap:
    """A 4-connected grid roadmap; vertex ids row by row over the free cells."""
    free = [(x, y) for y in range(height) for x in range(width) if (x, y) not in set(blocked)]
    index = {c: i for i, c in enumerate(free)}
    edges = []
    for (x, y), i in index.items():
        for nb in ((x + 1, y), (x, y + 1)):
            if nb in index:
                edges.append((i, index[nb]))
    return Roadmap.from_edges([(float(x), float(y)) for x, y in free], edges, directed=False)
