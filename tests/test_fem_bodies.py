"""FEM reference, several bodies: regions, per-body materials, imperfect contacts (r_c, h_c), against closed forms.

The meshes are written here with gmsh directly, in the format ``geometry`` writes for solids of several bodies
(MSH 4.1, one physical volume per body, the volumes fragmented so that they share their interface nodes, one
physical surface per named outer face), coarse so that the file runs in seconds.
"""

from __future__ import annotations

import math

import gmsh
import numpy as np
import pytest

from common.thermal import ROOM_TEMPERATURE_K, Boundary, Drive, Stepping
from fem_reference import assign_regions, load_mesh, solve_conduction, solve_coupled, solve_heat
from materials import COPPER, STEEL_304L, STEEL_304L_RHO_T, Bodies, Contact, Material

MM = 1e-3
T0 = ROOM_TEMPERATURE_K
#: the two bars end to end: 1 x 1 mm section, copper for 0 <= z <= A_Z, steel for A_Z <= z <= L_Z
A_Z, L_Z, AREA = 1 * MM, 2 * MM, 1 * MM * 1 * MM
RHO1, RHO2 = COPPER.rho_e, STEEL_304L.rho_e
ENDS_V = {"top": ("top", 1.0), "bottom": ("bottom", 0.0)}


def write_mesh(path, build, bodies: dict, surfaces: dict, h: float, order: int, fragment: bool = True):
    """Write a gmsh MSH 4.1 mesh [m]: ``build(occ)`` adds OCC volumes (returns their dimtags), fragmented together
    (unless ``fragment=False``); ``bodies``: ``{name: predicate(bounding box (6,))}`` names each resulting volume
    (one physical volume per body); ``surfaces``: ``{name: predicate(centre of mass (3,), bounding box (6,))}``
    names outer surfaces (one physical surface each)."""
    own = not gmsh.isInitialized()
    if own:
        gmsh.initialize(readConfigFiles=False, interruptible=False)
    gmsh.option.setNumber("General.Terminal", 0)
    gmsh.option.setNumber("General.NumThreads", 1)
    gmsh.model.add("bodies")
    try:
        occ = gmsh.model.occ
        vols = build(occ)
        if fragment and len(vols) > 1:
            occ.fragment(vols[:1], vols[1:])
        occ.synchronize()
        named = {n: [] for n in bodies}
        for _, v in gmsh.model.getEntities(3):
            hits = [n for n, f in bodies.items() if f(np.array(occ.getBoundingBox(3, v)))]
            assert len(hits) == 1, (v, hits)
            named[hits[0]].append(v)
        for n, vs in named.items():
            gmsh.model.addPhysicalGroup(3, vs, name=n)
        outer = [s for _, s in gmsh.model.getEntities(2)
                 if len(gmsh.model.getAdjacencies(2, s)[0]) == 1]  # bounding one volume only
        for n, f in surfaces.items():
            tags = [s for s in outer if f(np.array(occ.getCenterOfMass(2, s)), np.array(occ.getBoundingBox(2, s)))]
            assert tags, n
            gmsh.model.addPhysicalGroup(2, tags, name=n)
        gmsh.option.setNumber("Mesh.MeshSizeMax", h)
        gmsh.option.setNumber("Mesh.MeshSizeMin", 0.0)
        gmsh.option.setNumber("Mesh.Algorithm3D", 1)
        gmsh.model.mesh.generate(3)
        if order == 2:
            gmsh.option.setNumber("Mesh.SecondOrderLinear", 0)
            gmsh.model.mesh.setOrder(2)
        gmsh.option.setNumber("Mesh.MshFileVersion", 4.1)
        gmsh.option.setNumber("Mesh.Binary", 1)
        gmsh.write(str(path))
    finally:
        gmsh.model.remove()
        if own:
            gmsh.finalize()
    return path


def _zc(b):
    return 0.5 * (b[2] + b[5])


def bars_mesh(path, order: int, h: float = 0.5 * MM, fragment: bool = True):
    """Copper [0,1]x[0,1]x[0,1] mm, steel [0,1]x[0,1]x[1,2] mm; surfaces "bottom" (z = 0), "top" (z = 2 mm)."""
    return write_mesh(path, lambda occ: [(3, occ.addBox(0, 0, 0, MM, MM, A_Z)),
                                         (3, occ.addBox(0, 0, A_Z, MM, MM, L_Z - A_Z))],
                      {"copper": lambda b: _zc(b) < A_Z, "steel": lambda b: _zc(b) > A_Z},
                      {"bottom": lambda c, b: abs(c[2]) < 1e-9, "top": lambda c, b: abs(c[2] - L_Z) < 1e-9},
                      h, order, fragment)


def boxes_mesh(path, boxes: dict, faces: dict, h: float = 0.5 * MM):
    """Boxes ``{name: (x0, y0, z0, dx, dy, dz)}`` [m], fragmented, one body each (order 1)."""
    centre = {n: np.array(b[:3]) + 0.5 * np.array(b[3:]) for n, b in boxes.items()}

    def is_body(n):
        return lambda b: np.allclose(0.5 * (b[:3] + b[3:]), centre[n], atol=1e-6)

    return write_mesh(path, lambda occ: [(3, occ.addBox(*b)) for b in boxes.values()],
                      {n: is_body(n) for n in boxes}, faces, h, 1)


