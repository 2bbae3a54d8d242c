"""Cohesive beams and quasi-static brittle mechanics (dem.beams, dem.mechanics)."""

import numpy as np
import pytest

from dem import Cylinder, Domain, build, on_face, pack, solve_network
from dem.beams import BeamParameters, assemble, beams, stress
from dem.mechanics import (
    Equilibrium,
    axial_force,
    calibrate,
    calibrate_torsion,
    load_to_failure,
    stretch,
    torque,
    twist,
)
from materials import CAST_IRON_40

R, L = 1e-3, 5e-3
G, TAU_Y, RHO_E = CAST_IRON_40.G, CAST_IRON_40.tau_y, CAST_IRON_40.rho_e
TARGET = G * np.pi * R**4 / 2 / L  # G J / l [N m / rad]
THETA_Y = TAU_Y * L / (G * R)


@pytest.fixture(scope="module")
def rod(packed):
    c = Cylinder([0, 0, 0], [0, 0, 1], R, L)
    d = packed(c, 600)
    return d, on_face(d, c, "bottom"), on_face(d, c, "top")


def _two(direction=(1.0, 0.4, -0.3), length=1e-3, radius=1e-4):
    e = np.asarray(direction) / np.linalg.norm(direction)
    return Domain(np.array([[0, 0, 0], length * e]), np.full(2, radius), np.array([[0, 1]])), e


# -- one beam against Euler-Bernoulli theory ---------------------------------------------------------------
@pytest.mark.parametrize("direction", [(1, 0, 0), (0, 0, 1), (1.0, 0.4, -0.3)])
def test_cantilever_axial_bending_torsion(direction):
    d, e = _two(direction)
    p = BeamParameters(2e11, 0.8, 0.3)
    bm = beams(d, p)
    K = assemble(bm, 2).toarray()[6:, 6:]  # element 0 clamped
    Lb, E, Gm = bm.length[0], p.E_mu, p.G_mu
    A, I, J = bm.area[0], bm.inertia[0], bm.polar[0]
    e2, e3 = bm.frame[0, 1], bm.frame[0, 2]

    def compliance(force, moment):
        u = np.linalg.solve(K, np.r_[force, moment])
        return u @ np.r_[force, moment]

    assert 1 / compliance(e, 0 * e) == pytest.approx(E * A / Lb, rel=1e-12)
    assert 1 / compliance(e2, 0 * e) == pytest.approx(3 * E * I / Lb**3, rel=1e-10)
    assert 1 / compliance(e3, 0 * e) == pytest.approx(3 * E * I / Lb**3, rel=1e-10)
    assert 1 / compliance(0 * e, e) == pytest.approx(Gm * J / Lb, rel=1e-12)
    assert 1 / compliance(0 * e, e2) == pytest.approx(E * I / Lb, rel=1e-10)  # tip moment: M L / (E I)


def test_stress_measures_of_one_beam():
    d, e = _two()
    p = BeamParameters(1e11, 1.0)
    bm = beams(d, p)
    u = np.zeros(12)
    u[6:9] = 1e-6 * e  # pure stretch: sigma = E strain
    assert stress(bm, u, "normal")[0] == pytest.approx(p.E_mu * 1e-6 / bm.length[0], rel=1e-12)
    assert stress(bm, u)[0] == pytest.approx(p.E_mu * 1e-6 / bm.length[0], rel=1e-12)
    u[:] = 0
    u[9:12] = 1e-3 * e  # pure twist: sigma_1 = tau = G r theta / L, no normal stress
    tau = p.G_mu * bm.radius[0] * 1e-3 / bm.length[0]
    assert stress(bm, u)[0] == pytest.approx(tau, rel=1e-12)
    assert abs(stress(bm, u, "normal")[0]) < 1e-9 * tau


def test_rigid_body_motions_strain_no_beam(rod):
    d, _, _ = rod
    bm = beams(d, BeamParameters(1e11, 0.5))
    K = assemble(bm, d.n)
    scale = np.abs(K).max() * 1e-3  # a typical displacement of 1 mm
    rng = np.random.default_rng(0)
    for _ in range(3):
        a, w = rng.normal(size=3) * 1e-3, rng.normal(size=3)
        u = np.zeros((d.n, 6))
        u[:, :3] = a + np.cross(w, d.x)
        u[:, 3:] = w
        assert np.abs(K @ u.ravel()).max() < 1e-12 * scale
        assert np.abs(stress(bm, u.ravel())).max() < 1e-12 * 1e11 * np.abs(w).max()


# -- equilibrium and calibration -----------------------------------------------------------------------------
def test_solvers_agree_and_reactions_balance(rod):
    d, bot, top = rod
    p = BeamParameters(1e11, 0.5)
    eq = Equilibrium(d, p, twist(d, bot, top))
    eqd = Equilibrium(d, p, twist(d, bot, top), method="direct")
    u, ud = eq.solve(), eqd.solve()
    assert np.abs(u - ud).max() < 1e-7 * np.abs(ud).max()
    assert torque(eq, top) + torque(eq, bot) == pytest.approx(0, abs=1e-7 * torque(eq, top))
    free = ~eq.prescribed & ~eq.floating
    assert np.abs(eqd.forces()[free]).max() < 1e-9 * np.abs(eqd.forces()[top]).max()


