"""Face electrodes of dem-laguerre: exact face areas per cell, the boundary two-point flux, and what it solves."""

import math

import numpy as np
import pytest

from dem import Box, Cylinder, FaceElectrode, build, electrodes, face_electrode, on_face, pack, solve_network
from dem import thermal as th
from dem.containers import Difference

RHO = 0.73e-6  # [ohm m]
MM = 1e-3
BOX = Box((0, 0, 0), (4 * MM, 1 * MM, 1 * MM))
ROD = Cylinder((0, 0, 0), (0, 0, 1), 1 * MM, 5 * MM)
HOLE = Cylinder((2 * MM, 2 * MM, -0.5 * MM), (0, 0, 1), 1 * MM, 2 * MM, rename={"side": "hole"})
PLATE = Difference(Box((0, 0, 0), (4 * MM, 4 * MM, 1 * MM)), (HOLE,), volume_m3=(16 - np.pi) * MM**3)


@pytest.fixture(scope="module")
def plate(built):
    return built(PLATE, 1500, seed=2, model="dem-laguerre")


def test_face_areas_sum_to_the_faces(laguerre_bar, laguerre_rod, plate):
    """Per named face, the cells' areas sum to the face's own: planes, the rod's curved side, the plate's
    hole wall, and the plate's z faces with the hole cut out of them."""
    expected = {
        "box": {"xmin": 1e-6, "xmax": 1e-6, "ymin": 4e-6, "ymax": 4e-6, "zmin": 4e-6, "zmax": 4e-6},
        "rod": {"bottom": math.pi * MM**2, "top": math.pi * MM**2, "side": 2 * math.pi * MM * 5 * MM},
        "plate": {"xmin": 4 * MM**2, "ymax": 4 * MM**2, "zmin": (16 - math.pi) * MM**2,
                "zmax": (16 - math.pi) * MM**2, "hole": 2 * math.pi * MM * 1 * MM},
    }
    for (_, g), solid in ((laguerre_bar, "box"), (laguerre_rod, "rod"), (plate, "plate")):
        for face, area in expected[solid].items():
            idx, a, h = g.faces[face]
            assert a.sum() == pytest.approx(area, rel=1e-10), face
            assert np.all(a > 0) and np.all(h > 0) and len(np.unique(idx)) == len(idx)
    # the hole's end caps lie outside the plate: no cell covers them
    assert len(plate[1].faces["bottom"][0]) == 0


def test_plane_face_areas_equal_the_closure(laguerre_bar):
    """Independent check: a cell touching one face only has its face area = -sum_j A_ij n_ij . n_face."""
    d, g = laguerre_bar
    vec = g.area_m2[:, None] * (d.x[g.pairs[:, 1]] - d.x[g.pairs[:, 0]]) / g.distance_m[:, None]
    s = np.zeros((d.n, 3))
    np.add.at(s, g.pairs[:, 0], vec)
    np.add.at(s, g.pairs[:, 1], -vec)
    count = np.zeros(d.n, int)
    for face in BOX.face_names:
        count[g.faces[face][0]] += 1
    idx, a, _ = g.faces["xmax"]
    one = count[idx] == 1
    assert one.sum() > 10
    np.testing.assert_allclose(a[one], -s[idx[one], 0], rtol=1e-9, atol=1e-12 * a.mean())


