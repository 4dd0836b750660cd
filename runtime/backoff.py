"""Bounded exponential back-off (docs/runtime.md, "Loss-tolerant control"): the orchestrator's
control messages and the area patrol's flood retries both wait by it.

A control message that may be lost is sent again until it is answered: after ``base`` s, then
after twice as long each time, never more than ``cap`` s apart. :meth:`Backoff.reset` starts
over from ``base`` (when the thing waited for changes).
"""

from __future__ import annotations

import time
from dataclasses import dataclass, field

#: first repeat after this many seconds, then twice as long each time, up to the cap
BASE_S = 0.1
CAP_S = 1.0


@dataclass
class Backoff:
    """When to send again: ``due()`` is the perf_counter time of the next repeat; ``fired()``
    records a repeat and doubles the wait."""

    base: float = BASE_S
    cap: float = CAP_S
    wait: float = field(init=False)
    at: float = field(init=False)
    repeats: int = field(init=False, default=0)

    def __post_init__(self) -> None:
        self.reset()

    def reset(self, now: float | None = None) -> None:
        self.wait = self.base
        self.at = (time.perf_counter() if now is None else now) + self.wait

    def due(self) -> float:
        return self.at

    def fired(self, now: float | None = None) -> None:
        self.repeats += 1
        self.wait = min(self.cap, 2.0 * self.wait)
        self.at = (time.perf_counter() if now is None else now) + self.wait
