"""dem-laguerre: radical tessellation clipped exactly by the solid, two-point flux, the crack rule."""

import numpy as np
import pytest

from dem import Box, Cylinder, Difference, Domain, TransportGraph, TriangleMesh, build, on_face, pack, solve_network
from dem.laguerre import LaguerreGraph, conducting, laguerre_model, tessellate
from dem.laguerre.cells import FIRST_RADIUS

RHO = 0.73e-6  # [ohm m]
BOX = Box((0, 0, 0), (4e-3, 1e-3, 1e-3))
ROD = Cylinder((0, 0, 0), (0, 0, 1), 1e-3, 5e-3)


def closure(d, g):
    """Per element: sum_j A_ij n_ij over its facets (outward), [m^2]."""
    vec = g.area_m2[:, None] * (d.x[g.pairs[:, 1]] - d.x[g.pairs[:, 0]]) / g.distance_m[:, None]
    s = np.zeros((d.n, 3))
    np.add.at(s, g.pairs[:, 0], vec)
    np.add.at(s, g.pairs[:, 1], -vec)
    return s


def imbalance(d, g, grad):
    """Net current out of each element for u = grad . x, and the mean |branch current|."""
    u = d.x @ grad
    w = g.shape_m / RHO * (u[g.pairs[:, 0]] - u[g.pairs[:, 1]])
    net = np.bincount(g.pairs[:, 0], w, d.n) - np.bincount(g.pairs[:, 1], w, d.n)
    return net, np.mean(np.abs(w))


def face_electrode_resistance(d, g, axis, lo, hi):
    """R with the end faces themselves as electrodes: each boundary piece of a cell on a face (its area from
    the closure) joined to a face node by A_b / h (h: centre to face).  Exact for this scheme."""
    s = closure(d, g)[:, axis]
    tol = 1e-12 * g.area_m2.mean()
    ia, ib = np.nonzero(s > tol)[0], np.nonzero(s < -tol)[0]
    pairs = np.r_[g.pairs, np.c_[ia, np.full(len(ia), d.n)], np.c_[ib, np.full(len(ib), d.n + 1)]]
    shape = np.r_[g.shape_m, s[ia] / (d.x[ia, axis] - lo), -s[ib] / (hi - d.x[ib, axis])]
    ext = TransportGraph(pairs, shape, np.r_[g.volume_m3, 0.0, 0.0], "faces")
    return solve_network(ext, RHO, {"a": ([d.n], 0.0), "b": ([d.n + 1], 1.0)}, rtol=1e-13).resistance_ohm


def test_container_is_required():
    d = pack(BOX, n=50, seed=1).with_contacts()
    with pytest.raises(ValueError, match="container"):
        build(d, "dem-laguerre")


def test_patch_test_and_closure_on_a_box(laguerre_bar):
    """u = g . x: zero net current at interior elements (dem-paper: not), closure sum A n = 0."""
    d, g = laguerre_bar
    assert isinstance(g, LaguerreGraph) and g.model == "dem-laguerre"
    assert np.all(g.pairs[:, 0] < g.pairs[:, 1]) and np.all(g.shape_m > 0)
    interior = BOX.sdf(d.x) < -3 * d.rbar
    assert interior.sum() > 100
    grad = np.array([0.6, -0.48, 0.64])
    net, mean_w = imbalance(d, g, grad)
    assert np.max(np.abs(net[interior])) < 1e-10 * mean_w
    net_p, mean_wp = imbalance(d, build(d, "dem-paper"), grad)
    assert np.median(np.abs(net_p[interior])) > 0.2 * mean_wp  # measured: 0.86-0.92 (N = 1000-2000, 3 seeds)
    assert np.max(np.abs(closure(d, g)[interior])) < 1e-12 * g.area_m2.mean()