#: the plate with an insert: 4 x 4 x 1 mm, a round insert of radius 1 mm through it at (2, 2) mm
PLATE, THICK, R_INS = 4 * MM, 1 * MM, 1 * MM
PLATE_FACES = {"left": lambda c, b: abs(c[0]) < 1e-9, "right": lambda c, b: abs(c[0] - PLATE) < 1e-9,
               "cap": lambda c, b: abs(c[2] - THICK) < 1e-9 and b[3] - b[0] < PLATE / 2 + 1e-6}


def _in_insert(x):
    return np.hypot(x[:, 0] - PLATE / 2, x[:, 1] - PLATE / 2) < R_INS


def plate_mesh(path, h: float = 0.6 * MM, insert: bool = True):
    """Curved P2: the plate and (``insert``) the insert fragmented, bodies "plate" and "insert"; else one body."""
    def build(occ):
        box = (3, occ.addBox(0, 0, 0, PLATE, PLATE, THICK))
        return [box, (3, occ.addCylinder(PLATE / 2, PLATE / 2, 0, 0, 0, THICK, R_INS))] if insert else [box]

    def width(b):
        return b[3] - b[0]

    bodies = {"insert": lambda b: width(b) < PLATE / 2 + 1e-6, "plate": lambda b: width(b) > PLATE / 2 + 1e-6} \
        if insert else {"domain": lambda b: True}
    faces = PLATE_FACES if insert else {k: f for k, f in PLATE_FACES.items() if k != "cap"}
    return write_mesh(path, build, bodies, faces, h, 2)


#: two coaxial tubes along z, radii R0 < R1 < R2, length LT: body "inner" R0..R1, "outer" R1..R2
R0, R1, R2, LT = 0.5 * MM, 1.0 * MM, 1.5 * MM, 0.5 * MM


def tubes_mesh(path, h: float = 0.25 * MM):
    def build(occ):
        out = []
        for a, b in ((R0, R1), (R1, R2)):
            outer = occ.addCylinder(0, 0, 0, 0, 0, LT, b)
            out += occ.cut([(3, outer)], [(3, occ.addCylinder(0, 0, 0, 0, 0, LT, a))])[0]
        return out

    def width(b):
        return b[3] - b[0]

    def cylinder(r):  # a lateral surface of radius r (not an annulus end: those are flat)
        return lambda c, b: abs(width(b) - 2 * r) < 1e-6 and b[5] - b[2] > LT / 2

    return write_mesh(path, build, {"inner": lambda b: width(b) < R1 + R2, "outer": lambda b: width(b) > R1 + R2},
                      {"bore": cylinder(R0), "outside": cylinder(R2)}, h, 2)


@pytest.fixture(scope="module")
def meshes(tmp_path_factory):
    d = tmp_path_factory.mktemp("bodies")
    return {"bars1": load_mesh(bars_mesh(d / "bars1.msh", 1)), "bars2": load_mesh(bars_mesh(d / "bars2.msh", 2)),
            "plate": load_mesh(plate_mesh(d / "plate.msh")), "dir": d}


def bars(r_c=0.0, h_c=math.inf, m1=COPPER, m2=STEEL_304L) -> Bodies:
    return Bodies({"copper": m1, "steel": m2}, {("copper", "steel"): Contact(r_c, h_c)})


def series_R(r_c, rho1=RHO1, rho2=RHO2):
    return (rho1 * A_Z + r_c + rho2 * (L_Z - A_Z)) / AREA


def bars_temperature(I, r_c, h_c, m1=COPPER, m2=STEEL_304L):
    """The steady rise of the two bars, ends held at T0, current I, closed form: ``(T(z) [K] rise, jump
    T_1 - T_2 at the joint [K], maximum rise [K], where [m] (None: at the joint, on side 1 or 2: 'a' / 'b'))``.

    In bar k ``-lam_k T'' = s_k = J^2 rho_k``: ``T_1 = A z - s_1 z^2 / (2 lam_1)``, ``T_2 = B (L - z) - s_2 (L - z)^2 /
    (2 lam_2)``.  At the joint the contact heat ``Q = J^2 r_c`` (per area) is released half to each side and the
    film carries ``h_c (T_1 - T_2)`` across: with ``q_k = -lam_k T_k'(a)`` (the flux in +z), ``q_2 = q_1 + Q``
    and ``h_c (T_1(a) - T_2(a)) = q_1 + Q / 2`` (``h_c = inf``: ``T_1(a) = T_2(a)``)."""
    J = I / AREA
    s1, s2, Q = J * J * m1.rho_e, J * J * m2.rho_e, J * J * r_c
    l1, l2, a, b = m1.lam, m2.lam, A_Z, L_Z - A_Z
    first = [l1, l2], Q + s1 * a + s2 * b
    gap = s1 * a * a / (2 * l1) - s2 * b * b / (2 * l2)
    if math.isinf(h_c):
        second = [a, -b], gap
    else:
        second = [h_c * a + l1, -h_c * b], h_c * gap + s1 * a + Q / 2
    A, B = np.linalg.solve([first[0], second[0]], [first[1], second[1]])

    def T(z):
        z = np.asarray(z, float)
        return np.where(z <= a, A * z - s1 * z * z / (2 * l1), B * (L_Z - z) - s2 * (L_Z - z) ** 2 / (2 * l2))

    T1a, T2a = A * a - s1 * a * a / (2 * l1), B * b - s2 * b * b / (2 * l2)
    cand = [(T1a, None), (T2a, None)]
    z1, w2 = A * l1 / s1, B * l2 / s2
    if 0 < z1 < a:
        cand.append((float(T(z1)), z1))
    if 0 < w2 < b:
        cand.append((float(T(L_Z - w2)), L_Z - w2))
    t_max, where = max(cand, key=lambda c: c[0])
    return T, T1a - T2a, t_max, where


