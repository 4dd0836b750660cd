"""Values the fork server shares with every child forked after they were set (docs/runtime.md):
the fork server's ``share`` request stores into :data:`_SHARED`; a child reads with
:func:`shared`."""

from __future__ import annotations

from typing import Any

#: key -> value, filled in the fork server before it forks
_SHARED: dict[str, Any] = {}


def shared(key: str) -> Any | None:
    """The value shared under ``key`` before this process was forked (``None`` if none)."""
    return _SHARED.get(key)
