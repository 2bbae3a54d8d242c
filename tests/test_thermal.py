"""dem.thermal: Joule sources, energy balance, step bounds, time schemes against exact solutions."""

import math
import warnings

import numpy as np
import pytest

from common.thermal import (
    DEFAULT_SCHEME,
    IMPLICIT_SCHEMES,
    ROOM_TEMPERATURE_K,
    SCHEMES,
    Coupling,
    CouplingError,
    StabilityError,
    ThermalRunaway,
    scheme_theta,
)
from dem import TransportGraph, solve_network
from dem import thermal as th
from dem.thermal import stepping
from materials import STEEL_304L, Material

MAT = STEEL_304L
RHO_E = STEEL_304L.rho_e


# -- fixtures and hand-built graphs --------------------------------------------------------------------------
@pytest.fixture(scope="module")
def rod(solved_rod):
    """A 400-element packing of the paper's rod, 1 V across, solved exactly (direct solver)."""
    return solved_rod


def chain(n_cells, length=1e-3, area=1e-6, ghost=True):
    """A bar of ``n_cells`` equal cells (volume ``area h``), element 0 a boundary element.

    ``ghost=True``: element 0 sits on the end face x = 0, half a cell from cell 1 (link ``2 area / h``), so a
    fixed temperature there is the Dirichlet face of a finite-volume bar whose far end (x = L) is adiabatic.
    ``ghost=False``: element 0 is a cell like the others (a uniform chain of ``n_cells + 1`` elements).
    """
    h = length / n_cells
    pairs = np.column_stack([np.arange(n_cells), np.arange(1, n_cells + 1)]).astype(np.int64)
    shape = np.full(n_cells, area / h)
    if ghost:
        shape[0] = 2 * area / h
    x = np.arange(n_cells + 1.0) * h
    if ghost:
        x[1:] -= 0.5 * h
    return TransportGraph(pairs, shape, np.full(n_cells + 1, area * h), "chain"), x, h


def lattice(nx, ny, nz, h):
    """Cubic lattice, node-centred along x (end layers have half volume), cell-centred in y, z: its volumes
    are the true volumes of a bar of length (nx - 1) h and section ny nz h^2 (volume fraction 1)."""
    idx = np.arange(nx * ny * nz).reshape(nx, ny, nz)
    pairs = np.concatenate([np.column_stack([idx[:-1].ravel(), idx[1:].ravel()]),
                            np.column_stack([idx[:, :-1].ravel(), idx[:, 1:].ravel()]),
                            np.column_stack([idx[:, :, :-1].ravel(), idx[:, :, 1:].ravel()])])
    pairs = pairs.astype(np.int64)
    volume = np.full((nx, ny, nz), h**3)
    volume[[0, -1]] *= 0.5
    return TransportGraph(pairs, np.full(len(pairs), h), volume.ravel(), "lattice"), idx


def fourier_bar(x, t, s, length, mat, terms=4000):
    """Bar 0 < x < L, T(0) = 0, dT/dx(L) = 0, T(x, 0) = 0, uniform source s [W/m^3]:
    ``T = s / lam sum_k 2 / (L mu_k^3) sin(mu_k x) (1 - exp(-alpha mu_k^2 t))``,
    ``mu_k = (2k + 1) pi / (2L)``."""
    mu = (2 * np.arange(terms) + 1) * np.pi / (2 * length)
    modes = 2 / (length * mu**3) * (1 - np.exp(-mat.diffusivity * mu**2 * t))
    return s / mat.lam * np.sin(np.outer(x, mu)) @ modes


# -- Joule sources -------------------------------------------------------------------------------------------
def test_sources_conserve_power(rod):
    g, sol = rod["g"], rod["sol"]
    p = th.branch_power(g, sol)
    q = th.element_sources(g, p)
    assert np.all(p >= 0)
    assert q.sum() == pytest.approx(p.sum(), rel=1e-13)
    assert q.sum() == pytest.approx(rod["VI"], rel=1e-10)  # u^T K u = V I
    assert th.joule_sources(g, sol, eta=0.3).sum() == pytest.approx(0.3 * rod["VI"], rel=1e-10)
    # half and half: element i gets half of each of its branches
    i = g.pairs[0, 0]
    mine = (g.pairs[:, 0] == i) | (g.pairs[:, 1] == i)
    assert q[i] == pytest.approx(0.5 * p[mine].sum(), rel=1e-14)


