"""Scenes of several bodies: materials per body, contacts between them, from a scene file alone; both DEM
models and the FEM reference; the refusals."""

from __future__ import annotations

import math
import textwrap

import pytest

from cases.contact import bars_resistance
from materials import COPPER, STEEL_304L, Bodies, Contact
from workbench import runner
from workbench.scene import BuiltinSolid, Electrode, Region, Scene, SceneError
from workbench.scene.file import SceneFileError, read, write

BARS = textwrap.dedent("""\
    name = "joint"
    [bodies.copper]
    material = "COPPER"
    [bodies.steel]
    material = {name = "steel", rho_e = 7.3e-7, rho_c = 7900.0, c = 500.0, lam = 15.0}
    [[contacts]]
    between = ["copper", "steel"]
    r_c_ohm_m2 = 1e-8
    h_c_W_m2K = 2e4
    [solid]
    builtin = "contact-bars"
    [electrodes]
    top = {face = "top", current_A = 100.0}
    bottom = {face = "bottom", potential_V = 0.0}
    [joule]
    steady = true
    fixed_K = {top = 293.15, bottom = 293.15}
    [sweep]
    sizes = [900]
    seeds = [1]
    models = ["dem-laguerre", "dem-paper"]
    [fem]
    orders = [2]
    h_m = [2.5e-3, 1.8e-3]
    """)

SLAB = textwrap.dedent("""\
    name = "slab"
    [bodies.left]
    material = "COPPER"
    region = {box_m = [[-1.0, -1.0, -1.0], [2e-3, 1.0, 1.0]]}
    [bodies.right]
    material = "STEEL_304L"
    [solid]
    add = [{box = {corner_m = [0, 0, 0], size_m = [4e-3, 1e-3, 1e-3]}}]
    faces = {a = {x_m = 0.0}, b = {x_m = 4e-3}}
    [electrodes]
    a = {face = "a", potential_V = 1.0}
    b = {face = "b", potential_V = 0.0}
    [sweep]
    sizes = [500]
    seeds = [1]
    models = ["dem-laguerre"]
    [fem]
    orders = [1]
    h_m = [5e-4]
    """)


def scene_file(tmp_path, text, name="scene.toml"):
    path = tmp_path / name
    path.write_text(text)
    return path


@pytest.mark.parametrize("text", [BARS, SLAB])
def test_round_trip(tmp_path, text):
    first = read(scene_file(tmp_path, text))
    again = read(write(first, tmp_path / "again.toml"))
    assert again.to_dict() == first.to_dict()
    assert isinstance(first.material, Bodies)


def test_a_contact_scene_from_a_file_gets_both_models_and_the_fem(tmp_path):
    """Two bars with a contact from the file alone: dem-laguerre's R is the series law (the FEM's to its
    geometric error), the jumps across the joint are the FEM's within a few %, every watt leaves through the held
    ends (DEM and FEM)."""
    scene = read(scene_file(tmp_path, BARS))
    df = runner.run_sweep(scene, out=tmp_path / "out", progress=False)
    v = {m: g.groupby("quantity").value.first() for m, g in df.groupby("model")}
    exact = bars_resistance(COPPER.rho_e, 7.3e-7, 1e-8, 10e-3, 10e-3, math.pi * 2.5e-3**2)
    assert v["dem-laguerre"]["resistance_ohm"] == pytest.approx(exact, rel=1e-8)
    # the FEM's curved P2 disc, 3 elements across, is 1e-3 short of the circle's area
    assert v["fem-p2"]["resistance_ohm"] == pytest.approx(exact, rel=2e-3)
    for model in ("dem-laguerre", "dem-paper", "fem-p2"):
        assert v[model]["heat_out_W"] == pytest.approx(v[model]["heat_power_W"], rel=1e-8), model
        assert v[model]["potential_jump_V@copper|steel"] < 0 and v[model]["temperature_jump_K@copper|steel"] < 0
    lag = df[df.model == "dem-laguerre"].set_index("quantity").rel_error
    assert abs(lag["potential_jump_V@copper|steel"]) < 2e-3  # the FEM's own geometric error
    assert abs(lag["temperature_jump_K@copper|steel"]) < 0.03 and abs(lag["temperature_rise_K@max"]) < 0.03


def test_bodies_by_position(tmp_path):
    """Bodies chosen by a region on a solid of one piece: the DEM's element centres, the FEM's element
    centroids; dem-laguerre carries the series law exactly; the FEM's staircase interface is off by O(h)."""
    scene = read(scene_file(tmp_path, SLAB))
    df = runner.run_sweep(scene, out=tmp_path / "out", progress=False)
    r = df[df.quantity == "resistance_ohm"].groupby("model").value.first()
    exact = bars_resistance(COPPER.rho_e, STEEL_304L.rho_e, 0.0, 2e-3, 2e-3, 1e-6)
    assert r["dem-laguerre"] == pytest.approx(exact, rel=1e-8)
    assert r["fem-p1"] == pytest.approx(exact, rel=0.15)


