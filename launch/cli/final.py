"""The last lines of a long command (docs/interfaces.md, "Progress"): its figures, then where
its run directory and its page are. Every command that writes a run or bench folder ends with
:func:`final_lines`, so the pointers are the same everywhere."""

from __future__ import annotations

import sys
from collections.abc import Sequence
from pathlib import Path
from typing import TextIO

#: the page of a run or bench folder, in the order looked for
PAGES: tuple[str, ...] = ("report.html", "bench.html", "report/index.html")


def page_of(folder: Path, names: Sequence[str] = PAGES) -> Path | None:
    """The page written into ``folder`` (``None``: none)."""
    for name in names:
        if (folder / name).is_file():
            return folder / name
    return None


def final_lines(
    figures: str | None, folder: Path, *, what: str = "run directory", stream: TextIO | None = None
) -> None:
    """Print ``figures`` (one line, if any), then ``<what>: <folder>`` and ``page: <page>``
    (when the folder has one) on ``stream`` (default stdout)."""
    out = stream if stream is not None else sys.stdout
    if figures:
        print(figures, file=out)
    print(f"{what}: {folder}", file=out)
    page = page_of(folder)
    if page is not None:
        print(f"page: {page}", file=out)
