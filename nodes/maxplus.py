"""Max-plus message passing on a coordination graph (network-guided planning, navigate.md
step 6; Kok & Vlassis, "Collaborative multiagent reinforcement learning by payoff propagation",
JMLR 2006).

    mu_ij(pi_j) = max_{pi_i} [ f_i(pi_i) + f_ij(pi_i, pi_j) + sum_{k in G(i) \\ j} mu_ki(pi_i) ]

:class:`LocalMaxPlus` holds the part of the graph one node computes: the directed edges
``i -> j`` leaving its own agents ``i``, with the incoming messages ``mu_ji`` beside them. All
messages of one node are updated together (synchronous, "parallel" schedule), vectorised over
edges with candidate sets padded to one width. Every message is normalised (its maximum
subtracted) and damped: ``mu <- d * mu_old + (1 - d) * mu_new``; without both, values drift
apart on loopy graphs.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence

import numpy as np
import numpy.typing as npt

#: stands for "not a candidate" in padded arrays (never wins a max)
_PAD = -1.0e30

Key = tuple[int, int]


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
        floor: float = 1.0e3,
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
        self.factor = np.zeros((e, k, k))
        self.valid_out = np.zeros((e, k), dtype=bool)
        for n, (i, j) in enumerate(self.keys):
            f = factors[(i, j)]
            self.factor[n, : f.shape[0], : f.shape[1]] = f
            self.valid_out[n, : f.shape[1]] = True
        self.incoming = np.zeros((e, k))
        self.outgoing = np.zeros((e, k))
        # internal edges: the reverse of (i, j) with j own is also one of ours
        self.internal = np.asarray([self.row.get((j, i), -1) for i, j in self.keys], dtype=np.int64)
        self.iterations = 0
        self.delta = float("inf")
        #: message values below ``-floor`` all mean "forbidden"; changes there are not counted
        #: towards convergence
        self.floor = float(floor)
        self._rows: dict[frozenset[int], list[tuple[Key, int, int]]] = {}
        #: iterations in a row in which no own agent changed its argmax choice
        self.stable = 0
        self._last_choice: dict[int, int] | None = None

    # -- messages --------------------------------------------------------------------------

    def receive(self, messages: Mapping[Key, Sequence[float]]) -> None:
        """Store incoming ``mu_ji`` (key ``(j, i)``, over the candidates of own agent ``i``)."""
        for (j, i), vec in messages.items():
            n = self.row.get((i, j))
            if n is None:
                continue
            v = np.asarray(vec, dtype=np.float64)
            self.incoming[n, : len(v)] = v

    def outgoing_to(self, receivers: frozenset[int]) -> dict[Key, tuple[float, ...]]:
        """The current messages ``mu_ij`` for agents ``j`` in ``receivers``, by key ``(i, j)``."""
        rows = self._rows.get(receivers)
        if rows is None:
            rows = [
                (key, n, int(self.valid_out[n].sum()))
                for n, key in enumerate(self.keys)
                if key[1] in receivers
            ]
            self._rows[receivers] = rows
        out = self.outgoing
        return {key: tuple(out[n, :w].tolist()) for key, n, w in rows}

    def beliefs(self) -> npt.NDArray[np.float64]:
        """``g_i = f_i + sum_k mu_ki`` for every own agent (rows in :attr:`own` order)."""
        b = self.unary.copy()
        if len(self.keys):
            inc = np.where(self.unary[self.src] > _PAD / 2, self.incoming, 0.0)
            np.add.at(b, self.src, inc)
        return b

    def step(self) -> float:
        """One synchronous iteration; returns the largest change of any outgoing message."""
        self.iterations += 1
        if not self.keys:
            self.delta = 0.0
            return 0.0
        self._sync_internal()
        b = self.beliefs()
        vec = b[self.src] - np.where(self.unary[self.src] > _PAD / 2, self.incoming, 0.0)
        new = (vec[:, :, None] + self.factor).max(axis=1)
        new = np.where(self.valid_out, new, _PAD)
        new -= new.max(axis=1, keepdims=True)
        new = np.where(self.valid_out, new, 0.0)
        upd = self.damping * self.outgoing + (1.0 - self.damping) * new
        lo = -self.floor
        delta = float(np.abs(np.maximum(upd, lo) - np.maximum(self.outgoing, lo)).max())
        self.outgoing = upd
        self.delta = delta
        choice = self.choice()
        self.stable = self.stable + 1 if choice == self._last_choice else 0
        self._last_choice = choice
        return delta

    def _sync_internal(self) -> None:
        """Internal messages: what our own agents sent each other in the last iteration."""
        mask = self.internal >= 0
        if mask.any():
            self.incoming[mask] = self.outgoing[self.internal[mask]]

    def choice(self) -> dict[int, int]:
        """``argmax_pi g_i(pi)`` for every own agent (lowest index among equals)."""
        self._sync_internal()
        b = self.beliefs()
        return {r: int(np.argmax(b[self.index[r]])) for r in self.own}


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
    mp = LocalMaxPlus(unary, factors, sizes, damping, floor)
    for _ in range(max_iterations):
        if mp.step() < eps:
            break
    return mp.choice(), mp.iterations