def test_uniform_field_is_exact_with_face_electrodes(laguerre_bar, laguerre_rod):
    """A linear potential solves the scheme: R = rho L / A to round-off (box and the curved rod), the
    potential of every element is V x / L, and the energy balance (V I = sum of the element sources) holds."""
    for (d, g), axis, length, area, (lo, hi) in ((laguerre_bar, 0, 4 * MM, 1 * MM**2, ("xmin", "xmax")),
                                                   (laguerre_rod, 2, 5 * MM, math.pi * MM**2, ("bottom", "top"))):
        el = electrodes(g, d, BOX if axis == 0 else ROD, {"hi": (hi, 1.0), "lo": (lo, 0.0)})
        assert all(isinstance(v[0], FaceElectrode) for v in el.values())
        sol = solve_network(g, RHO, el, rtol=1e-13)
        assert sol.resistance_ohm == pytest.approx(RHO * length / area, rel=1e-12)
        np.testing.assert_allclose(sol.potential_V, d.x[:, axis] / length, atol=1e-10)
        current = sol.electrode_current_A["hi"]
        assert current == pytest.approx(-sol.electrode_current_A["lo"], rel=1e-9)
        assert current == pytest.approx(1.0 / sol.resistance_ohm, rel=1e-9)
        assert th.joule_sources(g, sol).sum() == pytest.approx(current * 1.0, rel=1e-10)
        assert np.all(sol.face_power_W >= 0)
        # the paper's rule on the same cells reads rho (L - 2 rbar) / A to a few tenths of a percent
        touching = solve_network(g, RHO, electrodes(g, d, BOX if axis == 0 else ROD,
                                                    {"hi": (hi, 1.0), "lo": (lo, 0.0)}, rule="touching"))
        assert abs(touching.resistance_ohm / (RHO * (length - 2 * d.rbar) / area) - 1) < 0.012


def test_linearity_and_reuse(laguerre_rod):
    """R does not depend on the applied voltage; a re-solve with reuse= gives the same answer."""
    d, g = laguerre_rod
    top, bottom = face_electrode(g, "top"), face_electrode(g, "bottom")
    a = solve_network(g, RHO, {"t": (top, 1.0), "b": (bottom, 0.0)})
    b = solve_network(g, RHO, {"t": (top, 250.0), "b": (bottom, -30.0)})
    assert b.resistance_ohm == pytest.approx(a.resistance_ohm, rel=1e-9)
    np.testing.assert_allclose(b.potential_V, -30 + 280 * a.potential_V, atol=1e-7)
    c = solve_network(g, RHO, {"t": (top, 2.0), "b": (bottom, 0.0)}, reuse=a)
    np.testing.assert_allclose(c.potential_V, 2 * a.potential_V, atol=1e-9)


def test_curved_face_distance_is_second_order(built):
    """Coaxial shell 1 < r < 2 mm, electrodes on the two cylinders: R = rho ln 2 / (2 pi l).  The cell-to-face
    length R |ln(rho_i / R)| (exact for the radial field) gives +0.05 % at N = 1000 (seed 1); the straight
    distance |rho_i - R| gives +0.73 %, first order in rbar (measured: +0.73 / +0.29 / +0.12 % against
    +0.052 / +0.021 / +0.012 % at N = 1000 / 4000 / 16000)."""
    outer = Cylinder((0, 0, 0), (0, 0, 1), 2 * MM, 1 * MM, rename={"side": "outer"})
    inner = Cylinder((0, 0, -1 * MM), (0, 0, 1), 1 * MM, 3 * MM, rename={"side": "inner"})
    shell = Difference(outer, (inner,), volume_m3=3 * math.pi * MM**3)
    d, g = built(shell, 1000, model="dem-laguerre")
    assert g.volume_m3.sum() == pytest.approx(shell.volume, rel=1e-10)
    assert g.faces["inner"][1].sum() == pytest.approx(2 * math.pi * MM * MM, rel=1e-10)
    assert g.faces["outer"][1].sum() == pytest.approx(4 * math.pi * MM * MM, rel=1e-10)
    r_th = RHO * math.log(2) / (2 * math.pi * MM)
    sol = solve_network(g, RHO, electrodes(g, d, shell, {"in": ("inner", 1.0), "out": ("outer", 0.0)}))
    err = sol.resistance_ohm / r_th - 1
    straight = {}
    for name, face, volts in (("in", "inner", 1.0), ("out", "outer", 0.0)):
        idx, a, _ = g.faces[face]
        h = shell.face_distance(face, d.x[idx])
        straight[name] = (FaceElectrode(face, idx, a, h), volts)
    err_straight = solve_network(g, RHO, straight).resistance_ohm / r_th - 1
    assert 0 < err < 0.002
    assert err_straight > 5 * err