def test_floating_elements_carry_no_power():
    # 0-1-2 chain between electrodes, 3-4 a floating pair
    g = TransportGraph(np.array([[0, 1], [1, 2], [3, 4]]), np.ones(3), np.ones(5), "t")
    sol = solve_network(g, 1.0, {"a": ([0], 1.0), "b": ([2], 0.0)}, method="direct")
    assert sol.n_floating == 2
    p = th.branch_power(g, sol)
    q = th.element_sources(g, p)
    np.testing.assert_allclose(p, [0.25, 0.25, 0.0], rtol=1e-14)
    np.testing.assert_allclose(q, [0.125, 0.25, 0.125, 0, 0], rtol=1e-14)
    unit = Material("unit", rho_c=1.0, c=1.0, lam=1.0)
    r = th.simulate(g, sol, unit, t_end_s=1.0, dt_s=0.1, scheme="backward-euler", T0_K=0.0)
    assert np.all(np.isfinite(r.temperature_K)) and r.temperature_K[3] == 0 and r.temperature_K[4] == 0


# -- energy balance ------------------------------------------------------------------------------------------
def test_pure_joule_is_exact_and_conserves_energy(rod):
    g, sol = rod["g"], rod["sol"]
    t_end = 0.01
    r = th.simulate(g, sol, MAT, t_end_s=t_end, conduction=False, T0_K=300.0, snapshot_times_s=[0.005])
    assert r.n_steps == 1 and r.scheme == "exact" and np.isinf(r.bounds.dt_eigen_s)
    assert r.stored_J[-1] == pytest.approx(rod["VI"] * t_end, rel=1e-10)
    assert r.energy_error < 1e-12
    q, C = th.joule_sources(g, sol), th.heat_capacity(g, MAT)
    np.testing.assert_allclose(r.temperature_K - 300.0, q * t_end / C, rtol=1e-12)
    np.testing.assert_allclose(r.snapshots_K[0] - 300.0, q * 0.005 / C, rtol=1e-12)
    # sampling does not change an exact solution
    r2 = th.simulate(g, sol, MAT, t_end_s=t_end, dt_s=1e-3, conduction=False, T0_K=300.0, probes=[0, 5])
    assert len(r2.times_s) == 11 and np.allclose(r2.temperature_K, r.temperature_K, rtol=1e-13)
    np.testing.assert_allclose(r2.probe_K[:, 1] - 300.0, q[5] / C[5] * r2.times_s, rtol=1e-12)


@pytest.mark.parametrize("scheme", sorted(SCHEMES))
def test_energy_with_conduction_adiabatic(rod, scheme):
    g, sol = rod["g"], rod["sol"]
    r = th.simulate(g, sol, MAT, t_end_s=0.01, dt_s=2e-4, scheme=scheme, T0_K=ROOM_TEMPERATURE_K)
    assert r.energy_error < 1e-12
    assert r.stored_J[-1] == pytest.approx(rod["VI"] * 0.01, rel=1e-10)
    assert r.boundary_J[-1] == 0.0
    C = th.heat_capacity(g, MAT)
    assert r.mean_weighted_K[-1] - ROOM_TEMPERATURE_K == pytest.approx(rod["VI"] * 0.01 / C.sum(), rel=1e-10)


@pytest.mark.parametrize("scheme,method", [("explicit", "direct"), ("backward-euler", "direct"),
                                           ("crank-nicolson", "direct"), ("backward-euler", "amg-cg"),
                                           ("crank-nicolson", "jacobi-cg")])
def test_energy_with_fixed_ends(rod, scheme, method):
    g, sol = rod["g"], rod["sol"]
    dt = 1e-3 if scheme == "explicit" else 5e-3
    r = th.simulate(g, sol, MAT, t_end_s=0.2, dt_s=dt, scheme=scheme, fixed=rod["fixed"], method=method,
                    record_every=7)
    np.testing.assert_allclose(r.joule_J, rod["VI"] * r.times_s, rtol=1e-12)
    assert r.boundary_J[-1] > 0.1 * r.joule_J[-1]  # real heat loss through the ends
    assert r.energy_error < 1e-10
    assert np.all(r.temperature_K[rod["top"]] == ROOM_TEMPERATURE_K)


