"""The examples are tests: a user's own solid (an OCC model) packed, solved and exported, the scene files
and their Python twin, two bodies in contact (docs/python-api.md, docs/scenes.md)."""

import sys
from pathlib import Path

import numpy as np
import pytest

from common.thermal import ROOM_TEMPERATURE_K

sys.path.insert(0, str(Path(__file__).resolve().parent.parent / "examples"))


def test_bracket_script(tmp_path):
    import bracket

    r = bracket.main(n=600, out=str(tmp_path / "bracket.vtp"))
    # an L of two 4 x 1 x 1 mm arms: the current path is 6-8 mm long through a 1 mm^2 section; the
    # paper's model reads 5-10 % high on straight bars (reports/rod)
    rho = 0.73e-6
    assert rho * 6e-3 / 1e-6 < r < 1.2 * rho * 8e-3 / 1e-6
    assert (tmp_path / "bracket.vtp").exists()


def test_triangle_mesh_container_matches_exact_box():
    import numpy as np

    from geometry import from_occ

    def builder():
        import gmsh

        gmsh.model.occ.addBox(0, 0, 0, 1e-3, 2e-3, 3e-3)

    c = from_occ("box", builder, faces={"x0": lambda p: abs(p[0]) < 1e-12}).container()
    assert c.volume == pytest.approx(6e-9, rel=1e-12)
    from dem import Box

    exact = Box((0, 0, 0), (1e-3, 2e-3, 3e-3))
    p = np.random.default_rng(1).uniform(-0.5e-3, 3.5e-3, (3000, 3))
    np.testing.assert_allclose(c.sdf(p), exact.sdf(p), atol=1e-15)
    np.testing.assert_allclose(c.face_distance("x0", p[exact.sdf(p) < 0]),
                               exact.face_distance("xmin", p[exact.sdf(p) < 0]), atol=1e-15)


def test_open_surface_refused():
    import numpy as np

    from dem.surface import TriangleMesh

    v = np.array([[0, 0, 0], [1, 0, 0], [0, 1, 0], [0, 0, 1.0]])
    t = np.array([[0, 2, 1], [0, 1, 3], [0, 3, 2], [1, 2, 3]])
    assert TriangleMesh(v, t).volume == pytest.approx(1 / 6)
    with pytest.raises(ValueError, match="open or non-manifold"):
        TriangleMesh(v, t[:3].tolist() + [[0, 2, 1]])


def test_step_file_packed(tmp_path):
    """A STEP file (written here by gmsh, in millimetres as CAD tools write them: a cylinder r = 0.5 mm,
    l = 2 mm) imported in metres and packed."""
    import gmsh
    import numpy as np

    import dem
    from geometry import from_step

    gmsh.initialize(readConfigFiles=False)
    gmsh.option.setNumber("General.Terminal", 0)
    gmsh.model.add("step")
    # OCC keeps its STEP unit in process-wide state: an earlier from_step (target unit "M") would make this
    # file be written in metres, so say millimetres explicitly
    gmsh.option.setString("Geometry.OCCTargetUnit", "MM")
    gmsh.model.occ.addCylinder(0, 0, 0, 0, 0, 2.0, 0.5)  # mm, the STEP default unit
    gmsh.model.occ.synchronize()
    gmsh.write(str(tmp_path / "pin.step"))
    gmsh.finalize()
    solid = from_step(tmp_path / "pin.step", faces={"top": lambda p: abs(p[2] - 2e-3) < 1e-9,
                                                     "bottom": lambda p: abs(p[2]) < 1e-9})
    assert solid.volume_m3 == pytest.approx(np.pi * 0.25e-6 * 2e-3, rel=1e-9)
    c = solid.container()
    d = dem.pack(c, n=300, seed=1).with_contacts()
    exact = dem.Cylinder((0, 0, 0), (0, 0, 1), 0.5e-3, 2e-3)
    assert np.all(exact.sdf(d.x) + d.r <= 1e-6 * 0.5e-3)  # inside, up to the faceting of the surface
    sol = dem.solve_network(dem.build(d), 1.0, {"t": (dem.on_face(d, c, "top"), 1.0),
                                                 "b": (dem.on_face(d, c, "bottom"), 0.0)})
    assert np.isfinite(sol.resistance_ohm) and sol.resistance_ohm > 0


