"""FEM reference, Joule heating: energy balance, uniform heating, steady limit, bad input."""

import numpy as np
import pytest

from cases.geometry import MM, rod
from fem_reference import solve_conduction, solve_heat

RHO_E, RHO_C, C, LAM = 0.73e-6, 7900.0, 500.0, 15.0  # 304L, SI
ROD_R = RHO_E * 5 * MM / (np.pi * (1 * MM) ** 2)
ROD_VOL = np.pi * (1 * MM) ** 2 * 5 * MM
ENDS = {"bottom": 0.0, "top": 0.0}  # fixed temperature rise [K]


@pytest.fixture(scope="module")
def rod_p2(tmp_path_factory):
    path = rod().mesh(0.35 * MM, order=2, path=tmp_path_factory.mktemp("m") / "rod.msh")
    return solve_conduction(path, 1 / RHO_E, {"top": 1.0, "bottom": 0.0}, order=2)


@pytest.mark.parametrize("scheme", ["be", "cn"])
def test_adiabatic_rod_mean_rise_and_uniform(rod_p2, scheme):
    heat = solve_heat(rod_p2, RHO_C, C, LAM, t_end=0.01, dt=1e-3, scheme=scheme,
                      probes={"centre": [0, 0, 2.5 * MM]})
    expected = (1.0 / ROD_R) * 0.01 / (RHO_C * C * ROD_VOL)  # (V^2/R) t / (rho_c c Vol) = 138.7 K
    assert heat.mean_final_K == pytest.approx(expected, rel=1e-6)
    assert abs(heat.energy_balance["imbalance"]) < 1e-10
    assert heat.energy_balance["boundary_out_J"] == 0.0
    assert np.ptp(heat.T) < 1e-4 * heat.mean_final_K  # measured 3.4e-5 (curved mesh, h = 0.35 mm)
    # linear in time, at every step
    assert np.allclose(heat.mean_rise_K, expected * heat.times_s / 0.01, rtol=1e-6)
    assert np.allclose(heat.probe_history_K["centre"], heat.mean_rise_K, rtol=1e-4)


def test_fixed_ends_reach_parabolic_steady_state(rod_p2):
    # steady: lam T'' = -sigma (V/l)^2, T(0) = T(l) = 0  ->  T(l/2) = sigma V^2 / (8 lam)
    heat = solve_heat(rod_p2, RHO_C, C, LAM, t_end=60.0, dt=2.0, scheme="be", fixed=ENDS)
    z = np.linspace(0, 5 * MM, 11)
    _, T = heat.line([0, 0, 0], [0, 0, 5 * MM], 11)
    exact = (1 / RHO_E) / (2 * LAM) * z * (5 * MM - z) / (5 * MM) ** 2
    assert np.allclose(T, exact, rtol=1e-4, atol=1e-6 * exact.max())
    assert abs(heat.energy_balance["imbalance"]) < 1e-9
    assert heat.energy_balance["boundary_out_J"] > 0.9 * heat.energy_balance["joule_in_J"]


def test_crank_nicolson_is_second_order_in_time(rod_p2):
    def t_mid(scheme, dt):
        h = solve_heat(rod_p2, RHO_C, C, LAM, t_end=1.0, dt=dt, scheme=scheme, fixed=ENDS,
                       probes={"c": [0, 0, 2.5 * MM]})
        return h.probe_history_K["c"][-1]

    ref = t_mid("cn", 1 / 128)
    for scheme, p in (("be", 1), ("cn", 2)):
        e = [abs(t_mid(scheme, dt) - ref) for dt in (1 / 4, 1 / 8)]
        assert np.log2(e[0] / e[1]) == pytest.approx(p, abs=0.3)


@pytest.mark.parametrize(("kw", "match"), [
    ({"dt": 0.0}, r"dt must be finite and > 0 \(in s\)"),
    ({"dt": -1e-3}, r"dt must be finite and > 0"),
    ({"rho_c": -1.0}, r"rho_c must be finite and > 0 \(in kg/m\^3\)"),
    ({"lam": np.nan}, r"lam must be finite and > 0"),
    ({"eta": 1.5}, r"eta must be in \[0, 1\]"),
    ({"scheme": "rk4"}, r"scheme must be 'be'"),
    ({"fixed": {"nowhere": 0.0}}, r"no physical surface 'nowhere'"),
])
def test_bad_input(rod_p2, kw, match):
    args = {"rho_c": RHO_C, "c": C, "lam": LAM, "t_end": 0.01, "dt": 1e-3} | kw
    with pytest.raises((ValueError, KeyError), match=match):
        solve_heat(rod_p2, **args)