def test_cell_volumes_on_a_box(laguerre_bar):
    """Clipped volumes sum to the box; on interior cells the pyramid identity V = sum A h / 3 with h the
    radical-plane distance (d^2 + r_i^2 - r_j^2) / 2d, computed here from the radii, not the vertices."""
    d, g = laguerre_bar
    assert g.volume_m3.sum() == pytest.approx(BOX.volume, rel=1e-10)
    assert np.all(g.volume_m3 > 0)
    i, j = g.pairs.T
    dd = g.distance_m
    hi = (dd**2 + d.r[i] ** 2 - d.r[j] ** 2) / (2 * dd)
    pyr = (np.bincount(i, g.area_m2 * hi, d.n) + np.bincount(j, g.area_m2 * (dd - hi), d.n)) / 3
    interior = BOX.sdf(d.x) < -3 * d.rbar
    np.testing.assert_allclose(pyr[interior], g.volume_m3[interior], rtol=1e-10)
    # a quarter of the facet area lies between spheres that do not touch (measured 25-26 % here, 31 % on
    # the rod at 20000)
    apart = 1 - g.area_m2[g.witness == 1].sum() / g.area_m2.sum()
    assert 0.15 < apart < 0.40


def test_box_resistance(laguerre_bar):
    """Face electrodes: rho L / A to rounding.  The paper's rule (elements touching the end faces, reference
    rho (L - 2 rbar) / A): measured +0.19..+0.53 % at N = 1000 (3 seeds), +0.35..+0.39 % at 2000."""
    d, g = laguerre_bar
    r_faces = face_electrode_resistance(d, g, 0, 0.0, 4e-3)
    assert r_faces == pytest.approx(RHO * 4e-3 / 1e-6, rel=1e-9)
    el = {"b": (on_face(d, BOX, "xmax"), 1.0), "a": (on_face(d, BOX, "xmin"), 0.0)}
    ref = RHO * (4e-3 - 2 * d.rbar) / 1e-6
    err = solve_network(g, RHO, el).resistance_ohm / ref - 1
    assert -0.002 < err < 0.012


def test_rod_exact_clipping_and_resistance(laguerre_rod):
    """Cells cut by the curved side: volumes sum to pi R^2 L, the axial closure is exact on cells away from
    the end faces, face electrodes give rho L / A.  Touching-element electrodes against rho (L - 2 rbar) / A:
    measured +0.14..+0.48 % at N = 1000 (6 seeds), +0.13..+0.30 % at 2000 (3 seeds); dem-paper +5.7..+10.5 %."""
    d, g = laguerre_rod
    assert g.volume_m3.sum() == pytest.approx(ROD.volume, rel=1e-10)
    z = d.x[:, 2]
    away = (z > 3 * d.rbar) & (z < 5e-3 - 3 * d.rbar)
    side = away & (ROD.sdf(d.x) > -2 * d.rbar)
    assert side.sum() > 100
    s = closure(d, g)
    assert np.max(np.abs(s[away, 2])) < 1e-12 * g.area_m2.mean()
    assert np.max(np.abs(s[side, :2])) > 0.1 * g.area_m2.mean()  # the side pieces are there
    area = np.pi * 1e-6
    assert face_electrode_resistance(d, g, 2, 0.0, 5e-3) == pytest.approx(RHO * 5e-3 / area, rel=1e-9)
    el = {"top": (on_face(d, ROD, "top"), 1.0), "bottom": (on_face(d, ROD, "bottom"), 0.0)}
    err = solve_network(g, RHO, el).resistance_ohm / (RHO * (5e-3 - 2 * d.rbar) / area) - 1
    assert -0.002 < err < 0.01


class Prism(TriangleMesh):
    """Closed TriangleMesh of the regular prism inscribed in Cylinder((0,0,0), z, radius, length), with the
    convex polyhedron's exact inside distance max_k (n_k . x - d_k) (the general mesh distance is slow on
    long thin triangles)."""

    def __init__(self, radius, length, sides):
        t = 2 * np.pi * np.arange(sides) / sides
        ring = np.c_[radius * np.cos(t), radius * np.sin(t)]
        v = np.r_[np.c_[ring, np.zeros(sides)], np.c_[ring, np.full(sides, length)], [[0, 0, 0], [0, 0, length]]]
        k, k1 = np.arange(sides), (np.arange(sides) + 1) % sides
        bot, top = 2 * sides, 2 * sides + 1
        tri = np.r_[np.c_[k, k1, k1 + sides], np.c_[k, k1 + sides, k + sides],
                    np.c_[np.full(sides, bot), k1, k], np.c_[np.full(sides, top), k + sides, k1 + sides]]
        super().__init__(v, tri)
        tm = t + np.pi / sides
        self._n = np.r_[np.c_[np.cos(tm), np.sin(tm), np.zeros(sides)], [[0, 0, -1], [0, 0, 1]]]
        self._d = np.r_[np.full(sides, radius * np.cos(np.pi / sides)), 0.0, length]

    def sdf(self, x):
        return np.max(np.asarray(x) @ self._n.T - self._d, axis=1)


