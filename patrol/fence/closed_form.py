"""The seed's closed-form visit model of FOP.

Source: seed 001, §3.2 Eq. 1 (``time_p``: the time between the ``(n−1)``-th and ``n``-th visit
to a point) and Eq. 2 (the cyclic series it builds), §3.3.1 Eq. 3-4 (``avg_p``, ``sum_p``) and
Eq. 5-6 (the fence-wide sum and average), §3.3.2 (the worst interval, in the leftmost segment).

The formulas are transcribed as the seed writes them. They assume one speed ``v`` along the
whole fence (segments of length ``l / r``) and are *exact* only where the seed's derivation
holds; :mod:`netguide.patrol.fence.simulate` is the ground truth. They agree to floating-point
precision when ``o = 1`` (any ``d``) and when ``d`` is linear or zero (any ``r, o``). For a
non-linear ``d`` and ``o ≥ 2`` they depart, for three reasons (pinned in the tests and described
in ``docs/fence-patrol.md``):

1. the ``s_i − 1`` intervals of the right-to-left pass reuse the left-to-right terms
   ``d((k+p)·l/r) − d((k−1+p)·l/r)``; on the way back the robots have travelled
   ``(o − s_i + k − p)·l/r`` instead;
2. in the rightmost ``o − 1`` segments the robots collected at the fence's end leave one after
   another (the waiting rule), each restarting its deviation from zero;
3. when ``d`` is concave those late robots reach their base after ``T(o·l/r)``, and the
   synchronisation waits for them: the period itself grows.
"""

from __future__ import annotations

from netguide.patrol.fence.model import Patrol, Segment


class ClosedFormNotApplicable(ValueError):
    """The closed form assumes one speed along the whole fence."""


def _check(patrol: Patrol) -> None:
    if not patrol.fence.uniform:
        raise ClosedFormNotApplicable("the seed's closed form assumes one speed along the fence")


def _sv(patrol: Patrol, segment: Segment) -> int:
    if not 1 <= segment <= patrol.robots:
        raise ValueError(f"segment must be in 1..{patrol.robots}, got {segment}")
    return patrol.visited_by(segment)


def time_p(patrol: Patrol, segment: Segment, p: float, n: int) -> float:
    """Eq. 1: the time between visits ``n − 1`` and ``n`` (``n ≥ 1``) to point ``p`` of a segment.

    ``n mod 2s = 1`` is the visit after the turn at the left end of the segment, ``n mod 2s =
    s + 1`` (or ``s = 1``) the visit after the turn at the right, the others are visits by the
    neighbouring robots in the overlap.
    """
    _check(patrol)
    s = _sv(patrol, segment)
    d = patrol.motion.delay
    t = patrol.motion.turn
    o = patrol.overlap
    seg = patrol.segment_length
    v = patrol.fence.speed
    k = n % (2 * s)
    if k == 1:
        return 2 * seg * p / v + t + d(o * seg) - d((o - p) * seg) + d(p * seg)
    if k == (s + 1) % (2 * s) or s == 1:
        return (
            2 * (1 - p) * seg / v
            + 2 * (o - s) * seg / v
            + t
            + d(o * seg)
            - d((s + p - 1) * seg)
            + d((1 - p + o - s) * seg)
        )
    return seg / v + d(seg * (((n - 1) % s) + p)) - d(seg * (((n - 2) % s) + p))


def series(patrol: Patrol, segment: Segment, p: float) -> tuple[float, ...]:
    """Eq. 2: the cyclic series of the ``2·s_i`` times between visits, starting after the turn
    at the left end of the segment (``time_p`` for ``n = 1 .. 2·s_i``)."""
    s = _sv(patrol, segment)
    return tuple(time_p(patrol, segment, p, n) for n in range(1, 2 * s + 1))


