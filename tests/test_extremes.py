"""Extremes: a correct answer or a clear refusal.

Domains of 1, 2 and 50 elements (built by hand and packed); every element on an electrode; radius dispersion
0 and 0.99; lengths from micrometres to metres; resistivity from 1e-8 to 1e2 ohm m; a specimen broken in two
(R = inf, temperatures still finite).
"""

import warnings

import numpy as np
import pytest

import dem
from common.thermal import ROOM_TEMPERATURE_K
from dem import thermal as th
from dem.surfaces import alpha, volume_fraction
from materials import STEEL_304L

RHO = 0.73e-6
MAT = STEEL_304L
BAR = dem.Box((0, 0, 0), (1e-3, 1e-3, 2e-3))
ROD = dem.Cylinder((0, 0, 0), (0, 0, 1), 1e-3, 5e-3)
A3 = float(alpha(3))  # one neighbour: n clamped to 3 (documented in dem.surfaces)


def ends(d, c, hi="zmax", lo="zmin", volts=1.0):
    return {"hi": (dem.on_face(d, c, hi), volts), "lo": (dem.on_face(d, c, lo), 0.0)}


@pytest.fixture(scope="module")
def rod(packed):
    d = packed(ROD, 300)
    g = dem.build(d)
    e = ends(d, ROD, "top", "bottom")
    return d, g, e, dem.solve_network(g, RHO, e, method="direct").resistance_ohm


@pytest.fixture(scope="module")
def bar50():
    d = dem.pack(BAR, n=50, seed=0).with_contacts()
    return d, dem.build(d)


# -- 1, 2 and 50 elements --------------------------------------------------------------------------------------
def test_one_element_by_hand():
    d = dem.Domain(np.zeros((1, 3)), [1e-3]).with_contacts()
    assert d.bonds.shape == (0, 2) and d.neighbour_count().tolist() == [0] and d.eccentricity().tolist() == [0]
    g = dem.build(d)
    assert g.pairs.shape == (0, 2) and g.volume_m3[0] == pytest.approx(4 / 3 * np.pi * 1e-9 / volume_fraction(3))
    with pytest.raises(ValueError, match=r"one electrode \('only'\) and no current source drive nothing"):
        dem.solve_network(g, RHO, {"only": ([0], 1.0)}, method="direct")  # (it gave R = inf)
    # no pairs: no step bound, nothing happens
    r = th.simulate(g, np.zeros(1), MAT, t_end_s=1.0, dt_s=0.1, scheme="explicit")
    assert r.temperature_K.tolist() == [ROOM_TEMPERATURE_K] and r.bounds.dt_eigen_s == np.inf
    q = dem.quality(d, dem.Box((-1e-3,) * 3, (1e-3,) * 3), samples=2000)
    assert q["n_elements"] == 1 and q["isolated_elements"] == 1 and q["all_inside"]


def test_one_element_packed_or_refused():
    # a cylinder as long as it is wide holds one sphere at 2/3 > 0.63 (eq. 1): it fits, uniform radius
    c = dem.Cylinder((0, 0, 0), (0, 0, 1), 1e-3, 2e-3)
    d = dem.pack(c, n=1, dispersion=0.0, seed=0).with_contacts()
    assert d.n == 1 and d.r[0] == pytest.approx(0.945 ** (1 / 3) * 1e-3, rel=1e-12)
    assert np.all(c.sdf(d.x) + d.r <= 0) and len(d.bonds) == 0
    with pytest.raises(ValueError, match="no element touches face 'top'"):  # it does not reach the end faces
        dem.on_face(d, c, "top")
    # a box holds at most 0.52 with one sphere: a clear refusal
    with pytest.raises(ValueError, match=r"1 of 1 elements are larger than the container.*do not fit"):
        dem.pack(dem.Box((0, 0, 0), (1e-3, 1e-3, 1e-3)), n=1, seed=0)


def test_two_elements_by_hand_exact():
    r = 1e-3
    d = dem.Domain([[0, 0, 0], [2 * r, 0, 0]], [r, r]).with_contacts()
    g = dem.build(d)
    assert d.bonds.tolist() == [[0, 1]]
    # n = 1 (alpha(3)), e = l / r = 2 (f = 2): S = alpha r^2 / 2, R = rho 2r / S = 4 rho / (alpha r)
    sol = dem.solve_network(g, RHO, {"a": ([0], 1.0), "b": ([1], 0.0)}, method="direct")
    assert sol.resistance_ohm == pytest.approx(4 * RHO / (A3 * r), rel=1e-12)
    # Joule heat: half the power to each, no conduction needed (equal halves); eq. 13 capacities
    t = 0.01
    for conduction in (False, True):
        res = th.simulate(g, sol, MAT, t_end_s=t, dt_s=t / 10, conduction=conduction, scheme="backward-euler")
        C = MAT.rho_c * MAT.c * 4 / 3 * np.pi * r**3 / (2 * volume_fraction(3))
        np.testing.assert_allclose(res.temperature_K - ROOM_TEMPERATURE_K, 0.5 / sol.resistance_ohm * t / C, rtol=1e-10)
    # apart: no bond, R = inf, nothing floats, potentials are the applied ones
    apart = dem.build(dem.Domain([[0, 0, 0], [3 * r, 0, 0]], [r, r]).with_contacts())
    sol = dem.solve_network(apart, RHO, {"a": ([0], 1.0), "b": ([1], 0.0)})
    assert sol.resistance_ohm == np.inf and sol.n_floating == 0 and sol.potential_V.tolist() == [1.0, 0.0]