def test_uniform_field_gives_uniform_temperature():
    h, nx, ny, nz = 1e-4, 11, 4, 3
    g, idx = lattice(nx, ny, nz, h)
    sol = solve_network(g, RHO_E, {"left": (idx[0].ravel(), 1.0), "right": (idx[-1].ravel(), 0.0)},
                        method="direct")
    length, area = (nx - 1) * h, ny * nz * h**2
    assert sol.resistance_ohm == pytest.approx(RHO_E * length / area, rel=1e-12)
    VI = 1.0 / sol.resistance_ohm
    theory = VI * 0.01 / (MAT.rho_c * MAT.c * length * area)  # eq. 13 with f_v = 1 over the whole bar
    for conduction in (False, True):
        r = th.simulate(g, sol, MAT, t_end_s=0.01, dt_s=1e-3, scheme="crank-nicolson", conduction=conduction,
                        T0_K=0.0)
        np.testing.assert_allclose(r.temperature_K, theory, rtol=1e-10)
        assert r.stored_J[-1] == pytest.approx(VI * 0.01, rel=1e-12)


# -- 1-D conduction against the Fourier series ---------------------------------------------------------------
def test_bar_against_fourier_series_converges():
    length, area, s = 1e-3, 1e-6, 1e9  # s: source density [W/m^3]
    t = 0.1 * length**2 / MAT.diffusivity
    errs, hs = [], []
    for n in (10, 20, 40, 80):
        g, x, h = chain(n, length, area)
        q = np.full(n + 1, s * area * h)
        q[0] = 0.0
        r = th.simulate(g, q, MAT, t_end_s=t, dt_s=h**2 / MAT.diffusivity / 4, scheme="crank-nicolson",
                        fixed={"end": ([0], 0.0)}, T0_K=0.0)
        exact = fourier_bar(x[1:], t, s, length, MAT)
        errs.append(np.max(np.abs(r.temperature_K[1:] - exact)) / np.max(exact))
        hs.append(h)
        assert r.energy_error < 1e-10
    rate = np.polyfit(np.log(hs), np.log(errs), 1)[0]
    assert errs[-1] < 1e-3
    assert abs(rate - 2.0) < 0.15, (errs, rate)


def test_uniform_chain_bounds_match_paper():
    # interior of a uniform chain: lambda_max -> 4 alpha / h^2, so dt_eigen -> h^2 / (2 alpha) = eq. 14
    g, _, h = chain(200, ghost=False)
    system = th.thermal_system(g, MAT, np.zeros(g.n))
    b = th.step_bounds(system, l_min=h, material=MAT)
    assert b.dt_gershgorin_s == pytest.approx(b.dt_paper_s, rel=1e-12)
    assert b.dt_monotone_s == pytest.approx(b.dt_paper_s, rel=1e-12)
    assert b.dt_paper_s <= b.dt_eigen_s < 1.001 * b.dt_paper_s


# -- schemes -------------------------------------------------------------------------------------------------
def test_schemes_converge_to_exact(rod):
    g, sol, fixed = rod["g"], rod["sol"], rod["fixed"]
    system = th.thermal_system(g, MAT, th.joule_sources(g, sol), fixed=fixed)
    b = th.step_bounds(system)
    t_end = 40 * b.dt_eigen_s
    exact = th.exact_rise(system, ROOM_TEMPERATURE_K, [t_end])[0]
    scale = np.max(np.abs(exact))
    err = {}
    for scheme in SCHEMES:
        err[scheme] = []
        for f in (0.4, 0.2, 0.1):
            r = th.simulate(g, sol, MAT, t_end_s=t_end, dt_s=f * b.dt_eigen_s, scheme=scheme, fixed=fixed)
            err[scheme].append(np.max(np.abs(r.temperature_K - ROOM_TEMPERATURE_K - exact)) / scale)
    for scheme, order in (("explicit", 1), ("backward-euler", 1), ("crank-nicolson", 2)):
        rate = np.log2(err[scheme][0] / err[scheme][-1]) / 2
        assert abs(rate - order) < 0.2, (scheme, err[scheme])
    assert err["explicit"][-1] < 5e-3 and err["backward-euler"][-1] < 5e-3
    assert err["crank-nicolson"][-1] < 1e-4
    # explicit and implicit agree at small steps
    r_fe = th.simulate(g, sol, MAT, t_end_s=t_end, dt_s=0.1 * b.dt_eigen_s, fixed=fixed, scheme="explicit")
    r_cn = th.simulate(g, sol, MAT, t_end_s=t_end, dt_s=0.1 * b.dt_eigen_s, scheme="crank-nicolson", fixed=fixed)
    assert np.max(np.abs(r_fe.temperature_K - r_cn.temperature_K)) < 5e-3 * scale


