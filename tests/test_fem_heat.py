"""FEM reference, Joule heating: energy balance, uniform heating, steady limit, bad input."""

import numpy as np
import pytest

from common.thermal import ROOM_TEMPERATURE_K
from fem_reference import solve_conduction, solve_heat
from geometry import MM, rod
from materials import STEEL_304L, Material

MAT = STEEL_304L
RHO_E, RHO_C, C, LAM = MAT.rho_e, MAT.rho_c, MAT.c, MAT.lam
T0 = ROOM_TEMPERATURE_K  # [K]
ROD_R = RHO_E * 5 * MM / (np.pi * (1 * MM) ** 2)
ROD_VOL = np.pi * (1 * MM) ** 2 * 5 * MM
ENDS = {"bottom": ("bottom", T0), "top": ("top", T0)}  # held at the initial temperature [K]


@pytest.fixture(scope="module")
def rod_p2(tmp_path_factory):
    path = rod().mesh(0.35 * MM, order=2, path=tmp_path_factory.mktemp("m") / "rod.msh")
    return solve_conduction(path, RHO_E, {"top": ("top", 1.0), "bottom": ("bottom", 0.0)}, order=2)


@pytest.mark.parametrize("scheme", ["backward-euler", "crank-nicolson"])
def test_adiabatic_rod_mean_rise_and_uniform(rod_p2, scheme):
    heat = solve_heat(rod_p2, MAT, t_end_s=0.01, dt_s=1e-3, scheme=scheme, T0_K=T0,
                      probes={"centre": [0, 0, 2.5 * MM]})
    expected = (1.0 / ROD_R) * 0.01 / (RHO_C * C * ROD_VOL)  # (V^2/R) t / (rho_c c Vol) = 138.7 K
    assert heat.mean_rise_K[-1] == pytest.approx(expected, rel=1e-6)
    assert abs(heat.energy_imbalance) < 1e-10
    assert heat.boundary_J == 0.0
    assert np.ptp(heat.rise_K) < 1e-4 * heat.mean_rise_K[-1]  # measured 3.4e-5 (curved mesh, h = 0.35 mm)
    np.testing.assert_allclose(heat.temperature_K, T0 + heat.rise_K, rtol=1e-15)
    # linear in time, at every step
    assert np.allclose(heat.mean_rise_K, expected * heat.times_s / 0.01, rtol=1e-6)
    assert np.allclose(heat.probe_rise_K["centre"], heat.mean_rise_K, rtol=1e-4)


def test_fixed_ends_reach_parabolic_steady_state(rod_p2):
    # steady: lam T'' = -sigma (V/l)^2, T(0) = T(l) = 0  ->  T(l/2) = sigma V^2 / (8 lam)
    heat = solve_heat(rod_p2, MAT, t_end_s=60.0, dt_s=2.0, scheme="backward-euler", T0_K=T0, fixed=ENDS)
    z = np.linspace(0, 5 * MM, 11)
    _, T = heat.line([0, 0, 0], [0, 0, 5 * MM], 11)
    exact = (1 / RHO_E) / (2 * LAM) * z * (5 * MM - z) / (5 * MM) ** 2
    assert np.allclose(T, exact, rtol=1e-4, atol=1e-6 * exact.max())
    assert abs(heat.energy_imbalance) < 1e-9
    assert heat.boundary_J > 0.9 * heat.joule_J


def test_crank_nicolson_is_second_order_in_time(rod_p2):
    def t_mid(scheme, dt):
        h = solve_heat(rod_p2, MAT, t_end_s=1.0, dt_s=dt, scheme=scheme, T0_K=T0, fixed=ENDS,
                       probes={"c": [0, 0, 2.5 * MM]})
        return h.probe_rise_K["c"][-1]

    ref = t_mid("crank-nicolson", 1 / 128)
    for scheme, p in (("backward-euler", 1), ("crank-nicolson", 2)):
        e = [abs(t_mid(scheme, dt) - ref) for dt in (1 / 4, 1 / 8)]
        assert np.log2(e[0] / e[1]) == pytest.approx(p, abs=0.3)


@pytest.mark.parametrize(("kw", "match"), [
    ({"dt_s": 0.0}, r"dt_s must be finite and > 0 \(in s\)"),
    ({"dt_s": -1e-3}, r"dt_s must be finite and > 0"),
    ({"material": Material("no heat", rho_e=1e-6)}, r"material 'no heat' lacks rho_c .*which solve_heat needs"),
    ({"material": (RHO_C, C, LAM)}, r"solve_heat: material must be a materials.Material"),
    ({"eta": 1.5}, r"eta \(share of electrical power released as heat\) must be a number in \[0, 1\]"),
    ({"scheme": "rk4"}, r"scheme must be one of backward-euler, crank-nicolson"),
    ({"scheme": "explicit"}, r"the FEM reference takes the implicit schemes only, one of backward-euler"),
    ({"T0_K": -5.0}, r"T0_K must be an absolute temperature >= 0 K"),
    ({"fixed": {"nowhere": ("nowhere", 300.0)}}, r"no physical surface 'nowhere'"),
    ({"fixed": {"top": 300.0}}, r"fixed\['top'\] must be a \(physical surface name\(s\), value\) pair"),
])
def test_bad_input(rod_p2, kw, match):
    args = {"material": MAT, "t_end_s": 0.01, "dt_s": 1e-3} | kw
    with pytest.raises((ValueError, KeyError), match=match):
        solve_heat(rod_p2, **args)


def test_without_conduction_the_rise_is_exact_at_any_step(rod_p2):
    """conduction=False: no lam needed, the uniform rise of the rod for one step as for ten; held faces are
    refused (they exchange heat by conduction only)."""
    expected = (1.0 / ROD_R) * 0.01 / (RHO_C * C * ROD_VOL)
    mat = Material("no lam", rho_e=RHO_E, rho_c=RHO_C, c=C)
    one, ten = (solve_heat(rod_p2, mat, t_end_s=0.01, dt_s=dt, T0_K=T0, conduction=False) for dt in (0.01, 1e-3))
    for heat in (one, ten):
        assert heat.mean_rise_K[-1] == pytest.approx(expected, rel=1e-9)
    np.testing.assert_allclose(one.rise_K, ten.rise_K, rtol=1e-9)
    heat = ten
    assert heat.face_mean("top") == pytest.approx(expected, rel=1e-4)
    with pytest.raises(ValueError, match="conduction"):
        solve_heat(rod_p2, mat, t_end_s=0.01, dt_s=1e-3, conduction=False, fixed=ENDS)