def test_plate_with_a_hole_against_the_fem():
    """The plate case's solid at a CI size, against a fine curved-P2 FEM of the same solid: R and the
    potential halfway between the electrodes within the issue's 0.3 % (measured at N = 5000, 3 seeds: R
    +0.01 %, P1 +0.02 %; the paper's rule on the same cells gives R about -5 %)."""
    from fem_reference import solve_conduction
    from geometry import plate
    from workbench.fields import point_value

    solid = plate()
    container = solid.container()
    d = pack(container, n=5000, seed=1).with_contacts()
    g = build(d, "dem-laguerre", container)
    sol = solve_network(g, RHO, electrodes(g, d, container, {"s": ("source", 1.0), "g": ("ground", 0.0)}))
    fem = solve_conduction(solid.mesh(1.13 * MM, order=2), RHO, {"s": ("source", 1.0), "g": ("ground", 0.0)},
                           order=2)
    v_fem = fem.probe([solid.probes["P1"]])[0]
    v_dem = point_value(d.x, sol.potential_V, solid.probes["P1"], 2.5 * d.rbar)["fit"]
    assert abs(sol.resistance_ohm / fem.resistance_ohm - 1) < 0.003
    assert abs(v_dem / v_fem - 1) < 0.003


def test_cracks_and_faces(laguerre_rod):
    """A graph after breakage keeps its face areas; a rod broken across carries no current between its
    faces (R = inf), and with all bonds intact the answer is unchanged."""
    d, g = laguerre_rod
    alive = np.ones(len(d.bonds), bool)
    assert g.after_breakage(alive) is g
    z = d.x[:, 2]
    cut = (z[d.bonds[:, 0]] - 2.5 * MM) * (z[d.bonds[:, 1]] - 2.5 * MM) < 0
    broken = g.after_breakage(~cut)
    assert broken.faces is g.faces
    el = {"t": (face_electrode(broken, "top"), 1.0), "b": (face_electrode(broken, "bottom"), 0.0)}
    sol = solve_network(broken, RHO, el)
    assert sol.resistance_ohm == math.inf
    assert len(sol.free) and np.all(np.isfinite(sol.potential_V[sol.free]))


def test_face_electrode_errors(laguerre_bar, built):
    d, g = laguerre_bar
    with pytest.raises(ValueError, match="face electrodes need 'dem-laguerre'"):
        face_electrode(build(d, "dem-paper"), "xmin")
    with pytest.raises(ValueError, match="unknown face 'nope'; valid faces: xmin"):
        face_electrode(g, "nope")
    with pytest.raises(ValueError, match="rule must be one of auto, face, touching"):
        electrodes(g, d, BOX, {"a": ("xmin", 0.0)}, rule="nodes")
    with pytest.raises(ValueError, match=r"must be a \(face name, volts\) pair"):
        electrodes(g, d, BOX, {"a": (on_face(d, BOX, "xmin"), 0.0)})
    small_d, small_g = built(BOX, 60, model="dem-laguerre")
    alien = face_electrode(g, "xmax")  # from a 1000-element graph
    with pytest.raises(ValueError, match="does not belong to this graph of 60 elements"):
        solve_network(small_g, RHO, {"a": (alien, 1.0), "b": (face_electrode(small_g, "xmin"), 0.0)})
    bad = FaceElectrode("xmin", alien.indices, alien.area_m2, -alien.distance_m)
    with pytest.raises(ValueError, match="must be finite and positive"):
        solve_network(g, RHO, {"a": (bad, 1.0), "b": (face_electrode(g, "xmin"), 0.0)})