def test_two_elements_packed_exact():
    box = dem.Box((0, 0, 0), (1e-3, 1e-3, 1e-3))
    d = dem.pack(box, n=2, seed=0).with_contacts()
    assert d.n == 2 and d.bonds.tolist() == [[0, 1]] and np.all(box.sdf(d.x) + d.r <= 0)
    g = dem.build(d)
    sol = dem.solve_network(g, RHO, {"a": ([0], 1.0), "b": ([1], 0.0)}, method="direct")
    s_ij = A3 * d.r[0] * d.r[1] / 2  # sqrt(S_0 S_1), both with f = 2 (e = l / r_i > 0.4)
    assert sol.resistance_ohm == pytest.approx(RHO * d.bond_length()[0] / s_ij, rel=1e-12)


def test_fifty_elements(bar50):
    d, g = bar50
    assert d.n == 50 and d.components()[0] == 1
    sol = dem.solve_network(g, RHO, ends(d, BAR))  # the default (AMG-CG) solver on a tiny system
    direct = dem.solve_network(g, RHO, ends(d, BAR), method="direct")
    assert sol.resistance_ohm == pytest.approx(direct.resistance_ohm, rel=1e-8) and sol.kcl_residual < 1e-8
    theory = RHO * (2e-3 - 2 * d.rbar) / 1e-6
    assert 0.7 < sol.resistance_ohm / theory < 1.3  # 50 elements: within 30 % of theory (measured +1.8 %)
    r = th.simulate(g, sol, MAT, t_end_s=0.01, fixed={"hi": (ends(d, BAR)["hi"][0], ROOM_TEMPERATURE_K)},
                    scheme="explicit")  # dt_monotone
    assert np.all(np.isfinite(r.temperature_K)) and r.energy_error < 1e-10 and r.bounds.eigen_method == "dense"
    assert np.all(np.diff(r.max_K) >= -1e-12)  # monotone step: nothing cools


def test_every_element_on_an_electrode(bar50):
    d, g = bar50
    z = d.x[:, 2]
    hi, lo = np.nonzero(z >= 1e-3)[0], np.nonzero(z < 1e-3)[0]
    sol = dem.solve_network(g, RHO, {"hi": (hi, 1.0), "lo": (lo, 0.0)})
    crossing = (z[g.pairs[:, 0]] >= 1e-3) != (z[g.pairs[:, 1]] >= 1e-3)
    assert sol.resistance_ohm == pytest.approx(RHO / g.shape_m[crossing].sum(), rel=1e-12)
    assert sol.solve is None and sol.n_floating == 0
    # every element at a fixed temperature too: the field stays put, the Joule heat all leaves
    sol_t = th.simulate(g, sol, MAT, t_end_s=1e-3, dt_s=1e-4, fixed={"all": (np.ones(d.n, bool), 300.0)},
                        scheme="explicit")
    assert np.all(sol_t.temperature_K == 300.0)
    assert sol_t.boundary_J[-1] == pytest.approx(1e-3 / sol.resistance_ohm, rel=1e-10)


# -- radius dispersion ----------------------------------------------------------------------------------------
@pytest.mark.parametrize("dispersion", [0.0, 0.99])
def test_radius_dispersion_extremes(dispersion):
    d = dem.pack(ROD, n=300, dispersion=dispersion, seed=1).with_contacts()
    rbar = d.meta["packing"]["rbar_m"]
    if dispersion == 0:
        assert np.all(d.r == d.r[0]) and d.r[0] == pytest.approx(rbar, rel=1e-15)
    else:
        assert d.r.min() >= (1 - dispersion / 2) * rbar * (1 - 1e-12)
        assert d.r.max() <= (1 + dispersion / 2) * rbar * (1 + 1e-12)
        assert d.r.max() / d.r.min() > 2.5
    assert np.all(ROD.sdf(d.x) + d.r <= 0) and d.meta["packing"]["converged"]
    sol = dem.solve_network(dem.build(d), RHO, ends(d, ROD, "top", "bottom"))
    theory = RHO * (5e-3 - 2 * d.rbar) / (np.pi * 1e-6)
    assert 1.0 < sol.resistance_ohm / theory < 1.3  # measured +11 % (d = 0) and +12 % (d = 0.99)


