"""Candidate paths obey the stop-safety rule; payoffs are as navigate.md defines them."""

import numpy as np
from hypothesis import given, settings
from hypothesis import strategies as st

from netguide.launch.roadmaps import dense_grid, plain_grid
from netguide.nodes.candidates import Offer, candidate_paths
from netguide.nodes.network import SensorNetwork, lattice_layout
from netguide.nodes.payoffs import BIG_M, conflicts, pairwise, pairwise_factors, unary_payoffs

RM = dense_grid(5)
NET = SensorNetwork.build(RM, lattice_layout(RM, 16))
RM.precompute_dist_to(v for lv in NET.leaves for v in lv)


def _cands(s, g, occupied, horizon, node=None, ties=False):
    node = int(NET.owner[s]) if node is None else node
    leaves = NET.leaves[node]
    ld = np.vstack([RM.dist_to(v) for v in leaves])
    return candidate_paths(
        RM,
        s,
        g,
        leaves=leaves,
        leaf_dists=ld,
        goal_in_lng=g in NET.lng[node],
        occupied=occupied,
        offer=Offer(horizon=horizon, ties=ties),
    )


@settings(max_examples=60, deadline=None)
@given(
    s=st.integers(0, RM.n - 1),
    g=st.integers(0, RM.n - 1),
    occ=st.lists(st.integers(0, RM.n - 1), max_size=40),
    horizon=st.integers(1, 4),
    ties=st.booleans(),
)
def test_every_candidate_obeys_the_stop_safety_rule(s, g, occ, horizon, ties):
    occupied = set(occ) - {s}
    cands = _cands(s, g, occupied, horizon, ties=ties)
    assert cands[0].prefix == (s,) * (horizon + 1) and cands[0].length == 0
    prefixes = [c.prefix for c in cands]
    assert len(prefixes) == len(set(prefixes))
    for c in cands:
        assert len(c.prefix) == horizon + 1 and c.prefix[0] == s
        assert c.prefix[1] == s or c.prefix[1] not in occupied
        for a, b in zip(c.prefix, c.prefix[1:], strict=False):
            assert a == b or RM.has_edge(a, b)
        if c.length:
            assert c.length >= RM.dist(s, g)


@settings(max_examples=40, deadline=None)
@given(
    s=st.integers(0, RM.n - 1),
    g=st.integers(0, RM.n - 1),
    occ=st.lists(st.integers(0, RM.n - 1), max_size=30),
)
def test_ties_only_add_candidates(s, g, occ):
    occupied = set(occ) - {s}
    plain = {c.prefix: c.length for c in _cands(s, g, occupied, 3)}
    tied = {c.prefix: c.length for c in _cands(s, g, occupied, 3, ties=True)}
    assert set(plain) <= set(tied)
    assert all(tied[p] <= n for p, n in plain.items())


def test_ties_offer_equally_short_paths_the_other_way():
    rm = plain_grid(1, 6, 6, obstacles=0.0, connectivity=4)
    s, g = 0, rm.n - 1
    dg = rm.dist_to(g)

    def shortest(cands):
        # candidates of the shortest length whose every move goes one step closer to the goal
        return {
            c.prefix
            for c in cands
            if c.length == dg[s]
            and all(dg[b] == dg[a] - 1 for a, b in zip(c.prefix, c.prefix[1:], strict=False))
        }

    view = {
        "leaves": [],
        "leaf_dists": np.zeros((0, rm.n), dtype=np.int32),
        "goal_in_lng": True,
        "occupied": set(),
    }
    plain = shortest(candidate_paths(rm, s, g, **view, offer=Offer(horizon=3, sidesteps=False)))
    offer = Offer(horizon=3, sidesteps=False, ties=True)
    tied = shortest(candidate_paths(rm, s, g, **view, offer=offer))
    assert len(plain) == 1
    assert len(tied) == 2 and plain < tied


def test_goal_path_is_a_shortest_path_when_nothing_blocks():
    s, g = 0, RM.n - 1
    cands = _cands(s, g, set(), 3)
    assert min(c.length for c in cands if c.length) == RM.dist(s, g)


def test_unary_payoffs_backtrack_and_noise():
    cands = _cands(0, RM.n - 1, set(), 2)
    bound = 2.0 * RM.n

    def payoffs(prev=None, noise=0.0, cycle=0, robot=0):
        return unary_payoffs(
            cands,
            prev=prev,
            at_goal_stays=False,
            bound=bound,
            backtrack_factor=0.5,
            noise=noise,
            seed=1,
            cycle=cycle,
            robot=robot,
        )

    plain = payoffs()
    assert plain[0].payoff == 0.0
    for c in plain[1:]:
        assert c.payoff == bound - c.length
    back = cands[1].prefix[1]
    pen = payoffs(prev=back)
    for a, b in zip(plain, pen, strict=True):
        first_move = next((v for v in a.prefix[1:] if v != a.prefix[0]), None)
        assert b.payoff == (a.payoff * 0.5 if a.length and first_move == back else a.payoff)
    n1, n2 = (payoffs(noise=0.05, cycle=3, robot=7) for _ in range(2))
    assert [c.payoff for c in n1] == [c.payoff for c in n2]
    assert all(0 <= c.payoff - p.payoff < 0.05 for c, p in zip(n1, plain, strict=True))


