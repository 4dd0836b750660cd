"""Unary and pairwise payoffs (network-guided planning, navigate.md step 5).

Unary: ``f_i(pi) = C - len(pi)`` with ``C`` an upper bound on candidate lengths; the zero path
gets ``0`` (the seed; ``stay_payoff: zero``), or, with ``stay_payoff: wait``, the payoff of
waiting and then taking the shortest path, ``C - (d(s, g) + stay_cost)`` (the planner passes
it as ``stay_value``; ``0`` again once the robot has waited ``stay_patience`` cycles); it is
``C`` when the agent already stands on its goal and stays there (the goal path of length 0). A
path whose first move (after any waiting) goes back to the previous vertex has its payoff
multiplied by ``backtrack_factor``. ``extra`` adds to a path's length in the payoff (the
planner's ``keep_right``). A seeded noise in ``[0, noise)``, drawn by the owning node from
``(seed, cycle, robot)``, is added to every unary payoff and shipped with the candidates, so
every node uses the same numbers.

Pairwise: ``0`` when two paths are compatible over the next ``horizon`` moves (no vertex and no
swap conflict; a shorter path waits at its end), ``-M`` otherwise, ``M`` large and finite.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence

import numpy as np
import numpy.typing as npt

from netguide.nodes.candidates import Lane, RawCandidate
from netguide.nodes.params import PlannerParams
from netguide.nodes.protocol import Candidate, Report

#: the pairwise payoff of two colliding paths is ``-BIG_M`` (finite, never ``-inf``)
BIG_M = 1.0e6


def payoff_bound(n_vertices: int) -> float:
    """``C``: no candidate is longer than two shortest paths, each shorter than ``|V|``."""
    return float(2 * n_vertices)


def unary_payoffs(
    raw: Sequence[RawCandidate],
    *,
    prev: int | None,
    at_goal_stays: bool,
    stay_value: float = 0.0,
    bound: float,
    backtrack_factor: float,
    noise: float,
    seed: int,
    cycle: int,
    robot: int,
    extra: Sequence[float] | None = None,
) -> list[Candidate]:
    rng = np.random.default_rng([seed & 0xFFFFFFFF, cycle, robot])
    jitter = rng.uniform(0.0, noise, size=len(raw)) if noise > 0 else np.zeros(len(raw))
    more = extra if extra is not None else [0.0] * len(raw)
    out: list[Candidate] = []
    for c, e, x in zip(raw, jitter, more, strict=True):
        if c.length == 0:
            base = bound if at_goal_stays else stay_value
        else:
            base = bound - c.length - x
            first_move = next((v for v in c.prefix[1:] if v != c.prefix[0]), None)
            if prev is not None and first_move == prev:
                base *= backtrack_factor
        out.append(Candidate(prefix=c.prefix, length=c.length, payoff=float(base + e)))
    return out


def stay_value(
    r: Report,
    p: PlannerParams,
    *,
    bound: float,
    dist_goal: npt.NDArray[np.int32],
    lane: Lane | None,
) -> float:
    """The unary payoff of ``r``'s zero path: ``0`` (``stay_payoff: zero``), or that of waiting
    ``stay_cost`` cycles and then taking the shortest path (``wait``; with ``keep_right``,
    the way down the keep-right table, as the moving candidates are priced). A robot that
    has waited ``stay_patience`` cycles in a row values it at ``0`` again: below any move,
    a backtrack included, so a standoff where one robot must back away breaks."""
    v = r.vertex
    patient = p.stay_patience is None or r.waited < p.stay_patience
    if p.stay_payoff == "zero" or v is None or not patient:
        return 0.0
    dist = float(dist_goal[v])
    if lane is not None and np.isfinite(lane.dist[v]):
        dist = float(lane.dist[v])
    return bound - dist - p.stay_cost


def keep_right_costs(
    raw: Sequence[RawCandidate], lane: Lane, dist_goal: npt.NDArray[np.int32]
) -> list[float]:
    """``keep_right``, a traffic rule: entering a vertex left of the line from the agent's start
    to its goal costs ``1 + keep_right`` moves. Each candidate's payoff adds that for the
    left vertices of its prefix, and from the prefix's end what keeping right costs on to
    the goal (:meth:`Roadmap.keep_right_dist` less the plain distance ``dist_goal``); the zero
    path adds nothing here (with ``stay_payoff: wait`` the planner prices waiting on the
    keep-right table itself). Opposite flows then take different ways and pass each other
    without one backing away."""
    out: list[float] = []
    for c in raw:
        if c.length == 0:
            out.append(0.0)
            continue
        cost = lane.weight * sum(
            1 for a, b in zip(c.prefix, c.prefix[1:], strict=False) if b != a and lane.left[b]
        )
        end = c.prefix[-1]
        if np.isfinite(lane.dist[end]):
            cost += float(lane.dist[end]) - float(dist_goal[end])
        out.append(cost)
    return out


def prefixes(cands: Sequence[Candidate]) -> npt.NDArray[np.int64]:
    return np.asarray([c.prefix for c in cands], dtype=np.int64)


def conflicts(a: npt.NDArray[np.int64], b: npt.NDArray[np.int64]) -> npt.NDArray[np.bool_]:
    """``out[p, q]``: path ``a[p]`` and path ``b[q]`` (rows of positions, index 0 = now) collide
    within the horizon, by a vertex conflict at some step ``>= 1`` or a swap on some move."""
    pa = a[:, None, :]
    pb = b[None, :, :]
    vertex = (pa[..., 1:] == pb[..., 1:]).any(axis=2)
    swap = ((pa[..., 1:] == pb[..., :-1]) & (pa[..., :-1] == pb[..., 1:])).any(axis=2)
    return np.asarray(vertex | swap)


def pairwise(a: npt.NDArray[np.int64], b: npt.NDArray[np.int64]) -> npt.NDArray[np.float64]:
    """The pairwise payoff matrix ``f_ij`` (``0`` or ``-BIG_M``)."""
    return np.where(conflicts(a, b), -BIG_M, 0.0)


def pairwise_factors(
    rows: Sequence[int], prefix: Mapping[int, npt.NDArray[np.int64]]
) -> dict[tuple[int, int], npt.NDArray[np.float64]]:
    """``f_ij = pairwise(prefix[i], prefix[j])`` for every ``i`` in ``rows`` and every other
    agent ``j`` of ``prefix`` whose paths collide with one of ``i``'s, in ``(i, sorted j)``
    order; pairs without a conflict are left out. Each ``i`` is compared with the candidates
    of all agents at once, one step of the horizon at a time (the same equalities as
    :func:`conflicts`)."""
    others = sorted(prefix)
    widths = {prefix[j].shape[1] if prefix[j].ndim == 2 else -1 for j in others}
    if len(widths) != 1 or -1 in widths or any(prefix[i].ndim != 2 for i in rows):
        return _pairwise_each(rows, prefix, others)
    (h,) = widths
    every = np.concatenate([prefix[j] for j in others]).T  # (step, candidate)
    ends = np.cumsum([len(prefix[j]) for j in others]).tolist()
    starts = [0, *ends[:-1]]
    out: dict[tuple[int, int], npt.NDArray[np.float64]] = {}
    for i in rows:
        a = prefix[i]
        hit = np.zeros((len(a), every.shape[1]), dtype=bool)
        for t in range(1, h):
            at = a[:, t, None]
            hit |= at == every[t]
            hit |= (at == every[t - 1]) & (a[:, t - 1, None] == every[t])
        some = np.asarray(hit.any(axis=0))
        for j, lo, hi in zip(others, starts, ends, strict=True):
            if j != i and some[lo:hi].any():
                out[(i, j)] = np.where(hit[:, lo:hi], -BIG_M, 0.0)
    return out


def _pairwise_each(
    rows: Sequence[int], prefix: Mapping[int, npt.NDArray[np.int64]], others: Sequence[int]
) -> dict[tuple[int, int], npt.NDArray[np.float64]]:
    """:func:`pairwise_factors` one pair at a time (prefixes of different lengths)."""
    out: dict[tuple[int, int], npt.NDArray[np.float64]] = {}
    for i in rows:
        for j in others:
            if j == i:
                continue
            f = pairwise(prefix[i], prefix[j])
            if f.any():
                out[(i, j)] = f
    return out
