"""Roadmap generators (analogues of the seed's three environments, and plain grids) and loaders
(movingai ``.map``, networkx node-link JSON, GraphML). Every generator is seeded.

Generators (navigate.md "Environments of the seed"; the seed's maps are not given):

* ``dense-grid``: a 19x19 grid with 32 random obstacle cells, 8-connected without corner
  cutting: 329 vertices and about 1026 undirected edges, as the seed's dense grid.
* ``sparse-random``: 217 random points (minimum spacing) in a 3:2 rectangle, joined to their 8
  nearest neighbours; then the longest edges are removed while the roadmap stays 2-connected,
  down to 442 undirected edges, as the seed's sparse random roadmap.
* ``sparse-urban``: a street grid of 6 east-west and 7 north-south one-way streets, directions
  alternating, each block side split by one vertex: 113 vertices, 142 directed edges (the
  seed reports 111 vertices; a one-way street grid of about that size is the intent).
* ``grid``: ``width x height``, a fraction of random obstacles, 4- or 8-connected.

Every roadmap is checked: a roadmap that is not (strongly) connected is an error, except a
movingai ``.map`` whose free cells fall apart: there the largest 4-connected region is kept
(as MAPF benchmarks do) and the number of cells left out is recorded in ``Roadmap.name``.
"""

from __future__ import annotations

import json
from pathlib import Path

import networkx as nx
import numpy as np

from netguide.launch.errors import InputError
from netguide.nodes.problem import GridMap
from netguide.nodes.roadmap import Roadmap


def grid_roadmap(
    free: np.ndarray,
    connectivity: int,
    name: str,
    keep_largest: bool = False,
) -> tuple[Roadmap, GridMap]:
    """Build a roadmap from a boolean ``free[y, x]`` grid (8-connected without corner cutting)."""
    h, w = free.shape
    cells = [(x, y) for y in range(h) for x in range(w) if free[y, x]]
    dropped = 0
    if keep_largest and cells:
        g = nx.Graph()
        g.add_nodes_from(cells)
        for x, y in cells:
            for dx, dy in ((1, 0), (0, 1)):
                if 0 <= x + dx < w and 0 <= y + dy < h and free[y + dy, x + dx]:
                    g.add_edge((x, y), (x + dx, y + dy))
        comp = max(nx.connected_components(g), key=len)
        dropped = len(cells) - len(comp)
        cells = sorted(comp, key=lambda c: (c[1], c[0]))
    index = {c: k for k, c in enumerate(cells)}
    steps = [(1, 0), (0, 1)]
    if connectivity == 8:
        steps += [(1, 1), (-1, 1)]
    edges: list[tuple[int, int]] = []
    for (x, y), k in index.items():
        for dx, dy in steps:
            nb = (x + dx, y + dy)
            if nb not in index:
                continue
            if dx != 0 and dy != 0 and not ((x + dx, y) in index and (x, y + dy) in index):
                continue  # no corner cutting
            edges.append((k, index[nb]))
    xy = np.asarray(cells, dtype=np.float64).reshape(-1, 2)
    label = name if not dropped else f"{name} (largest region; {dropped} free cells left out)"
    rm = Roadmap.from_edges(xy, edges, directed=False, name=label)
    gm = GridMap(
        width=w,
        height=h,
        free=tuple(tuple(bool(c) for c in row) for row in free),
        vertex_of=index,
        dropped=dropped,
    )
    return rm, gm


def _connected_free(rng: np.random.Generator, w: int, h: int, n_obst: int) -> np.ndarray:
    for _ in range(1000):
        free = np.ones((h, w), dtype=bool)
        picks = rng.choice(w * h, size=n_obst, replace=False)
        free.flat[picks] = False
        rm, _ = grid_roadmap(free, 4, "probe")
        if rm.n and rm.is_strongly_connected():
            return free
    raise InputError(f"could not place {n_obst} obstacles on a {w}x{h} grid keeping it connected")


def dense_grid(seed: int) -> Roadmap:
    rng = np.random.default_rng([seed, 101])
    free = _connected_free(rng, 19, 19, 32)
    rm, _ = grid_roadmap(free, 8, "dense-grid")
    return rm


def plain_grid(
    seed: int, width: int, height: int, *, obstacles: float, connectivity: int
) -> Roadmap:
    rng = np.random.default_rng([seed, 102])
    n_obst = int(round(obstacles * width * height))
    free = _connected_free(rng, width, height, n_obst)
    rm, _ = grid_roadmap(free, connectivity, f"grid-{width}x{height}")
    return rm


def sparse_random(seed: int, n: int = 217, n_edges: int = 442) -> Roadmap:
    rng = np.random.default_rng([seed, 103])
    width, height = 30.0, 20.0
    spacing = 0.6 * np.sqrt(width * height / n)
    pts: list[tuple[float, float]] = []
    tries = 0
    while len(pts) < n:
        tries += 1
        if tries > 200000:
            raise InputError("sparse-random: could not place the roadmap's points")
        p = (float(rng.uniform(0, width)), float(rng.uniform(0, height)))
        if all((p[0] - q[0]) ** 2 + (p[1] - q[1]) ** 2 >= spacing**2 for q in pts):
            pts.append(p)
    xy = np.asarray(pts)
    d = np.sqrt(((xy[:, None, :] - xy[None, :, :]) ** 2).sum(axis=2))
    g = nx.Graph()
    g.add_nodes_from(range(n))
    for i in range(n):
        for j in np.argsort(d[i])[1:9]:
            g.add_edge(i, int(j), w=float(d[i, j]))
    for u, v in sorted(g.edges, key=lambda e: -g.edges[e]["w"]):
        if g.number_of_edges() <= n_edges:
            break
        g.remove_edge(u, v)
        if g.degree[u] < 2 or g.degree[v] < 2 or not nx.is_biconnected(g):
            g.add_edge(u, v, w=float(d[u, v]))
    return Roadmap.from_edges(xy, list(g.edges), directed=False, name="sparse-random")


