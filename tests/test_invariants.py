"""Invariants as property tests (hypothesis):

- the laws of linear networks on random graphs (a spanning tree plus random extra branches, conductances over
  six decades, random electrode sets): linearity in the applied voltage, reciprocity, charge conservation,
  series and parallel laws, Rayleigh's monotonicity (raising a conductance never raises the equivalent
  resistance; removing a branch never lowers it);
- the whole pipeline (contacts, transmission surfaces, electrodes by face, solve) on a packed rod is
  invariant under rotation and translation of the domain *and* its container, and scales exactly as 1/s;
  relabelling the elements changes nothing;
- the packing itself is scale-invariant: the same seed in the same solid at 5 um and at 5 m gives the same
  positions in units of the solid's size, to round-off, for every kind of container;
- Joule heating conserves energy: sum of branch powers = dV^2 / R = sum of element sources = sum V_e I_e;
- explicit and implicit heat stepping agree at small steps and converge to the exact solution (explicit at
  first order);
- the explicit stability guard: any step up to 10x the limit is either refused with a clear error or
  substepped, and what runs stays bounded (maximum principle, energy bound).
"""

import warnings

import numpy as np
import pytest
from hypothesis import assume, given, settings
from hypothesis import strategies as st
from scipy.spatial.transform import Rotation

import dem
from common.thermal import ROOM_TEMPERATURE_K, StabilityError
from dem import TransportGraph
from dem import thermal as th
from materials import STEEL_304L

SETTINGS = settings(max_examples=20, deadline=None)
NETWORKS = settings(max_examples=40, deadline=None)
FEW = settings(max_examples=12, deadline=None)
RHO = 0.73e-6
L, RADIUS = 5e-3, 1e-3


@pytest.fixture(scope="module")
def rod300(packed):
    """A 300-element rod, packed once; no bonds (each transformed copy detects its own contacts)."""
    rod = dem.Cylinder((0, 0, 0), (0, 0, 1), RADIUS, L)
    d = packed(rod, 300, seed=2, bonded=False)
    return d, rod, pipeline(d, rod)


def pipeline(domain, container):
    """Contacts -> dem-paper graph -> electrodes on the end faces -> R; everything a user does."""
    d = domain.with_contacts()
    g = dem.build(d)
    top, bottom = dem.on_face(d, container, "top"), dem.on_face(d, container, "bottom")
    sol = dem.solve_network(g, RHO, {"top": (top, 1.0), "bottom": (bottom, 0.0)}, method="direct")
    return {"R": sol.resistance_ohm, "bonds": d.bonds, "top": top, "bottom": bottom, "g": g, "sol": sol}


quaternions = st.tuples(*[st.floats(-1, 1)] * 4).filter(lambda q: np.linalg.norm(q) > 0.1)
log_scale = st.floats(-6, 1)  # lengths from micrometres (s = 1e-6: a 5 um rod) to 50 mm


@SETTINGS
@given(quaternions, st.tuples(*[st.floats(-10, 10)] * 3), log_scale)
def test_rotation_translation_and_scaling_of_the_whole_pipeline(rod300, quat, shift, log_s):
    d, rod, ref = rod300
    s = 10.0**log_s
    Q = Rotation.from_quat(np.asarray(quat) / np.linalg.norm(quat)).as_matrix()
    t = np.asarray(shift) * s * L  # up to 10 rod lengths away
    moved = dem.Domain(s * (d.x @ Q.T) + t, s * d.r)
    container = dem.Cylinder(t, Q @ np.array([0.0, 0.0, 1.0]), s * RADIUS, s * L)
    got = pipeline(moved, container)
    # the same bonds and the same electrode elements are found ...
    np.testing.assert_array_equal(got["bonds"], ref["bonds"])
    np.testing.assert_array_equal(got["top"], ref["top"])
    np.testing.assert_array_equal(got["bottom"], ref["bottom"])
    # ... the graph scales as S/l ~ s, V ~ s^3, and R exactly as 1/s
    np.testing.assert_allclose(got["g"].shape_m, s * ref["g"].shape_m, rtol=1e-11)
    np.testing.assert_allclose(got["g"].volume_m3, s**3 * ref["g"].volume_m3, rtol=1e-11)
    assert got["R"] * s == pytest.approx(ref["R"], rel=1e-10)
    np.testing.assert_allclose(got["sol"].potential_V, ref["sol"].potential_V, rtol=0, atol=1e-10)