def test_cylinder_clipping_matches_a_fine_prism(laguerre_rod):
    """Independent check of the ellipse clipping and of the curved-cell volumes: a 1024-sided inscribed prism
    (plane clipping only) gives the same facet areas and cell volumes to its O(sides^-2) geometric error."""
    d, g = laguerre_rod
    mesh = Prism(1e-3, 5e-3, 1024)
    c = tessellate(d.x, d.r, mesh)
    assert c.volume_m3.sum() == pytest.approx(mesh.volume, rel=1e-10)
    vbar = g.volume_m3.mean()
    dv = np.abs(c.volume_m3 - g.volume_m3)
    assert dv.max() < 1e-4 * vbar and dv.max() > 0  # measured 2.5e-5 (3 seeds)
    key = lambda p: p[:, 0] * d.n + p[:, 1]  # noqa: E731
    a_cyl = dict(zip(key(g.pairs), g.area_m2, strict=True))
    a_pri = dict(zip(key(c.pairs), c.area_m2, strict=True))
    abar = g.area_m2.mean()
    for k in set(a_cyl) | set(a_pri):
        assert abs(a_cyl.get(k, 0.0) - a_pri.get(k, 0.0)) < 1e-4 * abar


def test_difference_plate_with_a_hole():
    """Box minus a through hole: volumes sum to the solid's; the axial closure is exact on the cells cut by
    the hole wall (away from the z faces), so u = z balances there."""
    mm = 1e-3
    hole = Cylinder((2 * mm, 2 * mm, -0.5 * mm), (0, 0, 1), 1 * mm, 2 * mm)
    plate = Difference(Box((0, 0, 0), (4 * mm, 4 * mm, 1 * mm)), (hole,), volume_m3=(16 - np.pi) * mm**3)
    d = pack(plate, n=1000, seed=2).with_contacts()
    g = build(d, "dem-laguerre", plate)
    assert g.volume_m3.sum() == pytest.approx(plate.volume, rel=1e-10)
    assert np.all(g.volume_m3 > 0)
    s = closure(d, g)
    z = d.x[:, 2]
    away = (z > 3 * d.rbar) & (z < 1 * mm - 3 * d.rbar)
    wall = away & (hole.sdf(d.x) < 2 * d.rbar)
    assert wall.sum() > 5
    assert np.max(np.abs(s[away, 2])) < 1e-12 * g.area_m2.mean()
    # u = z through the thickness: the hole wall is parallel to the axis, so every cell away from the two
    # z faces balances (patch test with a curved inner boundary)
    net, mean_w = imbalance(d, g, np.array([0.0, 0.0, 1.0]))
    assert np.max(np.abs(net[away])) < 1e-10 * mean_w


def test_convex_mesh_equals_box(laguerre_bar, cube_mesh):
    """The box given as a triangulated surface takes the other clipping route (dem.laguerre.mesh: Green's
    theorem on the facets, triangles clipped by the cells): the same cells, facet areas, volumes, face areas
    and face distances as the Box primitive, to round-off."""
    d, g = laguerre_bar
    a = tessellate(d.x, d.r, BOX)
    c = tessellate(d.x, d.r, cube_mesh(BOX.lo, BOX.hi))
    np.testing.assert_array_equal(c.pairs, a.pairs)
    np.testing.assert_allclose(c.area_m2, a.area_m2, rtol=0, atol=1e-12 * a.area_m2.mean())
    np.testing.assert_allclose(c.volume_m3, a.volume_m3, rtol=0, atol=1e-12 * a.volume_m3.mean())
    for face, (idx, area, dist) in a.faces.items():
        np.testing.assert_array_equal(c.faces[face][0], idx)
        np.testing.assert_allclose(c.faces[face][1], area, rtol=1e-12)
        np.testing.assert_allclose(c.faces[face][2], dist, rtol=1e-12)
    assert a.boundary_m2 is None