def test_torsion_calibration_matches_GJ_over_l(rod):
    d, bot, top = rod
    cal, _ = calibrate_torsion(d, bot, top, TARGET, theta_y=THETA_Y)
    # an independent solve (direct, fresh system) with the calibrated parameters
    eq = Equilibrium(d, cal.params, twist(d, bot, top), method="direct")
    eq.solve()
    assert torque(eq, top) == pytest.approx(TARGET, rel=1e-6)
    assert abs(cal.rel_error) < 1e-9


def test_tension_calibration_matches_EA_over_l(rod):
    d, bot, top = rod
    E = 2 * G * (1 + 0.26)
    target = E * np.pi * R**2 / L
    sup = stretch(d, bot, top)
    cal, _ = calibrate(d, sup, lambda e: axial_force(e, top), target)
    eq = Equilibrium(d, cal.params, sup, method="direct")
    eq.solve()
    assert axial_force(eq, top) == pytest.approx(target, rel=1e-6)


def test_calibration_reproducible_from_seed():
    c = Cylinder([0, 0, 0], [0, 0, 1], R, L)

    def e_mu(seed):
        d = pack(c, n=400, seed=seed).with_contacts()
        return calibrate_torsion(d, on_face(d, c, "bottom"), on_face(d, c, "top"), TARGET)[0].params.E_mu

    a, b, other = e_mu(5), e_mu(5), e_mu(6)
    assert a == b
    assert a != other
    assert abs(a / other - 1) < 0.2  # same statistics, another packing


def test_in_place_breaks_match_a_fresh_system(rod):
    d, bot, top = rod
    p = BeamParameters(1e11, 0.5)
    eq = Equilibrium(d, p, twist(d, bot, top))
    eq.solve()
    k = np.random.default_rng(1).choice(len(d.bonds), 200, replace=False)
    for part in np.array_split(k, 20):
        eq.remove(part)
        eq.solve()
    fresh = Equilibrium(d, p, twist(d, bot, top), method="direct")
    fresh.remove(k)
    assert np.abs(eq.solve() - fresh.solve()).max() < 1e-7 * np.abs(fresh.solve()).max()
    assert torque(eq, top) == pytest.approx(torque(fresh, top), rel=1e-7)


def test_breaks_update_the_stiffness_in_place_as_a_fresh_assembly(rod, monkeypatch):
    """Breaks that leave every element held change the stored block matrix in place (no assembly): it is the
    matrix assembled afresh without those beams, to round-off, and so is the equilibrium."""
    d, bot, top = rod
    p = BeamParameters(1e11, 0.5)
    eq = Equilibrium(d, p, twist(d, bot, top))
    eq.solve()
    degree = np.bincount(d.bonds.ravel(), minlength=d.n)
    k = []
    for b in np.random.default_rng(2).permutation(len(d.bonds)):
        i, j = d.bonds[b]
        if degree[i] > 5 and degree[j] > 5 and len(k) < 120:  # both ends keep at least five beams
            k.append(b)
            degree[[i, j]] -= 1
    builds = []
    assemble_afresh = Equilibrium._build
    monkeypatch.setattr(Equilibrium, "_build", lambda self: (builds.append(1), assemble_afresh(self))[1])
    for part in np.array_split(np.array(k), 12):
        eq.remove(part)
        eq.solve()
    assert not builds and len(k) == 120  # every break in place
    monkeypatch.undo()
    cracked = Domain(d.x, d.r, np.delete(d.bonds, k, axis=0))  # assembled without those beams
    fresh = Equilibrium(cracked, p, twist(cracked, bot, top), method="direct")
    assert eq._K.shape == fresh._K.shape
    assert abs(eq._K.tocsr() - fresh._K.tocsr()).max() <= 1e-12 * abs(fresh._K.tocsr()).max()
    assert np.abs(eq.solve() - fresh.solve()).max() < 1e-7 * np.abs(fresh.solve()).max()


def test_element_cut_loose_floats_and_carries_nothing(rod):
    d, bot, top = rod
    eq = Equilibrium(d, BeamParameters(1e11, 0.5), twist(d, bot, top))
    inner = np.nonzero(~eq.prescribed & (d.neighbour_count() > 3))[0][0]
    eq.remove(np.any(d.bonds == inner, axis=1))
    u = eq.solve()
    assert eq.floating[inner] and np.all(u[inner] == 0)
    assert not eq.cut()


