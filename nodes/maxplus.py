"""Max-plus message passing on a coordination graph (network-guided planning, navigate.md
step 6; Kok & Vlassis, "Collaborative multiagent reinforcement learning by payoff propagation",
JMLR 2006).

    mu_ij(pi_j) = max_{pi_i} [ f_i(pi_i) + f_ij(pi_i, pi_j) + sum_{k in G(i) \\ j} mu_ki(pi_i) ]

:class:`LocalMaxPlus` holds the part of the graph one node computes: the directed edges
``i -> j`` leaving its own agents ``i``, with the incoming messages ``mu_ji`` beside them. All
messages of one node are updated together (synchronous, "parallel" schedule), vectorised over
edges with candidate sets padded to one width. When every factor is non-positive (the rule:
``0`` or ``-BIG_M``), a column whose best row pays ``0`` takes that row's value and only the
other columns are maximised over their rows (:func:`nonpositive_max`, bit for bit the dense
result). Every message is normalised (its maximum subtracted) and damped:
``mu <- d * mu_old + (1 - d) * mu_new``; without both, values drift apart on loopy graphs.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence

import numpy as np
import numpy.typing as npt

from netguide.nodes.protocol import PAIR_BYTES, PAIR_DTYPE, VALUE_DTYPE

#: stands for "not a candidate" in padded arrays (never wins a max)
_PAD = -1.0e30

Key = tuple[int, int]

_NO_INDEX: npt.NDArray[np.intp] = np.zeros(0, dtype=np.intp)


class LocalMaxPlus:
    """The max-plus state of one node.

    ``unary[i]`` are the unary payoffs of own agent ``i``; ``factors[(i, j)]`` the pairwise
    matrix of own agent ``i`` (rows) with agent ``j`` (columns; own or a neighbour node's).
    Incoming messages for edges whose ``j`` is not own arrive with :meth:`receive`.
    """

    def __init__(
        self,
        unary: Mapping[int, npt.NDArray[np.float64]],
        factors: Mapping[Key, npt.NDArray[np.float64]],
        sizes: Mapping[int, int],
        damping: float,
        *,
        floor: float = 1.0e3,
        labels: Mapping[int, Sequence[int]] | None = None,
    ) -> None:
        self.own = sorted(unary)
        self.index = {r: k for k, r in enumerate(self.own)}
        self.keys: list[Key] = sorted(factors)
        self.row = {key: e for e, key in enumerate(self.keys)}
        self.damping = float(damping)
        widths = [len(u) for u in unary.values()] + [sizes[j] for _, j in self.keys] + [1]
        k = max(widths)
        a, e = len(self.own), len(self.keys)
        self.width = k
        self.unary = np.full((a, k), _PAD)
        for r, u in unary.items():
            self.unary[self.index[r], : len(u)] = u
        self.src = np.asarray([self.index[i] for i, _ in self.keys], dtype=np.int64)
        factor = np.zeros((e, k, k))
        self.valid_out = np.zeros((e, k), dtype=bool)
        for n, (i, j) in enumerate(self.keys):
            f = factors[(i, j)]
            factor[n, : f.shape[0], : f.shape[1]] = f
            self.valid_out[n, : f.shape[1]] = True
        self.factor = factor
        #: every factor is non-positive with no ``-0.0`` (the rule: ``0`` or ``-BIG_M``), so a
        #: column whose best row pays ``0.0`` needs no maximum (:func:`nonpositive_max`)
        self.nonpositive = bool(((factor < 0.0) | ((factor == 0.0) & ~np.signbit(factor))).all())
        #: the factors transposed (column, row), so that a column's rows are adjacent, and
        #: where they are not 0
        self._factor_t = (
            np.ascontiguousarray(factor.transpose(0, 2, 1)) if self.nonpositive else factor
        )
        self._paying = factor != 0.0 if self.nonpositive else np.zeros((0, k, k), dtype=bool)
        self._edges = np.arange(e)
        self.incoming = np.zeros((e, k))
        self.outgoing = np.zeros((e, k))
        # internal edges: the reverse of (i, j) with j own is also one of ours
        self.internal = np.asarray([self.row.get((j, i), -1) for i, j in self.keys], dtype=np.int64)
        self.iterations = 0
        self.delta = float("inf")
        #: message values below ``-floor`` all mean "forbidden"; changes there are not counted
        #: towards convergence
        self.floor = float(floor)
        #: receivers -> (packed pairs, flat indices of their values in ``outgoing``)
        self._rows: dict[frozenset[int], tuple[bytes, npt.NDArray[np.intp]]] = {}
        #: a sender's packed pairs -> where its values go (see :meth:`_scatter_plan`)
        self._scatter: dict[
            bytes, tuple[npt.NDArray[np.intp], npt.NDArray[np.intp] | None, int]
        ] = {}
        #: iterations in a row in which no own agent changed the label of its argmax choice
        #: (``labels[i][c]``, default ``c``: the candidate itself)
        self.stable = 0
        self._last_choice: npt.NDArray[np.intp] | None = None
        self._labels = np.tile(np.arange(k, dtype=np.intp), (a, 1))
        for r, lab in (labels or {}).items():
            if r in self.index and len(lab):
                self._labels[self.index[r], : len(lab)] = np.asarray(lab, dtype=np.intp)
        self._agents = np.arange(a)
        # constant over the iterations: which incoming values count (the receiving agent has
        # that candidate), the internal edges, each agent's edges in order, and a scratch
        # buffer for the (edge, row, column) sums
        self._live = self.unary[self.src] > _PAD / 2
        mask = self.internal >= 0
        self._int_dst = np.flatnonzero(mask)
        self._int_src = self.internal[mask]
        per_agent: list[list[int]] = [[] for _ in self.own]
        for n, s in enumerate(self.src.tolist()):
            per_agent[s].append(n)
        self._depth = max((len(x) for x in per_agent), default=0)
        # the terms of each agent's belief, gathered from ``_terms`` (rows: the unary payoffs,
        # the incoming messages, one row of -0.0): its unary payoffs, then its edges' messages
        # in edge order, then -0.0 up to the largest count
        self._terms = np.concatenate([self.unary, np.zeros((e, k)), np.full((1, k), -0.0)])
        self._slots = np.full((a, 1 + self._depth), a + e, dtype=np.intp)
        for s, ns in enumerate(per_agent):
            self._slots[s, 0] = s
            self._slots[s, 1 : 1 + len(ns)] = np.asarray(ns, dtype=np.intp) + a
        #: the dense path's (edge, row, column) sums, allocated when first needed
        self._buf: npt.NDArray[np.float64] | None = None

    # -- messages --------------------------------------------------------------------------

    def receive(self, pairs: bytes, values: bytes) -> None:
        """Store incoming messages ``mu_ji`` over the candidates of own agents ``i``, packed as
        in :class:`~netguide.nodes.protocol.MaxPlusBatch`: ``(j, i, width)`` triplets and
        their values. Messages for edges this node does not hold, or wider than its candidate
        sets, are ignored; so is a batch whose values do not match its widths."""
        plan = self._scatter.get(pairs)
        if plan is None:
            plan = self._scatter_plan(pairs)
            if len(self._scatter) >= 64:  # one entry per sender and cycle is the rule
                self._scatter.clear()
            self._scatter[pairs] = plan
        dst, src, total = plan
        if total < 0 or len(values) != total * VALUE_DTYPE.itemsize:
            return
        vals = np.frombuffer(values, dtype=VALUE_DTYPE)
        self.incoming.put(dst, vals if src is None else vals[src])

    def _scatter_plan(
        self, pairs: bytes
    ) -> tuple[npt.NDArray[np.intp], npt.NDArray[np.intp] | None, int]:
        """Where the values of a batch with these ``pairs`` go in :attr:`incoming` (flat
        indices), which of them (``None``: all, in order) and how many values it carries
        (``-1``: malformed)."""
        if len(pairs) % PAIR_BYTES:
            return _NO_INDEX, None, -1
        k = self.width
        at = 0
        spans: dict[int, tuple[int, int]] = {}  # row -> (offset, width); a repeat replaces
        for j, i, w in np.frombuffer(pairs, dtype=PAIR_DTYPE).reshape(-1, 3).tolist():
            if w < 0:
                return _NO_INDEX, None, -1
            n = self.row.get((i, j))
            if n is not None and w <= k:
                spans[n] = (at, w)
            at += w
        if not spans:
            return _NO_INDEX, _NO_INDEX, at
        dst = np.concatenate([n * k + np.arange(w) for n, (_, w) in spans.items()])
        src = np.concatenate([o + np.arange(w) for o, w in spans.values()])
        if len(src) == at and (src == np.arange(at)).all():
            return dst, None, at
        return dst, src, at

    def outgoing_to(self, receivers: frozenset[int]) -> tuple[bytes, bytes]:
        """The current messages ``mu_ij`` for agents ``j`` in ``receivers``, packed as in
        :class:`~netguide.nodes.protocol.MaxPlusBatch`: ``(pairs, values)``, in key order.
        ``pairs`` is the same bytes object every call for the same receivers."""
        plan = self._rows.get(receivers)
        if plan is None:
            sel = [n for n, key in enumerate(self.keys) if key[1] in receivers]
            widths = self.valid_out[sel].sum(axis=1).tolist() if sel else []
            trip = np.asarray(
                [(*self.keys[n], w) for n, w in zip(sel, widths, strict=True)], dtype=PAIR_DTYPE
            ).reshape(-1, 3)
            k = self.width
            idx = (
                np.concatenate([n * k + np.arange(w) for n, w in zip(sel, widths, strict=True)])
                if sel
                else _NO_INDEX
            )
            plan = (trip.tobytes(), idx)
            self._rows[receivers] = plan
        pairs, idx = plan
        return pairs, self.outgoing.take(idx).astype(VALUE_DTYPE, copy=False).tobytes()

    # -- iteration -------------------------------------------------------------------------

    def _incoming_live(self) -> npt.NDArray[np.float64]:
        """Incoming messages, zero where the receiving agent has no such candidate."""
        return np.where(self._live, self.incoming, 0.0)

    def _beliefs(self, inc: npt.NDArray[np.float64]) -> npt.NDArray[np.float64]:
        """``f_i + sum_k mu_ki``, each agent's messages added one after the other in edge
        order (as ``np.add.at`` does); a missing slot adds ``-0.0``, which leaves every
        float, signed zeros included, as it is."""
        if not self._depth:
            return self.unary.copy()
        a = len(self.own)
        self._terms[a : a + len(inc)] = inc
        # accumulate adds strictly one term after the other (out[d] = out[d - 1] + x[d])
        return np.add.accumulate(self._terms[self._slots], axis=1)[:, -1]

    def beliefs(self) -> npt.NDArray[np.float64]:
        """``g_i = f_i + sum_k mu_ki`` for every own agent (rows in :attr:`own` order)."""
        if not self.keys:
            return self.unary.copy()
        return self._beliefs(self._incoming_live())

    def step(self) -> float:
        """One synchronous iteration; returns the largest change of any outgoing message."""
        self.iterations += 1
        if not self.keys:
            self.delta = 0.0
            return 0.0
        self._sync_internal()
        inc = self._incoming_live()
        b = self._beliefs(inc)
        vec = b[self.src] - inc
        new = self._maximise(vec)
        new = np.where(self.valid_out, new, _PAD)
        new -= new.max(axis=1, keepdims=True)
        new = np.where(self.valid_out, new, 0.0)
        upd = self.damping * self.outgoing + (1.0 - self.damping) * new
        lo = -self.floor
        delta = float(np.abs(np.maximum(upd, lo) - np.maximum(self.outgoing, lo)).max())
        self.outgoing = upd
        self.delta = delta
        choice = self._labels[self._agents, self._argmax()]
        last = self._last_choice
        self.stable = self.stable + 1 if last is not None and np.array_equal(choice, last) else 0
        self._last_choice = choice
        return delta

    def _maximise(self, vec: npt.NDArray[np.float64]) -> npt.NDArray[np.float64]:
        """``max_{pi_i} [vec(pi_i) + f_ij(pi_i, pi_j)]`` for every edge and column ``pi_j``."""
        if self.nonpositive:
            out = nonpositive_max(vec, self._paying, self._factor_t, self._edges)
            if out is not None:
                return out
        if self._buf is None:
            self._buf = np.empty(self.factor.shape)
        return np.add(vec[:, :, None], self.factor, out=self._buf).max(axis=1)

    def _sync_internal(self) -> None:
        """Internal messages: what our own agents sent each other in the last iteration."""
        if len(self._int_dst):
            self.incoming[self._int_dst] = self.outgoing[self._int_src]

    def _argmax(self) -> npt.NDArray[np.intp]:
        """``argmax_pi g_i(pi)`` for every own agent, in :attr:`own` order."""
        self._sync_internal()
        return np.argmax(self.beliefs(), axis=1)

    def choice(self) -> dict[int, int]:
        """``argmax_pi g_i(pi)`` for every own agent (lowest index among equals)."""
        return dict(zip(self.own, self._argmax().tolist(), strict=True))


def nonpositive_max(
    vec: npt.NDArray[np.float64],
    paying: npt.NDArray[np.bool_],
    factor_t: npt.NDArray[np.float64],
    edges: npt.NDArray[np.intp],
) -> npt.NDArray[np.float64] | None:
    """``out[n, q] = max_p (vec[n, p] + factor[n, p, q])``, bit for bit as the dense sum and
    maximum compute it, without forming the (edge, row, column) sums, for factors that are
    non-positive and hold no ``-0.0``; ``None`` if some ``vec[n]`` has no finite maximum.

    With ``factor <= 0`` (and rounding monotone) no sum exceeds its ``vec[n, p]``, so where
    the row ``t`` holding the maximum ``m`` of ``vec[n]`` pays ``+0.0`` for column ``q`` (the
    rule: conflicts are rare), the maximum is ``m + 0.0``, and no other sum equal to it is a
    ``-0.0`` (that needs a ``-0.0`` factor). Only the other columns are summed over all their
    rows. ``paying`` is ``factor != 0``, ``factor_t`` is ``factor`` with rows and columns
    swapped, ``edges`` is ``arange(len(vec))``."""
    top = vec.argmax(axis=1)
    best = vec[edges, top]
    if not np.isfinite(best).all():
        return None
    out = np.repeat(best[:, None] + 0.0, vec.shape[1], axis=1)
    en, qn = np.nonzero(paying[edges, top])
    if len(en):
        out[en, qn] = (vec[en] + factor_t[en, qn]).max(axis=1)
    return out


def solve(
    unary: Mapping[int, npt.NDArray[np.float64]],
    factors: Mapping[Key, npt.NDArray[np.float64]],
    *,
    damping: float = 0.5,
    max_iterations: int = 100,
    eps: float = 1e-6,
    floor: float = 1.0e3,
) -> tuple[dict[int, int], int]:
    """Max-plus over a whole coordination graph in one place (all agents own): the reference
    the tests compare with brute force. ``factors`` must hold both ``(i, j)`` and ``(j, i)``
    (transposed). Returns the choices and the iterations run."""
    sizes = {r: len(u) for r, u in unary.items()}
    mp = LocalMaxPlus(unary, factors, sizes, damping, floor=floor)
    for _ in range(max_iterations):
        if mp.step() < eps:
            break
    return mp.choice(), mp.iterations
