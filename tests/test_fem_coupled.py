"""FEM reference, coupled electro-thermal solve and convection: closed forms, time orders, energy, runaway.

The adiabatic rod with a uniform field is a 0-D problem: every point follows
``rho_c c dtheta/dt = sigma(theta) E^2`` (voltage drive) or ``= rho(theta) J^2`` (current drive), with
``rho = rho_0 (1 + a theta)``.  A faceted P1 rod carries a slightly non-uniform field, so the closed forms use
the mesh's own resistance ``R0`` and volume (``V^2 / (R0 Vol)`` and ``I^2 R0 / Vol`` the power densities).
"""

import dataclasses

import numpy as np
import pytest

from common.thermal import ROOM_TEMPERATURE_K, Boundary, Coupling, CouplingError, Drive, Stepping, ThermalRunaway
from fem_reference import (
    fit_order,
    load_mesh,
    solve_conduction,
    solve_coupled,
    solve_heat,
)
from geometry import MM, rod
from materials import STEEL_304L, STEEL_304L_RHO_T, Linear, Table

RHO0, RHO_C, C, LAM = STEEL_304L.rho_e, STEEL_304L.rho_c, STEEL_304L.c, STEEL_304L.lam
RC = RHO_C * C  # [J/(m^3 K)]
T0 = ROOM_TEMPERATURE_K  # [K]
A = 3e-3        # a strong resistivity coefficient [1/K]
STRONG = dataclasses.replace(STEEL_304L, name="304L, strong rho_e(T)", rho_e=Linear(RHO0, A, T0))
VOLTS = {"top": ("top", 0.2), "bottom": ("bottom", 0.0)}
GROUND = {"bottom": ("bottom", 0.0)}
ENDS = {"bottom": ("bottom", T0), "top": ("top", T0)}


@pytest.fixture(scope="module")
def p1(tmp_path_factory):
    """A coarse faceted P1 rod, ``(mesh, R0 at rho_0 [ohm], volume [m^3])``."""
    fem = load_mesh(rod().mesh(1 * MM, order=1, path=tmp_path_factory.mktemp("m") / "rod1.msh"))
    return fem, solve_conduction(fem, RHO0, VOLTS).resistance_ohm, fem.volume_m3


@pytest.fixture(scope="module")
def p2(tmp_path_factory):
    """A curved P2 rod (h = 0.5 mm)."""
    return load_mesh(rod().mesh(0.5 * MM, order=2, path=tmp_path_factory.mktemp("m") / "rod2.msh"))


def _current_exact(p1, current, t):
    _, R0, vol = p1
    b = current ** 2 * R0 / (RC * vol)  # [K/s] at rho_0
    return (np.exp(A * b * t) - 1) / A


def test_adiabatic_voltage_drive_matches_closed_form(p1):
    """theta + a theta^2 / 2 = V^2 t / (R0 Vol rho_c c); the midpoint rule (CN) keeps that quadratic invariant, so
    it is met to the Picard tolerance at any step (measured -8e-8, the field's non-uniformity); BE lags."""
    fem, R0, vol = p1
    t_end = 2.0
    s = 0.2 ** 2 * t_end / (R0 * vol * RC)
    exact = (np.sqrt(1 + 2 * A * s) - 1) / A  # 589 K
    cn = solve_coupled(fem, STRONG, Drive(VOLTS), stepping=Stepping(t_end_s=t_end, dt_s=t_end / 4),
                       probes={"c": [0, 0, 2.5 * MM]})
    assert cn.mean_rise_K[-1] == pytest.approx(exact, rel=1e-6)
    be = solve_coupled(fem, STRONG, Drive(VOLTS),
                       stepping=Stepping(t_end_s=t_end, dt_s=t_end / 16, scheme="backward-euler"))
    assert -0.03 < be.mean_rise_K[-1] / exact - 1 < -0.01  # measured -0.021: first order, below
    for r in (cn, be):
        assert abs(r.energy_imbalance) < 1e-12
        assert r.joule_J > 0 and r.boundary_J == 0.0
        assert np.all(np.isfinite(r.rise_K)) and r.steady is False and r.runaway is None
    assert len(cn.times_s) == 5 and len(cn.picard_iterations) == 4 and np.all(cn.picard_iterations > 1)
    # the field follows the temperature: R(t) = R0 (1 + a theta), the current falls, the potential is held
    assert cn.resistance_ohm[0] == pytest.approx(R0, rel=1e-12)
    assert cn.resistance_ohm[-1] / R0 == pytest.approx(1 + A * exact, rel=1e-3)
    np.testing.assert_allclose(cn.electrode_potential_V["top"], 0.2)
    assert np.all(np.diff(cn.electrode_current_A["top"]) < 0)
    assert cn.cond.resistance_ohm == pytest.approx(cn.resistance_ohm[-1], rel=1e-12)
    assert cn.cond.power_W == pytest.approx(0.2 ** 2 / cn.resistance_ohm[-1], rel=1e-12)
    # the helpers
    assert cn.probe_rise_K["c"][-1] == pytest.approx(exact, rel=2e-3)
    assert cn.face_mean("top") == pytest.approx(exact, rel=2e-3)
    np.testing.assert_allclose(cn.temperature_K, T0 + cn.rise_K)
    assert cn.max_temperature_K[-1] >= T0 + cn.rise_K.max() - 1e-9
    # the final state's field (sigma(T) at the quadrature points) heats as the coupled run's last step did
    frozen = solve_heat(cn.cond, STEEL_304L, t_end_s=1e-3, dt_s=1e-3)
    assert cn.cond.sigma_qp is not None and frozen.joule_J == pytest.approx(cn.cond.power_W * 1e-3, rel=1e-12)