def test_pairwise_vertex_swap_and_waiting_at_the_end():
    a = np.asarray([[0, 1, 2], [0, 0, 0]])
    b = np.asarray([[1, 0, 0], [2, 1, 1], [3, 3, 3]])
    c = conflicts(a, b)
    # a0 goes 0->1->2, b0 goes 1->0: swap on the first move
    assert c[0, 0]
    # a0 reaches 2 at step 2 while b1 is on 1 then 1: a0 on 1 at step 1 == b1 at step 1
    assert c[0, 1]
    assert not c[0, 2] and not c[1, 2]
    # a1 waits at 0; b0 enters 0 at step 1
    assert c[1, 0]
    f = pairwise(a, b)
    assert set(np.unique(f)) <= {0.0, -BIG_M} and np.isfinite(f).all()


@settings(max_examples=40, deadline=None)
@given(seed=st.integers(0, 100_000), horizon=st.integers(1, 4))
def test_pairwise_factors_equal_pairwise_for_each_pair(seed, horizon):
    """All pairs at once give, for each own agent and each other agent whose paths collide
    with its paths, exactly ``pairwise``; pairs without a conflict are left out."""
    rng = np.random.default_rng(seed)
    prefix = {
        r: rng.integers(0, 6, size=(int(rng.integers(1, 6)), horizon + 1))
        for r in rng.choice(40, size=int(rng.integers(1, 7)), replace=False).tolist()
    }
    rows = [r for r in prefix if rng.random() < 0.6]
    expected = {
        (i, j): pairwise(prefix[i], prefix[j])
        for i in rows
        for j in sorted(prefix)
        if j != i and pairwise(prefix[i], prefix[j]).any()
    }
    got = pairwise_factors(rows, prefix)
    assert list(got) == list(expected)
    for key, f in expected.items():
        assert got[key].tobytes() == f.tobytes()
    # prefixes of different lengths: compared one pair at a time, as before
    last = max(prefix)
    short = {r: p[:, :-1] if r == last else p for r, p in prefix.items()}
    assert _outcome(lambda: pairwise_factors(rows, short)) == _outcome(
        lambda: {
            (i, j): pairwise(short[i], short[j]).tobytes()
            for i in rows
            for j in sorted(short)
            if j != i and pairwise(short[i], short[j]).any()
        }
    )


def _outcome(fn):
    try:
        got = fn()
    except (ValueError, IndexError) as err:
        return type(err)
    return {k: v if isinstance(v, bytes) else v.tobytes() for k, v in got.items()}


def test_small_grid_has_candidates_everywhere():
    rm = plain_grid(1, 6, 6, obstacles=0.0, connectivity=4)
    net = SensorNetwork.build(rm, lattice_layout(rm, 4))
    for s in range(rm.n):
        node = int(net.owner[s])
        leaves = net.leaves[node]
        ld = np.vstack([rm.dist_to(v) for v in leaves])
        cands = candidate_paths(
            rm,
            s,
            (s + 7) % rm.n,
            leaves=leaves,
            leaf_dists=ld,
            goal_in_lng=True,
            occupied=set(),
            offer=Offer(horizon=2),
        )
        assert len(cands) >= 2


def test_a_path_around_robots_parked_on_their_goals():
    import networkx as nx

    rm = plain_grid(1, 5, 5, obstacles=0.0, connectivity=4)
    s, g = 0, 4
    dg = rm.dist_to(g)
    # the robot parked on the second vertex of the shortest path from s to g
    way = [s]
    while way[-1] != g:
        way.append(min(u for u in rm.succ[way[-1]] if dg[u] == dg[way[-1]] - 1))
    parked = {way[2]}
    graph = nx.DiGraph(
        [(a, b) for a in range(rm.n) for b in rm.succ[a] if a not in parked and b not in parked]
    )
    around = nx.shortest_path_length(graph, s, g)
    assert around > dg[s]
    view = {
        "leaves": [],
        "leaf_dists": np.zeros((0, rm.n), dtype=np.int32),
        "goal_in_lng": True,
        "occupied": parked,
    }

    def detours(cands):
        return [
            c
            for c in cands
            if c.length == around and c.prefix[1] != s and not parked & set(c.prefix)
        ]

    plain = candidate_paths(rm, s, g, **view, offer=Offer(horizon=3, sidesteps=False))
    assert not detours(plain)
    offer = Offer(horizon=3, sidesteps=False, parked=parked)
    found = detours(candidate_paths(rm, s, g, **view, offer=offer))
    assert found
    for c in found:
        for a, b in zip(c.prefix, c.prefix[1:], strict=False):
            assert a == b or rm.has_edge(a, b)
