"""dem.surface: closed triangulated surfaces as containers: their checks, orientation, exact distances and wall
lists; CAD parts through geometry (surface tags, the geometric error of a curved surface, unit warnings)."""

import igl
import numpy as np
import pytest

import dem
from dem.surface import LocalSurface, SphereGrid, TriangleMesh, orient_outward, triangles_near
from fem_reference import fit_order
from geometry import Solid, bus_bar, ring

MM = 1e-3
LO, HI = np.zeros(3), np.array([4 * MM, 1 * MM, 1 * MM])


def brute(mesh, x):
    """The signed distance by the wall-list kernel with every triangle a candidate (no tree at all)."""
    start = np.arange(len(x) + 1) * len(mesh.t)
    every = LocalSurface(mesh, start, np.tile(np.arange(len(mesh.t)), len(x)))
    return every(x)


def test_distances_are_exact(cube_mesh):
    """On the box's surface the distance is the Box's own, exactly; on a dented (non-convex) box libigl's tree
    and a search over every triangle agree to round-off, and the sign agrees with the winding number."""
    rng = np.random.default_rng(0)
    x = LO + (HI - LO) * rng.uniform(-0.3, 1.3, (2000, 3))
    box = cube_mesh(LO, HI)
    np.testing.assert_allclose(box.sdf(x), dem.Box(LO, HI).sdf(x), rtol=0, atol=1e-18)
    dented = cube_mesh(LO, HI, dent=0.4 * MM)
    s, g = dented._signed(x)
    sb, gb = brute(dented, x)
    np.testing.assert_allclose(s, sb, rtol=0, atol=1e-18)
    np.testing.assert_allclose(np.linalg.norm(g, axis=1), 1.0, rtol=1e-12)
    w = np.asarray(igl.winding_number(dented.v, dented.t, x)).ravel()
    far = np.abs(s) > 1e-9 * MM
    np.testing.assert_array_equal((s < 0)[far], (w > 0.5)[far])


@pytest.mark.parametrize("spread", [0.0, 1.0, 30.0])
def test_the_spheres_near_a_ball_are_every_one_that_meets_it(spread):
    """triangles_near's grid against the test over every sphere: the same lists, sorted; radii from none to
    30x the spheres' own, points inside, outside and far from them, spheres of equal and of spread sizes."""
    rng = np.random.default_rng(int(spread))
    centre = rng.uniform(-1, 1, (3000, 3)) * [4, 1, 2]
    reach = 0.05 * (1 + spread * rng.random(3000)) if spread else np.full(3000, 0.05)
    points = np.concatenate([rng.uniform(-6, 6, (800, 3)), centre[:200], [[50.0, 0, 0]]])
    radius = np.concatenate([rng.uniform(0, 1.5, 800), np.zeros(100), np.full(101, 0.3)])
    ptr, cand = triangles_near(SphereGrid(centre, reach), points, radius)
    assert ptr[0] == 0 and len(cand) == ptr[-1] > 1000
    for i in range(len(points)):
        every = np.nonzero(np.linalg.norm(centre - points[i], axis=1) <= radius[i] + reach)[0]
        np.testing.assert_array_equal(cand[ptr[i]:ptr[i + 1]], every)


@pytest.mark.parametrize("name", ["dented box", "ring"])
def test_a_wall_list_answers_as_every_triangle_within_its_reach(cube_mesh, name):
    """A wall list made at ``x0`` gives, at any point within ``skin`` of ``x0``, the distance and gradient of
    the search over every triangle, to the last bit (the closest triangle, and the first of equally close
    ones, is always among its candidates), on a non-convex box and a curved CAD part."""
    mesh = cube_mesh(LO, HI, dent=0.4 * MM) if name == "dented box" else ring().container(0.2 * MM)
    rng = np.random.default_rng(5)
    lo, hi = mesh.bounds
    x0 = lo + (hi - lo) * rng.uniform(-0.1, 1.1, (3000, 3))
    skin = 0.05 * float(np.min(hi - lo))
    wall = mesh.near(x0, skin)
    if len(mesh.t) > 1000:  # a few candidates each, not every triangle
        assert len(wall.cand) < 0.05 * len(x0) * len(mesh.t)
    step = rng.normal(size=x0.shape)
    for reach in (0.0, 0.5, 1.0):  # up to skin from x0
        x = x0 + reach * skin * step / np.linalg.norm(step, axis=1, keepdims=True)
        s, g = wall(x)
        sb, gb = brute(mesh, x)
        np.testing.assert_array_equal(s, sb)
        np.testing.assert_array_equal(g, gb)


