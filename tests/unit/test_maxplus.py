"""Max-plus: exact on trees (against brute force), sane on loops."""

import itertools

import numpy as np
from hypothesis import given, settings
from hypothesis import strategies as st

from netguide.nodes.maxplus import LocalMaxPlus, nonpositive_max, solve
from netguide.nodes.payoffs import BIG_M
from netguide.nodes.protocol import MaxPlusBatch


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
        halves[1].receive(*m0)
        halves[0].receive(*m1)
    c = whole.choice()
    got = {**halves[0].choice(), **halves[1].choice()}
    assert got == c
    for h in halves:
        for n, (i, j) in enumerate(h.keys):
            wn = whole.row[(i, j)]
            assert np.allclose(h.outgoing[n, : sizes[j]], whole.outgoing[wn, : sizes[j]])


def _bits(a):
    return np.ascontiguousarray(a).view(np.int64)


@settings(max_examples=30, deadline=None)
@given(seed=st.integers(0, 100_000), n=st.integers(2, 7))
def test_beliefs_add_each_agents_messages_in_edge_order(seed, n):
    """The beliefs are, bit for bit (signed zeros included), the unary payoffs plus every
    incoming message added one after the other in edge order, as ``np.add.at`` adds them."""
    rng = np.random.default_rng(seed)
    pairs = [(i, j) for i in range(n) for j in range(n) if i < j and rng.random() < 0.6]
    unary, factors = _problem(rng, n, pairs, 5)
    for u in unary.values():
        u[rng.random(len(u)) < 0.3] = -0.0
    sizes = {i: len(u) for i, u in unary.items()}
    mp = LocalMaxPlus(unary, factors, sizes, damping=0.5)
    for _ in range(6):
        mp.step()
        mp.incoming[rng.random(mp.incoming.shape) < 0.2] = -0.0
        choice = mp.choice()  # takes in the internal messages first
        b = mp.unary.copy()
        if mp.keys:
            np.add.at(b, mp.src, np.where(mp.unary[mp.src] > -1e29, mp.incoming, 0.0))
        assert (_bits(mp.beliefs()) == _bits(b)).all()
        assert choice == {r: int(np.argmax(b[mp.index[r]])) for r in mp.own}


def test_receive_scatters_packed_messages_and_ignores_what_does_not_fit():
    rng = np.random.default_rng(5)
    unary, factors = _problem(rng, 3, [(0, 1), (0, 2)], 3)
    own = {k: f for k, f in factors.items() if k[0] == 0}
    sizes = {i: len(u) for i, u in unary.items()}
    mp = LocalMaxPlus({0: unary[0]}, own, sizes, damping=0.5)
    w = sizes[0]
    good = MaxPlusBatch.pack(1, {(1, 0): np.arange(w) + 0.5, (2, 0): -np.arange(w)}, 0.0, False)
    mp.receive(good.pairs, good.values)
    assert mp.incoming[mp.row[(0, 1)], :w].tolist() == (np.arange(w) + 0.5).tolist()
    assert mp.incoming[mp.row[(0, 2)], :w].tolist() == (-np.arange(w)).tolist()
    before = mp.incoming.copy()
    mp.receive(good.pairs, good.values[:-8])  # values short of the widths: ignored
    mp.receive(good.pairs[:-1], good.values)  # not whole triplets: ignored
    wide = MaxPlusBatch.pack(1, {(1, 0): np.ones(mp.width + 1), (7, 0): [1.0]}, 0.0, False)
    mp.receive(wide.pairs, wide.values)  # too wide for robot 0, and no edge (0, 7)
    assert (mp.incoming == before).all()
    # one sender's stranger entries do not shift where its other values go
    mixed = MaxPlusBatch.pack(1, {(7, 0): [9.0], (2, 0): np.full(w, 3.0)}, 0.0, False)
    mp.receive(mixed.pairs, mixed.values)
    assert mp.incoming[mp.row[(0, 2)], :w].tolist() == [3.0] * w
    pairs, values = mp.outgoing_to(frozenset({1, 2}))
    out = MaxPlusBatch(1, pairs, values, 0.0, False).messages()
    assert list(out) == [(0, 1), (0, 2)]
    assert [len(v) for v in out.values()] == [sizes[1], sizes[2]]