def test_exact_rise_expm_matches_modal():
    g, _, h = chain(30)
    q = np.full(g.n, 1.0)
    system = th.thermal_system(g, MAT, q, fixed={"end": ([0], 0.0)})
    t = np.array([0.0, 3.0, 1.0]) * th.step_bounds(system).dt_eigen_s * 20
    expm = th.exact_rise(system, 0.0, t)
    modal = th.exact_rise(system, 0.0, t, method="modal")
    np.testing.assert_allclose(expm, modal, rtol=1e-10, atol=1e-12 * np.abs(modal).max())
    assert np.all(expm[0] == 0)


def test_implicit_solver_set_up_once(rod, monkeypatch):
    built = []

    class Counting(stepping.LinearSolver):
        def __init__(self, *a, **kw):
            built.append(1)
            super().__init__(*a, **kw)

    monkeypatch.setattr(stepping, "LinearSolver", Counting)
    r = th.simulate(rod["g"], rod["sol"], MAT, t_end_s=0.1, dt_s=0.005, scheme="backward-euler",
                    fixed=rod["fixed"])
    assert r.n_steps == 20 and len(built) == 1


def test_crank_nicolson_oscillates_backward_euler_monotone():
    g, _, h = chain(50, ghost=False)
    system = th.thermal_system(g, MAT, np.zeros(g.n), fixed={"cold": ([0], 0.0)})
    dt = 100 * th.step_bounds(system).dt_eigen_s
    kw = {"t_end_s": 20 * dt, "dt_s": dt, "fixed": {"cold": ([0], 0.0)}, "T0_K": 1.0, "probes": [1, 2]}
    cn = th.simulate(g, np.zeros(g.n), MAT, scheme="crank-nicolson", **kw).probe_K[:, 0]
    be = th.simulate(g, np.zeros(g.n), MAT, scheme="backward-euler", **kw).probe_K[:, 0]
    dcn, dbe = np.diff(cn), np.diff(be)
    assert np.sum(np.diff(np.sign(dcn)) != 0) >= 5  # CN: the increments change sign again and again
    assert cn.min() < 0  # and undershoot the cold wall
    assert np.all(dbe <= 0) and be.min() >= 0 and be.max() <= 1  # BE: monotone, within the bounds


# -- step bounds and the guard -------------------------------------------------------------------------------
@pytest.mark.parametrize("seed", [0, 1, 2])
def test_bounds_ordering_on_random_graphs(seed):
    rng = np.random.default_rng(seed)
    n, m = 150, 600
    pairs = np.unique(np.sort(rng.integers(0, n, (m, 2)), axis=1), axis=0)
    pairs = pairs[pairs[:, 0] != pairs[:, 1]]
    g = TransportGraph(pairs, rng.uniform(1e-5, 1e-3, len(pairs)), rng.uniform(1e-12, 1e-10, n), "random")
    fixed = {"sink": (rng.choice(n, 10, replace=False), 0.0)} if seed else None
    system = th.thermal_system(g, MAT, np.zeros(n), fixed=fixed)
    b = th.step_bounds(system)
    assert b.dt_monotone_s <= b.dt_gershgorin_s * (1 + 1e-12) and b.dt_gershgorin_s <= b.dt_eigen_s * (1 + 1e-12)
    fi = system.free
    A = system.G[fi][:, fi].toarray() / system.C[fi][:, None]
    assert 2 / np.max(np.linalg.eigvals(A).real) == pytest.approx(b.dt_eigen_s, rel=1e-10)


def test_lanczos_bound_matches_dense_and_errs_safe(rod, monkeypatch):
    system = th.thermal_system(rod["g"], MAT, np.zeros(rod["g"].n), fixed=rod["fixed"])
    lanczos = th.step_bounds(system)
    monkeypatch.setattr(th.bounds, "DENSE_EIGEN_MAX", 10**4)
    dense = th.step_bounds(system)
    assert dense.eigen_method == "dense" and lanczos.eigen_method == "lanczos"
    assert lanczos.lambda_max_per_s >= dense.lambda_max_per_s * (1 - 1e-14)  # an upper estimate: the guard errs safe
    assert lanczos.dt_eigen_s == pytest.approx(dense.dt_eigen_s, rel=1e-6)


