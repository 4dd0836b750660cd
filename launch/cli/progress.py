"""The progress options of the long commands and the reporter they make
(docs/interfaces.md, "Progress")."""

from __future__ import annotations

import argparse
import sys

from netguide.launch.errors import InputError
from netguide.launch.progress import EVERY_S, Reporter


def progress_args(p: argparse.ArgumentParser) -> None:
    """``-q/--quiet`` and ``--progress-every``."""
    p.add_argument(
        "-q", "--quiet", action="store_true", help="no progress lines (the final lines stay)"
    )
    p.add_argument(
        "--progress-every",
        type=float,
        default=EVERY_S,
        metavar="SECONDS",
        help=f"when stderr is not a terminal, a progress line every SECONDS (default {EVERY_S:g}"
        "; 0: every cycle)",
    )


def reporter_of(args: argparse.Namespace) -> Reporter:
    """The reporter of a command's options (on stderr)."""
    every = getattr(args, "progress_every", EVERY_S)
    if every < 0:
        raise InputError(f"--progress-every {every:g}: must be 0 or more seconds")
    return Reporter(sys.stderr, every_s=every, quiet=bool(getattr(args, "quiet", False)))
