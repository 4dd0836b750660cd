"""The seed's Figure 2(c): two robots that must let each other pass (navigate.md "The seed's
figures": "a prioritised planner fails on the seed's Figure 2(c) case").

A corridor ``0 - 1 - ... - 2 * arm`` with one side pocket ``P`` (vertex ``2 * arm + 1``) hanging
off the middle vertex ``arm``; robot 0 starts at the west end with its goal at the east end,
robot 1 the other way round::

    r0 -> 0 - 1 - 2 - 3 - 4 <- r1        (arm = 2)
                  |
                  P = 5

One robot has to step into the pocket so that the other passes. Whichever robot a prioritised
planner puts first takes its shortest path through the middle vertex, and the other cannot
reach the pocket before it arrives there (both are ``arm`` moves away), so the second robot has
no collision-free path: prioritised planning fails in either order. With ``arm = 2`` the optimal
sum of costs (``on_arrival: stay``) is 11 (lower bound 8): one robot takes 6 cycles through the
pocket, the other 5.
"""

from __future__ import annotations

from netguide.nodes.roadmap import Roadmap

#: the optimal sum of costs of ``fig2c(2)`` with ``on_arrival: stay``
FIG2C_OPTIMAL_SOC = 11


def fig2c(arm: int = 2) -> tuple[Roadmap, tuple[int, ...], tuple[int, ...]]:
    """The roadmap (undirected), the starts and the goals of the Figure 2(c) case."""
    if arm < 1:
        raise ValueError(f"arm must be at least 1, not {arm}")
    length = 2 * arm + 1
    pocket = length
    xy = [(float(x), 0.0) for x in range(length)] + [(float(arm), 1.0)]
    edges = [(v, v + 1) for v in range(length - 1)] + [(arm, pocket)]
    rm = Roadmap.from_edges(xy, edges, directed=False, name=f"fig2c-arm{arm}")
    return rm, (0, length - 1), (length - 1, 0)