def _sphere_mesh(s):
    """A closed triangulated sphere of radius 2 mm * s (the convex hull of 300 points)."""
    from scipy.spatial import ConvexHull

    from dem.surface import TriangleMesh, orient_outward

    p = np.random.default_rng(0).normal(size=(300, 3))
    p *= 2e-3 * s / np.linalg.norm(p, axis=1, keepdims=True)
    return TriangleMesh(p, orient_outward(p, ConvexHull(p).simplices))


SOLIDS = {
    "cylinder": lambda s: dem.Cylinder((0, 0, 0), (0, 0, 1), RADIUS * s, L * s),
    "box": lambda s: dem.Box((1e-3 * s, 0, 0), (5e-3 * s, 2e-3 * s, 1e-3 * s)),
    "difference": lambda s: dem.Difference(
        dem.Box((0, 0, 0), (4e-3 * s, 2e-3 * s, 1e-3 * s)),
        (dem.Cylinder((2e-3 * s, 1e-3 * s, -1e-3 * s), (0, 0, 1), 0.5e-3 * s, 3e-3 * s),),
        volume_m3=(8e-9 - np.pi * 0.25e-6 * 1e-3) * s**3),
    "triangle mesh": _sphere_mesh,
}


@pytest.mark.parametrize("solid", SOLIDS)
def test_the_same_seed_packs_the_same_at_every_scale(solid):
    """5 um to 5 m (s = 1e-3 .. 1e3): the positions agree in units of the solid's size to 1e-12 and R * s to
    1e-12 (before the container was rescaled once, rounded, the quench's chaos gave 0.6-1.8 % in R * s)."""
    got = {}
    for s in (1e-3, 1.0, 1e3):
        container = SOLIDS[solid](s)
        d = dem.pack(container, n=400, seed=3).with_contacts()
        g = dem.build(d)
        lo, hi = container.bounds
        u = (d.x[:, 0] - lo[0]) / (hi[0] - lo[0])  # the ends of the solid along x as electrodes
        a, b = np.nonzero(u < 0.2)[0], np.nonzero(u > 0.8)[0]
        sol = dem.solve_network(g, RHO, {"a": (a, 1.0), "b": (b, 0.0)}, method="direct")
        got[s] = d.x / s, sol.resistance_ohm * s, d.meta["packing"]["iterations"], len(d.bonds)
        assert np.all(container.sdf(d.x) <= -d.r)  # inside the solid as given
    x1, r1, it1, bonds1 = got[1.0]
    for s, (x, r, it, bonds) in got.items():
        assert (it, bonds) == (it1, bonds1), s
        assert np.abs(x - x1).max() <= 1e-12 * np.abs(x1).max(), s
        assert r == pytest.approx(r1, rel=1e-12), s


@FEW
@given(st.integers(0, 2**32 - 1))
def test_relabelling_the_elements_changes_nothing(rod300, seed):
    d, rod, ref = rod300
    perm = np.random.default_rng(seed).permutation(d.n)
    got = pipeline(dem.Domain(d.x[perm], d.r[perm]), rod)
    assert got["R"] == pytest.approx(ref["R"], rel=1e-10)
    inverse = np.argsort(perm)
    np.testing.assert_array_equal(np.sort(perm[got["top"]]), ref["top"])
    np.testing.assert_allclose(got["sol"].potential_V[inverse], ref["sol"].potential_V, atol=1e-10)