def test_nonconvex_mesh_closes_every_cell(laguerre_bar, cube_mesh):
    """A dented box (its top pushed in at the centre: not convex).  Every cell closes: the facets' clipped areas
    and the surface inside it sum to zero as vectors (the divergence theorem), to round-off; the volumes sum to
    the solid's and the face areas to each face's own; at interior cells the patch test holds."""
    d, _ = laguerre_bar
    dented = cube_mesh(BOX.lo, BOX.hi, dent=0.3e-3)
    c = tessellate(d.x, d.r, dented)
    vec = c.area_m2[:, None] * c.normal
    s = np.zeros((d.n, 3))
    np.add.at(s, c.pairs[:, 0], vec)
    np.add.at(s, c.pairs[:, 1], -vec)
    assert np.max(np.abs(s + c.boundary_m2)) < 1e-12 * c.area_m2.mean()
    assert c.volume_m3.sum() == pytest.approx(dented.volume, rel=1e-12)
    assert dented.volume == pytest.approx(BOX.volume - 4e-3 * 1e-3 * 0.3e-3 / 3, rel=1e-12)
    for face in dented.face_names:
        assert c.faces[face][1].sum() == pytest.approx(dented.face_area_m2(face), rel=1e-12), face
    g = laguerre_model(d, dented)  # the model itself: dem.build refuses a packing of another solid (dem.fit)
    with pytest.raises(ValueError, match=r"element centres lie outside it"):
        build(d, "dem-laguerre", dented)
    interior = dented.sdf(d.x) < -3 * d.rbar
    net, mean_w = imbalance(d, g, np.array([0.6, -0.48, 0.64]))
    assert interior.sum() > 50 and np.max(np.abs(net[interior])) < 1e-10 * mean_w


def test_empty_power_cell(laguerre_bar):
    """A small sphere deep inside a big one has an empty power cell: volume 0, no branch; the network leaves
    it floating."""
    d, _ = laguerre_bar
    i = int(np.argmin(BOX.sdf(d.x)))
    x = np.r_[d.x, [d.x[i] + 0.3 * d.r[i] * np.array([0.6, 0.0, 0.8])]]
    e = Domain(x, np.r_[d.r, 0.2 * d.rbar]).with_contacts()
    g = build(e, "dem-laguerre", BOX)
    c = tessellate(e.x, e.r, BOX)
    assert c.empty[-1] and c.empty.sum() == 1 and c.stats["n_empty_cells"] == 1
    assert g.volume_m3[-1] == 0 and not np.any(g.pairs == d.n)
    assert g.volume_m3.sum() == pytest.approx(BOX.volume, rel=1e-10)
    sol = solve_network(g, RHO, {"b": (on_face(e, BOX, "xmax"), 1.0), "a": (on_face(e, BOX, "xmin"), 0.0)})
    assert sol.floating[-1] and np.isfinite(sol.resistance_ohm)


def test_crack_rule_by_hand():
    """Witness orders on a chain 0-1-2-3 and a rattler 4 (bonds only break)."""
    bonds = np.array([[0, 1], [1, 2], [2, 3], [3, 5]])
    pairs = np.array([[0, 1], [0, 2], [0, 3], [1, 3], [3, 4], [0, 4], [4, 5]])
    from dem.laguerre import witness_orders

    w = witness_orders(6, bonds, pairs)
    np.testing.assert_array_equal(w, [1, 2, 3, 2, 0, 0, 0])
    alive = np.array([True, True, False, True])  # bond 2-3 broken
    # 0-1, 0-2 keep their paths; 0-3 and 1-3 lose theirs; rattler facets touching 3 (or a neighbour of 3) cut
    np.testing.assert_array_equal(conducting(6, bonds, alive, pairs, w), [1, 1, 0, 0, 0, 0, 0])
    alive = np.array([False, True, True, True])  # bond 0-1 broken: 1-3 keeps its bridge 1-2-3
    np.testing.assert_array_equal(conducting(6, bonds, alive, pairs, w), [0, 0, 0, 1, 0, 0, 0])