def test_guard_refuses_unstable_explicit_step(rod):
    g, sol, fixed = rod["g"], rod["sol"], rod["fixed"]
    b = th.simulate(g, sol, MAT, t_end_s=0.0, dt_s=1.0, fixed=fixed, scheme="explicit").bounds
    ok = th.simulate(g, sol, MAT, t_end_s=100 * b.dt_eigen_s, dt_s=0.99 * b.dt_eigen_s, fixed=fixed, scheme="explicit")
    assert np.all(np.isfinite(ok.temperature_K))
    with pytest.raises(StabilityError, match=r"dt = .* exceeds the stability bound dt_eigen"):
        th.simulate(g, sol, MAT, t_end_s=100 * 1.01 * b.dt_eigen_s, dt_s=1.01 * b.dt_eigen_s, fixed=fixed,
                    scheme="explicit")
    # substepping: warned, stable, and right
    t_end = 10 * b.dt_eigen_s
    with pytest.warns(RuntimeWarning, match="substeps"):
        sub = th.simulate(g, sol, MAT, t_end_s=t_end, dt_s=t_end / 2, fixed=fixed, substep=True, scheme="explicit")
    assert sub.substeps >= 5
    system = th.thermal_system(g, MAT, th.joule_sources(g, sol), fixed=fixed)
    exact = th.exact_rise(system, ROOM_TEMPERATURE_K, [t_end])[0]
    assert np.max(np.abs(sub.temperature_K - ROOM_TEMPERATURE_K - exact)) < 0.05 * np.max(exact)
    # guard off: an unstable run is still never allowed to blow up quietly
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", RuntimeWarning)
        with pytest.raises(StabilityError, match="non-finite"):
            th.simulate(g, sol, MAT, t_end_s=5000 * b.dt_eigen_s, dt_s=1.5 * b.dt_eigen_s, fixed=fixed, guard=False,
                        scheme="explicit")


# -- the shared vocabulary (common.thermal) ------------------------------------------------------------------
def test_one_error_of_each_kind_caught_as_either_engine_caught_it():
    """ThermalRunaway and CouplingError are the DEM's (StabilityError, a ValueError) and the FEM's
    (RuntimeError) at once."""
    for error in (ThermalRunaway(1.0, 3100.0, "hot"), CouplingError("no fixed point", 0.5, 400.0)):
        assert isinstance(error, StabilityError) and isinstance(error, ValueError) and isinstance(error, RuntimeError)
    assert str(ThermalRunaway(math.inf, 3100.0, "no steady state")).startswith("thermal runaway in the steady solve")
    assert CouplingError("x").t_s != CouplingError("x").t_s  # NaN: unknown


def test_scheme_names_and_the_default(rod):
    assert SCHEMES == {"explicit": 0.0, "backward-euler": 1.0, "crank-nicolson": 0.5}
    assert scheme_theta(DEFAULT_SCHEME) == 0.5
    with pytest.raises(ValueError, match="scheme must be one of backward-euler, crank-nicolson, got 'explicit'"):
        scheme_theta("explicit", IMPLICIT_SCHEMES)
    r = th.simulate(rod["g"], rod["sol"], MAT, t_end_s=0.01, dt_s=1e-3)
    assert r.scheme == DEFAULT_SCHEME
    with pytest.raises(ValueError, match="dt_s is required for scheme 'crank-nicolson'"):
        th.simulate(rod["g"], rod["sol"], MAT, t_end_s=0.01)
    assert Coupling(max_K=900.0).with_defaults(1e-4, 30) == Coupling(1e-4, 30, 900.0, "raise")
    assert Coupling(coupling_rtol=1e-6).with_defaults(1e-4, 30).coupling_rtol == 1e-6


