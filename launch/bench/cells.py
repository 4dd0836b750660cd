"""The cells of a bench's rows: what one cell is (its label without the seed) and which seeds
each cell ran, for the honest header of ``bench.md`` (docs/bench.md, "netguide bench navigate")."""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any

#: the label keys that name a cell (the seed is not one)
CELL_KEYS = ("group", "map", "sensors", "robots", "penalty", "scen", "instance")


def _cell(row: dict[str, Any], keys: Sequence[str] = CELL_KEYS) -> tuple[Any, ...]:
    """A row's cell: its label without the seed."""
    skip = {"seed", "suite"}
    return tuple((k, row.get(k)) for k in keys if k not in skip and k in row)


def seeds_per_cell(rows: Sequence[dict[str, Any]], keys: Sequence[str] = CELL_KEYS) -> str:
    """The seeds the rows ran, per cell (the label ``keys``), as a phrase: ``2 seeds (1, 2)
    in 2 cells; 1 seed (1) in 2 cells``."""
    seeds: dict[tuple[Any, ...], set[Any]] = {}
    for r in rows:
        seeds.setdefault(_cell(r, keys), set()).add(r.get("seed"))
    groups: dict[tuple[Any, ...], int] = {}
    for got in seeds.values():
        key = tuple(sorted(got, key=str))
        groups[key] = groups.get(key, 0) + 1
    parts = []
    for key, cells in sorted(groups.items(), key=lambda kv: (-len(kv[0]), str(kv[0]))):
        shown = ", ".join(str(x) for x in key)
        parts.append(
            f"{len(key)} seed{'s' if len(key) != 1 else ''} ({shown}) in {cells} "
            f"cell{'s' if cells != 1 else ''}"
        )
    return "; ".join(parts) if parts else "no runs"