BAD = [
    ("material and bodies", 'name = "joint"\n', 'name = "joint"\nmaterial = "COPPER"\n', "either material"),
    ("one body", '[bodies.steel]\nmaterial = {name = "steel", rho_e = 7.3e-7, rho_c = 7900.0, c = 500.0, '
     'lam = 15.0}\n', "", "two or more bodies"),
    ("unknown body", 'between = ["copper", "steel"]', 'between = ["copper", "tin"]', "no body 'tin'"),
    ("negative r_c", "r_c_ohm_m2 = 1e-8", "r_c_ohm_m2 = -1e-8", r"r_c_ohm_m2"),
    ("zero h_c", "h_c_W_m2K = 2e4", "h_c_W_m2K = 0.0", r"h_c_W_m2K"),
    ("unknown material", 'material = "COPPER"', 'material = "BRONZE"', "unknown material 'BRONZE'"),
    ("region on a solid with bodies", '[bodies.steel]\n', '[bodies.steel]\nregion = {box_m = [[0, 0, 0], '
     '[1, 1, 1]]}\n', "bodies of its own"),
]


@pytest.mark.parametrize("what, old, new, match", BAD, ids=[b[0] for b in BAD])
def test_bad_bodies_refused(tmp_path, what, old, new, match):
    assert old in BARS
    with pytest.raises(SceneFileError, match=match):
        read(scene_file(tmp_path, BARS.replace(old, new, 1)))


def test_python_scene_bodies_refused_by_name():
    bodies = Bodies({"copper": COPPER, "steel": STEEL_304L})
    el = {"t": Electrode("top", potential_V=1.0), "b": Electrode("bottom", potential_V=0.0)}
    with pytest.raises(SceneError, match="body 'tin' has no material"):
        Scene(name="x", solid=BuiltinSolid("rod"), material=bodies, electrodes=el,
              regions={"copper": Region(box_m=((0, 0, 0), (1, 1, 1))), "steel": None, "tin": None})
    with pytest.raises(SceneError, match="need regions"):
        Scene(name="x", solid=BuiltinSolid("rod"), material=bodies, electrodes=el)
    with pytest.raises(SceneError, match="the solid has bodies"):
        Scene(name="x", solid=BuiltinSolid("contact-bars"), material=COPPER, electrodes=el)
    with pytest.raises(SceneError, match="needs its interface as a surface"):
        Scene(name="x", solid=BuiltinSolid("rod"), electrodes=el,
              material=Bodies({"copper": COPPER, "steel": STEEL_304L}, {("copper", "steel"): Contact(1e-8)}),
              regions={"copper": Region(box_m=((-1, -1, -1), (1, 1, 2e-3))), "steel": None})


def test_a_step_file_of_two_volumes(tmp_path):
    """A user's STEP file holding two volumes, each a body by its tag: the DEM packs the outer surface, each
    body's region is its own volume's closed surface, and dem-laguerre carries the series law through the
    triangulated interface exactly; the FEM on the conformal mesh likewise."""
    import gmsh

    from geometry import write_step

    def two_boxes():
        gmsh.model.occ.addBox(0, 0, 0, 2e-3, 1e-3, 1e-3)
        gmsh.model.occ.addBox(2e-3, 0, 0, 2e-3, 1e-3, 1e-3)

    write_step(two_boxes, tmp_path / "pair.step")
    text = textwrap.dedent("""\
        name = "pair"
        [bodies.left]
        material = "COPPER"
        [bodies.right]
        material = "STEEL_304L"
        [[contacts]]
        between = ["left", "right"]
        r_c_ohm_m2 = 1e-9
        [solid]
        step = "pair.step"
        faces = {a = {x_m = 0.0}, b = {x_m = 4e-3}}
        bodies = {left = 1, right = 2}
        [electrodes]
        a = {face = "a", potential_V = 1.0}
        b = {face = "b", potential_V = 0.0}
        [sweep]
        sizes = [600]
        seeds = [1]
        models = ["dem-laguerre"]
        [fem]
        orders = [1]
        h_m = [5e-4]
        """)
    scene = read(scene_file(tmp_path, text))
    df = runner.run_sweep(scene, out=tmp_path / "out", progress=False)
    r = df[df.quantity == "resistance_ohm"].groupby("model").value.first()
    exact = bars_resistance(COPPER.rho_e, STEEL_304L.rho_e, 1e-9, 2e-3, 2e-3, 1e-6)
    assert r["dem-laguerre"] == pytest.approx(exact, rel=1e-8)
    assert r["fem-p1"] == pytest.approx(exact, rel=1e-8)


def test_bodies_with_temperature_laws(tmp_path):
    """A body whose resistivity rises with temperature, behind a contact: both DEM models and the FEM take the
    coupled path (each element its body's law), the steady heat balance closes, and the resistance comes out
    above the constant-property one."""
    text = BARS.replace('material = {name = "steel", rho_e = 7.3e-7, rho_c = 7900.0, c = 500.0, lam = 15.0}',
                        'material = "STEEL_304L_RHO_T"')
    scene = read(scene_file(tmp_path, text))
    assert scene.coupled
    df = runner.run_sweep(scene, out=tmp_path / "out", progress=False)
    v = {m: g.groupby("quantity").value.first() for m, g in df.groupby("model")}
    cold = bars_resistance(COPPER.rho_e, STEEL_304L.rho_e, 1e-8, 10e-3, 10e-3, math.pi * 2.5e-3**2)
    for model in ("dem-laguerre", "dem-paper", "fem-p2"):  # the balance to the fixed point's tolerance (1e-4)
        assert v[model]["heat_out_W"] == pytest.approx(v[model]["heat_power_W"], rel=1e-5), model
        assert v[model]["resistance_ohm"] > 1.001 * cold, model
    lag = df[df.model == "dem-laguerre"].set_index("quantity").rel_error
    assert abs(lag["resistance_ohm"]) < 2e-3 and abs(lag["temperature_rise_K@max"]) < 0.03
