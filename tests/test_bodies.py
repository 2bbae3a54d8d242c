"""Several bodies in one packing (dem.bodies): the series law, contact resistance and conductance, the heat's
share, the energy balance and the refusals."""

import math

import numpy as np
import pytest

import dem
from cases.contact import bars_resistance, bars_temperature
from common.thermal import ROOM_TEMPERATURE_K, STEADY, Boundary, Drive
from dem import thermal as th
from dem.containers import Box, Cylinder
from geometry import contact_bars
from materials import COPPER, STEEL_304L, Bodies, Contact, Material

T0 = ROOM_TEMPERATURE_K
SOLID = contact_bars()
BAR = SOLID.container()
L1, L, AREA = 10e-3, 20e-3, math.pi * 2.5e-3**2
REGIONS = SOLID.regions()


@pytest.fixture(scope="module")
def packing():
    return dem.pack(BAR, 1500, seed=3).with_contacts()


@pytest.fixture(scope="module")
def graphs(packing):
    return {m: dem.build(packing, m, BAR) for m in dem.MODELS}


def bodies(r_c=0.0, h_c=math.inf, steel=STEEL_304L):
    contacts = {("copper", "steel"): Contact(r_c, h_c)} if (r_c or not math.isinf(h_c)) else None
    return Bodies({"copper": COPPER, "steel": steel}, contacts)


def resistance(graph, domain, b, model="dem-laguerre"):
    g, mat = dem.join(graph, domain, b, REGIONS)
    pot = dem.electrodes(g, domain, BAR, {"top": ("top", 1.0), "bottom": ("bottom", 0.0)})
    return dem.solve_network(g, mat.constant("rho_e"), pot, method="direct"), g, mat


@pytest.mark.parametrize("r_c", [0.0, 1e-12, 1e-8, 1e-3])
def test_laguerre_two_bars_exact(packing, graphs, r_c):
    """dem-laguerre carries the two bars' piecewise linear field with its jump exactly: R is the series law to
    round-off, from a perfect joint to a nearly open one."""
    sol, g, _ = resistance(graphs["dem-laguerre"], packing, bodies(r_c))
    exact = bars_resistance(COPPER.rho_e, STEEL_304L.rho_e, r_c, L1, L - L1, AREA)
    assert sol.resistance_ohm == pytest.approx(exact, rel=1e-8)
    assert g.layout.interface_m2(g.pairs)[("copper", "steel")] == pytest.approx(AREA, rel=1e-10)
    if r_c:  # the jump: V_copper - V_steel = -I r_c / A (the current flows from the steel into the copper)
        jump = g.layout.jump(g.pairs, sol.branch_current_A, "electrical")[("copper", "steel")]
        assert jump == pytest.approx(-r_c / AREA / sol.resistance_ohm, rel=1e-8)


def test_contrast_and_continuity(packing, graphs):
    """A resistivity contrast of 1e6 between the bars: still the series law; R(r_c) -> R(0) as r_c -> 0."""
    weak = Material("weak", rho_e=COPPER.rho_e * 1e6, rho_c=1.0, c=1.0, lam=1.0)
    sol, _, _ = resistance(graphs["dem-laguerre"], packing, bodies(steel=weak))
    assert sol.resistance_ohm == pytest.approx(bars_resistance(COPPER.rho_e, weak.rho_e, 0.0, L1, L - L1, AREA),
                                               rel=1e-8)
    for model, g in graphs.items():
        # R(r_c) - R(0) is linear in r_c down to 0, with the slope of the first-order perturbation of a network:
        # dR / dR_b = (w_b / I)^2 for each branch b (Thomson), here dR_b = r_c / a_b on the joint's branches
        sol0, g0, _ = resistance(g, packing, bodies(0.0))
        r0, current = sol0.resistance_ohm, 1.0 / sol0.resistance_ohm
        on = g0.layout.joint_m2 > 0
        slope = float(np.sum((sol0.branch_current_A[on] / current) ** 2 / g0.layout.joint_m2[on]))
        d12 = resistance(g, packing, bodies(1e-12))[0].resistance_ohm - r0
        d14 = resistance(g, packing, bodies(1e-14))[0].resistance_ohm - r0
        assert np.isfinite(r0) and d14 / d12 == pytest.approx(0.01, rel=1e-3), model
        assert d12 == pytest.approx(1e-12 * slope, rel=1e-3), model


def test_one_body_is_the_plain_network(packing, graphs):
    """Two bodies of one material with a perfect joint give the one-material network's R (the series law
    reduces to the mean of the halves)."""
    for model, g in graphs.items():
        same = Bodies({"copper": STEEL_304L, "steel": STEEL_304L})
        r = resistance(g, packing, same)[0].resistance_ohm
        pot = dem.electrodes(g, packing, BAR, {"top": ("top", 1.0), "bottom": ("bottom", 0.0)})
        plain = dem.solve_network(g, STEEL_304L.rho_e, pot, method="direct").resistance_ohm
        assert r == pytest.approx(plain, rel=1e-12), model


