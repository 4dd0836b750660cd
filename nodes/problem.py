"""What a navigation deployment solves: a roadmap, the robots' starts and goals, how they enter.

Plain values built once in ``launch`` (``netguide.launch.scenarios.build_problem``) and handed
to every process that plans on them.
"""

from __future__ import annotations

from dataclasses import dataclass

from netguide.nodes.roadmap import Roadmap


@dataclass(frozen=True)
class GridMap:
    """A movingai-style occupancy grid: ``free[y][x]``; ``cell_of[v] = (x, y)``."""

    width: int
    height: int
    free: tuple[tuple[bool, ...], ...]
    vertex_of: dict[tuple[int, int], int]
    dropped: int = 0


@dataclass(frozen=True)
class Problem:
    roadmap: Roadmap
    starts: tuple[int, ...]
    goals: tuple[int, ...]
    queue: bool  # True: robots enter through entry queues; False: all present at cycle 0
    on_arrival: str
    grid: GridMap | None = None