# -- random networks ------------------------------------------------------------------------------------------
@st.composite
def networks(draw, n_max=40):
    """A random connected network: spanning tree + extra branches, conductances over six decades, element
    volumes over two; two disjoint electrode sets and a third, single-element one (and the generator)."""
    n = draw(st.integers(4, n_max))
    rng = np.random.default_rng(draw(st.integers(0, 2**32 - 1)))
    parent = np.array([rng.integers(0, k) for k in range(1, n)])
    extra = rng.integers(0, n, size=(draw(st.integers(0, 3 * n)), 2))
    extra = extra[extra[:, 0] != extra[:, 1]]
    pairs = np.sort(np.concatenate([np.stack([parent, np.arange(1, n)], axis=1), extra]), axis=1)
    shape = 1e-3 * 10.0 ** rng.uniform(-3, 3, len(pairs))
    volume = 1e-9 * 10.0 ** rng.uniform(-1, 1, n)
    order = rng.permutation(n)
    k = draw(st.integers(1, max(1, n // 3)))
    return TransportGraph(pairs, shape, volume, "random"), order[:k], order[k:2 * k], order[2 * k:2 * k + 1], rng


def R(g, a, b, va=1.0, vb=0.0):
    return dem.solve_network(g, 1.0, {"a": (a, va), "b": (b, vb)}, method="direct")


@NETWORKS
@given(networks(), st.floats(-1e3, 1e3).filter(lambda v: abs(v) > 1e-3))
def test_linearity_and_conservation(net, volts):
    g, a, b, _, _ = net
    s1, sv = R(g, a, b), R(g, a, b, volts, 0.0)
    assert np.allclose(sv.branch_current_A, volts * s1.branch_current_A, rtol=1e-8,
                       atol=1e-9 * abs(volts) * np.abs(s1.branch_current_A).max())
    # charge: what enters at a leaves at b, to the round-off of the reactions K u (eps x sum |c| x dV)
    ia, ib = s1.electrode_current_A["a"], s1.electrode_current_A["b"]
    assert abs(ia + ib) <= 100 * np.finfo(float).eps * 2 * g.shape_m.sum()
    assert np.isclose(1.0 / s1.resistance_ohm, ia, rtol=1e-6)
    assert np.isclose(sv.resistance_ohm, s1.resistance_ohm, rtol=1e-9)


@NETWORKS
@given(networks())
def test_reciprocity(net):
    g, a, b, _, _ = net
    assert np.isclose(R(g, a, b).resistance_ohm, R(g, b, a).resistance_ohm, rtol=1e-9)


@NETWORKS
@given(networks())
def test_rayleigh_monotonicity(net):
    g, a, b, _, rng = net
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


@NETWORKS
@given(st.lists(st.floats(1e-3, 1e3), min_size=1, max_size=12), st.lists(st.floats(1e-3, 1e3), min_size=1,
                                                                       max_size=12))
def test_series_and_parallel(series, parallel):
    n = len(series) + 1
    chain = TransportGraph(np.stack([np.arange(n - 1), np.arange(1, n)], 1), np.array(series), np.ones(n), "s")
    r = dem.solve_network(chain, 1.0, {"a": ([0], 1.0), "b": ([n - 1], 0.0)}, method="direct").resistance_ohm
    assert np.isclose(r, np.sum(1 / np.array(series)), rtol=1e-10)
    bundle = TransportGraph(np.tile([[0, 1]], (len(parallel), 1)), np.array(parallel), np.ones(2), "p")
    r = dem.solve_network(bundle, 1.0, {"a": ([0], 1.0), "b": ([1], 0.0)}, method="direct").resistance_ohm
    assert np.isclose(r, 1 / np.sum(parallel), rtol=1e-12)


# -- Joule heating: energy -------------------------------------------------------------------------------------


@SETTINGS
@given(networks(), st.floats(-3, 3), st.floats(-8, 2), st.floats(0.0, 1.0))
def test_joule_energy_is_conserved(net, log_v, log_rho, eta):
    g, a, b, _, _ = net
    V, rho = 10.0**log_v, 10.0**log_rho
    sol = dem.solve_network(g, rho, {"a": (a, V), "b": (b, 0.0)}, method="direct")
    p = th.branch_power(g, sol)
    q = th.element_sources(g, p)
    assert np.all(p >= 0) and np.all(q >= 0)
    thomson = V**2 / sol.resistance_ohm
    assert p.sum() == pytest.approx(thomson, rel=1e-10)
    assert q.sum() == pytest.approx(thomson, rel=1e-10)
    # the electrode current is a reaction, a difference of nearly equal branch currents next to strong branches:
    # it loses digits in proportion to the conductance contrast (dem.network's docstring), unlike the power
    contrast = float(np.max(g.shape_m) / np.min(g.shape_m))
    assert V * sol.electrode_current_A["a"] == pytest.approx(thomson, rel=max(1e-10, 1e3 * np.finfo(float).eps
                                                                                * contrast))
    assert th.joule_sources(g, sol, eta).sum() == pytest.approx(eta * thomson, rel=1e-10, abs=1e-300)


@SETTINGS
@given(networks(), st.floats(-1, 1).filter(lambda f: abs(f) > 1e-3))
def test_joule_energy_with_three_electrodes(net, frac):
    """Three electrodes, one in between (or outside) the others: dissipated = sum_e V_e I_e."""
    g, a, b, c, _ = net
    assume(len(c) == 1)
    volts = {"a": 1.0, "b": 0.0, "c": frac}
    sol = dem.solve_network(g, 1e-6, {k: (idx, volts[k]) for k, idx in (("a", a), ("b", b), ("c", c))},
                            method="direct")
    delivered = sum(v * sol.electrode_current_A[k] for k, v in volts.items())
    # electrode currents are reactions: they lose digits with the conductance contrast (see the test above)
    contrast = float(np.max(g.shape_m) / np.min(g.shape_m))
    assert th.joule_sources(g, sol).sum() == pytest.approx(delivered, rel=max(1e-10, 1e3 * np.finfo(float).eps
                                                                              * contrast))


def test_joule_energy_on_the_packed_rod(rod300):
    _, _, ref = rod300
    g, sol = ref["g"], ref["sol"]
    q = th.joule_sources(g, sol)
    assert q.sum() == pytest.approx(1.0 / ref["R"], rel=1e-10)
    assert q.sum() == pytest.approx(sol.electrode_current_A["top"], rel=1e-10)
    r = th.simulate(g, sol, STEEL_304L, t_end_s=1e-3, conduction=False)
    assert r.stored_J[-1] + r.boundary_J[-1] == pytest.approx(q.sum() * 1e-3, rel=1e-10)


# -- heat: explicit against implicit ---------------------------------------------------------------------------
def _system(net, with_fixed):
    g, a, b, _, _ = net
    sol = dem.solve_network(g, 1e-6, {"a": (a, 1.0), "b": (b, 0.0)}, method="direct")
    fixed = {"a": (a, ROOM_TEMPERATURE_K)} if with_fixed else None
    return g, sol, fixed, th.thermal_system(g, STEEL_304L, th.joule_sources(g, sol), fixed=fixed)


@FEW
@given(networks(n_max=30), st.booleans())
def test_explicit_and_implicit_agree_at_small_steps(net, with_fixed):
    g, sol, fixed, system = _system(net, with_fixed)
    b = th.step_bounds(system)
    t_end = 10 * b.dt_eigen_s
    exact = th.exact_rise(system, ROOM_TEMPERATURE_K, [t_end], method="modal")[0]
    scale = np.abs(exact).max()
    assume(scale > 0)

    def final(scheme, f):
        r = th.simulate(g, sol, STEEL_304L, t_end_s=t_end, dt_s=f * b.dt_eigen_s, scheme=scheme, fixed=fixed,
                        record_every=10**6)
        assert r.energy_error < 1e-10
        return r.temperature_K - ROOM_TEMPERATURE_K

    ex, be, cn = final("explicit", 0.02), final("backward-euler", 0.02), final("crank-nicolson", 0.02)
    err = {k: np.abs(v - exact).max() / scale for k, v in (("ex", ex), ("be", be), ("cn", cn))}
    assert np.abs(ex - be).max() <= 2e-3 * scale and np.abs(ex - cn).max() <= 1e-3 * scale
    assert err["ex"] < 1e-3 and err["be"] < 1e-3 and err["cn"] < 1e-5
    # first order: half the step, half the error
    half = np.abs(final("explicit", 0.01) - exact).max() / scale
    assert 0.4 * err["ex"] <= half <= 0.6 * err["ex"] + 1e-12


# -- the explicit stability guard -------------------------------------------------------------------------------
@SETTINGS
@given(networks(n_max=30), st.booleans(), st.floats(0.05, 10.0), st.booleans())
def test_explicit_guard_never_lets_a_run_diverge(net, with_fixed, factor, substep):
    assume(abs(factor - 1.0) > 1e-6)  # at the bound itself round-off decides; both outcomes are right
    g, sol, fixed, system = _system(net, with_fixed)
    b = th.step_bounds(system)
    dt = factor * b.dt_eigen_s
    t_end = 5 * dt
    run = dict(t_end_s=t_end, dt_s=dt, scheme="explicit", fixed=fixed, substep=substep)
    if factor > 1.0 and not substep:
        with pytest.raises(StabilityError, match=r"explicit step dt = .* exceeds the stability bound "
                                                    r"dt_eigen = .*: use dt_s <= .*implicit scheme, or substep=True"):
            th.simulate(g, sol, STEEL_304L, **run)
        return
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", RuntimeWarning)  # the substep warning
        r = th.simulate(g, sol, STEEL_304L, **run)
    D = r.temperature_K - ROOM_TEMPERATURE_K
    assert np.all(np.isfinite(D)) and r.energy_error < 1e-10
    free = system.free
    C, q = system.C[free], system.q[free]
    # stability (C-norm): |C^1/2 D| <= t |C^-1/2 q| for any accepted step
    assert np.linalg.norm(np.sqrt(C) * D[free]) <= t_end * np.linalg.norm(q / np.sqrt(C)) * (1 + 1e-9)
    if r.dt_s / r.substeps <= b.dt_monotone_s * (1 + 1e-12):
        # maximum principle: q >= 0 and a uniform start: nothing cools, nothing passes the heat it was given
        scale = t_end * q.sum() / C.min()
        assert np.all(D >= -1e-12 * scale)
        assert np.all(D[free] <= t_end * q.sum() / C * (1 + 1e-9))
    if substep and factor > 1.0:
        assert r.substeps >= 2 and r.dt_s / r.substeps <= b.dt_monotone_s * (1 + 1e-12)
