"""Independent validator of robot trajectories (the test oracle; CONVENTIONS habit 6).

Written without the planners' code: it takes each robot's timed arrivals and checks that every
step is a move between 4-neighbouring free cells taking at least its cost, that no two robots
stay on one cell at overlapping times (a robot stays on a cell from its arrival until its
arrival at the next cell), and that no two robots swap cells across one edge at once.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

from netguide.patrol.area.grid import Cell, CostLayers, Grid


@dataclass(frozen=True)
class Conflict:
    kind: str  # "move" | "vertex" | "swap"
    robots: tuple[int, ...]
    cell: Cell
    time: float

    def __str__(self) -> str:
        return f"{self.kind} conflict of robots {self.robots} at {self.cell} t={self.time:g}"


def validate_trajectories(
    grid: Grid,
    costs: CostLayers,
    paths: Sequence[Sequence[tuple[float, Cell]]],
    ends: Sequence[float],
    *,
    tol: float = 1e-7,
) -> list[Conflict]:
    """All conflicts in ``paths`` (robot ``r`` leaves the area at ``ends[r]``)."""
    out: list[Conflict] = []
    stays: dict[Cell, list[tuple[float, float, int]]] = {}
    arrivals: dict[tuple[Cell, Cell, float], int] = {}
    for r, path in enumerate(paths):
        for i, (t, c) in enumerate(path):
            if not grid.is_free(c):
                out.append(Conflict("move", (r,), c, t))
            t_next = path[i + 1][0] if i + 1 < len(path) else ends[r]
            if t_next > t + tol:
                stays.setdefault(c, []).append((t, t_next, r))
            if i + 1 < len(path):
                d = path[i + 1][1]
                if (
                    abs(c[0] - d[0]) + abs(c[1] - d[1]) != 1
                    or path[i + 1][0] - t < costs.cost(c, d) - tol
                ):
                    out.append(Conflict("move", (r,), c, t))
                arrivals[(c, d, round(path[i + 1][0], 6))] = r
    for (c, d, t), r in arrivals.items():
        other = arrivals.get((d, c, t))
        if other is not None and other != r and r < other:
            out.append(Conflict("swap", (r, other), c, t))
    for c, lst in stays.items():
        lst.sort()
        latest_end, latest_robot = -1.0, -1
        for s, e, r in lst:
            if s < latest_end - tol and r != latest_robot:
                out.append(Conflict("vertex", (latest_robot, r), c, s))
            if e > latest_end:
                latest_end, latest_robot = e, r
    return out
