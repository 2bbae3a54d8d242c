"""FEM reference, steady conduction: exact resistances, observed orders, probes, bad input."""

import numpy as np
import pytest

from dem import Box, Cylinder
from fem_reference import fit_order, load_mesh, refinement_study, solve_conduction
from geometry import MM, Solid, coax, rod
from materials import STEEL_304L

RHO_E = STEEL_304L.rho_e  # [ohm m]
ROD_R = RHO_E * 5 * MM / (np.pi * (1 * MM) ** 2)  # rho l / (pi r^2)
COAX_R = RHO_E * np.log(2.0) / (2 * np.pi * 1 * MM)  # rho ln(r2/r1) / (2 pi l)
ROD_BC = {"top": ("top", 1.0), "bottom": ("bottom", 0.0)}
COAX_BC = {"inner": ("inner", 1.0), "outer": ("outer", 0.0)}


def _rod(h, order, tmp_path, **kw):
    path = rod().mesh(h, order=order, path=tmp_path / f"rod-{h:g}-{order}.msh")
    return solve_conduction(path, RHO_E, ROD_BC, order=order, **kw)


def test_rod_p1_faceted_converges_at_second_order(tmp_path):
    # the only error is the faceted cross-section (area deficit ~ h^2): R is too high
    h = np.array([0.5, 0.35, 0.25, 0.18]) * MM
    err = np.array([_rod(hi, 1, tmp_path).resistance_ohm / ROD_R - 1 for hi in h])
    assert np.all(err > 0) and err[-1] < 5e-3
    assert 1.7 < fit_order(h, err) < 2.3  # measured 2.0


def test_rod_curved_p2_within_1e5(tmp_path):
    res = _rod(0.25 * MM, 2, tmp_path)
    assert res.resistance_ohm == pytest.approx(ROD_R, rel=1e-5)  # measured 4.2e-6
    assert abs(sum(res.electrode_current_A.values())) < 1e-10 * res.electrode_current_A["top"]  # current conservation
    assert res.power_W == pytest.approx(1.0 / res.resistance_ohm, rel=1e-12)
    # uniform field: V = z / l along the axis and at the corner points of the electrodes
    s, v = res.line([0, 0, 0], [0, 0, 5 * MM], 11)
    assert np.allclose(v, s / (5 * MM), atol=1e-5)
    assert res.probe([[1 * MM, 0, 5 * MM]])[0] == pytest.approx(1.0, abs=1e-12)


def test_rod_curved_p2_order(tmp_path):
    h = np.array([0.5, 0.35, 0.25]) * MM
    err = [_rod(hi, 2, tmp_path).resistance_ohm / ROD_R - 1 for hi in h]
    assert 3.3 < fit_order(h, err) < 4.7  # measured 4.0: geometric error of quadratic surfaces


def test_coax_curved_p2(tmp_path):
    path = coax().mesh(0.125 * MM, order=2, path=tmp_path / "coax.msh")
    res = solve_conduction(path, RHO_E, COAX_BC, order=2)
    assert res.solve.method == "amg-cg" and res.solve.converged and res.solve.residual < 1e-9
    assert res.resistance_ohm == pytest.approx(COAX_R, rel=5e-6)  # measured -2.5e-6
    r = np.array([1.25, 1.5, 1.75]) * MM
    v = res.probe(np.c_[r * np.cos(0.3), r * np.sin(0.3), np.full(3, 0.5 * MM)])
    assert np.allclose(v, np.log(2 * MM / r) / np.log(2), atol=1e-5)  # V = ln(r2/r) / ln(r2/r1)


def test_direct_and_amg_agree(tmp_path):
    path = coax().mesh(0.3 * MM, order=2, path=tmp_path / "coax.msh")
    fem = load_mesh(path)
    a = solve_conduction(fem, RHO_E, COAX_BC, order=2, method="direct")
    b = solve_conduction(fem, RHO_E, COAX_BC, order=2, method="amg-cg")
    assert b.solve.iterations > 1
    assert b.resistance_ohm == pytest.approx(a.resistance_ohm, rel=1e-9)
    assert np.max(np.abs(a.potential_V - b.potential_V)) < 1e-8


def test_refinement_study_recovers_order_and_limit():
    h = np.array([0.4, 0.2, 0.1, 0.05])
    study = refinement_study(h, 3.0 + 0.7 * h**2 - 0.1 * h**3)
    assert study.order == pytest.approx(2.0, abs=0.15)
    assert study.extrapolated == pytest.approx(3.0, abs=study.error_estimate + 1e-6)
    assert abs(study.extrapolated - 3.0) < abs(study.values[-1] - 3.0) / 10
    with pytest.raises(ValueError, match=">= 3 meshes"):
        refinement_study(h[:2], [1.0, 2.0])


@pytest.fixture(scope="module")
def small_rod(tmp_path_factory):
    return load_mesh(rod().mesh(1 * MM, path=tmp_path_factory.mktemp("m") / "rod.msh"))


def test_unknown_group_names_valid_ones(small_rod):
    with pytest.raises(KeyError, match=r"no physical surface 'tip'.*bottom, side, top"):
        solve_conduction(small_rod, 1e-6, {"tip": ("tip", 1.0), "bottom": ("bottom", 0.0)})


