"""geometry: one solid definition gives a consistent DEM container and gmsh mesh."""

import sys
from pathlib import Path

import meshio
import numpy as np
import pytest

from geometry import MM, SOLIDS, coax, from_occ, notch, plate, rod, surface_triangulation


def _read(path):
    return meshio.read(path, file_format="gmsh")


ANALYTIC_VOLUME_M3 = {
    "rod": np.pi * (1 * MM) ** 2 * 5 * MM,
    "plate": (22 * 22 * 5 - np.pi * 3**2 * 5) * MM**3,
    "notch": (7 - 2 * 0.5 * 0.25) * MM**3,
    "coax": np.pi * (2**2 - 1**2) * MM**3,
    "bus-bar": 2 * 2 * (10 + 2 * 6) * MM**3,
    "ring": np.pi**2 * 3 * 1**2 / 2 * MM**3,
    "contact-bars": np.pi * 2.5**2 * 20 * MM**3,
    "two-metal-plate": 22 * 22 * 5 * MM**3,
}
#: the mesh sizes of the physical-group test
MESH_H = {"rod": 0.5, "plate": 2.0, "notch": 0.25, "coax": 0.5, "bus-bar": 1.0, "ring": 0.5, "contact-bars": 2.0,
          "two-metal-plate": 3.0}
#: a curved CAD surface is faceted in its container: its volume is short by the triangulation's error
CONTAINER_RTOL = {"ring": 5e-3}


@pytest.mark.parametrize("name", sorted(SOLIDS))
def test_volume_container_occ_analytic(name):
    s = SOLIDS[name]()
    assert s.volume == pytest.approx(ANALYTIC_VOLUME_M3[name], rel=1e-9)
    c = s.container()
    assert c.volume == pytest.approx(ANALYTIC_VOLUME_M3[name], rel=CONTAINER_RTOL.get(name, 1e-9))
    if hasattr(c, "geometric_error"):
        assert c.geometric_error()["volume"] == pytest.approx(c.volume / s.volume - 1, abs=1e-15)


@pytest.mark.parametrize("name", sorted(SOLIDS))
def test_probes_inside_or_on_boundary(name):
    s = SOLIDS[name]()
    x = np.array(list(s.probes.values()))
    assert np.all(s.container().sdf(x) <= 1e-12)


def test_sdf_sign_and_value():
    p = plate().container()
    x = np.array([[11, 4, 2.5], [11, 11, 2.5], [11, 7.5, 2.5], [-1, 4, 2.5]]) * MM
    d = p.sdf(x)
    assert d[0] == pytest.approx(-2.5 * MM)  # nearest: the top/bottom faces, 2.5 mm away
    assert d[1] > 0 and d[3] > 0  # in the hole, outside the plate
    assert d[2] == pytest.approx(-0.5 * MM)  # 0.5 mm from the hole
    n = notch().container()
    assert n.sdf(np.array([[3.5, 0.1, 0.5]]) * MM)[0] > 0  # inside a notch: not material
    assert n.sdf(np.array([[3.5, 0.5, 0.5]]) * MM)[0] == pytest.approx(-0.25 * MM)
    c = coax().container()
    assert c.sdf(np.array([[0.5 * MM, 0, 0.5 * MM]]))[0] > 0


@pytest.mark.parametrize("name", sorted(SOLIDS))
def test_sdf_gradient_is_the_derivative_of_the_sdf(name):
    """Every container's exact gradient (the packing's wall force direction) is a unit vector and the central
    difference of its signed distance (h = 1e-9 of the solid's size), at random points in and around it, away
    from the ridges where the nearest feature changes (|g - fd| > 1e-3 there: allowed on < 1 % of points)."""
    c = SOLIDS[name]().container()
    lo, hi = c.bounds
    size = float(np.max(hi - lo))
    x = lo - 0.1 * size + (hi - lo + 0.2 * size) * np.random.default_rng(0).random((4000, 3))
    g = c.sdf_gradient(x)
    h = 1e-9 * size
    fd = np.stack([(c.sdf(x + h * e) - c.sdf(x - h * e)) / (2 * h) for e in np.eye(3)], axis=1)
    np.testing.assert_allclose(np.linalg.norm(g, axis=1), 1.0, atol=1e-12)
    off = np.linalg.norm(g - fd, axis=1)
    assert np.mean(off > 1e-3) < 0.01 and np.median(off) < 1e-5, (np.mean(off > 1e-3), np.median(off))


