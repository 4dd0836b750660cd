"""Values a process inherits from the fork server that forked it (runtime.md, "Start-up").

The fork server (``netguide.launch.deploy.forkserver``) answers a ``share`` request by storing
the value here; every child forked afterwards inherits the store (copy-on-write pages, no
pickling per child) and reads it with :func:`shared`. A deployment shares its read-only world
(roadmap, sensor network, problem) once, before forking the nodes and robots.
"""

from __future__ import annotations

from typing import Any

#: values shared with every child forked after they were set
_SHARED: dict[str, Any] = {}


def share(key: str, value: Any) -> None:
    """Store ``value`` under ``key`` for the children forked from now on."""
    _SHARED[key] = value


def shared(key: str) -> Any | None:
    """The value shared under ``key`` before this process was forked (``None`` if none)."""
    return _SHARED.get(key)