def _conflict_problem(rng, n, k):
    """A complete graph whose factors are 0 or -BIG_M (as the planner builds them), candidate
    sets of mixed widths, and unary payoffs with ties and signed zeros."""
    unary = {i: np.round(rng.normal(size=int(rng.integers(1, k + 1))), 1) for i in range(n)}
    for u in unary.values():
        u[rng.random(len(u)) < 0.2] = -0.0
    factors = {}
    for i in range(n):
        for j in range(i + 1, n):
            f = np.where(rng.random((len(unary[i]), len(unary[j]))) < 0.3, -BIG_M, 0.0)
            factors[(i, j)] = f
            factors[(j, i)] = f.T.copy()
    return unary, factors


@settings(max_examples=60, deadline=None)
@given(seed=st.integers(0, 100_000), e=st.integers(1, 6), k=st.integers(1, 7))
def test_nonpositive_max_equals_the_dense_sum_and_maximum_bit_for_bit(seed, e, k):
    rng = np.random.default_rng(seed)
    vec = np.round(rng.normal(size=(e, k)), 1)  # ties
    vec[rng.random((e, k)) < 0.2] = -0.0
    vec[rng.random((e, k)) < 0.2] = 0.0
    vec[rng.random((e, k)) < 0.2] -= BIG_M
    vec[rng.random((e, k)) < 0.1] = -1.0e30  # padding
    factor = np.where(rng.random((e, k, k)) < 0.4, -BIG_M, 0.0)
    factor[rng.random((e, k, k)) < 0.1] = -np.inf
    factor[rng.random((e, k, k)) < 0.1] = -rng.random()
    dense = (vec[:, :, None] + factor).max(axis=1)
    got = nonpositive_max(
        vec, factor, np.ascontiguousarray(factor.transpose(0, 2, 1)), np.arange(e)
    )
    assert got is not None
    assert (_bits(got) == _bits(dense)).all()
    vec[0, 0] = np.nan
    assert nonpositive_max(vec, factor, factor.transpose(0, 2, 1), np.arange(e)) is None


@settings(max_examples=30, deadline=None)
@given(seed=st.integers(0, 100_000), n=st.integers(2, 6))
def test_conflict_factors_take_the_sparse_path_and_match_the_dense_one(seed, n):
    """Factors of 0 and -BIG_M skip the (edge, row, column) sums, and every message, belief
    and choice stays bit for bit what the dense sums give, over candidate sets of mixed
    widths padded to the widest and incoming messages with signed zeros and penalties."""
    rng = np.random.default_rng(seed)
    unary, factors = _conflict_problem(rng, n, 6)
    sizes = {i: len(u) for i, u in unary.items()}
    own = {i for i in range(n) if i % 2 == 0}
    args = ({i: unary[i] for i in own}, {k: f for k, f in factors.items() if k[0] in own})
    fast = LocalMaxPlus(*args, sizes, damping=0.5)
    dense = LocalMaxPlus(*args, sizes, damping=0.5)
    assert fast.nonpositive
    dense.nonpositive = False
    for _ in range(8):
        noise = rng.random(fast.incoming.shape)
        extra = np.where(noise < 0.3, -BIG_M * rng.integers(0, 3, noise.shape), 0.0)
        extra[noise > 0.9] = -0.0
        for mp in (fast, dense):
            mp.incoming[noise < 0.5] = extra[noise < 0.5]
            mp.step()
        assert (_bits(fast.outgoing) == _bits(dense.outgoing)).all()
        assert (_bits(fast.beliefs()) == _bits(dense.beliefs())).all()
        assert fast.choice() == dense.choice()
        assert (fast.delta, fast.stable) == (dense.delta, dense.stable)


def test_factors_with_a_positive_or_negative_zero_entry_stay_on_the_dense_path():
    unary = {0: np.zeros(2), 1: np.zeros(2)}
    sizes = {0: 2, 1: 2}
    for bad in (1.0, -0.0, np.nan):
        f = np.array([[0.0, -BIG_M], [bad, 0.0]])
        mp = LocalMaxPlus(unary, {(0, 1): f, (1, 0): f.T.copy()}, sizes, damping=0.0)
        assert not mp.nonpositive
    f = np.array([[0.0, -BIG_M], [-3.0, 0.0]])
    assert LocalMaxPlus(unary, {(0, 1): f, (1, 0): f.T.copy()}, sizes, damping=0.0).nonpositive