def test_face_distance():
    p = plate().container()
    x = np.array([[11, 4, 2.5]]) * MM
    assert p.face_distance("ground", x)[0] == pytest.approx(4 * MM)
    assert p.face_distance("source", x)[0] == pytest.approx(4 * MM)  # |11 - 4| - 3
    r = rod().container()
    assert r.face_distance("top", np.array([[0, 0, 1 * MM]]))[0] == pytest.approx(4 * MM)
    n = notch().container()
    assert n.face_distance("right", np.array([[6.5, 0.5, 0.5]]) * MM)[0] == pytest.approx(0.5 * MM)


@pytest.mark.parametrize("name", sorted(SOLIDS))
@pytest.mark.parametrize("order", [1, 2])
def test_mesh_physical_groups(name, order, tmp_path):
    s = SOLIDS[name]()
    h = MESH_H[name] * MM
    m = _read(s.mesh(h, order=order, path=tmp_path / f"{name}.msh"))
    assert set(m.field_data) == {*(s.bodies or ("domain",)), *s.faces}
    vol, tri = ("tetra", "triangle") if order == 1 else ("tetra10", "triangle6")
    assert vol in m.cells_dict and tri in m.cells_dict
    # every named face's triangles lie on that face of the container
    c = s.container()
    tags = m.cell_data_dict["gmsh:physical"][tri]
    for face in s.faces:
        nodes = m.cells_dict[tri][tags == m.field_data[face][0]]
        assert len(nodes) > 0
        # (a faceted container's face lies within the triangulation's sagitta of the CAD face)
        tol = 1e-9 if name not in CONTAINER_RTOL else 0.05 * MM
        assert np.max(c.face_distance(face, m.points[nodes.ravel()])) < tol
    # mesh in metres, within the container's bounds
    lo, hi = c.bounds
    assert np.all(m.points >= lo - 1e-9) and np.all(m.points <= hi + 1e-9)


def test_curved_second_order_nodes_on_cylinder(tmp_path):
    m = _read(rod().mesh(0.5 * MM, order=2, path=tmp_path / "rod.msh"))
    tags = m.cell_data_dict["gmsh:physical"]["triangle6"]
    side = m.cells_dict["triangle6"][tags == m.field_data["side"][0]]
    r = np.hypot(*m.points[side.ravel(), :2].T)
    assert np.allclose(r, 1 * MM, rtol=1e-9)  # mid-edge nodes too: curved, not faceted


def test_grading_refines_near_reentrant_edges(tmp_path):
    s = notch()
    assert len(s.reentrant_edges) == 4
    n0 = len(_read(s.mesh(0.25 * MM, path=tmp_path / "a.msh")).cells_dict["tetra"])
    n1 = len(_read(s.mesh(0.25 * MM, path=tmp_path / "b.msh",
                                grading={"h_min": 0.03 * MM, "dist_max": 0.3 * MM})).cells_dict["tetra"])
    assert n1 > 2 * n0


def test_surface_triangulation_closed_and_outward():
    v, t, labels, names, areas = surface_triangulation(notch(), 0.25 * MM)
    assert areas == pytest.approx({"left": 1 * MM**2, "right": 1 * MM**2}, rel=1e-9)
    a, b, c = v[t[:, 0]], v[t[:, 1]], v[t[:, 2]]
    assert np.einsum("ij,ij->i", a, np.cross(b, c)).sum() / 6 == pytest.approx(6.75 * MM**3, rel=1e-9)
    edges = np.sort(np.concatenate([t[:, [0, 1]], t[:, [1, 2]], t[:, [2, 0]]]), axis=1)
    _, count = np.unique(edges, axis=0, return_counts=True)
    assert np.all(count == 2)  # closed, manifold
    assert set(names.values()) == {"left", "right", "free"} and set(np.unique(labels)) == set(names)