# -- lengths and resistivity ----------------------------------------------------------------------------------
@pytest.mark.parametrize("s", [1e-6, 1e-3, 1.0, 1e3])  # a 5 nm ... 5 m rod
@pytest.mark.parametrize("rho", [1e-8, 1e2])
def test_lengths_and_resistivity_scale_exactly(rod, s, rho):
    d, _, e, r0 = rod
    scaled = dem.Domain(d.x * s, d.r * s, d.bonds)
    for method, tol in (("direct", 1e-10), ("amg-cg", 1e-8)):
        sol = dem.solve_network(dem.build(scaled), rho, e, method=method)
        assert sol.resistance_ohm == pytest.approx(r0 * (rho / RHO) / s, rel=tol)
        assert np.isfinite(sol.kcl_residual) and sol.kcl_residual < 1e-8


def test_micrometre_and_metre_packings_agree():
    """Packing a 5 um rod and a 5 m rod (same seed) gives the same domain up to round-off in the quench:
    R * length agrees within 2 % (measured 0.8 %)."""
    values = []
    for s in (1e-6, 1.0):
        c = dem.Cylinder((0, 0, 0), (0, 0, 1), 0.2 * s, s)
        d = dem.pack(c, n=200, seed=1).with_contacts()
        assert np.all(c.sdf(d.x) + d.r <= 0)
        values.append(dem.solve_network(dem.build(d), RHO, ends(d, c, "top", "bottom")).resistance_ohm * s)
    assert values[0] == pytest.approx(values[1], rel=0.02)


def test_thermal_step_bound_scales_as_length_squared(bar50):
    d, g = bar50
    ref = th.step_bounds(th.thermal_system(g, MAT, np.zeros(d.n)))
    for s in (1e-6, 1e3):
        gs = dem.build(dem.Domain(d.x * s, d.r * s, d.bonds))
        b = th.step_bounds(th.thermal_system(gs, MAT, np.zeros(d.n)))
        assert b.dt_eigen_s == pytest.approx(ref.dt_eigen_s * s**2, rel=1e-10)
        assert b.dt_monotone_s == pytest.approx(ref.dt_monotone_s * s**2, rel=1e-10)


# -- a broken specimen ----------------------------------------------------------------------------------------
def test_specimen_broken_in_two(rod):
    d, g, e, r0 = rod
    z = d.x[:, 2]
    cut = (z[g.pairs[:, 0]] < 2.5e-3) != (z[g.pairs[:, 1]] < 2.5e-3)
    broken = g.after_breakage(~cut)
    sol = dem.solve_network(broken, RHO, e)
    assert sol.resistance_ohm == np.inf
    assert np.all(np.isfinite(sol.potential_V[~sol.floating]))
    assert np.allclose(sol.branch_current_A, 0, atol=1e-12 / r0)  # round-off of the intact current 1 V / R0
    # Joule + conduction on the broken graph: no current, no heat; temperatures finite and unchanged
    fixed = {"hi": (e["hi"][0], ROOM_TEMPERATURE_K), "lo": (e["lo"][0], ROOM_TEMPERATURE_K)}
    for scheme in ("explicit", "backward-euler"):
        r = th.simulate(broken, sol, MAT, t_end_s=0.01, dt_s=None if scheme == "explicit" else 1e-3, scheme=scheme,
                        fixed=fixed)
        assert np.all(np.isfinite(r.temperature_K)) and np.allclose(r.temperature_K, ROOM_TEMPERATURE_K, atol=1e-9)
    # a heat source in one half: it warms that half only, finite everywhere, energy kept
    q = np.where(z > 2.5e-3, 1e-3, 0.0)
    r = th.simulate(broken, q, MAT, t_end_s=0.01, scheme="backward-euler", dt_s=1e-3)
    assert np.all(np.isfinite(r.temperature_K)) and r.energy_error < 1e-10
    assert np.all(r.temperature_K[z < 2.5e-3 - 2 * d.rbar] == pytest.approx(ROOM_TEMPERATURE_K, abs=1e-9))


def test_slab_cut_out_floats_and_stays_finite(rod):
    """Both faces of a middle slab cut: the slab floats (NaN potential), gets no Joule heat, stays finite."""
    d, g, e, r0 = rod
    z = d.x[:, 2]
    band = (z > 2e-3) & (z < 3e-3)
    cut = band[g.pairs[:, 0]] != band[g.pairs[:, 1]]
    broken = g.after_breakage(~cut)
    sol = dem.solve_network(broken, RHO, e)
    assert sol.resistance_ohm == np.inf and sol.n_floating >= band.sum()
    assert np.all(np.isnan(sol.potential_V[band]))
    q = th.joule_sources(broken, sol)
    assert np.all(np.isfinite(q)) and np.all(q >= 0) and q.sum() <= 1e-12 / r0  # vs 1 V^2 / R0 intact
    with warnings.catch_warnings():
        warnings.simplefilter("error")  # no NaN warnings from inside
        r = th.simulate(broken, sol, MAT, t_end_s=0.01, dt_s=1e-3, scheme="crank-nicolson")
    assert np.all(np.isfinite(r.temperature_K))
    with pytest.raises(ValueError, match="touch no electrode"):  # or refused outright, if asked
        dem.solve_network(broken, RHO, e, floating="refuse")