def test_adiabatic_current_drive_matches_exponential(p1):
    """theta = (exp(a b t) - 1) / a, b = I^2 R0 / (Vol rho_c c): CN at 64 steps within 1e-4 (measured 5e-5); the
    driven electrode's potential is found at each time, R = V / I."""
    fem, R0, _ = p1
    r = solve_coupled(fem, STRONG, Drive(GROUND, {"top": ("top", 100.0)}),
                      stepping=Stepping(t_end_s=2.0, dt_s=2.0 / 64))
    exact = _current_exact(p1, 100.0, 2.0)  # 791 K
    assert r.mean_rise_K[-1] == pytest.approx(exact, rel=1e-4)
    assert abs(r.energy_imbalance) < 1e-12
    np.testing.assert_allclose(r.electrode_current_A["top"], 100.0, rtol=1e-9)
    np.testing.assert_allclose(r.resistance_ohm, r.electrode_potential_V["top"] / 100.0, rtol=1e-9)
    assert r.resistance_ohm[-1] / R0 == pytest.approx(1 + A * exact, rel=2e-3)


def test_time_orders(p1):
    """The error against the exponential falls 4x per halving of dt for CN, 2x for BE (measured orders 2.00 and
    1.09 over dt = 1/4 .. 1/16 s)."""
    fem = p1[0]
    exact = _current_exact(p1, 100.0, 2.0)
    dts = np.array([1 / 4, 1 / 8, 1 / 16])
    orders = {}
    for scheme in ("crank-nicolson", "backward-euler"):
        err = [abs(solve_coupled(fem, STRONG, Drive(GROUND, {"top": ("top", 100.0)}),
                                 stepping=Stepping(t_end_s=2.0, dt_s=dt, scheme=scheme)).mean_rise_K[-1] / exact - 1)
               for dt in dts]
        orders[scheme] = fit_order(dts, err)
    assert orders["crank-nicolson"] > 1.8
    assert 0.8 < orders["backward-euler"] < 1.3


def test_heat_capacity_law_adiabatic(p1):
    """c = c0 (1 + b theta), constant rho_e, voltage drive: theta + b theta^2 / 2 = V^2 t / (R0 Vol rho_c c0), kept
    by the midpoint rule up to the faceted field's non-uniformity (measured -5.6e-9); the scheme stores exactly the
    Joule heat."""
    fem, R0, vol = p1
    b = 2e-3
    mat = dataclasses.replace(STEEL_304L, name="c(T)", c=Linear(C, b, T0))
    r = solve_coupled(fem, mat, Drive(VOLTS), stepping=Stepping(t_end_s=2.0, dt_s=0.5))
    s = 0.2 ** 2 * 2.0 / (R0 * vol * RHO_C * C)
    assert r.mean_rise_K[-1] == pytest.approx((np.sqrt(1 + 2 * b * s) - 1) / b, rel=1e-7)
    assert r.stored_J == pytest.approx(r.joule_J, rel=1e-12) and r.joule_J == pytest.approx(0.2 ** 2 / R0 * 2.0)
    assert np.all(r.picard_iterations > 1)