def test_from_occ_and_errors():
    import gmsh

    s = from_occ("cube", lambda: gmsh.model.occ.addBox(0, 0, 0, 1e-3, 1e-3, 1e-3),
                 faces={"bottom": lambda x: abs(x[2]) < 1e-9})
    assert s.volume_m3 == pytest.approx(1e-9)
    c = s.container(h=0.5e-3)  # a dem.containers.TriangleMesh from the surface triangulation
    assert c.volume == pytest.approx(1e-9, rel=1e-12)
    assert c.sdf(np.array([[0.5e-3, 0.5e-3, 0.25e-3]]))[0] == pytest.approx(-0.25e-3)
    assert "bottom" in c.face_names
    with pytest.raises(ValueError, match="select no surface"):
        from_occ("cube", lambda: gmsh.model.occ.addBox(0, 0, 0, 1e-3, 1e-3, 1e-3),
                 faces={"nowhere": lambda x: False}).mesh(1e-3)
    with pytest.raises(ValueError, match=r"h must be a finite number > 0 \[m\], got 0.0"):
        rod().mesh(0.0)
    with pytest.raises(ValueError, match=r"h must be a finite number > 0 \[m\], got '1e-3'"):
        rod().mesh("1e-3")


# -- solids of several bodies ----------------------------------------------------------------------------------
def test_bodies_constructive(tmp_path):
    """A constructive solid's bodies: one physical volume each, conformal on the interface (the nodes there are
    shared: both bodies' tetrahedra use them), the volumes adding up to the solid's, the interface's CAD area."""
    from geometry import contact_bars, two_metal_plate

    s = contact_bars()
    assert s.interfaces() == {("copper", "steel"): pytest.approx(np.pi * (2.5 * MM) ** 2, rel=1e-12)}
    assert two_metal_plate().interfaces() == {("insert", "plate"): pytest.approx(2 * np.pi * 5 * MM * 5 * MM,
                                                                                 rel=1e-9)}
    m = _read(s.mesh(2 * MM, order=1, path=tmp_path / "bars.msh"))
    tags = m.cell_data_dict["gmsh:physical"]["tetra"]
    tets = {b: m.cells_dict["tetra"][tags == m.field_data[b][0]] for b in ("copper", "steel")}
    centroid = {b: m.points[t].mean(axis=1) for b, t in tets.items()}
    assert np.all(centroid["copper"][:, 2] < 10 * MM) and np.all(centroid["steel"][:, 2] > 10 * MM)
    shared = np.intersect1d(tets["copper"], tets["steel"])
    assert len(shared) > 3 and np.allclose(m.points[shared, 2], 10 * MM, atol=1e-12)


def test_bodies_occ_volumes(tmp_path):
    """A CAD model's volumes as bodies: by tag, the rest by None; each body's DEM region is the closed surface of
    its own volumes."""
    import gmsh

    def two_boxes():
        gmsh.model.occ.addBox(0, 0, 0, MM, MM, MM)
        gmsh.model.occ.addBox(MM, 0, 0, MM, MM, MM)

    faces = {"left": lambda p: abs(p[0]) < 1e-9, "right": lambda p: abs(p[0] - 2 * MM) < 1e-9}
    s = from_occ("boxes", two_boxes, faces, bodies={"a": 1, "b": None})
    assert [v["tag"] for v in s.volumes()] == [1, 2]
    assert s.interfaces() == {("a", "b"): pytest.approx(MM**2, rel=1e-12)}
    r = s.regions()
    assert r["a"].volume == pytest.approx(MM**3, rel=1e-12) and r["b"].volume == pytest.approx(MM**3, rel=1e-12)
    assert r["a"].sdf(np.array([[0.5 * MM, 0.5 * MM, 0.5 * MM]]))[0] < 0 < r["a"].sdf(np.array([[1.5 * MM, 0.5 * MM,
                                                                                                  0.5 * MM]]))[0]
    assert s.container().volume == pytest.approx(2 * MM**3, rel=1e-12)  # the outer surface only
    m = _read(s.mesh(0.5 * MM, path=tmp_path / "boxes.msh"))
    assert set(m.field_data) == {"a", "b", "left", "right"}


