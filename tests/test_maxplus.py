"""Max-plus: exact on trees (against brute force), sane on loops."""

import itertools

import numpy as np
from hypothesis import given, settings
from hypothesis import strategies as st

from netguide.nodes.maxplus import LocalMaxPlus, solve
from netguide.nodes.payoffs import BIG_M


def _random_tree(rng, n):
    return [(int(rng.integers(0, i)), i) for i in range(1, n)]


def _problem(rng, n, edges, k):
    unary = {i: rng.normal(size=int(rng.integers(1, k + 1))) for i in range(n)}
    factors = {}
    for i, j in edges:
        f = np.where(rng.random((len(unary[i]), len(unary[j]))) < 0.3, -BIG_M, 0.0)
        f += rng.normal(size=f.shape) * 0.5
        factors[(i, j)] = f
        factors[(j, i)] = f.T.copy()
    return unary, factors


def _value(unary, factors, choice):
    v = sum(unary[i][choice[i]] for i in unary)
    v += sum(f[choice[i], choice[j]] for (i, j), f in factors.items() if i < j)
    return v


@settings(max_examples=40, deadline=None)
@given(seed=st.integers(0, 100_000), n=st.integers(2, 6))
def test_maxplus_on_a_tree_equals_brute_force(seed, n):
    rng = np.random.default_rng(seed)
    edges = _random_tree(rng, n)
    unary, factors = _problem(rng, n, edges, 3)
    choice, _ = solve(unary, factors, damping=0.0, max_iterations=4 * n, eps=1e-12)
    best = max(
        itertools.product(*[range(len(unary[i])) for i in range(n)]),
        key=lambda c: _value(unary, factors, c),
    )
    assert np.isclose(
        _value(unary, factors, [choice[i] for i in range(n)]), _value(unary, factors, best)
    )


@settings(max_examples=20, deadline=None)
@given(seed=st.integers(0, 100_000))
def test_damped_maxplus_on_a_tree_also_converges_to_the_optimum(seed):
    rng = np.random.default_rng(seed)
    n = 5
    edges = _random_tree(rng, n)
    unary, factors = _problem(rng, n, edges, 3)
    choice, its = solve(unary, factors, damping=0.5, max_iterations=400, eps=1e-10)
    assert its < 400
    best = max(
        itertools.product(*[range(len(unary[i])) for i in range(n)]),
        key=lambda c: _value(unary, factors, c),
    )
    assert np.isclose(
        _value(unary, factors, [choice[i] for i in range(n)]), _value(unary, factors, best)
    )


def test_messages_are_normalised_and_finite_on_a_loop():
    rng = np.random.default_rng(3)
    edges = [(0, 1), (1, 2), (2, 0)]
    unary, factors = _problem(rng, 3, edges, 4)
    sizes = {i: len(u) for i, u in unary.items()}
    mp = LocalMaxPlus(unary, factors, sizes, damping=0.5)
    for _ in range(50):
        mp.step()
        for n in range(len(mp.keys)):
            w = int(mp.valid_out[n].sum())
            assert np.isfinite(mp.outgoing[n, :w]).all()
            # each new message has maximum 0; a damped mix of two of them has maximum <= 0
            assert mp.outgoing[n, :w].max() <= 1e-9


def test_split_across_two_nodes_matches_one_node():
    """The same graph computed by two LocalMaxPlus halves exchanging messages gives the same
    choices as one LocalMaxPlus holding everything (the distributed computation is exact)."""
    rng = np.random.default_rng(11)
    edges = [(0, 1), (1, 2), (2, 3), (3, 0), (0, 2)]
    unary, factors = _problem(rng, 4, edges, 3)
    sizes = {i: len(u) for i, u in unary.items()}
    whole = LocalMaxPlus(unary, factors, sizes, 0.3)
    own = [{0, 1}, {2, 3}]
    halves = [
        LocalMaxPlus(
            {i: unary[i] for i in o}, {k: f for k, f in factors.items() if k[0] in o}, sizes, 0.3
        )
        for o in own
    ]
    for _ in range(30):
        whole.step()
        for h in halves:
            h.step()
        m0 = halves[0].outgoing_to(frozenset(own[1]))
        m1 = halves[1].outgoing_to(frozenset(own[0]))
        halves[1].receive(m0)
        halves[0].receive(m1)
    c = whole.choice()
    got = {**halves[0].choice(), **halves[1].choice()}
    assert got == c
    for h in halves:
        for n, (i, j) in enumerate(h.keys):
            wn = whole.row[(i, j)]
            assert np.allclose(h.outgoing[n, : sizes[j]], whole.outgoing[wn, : sizes[j]])