# -- brittle failure and the resistance -------------------------------------------------------------------------
def test_first_break_at_theta_y_and_loading_stops_when_cut(rod):
    d, bot, top = rod
    cal, eq = calibrate_torsion(d, bot, top, TARGET, theta_y=THETA_Y)
    seen = []
    hist = load_to_failure(eq, cal.threshold_Pa, np.arange(1, 121) * 1e-3, lambda e: torque(e, top),
                           batch_radius=4 * d.rbar, on_increment=lambda inc, e: seen.append(inc))
    assert hist.first_break == pytest.approx(THETA_Y, rel=1e-6)
    assert all(i.max_stress_ratio <= 1 + 1e-9 for i in seen)
    assert seen[0].response == pytest.approx(1e-3 * TARGET, rel=1e-6)  # linear before the first break
    if hist.cut:
        assert eq.cut() and seen[-1].load == hist.cut_at
        assert abs(seen[-1].response) < 1e-6 * seen[0].response * 1e3
    assert np.all(np.isnan(hist.broken_at) == eq.alive)


def _resistance(d, bot, top, graph):
    return solve_network(graph, RHO_E, {"top": (top, 1.0), "bottom": (bot, 0.0)}).resistance_ohm


def test_broken_bond_leaves_the_network_and_raises_R(rod):
    d, bot, top = rod
    g = build(d, "dem-paper")
    sol = solve_network(g, RHO_E, {"top": (top, 1.0), "bottom": (bot, 0.0)})
    k = int(np.argmax(np.abs(sol.branch_current_A)))
    broken = np.zeros(len(d.bonds), dtype=bool)
    broken[k] = True
    gk = g.without(broken)
    assert len(gk.pairs) == len(g.pairs) - 1 and not np.any(np.all(gk.pairs == d.bonds[k], axis=1))
    r0, r1 = sol.resistance_ohm, _resistance(d, bot, top, gk)
    assert r1 > r0 * (1 + 1e-9)  # Rayleigh: removing a conductor that carries current raises R
    more = broken.copy()
    more[np.argsort(-np.abs(sol.branch_current_A))[:20]] = True
    assert _resistance(d, bot, top, g.without(more)) >= r1


def test_cut_specimen_has_infinite_resistance_and_no_torque(rod):
    d, bot, top = rod
    z = d.x[:, 2]
    across = (z[d.bonds[:, 0]] - L / 2) * (z[d.bonds[:, 1]] - L / 2) < 0
    eq = Equilibrium(d, BeamParameters(1e11, 0.5), twist(d, bot, top))
    intact = torque(eq, top)
    assert not eq.cut()
    eq.remove(across)
    assert eq.cut()
    assert abs(torque(eq, top)) < 1e-6 * intact  # zero to the solver tolerance (rtol 1e-9 of the load)
    assert _resistance(d, bot, top, build(d, "dem-paper").without(across)) == float("inf")
    assert _resistance(d, bot, top, build(Domain(d.x, d.r, d.bonds[~across]), "dem-paper")) == float("inf")


# -- bad input --------------------------------------------------------------------------------------------------
@pytest.mark.parametrize("kw, name", [({"E_mu": -1.0}, "E_mu"), ({"E_mu": float("nan")}, "E_mu"),
                                      ({"E_mu": 1e9, "radius_ratio": 0.0}, "radius_ratio"),
                                      ({"E_mu": 1e9, "radius_ratio": 3.0}, "radius_ratio"),
                                      ({"E_mu": 1e9, "nu_mu": 0.5}, "nu_mu"),
                                      ({"E_mu": "1e9"}, r"E_mu .* must be a finite number > 0 \[Pa\], got '1e9'"),
                                      ({"E_mu": True}, r"E_mu .* got True")])
def test_bad_beam_parameters_are_refused(kw, name):
    with pytest.raises(ValueError, match=name):
        BeamParameters(**kw)


def test_bad_loading_is_refused(rod):
    d, bot, top = rod
    with pytest.raises(ValueError, match="target"):
        calibrate_torsion(d, bot, top, -1.0)
    with pytest.raises(ValueError, match=r"target \(stiffness\) must be a finite number > 0 .*, got '1e-3'"):
        calibrate_torsion(d, bot, top, "1e-3")
    with pytest.raises(ValueError, match="theta_y"):
        calibrate_torsion(d, bot, top, TARGET, theta_y=0.0)
    with pytest.raises(ValueError, match="twice"):
        twist(d, bot, bot)
    with pytest.raises(ValueError, match="selects no element"):
        twist(d, bot, np.array([], dtype=int))
    eq = Equilibrium(d, BeamParameters(1e11, 0.5), twist(d, bot, top))
    with pytest.raises(ValueError, match="threshold"):
        load_to_failure(eq, -1.0, [0.01], lambda e: 0.0)
    with pytest.raises(ValueError, match="increasing"):
        load_to_failure(eq, 1e9, [0.02, 0.01], lambda e: 0.0)
    with pytest.raises(ValueError, match="batch_radius"):
        load_to_failure(eq, 1e9, [0.01], lambda e: 0.0, batch_radius=-1.0)
    with pytest.raises(ValueError, match="solver method"):
        Equilibrium(d, BeamParameters(1e11, 0.5), twist(d, bot, top), method="magic")