def test_broken_bonds(laguerre_bar):
    """Intact: the same graph.  Every bond across a plane broken: no facet crosses it, R = inf.  Half the
    plane: R rises (measured R/R0 = 1.12-1.14 at N = 2000, 3 seeds), and only the facets of the crack go."""
    d, g = laguerre_bar
    with pytest.raises(ValueError, match="one flag per domain bond"):
        g.after_breakage(np.ones(3, bool))
    assert g.after_breakage(np.ones(len(d.bonds), bool)) is g
    el = {"b": (on_face(d, BOX, "xmax"), 1.0), "a": (on_face(d, BOX, "xmin"), 0.0)}
    r0 = solve_network(g, RHO, el).resistance_ohm
    xc = 2e-3 + 0.3 * d.rbar
    lo = np.minimum(d.x[d.bonds[:, 0], 0], d.x[d.bonds[:, 1], 0])
    hi = np.maximum(d.x[d.bonds[:, 0], 0], d.x[d.bonds[:, 1], 0])
    across = (lo < xc) & (hi >= xc)

    def crossing(p):
        a, b = d.x[p[:, 0], 0], d.x[p[:, 1], 0]
        return (np.minimum(a, b) < xc) & (np.maximum(a, b) >= xc)

    cut = g.after_breakage(~across)
    assert not np.any(crossing(cut.pairs))
    assert solve_network(cut, RHO, el).resistance_ohm == float("inf")
    ymid = 0.5 * (d.x[d.bonds[:, 0], 1] + d.x[d.bonds[:, 1], 1])
    half = g.after_breakage(~(across & (ymid < 0.5e-3)))
    ratio = solve_network(half, RHO, el).resistance_ohm / r0
    assert 1.03 < ratio < 1.4
    removed = len(g.pairs) - len(half.pairs)
    assert crossing(g.pairs).sum() // 3 < removed < 0.8 * crossing(g.pairs).sum()
    # the graph of the graph: breaking the same bonds again changes nothing
    assert len(half.after_breakage(~(across & (ymid < 0.5e-3))).pairs) == len(half.pairs)


def _agree(x, r, solid, tol_area=1e-12, tol_volume=1e-11):
    """The cells built one by one and from Qhull's hull: the same facets (those above round-off), areas,
    volumes, face areas and empty cells; returns the cell-built tessellation."""
    a = tessellate(x, r, solid, method="cells")
    b = tessellate(x, r, solid, method="qhull")
    rbar = r.mean()
    assert a.stats["method"] == "cells" and b.stats["method"] == "qhull"
    key = lambda c: {(i, j): s for (i, j), s in zip(c.pairs.tolist(), c.area_m2, strict=True)  # noqa: E731
                     if s > tol_area * rbar**2}
    ka, kb = key(a), key(b)
    assert set(ka) == set(kb)
    assert max(abs(ka[p] - kb[p]) for p in ka) < tol_area * rbar**2
    np.testing.assert_allclose(a.volume_m3, b.volume_m3, rtol=0, atol=tol_volume * rbar**3)
    np.testing.assert_array_equal(a.empty, b.empty)
    for face, (idx, area, _) in b.faces.items():
        big = area > tol_area * rbar**2
        mine = dict(zip(a.faces[face][0].tolist(), a.faces[face][1], strict=True))
        assert sum(mine.values()) == pytest.approx(area.sum(), rel=1e-12, abs=tol_area * rbar**2), face
        np.testing.assert_allclose([mine.get(i, 0.0) for i in idx[big]], area[big], rtol=1e-9)
    return a


