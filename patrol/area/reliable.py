"""Acknowledged sends with bounded exponential back-off, the retransmission half of the area
patrol's loss-tolerant echo flood (docs/area-patrol.md, "A flood that survives loss").

A pure table on an injected clock: :meth:`Outbox.sent` records a message the moment it goes
out, :meth:`Outbox.acked` forgets it when the receiver's acknowledgement comes back,
:meth:`Outbox.due` hands back every message whose retry time has passed (each retry doubles the
wait, up to ``max_s``), :meth:`Outbox.forget` drops everything queued for a peer known dead.
A message is named by ``(peer, what, origin, order)``: what is sent again is the same message,
so recording it twice keeps the first entry and its timer.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Generic, TypeVar

from netguide.runtime.backoff import Backoff

#: first wait before a retry, in seconds of the injected clock
FIRST_RETRY_S = 0.1
#: the longest wait between two retries
MAX_RETRY_S = 0.8

M = TypeVar("M")
Name = tuple[int, str, int, int]


@dataclass
class _Pending(Generic[M]):
    msg: M
    wait: Backoff


class Outbox(Generic[M]):
    """Messages sent and not yet acknowledged, with their retry times."""

    def __init__(self, first_s: float = FIRST_RETRY_S, max_s: float = MAX_RETRY_S) -> None:
        if not 0 < first_s <= max_s:
            raise ValueError(f"retry waits {first_s}, {max_s}: need 0 < first <= max")
        self.first_s = first_s
        self.max_s = max_s
        self.table: dict[Name, _Pending[M]] = {}

    def __len__(self) -> int:
        return len(self.table)

    def sent(self, name: Name, msg: M, now: float) -> None:
        """``msg`` (named ``name``) went out at ``now``: retry it until acknowledged."""
        if name not in self.table:
            wait = Backoff(base=self.first_s, cap=self.max_s)
            wait.reset(now)
            self.table[name] = _Pending(msg, wait)

    def acked(self, name: Name) -> bool:
        """The peer acknowledged ``name``; whether it was still waiting (False: a duplicate
        or stale acknowledgement, which changes nothing)."""
        return self.table.pop(name, None) is not None

    def due(self, now: float) -> list[M]:
        """The messages to send again at ``now``, oldest name first; their next retry waits
        twice as long as the last, at most ``max_s``."""
        out: list[M] = []
        for _, p in sorted(self.table.items(), key=lambda kv: kv[0]):
            if p.wait.due() <= now:
                p.wait.fired(now)
                out.append(p.msg)
        return out

    def next_due(self) -> float | None:
        """When the next retry falls due, or None when nothing waits for an acknowledgement."""
        return min((p.wait.due() for p in self.table.values()), default=None)

    def forget(self, peer: int) -> int:
        """``peer`` is known dead: stop retrying to it; how many messages were dropped."""
        gone = [n for n in self.table if n[0] == peer]
        for n in gone:
            del self.table[n]
        return len(gone)