@pytest.mark.parametrize("bodies, match", [
    ({"a": 1, "b": 1}, "claimed by bodies 'a' and 'b'"),
    ({"a": 1}, "two or more bodies"),
    ({"a": 1, "b": None, "c": None}, "at most one may be"),
    ({"a": 5, "b": None}, "names volume 5"),
    ({"a": 1, "b": "two"}, "must be CAD volume tag"),
])
def test_bad_occ_bodies_refused(bodies, match):
    import gmsh

    def two_boxes():
        gmsh.model.occ.addBox(0, 0, 0, MM, MM, MM)
        gmsh.model.occ.addBox(MM, 0, 0, MM, MM, MM)

    with pytest.raises(ValueError, match=match):
        from_occ("boxes", two_boxes, {}, bodies=bodies).mesh(MM)


def test_bad_constructive_bodies_refused():
    from dem.containers import Box
    from geometry import Solid

    base = Box([0, 0, 0], [MM, MM, MM])
    with pytest.raises(ValueError, match="overlap"):
        Solid("x", base=base, bodies={"a": Box([0, 0, 0], [0.5 * MM, MM, MM]),
                                      "b": Box([0.4 * MM, 0, 0], [MM, MM, MM])}).mesh(0.5 * MM)
    with pytest.raises(ValueError, match="left without a material"):
        Solid("x", base=base, bodies={"a": Box([0, 0, 0], [0.5 * MM, MM, MM]),
                                      "b": Box([0.6 * MM, 0, 0], [MM, MM, MM])}).mesh(0.5 * MM)
    with pytest.raises(ValueError, match="do not meet the solid"):
        Solid("x", base=base, bodies={"a": Box([2 * MM, 0, 0], [3 * MM, MM, MM]), "b": None}).mesh(0.5 * MM)


def test_face_selector_numbers_are_refused_by_name():
    from geometry import Select, Shape, Solid

    with pytest.raises(ValueError, match=r"z_m must be a finite number \[m\], got '0'"):
        Select(z_m="0")
    with pytest.raises(ValueError, match=r"tol_m must be a finite number > 0 \[m\], got 0.0"):
        Select(z_m=0.0, tol_m=0.0)
    with pytest.raises(ValueError, match=r"volume_m3 must be a finite number > 0 \[m\^3\], got True"):
        Solid("cube", base=rod().base, volume_m3=True)
    assert Select(z_m=np.float32(1.0)).z_m == 1.0
    with pytest.raises(ValueError, match=r"sphere.radius_m must be a finite number > 0 \[m\], got '1'"):
        Shape("sphere", {"centre_m": [0, 0, 0], "radius_m": "1"})
    with pytest.raises(ValueError, match=r"torus.angle_rad must be a finite number > 0 \[rad\], got 0"):
        Shape("torus", {"centre_m": [0, 0, 0], "major_radius_m": 2.0, "minor_radius_m": 1.0, "angle_rad": 0})


@pytest.mark.skipif(not sys.platform.startswith("linux"), reason="reads /proc/self/status")
def test_a_gmsh_session_leaves_sigpipe_ignored():
    """gmsh's initialize resets SIGPIPE to its default (die); after our session it is ignored again, so that a
    write to a dead worker's pipe raises instead of killing the process without a word."""
    import signal
    import subprocess

    code = (
        "import gmsh\n"
        "from geometry import rod\n"
        "def ignored():\n"
        "    mask = next(l for l in open('/proc/self/status') if l.startswith('SigIgn')).split()[1]\n"
        "    return bool(int(mask, 16) >> 12 & 1)\n"
        "assert ignored()\n"
        "rod(1e-3, 5e-3).mesh(1e-3)\n"
        "print(ignored())\n"
    )
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=300,
                         cwd=str(Path(__file__).resolve().parents[1]))
    assert out.returncode == 0, out.stderr[-2000:]
    assert out.stdout.strip().splitlines()[-1] == "True"
    assert signal.SIGPIPE == 13  # the bit read above