@pytest.mark.parametrize("model", list(dem.MODELS))
def test_energy_balance_with_contact(packing, graphs, model):
    """The Joule heat of the parts and of the contact lands on the elements, every watt once: the sources add
    up to V I; the steady heat balance closes."""
    b = bodies(1e-8, 2e4)
    sol, g, mat = resistance(graphs[model], packing, b)
    for lam in (None, mat.constant("lam")):
        q = th.joule_sources(g, sol, 1.0, lam)
        assert np.all(q >= 0)
        assert q.sum() == pytest.approx(1.0 / sol.resistance_ohm, rel=1e-10)
    held = (dem.face_electrode(g, "top"), dem.face_electrode(g, "bottom")) if model == "dem-laguerre" else \
        (dem.on_face(packing, BAR, "top"), dem.on_face(packing, BAR, "bottom"))
    res = th.simulate_coupled(g, mat, Drive({"bottom": (held[1], 0.0)}, {"top": (held[0], 100.0)}), stepping=STEADY,
                              boundary=Boundary(fixed={"top": (held[0], T0), "bottom": (held[1], T0)}), T0_K=T0)
    assert res.energy_error < 1e-9
    assert res.boundary_J[-1] == pytest.approx(100.0**2 * res.network.resistance_ohm, rel=1e-9)


def test_laguerre_temperature_and_jump(packing, graphs):
    """The steady temperature of the two bars under 100 A against the closed form: the maximum and the film's
    jump (the contact heat at the joint, the parts' along their branches: :func:`dem.thermal.branch_shares`);
    putting each part's heat on its own element instead (lam not given to the sharing) is measurably worse."""
    r_c, h_c, current = 1e-8, 2e4, 100.0
    b = bodies(r_c, h_c)
    g, mat = dem.join(graphs["dem-laguerre"], packing, b, REGIONS)
    top, bot = dem.face_electrode(g, "top"), dem.face_electrode(g, "bottom")
    res = th.simulate_coupled(g, mat, Drive({"bottom": (bot, 0.0)}, {"top": (top, current)}), stepping=STEADY,
                              boundary=Boundary(fixed={"top": (top, T0), "bottom": (bot, T0)}), T0_K=T0)
    j = current / AREA
    _, jump, _, t_max = bars_temperature(0.0, L1, L, COPPER.lam, STEEL_304L.lam, j * j * COPPER.rho_e,
                                         j * j * STEEL_304L.rho_e, j * j * r_c, h_c, T0)
    T = res.temperature_K
    assert (T.max() - T0) / (t_max - T0) - 1 == pytest.approx(0.0, abs=0.01)
    flow = dem.bodies.heat_across(g, T, mat.constant("lam"), res.network)
    assert g.layout.jump(g.pairs, flow, "thermal")[("copper", "steel")] == pytest.approx(jump, rel=0.01)
    # each part's heat on its own element (no conductivities to share it): further from the closed form
    q_own = th.joule_sources(g, res.network, 1.0, None)
    sys_own = th.thermal_system(g, mat, q_own, fixed={"top": (top, T0), "bottom": (bot, T0)})
    fi, G, _ = sys_own.reduced()
    rhs = sys_own.rate(np.full(g.n, T0))[fi] + G @ np.full(len(fi), T0)
    T_own = np.full(g.n, T0)
    T_own[fi] = __import__("scipy.sparse.linalg", fromlist=["spsolve"]).spsolve(G.tocsc(), rhs)
    assert abs(T_own.max() - t_max) > 5 * abs(T.max() - t_max)


def test_breakage_keeps_the_layout(packing, graphs):
    g, _ = dem.join(graphs["dem-paper"], packing, bodies(1e-8), REGIONS)
    broken = np.zeros(len(g.pairs), dtype=bool)
    broken[::7] = True
    cut = g.without(broken)
    assert len(cut.layout.split) == len(cut.pairs) == int((~broken).sum())
    np.testing.assert_array_equal(cut.layout.r_c, g.layout.r_c[~broken])


def test_predicate_regions(packing, graphs):
    """Bodies by a predicate on positions: the crossing point by bisection on the predicate; a perfect joint
    needs no normal, a contact does and is refused."""
    regions = {"copper": lambda x: x[:, 2] < L1, "steel": None}
    g, mat = dem.join(graphs["dem-laguerre"], packing, bodies(), regions)
    pot = dem.electrodes(g, packing, BAR, {"top": ("top", 1.0), "bottom": ("bottom", 0.0)})
    r = dem.solve_network(g, mat.constant("rho_e"), pot, method="direct").resistance_ohm
    assert r == pytest.approx(bars_resistance(COPPER.rho_e, STEEL_304L.rho_e, 0.0, L1, L - L1, AREA), rel=1e-8)
    with pytest.raises(ValueError, match="needs the interface's normal"):
        dem.join(graphs["dem-laguerre"], packing, bodies(1e-8), regions)