def test_cells_one_by_one_agree_with_the_regular_triangulation(laguerre_bar, laguerre_rod, cube_mesh):
    """The default cell builder (each cell cut from its neighbours' planes and the solid's hull planes,
    dem.laguerre.cells) against Qhull's 4-D hull on a box, the rod (exact cylinder), a plate with a hole
    (a difference), a dented box (non-convex surface) and a packing with radii spread 4:1: the same
    tessellation to round-off."""
    for (d, _), solid in ((laguerre_bar, BOX), (laguerre_rod, ROD)):
        _agree(d.x, d.r, solid)
    mm = 1e-3
    hole = Cylinder((2 * mm, 2 * mm, -0.5 * mm), (0, 0, 1), 1 * mm, 2 * mm)
    plate = Difference(Box((0, 0, 0), (4 * mm, 4 * mm, 1 * mm)), (hole,), volume_m3=(16 - np.pi) * mm**3)
    d = pack(plate, n=800, seed=4)
    _agree(d.x, d.r, plate)
    d = laguerre_bar[0]
    _agree(d.x, d.r, cube_mesh(BOX.lo, BOX.hi, dent=0.3e-3))
    rng = np.random.default_rng(5)
    r = d.r * rng.uniform(0.5, 2.0, d.n)  # weights far from the packing's: many cells do not hold their centre
    # and one cell hidden: the element nearest the middle shrunk, its neighbours grown until their radical
    # planes pass beyond its centre on every side
    i = int(np.argmin(np.linalg.norm(d.x - 0.5 * (BOX.lo + BOX.hi), axis=1)))
    near = np.linalg.norm(d.x - d.x[i], axis=1) < 1.2 * (d.r + d.r[i])
    r[near] = 2.5 * d.r[near]
    r[i] = 0.25 * d.r[i]
    c = _agree(d.x, r, BOX)
    assert c.empty[i]


def test_cells_of_a_lattice(cube_mesh):
    """A simple cubic lattice of equal spheres: eight cells meet at every vertex (the most degenerate input).
    Every cell is the lattice cube, clipped by the box; the zero-area facets between diagonal neighbours are
    round-off, and none carries a branch."""
    a = 0.25e-3
    g = (np.arange(8) + 0.5) * a
    x = np.stack(np.meshgrid(g, g, g, indexing="ij"), axis=-1).reshape(-1, 3)
    x = x[x[:, 0] < 4e-3]
    solid = Box((0, 0, 0), (8 * a, 8 * a, 8 * a))
    r = np.full(len(x), 0.5 * a)
    c = _agree(x, r, solid, tol_area=1e-9, tol_volume=1e-9)
    np.testing.assert_allclose(c.volume_m3, a**3, rtol=1e-12)
    np.testing.assert_allclose(c.area_m2, a**2, rtol=1e-12)
    assert len(c.pairs) == 3 * 7 * 64


def test_the_cells_are_the_same_on_any_number_of_threads():
    """The cells are built in parts, one per thread, and merged by cell: one part or three give the same
    facets, rings and vertices to the last bit, the facets by cell and, within a cell, by neighbour."""
    from dem.laguerre.cells import hull_planes, power_cells

    rng = np.random.default_rng(3)
    box = Box((0, 0, 0), (1e-3, 1e-3, 1e-3))
    x = rng.uniform(0.0, 1e-3, (6500, 3))
    r = rng.uniform(0.02e-3, 0.04e-3, len(x))
    rbar, centre = r.mean(), x.mean(axis=0)
    hull = hull_planes(box, centre, rbar)
    one, three = (power_cells((x - centre) / rbar, (r / rbar) ** 2, hull, n_threads=k) for k in (1, 3))
    for a, b in zip(one, three, strict=True):
        assert a.dtype == b.dtype and a.shape == b.shape
        np.testing.assert_array_equal(a, b)
    pairs, start, ring, pv = one[:4]
    real = pairs[:, 1] < len(x)
    key = np.where(real, pairs[:, 1], len(x) + pairs[:, 1])  # a cell's faces toward points, then hull faces
    assert np.all(np.diff(pairs[:, 0]) >= 0) and np.all(pairs[real, 0] < pairs[real, 1])
    same = np.diff(pairs[:, 0]) == 0
    assert np.all(np.diff(key)[same & real[1:] & real[:-1]] > 0)
    assert start[0] == 0 and start[-1] == len(ring) and np.all(np.diff(start) >= 3)
    assert ring.min() >= 0 and ring.max() < len(pv)