def test_conductivity_law_steady_kirchhoff(p2):
    """lam = lam0 (1 + b theta), ends held at T0, uniform q: the Kirchhoff variable phi = theta + b theta^2 / 2
    obeys lam0 phi'' = -q, so theta(z) = (sqrt(1 + 2 b phi) - 1) / b with phi = q z (l - z) / (2 lam0)
    (the P2 error, max 3.7e-4 of the peak at h = 0.5 mm, falls as h^4: 8.7e-5 at 0.35 mm, 1.9e-5 at 0.25 mm)."""
    b, V, l = 2e-3, 0.1, 5 * MM
    mat = dataclasses.replace(STEEL_304L, name="lam(T)", lam=Linear(LAM, b, T0))
    r = solve_coupled(p2, mat, Drive({"top": ("top", V), "bottom": ("bottom", 0.0)}), boundary=Boundary(fixed=ENDS),
                      order=2)
    z = np.linspace(0, l, 11)
    phi = (V / l) ** 2 / RHO0 * z * (l - z) / (2 * LAM)
    exact = (np.sqrt(1 + 2 * b * phi) - 1) / b  # 103 K at the centre (114 K with b = 0)
    _, rise = r.line([0, 0, 0], [0, 0, l], 11)
    assert np.abs(rise - exact).max() < 1e-3 * exact.max()
    assert rise[5] < 0.95 * (V / l) ** 2 / RHO0 * l ** 2 / (8 * LAM)  # far below the constant-lam parabola
    assert r.picard_iterations[0] > 3 and abs(r.energy_imbalance) < 1e-9  # CG at rtol 1e-10: measured 1.6e-12
    assert r.stored_J == 0.0 and r.boundary_J == pytest.approx(r.joule_J)


def test_constant_material_equals_conduction_plus_heat(p1):
    """Constant properties: one Picard pass per step, and the same numbers as solve_conduction + solve_heat
    (transient with held, convective and driven surfaces; steady)."""
    fem = p1[0]
    conv = {"side": ("side", 2000.0, 350.0)}
    fixed = {"bottom": ("bottom", 300.0)}
    probes = {"c": [0, 0, 2.5 * MM]}
    cond = solve_conduction(fem, RHO0, GROUND, currents={"top": ("top", 20.0)})
    for t_end, dt, scheme in ((0.5, 0.05, "crank-nicolson"), (None, None, "backward-euler")):
        heat = solve_heat(cond, STEEL_304L, t_end_s=t_end, dt_s=dt, scheme=scheme, fixed=fixed, convection=conv,
                          probes=probes)
        cpl = solve_coupled(fem, STEEL_304L, Drive(GROUND, {"top": ("top", 20.0)}),
                            stepping=Stepping(t_end_s=t_end, dt_s=dt, scheme=scheme),
                            boundary=Boundary(fixed=fixed, convection=conv), probes=probes)
        assert np.all(cpl.picard_iterations == 1)
        assert cpl.steady is heat.steady is (t_end is None)
        scale = np.abs(heat.rise_K).max()
        np.testing.assert_allclose(cpl.rise_K, heat.rise_K, rtol=0, atol=1e-10 * scale)
        np.testing.assert_allclose(cpl.times_s, heat.times_s)
        np.testing.assert_allclose(cpl.mean_rise_K, heat.mean_rise_K, rtol=1e-10)
        np.testing.assert_allclose(cpl.probe_rise_K["c"], heat.probe_rise_K["c"], rtol=1e-10)
        for k in ("joule_J", "stored_J", "boundary_J", "convected_J"):
            assert getattr(cpl, k) == pytest.approx(getattr(heat, k), rel=1e-10, abs=1e-10 * heat.joule_J), k
        np.testing.assert_allclose(cpl.cond.potential_V, cond.potential_V, rtol=0, atol=1e-12)
        assert cpl.cond.resistance_ohm == pytest.approx(cond.resistance_ohm, rel=1e-12)
        assert abs(cpl.energy_imbalance) < 1e-12 and abs(heat.energy_imbalance) < 1e-12