@pytest.mark.parametrize("regions, match", [
    ({"copper": REGIONS["copper"]}, r"bodies \['steel'\] have a material but no region"),
    ({"copper": REGIONS["copper"], "steel": None, "tin": None}, r"regions \['tin'\] have no material"),
    ({"copper": Cylinder([0, 0, -1], [0, 0, 1], 1.0, 2.0), "steel": Box([-1, -1, -1], [1, 1, 1])},
     r"bodies \['copper', 'steel'\] both claim"),
    ({"copper": REGIONS["copper"], "steel": Box([-1, -1, 0.015], [1, 1, 1])}, r"elements lie in no body"),
    ({"copper": None, "steel": None}, r"at most one may be"),
    ({"copper": 3.0, "steel": None}, r"must be a container"),
])
def test_bad_regions_refused(packing, graphs, regions, match):
    with pytest.raises(ValueError, match=match):
        dem.join(graphs["dem-paper"], packing, bodies(), regions)


@pytest.mark.parametrize("kw, match", [
    ({"r_c_ohm_m2": -1e-9}, r"must be a finite number >= 0 \[ohm m\^2\]"),
    ({"r_c_ohm_m2": math.inf}, r"must be a finite number >= 0 \[ohm m\^2\]"),
    ({"r_c_ohm_m2": math.nan}, r"must be a finite number >= 0"),
    ({"h_c_W_m2K": 0.0}, r"must be a number in \(0, inf\]"),
    ({"h_c_W_m2K": -1.0}, r"must be a number in \(0, inf\] \[W/\(m\^2 K\)\]"),
    ({"r_c_ohm_m2": "1e-8"}, r"must be a finite number >= 0 \[ohm m\^2\], got '1e-8'"),
])
def test_bad_contact_refused(kw, match):
    with pytest.raises(ValueError, match=match):
        Contact(**kw)


def test_bad_bodies_refused():
    with pytest.raises(ValueError, match=r"names bodies \['tin'\] that have no material"):
        Bodies({"copper": COPPER, "steel": STEEL_304L}, {("copper", "tin"): Contact(1e-8)})
    with pytest.raises(ValueError, match="given twice"):
        Bodies({"copper": COPPER, "steel": STEEL_304L},
               {("copper", "steel"): Contact(1e-8), ("steel", "copper"): Contact(1e-9)})
    with pytest.raises(ValueError, match="must be a materials.Material"):
        Bodies({"copper": COPPER, "steel": "STEEL"})


@pytest.mark.parametrize("model", list(dem.MODELS))
@pytest.mark.parametrize("r_c, contrast", [(1e-3, 1.0), (0.0, 1e6), (1e-3, 1e6)])
def test_extremes_converge_and_balance(packing, graphs, model, r_c, contrast):
    """A nearly open joint and a contrast of 1e6: AMG-CG converges to the direct solution, Kirchhoff holds at
    every node to 1e-6 of the largest branch current or to a few tens of the round-off of one product K u,
    ``eps max_i K_ii max|u| / max|I|`` (the solve tightens its tolerance where the residual relative to the
    right-hand side hides the imbalance; at a nearly open joint round-off is what is left: branches of 3e5 S
    carry 5e-4 A there, a round-off of 1.0e-7; measured: direct 2.2x it, AMG-CG 1.9x), and the Joule sources add
    up to V I."""
    weak = Material("weak", rho_e=COPPER.rho_e * contrast, rho_c=7900.0, c=500.0, lam=15.0)
    b = bodies(r_c, 1e4 if r_c else math.inf, steel=weak)
    g, mat = dem.join(graphs[model], packing, b, REGIONS)
    pot = dem.electrodes(g, packing, BAR, {"top": ("top", 1.0), "bottom": ("bottom", 0.0)})
    direct = dem.solve_network(g, mat.constant("rho_e"), pot, method="direct")
    amg = dem.solve_network(g, mat.constant("rho_e"), pot, method="amg-cg")
    assert amg.resistance_ohm == pytest.approx(direct.resistance_ohm, rel=1e-9)
    k_u = dem.network.reduce_network(g, mat.constant("rho_e"), pot).Kff.diagonal().max() * 1.0  # |u| <= 1 V
    roundoff = np.finfo(float).eps * k_u / np.abs(direct.branch_current_A).max()
    assert amg.kcl_residual < max(1e-6, 30 * roundoff) and direct.kcl_residual < max(1e-6, 30 * roundoff)
    q = th.joule_sources(g, amg, 1.0, mat.constant("lam"))
    assert q.sum() == pytest.approx(1.0 / amg.resistance_ohm, rel=1e-9)