@pytest.mark.parametrize("name", ["dented box", "ring"])
def test_a_contact_wall_list_is_exact_for_every_sphere_that_touches(cube_mesh, name):
    """A wall list for spheres (``radius``) lists fewer triangles, and at any point within ``skin`` of ``x0``
    it gives every sphere that touches or crosses the wall the distance and gradient of the search over every
    triangle, to the last bit, and every other a signed distance at most ``-radius`` (so no wall force)."""
    mesh = cube_mesh(LO, HI, dent=0.4 * MM) if name == "dented box" else ring().container(0.2 * MM)
    rng = np.random.default_rng(7)
    lo, hi = mesh.bounds
    x0 = lo + (hi - lo) * rng.uniform(-0.05, 1.05, (4000, 3))
    skin = 0.05 * float(np.min(hi - lo))
    radius = skin * rng.uniform(0.5, 3.0, len(x0))
    d0 = mesh.sdf(x0)
    keep = d0 + radius > -1.5 * skin  # the packing lists the spheres that can reach the wall
    x0, radius, d0 = x0[keep], radius[keep], d0[keep]
    wall, plain = mesh.near(x0, skin, d0, radius=radius), mesh.near(x0, skin, d0)
    assert len(wall.cand) < len(plain.cand)
    step = rng.normal(size=x0.shape)
    touched = 0
    for reach in (0.0, 0.5, 1.0):
        x = x0 + reach * skin * step / np.linalg.norm(step, axis=1, keepdims=True)
        s, g = wall(x)
        sb, gb = brute(mesh, x)
        touch = sb > -radius
        touched += int(touch.sum())
        np.testing.assert_array_equal(s[touch], sb[touch])
        np.testing.assert_array_equal(g[touch], gb[touch])
        assert np.all(s[~touch] <= -radius[~touch])
    assert 100 < touched < 3 * len(x0) - 100  # both kinds were tried


def test_distance_within_a_known_bound_is_the_exact_distance(cube_mesh):
    """``sdf_within``: the exact distance where the bound holds, the same bits as the search over every
    triangle; with ``deeper=True`` a point inside deeper than its bound gets ``-bound`` (an upper bound); a
    bound that does not hold without ``deeper`` is refused."""
    mesh = ring().container(0.2 * MM)
    rng = np.random.default_rng(3)
    lo, hi = mesh.bounds
    x = lo + (hi - lo) * rng.uniform(-0.1, 1.1, (3000, 3))
    exact = brute(mesh, x)[0]
    np.testing.assert_array_equal(mesh.sdf_within(x, np.abs(exact) * 1.5 + 1e-6 * MM), exact)
    cap = np.full(len(x), 0.1 * MM)
    s = mesh.sdf_within(x, cap, deeper=True)
    held = np.abs(exact) <= cap
    assert 0 < held.sum() < len(x)
    np.testing.assert_array_equal(s[held], exact[held])
    deep = exact < -cap  # (the caller promises no point lies outside farther than its bound)
    assert deep.sum() > 0 and np.all(s[deep] == -cap[deep]) and np.all(s[exact <= cap] >= exact[exact <= cap])
    with pytest.raises(ValueError, match="bound"):
        mesh.sdf_within(x[deep], 1e-3 * cap[deep])


def test_wall_lists_from_the_triangles_a_distance_query_kept_are_the_searched_ones():
    """``sdf_within(..., keep=)`` gives the same distances and keeps the triangles it found; ``near(...,
    nearby=)`` takes its wall lists from them, the same lists (triangles, order, distances) as its own search,
    also for the points whose bound reaches past what was kept (outside the wall: searched afresh)."""
    mesh = ring().container(0.2 * MM)
    rng = np.random.default_rng(11)
    lo, hi = mesh.bounds
    x = lo + (hi - lo) * rng.uniform(-0.05, 1.05, (3000, 3))
    skin = 0.05 * float(np.min(hi - lo))
    radius = skin * rng.uniform(0.5, 3.0, len(x))
    exact = brute(mesh, x)[0]
    bound = np.abs(exact) * 1.2 + 1e-6 * MM
    s, nearby = mesh.sdf_within(x, bound, deeper=True, keep=np.maximum(radius + skin, 2 * skin))
    np.testing.assert_array_equal(s, mesh.sdf_within(x, bound, deeper=True))
    rows = np.nonzero(s + radius > -0.5 * skin)[0]
    assert 100 < len(rows) < len(x) and np.sum(s[rows] > radius[rows]) > 5  # some far outside: searched afresh
    own = mesh.near(x[rows], skin, s[rows], radius=radius[rows])
    kept = mesh.near(x[rows], skin, s[rows], radius=radius[rows], nearby=(nearby, rows))
    np.testing.assert_array_equal(kept.start, own.start)
    np.testing.assert_array_equal(kept.cand, own.cand)
    for a, b in zip(kept.contact, own.contact, strict=True):
        np.testing.assert_array_equal(a, b)


