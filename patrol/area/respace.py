"""Re-spacing robots along the cycle by waiting only (STP §3.4.2 Lemma 6; §4 recovery).

Robots on the cycle all move at the same speed, so the only way to change their spacing is for
some to wait. Given the robots' phases (arc positions extrapolated to a common time), this finds
waits ``w_r >= 0`` after which they are exactly ``L / m`` apart, keeping their cyclic order (no
robot passes another), with the least largest wait: for each choice of the robot that takes the
first slot, the waits are ``q_j − j·L/m − min_i (q_i − i·L/m)`` over the unrolled phases
``q_j``; the choice with the smallest largest wait wins. The largest wait is the recovery (or
reorganisation) time. It is used for robot loss (``k -> k − 1``; the seed's bound ``L / 6``),
and after SingleRoundEvent and IsolatedEvent (IsolatedRecovery: the seed's "robot behind
advances" and "robots between each move one segment" are both order-keeping re-spacings, so the
least one is never slower; Lemmas 10 and 12 bound it by ``L / k``).
"""

from __future__ import annotations

from dataclasses import dataclass


@dataclass(frozen=True)
class Respacing:
    #: ``waits[r]`` for every robot given
    waits: dict[int, float]
    spacing: float

    @property
    def time(self) -> float:
        return max(self.waits.values(), default=0.0)


def respace(phases: dict[int, float], length: float, tol: float = 1e-9) -> Respacing:
    """Least-largest-wait re-spacing of robots with ``phases`` (mod ``length``)."""
    m = len(phases)
    if m == 0:
        return Respacing({}, length)
    g = length / m
    order = sorted(phases, key=lambda r: (phases[r] % length, r))
    p = [phases[r] % length for r in order]
    best: tuple[float, int, list[float]] | None = None
    for s in range(m):
        q = [p[(j + s) % m] + (length if j + s >= m else 0.0) for j in range(m)]
        d = [q[j] - j * g for j in range(m)]
        theta = min(d)
        waits = [x - theta for x in d]
        worst = max(waits)
        if best is None or worst < best[0] - tol:
            best = (worst, s, waits)
    if best is None:  # m > 0 always yields a choice
        raise ValueError("no robots")
    _, s, waits = best
    out = {order[(j + s) % m]: (0.0 if w < tol else w) for j, w in enumerate(waits)}
    return Respacing(out, g)