# -- bad input -----------------------------------------------------------------------------------------------
@pytest.mark.parametrize("kw,match", [
    ({"dt_s": 0.0}, "dt_s"), ({"dt_s": -1e-3}, "dt_s"), ({"dt_s": float("nan")}, "dt_s"),
    ({"t_end_s": -1.0}, "t_end_s"), ({"t_end_s": float("inf")}, "t_end_s"),
    ({"eta": 1.5}, r"eta .*\[0, 1\]"), ({"eta": -0.1}, "eta"),
    ({"scheme": "rk4"}, "scheme"), ({"record_every": 0}, "record_every"),
    ({"T0_K": float("nan")}, "T0_K"), ({"fixed": {"x": ([10**6], 300.0)}}, "indices"),
    ({"fixed": {"x": ([0], float("inf"))}}, "temperature"), ({"probes": [-1]}, "probes"),
])
def test_bad_simulation_input(rod, kw, match):
    args = {"t_end_s": 0.01, "dt_s": 1e-3, "scheme": "explicit", **kw}
    with pytest.raises(ValueError, match=match):
        th.simulate(rod["g"], rod["sol"], MAT, **args)


@pytest.mark.parametrize("props,match", [
    ((0.0, 500.0, 15.0), r"rho_c .*must be a finite number > 0"), ((7900.0, -1.0, 15.0), r"c \(specific heat capacity"),
    ((7900.0, 500.0, float("nan")), "lam"), ((float("inf"), 500.0, 15.0), "rho_c"),
])
def test_bad_material(props, match):
    with pytest.raises(ValueError, match=match):
        Material("m", rho_c=props[0], c=props[1], lam=props[2])


def test_bad_source_shape(rod):
    with pytest.raises(ValueError, match="heat sources"):
        th.simulate(rod["g"], np.ones(3), MAT, t_end_s=0.01, dt_s=1e-3, scheme="explicit")
    with pytest.raises(ValueError, match="dt_s is required"):
        th.simulate(rod["g"], rod["sol"], MAT, t_end_s=0.01, scheme="backward-euler")


# -- held faces (dem-laguerre: boundary branches lam a_i / h_i to the face's temperature) ---------------------
def test_held_faces_give_the_parabola_of_a_heated_bar(laguerre_bar):
    """The 4 x 1 x 1 mm bar, 1 V along x, both end faces held at 300 K: steady T = T0 + s x (L - x) / (2 lam),
    s = sigma (V / L)^2.  With the end faces themselves held (dem-laguerre) the steady field is within 0.3 % of
    the rise's maximum at N = 1000 (measured 0.28 %; 0.11 % at 4000), all the Joule power leaves through the
    faces, and a long implicit run reaches that state with its energy balanced to round-off."""
    import scipy.sparse.linalg as spla

    from dem import Box, electrodes, face_electrode

    bar = Box((0, 0, 0), (4e-3, 1e-3, 1e-3))
    d, g = laguerre_bar
    sol = solve_network(g, RHO_E, electrodes(g, d, bar, {"hi": ("xmax", 1.0), "lo": ("xmin", 0.0)}), rtol=1e-13)
    q = th.joule_sources(g, sol)
    held = {"a": (face_electrode(g, "xmin"), 300.0), "b": (face_electrode(g, "xmax"), 300.0)}
    s = th.thermal_system(g, MAT, q, fixed=held)
    fi, Gff, _ = s.reduced()
    assert len(fi) == d.n and len(s.face_i) > 0  # the elements stay free
    T = np.full(d.n, 300.0)
    T += spla.spsolve(Gff.tocsc(), s.rate(T))
    L, src = 4e-3, (1.0 / 4e-3) ** 2 / RHO_E
    exact = 300.0 + src * d.x[:, 0] * (L - d.x[:, 0]) / (2 * MAT.lam)
    top = src * L**2 / (8 * MAT.lam)
    assert np.abs(T - exact).max() < 3e-3 * top
    assert s.face_heat_W(T) == pytest.approx(q.sum(), rel=1e-10)
    res = th.integrate(s, t_end_s=5.0, dt_s=0.05, scheme="backward-euler", T0_K=300.0)
    assert res.energy_error < 1e-12
    assert np.abs(res.temperature_K - T).max() < 1e-4 * top
    explicit = th.integrate(s, t_end_s=0.05, scheme="explicit", T0_K=300.0)  # dt_monotone
    assert explicit.energy_error < 1e-12 and explicit.boundary_J[-1] > 0
    # the faces' boundary branches tighten the explicit bound, and need conduction
    assert th.step_bounds(s).dt_eigen_s < th.step_bounds(th.thermal_system(g, MAT, q)).dt_eigen_s
    with pytest.raises(ValueError, match="held face exchanges heat by conduction"):
        th.thermal_system(g, MAT, q, fixed=held, conduction=False)