def test_wall_list_packing_is_the_plain_packing(cube_mesh):
    """The packing's wall list gives the same packing as asking the surface's exact distance every iteration
    (the elements' positions to round-off), on a non-convex solid."""
    dented = cube_mesh(LO, HI, dent=0.4 * MM)

    class Plain:  # the same solid without its wall list
        def __init__(self, mesh):
            self.mesh, self.bounds, self.volume = mesh, mesh.bounds, mesh.volume
            self.sdf, self.sdf_gradient = mesh.sdf, mesh.sdf_gradient

        def scaled(self, factor, grid=0.0):  # the packing's frame, as the mesh's own
            return Plain(self.mesh.scaled(factor, grid))

    a = dem.pack(dented, n=600, seed=4)
    b = dem.pack(Plain(dented), n=600, seed=4)
    assert a.meta["packing"]["iterations"] == b.meta["packing"]["iterations"]
    assert np.max(np.abs(a.x - b.x)) < 1e-9 * a.rbar
    assert np.all(dented.sdf(a.x) <= -a.r * (1 - 1e-9))


def test_orientation_of_shells_with_a_cavity(cube_mesh):
    """A 3 mm cube with a 1 mm cubic cavity in its middle (two shells, the inner one bounding empty space):
    orient_outward turns any mix of triangle orientations into normals out of the solid, so the volume is the
    cube's less the cavity's and the cavity is outside."""
    o = cube_mesh(np.zeros(3), np.full(3, 3 * MM))
    i = cube_mesh(np.full(3, MM), np.full(3, 2 * MM))
    v, t = np.r_[o.v, i.v], np.r_[o.t, i.t + len(o.v)]
    flip = np.random.default_rng(1).random(len(t)) < 0.5
    t[flip] = t[flip][:, [0, 2, 1]]
    mesh = TriangleMesh(v, orient_outward(v, t))
    assert mesh.volume == pytest.approx((27 - 1) * MM**3, rel=1e-12)
    assert mesh.sdf(np.array([[1.5 * MM] * 3]))[0] == pytest.approx(0.5 * MM, rel=1e-12)  # outside, in the hole
    assert mesh.sdf(np.array([[0.5 * MM] * 3]))[0] == pytest.approx(-0.5 * MM, rel=1e-12)


def test_curved_surface_error_is_second_order():
    """The ring's torus faceted at size h (h alone: no refinement by curvature, per_2pi=0): volume and end-face
    areas come out short, by an amount that falls as h^2 (declared order 2, tolerance 0.3), and geometric_error
    says so."""
    solid = ring()
    hs = np.array([0.4, 0.2, 0.1]) * MM
    errs = [solid.container(h, per_2pi=0).geometric_error() for h in hs]
    vol = np.array([e["volume"] for e in errs])
    assert np.all(vol < 0)
    assert fit_order(hs, vol) == pytest.approx(2.0, abs=0.3)
    assert all(e["area@end_a"] < 0 for e in errs)


def test_faces_by_cad_surface_tag():
    """A STEP part's faces chosen by the CAD's own surface tags give the same triangles as by predicates; an
    unknown tag and a surface claimed by two names are refused."""
    solid = bus_bar()
    by_name = {s["tag"]: s["name"] for s in solid.surfaces() if s["name"]}
    assert sorted(by_name.values()) == ["leg_a", "leg_b"]
    tags = {n: t for t, n in by_name.items()}
    tagged = Solid("bus-bar-tags", builder=solid.builder, faces=tags)
    a, b = solid.container(), tagged.container()
    for face in ("leg_a", "leg_b"):
        assert b.face_area_m2(face) == pytest.approx(a.face_area_m2(face), rel=1e-12)
        assert a.face_area_m2(face) == pytest.approx(4 * MM**2, rel=1e-12)
    with pytest.raises(ValueError, match=r"face 'x' names surfaces \[9999\] that the model does not have"):
        Solid("bad", builder=solid.builder, faces={"x": 9999}).container()
    with pytest.raises(ValueError, match=r"matches several faces"):
        Solid("twice", builder=solid.builder, faces={"a": tags["leg_a"], "b": solid.faces["leg_a"]}).container()
    with pytest.raises(ValueError, match=r"must be a predicate .* or CAD surface tag"):
        Solid("what", builder=solid.builder, faces={"a": "leg_a"}).container()


def test_a_part_in_the_wrong_units_is_warned_about():
    import gmsh

    def huge():  # a 100 x 20 x 20 mm bar built in metres' numbers: 100 m long
        gmsh.model.occ.addBox(0, 0, 0, 100, 20, 20)

    with pytest.warns(UserWarning, match=r"outside 1e-06-10 m: is the CAD file in other units"):
        Solid("huge", builder=huge, faces={})