# ---- 1. regions --------------------------------------------------------------------------------------------

def test_regions_from_physical_volumes(meshes):
    fem = meshes["bars2"]
    nt = fem.mesh.t.shape[1]
    assert set(fem.regions) == {"copper", "steel"}
    idx = np.concatenate(list(fem.regions.values()))
    assert len(idx) == nt and len(np.unique(idx)) == nt  # every tet in exactly one region
    z = fem.mesh.p[2, fem.mesh.t[:4]].mean(axis=0)
    assert np.all(z[fem.regions["copper"]] < A_Z) and np.all(z[fem.regions["steel"]] > A_Z)


def test_tet_in_two_physical_volumes_refused(tmp_path):
    path = tmp_path / "two.msh"
    gmsh.initialize(readConfigFiles=False, interruptible=False)
    try:
        gmsh.option.setNumber("General.Terminal", 0)
        gmsh.model.add("two")
        v = gmsh.model.occ.addBox(0, 0, 0, MM, MM, MM)
        gmsh.model.occ.synchronize()
        gmsh.model.addPhysicalGroup(3, [v], name="a")
        gmsh.model.addPhysicalGroup(3, [v], name="b")
        gmsh.option.setNumber("Mesh.MeshSizeMax", MM)
        gmsh.model.mesh.generate(3)
        gmsh.option.setNumber("Mesh.MshFileVersion", 4.1)
        gmsh.write(str(path))
    finally:
        gmsh.finalize()
    with pytest.raises(ValueError, match=r"tetrahedra lie in two or more physical volumes \(a, b\)"):
        load_mesh(path)


def test_assign_regions_by_predicate(meshes):
    fem = meshes["bars1"]
    merged = assign_regions(fem, {"low": lambda x: x[:, 2] < A_Z, "high": None})
    assert {k: len(v) for k, v in merged.regions.items()} == {"low": len(fem.regions["copper"]),
                                                                 "high": len(fem.regions["steel"])}
    with pytest.raises(ValueError, match=r"tetrahedra are claimed by two or more bodies \(a, b\)"):
        assign_regions(fem, {"a": lambda x: x[:, 2] < 1.5 * MM, "b": lambda x: x[:, 2] > 0.5 * MM})
    with pytest.raises(ValueError, match=r"tetrahedra are claimed by no body"):
        assign_regions(fem, {"a": lambda x: x[:, 2] < 0.5 * MM, "b": lambda x: x[:, 2] > 1.5 * MM})
    with pytest.raises(ValueError, match=r"at most one body may be None"):
        assign_regions(fem, {"a": None, "b": None})
    with pytest.raises(ValueError, match=r"bodies \['c'\] claim no tetrahedron"):
        assign_regions(fem, {"c": lambda x: x[:, 2] > 1.0, "d": None})


# ---- 2. conduction --------------------------------------------------------------------------------------

@pytest.mark.parametrize("mesh_order", [1, 2])
@pytest.mark.parametrize("order", [1, 2])
def test_two_bars_series_resistance_and_jump_exact(meshes, mesh_order, order):
    """The field is piecewise linear in z with a jump at the joint: P1 and P2 hold it exactly, so R is the series
    law and the jump I r_c / A, to solver round-off."""
    fem = meshes[f"bars{mesh_order}"]
    for r_c in (0.0, 1e-9, 1e-8):
        res = solve_conduction(fem, bars(r_c), ENDS_V, order=order)
        assert res.resistance_ohm == pytest.approx(series_R(r_c), rel=1e-9)  # measured <= 1e-13
        I = res.electrode_current_A["top"]
        assert res.electrode_current_A["bottom"] == pytest.approx(-I, rel=1e-12)
        # the current flows from the steel (1 V) into the copper: V_copper - V_steel = -I r_c / A
        assert res.jump_V("copper", "steel") == pytest.approx(-I * r_c / AREA, rel=1e-9, abs=1e-14)
        assert res.jump_V("steel", "copper") == -res.jump_V("copper", "steel")
        assert res.interface_area_m2[("copper", "steel")] == pytest.approx(AREA, rel=1e-12)
        assert res.contact_power_W[("copper", "steel")] == pytest.approx(I * I * r_c / AREA, rel=1e-9, abs=1e-14)
        assert res.power_W == pytest.approx(I * I * series_R(r_c), rel=1e-9)
        _, V = res.line([0.5 * MM, 0.5 * MM, 0.0], [0.5 * MM, 0.5 * MM, 0.9 * A_Z], 5)  # in the copper: linear
        assert np.allclose(V, I * RHO1 * np.linspace(0, 0.9 * A_Z, 5) / AREA, rtol=1e-9, atol=1e-14)


