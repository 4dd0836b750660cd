"""Which host runs which process (docs/runtime.md, "Across hosts", placement).

The sensor nodes are ordered by a breadth-first search over the neighbour graph (from the
lowest id, neighbours in id order, the next unvisited node starting each further component) and
cut into as many consecutive slices as there are hosts, the first hosts taking one node more
when the count does not divide: each host holds a contiguous group of regions, so most
neighbour messages stay on one router. Every robot runs on the host of the node that owns its
home vertex, so its reports and actions stay there too.
"""

from __future__ import annotations

from collections import deque
from collections.abc import Mapping, Sequence


def bfs_order(neighbours: Sequence[Sequence[int]]) -> list[int]:
    """The nodes ``0 .. len(neighbours) - 1`` in breadth-first order (see the module)."""
    seen = [False] * len(neighbours)
    order: list[int] = []
    for root in range(len(neighbours)):
        if seen[root]:
            continue
        seen[root] = True
        todo = deque([root])
        while todo:
            n = todo.popleft()
            order.append(n)
            for m in sorted(neighbours[n]):
                if not seen[m]:
                    seen[m] = True
                    todo.append(m)
    return order


def place(
    neighbours: Sequence[Sequence[int]],
    robots_of: Mapping[int, Sequence[int]],
    hosts: Sequence[str],
) -> dict[str, str]:
    """``{"node/<n>" | "robot/<r>": host}``: nodes in consecutive BFS slices over ``hosts``,
    each robot of ``robots_of[n]`` with its node ``n``."""
    if not hosts:
        raise ValueError("placement needs one host or more")
    order = bfs_order(neighbours)
    base, extra = divmod(len(order), len(hosts))
    out: dict[str, str] = {}
    at = 0
    for i, host in enumerate(hosts):
        size = base + (1 if i < extra else 0)
        for n in order[at : at + size]:
            out[f"node/{n}"] = host
            for r in robots_of.get(n, ()):
                out[f"robot/{r}"] = host
        at += size
    return out