def test_convection_insulated_ends_closed_form(p2):
    """Ends insulated, side convective (h, T_inf), uniform Joule heating q: everything leaves through the side, so
    h int_side (T - T_inf) = P exactly (the side's mean rise is P / (h A_side) + T_inf - T0 to round-off), and the
    radial profile T = T_inf + q R / (2 h) + q (R^2 - r^2) / (4 lam) gives the volume mean."""
    V, h, T_inf = 0.05, 500.0, 300.0
    cond = solve_conduction(p2, RHO0, {"top": ("top", V), "bottom": ("bottom", 0.0)}, order=2)
    heat = solve_heat(cond, STEEL_304L, convection={"side": ("side", h, T_inf)})
    assert heat.steady and len(heat.times_s) == 0 and heat.stored_J == 0.0
    assert heat.joule_J == pytest.approx(cond.power_W, rel=1e-12)
    side = float(np.pi * 2 * MM * 5 * MM)
    from skfem import FacetBasis, Functional  # the mesh's own side area
    fb = FacetBasis(p2.mesh, cond.basis.elem, facets=p2.facets("side"))
    side_mesh = Functional(lambda w: 1.0 + 0.0 * w.x[0]).assemble(fb)
    assert side_mesh == pytest.approx(side, rel=1e-4)  # measured -3.2e-5
    assert heat.face_mean("side") == pytest.approx(heat.joule_J / (h * side_mesh) + T_inf - T0, rel=1e-12)
    q = (V / (5 * MM)) ** 2 / RHO0
    R = 1 * MM
    radial = q * R ** 2 / (8 * LAM) + T_inf - T0  # the mean of q (R^2 - r^2) / (4 lam), plus T_inf - T0
    assert heat.mean_rise_K[0] == pytest.approx(q * R / (2 * h) + radial, rel=1e-4)  # measured -3.2e-5 (geometry)
    assert heat.mean_rise_K[0] == pytest.approx(heat.joule_J / (h * side_mesh) + radial, rel=1e-5)  # -1.5e-6
    r = np.linspace(0, R, 5)
    exact = q * R / (2 * h) + q * (R ** 2 - r ** 2) / (4 * LAM) + T_inf - T0
    np.testing.assert_allclose(heat.probe(np.c_[r, 0 * r, np.full(5, 2.5 * MM)]), exact, rtol=1e-4)  # 8e-5
    assert abs(heat.energy_imbalance) < 1e-12 and heat.convected_J == pytest.approx(heat.boundary_J)


def test_convection_coupled_steady(p1):
    """The same balance with rho_e(T) and a current drive (the power found by Picard): side mean rise = P /
    (h A_side) + T_inf - T0 to the Picard tolerance; a steady state is a fixed point of the transient (a long
    backward-Euler run lands on it)."""
    fem = p1[0]
    h, T_inf = 1e4, 300.0
    conv = {"side": ("side", h, T_inf)}
    drive, kw = Drive(GROUND, {"top": ("top", 60.0)}), {"boundary": Boundary(convection=conv)}
    steady = solve_coupled(fem, STRONG, drive, **kw)
    assert steady.steady and len(steady.times_s) == 0 and len(steady.picard_iterations) == 1
    assert steady.picard_iterations[0] > 3  # measured 8
    assert abs(steady.energy_imbalance) < 1e-12
    cold = solve_heat(solve_conduction(fem, RHO0, GROUND, currents={"top": ("top", 60.0)}), STEEL_304L,
                      convection=conv)
    assert steady.joule_J > 1.05 * cold.joule_J  # the hot rod resists more: more power at the same current
    from skfem import FacetBasis, Functional
    fb = FacetBasis(fem.mesh, steady.cond.basis.elem, facets=fem.facets("side"))
    side = Functional(lambda w: 1.0 + 0.0 * w.x[0]).assemble(fb)
    assert steady.face_mean("side") == pytest.approx(steady.joule_J / (h * side) + T_inf - T0, rel=1e-9)
    # the transient's end: diffusion time l^2 / alpha = 6.6 s, convective R rho_c c / (2 h) = 0.2 s
    late = solve_coupled(fem, STRONG, drive, stepping=Stepping(t_end_s=30.0, dt_s=1.0, scheme="backward-euler"), **kw)
    np.testing.assert_allclose(late.rise_K, steady.rise_K, rtol=0, atol=1e-6 * np.abs(steady.rise_K).max())
    assert abs(late.energy_imbalance) < 1e-12
    assert late.convected_J == pytest.approx(late.boundary_J) and late.boundary_J > 0.5 * late.joule_J


