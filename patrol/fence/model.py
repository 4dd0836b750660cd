"""The fence, the robots' motion model and the FOP parameters.

Source: seed 001 ("A Realistic Model of Frequency-Based Multi-Robot Polyline Patrolling"),
§3.2 (notation ``l, r, o, v, t`` and the travel time ``T(x) = x / v + d(x)``) and the project's
reading of it, ``docs/fence-patrol.md`` ("Setting", "Motion model").

A fence is an open polyline of length ``l`` measured from its left end. It may give a speed per
stretch; the ``r`` segments then have equal *travel time*, not equal length. The travel time of
a robot that starts from a standstill at ``a`` and moves monotonically to ``b`` is the time at
the stretch speeds plus the deviation ``d(|b - a|)``, a non-decreasing function of the distance
covered since the last halt (the seed resets the accumulated error when a robot halts and turns).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field, replace
from typing import Protocol, TypeAlias

import numpy as np
from numpy.typing import NDArray

FloatArray: TypeAlias = NDArray[np.float64]
Robot: TypeAlias = int  # 1 = leftmost
Segment: TypeAlias = int  # 1 = leftmost

#: positions closer than this fraction of the fence length count as the same point
POSITION_TOLERANCE = 1e-9


class Delay(Protocol):
    """A deviation function ``d(x)``: extra seconds after moving ``x`` metres from a standstill."""

    @property
    def spec(self) -> str:
        """The textual form accepted by ``--delay`` (for tables, ``table`` and the point count)."""
        ...

    def __call__(self, x: float) -> float: ...

    def many(self, x: FloatArray) -> FloatArray:
        """``d`` applied element-wise."""
        ...

    def integral(self, a: float, b: float) -> float:
        """``∫_a^b d(x) dx`` (exact; used by the seed's Eq. 5)."""
        ...


@dataclass(frozen=True)
class NoDelay:
    """``d ≡ 0``: the old motion model of the seed's reference [8]."""

    @property
    def spec(self) -> str:
        return "none"

    def __call__(self, x: float) -> float:
        return 0.0

    def many(self, x: FloatArray) -> FloatArray:
        return np.zeros_like(x, dtype=np.float64)

    def integral(self, a: float, b: float) -> float:
        return 0.0


@dataclass(frozen=True)
class LinearDelay:
    """``d(x) = a·x`` (equivalent to a slower speed; the closed form stays exact)."""

    a: float

    def __post_init__(self) -> None:
        _check_coefficient(self.a, "linear")

    @property
    def spec(self) -> str:
        return f"linear:{self.a:g}"

    def __call__(self, x: float) -> float:
        return self.a * x

    def many(self, x: FloatArray) -> FloatArray:
        return self.a * x

    def integral(self, a: float, b: float) -> float:
        return self.a * (b * b - a * a) / 2.0


@dataclass(frozen=True)
class QuadraticDelay:
    """``d(x) = a·x²``: a convex deviation (errors that grow faster with distance)."""

    a: float

    def __post_init__(self) -> None:
        _check_coefficient(self.a, "quadratic")

    @property
    def spec(self) -> str:
        return f"quadratic:{self.a:g}"

    def __call__(self, x: float) -> float:
        return self.a * x * x

    def many(self, x: FloatArray) -> FloatArray:
        return self.a * x * x

    def integral(self, a: float, b: float) -> float:
        return self.a * (b**3 - a**3) / 3.0


@dataclass(frozen=True)
class PowerDelay:
    """``d(x) = a·x^k``: convex for ``k > 1``, concave for ``0 < k < 1`` (e.g. a start-up lag)."""

    a: float
    k: float

    def __post_init__(self) -> None:
        _check_coefficient(self.a, "power")
        if not (math.isfinite(self.k) and self.k > 0):
            raise ValueError(f"power delay exponent must be positive, got {self.k!r}")

    @property
    def spec(self) -> str:
        return f"power:{self.a:g}:{self.k:g}"

    def __call__(self, x: float) -> float:
        return self.a * x**self.k

    def many(self, x: FloatArray) -> FloatArray:
        return np.asarray(self.a * np.power(x, self.k), dtype=np.float64)

    def integral(self, a: float, b: float) -> float:
        k1 = self.k + 1.0
        return self.a * (b**k1 - a**k1) / k1


@dataclass(frozen=True)
class TableDelay:
    """Measured ``(distance, seconds)`` points, interpolated piecewise linearly.

    As in the seed's experiment (§4.1, 10 measured distances). ``(0, 0)`` is added when the
    first distance is positive (no error before the robot has moved); beyond the last point the
    last slope is continued. Distances must increase and seconds must not decrease.
    """

    points: tuple[tuple[float, float], ...]
    xs: tuple[float, ...] = field(init=False, repr=False, compare=False)
    ys: tuple[float, ...] = field(init=False, repr=False, compare=False)

    def __post_init__(self) -> None:
        if not self.points:
            raise ValueError("delay table is empty")
        pts = [(float(x), float(y)) for x, y in self.points]
        for x, y in pts:
            if not (math.isfinite(x) and math.isfinite(y)) or x < 0 or y < 0:
                raise ValueError(f"delay table point ({x:g}, {y:g}) must be finite and >= 0")
        if pts[0][0] > 0:
            pts.insert(0, (0.0, 0.0))
        for (x0, y0), (x1, y1) in zip(pts, pts[1:], strict=False):
            if x1 <= x0:
                raise ValueError(f"delay table distances must increase ({x0:g} then {x1:g})")
            if y1 < y0:
                raise ValueError(
                    f"delay table seconds must not decrease ({y0:g} at {x0:g}, {y1:g} at {x1:g})"
                )
        if len(pts) == 1:
            pts.append((pts[0][0] + 1.0, pts[0][1]))
        object.__setattr__(self, "xs", tuple(p[0] for p in pts))
        object.__setattr__(self, "ys", tuple(p[1] for p in pts))

    @property
    def spec(self) -> str:
        return f"table({len(self.points)} points)"

    @property
    def _slope(self) -> float:
        return (self.ys[-1] - self.ys[-2]) / (self.xs[-1] - self.xs[-2])

    def __call__(self, x: float) -> float:
        if x >= self.xs[-1]:
            return self.ys[-1] + self._slope * (x - self.xs[-1])
        return float(np.interp(x, self.xs, self.ys))

    def many(self, x: FloatArray) -> FloatArray:
        inside = np.interp(x, self.xs, self.ys)
        beyond = self.ys[-1] + self._slope * (x - self.xs[-1])
        return np.asarray(np.where(x >= self.xs[-1], beyond, inside), dtype=np.float64)

    def integral(self, a: float, b: float) -> float:
        if b < a:
            return -self.integral(b, a)
        knots = sorted({a, b, *(x for x in self.xs if a < x < b)})
        values = [self(x) for x in knots]
        return sum(
            (x1 - x0) * (y0 + y1) / 2.0
            for x0, x1, y0, y1 in zip(knots, knots[1:], values, values[1:], strict=False)
        )


def _check_coefficient(a: float, name: str) -> None:
    if not (math.isfinite(a) and a >= 0):
        raise ValueError(f"{name} delay coefficient must be finite and >= 0, got {a!r}")


@dataclass(frozen=True)
class Stretch:
    """A stretch of fence with its own speed (metres, metres per second)."""

    length: float
    speed: float


@dataclass(frozen=True)
class Fence:
    """An open fence ``[0, length]``; one speed, or a speed per stretch (left to right)."""

    length: float
    speed: float
    stretches: tuple[Stretch, ...] = ()

    def __post_init__(self) -> None:
        if not (math.isfinite(self.length) and self.length > 0):
            raise ValueError(f"fence length must be positive, got {self.length!r}")
        if not (math.isfinite(self.speed) and self.speed > 0):
            raise ValueError(f"speed must be positive, got {self.speed!r}")
        if self.stretches:
            for s in self.stretches:
                if not (s.length > 0 and s.speed > 0):
                    raise ValueError(f"stretch {s} needs a positive length and speed")
            total = sum(s.length for s in self.stretches)
            if abs(total - self.length) > POSITION_TOLERANCE * self.length:
                raise ValueError(f"stretches add up to {total:g} m, the fence is {self.length:g} m")

    @classmethod
    def from_stretches(cls, stretches: tuple[Stretch, ...]) -> Fence:
        """A fence made of stretches; ``speed`` becomes the mean speed (length / pure time)."""
        length = sum(s.length for s in stretches)
        pure = sum(s.length / s.speed for s in stretches)
        return cls(length=length, speed=length / pure, stretches=stretches)

    @property
    def uniform(self) -> bool:
        """One speed everywhere (the seed's closed form assumes this)."""
        return len({s.speed for s in self.stretches}) <= 1

    @property
    def _knots(self) -> tuple[FloatArray, FloatArray]:
        xs = np.concatenate([[0.0], np.cumsum([s.length for s in self.stretches])])
        us = np.concatenate([[0.0], np.cumsum([s.length / s.speed for s in self.stretches])])
        xs[-1] = self.length
        return xs, us

    def _speed(self) -> float:
        return self.stretches[0].speed if self.stretches else self.speed

    @property
    def pure_time(self) -> float:
        """Time to run the whole fence at the stretch speeds, without deviation."""
        if self.uniform:
            return self.length / self._speed()
        return float(self._knots[1][-1])

    def pure_times(self, a: float, x: FloatArray) -> FloatArray:
        """Time at the stretch speeds from ``a`` to every ``x`` (either direction)."""
        if self.uniform:
            return np.abs(x - a) / self._speed()
        xs, us = self._knots
        return np.asarray(np.abs(np.interp(x, xs, us) - np.interp(a, xs, us)), dtype=np.float64)

    def pure_between(self, a: float, b: float) -> float:
        if self.uniform:
            return abs(b - a) / self._speed()
        return float(self.pure_times(a, np.array([b]))[0])

    def boundaries(self, segments: int) -> tuple[float, ...]:
        """The ``segments + 1`` cut points into segments of equal travel time."""
        if self.uniform:
            step = self.length / segments
            return tuple([k * step for k in range(segments)] + [self.length])
        xs, us = self._knots
        cuts = np.interp(np.linspace(0.0, us[-1], segments + 1), us, xs)
        cuts[0], cuts[-1] = 0.0, self.length
        return tuple(float(c) for c in cuts)


@dataclass(frozen=True)
class Motion:
    """Turn time ``t`` (seconds) and deviation ``d``; the speed belongs to the fence."""

    turn: float
    delay: Delay = field(default_factory=NoDelay)

    def __post_init__(self) -> None:
        if not (math.isfinite(self.turn) and self.turn >= 0):
            raise ValueError(f"turn time must be >= 0, got {self.turn!r}")


@dataclass(frozen=True)
class Patrol:
    """``r`` robots running FOP with overlap ``o`` on a fence under a motion model."""

    fence: Fence
    robots: int
    overlap: int
    motion: Motion

    def __post_init__(self) -> None:
        if self.robots < 1:
            raise ValueError(f"need at least one robot, got {self.robots}")
        if not 1 <= self.overlap <= self.robots:
            raise ValueError(f"overlap must be in 1..{self.robots}, got {self.overlap}")

    @property
    def boundaries(self) -> tuple[float, ...]:
        return self.fence.boundaries(self.robots)

    @property
    def segment_length(self) -> float:
        """``l / r`` (the length of every segment when the speed is uniform)."""
        return self.fence.length / self.robots

    def travel_time(self, a: float, b: float) -> float:
        """``T``: from a standstill at ``a`` to ``b``, at the stretch speeds plus ``d(|b - a|)``."""
        return self.fence.pure_between(a, b) + self.motion.delay(abs(b - a))

    def visited_by(self, segment: Segment) -> int:
        """``s_i``: robots visiting segment ``i`` (``min(i, o)``; the spec's edge segments)."""
        return min(segment, self.overlap)

    def locate(self, at: float) -> tuple[Segment, float]:
        """Segment ``i`` and fraction ``p ∈ [0, 1)`` of the point ``at`` metres from the left.

        The fence's right end is segment ``r`` at ``p = 1``.
        """
        if not 0.0 <= at <= self.fence.length:
            raise ValueError(f"point {at:g} m is off the fence [0, {self.fence.length:g}]")
        cuts = self.boundaries
        tol = POSITION_TOLERANCE * self.fence.length
        for i in range(self.robots, 0, -1):
            if at >= cuts[i - 1] - tol:
                p = (at - cuts[i - 1]) / (cuts[i] - cuts[i - 1])
                return i, min(max(p, 0.0), 1.0)
        return 1, 0.0  # unreachable: at >= 0 = cuts[0]

    def with_overlap(self, overlap: int) -> Patrol:
        return replace(self, overlap=overlap)

    def with_robots(self, robots: int, overlap: int | None = None) -> Patrol:
        return replace(self, robots=robots, overlap=self.overlap if overlap is None else overlap)

    def with_turn(self, turn: float) -> Patrol:
        return replace(self, motion=replace(self.motion, turn=turn))

    def old(self) -> Patrol:
        """The old model of the seed's [8]: the same robots with ``d ≡ 0``."""
        return replace(self, motion=replace(self.motion, delay=NoDelay()))
