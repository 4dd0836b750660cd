"""Occupancy grids and directional cost layers (STP, §3.2 "grid ... directed graph G = (V, E)").

The area is a grid of fine cells of the robot's tool size. Cells are ``(x, y)`` = (column, row);
row 0 is the first grid line of a map file, north is row − 1. Travel is directional: four cost
layers ``north, south, east, west`` of the grid's shape hold the cost (time) of leaving a cell in
that direction. An elevation layer with uphill/downhill factors can be turned into those layers.
"""

from __future__ import annotations

import enum
from dataclasses import dataclass
from pathlib import Path
from typing import TypeAlias

import numpy as np
import numpy.typing as npt

from netguide.patrol.area.errors import GridError

Cell: TypeAlias = tuple[int, int]
BoolArray: TypeAlias = npt.NDArray[np.bool_]
FloatArray: TypeAlias = npt.NDArray[np.float64]

#: movingai terrain characters a ground robot can cross
PASSABLE = frozenset(".GS")
#: every character a movingai map may use
MAP_CHARS = frozenset(".GS@OTW")


class Direction(enum.Enum):
    """A move between 4-neighbours; ``delta`` is ``(dx, dy)`` with north = row − 1."""

    NORTH = "north"
    SOUTH = "south"
    EAST = "east"
    WEST = "west"

    @property
    def delta(self) -> Cell:
        return _DELTAS[self]


_DELTAS: dict[Direction, Cell] = {
    Direction.NORTH: (0, -1),
    Direction.SOUTH: (0, 1),
    Direction.EAST: (1, 0),
    Direction.WEST: (-1, 0),
}


def direction_of(u: Cell, v: Cell) -> Direction:
    """The direction of the move ``u -> v`` between 4-neighbours."""
    delta = (v[0] - u[0], v[1] - u[1])
    for d, dd in _DELTAS.items():
        if dd == delta:
            return d
    raise GridError(f"cells {u} and {v} are not 4-neighbours")


@dataclass(frozen=True)
class Grid:
    """A fine occupancy grid: ``free[y, x]`` is True where a robot may be."""

    free: BoolArray

    def __post_init__(self) -> None:
        if self.free.ndim != 2 or self.free.size == 0:
            raise GridError(f"grid must be a non-empty 2-D array, got shape {self.free.shape}")
        self.free.setflags(write=False)

    @property
    def height(self) -> int:
        return int(self.free.shape[0])

    @property
    def width(self) -> int:
        return int(self.free.shape[1])

    def inside(self, c: Cell) -> bool:
        return 0 <= c[0] < self.width and 0 <= c[1] < self.height

    def is_free(self, c: Cell) -> bool:
        return self.inside(c) and bool(self.free[c[1], c[0]])

    def free_cells(self) -> list[Cell]:
        ys, xs = np.nonzero(self.free)
        return [(int(x), int(y)) for y, x in zip(ys, xs, strict=True)]

    def neighbours(self, c: Cell) -> list[tuple[Direction, Cell]]:
        """Free 4-neighbours of ``c`` with the direction of the move to each."""
        out = []
        for d, (dx, dy) in _DELTAS.items():
            v = (c[0] + dx, c[1] + dy)
            if self.is_free(v):
                out.append((d, v))
        return out


@dataclass(frozen=True)
class CostLayers:
    """Cost of leaving each cell in each direction, arrays of shape ``(height, width)``."""

    north: FloatArray
    south: FloatArray
    east: FloatArray
    west: FloatArray

    def __post_init__(self) -> None:
        shapes = {a.shape for a in self.layers().values()}
        if len(shapes) != 1:
            raise GridError(f"cost layers differ in shape: {sorted(shapes)}")
        for name, layer in self.layers().items():
            if not np.all(np.isfinite(layer)) or np.any(layer <= 0):
                raise GridError(f"cost layer {name!r} must be finite and > 0 everywhere")
            layer.setflags(write=False)

    @property
    def shape(self) -> tuple[int, int]:
        h, w = self.north.shape
        return int(h), int(w)

    def layers(self) -> dict[str, FloatArray]:
        return {"north": self.north, "south": self.south, "east": self.east, "west": self.west}

    def cost(self, u: Cell, v: Cell) -> float:
        """Cost of the move ``u -> v`` (4-neighbours)."""
        layer = self.layers()[direction_of(u, v).value]
        return float(layer[u[1], u[0]])


def uniform_costs(shape: tuple[int, int], value: float = 1.0) -> CostLayers:
    """Every move costs ``value``."""
    arrays = [np.full(shape, float(value)) for _ in range(4)]
    return CostLayers(*arrays)