def test_convection_limits_with_held_ends(p2):
    """Both ends held at T0, side convective to T_inf = T0: h = 0 is the adiabatic side (the parabola
    T(l/2) = sigma V^2 / (8 lam)), a large h pins the side to T_inf, and the transient's energy balances at
    round-off with convection."""
    cond = solve_conduction(p2, RHO0, {"top": ("top", 0.1), "bottom": ("bottom", 0.0)}, order=2)
    adiabatic = solve_heat(cond, STEEL_304L, fixed=ENDS)
    zero = solve_heat(cond, STEEL_304L, fixed=ENDS, convection={"side": ("side", 0.0, T0)})
    np.testing.assert_allclose(zero.rise_K, adiabatic.rise_K, rtol=0, atol=1e-12 * adiabatic.rise_K.max())
    assert adiabatic.probe([[0, 0, 2.5 * MM]])[0] == pytest.approx(0.1 ** 2 / RHO0 / (8 * LAM), rel=1e-4)
    rises = []
    for h in (1e3, 1e5, 1e8):
        s = solve_heat(cond, STEEL_304L, fixed=ENDS, convection={"side": ("side", h, T0)})
        side_max = np.abs(s.rise_K[cond.basis.get_dofs(p2.facets("side")).all()]).max()
        rises.append(side_max / adiabatic.rise_K.max())
        assert abs(s.energy_imbalance) < 1e-12
    assert rises[0] > rises[1] > rises[2] and rises[2] < 1e-4  # measured 0.73, 0.024, 2.8e-5
    for scheme in ("crank-nicolson", "backward-euler"):
        tr = solve_heat(cond, STEEL_304L, t_end_s=0.5, dt_s=0.05, scheme=scheme, fixed=ENDS,
                        convection={"side": ("side", 1e4, 400.0)})
        assert abs(tr.energy_imbalance) < 1e-12
        assert tr.convected_J < 0  # the fluid is hotter: heat comes in through the side


def test_coupled_transient_energy_balance_with_convection(p1):
    """rho_e(T), held bottom at another temperature, convective side and top: balanced to round-off."""
    fem = p1[0]
    for scheme in ("crank-nicolson", "backward-euler"):
        r = solve_coupled(fem, STEEL_304L_RHO_T, Drive(GROUND, {"top": ("top", 60.0)}),
                          stepping=Stepping(t_end_s=1.0, dt_s=0.1, scheme=scheme),
                          boundary=Boundary(fixed={"b": ("bottom", 320.0)},
                                            convection={"s": (("side", "top"), 3e3, 310.0)}))
        assert abs(r.energy_imbalance) < 1e-12
        assert r.stored_J > 0 and r.convected_J != 0 and r.boundary_J != r.convected_J
        assert np.all(r.picard_iterations >= 2)


def test_runaway_raises_or_stops(p1):
    """Current drive with a strong positive coefficient runs away (theta grows as exp(a b t)): raised with the time
    and the temperature, or stopped at the last good step; never a NaN."""
    fem = p1[0]
    drive, kw = Drive(GROUND, {"top": ("top", 100.0)}), {"stepping": Stepping(t_end_s=10.0, dt_s=0.25)}
    with pytest.raises(ThermalRunaway, match=r"max_K = 3000 K") as info:
        solve_coupled(fem, STRONG, drive, **kw)
    # exp(a b t) = 1 + a (3000 - T0): t = 3.9 s
    assert 3.0 < info.value.t_s < 4.5 and info.value.T_K > 3000.0 and "max_K" in info.value.reason
    r = solve_coupled(fem, STRONG, drive, coupling=Coupling(on_runaway="stop"), **kw)
    assert r.runaway["t_s"] == info.value.t_s and r.runaway["T_K"] > 3000.0
    assert r.times_s[-1] == pytest.approx(r.runaway["t_s"] - 0.25)
    assert np.all(np.isfinite(r.rise_K)) and r.temperature_K.max() <= 3000.0
    assert len(r.mean_rise_K) == len(r.times_s) == len(r.picard_iterations) + 1
    assert abs(r.energy_imbalance) < 1e-12
    low = solve_coupled(fem, STRONG, drive, coupling=Coupling(max_K=1000.0, on_runaway="stop"), **kw)
    assert low.runaway["T_K"] > 1000.0 and low.times_s[-1] < r.times_s[-1]