def test_contact_resistance_continuous_at_zero_and_near_open(meshes):
    fem = meshes["bars1"]
    R0 = solve_conduction(fem, bars(0.0), ENDS_V).resistance_ohm
    R12 = solve_conduction(fem, bars(1e-12), ENDS_V).resistance_ohm
    # r_c -> 0: R(r_c) - R(0) = r_c / A (here 1e-6 ohm on 7.5e-4); measured 7e-13 relative to R
    assert (R12 - R0) == pytest.approx(1e-12 / AREA, rel=1e-6)
    assert R12 == pytest.approx(R0, rel=2e-3)
    assert R0 == pytest.approx(series_R(0.0), rel=1e-12)
    # nearly open (r_c / A = 1000 ohm, 1.3e6 times the bars): still converges, R right (measured 1.8e-9)
    res = solve_conduction(fem, bars(1e-3), ENDS_V)
    assert res.resistance_ohm == pytest.approx(series_R(1e-3), rel=1e-7)
    assert res.jump_V("steel", "copper") == pytest.approx(1.0, rel=1e-5)


def test_conductivity_contrast_1e6(meshes):
    fem = meshes["bars2"]
    soft = Material("soft", rho_e=RHO1 * 1e6)
    for r_c in (0.0, 1e-8):
        res = solve_conduction(fem, bars(r_c, m2=soft), ENDS_V, order=2)
        assert res.resistance_ohm == pytest.approx(series_R(r_c, RHO1, RHO1 * 1e6), rel=1e-9)
        res = solve_conduction(fem, bars(r_c, m1=soft), ENDS_V, order=2)
        assert res.resistance_ohm == pytest.approx(series_R(r_c, RHO1 * 1e6, RHO2), rel=1e-9)


def test_current_driven_bars(meshes):
    res = solve_conduction(meshes["bars1"], bars(1e-8), {"bottom": ("bottom", 0.0)}, currents={"top": ("top", 5.0)})
    assert res.potentials["top"] == pytest.approx(5.0 * series_R(1e-8), rel=1e-9)
    assert res.jump_V("copper", "steel") == pytest.approx(-5.0 * 1e-8 / AREA, rel=1e-9)


def test_tubes_curved_interface_with_contact(tmp_path):
    """Two coaxial tubes with a contact on the cylinder between them (curved P2):
    R = (rho1 ln(R1/R0) + r_c / R1 + rho2 ln(R2/R1)) / (2 pi l); the interface area 2 pi R1 l."""
    fem = load_mesh(tubes_mesh(tmp_path / "tubes.msh"))
    r_c = 5e-10
    b = Bodies({"inner": COPPER, "outer": STEEL_304L}, {("inner", "outer"): Contact(r_c)})
    res = solve_conduction(fem, b, {"in": ("bore", 1.0), "out": ("outside", 0.0)}, order=2)
    exact = (RHO1 * np.log(R1 / R0) + r_c / R1 + RHO2 * np.log(R2 / R1)) / (2 * np.pi * LT)
    assert res.resistance_ohm == pytest.approx(exact, rel=1e-4)  # measured -1.6e-5 (3086 DOFs)
    assert res.interface_area_m2[("inner", "outer")] == pytest.approx(2 * np.pi * R1 * LT, rel=1e-5)  # -2.4e-6
    I = res.electrode_current_A["in"]
    assert res.jump_V("inner", "outer") == pytest.approx(I * r_c / (2 * np.pi * R1 * LT), rel=1e-5)  # 2.4e-6
    assert sum(res.electrode_current_A.values()) == pytest.approx(0.0, abs=1e-9 * abs(I))
    # the Joule power of the bulk (the heat load) plus the contact's is the electrical power, to round-off
    heat = solve_heat(res, Bodies({"inner": COPPER, "outer": STEEL_304L}, {("inner", "outer"): Contact(r_c)}),
                      fixed={"o": ("outside", T0)})
    assert heat.joule_J == pytest.approx(res.power_W, rel=1e-10)
    assert heat.contact_heat_W == pytest.approx(res.contact_power_W[("inner", "outer")], rel=1e-12)
    assert abs(heat.energy_imbalance) < 1e-10


# ---- 3. heat --------------------------------------------------------------------------------------------

HEAT_CASES = [(1e-8, 1e5), (1e-8, math.inf), (0.0, 2e4)]  # (r_c [ohm m^2], h_c [W/(m^2 K)])
I_BARS = 20.0  # [A]
HELD = {"bottom": ("bottom", T0), "top": ("top", T0)}


