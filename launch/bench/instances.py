"""The config of one MAPF instance, as the mapf and one-shot suites run it (bench.md "Suites")."""

from __future__ import annotations

from pathlib import Path
from typing import Any


def mapf_config(
    roadmap: Path,
    robots: dict[str, str],
    *,
    seed: int,
    sensors: int,
    count: int,
    planner: dict[str, Any],
    limits: dict[str, int],
) -> dict[str, Any]:
    """One MAPF instance's config: ``count`` robots from ``robots`` (``scen`` or ``agents``),
    every one on its start at cycle 0 and parked on its goal."""
    return {
        "seed": seed,
        "roadmap": {"file": str(roadmap)},
        "sensors": {"count": sensors},
        "robots": {"count": count, **robots, "on_arrival": "stay", "entry": "present"},
        "planner": dict(planner),
        "limits": dict(limits),
    }