def test_table_outside_its_range(p1):
    """A table refused above 600 K: the runaway names the range; clamped, the run goes on."""
    fem = p1[0]
    table = Table((T0, 600.0), (RHO0, 1.3 * RHO0))
    mat = dataclasses.replace(STEEL_304L, name="tabled", rho_e=table)
    drive, kw = Drive(GROUND, {"top": ("top", 100.0)}), {"stepping": Stepping(t_end_s=3.0, dt_s=0.25)}
    with pytest.raises(ThermalRunaway, match=r"outside the table's range \[293.15, 600\] K") as info:
        solve_coupled(fem, mat, drive, **kw)
    assert info.value.T_K > 600.0
    r = solve_coupled(fem, mat, drive, coupling=Coupling(on_runaway="stop"), **kw)
    assert "range" in r.runaway["reason"] and np.all(np.isfinite(r.rise_K)) and r.temperature_K.max() <= 600.0
    clamped = dataclasses.replace(mat, rho_e=Table(table.T_K, table.values, outside="clamp"))
    ok = solve_coupled(fem, clamped, drive, **kw)
    assert ok.runaway is None and ok.temperature_K.max() > 600.0 and abs(ok.energy_imbalance) < 1e-12


def test_picard_not_converging_raises(p1):
    with pytest.raises(CouplingError, match=r"did not converge in 2 iterations at t = 0.5 s .*reduce dt_s") as info:
        solve_coupled(p1[0], STRONG, Drive(VOLTS), stepping=Stepping(t_end_s=1.0, dt_s=0.5),
                      coupling=Coupling(max_picard=2))
    assert info.value.t_s == 0.5 and info.value.T_K > T0


STEP = Stepping(t_end_s=0.1, dt_s=0.05)


@pytest.mark.parametrize(("kw", "match"), [
    ({"boundary": Boundary(convection={"side": ("side", -1.0, 300.0)})},
     r"convection\['side'\]: h \(film coefficient\) must be finite and >= 0 \(in W/\(m\^2 K\)\)"),
    ({"boundary": Boundary(convection={"side": ("side", 10.0, -3.0)})},
     r"T_inf \(fluid temperature\) must be finite and >= 0"),
    ({"boundary": Boundary(convection={"side": ("side", 10.0)})}, r"convection\['side'\] must be a \(physical surface"),
    ({"boundary": Boundary(fixed={"t": ("top", 300.0)}, convection={"x": ("top", 10.0, 300.0)})},
     r"surface 'top' is both held \(fixed\['t'\]\) and convective \(convection\['x'\]\)"),
    ({"stepping": Stepping(t_end_s=0.1, dt_s=0.05, scheme="rk4")},
     r"scheme must be one of backward-euler, crank-nicolson"),
    ({"stepping": Stepping(t_end_s=0.1, dt_s=0.05, scheme="explicit")},
     r"the FEM reference takes the implicit schemes only, one of backward-euler, crank-nicolson"),
    ({"stepping": Stepping(t_end_s=0.0, dt_s=0.05)}, r"t_end_s must be finite and > 0 \(in s\)"),
    ({"stepping": Stepping(t_end_s=-1.0, dt_s=0.05)}, r"t_end_s must be finite and > 0"),
    ({"stepping": Stepping(t_end_s=None, dt_s=0.1)}, r"dt_s = 0.1 is given without t_end_s"),
    ({"stepping": Stepping(t_end_s=None)}, r"steady state \(t_end_s=None\) needs a held surface"),
    ({"coupling": Coupling(coupling_rtol=0.0)}, r"coupling_rtol must be a number in \(0, 1\)"),
    ({"coupling": Coupling(max_picard=0)}, r"max_picard must be an integer"),
    ({"coupling": Coupling(max_K=200.0)}, r"max_K \(above T0_K\) must be a finite number > 293.15 \[K\]"),
    ({"coupling": Coupling(on_runaway="ignore")}, r"on_runaway must be 'raise' or 'stop'"),
    ({"eta": 2.0}, r"eta \(share of electrical power released as heat\) must be a number in \[0, 1\]"),
    ({"T0_K": -1.0}, r"T0_K must be an absolute temperature >= 0 K"),
    # rho_e = rho_0 (1 + 5e-3 (T - 293.15)) is > 0 above 93.15 K only
    ({"T0_K": 50.0}, r"the initial state \(T0_K = 50 K.* is outside a property's range: .*valid in \(93.15, inf\) K"),
])
def test_bad_input(p1, kw, match):
    args = {"stepping": STEP} | kw
    mat = STRONG if "T0_K" not in kw else dataclasses.replace(STEEL_304L, rho_e=Linear(RHO0, 5e-3, T0))
    with pytest.raises(ValueError, match=match):
        solve_coupled(p1[0], mat, Drive(VOLTS), **args)