def costs_from_elevation(
    elevation: npt.ArrayLike, uphill: float = 2.0, downhill: float = 0.5, base: float = 1.0
) -> CostLayers:
    """Cost layers from an elevation map: ``base + uphill·rise`` or ``base·(1 + downhill·drop)``.

    A move that climbs by ``h > 0`` costs ``base + uphill·h``; one that descends by ``h`` costs
    ``max(base·(1 − downhill·h), 0.1·base)`` (downhill is faster, never free). Moves off the grid
    keep ``base`` (they are never used).
    """
    z = np.asarray(elevation, dtype=float)
    if z.ndim != 2:
        raise GridError(f"elevation must be 2-D, got shape {z.shape}")
    if uphill < 0 or downhill < 0 or base <= 0:
        raise GridError("elevation factors must be uphill >= 0, downhill >= 0, base > 0")
    out: dict[str, FloatArray] = {}
    for d in Direction:
        dx, dy = d.delta
        nxt = np.full_like(z, np.nan)
        h, w = z.shape
        ys = slice(max(0, -dy), h - max(0, dy))
        xs = slice(max(0, -dx), w - max(0, dx))
        ys2 = slice(max(0, dy), h - max(0, -dy))
        xs2 = slice(max(0, dx), w - max(0, -dx))
        nxt[ys, xs] = z[ys2, xs2]
        rise = np.nan_to_num(nxt - z, nan=0.0)
        up = base + uphill * np.clip(rise, 0, None)
        down = np.maximum(base * (1.0 - downhill * np.clip(-rise, 0, None)), 0.1 * base)
        out[d.value] = np.where(rise >= 0, up, down)
    return CostLayers(out["north"], out["south"], out["east"], out["west"])


def parse_movingai_map(text: str, source: str = "<map>") -> Grid:
    """A movingai ``.map`` (``type``, ``height``, ``width``, ``map`` header, then the rows)."""
    lines = text.splitlines()
    header: dict[str, str] = {}
    i = 0
    while i < len(lines) and lines[i].strip().lower() != "map":
        parts = lines[i].split()
        if len(parts) == 2:
            header[parts[0].lower()] = parts[1]
        elif parts:
            raise GridError(f"{source}: bad header line {i + 1}: {lines[i]!r}")
        i += 1
    if i == len(lines):
        raise GridError(f"{source}: no 'map' line (not a movingai .map file)")
    try:
        height, width = int(header["height"]), int(header["width"])
    except (KeyError, ValueError) as err:
        raise GridError(f"{source}: header needs integer 'height' and 'width'") from err
    rows = [ln.rstrip("\r\n") for ln in lines[i + 1 : i + 1 + height]]
    if len(rows) != height or any(len(r) != width for r in rows):
        raise GridError(f"{source}: expected {height} rows of {width} characters")
    bad = {ch for r in rows for ch in r} - MAP_CHARS
    if bad:
        raise GridError(f"{source}: unknown map characters {''.join(sorted(bad))!r}")
    free = np.array([[ch in PASSABLE for ch in r] for r in rows], dtype=bool)
    return Grid(free)


def parse_text_grid(text: str, source: str = "<grid>") -> Grid:
    """A plain text grid: one line per row, ``.`` free and ``#`` or ``@`` blocked."""
    rows = [ln.rstrip() for ln in text.splitlines() if ln.strip()]
    if not rows:
        raise GridError(f"{source}: empty grid")
    width = len(rows[0])
    if any(len(r) != width for r in rows):
        raise GridError(f"{source}: rows have different lengths")
    bad = {ch for r in rows for ch in r} - set(".#@")
    if bad:
        raise GridError(f"{source}: unknown grid characters {''.join(sorted(bad))!r}")
    return Grid(np.array([[ch == "." for ch in r] for r in rows], dtype=bool))


def grid_from_array(array: npt.ArrayLike) -> Grid:
    """A grid from a 2-D array, non-zero (True) meaning free."""
    return Grid(np.asarray(array).astype(bool))


def load_grid(path: str | Path) -> Grid:
    """Load a ``.map`` (movingai), ``.npy`` (NumPy, non-zero = free) or text grid."""
    p = Path(path)
    try:
        if p.suffix == ".npy":
            return grid_from_array(np.load(p, allow_pickle=False))
        text = p.read_text()
    except (OSError, ValueError) as err:
        raise GridError(f"{p}: cannot read grid ({err})") from err
    if p.suffix == ".map" or text.lstrip().startswith("type"):
        return parse_movingai_map(text, str(p))
    return parse_text_grid(text, str(p))


def load_costs_npz(path: str | Path, shape: tuple[int, int]) -> CostLayers:
    """Cost layers from an ``.npz`` with arrays ``north, south, east, west`` of ``shape``.

    Alternatively the file may hold ``elevation`` (and optional scalars ``uphill``,
    ``downhill``, ``base``), turned into layers by :func:`costs_from_elevation`.
    """
    p = Path(path)
    try:
        data = np.load(p, allow_pickle=False)
    except (OSError, ValueError, EOFError) as err:
        raise GridError(f"{p}: cannot read cost layers ({err or 'empty file'})") from err
    if not isinstance(data, np.lib.npyio.NpzFile):
        raise GridError(f"{p}: not an .npz archive of named arrays")
    with data:
        arrays = {k: np.asarray(data[k], dtype=float) for k in data.files}
    if "elevation" in arrays:
        extra = {k: float(arrays[k]) for k in ("uphill", "downhill", "base") if k in arrays}
        layers = costs_from_elevation(arrays["elevation"], **extra)
    else:
        missing = [k for k in ("north", "south", "east", "west") if k not in arrays]
        if missing:
            raise GridError(f"{p}: missing cost arrays {', '.join(missing)}")
        try:
            layers = CostLayers(arrays["north"], arrays["south"], arrays["east"], arrays["west"])
        except GridError as err:
            raise GridError(f"{p}: {err}") from err
    if layers.shape != shape:
        raise GridError(f"{p}: cost layers have shape {layers.shape}, the map is {shape}")
    return layers