@pytest.mark.parametrize("mesh_order", [1, 2])
@pytest.mark.parametrize("r_c, h_c", HEAT_CASES)
def test_two_bars_steady_temperature_exact(meshes, mesh_order, r_c, h_c):
    """Ends held at T0, current I: the temperature is piecewise quadratic in z with a jump at the joint, which P2
    holds exactly: the jump, the maximum and the profile to round-off; the energy balance closes."""
    fem = meshes[f"bars{mesh_order}"]
    b = bars(r_c, h_c)
    cond = solve_conduction(fem, b, {"bottom": ("bottom", 0.0)}, currents={"top": ("top", I_BARS)}, order=2)
    heat = solve_heat(cond, b, fixed=HELD, T0_K=T0)
    T, jump, t_max, where = bars_temperature(I_BARS, r_c, h_c)
    assert heat.jump_K("copper", "steel") == pytest.approx(jump, rel=1e-9, abs=1e-9)  # measured <= 4e-13 relative
    assert heat.jump_K("steel", "copper") == -heat.jump_K("copper", "steel")
    if where is None:  # on a trace of the joint: a node
        assert heat.rise_K.max() == pytest.approx(t_max, rel=1e-9)
    else:  # inside a bar: the field there, and no node above it
        assert heat.probe([[0.3 * MM, 0.6 * MM, where]])[0] == pytest.approx(t_max, rel=1e-9)
        assert heat.rise_K.max() <= t_max * (1 + 1e-9)
    z = np.r_[np.linspace(0.05, 0.95, 7) * A_Z, A_Z + np.linspace(0.05, 0.95, 7) * (L_Z - A_Z)]
    got = heat.probe(np.c_[np.full_like(z, 0.7 * MM), np.full_like(z, 0.2 * MM), z])
    np.testing.assert_allclose(got, T(z), rtol=1e-9, atol=1e-9 * t_max)
    assert heat.contact_heat_W == pytest.approx(I_BARS ** 2 * r_c / AREA, rel=1e-9, abs=1e-12)
    assert heat.joule_J == pytest.approx(I_BARS ** 2 * series_R(r_c), rel=1e-9)
    assert abs(heat.energy_imbalance) < 1e-12  # measured <= 3e-15
    assert heat.steady and heat.stored_J == 0.0


@pytest.mark.parametrize("scheme", ["backward-euler", "crank-nicolson"])
@pytest.mark.parametrize("r_c, h_c", HEAT_CASES)
def test_two_bars_transient_energy_balance(meshes, scheme, r_c, h_c):
    fem = meshes["bars2"]
    b = bars(r_c, h_c)
    cond = solve_conduction(fem, b, {"bottom": ("bottom", 0.0)}, currents={"top": ("top", I_BARS)}, order=2)
    heat = solve_heat(cond, b, t_end_s=0.05, dt_s=5e-3, scheme=scheme, fixed={"b": ("bottom", 300.0)},
                      convection={"t": ("top", 1e4, 280.0)}, T0_K=T0)
    assert heat.joule_J == pytest.approx(I_BARS ** 2 * series_R(r_c) * 0.05, rel=1e-9)
    assert abs(heat.energy_imbalance) < 1e-12  # stored + out = Joule (bulk + contact); measured <= 7e-14
    # adiabatic: all of it (the contact heat included) is stored
    adiabatic = solve_heat(cond, b, t_end_s=0.05, dt_s=5e-3, scheme=scheme, T0_K=T0)
    assert adiabatic.boundary_J == 0.0
    assert adiabatic.stored_J == pytest.approx(I_BARS ** 2 * series_R(r_c) * 0.05, rel=1e-10)


def test_contact_heat_released_half_to_each_side(meshes):
    """Adiabatic, with a film that carries (almost) nothing across (h_c = 1e-9): each bar stores its own bulk
    Joule heat plus half the contact heat, exactly on any mesh (the mass matrix of one side only couples that
    side's DOFs, and its conduction conserves)."""
    from skfem import Basis, Functional

    fem = meshes["bars2"]
    r_c, t = 1e-8, 2e-3
    b = bars(r_c, 1e-9)
    cond = solve_conduction(fem, b, {"bottom": ("bottom", 0.0)}, currents={"top": ("top", I_BARS)}, order=2)
    heat = solve_heat(cond, b, t_end_s=t, dt_s=1e-3, scheme="crank-nicolson", T0_K=T0)
    Q = I_BARS ** 2 * r_c / AREA  # [W]
    for name, m, length in (("copper", COPPER, A_Z), ("steel", STEEL_304L, L_Z - A_Z)):
        side = Basis(cond.fem.mesh, cond.basis.elem, elements=cond.fem.regions[name])
        stored = Functional(lambda w: w["T"]).assemble(side, T=side.interpolate(heat.rise_K)) * m.rho_c * m.c
        assert stored == pytest.approx((I_BARS ** 2 * m.rho_e * length / AREA + Q / 2) * t, rel=1e-9)


