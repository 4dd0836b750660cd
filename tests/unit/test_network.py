"""The sensor network: partition, neighbours, LNGs and leaves."""

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from netguide.launch.roadmaps import dense_grid, plain_grid, sparse_random
from netguide.nodes.network import DisconnectedNetwork, SensorNetwork, lattice_layout, lattice_shape


@settings(max_examples=25, deadline=None)
@given(seed=st.integers(0, 10_000), count=st.sampled_from([1, 4, 9, 16, 25]))
def test_partition_covers_every_vertex_once(seed, count):
    rm = plain_grid(seed, 10, 10, obstacles=0.1, connectivity=4)
    net = SensorNetwork.build(rm, lattice_layout(rm, count))
    flat = sorted(v for vs in net.vertices for v in vs)
    assert flat == list(range(rm.n))
    for n, vs in enumerate(net.vertices):
        for v in vs:
            d = ((net.positions - rm.xy[v]) ** 2).sum(axis=1)
            assert d[n] == d.min()
            assert n == int(np.flatnonzero(d == d.min())[0])  # ties: lower id


def test_neighbours_leaves_and_lng():
    rm = dense_grid(2)
    net = SensorNetwork.build(rm, lattice_layout(rm, 25))
    for n in range(net.m):
        for m in net.neighbours[n]:
            assert n in net.neighbours[m]
        own = set(net.vertices[n])
        joined = {int(net.owner[w]) for v in own for w in rm.succ[v]} - {n}
        assert joined == set(net.neighbours[n])
        lng = net.lng[n]
        for v in net.leaves[n]:
            assert v in lng and any(w not in lng for w in rm.succ[v])
        for v in lng - set(net.leaves[n]):
            assert all(w in lng for w in rm.succ[v])


def test_lattice_shapes():
    assert lattice_shape(25) == (5, 5)
    assert lattice_shape(36) == (6, 6)
    assert lattice_shape(12) == (3, 4)


def test_disconnected_neighbour_graph_is_rejected():
    rm = sparse_random(1)
    far = np.asarray([[-1e6, -1e6], [1e6, 1e6], [15.0, 10.0]])
    # the far-away nodes own nothing: rejected with a clear message
    with pytest.raises(DisconnectedNetwork, match="own no roadmap vertex"):
        SensorNetwork.build(rm, far)