def test_electrode_without_facets(small_rod):
    small_rod.boundaries["empty"] = np.zeros(0, dtype=np.int64)
    try:
        with pytest.raises(ValueError, match="'empty'.*has no facets"):
            solve_conduction(small_rod, 1e-6, {"empty": ("empty", 1.0), "bottom": ("bottom", 0.0)})
    finally:
        del small_rod.boundaries["empty"]


@pytest.mark.parametrize("rho_e", [0.0, -1.0, np.nan, np.inf])
def test_bad_resistivity(small_rod, rho_e):
    with pytest.raises(ValueError, match=r"rho_e \(electrical resistivity\) must be finite and > 0 \(in ohm m\)"):
        solve_conduction(small_rod, rho_e, ROD_BC)


def test_electrodes_on_several_surfaces(tmp_path):
    """An electrode may span several physical surfaces: both ends of a bar at 1 V against a hole through its
    middle at 0 V is the same as each end at 1 V on its own, and by symmetry each end carries half."""
    bar = Box((0, 0, 0), (4 * MM, 1 * MM, 1 * MM))
    hole = Cylinder((2 * MM, 0.5 * MM, -1 * MM), (0, 0, 1), 0.2 * MM, 3 * MM,
                    rename={"side": "hole", "bottom": "hole_bottom", "top": "hole_top"})
    solid = Solid("bar", base=bar, cutters=(hole,), faces=dict.fromkeys(("xmin", "xmax", "hole")))
    mesh = load_mesh(solid.mesh(0.4 * MM, path=tmp_path / "bar.msh"))
    one = solve_conduction(mesh, 1e-6, {"ends": (("xmin", "xmax"), 1.0), "hole": ("hole", 0.0)})
    two = solve_conduction(mesh, 1e-6, {"a": ("xmin", 1.0), "b": ("xmax", 1.0), "hole": ("hole", 0.0)})
    assert one.resistance_ohm == pytest.approx(two.resistance_ohm, rel=1e-12)
    ia, ib = two.electrode_current_A["a"], two.electrode_current_A["b"]
    assert one.electrode_current_A["ends"] == pytest.approx(ia + ib, rel=1e-10)
    assert ia == pytest.approx(ib, rel=0.05)  # mirror images, up to the unstructured mesh


def test_bad_order_and_probe_outside(small_rod):
    with pytest.raises(ValueError, match="order must be 1 or 2"):
        solve_conduction(small_rod, 1e-6, ROD_BC, order=3)
    res = solve_conduction(small_rod, 1e-6, ROD_BC)
    with pytest.raises(ValueError, match="points outside the mesh"):
        res.probe([[0, 0, 6 * MM]])


def test_current_drive_and_face_means(tmp_path):
    """A current I into the top face (an equipotential), the bottom grounded: V_top = I R, the field that of
    the voltage drive; the side's mean potential is V_top / 2 (linear field); P1 is exact for it on a box."""
    from fem_reference import region_mean

    box = Solid("bar", base=Box([0, 0, 0], [4 * MM, 1 * MM, 1 * MM]), faces=dict.fromkeys(("xmin", "xmax", "ymin")))
    path = box.mesh(0.4 * MM, order=1, path=tmp_path / "bar.msh")
    r = RHO_E * 4 * MM / (1 * MM) ** 2
    res = solve_conduction(path, RHO_E, {"g": ("xmin", 0.0)}, currents={"in": ("xmax", 0.3)}, order=1, method="direct")
    assert res.potentials["in"] == pytest.approx(0.3 * r, rel=1e-12) and res.driven == ("in",)
    assert res.electrode_current_A["in"] == pytest.approx(0.3, rel=1e-12)
    assert res.resistance_ohm == pytest.approx(r, rel=1e-12)
    assert res.face_mean("ymin") == pytest.approx(0.15 * r, rel=1e-12)
    mean, vol = region_mean(res.basis, res.potential_V, lambda x: x[:, 1] < 2 * MM)  # the whole bar
    assert mean == pytest.approx(0.15 * r, rel=1e-12) and vol == pytest.approx(4 * MM**3, rel=1e-12)
    volt = solve_conduction(path, RHO_E, {"g": ("xmin", 0.0), "in": ("xmax", res.potentials["in"])}, order=1,
                            method="direct")
    np.testing.assert_allclose(res.potential_V, volt.potential_V, rtol=1e-10)
    # a curved P2 face mean: the rod's top face at 1 V, its side at the mean of z / l
    p2 = _rod(0.5 * MM, 2, tmp_path)
    assert p2.face_mean("top") == pytest.approx(1.0, rel=1e-12)
    # (the curved P2 field is z / l to the quadrature's variational crime, 5e-6 here; the side mean: -4.4e-7)
    assert p2.face_mean("side") == pytest.approx(0.5, abs=2e-6)
    with pytest.raises(ValueError, match="nowhere|both a potential and a current"):
        solve_conduction(path, RHO_E, {"g": ("xmin", 0.0)}, currents={"g": ("xmax", 1.0)})
