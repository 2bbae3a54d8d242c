"""Invariants of the resistor network as property tests on random small networks (hypothesis).

Each example is a random connected graph (a spanning tree plus random extra branches) with random positive
conductances; electrodes are two disjoint random node sets.  Exact arithmetic facts of linear networks:
linearity in the applied voltage, reciprocity, charge conservation, series/parallel laws and Rayleigh's
monotonicity (raising a conductance never raises the equivalent resistance; removing a branch never
lowers it).
"""

import numpy as np
from hypothesis import given, settings
from hypothesis import strategies as st

from dem import solve_network
from dem.surfaces import TransportGraph

SETTINGS = settings(max_examples=40, deadline=None)


@st.composite
def networks(draw):
    n = draw(st.integers(4, 40))
    seed = draw(st.integers(0, 2**31 - 1))
    rng = np.random.default_rng(seed)
    parent = np.array([rng.integers(0, k) for k in range(1, n)])  # node k joins an earlier node: connected
    tree = np.stack([parent, np.arange(1, n)], axis=1)
    extra = rng.integers(0, n, size=(draw(st.integers(0, 3 * n)), 2))
    extra = extra[extra[:, 0] != extra[:, 1]]
    pairs = np.sort(np.concatenate([tree, extra]), axis=1)
    shape = 10.0 ** rng.uniform(-3, 3, len(pairs))  # conductances over six decades
    order = rng.permutation(n)
    k = draw(st.integers(1, max(1, n // 3)))
    a, b = order[:k], order[k:2 * k]
    return TransportGraph(pairs, shape, np.ones(n), "random"), a, b, rng


def R(g, a, b, va=1.0, vb=0.0):
    return solve_network(g, 1.0, {"a": (a, va), "b": (b, vb)}, method="direct")


@SETTINGS
@given(networks(), st.floats(-1e3, 1e3).filter(lambda v: abs(v) > 1e-3))
def test_linearity_and_conservation(net, volts):
    g, a, b, _ = net
    s1, sv = R(g, a, b), R(g, a, b, volts, 0.0)
    assert np.allclose(sv.branch_current_A, volts * s1.branch_current_A, rtol=1e-8,
                       atol=1e-9 * abs(volts) * np.abs(s1.branch_current_A).max())
    # charge: what enters at a leaves at b, to the round-off of the reactions K u (eps x sum |c| x dV)
    ia, ib = s1.electrode_current_A["a"], s1.electrode_current_A["b"]
    assert abs(ia + ib) <= 100 * np.finfo(float).eps * 2 * g.shape_m.sum()
    assert np.isclose(1.0 / s1.resistance_ohm, ia, rtol=1e-6)
    assert np.isclose(sv.resistance_ohm, s1.resistance_ohm, rtol=1e-9)


@SETTINGS
@given(networks())
def test_reciprocity(net):
    g, a, b, _ = net
    assert np.isclose(R(g, a, b).resistance_ohm, R(g, b, a).resistance_ohm, rtol=1e-9)


@SETTINGS
@given(networks())
def test_rayleigh_monotonicity(net):
    g, a, b, rng = net
    r0 = R(g, a, b).resistance_ohm
    k = rng.integers(len(g.shape_m))
    stronger = g.shape_m.copy()
    stronger[k] *= 1 + rng.uniform(0.1, 10)
    r_up = R(TransportGraph(g.pairs, stronger, g.volume_m3, "x"), a, b).resistance_ohm
    assert r_up <= r0 * (1 + 1e-10)
    cut = np.zeros(len(g.pairs), bool)
    cut[k] = True
    r_cut = R(g.without(cut), a, b).resistance_ohm
    assert r_cut >= r0 * (1 - 1e-10)  # may be inf: the branch was a bridge


@SETTINGS
@given(st.lists(st.floats(1e-3, 1e3), min_size=1, max_size=12), st.lists(st.floats(1e-3, 1e3), min_size=1,
                                                                       max_size=12))
def test_series_and_parallel(series, parallel):
    n = len(series) + 1
    chain = TransportGraph(np.stack([np.arange(n - 1), np.arange(1, n)], 1), np.array(series), np.ones(n), "s")
    r = solve_network(chain, 1.0, {"a": ([0], 1.0), "b": ([n - 1], 0.0)}, method="direct").resistance_ohm
    assert np.isclose(r, np.sum(1 / np.array(series)), rtol=1e-10)
    bundle = TransportGraph(np.tile([[0, 1]], (len(parallel), 1)), np.array(parallel), np.ones(2), "p")
    r = solve_network(bundle, 1.0, {"a": ([0], 1.0), "b": ([1], 0.0)}, method="direct").resistance_ohm
    assert np.isclose(r, 1 / np.sum(parallel), rtol=1e-12)