def test_the_clipping_volumes_and_faces_are_the_same_on_any_number_of_threads(laguerre_rod, monkeypatch):
    """The exact clipping of the facets near the surface, the boundary cells' volumes and the named faces'
    areas are computed on threads, each on a share of the facets or cells (``on_threads``): one thread and
    three give the same tessellation to the last bit (shares forced down to 10 cells so that the rod's
    thousand elements are split)."""
    import numba

    from dem.laguerre import cells

    d = laguerre_rod[0]
    monkeypatch.setattr(cells, "PART_MIN", 10)
    was = numba.get_num_threads()
    try:
        numba.set_num_threads(1)
        one = tessellate(d.x, d.r, ROD)
        numba.set_num_threads(min(3, numba.config.NUMBA_NUM_THREADS))
        many = tessellate(d.x, d.r, ROD)
    finally:
        numba.set_num_threads(was)
    for name in ("pairs", "area_m2", "distance_m", "volume_m3", "normal", "full_area_m2", "empty"):
        np.testing.assert_array_equal(getattr(one, name), getattr(many, name))
    assert one.faces.keys() == many.faces.keys() == {"top", "bottom", "side"}
    for name in one.faces:
        for a, b in zip(one.faces[name], many.faces[name], strict=True):
            np.testing.assert_array_equal(a, b)


def test_the_cells_of_a_cluster_in_a_corner_of_the_solid(laguerre_rod):
    """Ten spheres in a corner of the rod only: their cells reach across the whole solid, several times the
    spheres' own extent, and are closed by the solid's hull all the same (the cells and Qhull's hull agree,
    and the cells fill the rod)."""
    d = laguerre_rod[0]
    end = np.argsort(np.linalg.norm(d.x - [0.6e-3, 0.0, 0.4e-3], axis=1))[:10]
    c = _agree(d.x[end], d.r[end], ROD)
    assert c.volume_m3.sum() == pytest.approx(ROD.volume, rel=1e-12)


def test_a_cell_with_more_candidates_than_the_builder_holds_at_first():
    """One sphere four times the others' radius in a packed cube: its first ball holds every other element,
    more than the cell builder's candidate buffers (1024), which grow; the facets and the volumes agree with
    Qhull's hull.  (A cell it squeezes to nothing may be flagged empty by one method and not the other: both
    give it no facet and no volume.)"""
    cube = Box((0, 0, 0), (1e-3, 1e-3, 1e-3))
    d = pack(cube, n=3000, seed=2)
    r = d.r.copy()
    big = int(np.argmin(np.linalg.norm(d.x - 0.5e-3, axis=1)))
    r[big] = 4.0 * d.r.mean()
    rbar = r.mean()
    # its first ball (FIRST_RADIUS times its radius): every element there is a candidate (its plane is nearer
    # than the starting cube's corner)
    ball = np.linalg.norm(d.x - d.x[big], axis=1) <= FIRST_RADIUS * r[big]
    assert ball.sum() > 1025
    a, b = tessellate(d.x, r, cube, method="cells"), tessellate(d.x, r, cube, method="qhull")
    assert a.stats["method"] == "cells"
    ka = {tuple(p): s for p, s in zip(a.pairs.tolist(), a.area_m2, strict=True) if s > 1e-12 * rbar**2}
    kb = {tuple(p): s for p, s in zip(b.pairs.tolist(), b.area_m2, strict=True) if s > 1e-12 * rbar**2}
    assert set(ka) == set(kb) and max(abs(ka[p] - kb[p]) for p in ka) < 1e-12 * rbar**2
    np.testing.assert_allclose(a.volume_m3, b.volume_m3, rtol=0, atol=1e-11 * rbar**3)
    assert a.volume_m3.sum() == pytest.approx(cube.volume, rel=1e-12)