def sparse_urban(seed: int, rows: int = 6, cols: int = 7) -> Roadmap:
    """One-way streets: east-west street ``r`` runs east when ``r`` is even, west when odd;
    north-south street ``c`` runs north when ``c`` is even, south when odd; each block side has
    one vertex in its middle. The last street of each kind runs against the first, so the outer
    ring is one directed cycle and every inner street meets it in both directions: the grid is
    strongly connected. ``seed`` reverses every street (the mirror image) on odd seeds."""
    flip = seed % 2 == 1
    pos: dict[tuple[int, int], int] = {}
    xy: list[tuple[float, float]] = []

    def vid(x: int, y: int) -> int:
        if (x, y) not in pos:
            pos[(x, y)] = len(xy)
            xy.append((float(x), float(y)))
        return pos[(x, y)]

    edges: list[tuple[int, int]] = []
    for r in range(rows):
        y = 2 * r
        east = (r % 2 == 0 if r < rows - 1 else False) != flip
        for c in range(cols - 1):
            a, m, b = vid(2 * c, y), vid(2 * c + 1, y), vid(2 * c + 2, y)
            edges += [(a, m), (m, b)] if east else [(b, m), (m, a)]
    for c in range(cols):
        x = 2 * c
        south = (c % 2 == 1 if c < cols - 1 else True) != flip
        for r in range(rows - 1):
            a, m, b = vid(x, 2 * r), vid(x, 2 * r + 1), vid(x, 2 * r + 2)
            edges += [(a, m), (m, b)] if south else [(b, m), (m, a)]
    return Roadmap.from_edges(np.asarray(xy), edges, directed=True, name="sparse-urban")


def read_movingai_map(path: Path) -> np.ndarray:
    try:
        lines = path.read_text().splitlines()
    except OSError as err:
        raise InputError(f"{path}: cannot read map: {err.strerror}") from err
    header: dict[str, str] = {}
    k = 0
    while k < len(lines) and lines[k].strip().lower() != "map":
        parts = lines[k].split()
        if len(parts) == 2:
            header[parts[0].lower()] = parts[1]
        k += 1
    try:
        h, w = int(header["height"]), int(header["width"])
    except (KeyError, ValueError) as err:
        raise InputError(f"{path}: not a movingai map (no 'height'/'width' header)") from err
    rows = lines[k + 1 : k + 1 + h]
    if len(rows) != h or any(len(r) < w for r in rows):
        raise InputError(f"{path}: map body has fewer than {h} rows of {w} cells")
    return np.asarray([[ch in ".G" for ch in r[:w]] for r in rows], dtype=bool)


def load_map(path: Path) -> tuple[Roadmap, GridMap]:
    free = read_movingai_map(path)
    if not free.any():
        raise InputError(f"{path}: the map has no free cell")
    return grid_roadmap(free, 4, path.stem, keep_largest=True)


def _from_networkx(g: nx.Graph, path: Path) -> tuple[Roadmap, dict[object, int]]:
    nodes = sorted(g.nodes, key=lambda v: (str(type(v)), v))
    index = {v: k for k, v in enumerate(nodes)}
    xy = []
    for v in nodes:
        a = g.nodes[v]
        try:
            xy.append((float(a["x"]), float(a["y"])))
        except (KeyError, TypeError, ValueError) as err:
            raise InputError(f"{path}: node {v!r} has no numeric 'x' and 'y'") from err
    edges = [(index[u], index[v]) for u, v in g.edges()]
    rm = Roadmap.from_edges(np.asarray(xy), edges, directed=g.is_directed(), name=path.stem)
    return rm, index


def load_graph(path: Path) -> tuple[Roadmap, dict[object, int]]:
    """A node-link ``.json`` (or a ``{"roadmap": {...}}`` wrapper) or a ``.graphml`` roadmap;
    returns the roadmap and the map from the file's node ids to vertex ids."""
    try:
        if path.suffix.lower() == ".graphml":
            g = nx.read_graphml(path)
        else:
            data = json.loads(path.read_text())
            if isinstance(data, dict) and "roadmap" in data and "nodes" not in data:
                data = data["roadmap"]
            key = "edges" if "edges" in data else "links"
            g = nx.node_link_graph(data, edges=key)
    except OSError as err:
        raise InputError(f"{path}: cannot read roadmap: {err.strerror}") from err
    except (ValueError, KeyError, TypeError, nx.NetworkXError) as err:
        raise InputError(f"{path}: not a node-link JSON or GraphML roadmap: {err}") from err
    if g.number_of_nodes() == 0:
        raise InputError(f"{path}: the roadmap has no vertex")
    return _from_networkx(g, path)


def check_connected(rm: Roadmap, source: str) -> None:
    if not rm.is_strongly_connected():
        kind = "strongly connected" if rm.directed else "connected"
        raise InputError(f"{source}: the roadmap is not {kind}")
