"""Errors raised by the area-patrol algorithms; each is a ``ValueError`` with a one-line message."""

from __future__ import annotations


class STPError(ValueError):
    """An area-patrol input that the algorithms cannot work with (one-line message)."""


class GridError(STPError):
    """A malformed grid, map or cost layer."""


class EmptyBlockGraphError(STPError):
    """No 2x2 block of the grid is fully free, so there is nothing to patrol."""


class DisconnectedBlockGraphError(STPError):
    """The fully free 2x2 blocks do not form one connected area."""


class InfeasibleError(STPError):
    """A request that has no solution (too many robots, an unreachable start point, ...)."""
