"""Progress of the long commands (docs/interfaces.md, "Progress"): one reporter, which the
loops of ``run``, ``simulate``, the patrols and the benches call.

On a terminal (stderr a tty) :meth:`Reporter.step` keeps one line up to date, overwritten with
``\\r``; when stderr is piped it writes the same text as a plain line every ``every_s``
seconds (0: at every step), so a log shows the run moving without a line per cycle.
:meth:`Reporter.note` writes one plain line (``starting 75 processes``). The command line makes
the reporter and makes it the active one (:func:`reporting`); library code and tests that do
not get the quiet one, which writes nothing, and so do the processes forked from the
command (the benches' workers).
"""

from __future__ import annotations

import contextlib
import os
import sys
import time
from collections.abc import Callable, Iterator
from typing import TextIO

#: seconds between two plain progress lines when stderr is not a terminal
EVERY_S = 10.0
#: seconds between two redraws of the terminal line
REDRAW_S = 0.2


class Reporter:
    """Progress lines on ``stream`` (see the module docstring); ``quiet`` writes nothing."""

    def __init__(
        self,
        stream: TextIO | None = None,
        *,
        tty: bool | None = None,
        every_s: float = EVERY_S,
        quiet: bool = False,
        clock: Callable[[], float] = time.monotonic,
    ) -> None:
        self.stream = stream if stream is not None else sys.stderr
        self.tty = bool(tty if tty is not None else _isatty(self.stream))
        self.every_s = every_s
        self.quiet = quiet
        self.clock = clock
        self.t0 = clock()
        self.pid = os.getpid()
        self._last: float | None = None
        self._pending = 0  # width of the terminal line now shown (0: none)

    @property
    def active(self) -> bool:
        return not self.quiet

    def elapsed(self) -> float:
        """Seconds since the reporter was made."""
        return self.clock() - self.t0

    def note(self, text: str) -> None:
        """One plain line (a pending terminal line is ended first)."""
        if self.quiet:
            return
        self.done()
        self.stream.write(text + "\n")
        self.stream.flush()

    def step(self, text: str, *, force: bool = False) -> None:
        """The progress line ``text`` (with the elapsed time appended), drawn or written as
        the module docstring says; ``force`` writes it whatever the time since the last."""
        if self.quiet:
            return
        now = self.clock()
        gap = REDRAW_S if self.tty else self.every_s
        if not force and self._last is not None and now - self._last < gap:
            return
        if not force and self._last is None and not self.tty and now - self.t0 < gap:
            return
        self._last = now
        line = f"{text}  elapsed {now - self.t0:.0f} s"
        if self.tty:
            pad = " " * max(0, self._pending - len(line))
            self.stream.write("\r" + line + pad)
            self._pending = len(line)
        else:
            self.stream.write(line + "\n")
        self.stream.flush()

    def done(self) -> None:
        """End the terminal line, if one is shown."""
        if self._pending:
            self.stream.write("\n")
            self.stream.flush()
            self._pending = 0


def _isatty(stream: TextIO) -> bool:
    try:
        return stream.isatty()
    except (AttributeError, ValueError):
        return False


_QUIET = Reporter(quiet=True)
_active: list[Reporter] = [_QUIET]


def reporter() -> Reporter:
    """The active reporter: the quiet one outside :func:`reporting`, and in a process forked
    from the one that made it (a bench's worker reports through its parent's loop)."""
    rep = _active[-1]
    return rep if rep.pid == os.getpid() else _QUIET


@contextlib.contextmanager
def reporting(rep: Reporter) -> Iterator[Reporter]:
    """Make ``rep`` the active reporter for the ``with`` block; its line is ended on exit."""
    _active.append(rep)
    try:
        yield rep
    finally:
        _active.pop()
        rep.done()


def cycle_text(cycle: int, limit: int | None, **counts: str) -> str:
    """``cycle 12/980  arrived 30/50  ...``: a loop's progress text."""
    head = f"cycle {cycle}/{limit}" if limit is not None else f"cycle {cycle}"
    return "  ".join([head, *(f"{k.replace('_', ' ')} {v}" for k, v in counts.items())])
