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

    def first_frame(self) -> dict[int, int]:
        """Robot -> vertex, for the robots on the roadmap in the first frame: every robot on
        its start, or with entry queues the first robot (by id) of each queue."""
        out: dict[int, int] = {}
        taken: set[int] = set()
        for rid, s in enumerate(self.starts):
            if not self.queue or s not in taken:
                out[rid] = s
                taken.add(s)
        return out