def sum_p(patrol: Patrol, segment: Segment, p: float) -> float:
    """Eq. 4: the sum of one period of the series (the telescoped form the seed prints)."""
    _check(patrol)
    s = _sv(patrol, segment)
    d = patrol.motion.delay
    o = patrol.overlap
    seg = patrol.segment_length
    return (
        2 * o * seg / patrol.fence.speed
        + 2 * patrol.motion.turn
        + 2 * d(o * seg)
        - d(p * seg)
        - d((o - p) * seg)
        + d((s - 1 + p) * seg)
        + d((1 - p + o - s) * seg)
    )


def avg_p(patrol: Patrol, segment: Segment, p: float) -> float:
    """Eq. 3: the mean time between visits to the point, ``sum_p / (2·s_i)``."""
    return sum_p(patrol, segment, p) / (2 * _sv(patrol, segment))


def _sum_p_integral(patrol: Patrol, segment: Segment) -> float:
    """``∫_0^1 sum_p dp``, exactly: every ``d`` term is ``d(c ± p·l/r)``."""
    s = _sv(patrol, segment)
    d = patrol.motion.delay
    o = patrol.overlap
    seg = patrol.segment_length

    def mean_d(lo: float) -> float:  # ∫_0^1 d((lo + p)·seg) dp, also for d((lo + 1 − p)·seg)
        return d.integral(lo * seg, (lo + 1) * seg) / seg

    return (
        2 * o * seg / patrol.fence.speed
        + 2 * patrol.motion.turn
        + 2 * d(o * seg)
        - mean_d(0)
        - mean_d(o - 1)
        + mean_d(s - 1)
        + mean_d(o - s)
    )


def fence_sum(patrol: Patrol) -> float:
    """Eq. 5: ``Σ_i ∫_0^1 sum_p dp`` over the ``r`` segments (seconds)."""
    _check(patrol)
    return sum(_sum_p_integral(patrol, i) for i in range(1, patrol.robots + 1))


def fence_avg(patrol: Patrol) -> float:
    """Eq. 6 as printed: :func:`fence_sum` divided by the fence length ``l`` (seconds/metre).

    The printed normalisation mixes units (it integrates over the fraction ``p``, then divides
    by metres) and sums whole periods rather than mean intervals; it orders overlaps the same
    way only for equal ``s_i``. :func:`fence_mean_interval` is the fence-wide mean interval in
    seconds, which is what the optimiser uses.
    """
    return fence_sum(patrol) / patrol.fence.length


def fence_mean_interval(patrol: Patrol) -> float:
    """The mean over the fence of ``avg_p`` (Eq. 3 averaged along the length, seconds)."""
    _check(patrol)
    r = patrol.robots
    return sum(_sum_p_integral(patrol, i) / (2 * patrol.visited_by(i)) for i in range(1, r + 1)) / r


def worst_interval_leftmost(patrol: Patrol, p: float) -> float:
    """§3.3.2: the longest interval at point ``p`` of the leftmost segment (``s_1 = 1``)."""
    return time_p(patrol, 1, p, 2)


def worst_interval(patrol: Patrol) -> float:
    """§3.3.2: the worst interval on the fence, the supremum of :func:`worst_interval_leftmost`.

    With ``d`` non-decreasing every term is non-increasing in ``p``, so it is reached at
    ``p → 0``: ``2·o·l/(r·v) + t + 2·d(o·l/r) − d(0)``.
    """
    return worst_interval_leftmost(patrol, 0.0)


def worst_interval_middle(patrol: Patrol, p: float) -> float:
    """§3.3.2: the longest interval at point ``p`` of a middle segment (``s_i = o``), the
    maximum of the seed's three options."""
    _check(patrol)
    d = patrol.motion.delay
    o = patrol.overlap
    seg = patrol.segment_length
    v = patrol.fence.speed
    t = patrol.motion.turn
    first = 2 * seg * p / v + t + d(o * seg) - d((o - p) * seg) + d(p * seg)
    overlap = max(
        (seg / v + d((i + p) * seg) - d((i - 1 + p) * seg) for i in range(1, o)),
        default=0.0,
    )
    last = 2 * (1 - p) * seg / v + t + d(o * seg) - d((o - 1 + p) * seg) + d((1 - p) * seg)
    return max(first, overlap, last)