def test_thermal_contact_continuous_as_h_c_grows(meshes):
    """h_c -> inf: the jump falls as 1 / h_c and the field tends to the continuous one (h_c = inf, tied)."""
    fem = meshes["bars2"]
    cond = solve_conduction(fem, bars(1e-8, 1e5), {"bottom": ("bottom", 0.0)}, currents={"top": ("top", I_BARS)},
                            order=2)
    jumps = {h: solve_heat(cond, bars(1e-8, h), fixed=HELD) for h in (1e6, 1e12, math.inf)}
    for h in (1e6, 1e12):  # the closed form, to the conditioning of a film 1e10 stiffer than the bars' elements
        assert jumps[h].jump_K("copper", "steel") == pytest.approx(bars_temperature(I_BARS, 1e-8, h)[1], rel=1e-6)
    assert abs(jumps[1e12].jump_K("copper", "steel")) < 1e-5 * abs(jumps[1e6].jump_K("copper", "steel"))
    assert jumps[math.inf].jump_K("copper", "steel") == 0.0
    # the maximum differs by the jump's 2e-6 K on 10 K
    assert jumps[1e12].rise_K.max() == pytest.approx(jumps[math.inf].rise_K.max(), rel=1e-6)
    assert jumps[math.inf].rise_K.max() == pytest.approx(bars_temperature(I_BARS, 1e-8, math.inf)[2], rel=1e-9)


# ---- per-body materials without (and with) contacts on a curved interface ----------------------------------

PLATE_ELECTRODES = ("left", "right", "cap")  # cap: the insert's top face (on the one-body mesh, none)


def _conductances(fem, bodies):
    """G_ij: the current into electrode i with 1 V on j and 0 V on the others."""
    G = np.zeros((3, 3))
    for j, e in enumerate(PLATE_ELECTRODES):
        res = solve_conduction(fem, bodies, {f: (f, 1.0 if f == e else 0.0) for f in PLATE_ELECTRODES}, order=2)
        G[:, j] = [res.electrode_current_A[f] for f in PLATE_ELECTRODES]
    return G


@pytest.mark.parametrize("r_c", [0.0, 1e-9])
def test_plate_with_insert_reciprocity_conservation_linearity(meshes, r_c):
    fem = meshes["plate"]
    b = Bodies({"insert": COPPER, "plate": STEEL_304L}, {("insert", "plate"): Contact(r_c)})
    G = _conductances(fem, b)
    scale = np.abs(G).max()
    assert np.abs(G - G.T).max() < 1e-10 * scale  # reciprocity (a symmetric operator, the contact term included)
    assert np.abs(G.sum(axis=0)).max() < 1e-10 * scale  # conservation: the currents sum to zero
    pots = {"l": ("left", 0.3), "r": ("right", -1.2), "f": ("cap", 0.7)}
    res = solve_conduction(fem, b, pots, order=2)
    lin = G @ np.array([0.3, -1.2, 0.7])
    np.testing.assert_allclose([res.electrode_current_A[k] for k in "lrf"], lin, rtol=1e-9, atol=1e-10 * scale)
    shifted = solve_conduction(fem, b, {k: (f, v + 5.0) for k, (f, v) in pots.items()}, order=2)
    np.testing.assert_allclose([shifted.electrode_current_A[k] for k in "lrf"], lin, rtol=1e-8, atol=1e-9 * scale)
    # the heat load sums to the electrical power: bulk sigma |grad V|^2 plus the contact's [V]^2 / r_c
    heat = solve_heat(res, b, fixed={"l": ("left", T0)})
    assert heat.joule_J == pytest.approx(res.power_W, rel=1e-10)
    assert heat.contact_heat_W == pytest.approx(res.contact_power_W[("insert", "plate")], rel=1e-12)
    assert (heat.contact_heat_W > 0) == (r_c > 0)
    assert abs(heat.energy_imbalance) < 1e-10


def test_plate_bodies_of_one_material_equal_one_body(meshes):
    fem = meshes["plate"]
    one = solve_conduction(fem, STEEL_304L.rho_e, {"l": ("left", 1.0), "r": ("right", 0.0)}, order=2)
    same = solve_conduction(fem, Bodies({"insert": STEEL_304L, "plate": STEEL_304L}),
                            {"l": ("left", 1.0), "r": ("right", 0.0)}, order=2)
    assert same.resistance_ohm == pytest.approx(one.resistance_ohm, rel=1e-12)
    # a split interface with a vanishing contact resistance: the same, continuously
    tiny = solve_conduction(fem, Bodies({"insert": STEEL_304L, "plate": STEEL_304L},
                                        {("insert", "plate"): Contact(1e-16)}),
                            {"l": ("left", 1.0), "r": ("right", 0.0)}, order=2)
    assert tiny.resistance_ohm == pytest.approx(one.resistance_ohm, rel=1e-7)
    assert tiny.ndofs > one.ndofs  # the copies of the interface nodes