def test_solve_heat_refuses_what_it_does_not_model(p1):
    cond = solve_conduction(p1[0], RHO0, VOLTS)
    with pytest.raises(ValueError, match=r"rho_e depend\(s\) on temperature.*use fem_reference.solve_coupled"):
        solve_heat(cond, STEEL_304L_RHO_T, t_end_s=0.1, dt_s=0.05)
    with pytest.raises(ValueError, match=r"convection\['side'\]: h \(film coefficient\) must be finite and >= 0"):
        solve_heat(cond, STEEL_304L, t_end_s=0.1, dt_s=0.05, convection={"side": ("side", float("nan"), 300.0)})
    with pytest.raises(ValueError, match=r"steady state \(t_end_s=None\) needs a held surface .* or a convective "
                                         r"one with h > 0"):
        solve_heat(cond, STEEL_304L, convection={"side": ("side", 0.0, 300.0)})
    with pytest.raises(ValueError, match=r"surface 'side' is both held"):
        solve_heat(cond, STEEL_304L, fixed={"s": ("side", T0)}, convection={"c": ("side", 5.0, 300.0)})


def test_contraction_rule_needs_three_contracting_corrections():
    """``contracted_within``: no estimate before three corrections or where they do not contract by 2; the
    estimate ``rho / (1 - rho) d_k`` against a tenth of the tolerance, rho the larger of the last two ratios."""
    from fem_reference.coupled import PICARD_SAFETY, contracted_within

    tol = 1e-7
    assert not contracted_within([1.0, 1e-3], tol)  # two corrections: no estimate
    fast = [1.0, 1e-3, 1e-6]  # rho 1e-3: the iterate within 1e-9 K
    assert contracted_within(fast, tol)
    edge = 4e-3 / (1 - 4e-3) * 4e-6 / PICARD_SAFETY  # the tolerance at which [1, 1e-3, 4e-6] just passes
    assert contracted_within([1.0, 1e-3, 4e-6], edge * (1 + 1e-12))
    assert not contracted_within([1.0, 1e-3, 4e-6], edge * (1 - 1e-9))
    assert not contracted_within([1.0, 0.6, 1e-9], tol)  # the earlier ratio 0.6: no contraction known
    assert not contracted_within([1.0, 1e-3, 6e-4], tol)  # the last ratio 0.6
    assert not contracted_within([0.0, 0.0, 0.0], tol)


def test_accepted_iterates_lie_within_the_tolerance_of_the_fixed_point(p1):
    """The contraction rule stops sooner than the correction rule, and what it accepts is the fixed point to
    well within the tolerance: the default run against one with a tolerance 1e-4 times tighter (iterated to
    the linear solves' noise), on the strong rho_e(T) at 4 steps."""
    fem, _, _ = p1
    kw = dict(stepping=Stepping(t_end_s=2.0, dt_s=0.5), rtol=1e-13)
    r = solve_coupled(fem, STRONG, Drive(VOLTS), **kw)
    tight = solve_coupled(fem, STRONG, Drive(VOLTS), coupling=Coupling(coupling_rtol=1e-12), **kw)
    assert np.sum(r.picard_iterations) < np.sum(tight.picard_iterations)
    step_change = np.abs(np.diff(tight.mean_rise_K)).min()
    assert np.abs(r.rise_K - tight.rise_K).max() <= 1e-8 * step_change + 1e-9 * np.abs(tight.rise_K).max()