def test_face_electrodes_on_a_cad_solid():
    """A convex CAD solid (an OCC box as a TriangleMesh, two triangles per face): its named faces get exact
    cell areas and face electrodes, as on the exact Box (R = rho L / A)."""
    from dem import build, electrodes, pack, solve_network
    from geometry import from_occ

    def builder():
        import gmsh

        gmsh.model.occ.addBox(0, 0, 0, 3e-3, 1e-3, 1e-3)

    c = from_occ("bar", builder, faces={"x0": lambda p: abs(p[0]) < 1e-12,
                                        "x1": lambda p: abs(p[0] - 3e-3) < 1e-12}).container()
    d = pack(c, n=600, seed=1).with_contacts()
    g = build(d, "dem-laguerre", c)
    assert g.faces["x0"][1].sum() == pytest.approx(1e-6, rel=1e-10)
    sol = solve_network(g, 0.73e-6, electrodes(g, d, c, {"a": ("x1", 1.0), "b": ("x0", 0.0)}))
    assert sol.resistance_ohm == pytest.approx(0.73e-6 * 3e-3 / 1e-6, rel=1e-10)


def test_the_example_scene_file_and_its_python_twin():
    """examples/bracket.toml reads, passes its CAD checks, and declares what examples/scene.py declares. The file
    itself runs in tests/test_docs.py (the README's commands, in a copy of the repository)."""
    import scene as example

    from workbench.scene import read

    toml = read(Path(__file__).resolve().parent.parent / "examples" / "bracket.toml")
    toml.check()
    py = example.bracket()
    for key in ("material", "electrodes", "joule", "sweep", "fem"):
        assert getattr(toml, key) == getattr(py, key), key
    assert toml.measure.points == py.measure.points and toml.measure.faces == py.measure.faces


def test_the_fuse_blows(tmp_path):
    """examples/fuse.toml: a current-driven copper link with rho_e(T) reaches copper's melting point; the DEM
    (dem-laguerre, a coarse packing) and the FEM (P1, one coarse mesh) both stop there and say when, within the
    coarse models' spread of each other, with every temperature finite."""
    from workbench import runner
    from workbench.scene import FemPlan, Sweep, read

    scene = read(Path(__file__).resolve().parent.parent / "examples" / "fuse.toml")
    assert scene.coupled and scene.electrodes["a"].driven
    scene.sweep = Sweep(sizes=(800,), seeds=(1,), models=("dem-laguerre",))
    scene.fem = FemPlan(orders=(1,), h_m={1: (2.5e-4,)})
    df = runner.run_sweep(scene, out=tmp_path / "fuse", progress=False)
    t = df[df.quantity == "runaway_t_s"].set_index("model").value
    assert 0 < t["fem-p1"] < scene.joule.t_end_s and 0 < t["dem-laguerre"] < scene.joule.t_end_s
    assert abs(t["dem-laguerre"] / t["fem-p1"] - 1) < 0.3
    rise = df[df.quantity == "temperature_rise_K@neck"].value
    assert np.all(np.isfinite(rise)) and np.all(rise > 0.5 * (scene.joule.max_K - scene.joule.T0_K))


def test_contact_script():
    """examples/contact.py (the README's several-bodies snippet): dem-laguerre's R is the series law, its
    potential jump the FEM's, its peak temperature the FEM's within 1 % at 1500 elements."""
    import math

    import contact

    from cases.contact import bars_resistance
    from materials import COPPER, STEEL_304L

    out = contact.main(n=1500, h=1.5e-3)
    exact = bars_resistance(COPPER.rho_e, STEEL_304L.rho_e, 1e-8, 10e-3, 10e-3, math.pi * 2.5e-3**2)
    assert out["R_dem_ohm"] == pytest.approx(exact, rel=1e-8)
    assert out["R_fem_ohm"] == pytest.approx(exact, rel=2e-3)  # the FEM's faceting of the round side
    assert out["jump_dem_V"] == pytest.approx(out["jump_fem_V"], rel=3e-3)
    assert out["max_dem_K"] - ROOM_TEMPERATURE_K == pytest.approx(out["max_fem_K"] - ROOM_TEMPERATURE_K, rel=0.01)
    assert out["contact_heat_fem_W"] > 0