def test_plate_insert_by_predicate_is_a_staircase_of_the_fragmented_one(meshes):
    """The insert chosen by the tetrahedra's centroids on a one-body mesh: a staircase interface, close to the
    fragmented mesh's result; a copper insert lowers the steel plate's resistance."""
    fem = meshes["plate"]
    ends = {"l": ("left", 1.0), "r": ("right", 0.0)}
    frag = solve_conduction(fem, Bodies({"insert": COPPER, "plate": STEEL_304L}), ends, order=2).resistance_ohm
    whole = load_mesh(plate_mesh(meshes["dir"] / "plate-whole.msh", insert=False))
    assert set(whole.regions) == {"domain"}
    fem_p = assign_regions(whole, {"insert": _in_insert, "plate": None})
    pred = solve_conduction(fem_p, Bodies({"insert": COPPER, "plate": STEEL_304L}), ends, order=2).resistance_ohm
    steel = solve_conduction(whole, STEEL_304L.rho_e, ends, order=2).resistance_ohm
    assert frag < 0.9 * steel
    assert pred == pytest.approx(frag, rel=0.1)  # measured -5.7 % (h = 0.6 mm on a 1 mm radius)


# ---- 4. coupled -----------------------------------------------------------------------------------------

@pytest.mark.parametrize("r_c, h_c", HEAT_CASES)
def test_coupled_bodies_constant_equals_conduction_plus_heat(meshes, r_c, h_c):
    fem = meshes["bars2"]
    b = bars(r_c, h_c)
    kw = dict(t_end_s=0.02, dt_s=5e-3, fixed={"b": ("bottom", 300.0)}, convection={"t": ("top", 1e4, 280.0)})
    drive = ({"bottom": ("bottom", 0.0)}, {"top": ("top", I_BARS)})
    c = solve_coupled(fem, b, Drive(drive[0], drive[1]), stepping=Stepping(t_end_s=0.02, dt_s=5e-3),
                      boundary=Boundary(fixed=kw["fixed"], convection=kw["convection"]), order=2)
    cond = solve_conduction(fem, b, drive[0], currents=drive[1], order=2)
    h = solve_heat(cond, b, **kw)
    assert np.abs(c.rise_K - h.rise_K).max() < 1e-9 * np.abs(h.rise_K).max()
    assert c.jump_K("copper", "steel") == pytest.approx(h.jump_K("copper", "steel"), rel=1e-9, abs=1e-12)
    assert c.cond.jump_V("copper", "steel") == pytest.approx(-I_BARS * r_c / AREA, rel=1e-9, abs=1e-14)
    assert c.resistance_ohm[-1] == pytest.approx(series_R(r_c), rel=1e-9)
    assert abs(c.energy_imbalance) < 1e-12


def test_coupled_bodies_with_a_law_and_contacts(meshes):
    """Steel with rho_e(T) against copper, a contact on the joint: the resistance rises with the steel's
    temperature, the energy balance closes (the contact heat included), transient and steady."""
    fem = meshes["bars2"]
    b = bars(1e-8, 1e5, m2=STEEL_304L_RHO_T)
    drive = ({"bottom": ("bottom", 0.0)}, {"top": ("top", I_BARS)})
    c = solve_coupled(fem, b, Drive(drive[0], drive[1]), stepping=Stepping(t_end_s=0.05, dt_s=5e-3),
                      boundary=Boundary(fixed=HELD), order=2)
    assert abs(c.energy_imbalance) < 1e-10
    assert np.all(np.diff(c.resistance_ohm) > 0) and c.resistance_ohm[0] == pytest.approx(series_R(1e-8), rel=1e-9)
    steady = solve_coupled(fem, b, Drive(drive[0], drive[1]), boundary=Boundary(fixed=HELD), order=2)
    assert abs(steady.energy_imbalance) < 1e-10
    # hotter steel, higher resistance than at T0; the contact's share unchanged (r_c constant)
    assert steady.resistance_ohm[0] > series_R(1e-8)
    assert steady.cond.contact_power_W[("copper", "steel")] == pytest.approx(I_BARS ** 2 * 1e-8 / AREA, rel=1e-9)
    frozen = solve_heat(solve_conduction(fem, bars(1e-8, 1e5), drive[0], currents=drive[1], order=2),
                        bars(1e-8, 1e5), fixed=HELD)
    assert steady.jump_K("copper", "steel") != pytest.approx(frozen.jump_K("copper", "steel"), rel=1e-6)


# ---- bad input ------------------------------------------------------------------------------------------

def test_bodies_and_regions_must_match(meshes):
    fem = meshes["bars1"]
    brass = Material("brass", rho_e=7e-8)
    with pytest.raises(ValueError, match=r"body 'brass' has no region in the mesh \(its regions: copper, steel\)"):
        solve_conduction(fem, Bodies({"copper": COPPER, "steel": STEEL_304L, "brass": brass}), ENDS_V)
    with pytest.raises(ValueError, match=r"region 'steel' of the mesh has no material"):
        solve_conduction(fem, Bodies({"copper": COPPER}), ENDS_V)
    with pytest.raises(ValueError, match=r"rho_e depends on temperature.*solve_coupled"):
        solve_conduction(fem, bars(m2=STEEL_304L_RHO_T), ENDS_V)


def test_heat_refuses_other_bodies(meshes):
    fem = meshes["bars1"]
    cond = solve_conduction(fem, bars(1e-8), ENDS_V)
    other = Bodies({"a": COPPER, "b": STEEL_304L})
    with pytest.raises(ValueError, match=r"the bodies \(a, b\) are not those of the conduction \(copper, steel\)"):
        solve_heat(cond, other, fixed=HELD)
    with pytest.raises(ValueError, match=r"conduction was solved with one resistivity"):
        solve_heat(solve_conduction(fem, RHO2, ENDS_V), bars(), fixed=HELD)
    perfect = solve_conduction(fem, bars(), ENDS_V)  # not split: no thermal contact possible there
    with pytest.raises(ValueError, match=r"its mesh is not split there"):
        solve_heat(perfect, bars(0.0, 1e4), fixed=HELD)
    with pytest.raises(ValueError, match=r"jump_V: this conduction has no bodies"):
        solve_conduction(fem, RHO2, ENDS_V).jump_V("copper", "steel")
    with pytest.raises(ValueError, match=r"share no interface"):
        cond.jump_V("copper", "brass")


THREE = {"a": (0, 0, 0, MM, MM, MM), "b": (MM, 0, 0, MM, MM, MM), "c": (0, 0, MM, 2 * MM, MM, MM)}
THREE_FACES = {"left": lambda c, b: abs(c[0]) < 1e-9 and c[2] < MM, "right": lambda c, b: abs(c[0] - 2 * MM) < 1e-9
               and c[2] < MM, "top": lambda c, b: abs(c[2] - 2 * MM) < 1e-9}


def test_three_bodies_meeting_along_a_line(tmp_path):
    fem = load_mesh(boxes_mesh(tmp_path / "three.msh", THREE, THREE_FACES))
    mats = {"a": COPPER, "b": STEEL_304L, "c": COPPER}
    pots = {"l": ("left", 1.0), "r": ("right", 0.0)}
    with pytest.raises(ValueError, match=r"contacts meeting along a line are not supported by the FEM reference"):
        solve_conduction(fem, Bodies(mats, {("a", "b"): Contact(1e-8), ("a", "c"): Contact(1e-8)}), pots)
    # one imperfect joint meeting perfect ones along the line: its nodes there are tied; r_c -> 0 is continuous
    perfect = solve_conduction(fem, Bodies(mats), pots)
    tiny = solve_conduction(fem, Bodies(mats, {("a", "b"): Contact(1e-18)}), pots)
    assert tiny.resistance_ohm == pytest.approx(perfect.resistance_ohm, rel=1e-7)
    res = solve_conduction(fem, Bodies(mats, {("a", "b"): Contact(1e-8, 1e5)}), pots)
    assert sum(res.electrode_current_A.values()) == pytest.approx(0.0, abs=1e-10 * res.electrode_current_A["l"])
    assert res.resistance_ohm > perfect.resistance_ohm
    heat = solve_heat(res, Bodies(mats, {("a", "b"): Contact(1e-8, 1e5)}), fixed={"t": ("top", T0)})
    assert abs(heat.energy_imbalance) < 1e-10


def test_contact_between_bodies_that_do_not_touch(tmp_path):
    stack = {"a": (0, 0, 0, MM, MM, MM), "b": (0, 0, MM, MM, MM, MM), "c": (0, 0, 2 * MM, MM, MM, MM)}
    fem = load_mesh(boxes_mesh(tmp_path / "stack.msh", stack, {"bottom": lambda c, b: abs(c[2]) < 1e-9}))
    with pytest.raises(ValueError, match=r"contact \('a', 'c'\) joins bodies that share no facet"):
        solve_conduction(fem, Bodies({"a": COPPER, "b": COPPER, "c": COPPER}, {("a", "c"): Contact(1e-8)}),
                         {"b": ("bottom", 0.0)})


def test_bodies_not_fragmented_refused(tmp_path):
    fem = load_mesh(bars_mesh(tmp_path / "loose.msh", 1, fragment=False))
    with pytest.raises(ValueError, match=r"coincident nodes.*gmsh.model.occ.fragment"):
        solve_conduction(fem, bars(1e-8), ENDS_V)


def test_field_of_a_split_mesh_reloads(meshes, tmp_path):
    from fem_reference import load_field, point_values

    path = bars_mesh(tmp_path / "bars.msh", 2)
    res = solve_conduction(path, bars(1e-8), ENDS_V, order=2)
    fem, basis = load_field(path, 2, bodies=bars(1e-8))
    assert basis.N == res.ndofs
    x = [[0.5 * MM, 0.5 * MM, 0.3 * MM], [0.2 * MM, 0.7 * MM, 1.7 * MM]]
    np.testing.assert_allclose(point_values(basis, res.potential_V, x), res.probe(x), rtol=1e-12)


def test_heat_bodies_matched_by_name(meshes):
    """The same bodies listed in another order: the properties follow the names, not the order."""
    fem = meshes["bars2"]
    cond = solve_conduction(fem, bars(1e-8, 1e5), ENDS_V, order=2)
    a = solve_heat(cond, bars(1e-8, 1e5), fixed=HELD)
    swapped = Bodies({"steel": STEEL_304L, "copper": COPPER}, {("steel", "copper"): Contact(1e-8, 1e5)})
    b = solve_heat(cond, swapped, fixed=HELD)
    np.testing.assert_allclose(b.rise_K, a.rise_K, rtol=1e-12, atol=1e-12 * a.rise_K.max())
