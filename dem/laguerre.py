"""``dem-laguerre``: two-point-flux finite volumes on the radical (Laguerre) tessellation of the packing.

Model
-----
The cells are the power (Laguerre, radical) cells of the sphere centres ``x_i`` with weights ``r_i^2``,

    C_i = {z : |z - x_i|^2 - r_i^2 <= |z - x_j|^2 - r_j^2 for all j},

clipped by the solid (the container).  Two cells that share a facet of positive clipped area ``A_ij``
exchange current through a branch of geometric factor ``shape_m = A_ij / d_ij`` [m], ``d_ij = |x_i - x_j|``
(electrical conductance ``A_ij / (rho_e d_ij)``, thermal ``lambda A_ij / d_ij``); each element stands for its
clipped cell volume, ``volume_m3 = |C_i ∩ solid|`` (the heat capacity of eq. 13, so the electrical and the
thermal models rest on the same cells).  A facet of a power diagram is perpendicular to the centre line, so
this two-point flux is consistent: a linear potential ``u = g . x`` gives at every cell the net current
``g . sum_j A_ij n_ij / rho_e``, zero for a closed cell (patch test); the paper's model (``dem-paper``)
gives S_ij only on contact pairs and does not pass it.

Computation (all of it in units of rbar about the centroid of the packing; SI outside)
-------------------------------------------------------------------------------------------
* Regular triangulation = lower convex hull of the lifted points ``(x, |x|^2 - r^2)`` in 4D (scipy's
  Qhull, triangulated output).  Far "dummy" points (weight 0, a jittered grid on a box 4 rbar outside the
  container's bounding box) make every real cell bounded; facets between a real cell and a dummy are used
  only to close the cells and must clip to zero area (checked: a RuntimeError otherwise).
* Power vertices are the orthocentres of the tetrahedra (3x3 solve on edge vectors; for a flat tetrahedron,
  as from 5 co-spherical points, the vertex of Qhull's hyperplane instead, which the triangulated pieces
  of a merged facet share).  The facet of an edge is the ring of power vertices of the tetrahedra around
  it, in adjacency order (walked through the tetrahedra's neighbours), oriented along ``x_j - x_i``.
* Empty cells: a sphere whose lifted point is above the lower hull (a small sphere swallowed by its
  neighbours' cells) has an empty power cell: its element gets volume 0 and no branch.  The network leaves
  it floating (excluded, potential NaN); ``dem.thermal.heat_capacity`` refuses zero volumes.  In our
  packings (radii 0.875-1.125 rbar) none occurs.
* Clipping by the solid, exactly.  The solid is written as signed convex parts, each an intersection of
  half-spaces with at most one infinite circular cylinder: ``Box`` (6 planes), ``Cylinder`` (2 end planes
  and its cylinder), ``Difference(base, cutters)`` = ``base - sum_k (base ∩ cutter_k)`` (cutters pairwise
  disjoint; two cylinders in one part only if coaxial), a convex ``TriangleMesh`` (its face planes).
  A facet polygon is clipped by the planes (Sutherland-Hodgman) and then by the cylinder: in the facet's
  plane the cylinder is an ellipse (semi-axes R and R / |cos theta|); an affine map takes it to the unit
  disc, where polygon ∩ disc = the polygon of the clipped vertices and chords (its area computed in 3D)
  plus the circular segments (Δφ - sin Δφ) / 2, scaled back by R^2 / |cos theta|.  A facet parallel to the
  axis (|cos theta| < 1e-12) is clipped by the strip instead.  Only facets whose bounding ball meets the
  surface (from ``container.sdf``) are clipped; the others are wholly inside (full area) or outside (0).
  Facets whose vertices all lie outside but that cross the surface are caught by the same test.
* Cell volumes: cells whose bounding ball lies inside the solid: ``sum_f A_f h_f / 3`` (pyramids from
  ``x_i``).  The others: the cell polyhedron is clipped by each part's planes (faces clipped, a cap face
  added per plane), then, if the part has a cylinder, the divergence theorem with the axial field
  ``F = ((x - b) . a) a`` (div F = 1, no flux through the curved surface):
  ``V = sum_faces (N_f . a) ∫_{face ∩ cylinder} (x - b) . a dA``, with the exact area and first moment of
  each polygon ∩ ellipse (segment centroids in closed form).  So volumes are exact (to round-off) for every
  supported solid, curved ones included (tests: box and rod volumes sum to the solid's to 1e-10, rod cells
  match those of a 1024-sided inscribed prism to its 2.5e-5 geometric error, box minus a through hole; the
  notch- and coax-like Differences of cases.geometry sum to their volumes to 1e-16).
* Not supported (NotImplementedError, never a wrong number): non-convex ``TriangleMesh`` solids, two
  non-coaxial cylinders in one part, overlapping cutters, nested ``Difference``.
* Facets of clipped area < 1e-12 rbar^2 (round-off slivers) carry no branch; no division by an area.
* Cost: Qhull's 4D hull dominates.  Rod, 2 shared cores (``reports/bench/bench.md``): 0.2-0.6 s at 5000
  elements, 1.4 s at 20000, 11.7 s at 200000 (facets 9.4 s, Qhull 8-9 s of it; volumes 1.5 s; face areas
  0.6 s), 5.6x one AMG-CG solve of the same network with face electrodes.

Face electrodes (:func:`dem.face_electrode`)
--------------------------------------------
The tessellation also gives, for every named face of the solid, the area ``a_i`` of the face inside each
clipped cell, exactly: a plane face is the section of the cell by the plane (edge crossings, ordered about
the normal) clipped by the other planes and the cylinder of each part it bounds; a cylinder face is
``R ∫ L(φ) dφ``, the cell's chord along the axis integrated in closed form between breakpoints
(:mod:`dem.cylarea`).  A face of the base is its surface in the signed sum of all parts (a cutter removes its
piece); a face of cutter k is its surface in part k alone.  The face's potential reaches cell i through a
boundary branch ``a_i / (rho_e h_i)``, the two-point flux between the centre and the face:

* plane face: ``h_i`` the centre's distance to the plane.  A linear potential with the face as an
  equipotential solves the scheme exactly (the rod and the box: R = rho L / A to 1e-15);
* cylinder face of radius R: ``h_i = R |ln(rho_i / R)|``, the exact length of the radial (log) field.  At any
  curved equipotential, Laplace's equation fixes the second normal derivative (``u_ss = -kappa u_s``), so
  this length is consistent to second order for every field; the straight ``|rho_i - R|`` is first order
  (coaxial shell, N = 1000 / 4000 / 16000: +0.05 / +0.02 / +0.01 % against +0.73 / +0.29 / +0.12 %).  For a
  centre nearer the axis than R / 2 (a cylinder a few elements across) the straight distance is used.

Distances are floored at ``DISTANCE_FLOOR r_i`` (a centre on the face: a nearly imposed potential, never an
infinite conductance).  The face branch's Joule power heats its own cell (``dem.thermal.joule_sources``).
Faces of a convex ``TriangleMesh`` are supported when each of its planar facets carries one face label.

Broken bonds (:meth:`LaguerreGraph.after_breakage`)
----------------------------------------------------
A branch here is a facet, not a bond, so the rule of what a crack cuts is ours.  Keeping only the bonded
facets is wrong: 25-33 % of the facet area lies between spheres that do not touch.  Each facet (i, k) gets a
*witness order* ``L_ik``, the length of the shortest path of bonds between i and k in the intact domain,
counted up to 3: 1 (i and k bonded), 2 (a bridge i-j-k), 3 (a path i-j-l-k).  The facet conducts while i and
k remain joined by an intact path of at most ``L_ik`` bonds (one of the initial shortest paths, as bonds only
break).  A crack that separates i from k breaks every such path, so it stops the current through every
facet it crosses; with all bonds intact the graph is unchanged.  Measured on packed boxes and rods
(1000-200000 elements): 48-53 % of the facets are bonded (67-75 % of the area), 44-46 % bridged, 3-6 % need
a 3-path, 0.1-0.5 % have none within 3 bonds (``L_ik = 0``; most involve a rattler, an element without
bonds).  Those follow their neighbourhood: such a facet is cut once a broken bond touches i, k or a facet
neighbour of either (so a crack that passes through it cuts it; a crack elsewhere leaves it).
"""

from __future__ import annotations

from dataclasses import dataclass

import numba
import numpy as np
import scipy.sparse as sp
from scipy.spatial import ConvexHull

from .cylarea import cylinder_area
from .surfaces import TransportGraph

#: facets of clipped area below this many rbar^2 carry no branch (round-off slivers)
AREA_FLOOR = 1e-12
#: dummy frame: margin outside the bounding box and grid spacing, in rbar
FRAME_MARGIN, FRAME_SPACING = 4.0, 4.0
#: a facet is parallel to the cylinder axis (strip, not ellipse) below this |cos theta|
PARALLEL_COS = 1e-12
#: centre-to-face distances are floored at this fraction of the element radius (a centre on the face would
#: give an infinite conductance; the floor makes it a nearly imposed potential instead)
DISTANCE_FLOOR = 1e-3
#: longest bond path that witnesses a facet (see the module docstring)
MAX_WITNESS = 3
_TOL = 1e-9  # geometric slack of the inside/outside tests, in rbar


# ---------------------------------------------------------------------------------------------------------
# the solid as signed convex parts: half-spaces n . y <= d and at most one cylinder (base b, axis a, radius R)
# ---------------------------------------------------------------------------------------------------------
@dataclass
class _Part:
    planes: list  # [(n (3,), d)]
    cyl: tuple | None  # (b (3,), a (3,), R)
    tags: list = None  # per plane, the face it bounds: (primitive, face name) or (primitive, frozenset of names)
    cyl_tag: tuple | None = None


def _box_part(c, prim=0) -> _Part:
    planes = []
    for k in range(3):
        e = np.zeros(3)
        e[k] = 1.0
        planes += [(-e, -float(c.lo[k])), (e, float(c.hi[k]))]
    return _Part(planes, None, [(prim, f) for f in c._default_faces])


def _cylinder_part(c, prim=0) -> _Part:
    a, b = np.asarray(c.axis, float), np.asarray(c.base, float)
    return _Part([(-a, -float(a @ b)), (a, float(a @ b) + c.length)], (b, a, float(c.radius)),
                 [(prim, "bottom"), (prim, "top")], (prim, "side"))


def _mesh_part(c, prim=0) -> _Part:
    v, t = c.v, c.t
    p0, p1, p2 = v[t[:, 0]], v[t[:, 1]], v[t[:, 2]]
    nrm = np.cross(p1 - p0, p2 - p0)
    nrm /= np.linalg.norm(nrm, axis=1, keepdims=True)
    d = np.einsum("ij,ij->i", nrm, p0)
    scale = float(np.linalg.norm(v.max(0) - v.min(0)))
    # convex iff every vertex lies on the inner side of every face plane
    key = np.round(np.c_[nrm, d / scale] * 1e9).astype(np.int64)
    _, first = np.unique(key, axis=0, return_index=True)
    _, plane_of = np.unique(key, axis=0, return_inverse=True)
    names = [set() for _ in first]
    for tri, pl in enumerate(plane_of.ravel()):
        names[pl].add(c.label_names.get(int(c.labels[tri]), str(int(c.labels[tri]))))
    nrm, d = nrm[first], d[first]
    worst = max(float(np.max(v[k:k + 2048] @ nrm.T - d[None, :])) for k in range(0, len(v), 2048))
    if worst > 1e-9 * scale:
        raise NotImplementedError(
            "dem-laguerre clips cells exactly by convex parts; this TriangleMesh is not convex (a vertex lies "
            f"{worst:.3g} m outside a face plane). Non-convex meshes are not supported: write the solid as a "
            "Difference of primitives, or split it")
    return _Part([(nrm[k], float(d[k])) for k in range(len(d))], None,
                 [(prim, frozenset(names[k])) for k in range(len(d))])


def _convex_part(c, prim=0) -> _Part:
    from .containers import Box, Cylinder, TriangleMesh

    if isinstance(c, Box):
        return _box_part(c, prim)
    if isinstance(c, Cylinder):
        return _cylinder_part(c, prim)
    if isinstance(c, TriangleMesh):
        return _mesh_part(c, prim)
    raise NotImplementedError(f"dem-laguerre cannot clip by a {type(c).__name__} as a convex part "
                              "(Box, Cylinder or a convex TriangleMesh)")


def _intersect(p: _Part, q: _Part) -> _Part:
    cyl, cyl_tag = (p.cyl, p.cyl_tag) if p.cyl is not None else (q.cyl, q.cyl_tag)
    if p.cyl is not None and q.cyl is not None:
        (b1, a1, r1), (b2, a2, r2) = p.cyl, q.cyl
        off = (b2 - b1) - ((b2 - b1) @ a1) * a1
        if abs(abs(a1 @ a2) - 1.0) > 1e-12 or np.linalg.norm(off) > 1e-12 * max(r1, r2):
            raise NotImplementedError("dem-laguerre: a part bounded by two non-coaxial cylinders is not "
                                      "supported")
        cyl, cyl_tag = (p.cyl, p.cyl_tag) if r1 <= r2 else (q.cyl, q.cyl_tag)
    return _Part(p.planes + q.planes, cyl, p.tags + q.tags, cyl_tag)


def _parts(container) -> list:
    """``[(sign, _Part)]`` with solid = sum of sign * part (indicator functions)."""
    from .containers import Difference

    if isinstance(container, Difference):
        if isinstance(container.base, Difference) or any(isinstance(c, Difference) for c in container.cutters):
            raise NotImplementedError("dem-laguerre: nested Difference solids are not supported")
        base = _convex_part(container.base)
        boxes = [c.bounds for c in container.cutters]
        for i in range(len(boxes)):
            for j in range(i + 1, len(boxes)):
                if not (np.any(boxes[i][1] <= boxes[j][0]) or np.any(boxes[j][1] <= boxes[i][0])):
                    raise NotImplementedError("dem-laguerre needs the cutters of a Difference to be disjoint "
                                              "(their bounding boxes overlap)")
        return [(1.0, base)] + [(-1.0, _intersect(base, _convex_part(c, k + 1)))
                                for k, c in enumerate(container.cutters)]
    return [(1.0, _convex_part(container))]


def _pack_parts(parts, centre, scale):
    """Parts in units of ``scale`` about ``centre``, as arrays for the compiled kernels."""
    npl = np.array([len(p.planes) for _, p in parts], dtype=np.int64)
    planes = np.zeros((len(parts), max(1, npl.max()), 4))
    cyl = np.zeros((len(parts), 7))
    has = np.zeros(len(parts), dtype=np.bool_)
    for t, (_, p) in enumerate(parts):
        for k, (n, d) in enumerate(p.planes):
            planes[t, k, :3] = n
            planes[t, k, 3] = (d - n @ centre) / scale
        if p.cyl is not None:
            b, a, r = p.cyl
            cyl[t] = np.r_[(b - centre) / scale, a, r / scale]
            has[t] = True
    return np.array([s for s, _ in parts]), planes, npl, cyl, has


# ---------------------------------------------------------------------------------------------------------
# regular triangulation and facets
# ---------------------------------------------------------------------------------------------------------
def _frame(lo, hi, margin=FRAME_MARGIN, spacing=FRAME_SPACING, seed=12345):
    """Jittered grid points on the surface of the box [lo - margin, hi + margin] and up to 1 further out."""
    rng = np.random.default_rng(seed)
    lo, hi = lo - margin, hi + margin
    pts = []
    for ax in range(3):
        u, v = [k for k in range(3) if k != ax]
        nu = max(2, int(np.ceil((hi[u] - lo[u]) / spacing)) + 1)
        nv = max(2, int(np.ceil((hi[v] - lo[v]) / spacing)) + 1)
        gu, gv = np.meshgrid(np.linspace(lo[u], hi[u], nu), np.linspace(lo[v], hi[v], nv), indexing="ij")
        for side, sgn in ((lo[ax], -1.0), (hi[ax], 1.0)):
            p = np.zeros((gu.size, 3))
            p[:, u] = gu.ravel() + rng.uniform(-0.25, 0.25, gu.size) * spacing
            p[:, v] = gv.ravel() + rng.uniform(-0.25, 0.25, gu.size) * spacing
            p[:, ax] = side + sgn * rng.uniform(0.0, 1.0, gu.size)
            pts.append(p)
    return np.concatenate(pts)


def _power_vertices(pts, w, tets, eqs):
    """Orthocentres of the tetrahedra: ``|z - p_k|^2 - w_k`` equal at the 4 vertices."""
    pv = np.empty((len(tets), 3))
    flat = _orthocentres(pts, w, tets, pv)
    # flat tetrahedra (co-spherical points): the vertex of the merged facet's hyperplane h = 2 z.y + c
    pv[flat] = -eqs[flat, :3] / (2.0 * eqs[flat, 3:4])
    return pv, int(flat.sum())


@numba.njit(cache=True)
def _orthocentres(pts, w, tets, out):  # pragma: no cover - compiled
    """3x3 solve (Cramer) on edge vectors from vertex 0; returns the flags of the flat tetrahedra."""
    flat = np.zeros(len(tets), dtype=np.bool_)
    for t in range(len(tets)):
        i0 = tets[t, 0]
        q = np.empty((3, 3))
        rhs = np.empty(3)
        big = 0.0
        for k in range(3):
            ik = tets[t, k + 1]
            s2 = 0.0
            for c in range(3):
                q[k, c] = pts[ik, c] - pts[i0, c]
                s2 += q[k, c] * q[k, c]
            rhs[k] = 0.5 * (s2 - w[ik] + w[i0])
            big = max(big, s2)
        c23x = q[1, 1] * q[2, 2] - q[1, 2] * q[2, 1]
        c23y = q[1, 2] * q[2, 0] - q[1, 0] * q[2, 2]
        c23z = q[1, 0] * q[2, 1] - q[1, 1] * q[2, 0]
        c31x = q[2, 1] * q[0, 2] - q[2, 2] * q[0, 1]
        c31y = q[2, 2] * q[0, 0] - q[2, 0] * q[0, 2]
        c31z = q[2, 0] * q[0, 1] - q[2, 1] * q[0, 0]
        c12x = q[0, 1] * q[1, 2] - q[0, 2] * q[1, 1]
        c12y = q[0, 2] * q[1, 0] - q[0, 0] * q[1, 2]
        c12z = q[0, 0] * q[1, 1] - q[0, 1] * q[1, 0]
        det = q[0, 0] * c23x + q[0, 1] * c23y + q[0, 2] * c23z
        if abs(det) <= 1e-9 * big ** 1.5:
            flat[t] = True
            continue
        out[t, 0] = pts[i0, 0] + (rhs[0] * c23x + rhs[1] * c31x + rhs[2] * c12x) / det
        out[t, 1] = pts[i0, 1] + (rhs[0] * c23y + rhs[1] * c31y + rhs[2] * c12y) / det
        out[t, 2] = pts[i0, 2] + (rhs[0] * c23z + rhs[1] * c31z + rhs[2] * c12z) / det
    return flat


_EA = np.array([0, 0, 0, 1, 1, 2], dtype=np.int64)
_EB = np.array([1, 2, 3, 2, 3, 3], dtype=np.int64)


@numba.njit(cache=True)
def _walk(tets, nbr, t, a, b, away, keep, ring, m):  # pragma: no cover - compiled
    """Tetrahedra around edge (a, b) from t: count (and write into ring[m:] if m >= 0); -1 if open,
    -2 if a tetrahedron of smaller index than t is met (the ring belongs to that one)."""
    cur = t
    count = 0
    while True:
        if m >= 0:
            ring[m + count] = cur
        count += 1
        la = -1
        for k in range(4):
            if tets[cur, k] == away:
                la = k
        nxt = nbr[cur, la]
        if nxt < 0:
            return -1
        if nxt == t:
            return count
        if nxt < t:
            return -2
        new = -1
        for k in range(4):
            v = tets[nxt, k]
            if v != a and v != b and v != keep:
                new = v
        away, keep, cur = keep, new, nxt


@numba.njit(cache=True)
def _rings(tets, nbr, n_real, pv, y):  # pragma: no cover - compiled
    """Facets (edges with a real end): pairs (i < j), ring offsets, ring of tetrahedra oriented so that the
    polygon of their power vertices turns counter-clockwise about x_j - x_i; area, centre, radius."""
    T = tets.shape[0]
    pairs = np.empty((2 * T + 1, 2), dtype=np.int64)
    start = np.zeros(2 * T + 2, dtype=np.int64)
    ring = np.empty(6 * T + 1, dtype=np.int64)
    nf = 0
    m = 0
    n_open = 0
    for t in range(T):
        for e in range(6):
            a = tets[t, _EA[e]]
            b = tets[t, _EB[e]]
            if a >= n_real and b >= n_real:
                continue
            away = -1
            keep = -1
            for k in range(4):
                v = tets[t, k]
                if v != a and v != b:
                    if away < 0:
                        away = v
                    else:
                        keep = v
            cnt = _walk(tets, nbr, t, a, b, away, keep, ring, -1)
            if cnt == -1:
                n_open += 1
                continue
            if cnt < 0:
                continue
            _walk(tets, nbr, t, a, b, away, keep, ring, m)
            i, j = (a, b) if a < b else (b, a)
            # orientation
            nx = y[j, 0] - y[i, 0]
            ny = y[j, 1] - y[i, 1]
            nz = y[j, 2] - y[i, 2]
            s = _ring_area(pv, ring, m, m + cnt, nx, ny, nz)
            if s < 0:
                ring[m:m + cnt] = ring[m:m + cnt][::-1].copy()
            pairs[nf, 0] = i
            pairs[nf, 1] = j
            m += cnt
            nf += 1
            start[nf] = m
    return pairs[:nf], start[:nf + 1], ring[:m], n_open


@numba.njit(cache=True)
def _ring_area(pv, ring, s, e, nx, ny, nz):  # pragma: no cover - compiled
    """Twice the area of the polygon pv[ring[s:e]] along (nx, ny, nz) (fan from the first vertex)."""
    p = ring[s]
    acc = 0.0
    for k in range(s + 1, e - 1):
        a, b = ring[k], ring[k + 1]
        ux, uy, uz = pv[a, 0] - pv[p, 0], pv[a, 1] - pv[p, 1], pv[a, 2] - pv[p, 2]
        wx, wy, wz = pv[b, 0] - pv[p, 0], pv[b, 1] - pv[p, 1], pv[b, 2] - pv[p, 2]
        acc += nx * (uy * wz - uz * wy) + ny * (uz * wx - ux * wz) + nz * (ux * wy - uy * wx)
    return acc


@numba.njit(cache=True)
def _facet_geometry(pairs, start, ring, pv, y):  # pragma: no cover - compiled
    """Per facet: area (along the unit centre-line normal), vertex mean, radius about it."""
    nf = pairs.shape[0]
    area = np.zeros(nf)
    cen = np.zeros((nf, 3))
    rad = np.zeros(nf)
    for f in range(nf):
        i, j = pairs[f, 0], pairs[f, 1]
        nx, ny, nz = y[j, 0] - y[i, 0], y[j, 1] - y[i, 1], y[j, 2] - y[i, 2]
        nn = np.sqrt(nx * nx + ny * ny + nz * nz)
        s, e = start[f], start[f + 1]
        area[f] = 0.5 * _ring_area(pv, ring, s, e, nx / nn, ny / nn, nz / nn)
        cx = cy = cz = 0.0
        for k in range(s, e):
            cx += pv[ring[k], 0]
            cy += pv[ring[k], 1]
            cz += pv[ring[k], 2]
        cx /= e - s
        cy /= e - s
        cz /= e - s
        cen[f, 0], cen[f, 1], cen[f, 2] = cx, cy, cz
        r2 = 0.0
        for k in range(s, e):
            dx, dy, dz = pv[ring[k], 0] - cx, pv[ring[k], 1] - cy, pv[ring[k], 2] - cz
            r2 = max(r2, dx * dx + dy * dy + dz * dz)
        rad[f] = np.sqrt(r2)
    return area, cen, rad


# ---------------------------------------------------------------------------------------------------------
# exact clipping kernels
# ---------------------------------------------------------------------------------------------------------
@numba.njit(cache=True)
def _clip_halfspace(src, k, nx, ny, nz, d, dst, cut):  # pragma: no cover - compiled
    """Sutherland-Hodgman: polygon src[:k] ∩ {n . x <= d} into dst; the new (cut) points also into cut.

    Returns (vertex count, number of cut points).  An intersection is computed from the inside end to the
    outside end, so the two faces that share an edge get bitwise the same point."""
    m = 0
    c = 0
    for i in range(k):
        i2 = i + 1 if i + 1 < k else 0
        sp = nx * src[i, 0] + ny * src[i, 1] + nz * src[i, 2] - d
        sq = nx * src[i2, 0] + ny * src[i2, 1] + nz * src[i2, 2] - d
        pin = sp <= 0.0
        if pin:
            dst[m, 0] = src[i, 0]
            dst[m, 1] = src[i, 1]
            dst[m, 2] = src[i, 2]
            m += 1
        if pin != (sq <= 0.0):
            if pin:
                a, b, sa, sb = i, i2, sp, sq
            else:
                a, b, sa, sb = i2, i, sq, sp
            t = sa / (sa - sb)
            for q in range(3):
                v = src[a, q] + t * (src[b, q] - src[a, q])
                dst[m, q] = v
                cut[c, q] = v
            m += 1
            c += 1
    return m, c


@numba.njit(cache=True)
def _area_moment(poly, k, n, b, a):  # pragma: no cover - compiled
    """Area of polygon poly[:k] along unit normal n (signed) and its moment of (x - b) . a."""
    area = 0.0
    mom = 0.0
    for i in range(1, k - 1):
        ux, uy, uz = poly[i, 0] - poly[0, 0], poly[i, 1] - poly[0, 1], poly[i, 2] - poly[0, 2]
        wx, wy, wz = poly[i + 1, 0] - poly[0, 0], poly[i + 1, 1] - poly[0, 1], poly[i + 1, 2] - poly[0, 2]
        ar = 0.5 * (n[0] * (uy * wz - uz * wy) + n[1] * (uz * wx - ux * wz) + n[2] * (ux * wy - uy * wx))
        z = 0.0
        for q in range(3):
            z += ((poly[0, q] + poly[i, q] + poly[i + 1, q]) / 3.0 - b[q]) * a[q]
        area += ar
        mom += ar * z
    return area, mom


@numba.njit(cache=True)
def _segment(dphi):  # pragma: no cover - compiled
    """Area (dphi - sin dphi) / 2 of a unit-disc segment and sin^3(dphi/2), both without cancellation."""
    if dphi < 1e-2:
        x2 = dphi * dphi
        seg = dphi * x2 / 12.0 * (1.0 - x2 / 20.0 * (1.0 - x2 / 42.0 * (1.0 - x2 / 72.0)))
    else:
        seg = 0.5 * (dphi - np.sin(dphi))
    s = np.sin(0.5 * dphi)
    return seg, s * s * s


@numba.njit(cache=True)
def _clip_cylinder(poly, k, n, b, a, R, work, work2, mapped, flags):  # pragma: no cover - compiled
    """Area and moment of (x - b) . a of convex polygon poly[:k] (counter-clockwise about unit normal n)
    intersected with the infinite cylinder |(x - b) x a| <= R; exact (an ellipse in the facet plane).

    Scratch: work, work2 (>= 3k + 4 rows of 3), mapped (>= 3k + 4 rows of >= 2), flags (>= 3k + 4)."""
    if k < 3:
        return 0.0, 0.0
    c = n[0] * a[0] + n[1] * a[1] + n[2] * a[2]
    wx, wy, wz = n[1] * a[2] - n[2] * a[1], n[2] * a[0] - n[0] * a[2], n[0] * a[1] - n[1] * a[0]
    sw = np.sqrt(wx * wx + wy * wy + wz * wz)
    if sw > 1e-9:
        e2x, e2y, e2z = wx / sw, wy / sw, wz / sw
    else:  # facet perpendicular to the axis: any unit vector normal to a
        tx, ty, tz = (1.0, 0.0, 0.0) if abs(a[0]) < 0.9 else (0.0, 1.0, 0.0)
        ta = tx * a[0] + ty * a[1] + tz * a[2]
        tx, ty, tz = tx - ta * a[0], ty - ta * a[1], tz - ta * a[2]
        tn = np.sqrt(tx * tx + ty * ty + tz * tz)
        e2x, e2y, e2z = tx / tn, ty / tn, tz / tn
    # f = e2 x a: {f, e2} is an orthonormal basis of the plane normal to the axis
    fx, fy, fz = e2y * a[2] - e2z * a[1], e2z * a[0] - e2x * a[2], e2x * a[1] - e2y * a[0]
    if abs(c) < PARALLEL_COS:
        # facet parallel to the axis: the strip |(x - b) . e2| <= sqrt(R^2 - delta^2), delta = (x - b) . f
        delta = 0.0
        for i in range(k):
            delta += (poly[i, 0] - b[0]) * fx + (poly[i, 1] - b[1]) * fy + (poly[i, 2] - b[2]) * fz
        delta /= k
        h2 = R * R - delta * delta
        if h2 <= 0.0:
            return 0.0, 0.0
        h = np.sqrt(h2)
        eb = e2x * b[0] + e2y * b[1] + e2z * b[2]
        m1, _ = _clip_halfspace(poly, k, e2x, e2y, e2z, h + eb, work, mapped)
        m2, _ = _clip_halfspace(work, m1, -e2x, -e2y, -e2z, h - eb, work2, mapped)
        return _area_moment(work2, m2, n, b, a)
    # mapped coordinates X = (x - b) . f / R, Y = (x - b) . e2 / R: the cylinder is the unit disc; the map
    # keeps counter-clockwise polygons about n counter-clockwise if c > 0 and reverses them if c < 0.  The
    # polygon (reversed if c < 0) goes to work2[:k], its mapped vertices to work2[k + 1:2k + 1, :2].
    rev = c < 0.0
    off = k + 1
    for i in range(k):
        src = k - 1 - i if rev else i
        for q in range(3):
            work2[i, q] = poly[src, q]
        dx, dy, dz = poly[src, 0] - b[0], poly[src, 1] - b[1], poly[src, 2] - b[2]
        work2[off + i, 0] = (dx * fx + dy * fy + dz * fz) / R
        work2[off + i, 1] = (dx * e2x + dy * e2y + dz * e2z) / R
    m = 0  # clipped vertices into work (3D), mapped (2D), flags = 1 for an exit (an arc follows)
    for i in range(k):
        i2 = i + 1 if i + 1 < k else 0
        px, py = work2[off + i, 0], work2[off + i, 1]
        qx, qy = work2[off + i2, 0], work2[off + i2, 1]
        dx, dy = qx - px, qy - py
        C0 = px * px + py * py - 1.0
        C1 = qx * qx + qy * qy - 1.0
        pin, qin = C0 <= 0.0, C1 <= 0.0
        if pin:
            for q in range(3):
                work[m, q] = work2[i, q]
            mapped[m, 0], mapped[m, 1] = px, py
            flags[m] = 0
            m += 1
        A = dx * dx + dy * dy
        if A <= 0.0 or (pin and qin):
            continue
        B = 2.0 * (px * dx + py * dy)
        disc = B * B - 4.0 * A * C0
        if disc < 0.0:
            if pin != qin:
                disc = 0.0
            else:
                continue
        sq = np.sqrt(disc)
        qq = -0.5 * (B + sq) if B >= 0.0 else -0.5 * (B - sq)
        r1 = qq / A
        r2 = C0 / qq if qq != 0.0 else 0.0
        t1, t2 = min(r1, r2), max(r1, r2)
        nt = 0
        ta, fa, tb, fb = 0.0, 0, 0.0, 0
        if pin:  # exit
            ta, fa, nt = min(max(t2, 0.0), 1.0), 1, 1
        elif qin:  # entry
            ta, fa, nt = min(max(t1, 0.0), 1.0), 0, 1
        elif 0.0 < t1 < 1.0 and 0.0 < t2 < 1.0:  # in and out through this edge
            ta, fa, tb, fb, nt = t1, 0, t2, 1, 2
        for sidx in range(nt):
            t = ta if sidx == 0 else tb
            for q in range(3):
                work[m, q] = work2[i, q] + t * (work2[i2, q] - work2[i, q])
            mapped[m, 0], mapped[m, 1] = px + t * dx, py + t * dy
            flags[m] = fa if sidx == 0 else fb
            m += 1
    sg = -1.0 if rev else 1.0
    scale = R * R / abs(c)
    if m == 0:
        # no vertex inside and no crossing: the ellipse is inside the polygon or apart from it
        for i in range(k):
            i2 = i + 1 if i + 1 < k else 0
            if work2[off + i, 0] * work2[off + i2, 1] - work2[off + i, 1] * work2[off + i2, 0] < 0.0:
                return 0.0, 0.0
        area = np.pi * scale
        # its centre, the axis point of the plane: from vertex 0 by the in-plane offset of mapped (0, 0)
        u2x, u2y, u2z = n[1] * e2z - n[2] * e2y, n[2] * e2x - n[0] * e2z, n[0] * e2y - n[1] * e2x
        dX, dY = -work2[off, 0] * R, -work2[off, 1] * R
        z = 0.0
        for q, (eq, uq) in enumerate(((e2x, u2x), (e2y, u2y), (e2z, u2z))):
            z += (work2[0, q] + dY * eq - (dX / c) * uq - b[q]) * a[q]
        return area, area * z
    # the polygon of the clipped vertices (chords included), counter-clockwise about sg n
    area = 0.0
    mom = 0.0
    for i in range(1, m - 1):
        ux, uy, uz = work[i, 0] - work[0, 0], work[i, 1] - work[0, 1], work[i, 2] - work[0, 2]
        vx, vy, vz = work[i + 1, 0] - work[0, 0], work[i + 1, 1] - work[0, 1], work[i + 1, 2] - work[0, 2]
        ar = 0.5 * sg * (n[0] * (uy * vz - uz * vy) + n[1] * (uz * vx - ux * vz) + n[2] * (ux * vy - uy * vx))
        z = 0.0
        for q in range(3):
            z += ((work[0, q] + work[i, q] + work[i + 1, q]) / 3.0 - b[q]) * a[q]
        area += ar
        mom += ar * z
    nf = n[0] * fx + n[1] * fy + n[2] * fz
    for s in range(m):
        if flags[s] != 1:
            continue
        s2 = s + 1 if s + 1 < m else 0
        ex, ey = mapped[s, 0], mapped[s, 1]
        gx, gy = mapped[s2, 0], mapped[s2, 1]
        dphi = np.arctan2(ex * gy - ey * gx, ex * gx + ey * gy)
        if dphi < 0.0:
            dphi += 2.0 * np.pi
        seg, s3 = _segment(dphi)
        if seg <= 0.0:
            continue
        # segment centroid: at 2/3 sin^3(h) / seg from the centre on the bisector; its offset from the chord
        # midpoint mapped back into the plane (an X offset is -(R dX / c) along n x e2, whose a-part is n . f)
        phi = np.arctan2(ey, ex) + 0.5 * dphi
        dc = 2.0 / 3.0 * s3 / seg
        ox = dc * np.cos(phi) - 0.5 * (ex + gx)
        zoff = -(R * ox / c) * nf
        zmid = 0.0
        for q in range(3):
            zmid += (0.5 * (work[s, q] + work[s2, q]) - b[q]) * a[q]
        sa = seg * scale
        area += sa
        mom += sa * (zmid + zoff)
    return area, mom


@numba.njit(cache=True)
def _clip_part(poly, k, n, planes, npl, cyl, has_cyl, bufa, bufb, bufc, cut, mapped, flags):  # pragma: no cover
    """Area of polygon poly[:k] (counter-clockwise about n) ∩ one convex part (planes, then the cylinder)."""
    for i in range(k):
        bufa[i] = poly[i]
    m = k
    in_a = True
    for p in range(npl):
        nx, ny, nz, d = planes[p, 0], planes[p, 1], planes[p, 2], planes[p, 3]
        src = bufa if in_a else bufb
        out = False
        inside = True
        for i in range(m):
            s = nx * src[i, 0] + ny * src[i, 1] + nz * src[i, 2] - d
            if s > 0.0:
                out = True
            else:
                inside = False
        if not out:
            continue
        if inside:  # every vertex outside this plane
            return 0.0
        dst = bufb if in_a else bufa
        m, _ = _clip_halfspace(src, m, nx, ny, nz, d, dst, cut)
        in_a = not in_a
        if m < 3:
            return 0.0
    src = bufa if in_a else bufb
    work = bufb if in_a else bufa
    if has_cyl:
        area, _ = _clip_cylinder(src, m, n, cyl[0:3], cyl[3:6], cyl[6], work, bufc, mapped, flags)
        return area
    area, _ = _area_moment(src, m, n, cyl[0:3], cyl[3:6])
    return area


@numba.njit(cache=True)
def _clipped_areas(fidx, pairs, start, ring, pv, y, tsign, planes, npl, cyl, has_cyl):  # pragma: no cover
    out = np.zeros(len(fidx))
    kmax = 3
    for f in fidx:
        kmax = max(kmax, start[f + 1] - start[f])
    cap = kmax + planes.shape[1] + 8
    poly = np.empty((cap, 3))
    bufa = np.empty((3 * cap + 16, 3))
    bufb = np.empty((3 * cap + 16, 3))
    bufc = np.empty((3 * cap + 16, 3))
    cut = np.empty((3 * cap + 16, 3))
    mapped = np.empty((3 * cap + 16, 3))
    flags = np.empty(3 * cap + 16, dtype=np.int64)
    for q in range(len(fidx)):
        f = fidx[q]
        i, j = pairs[f, 0], pairs[f, 1]
        n = y[j] - y[i]
        n = n / np.sqrt(n @ n)
        s, e = start[f], start[f + 1]
        k = e - s
        for v in range(k):
            poly[v] = pv[ring[s + v]]
        tot = 0.0
        for t in range(len(tsign)):
            tot += tsign[t] * _clip_part(poly, k, n, planes[t], npl[t], cyl[t], has_cyl[t], bufa, bufb, bufc, cut,
                                         mapped, flags)
        out[q] = tot
    return out


@numba.njit(cache=True)
def _sort_about(pts, k, n, out, off):  # pragma: no cover - compiled
    """The convex polygon of the points pts[:k] (in a plane of unit normal n), counter-clockwise about n,
    into out[off:off + k]."""
    t = np.array([1.0, 0.0, 0.0]) if abs(n[0]) < 0.9 else np.array([0.0, 1.0, 0.0])
    u = t - (t @ n) * n
    u /= np.sqrt(u @ u)
    v = np.array([n[1] * u[2] - n[2] * u[1], n[2] * u[0] - n[0] * u[2], n[0] * u[1] - n[1] * u[0]])
    ctr = np.zeros(3)
    for i in range(k):
        ctr += pts[i]
    ctr /= k
    ang = np.empty(k)
    for i in range(k):
        dd = pts[i] - ctr
        ang[i] = np.arctan2(dd @ v, dd @ u)
    order = np.argsort(ang)
    for i in range(k):
        out[off + i] = pts[order[i]]


@numba.njit(cache=True)
def _cut_polyhedron(fv, fs, fn, nf, nx, ny, nz, d, gv, gs, gn, cut, capbuf):  # pragma: no cover - compiled
    """Polyhedron (faces fv[fs[f]:fs[f+1]], outward unit normals fn) ∩ {n . x <= d} into g*; returns the new
    face count (0: empty).  The cap face's vertices are the cut points, ordered by angle about n."""
    m = 0
    ng = 0
    nc = 0
    gs[0] = 0
    for f in range(nf):
        k = fs[f + 1] - fs[f]
        src = fv[fs[f]:fs[f + 1]]
        kk, c = _clip_halfspace(src, k, nx, ny, nz, d, gv[m:], cut[nc:])
        nc += c
        if kk >= 3:
            gn[ng] = fn[f]
            m += kk
            ng += 1
            gs[ng] = m
    # cap: distinct cut points, sorted by angle about their mean
    if nc >= 3:
        nu = 0
        for i in range(nc):
            dup = False
            for j in range(nu):
                if cut[i, 0] == capbuf[j, 0] and cut[i, 1] == capbuf[j, 1] and cut[i, 2] == capbuf[j, 2]:
                    dup = True
                    break
            if not dup:
                capbuf[nu] = cut[i]
                nu += 1
        if nu >= 3:
            nvec = np.array([nx, ny, nz])
            _sort_about(capbuf, nu, nvec, gv, m)
            m += nu
            gn[ng] = nvec
            ng += 1
            gs[ng] = m
    return ng


@numba.njit(cache=True)
def _cell_volumes(cells, cstart, cfacet, csign, pairs, start, ring, pv, y, tsign, planes, npl, cyl,
                  has_cyl):  # pragma: no cover - compiled
    """Exact volume of each listed cell ∩ the solid (sum of signed parts).  Buffers grow as needed."""
    out = np.zeros(len(cells))
    A = np.empty((512, 3))
    As = np.zeros(129, dtype=np.int64)
    An = np.empty((128, 3))
    B = np.empty((512, 3))
    Bs = np.zeros(129, dtype=np.int64)
    Bn = np.empty((128, 3))
    cut = np.empty((264, 3))
    capbuf = np.empty((264, 3))
    bufa = np.empty((512, 3))
    bufb = np.empty((512, 3))
    mapped = np.empty((512, 3))
    flags = np.empty(512, dtype=np.int64)
    for q in range(len(cells)):
        i = cells[q]
        f0 = cstart[i]
        nf0 = cstart[i + 1] - f0
        nv0 = 0
        for g in range(f0, f0 + nf0):
            nv0 += start[cfacet[g] + 1] - start[cfacet[g]]
        total = 0.0
        for t in range(len(tsign)):
            if A.shape[0] < nv0 + 8:
                A = np.empty((2 * nv0 + 8, 3))
            if As.shape[0] < nf0 + 2:
                As = np.zeros(2 * nf0 + 2, dtype=np.int64)
                An = np.empty((2 * nf0 + 2, 3))
            m = 0  # load the cell: faces counter-clockwise about their outward normals
            for g in range(nf0):
                f = cfacet[f0 + g]
                sg = csign[f0 + g]
                s, e = start[f], start[f + 1]
                k = e - s
                for v in range(k):
                    src = ring[s + v] if sg > 0 else ring[e - 1 - v]
                    A[m + v, 0], A[m + v, 1], A[m + v, 2] = pv[src, 0], pv[src, 1], pv[src, 2]
                a0, a1 = pairs[f, 0], pairs[f, 1]
                nx, ny, nz = y[a1, 0] - y[a0, 0], y[a1, 1] - y[a0, 1], y[a1, 2] - y[a0, 2]
                nn = sg / np.sqrt(nx * nx + ny * ny + nz * nz)
                An[g, 0], An[g, 1], An[g, 2] = nx * nn, ny * nn, nz * nn
                m += k
                As[g + 1] = m
            As[0] = 0
            nf = nf0
            for p in range(npl[t]):
                nx, ny, nz, d = planes[t, p, 0], planes[t, p, 1], planes[t, p, 2], planes[t, p, 3]
                out_any = False
                in_any = False
                for v in range(As[nf]):
                    if nx * A[v, 0] + ny * A[v, 1] + nz * A[v, 2] - d > 0.0:
                        out_any = True
                    else:
                        in_any = True
                if not out_any:
                    continue
                if not in_any:
                    nf = 0
                    break
                # room for the cut: every face gains at most one vertex, the cap has at most 2 per face
                need = As[nf] + 3 * nf + 8
                if B.shape[0] < need:
                    B = np.empty((2 * need, 3))
                if Bs.shape[0] < nf + 3:
                    Bs = np.zeros(2 * nf + 4, dtype=np.int64)
                    Bn = np.empty((2 * nf + 4, 3))
                if cut.shape[0] < 2 * nf + 8:
                    cut = np.empty((4 * nf + 8, 3))
                    capbuf = np.empty((4 * nf + 8, 3))
                nf = _cut_polyhedron(A, As, An, nf, nx, ny, nz, d, B, Bs, Bn, cut, capbuf)
                A, B = B, A
                As, Bs = Bs, As
                An, Bn = Bn, An
                if nf < 4:
                    nf = 0
                    break
            if nf == 0:
                continue
            vol = 0.0
            if has_cyl[t]:
                b = cyl[t, 0:3]
                a = cyl[t, 3:6]
                kmx = 3
                for g in range(nf):
                    kmx = max(kmx, As[g + 1] - As[g])
                if bufa.shape[0] < 3 * kmx + 16:
                    bufa = np.empty((6 * kmx + 16, 3))
                    bufb = np.empty((6 * kmx + 16, 3))
                    mapped = np.empty((6 * kmx + 16, 3))
                    flags = np.empty(6 * kmx + 16, dtype=np.int64)
                for g in range(nf):
                    na = An[g, 0] * a[0] + An[g, 1] * a[1] + An[g, 2] * a[2]
                    if abs(na) < 1e-15:
                        continue
                    _, mom = _clip_cylinder(A[As[g]:As[g + 1]], As[g + 1] - As[g], An[g], b, a, cyl[t, 6], bufa,
                                            bufb, mapped, flags)
                    vol += na * mom
            else:
                for g in range(nf):
                    ar, _ = _area_moment(A[As[g]:As[g + 1]], As[g + 1] - As[g], An[g], y[i], An[g])
                    v0 = As[g]
                    h = (A[v0, 0] - y[i, 0]) * An[g, 0] + (A[v0, 1] - y[i, 1]) * An[g, 1] \
                        + (A[v0, 2] - y[i, 2]) * An[g, 2]
                    vol += ar * h / 3.0
            total += tsign[t] * vol
        out[q] = total
    return out


# ---------------------------------------------------------------------------------------------------------
# face areas: the part of a named face of the solid that each clipped cell covers
# ---------------------------------------------------------------------------------------------------------
@numba.njit(cache=True)
def _load_halfspaces(i, cstart, cfacet, csign, pairs, start, ring, pv, y, nrm, d):  # pragma: no cover
    """The half-spaces nrm . z <= d of power cell i (outward facet normals); returns their count."""
    f0 = cstart[i]
    nf = cstart[i + 1] - f0
    for g in range(nf):
        f = cfacet[f0 + g]
        a0, a1 = pairs[f, 0], pairs[f, 1]
        nx, ny, nz = y[a1, 0] - y[a0, 0], y[a1, 1] - y[a0, 1], y[a1, 2] - y[a0, 2]
        nn = csign[f0 + g] / np.sqrt(nx * nx + ny * ny + nz * nz)
        nrm[g, 0], nrm[g, 1], nrm[g, 2] = nx * nn, ny * nn, nz * nn
        v = pv[ring[start[f]]]
        d[g] = nrm[g, 0] * v[0] + nrm[g, 1] * v[1] + nrm[g, 2] * v[2]
    return nf


@numba.njit(cache=True)
def _section(i, cstart, cfacet, pairs, start, ring, pv, n, dd, cut, poly):  # pragma: no cover - compiled
    """Polygon of power cell i ∩ the plane n . z = dd, counter-clockwise about n, into poly; its vertex count.

    The crossing of an edge is computed from its end below the plane to the end above, so that the two
    facets sharing the edge give bitwise the same point (duplicates are then dropped exactly)."""
    nc = 0
    for g in range(cstart[i], cstart[i + 1]):
        f = cfacet[g]
        s, e = start[f], start[f + 1]
        k = e - s
        for v in range(k):
            p, q = ring[s + v], ring[s + (v + 1) % k]
            sp = n[0] * pv[p, 0] + n[1] * pv[p, 1] + n[2] * pv[p, 2] - dd
            sq = n[0] * pv[q, 0] + n[1] * pv[q, 1] + n[2] * pv[q, 2] - dd
            if (sp <= 0.0) == (sq <= 0.0):
                continue
            if sq <= 0.0:
                p, q, sp, sq = q, p, sq, sp
            t = sp / (sp - sq)
            x0 = pv[p, 0] + t * (pv[q, 0] - pv[p, 0])
            x1 = pv[p, 1] + t * (pv[q, 1] - pv[p, 1])
            x2 = pv[p, 2] + t * (pv[q, 2] - pv[p, 2])
            dup = False
            for c in range(nc):
                if cut[c, 0] == x0 and cut[c, 1] == x1 and cut[c, 2] == x2:
                    dup = True
                    break
            if not dup:
                if nc >= cut.shape[0]:
                    return -1
                cut[nc, 0], cut[nc, 1], cut[nc, 2] = x0, x1, x2
                nc += 1
    if nc < 3:
        return 0
    _sort_about(cut, nc, n, poly, 0)
    return nc


@numba.njit(cache=True)
def _face_areas(cells, cstart, cfacet, csign, pairs, start, ring, pv, y, is_plane, surf, psign, pplanes, pnpl,
                pcyl, phas):  # pragma: no cover - compiled
    """Area of the face surface inside each listed cell ∩ the solid.

    The surface is the plane ``surf[:3] . z = surf[3]`` (is_plane) or the cylinder ``surf`` = (b, a, R).
    Parts t (sign psign[t], planes pplanes[t, :pnpl[t]], cylinder pcyl[t] if phas[t]) bound the face: the
    face's own plane or cylinder is not among them."""
    out = np.zeros(len(cells))
    mx = 8
    for q in range(len(cells)):
        mx = max(mx, cstart[cells[q] + 1] - cstart[cells[q]])
    nrm = np.empty((mx + pplanes.shape[1] + 1, 3))
    dv = np.empty(mx + pplanes.shape[1] + 1)
    cut = np.empty((4 * mx + 64, 3))
    poly = np.empty((4 * mx + 64, 3))
    cap = 3 * (4 * mx + 64 + pplanes.shape[1]) + 16
    bufa = np.empty((cap, 3))
    bufb = np.empty((cap, 3))
    bufc = np.empty((cap, 3))
    cutb = np.empty((cap, 3))
    mapped = np.empty((cap, 3))
    flags = np.empty(cap, dtype=np.int64)
    n = surf[0:3].copy()
    for q in range(len(cells)):
        i = cells[q]
        tot = 0.0
        if is_plane:
            k = _section(i, cstart, cfacet, pairs, start, ring, pv, n, surf[3], cut, poly)
            if k < 0:
                raise RuntimeError("dem-laguerre: a cell section has more vertices than expected")
            if k < 3:
                continue
            for t in range(len(psign)):
                tot += psign[t] * _clip_part(poly, k, n, pplanes[t], pnpl[t], pcyl[t], phas[t], bufa, bufb, bufc,
                                             cutb, mapped, flags)
        else:
            nf = _load_halfspaces(i, cstart, cfacet, csign, pairs, start, ring, pv, y, nrm, dv)
            for t in range(len(psign)):
                for p in range(pnpl[t]):
                    nrm[nf + p, 0] = pplanes[t, p, 0]
                    nrm[nf + p, 1] = pplanes[t, p, 1]
                    nrm[nf + p, 2] = pplanes[t, p, 2]
                    dv[nf + p] = pplanes[t, p, 3]
                tot += psign[t] * cylinder_area(nrm, dv, nf + pnpl[t], surf[0:3], surf[3:6], surf[6])
        out[q] = max(tot, 0.0)
    return out


def _face_owner(container, name):
    """(primitive index, the face's name within that primitive) of a face name of ``container``."""
    from .containers import Difference, TriangleMesh

    prims = [container] if not isinstance(container, Difference) else [container.base, *container.cutters]
    owners = [k for k, p in enumerate(prims) if name in p.face_names]
    if len(owners) != 1:
        container.face_distance(name, np.zeros((1, 3)))  # the container's own error: unknown or ambiguous
        raise KeyError(f"unknown face {name!r}")
    p = prims[owners[0]]
    return owners[0], (name if isinstance(p, TriangleMesh) else p._canonical(name))


def _face_plans(container, parts, names) -> dict:
    """How to integrate a named face over the cells: ``[(is_plane, surface, [(sign, part index, drop)])]``.

    A face of the base (or of a single convex solid) is its surface inside the signed sum of all parts; a face
    of cutter k is its surface inside part k (base ∩ cutter k) alone.  ``drop`` is the index of the face's
    own plane in that part (not a constraint on it), or -1 for a cylindrical face."""
    def plans(name):
        prim, canon = _face_owner(container, name)
        own = parts[0][1] if prim == 0 else parts[prim][1]
        uses = list(range(len(parts))) if prim == 0 else [prim]
        out = []
        for k, tag in enumerate(own.tags):
            if tag[0] != prim or not (tag[1] == canon or (isinstance(tag[1], frozenset) and canon in tag[1])):
                continue
            if isinstance(tag[1], frozenset) and len(tag[1]) > 1:
                raise NotImplementedError(f"dem-laguerre: face {name!r} shares a plane with face(s) "
                                          f"{', '.join(sorted(tag[1] - {canon}))}: its area per cell is not "
                                          "supported (give each planar facet of the mesh one face label)")
            n, d = own.planes[k]
            use = []
            for t in uses:
                sign, part = parts[t]
                drop = part.tags.index(tag)
                use.append((sign if prim == 0 else 1.0, t, drop))
            out.append((True, (n, d), use))
        if own.cyl is not None and own.cyl_tag == (prim, canon):
            b, a, R = own.cyl
            use = []
            for t in uses:
                sign, part = parts[t]
                if part.cyl_tag != own.cyl_tag and part.cyl is not None and part.cyl[2] < R:
                    continue  # a coaxial cylinder of smaller radius in this part: the surface lies outside it
                use.append((sign if prim == 0 else 1.0, t, -1))
            out.append((False, own.cyl, use))
        if not out:
            raise NotImplementedError(f"dem-laguerre: no plane or cylinder of the solid carries face {name!r}")
        return out

    return {name: plans(name) for name in names}


def _run_face(plan, cells, cell_lists, tess, parts, centre, scale, y, rad) -> tuple:
    """Area (len(cells),) [scale^2] of one named face in each listed cell, and the cell-to-face geometric
    factor ``sum_s a_s / h_s`` [scale] over the face's surfaces s (module docstring, "Face electrodes")."""
    cstart, cfacet, csign = cell_lists
    pairs, start, ring, pv, pts = tess
    area = np.zeros(len(cells))
    shape = np.zeros(len(cells))
    for is_plane, surface, use in plan:
        # a plane face is clipped by its parts' other planes and cylinder; a cylinder face by their planes only
        # (the part's cylinder is the face's own, or a coaxial larger one that contains it)
        sub = [(sign, _Part([q for k, q in enumerate(parts[t][1].planes) if k != drop],
                            parts[t][1].cyl if is_plane else None)) for sign, t, drop in use]
        if not sub:
            continue
        psign, pplanes, pnpl, pcyl, phas = _pack_parts(sub, centre, scale)
        yc = y[cells]
        if is_plane:
            n, d = surface
            surf = np.r_[n, (d - n @ centre) / scale]
            h = np.abs(yc @ n - surf[3])
        else:
            b, a, R = surface
            surf = np.r_[(b - centre) / scale, a, R / scale]
            rel = yc - surf[:3]
            rho = np.linalg.norm(rel - np.outer(rel @ a, a), axis=1)
            R = surf[6]
            # R |ln(rho / R)|: the exact length of the radial (log) field, to second order that of any field
            # at a cylindrical equipotential; the straight distance for centres nearer the axis than R / 2
            h = np.where(rho > 0.5 * R, R * np.abs(np.log(np.maximum(rho, 0.5 * R) / R)), np.abs(rho - R))
        h = np.maximum(h, DISTANCE_FLOOR * rad[cells])
        a_s = _face_areas(cells, cstart, cfacet, csign, pairs, start, ring, pv, pts, is_plane, surf, psign, pplanes,
                          pnpl, pcyl, phas)
        area += a_s
        shape += a_s / h
    return area, shape


# ---------------------------------------------------------------------------------------------------------
# the tessellation of a packing, clipped by the solid
# ---------------------------------------------------------------------------------------------------------
@dataclass(frozen=True)
class Cells:
    """The clipped power cells of a packing [SI].

    pairs (m, 2) int64 i < j: cells sharing a facet of clipped area > AREA_FLOOR rbar^2; area_m2 (m,) that
    clipped area; distance_m (m,) ``|x_i - x_j|``; volume_m3 (n,) clipped cell volumes; normal (m, 3) unit
    ``(x_j - x_i) / d_ij``; full_area_m2 (m,) unclipped facet areas; empty (n,) bool: empty power cell;
    faces: ``{face name: (cells (k,) int64, area_m2 (k,), distance_m (k,))}``, the area of each named face of
    the solid that each cell covers (cells with area > AREA_FLOOR rbar^2), exact for plane and cylinder faces,
    and the effective centre-to-face distance (module docstring, "Face electrodes");
    stats: counts and timings.
    """

    pairs: np.ndarray
    area_m2: np.ndarray
    distance_m: np.ndarray
    volume_m3: np.ndarray
    normal: np.ndarray
    full_area_m2: np.ndarray
    empty: np.ndarray
    faces: dict
    stats: dict


def tessellate(x, r, container, faces=None) -> Cells:
    """Power cells of spheres (centres ``x`` (n, 3), radii ``r`` (n,) [m]) clipped by ``container``.

    faces : the named faces of the solid whose area per cell to compute (default: all of them; ``()``: none).
    """
    import time

    t0 = time.perf_counter()
    x = np.ascontiguousarray(x, dtype=float)
    r = np.ascontiguousarray(r, dtype=float)
    n = len(x)
    parts = _parts(container)
    rbar = float(r.mean())
    centre = x.mean(axis=0)
    y = (x - centre) / rbar
    lo, hi = (np.asarray(b, float) for b in container.bounds)
    lo = np.minimum((lo - centre) / rbar, y.min(axis=0))
    hi = np.maximum((hi - centre) / rbar, y.max(axis=0))
    tsign, planes, npl, cyl, has_cyl = _pack_parts(parts, centre, rbar)
    extent = float(np.max(hi - lo))
    # the frame must lie farther (in power distance) from every point of the solid than the nearest element;
    # 4 rbar suffices for a packing; a sparse cloud of spheres gets a frame farther out
    attempts = 0
    for margin in (FRAME_MARGIN, FRAME_MARGIN + extent, FRAME_MARGIN + 8.0 * extent):
        attempts += 1
        pts = np.ascontiguousarray(np.concatenate([y, _frame(lo, hi, margin, max(FRAME_SPACING, margin))]))
        w = np.concatenate([(r / rbar) ** 2, np.zeros(len(pts) - n)])
        lift = np.c_[pts, np.einsum("ij,ij->i", pts, pts) - w]
        hull = ConvexHull(lift)
        low = hull.equations[:, 3] < 0.0
        tets = np.ascontiguousarray(hull.simplices[low].astype(np.int64))
        remap = np.full(len(low), -1, dtype=np.int64)
        remap[low] = np.arange(int(low.sum()))
        nbr = np.ascontiguousarray(remap[hull.neighbors[low]])
        pv, n_flat = _power_vertices(pts, w, tets, hull.equations[low])
        pairs, start, ring, n_open = _rings(tets, nbr, n, pv, pts)
        if n_open:
            raise RuntimeError(f"dem-laguerre: {n_open} edges at a real element have an open ring of "
                               "tetrahedra (a real cell is unbounded): the dummy frame failed")
        area, cen, rad = _facet_geometry(pairs, start, ring, pv, pts)
        # clip the facets: wholly inside (full area), wholly outside (0), or exactly
        sd = container.sdf(cen * rbar + centre) / rbar
        clipped = np.where(sd <= -(rad + _TOL), area, 0.0)
        near = np.nonzero(np.abs(sd) < rad + _TOL)[0]
        clipped[near] = _clipped_areas(near, pairs, start, ring, pv, pts, tsign, planes, npl, cyl, has_cyl)
        clipped[clipped < AREA_FLOOR] = 0.0
        real = pairs[:, 1] < n
        leak = clipped[~real]
        if not (len(leak) and leak.max() > 0.0):
            break
    else:
        raise RuntimeError(f"dem-laguerre: a dummy cell reaches into the solid (facet area {leak.max():.3g} "
                           "rbar^2) even with a far frame: do the spheres fill the container?")
    t_clip = time.perf_counter() - t0

    # volumes: pyramids from x_i on wholly interior cells, exact polyhedron clipping on the others
    nrm = pts[pairs[:, 1]] - pts[pairs[:, 0]]
    dist = np.linalg.norm(nrm, axis=1)
    nrm /= dist[:, None]
    hi_ = np.einsum("ij,ij->i", cen - pts[pairs[:, 0]], nrm)
    hj_ = np.einsum("ij,ij->i", pts[pairs[:, 1]] - cen, nrm)
    reach_i = np.linalg.norm(cen - pts[pairs[:, 0]], axis=1) + rad
    reach_j = np.linalg.norm(cen - pts[pairs[:, 1]], axis=1) + rad
    creach = np.zeros(n)
    np.maximum.at(creach, pairs[:, 0], reach_i)
    np.maximum.at(creach, pairs[real, 1], reach_j[real])
    vol = (np.bincount(pairs[:, 0], area * hi_, n) + np.bincount(pairs[real, 1], area[real] * hj_[real], n)) / 3.0
    csd = container.sdf(x) / rbar
    bcells = np.nonzero(csd > -(creach + _TOL))[0]
    owner = np.concatenate([pairs[:, 0], pairs[real, 1]])
    fid = np.concatenate([np.arange(len(pairs)), np.nonzero(real)[0]])
    sgn = np.concatenate([np.ones(len(pairs)), -np.ones(int(real.sum()))])
    order = np.argsort(owner, kind="stable")
    cstart = np.zeros(n + 1, dtype=np.int64)
    cstart[1:] = np.cumsum(np.bincount(owner, minlength=n))
    vol[bcells] = _cell_volumes(bcells, cstart, fid[order], sgn[order], pairs, start, ring, pv, pts, tsign, planes,
                                npl, cyl, has_cyl)
    vol = np.maximum(vol, 0.0)
    t_vol = time.perf_counter() - t0 - t_clip

    # the named faces: cells whose bounding ball meets the face's surface
    names = tuple(faces) if faces is not None else tuple(
        f for f in container.face_names if container.face_names.count(f) == 1)  # (an ambiguous name: none)
    plans = _face_plans(container, parts, names) if names else {}
    face_area = {}
    cell_lists = (cstart, fid[order], sgn[order])
    tess = (pairs, start, ring, pv, pts)
    for name, plan in plans.items():
        near_face = np.nonzero(container.face_distance(name, x) / rbar <= creach + _TOL)[0]
        a, shape = _run_face(plan, near_face, cell_lists, tess, parts, centre, rbar, y, r / rbar)
        hit = a > AREA_FLOOR
        face_area[name] = (near_face[hit].astype(np.int64), a[hit] * rbar**2, (a[hit] / shape[hit]) * rbar)
    t_faces = time.perf_counter() - t0 - t_clip - t_vol

    empty = np.ones(n, dtype=bool)
    empty[tets[tets < n]] = False
    keep = real & (clipped > 0.0)
    stats = {"n_dummy": len(pts) - n, "n_tetrahedra": len(tets), "n_flat_tetrahedra": n_flat,
             "n_facets": int(real.sum()), "n_branches": int(keep.sum()), "n_near_facets": len(near),
             "n_boundary_cells": len(bcells), "n_empty_cells": int(empty.sum()),
             "frame_attempts": attempts, "facets_s": t_clip, "volume_s": t_vol, "faces_s": t_faces,
             "wall_s": time.perf_counter() - t0}
    return Cells(pairs[keep].copy(), clipped[keep] * rbar**2, dist[keep] * rbar, vol * rbar**3, nrm[keep],
                 area[keep] * rbar**2, empty, face_area, stats)


# ---------------------------------------------------------------------------------------------------------
# the transport graph and the crack rule
# ---------------------------------------------------------------------------------------------------------
@dataclass(frozen=True)
class LaguerreGraph(TransportGraph):
    """:class:`~dem.surfaces.TransportGraph` of ``dem-laguerre``, with what :meth:`after_breakage` needs.

    bonds : (nb, 2) the domain's bonds when the graph was built (``alive`` flags refer to them).
    faces : ``{face name: (elements (k,), area_m2 (k,), distance_m (k,))}``: the area of each named face of
    the solid in each cell, and the element centre's distance to the face (for :func:`dem.face_electrode`).
    witness : (m,) per pair, its witness order ``L_ik``: 1, 2, 3 bonds; 0 if none within 3 (module docstring).
    area_m2, distance_m : (m,) clipped facet area and centre distance (``shape_m = area_m2 / distance_m``).
    """

    bonds: np.ndarray = None
    witness: np.ndarray = None
    area_m2: np.ndarray = None
    distance_m: np.ndarray = None
    faces: dict = None

    def after_breakage(self, alive) -> LaguerreGraph:
        """The graph once the bonds flagged ``False`` in ``alive`` (one flag per bond of :attr:`bonds`, the
        domain's bonds at build time) have broken, by the witness rule of the module docstring.  All alive:
        this very graph.  Pairs are only ever removed, so call it on the graph as built."""
        alive = np.asarray(alive, dtype=bool)
        if alive.shape != (len(self.bonds),):
            raise ValueError(f"alive must hold one flag per domain bond ({len(self.bonds)}), got shape "
                             f"{alive.shape}")
        if alive.all():
            return self
        keep = conducting(self.n, self.bonds, alive, self.pairs, self.witness)
        return LaguerreGraph(self.pairs[keep], self.shape_m[keep], self.volume_m3, self.model, self.bonds,
                             self.witness[keep], self.area_m2[keep], self.distance_m[keep], self.faces)


def _csr(n, bonds):
    b = np.asarray(bonds, dtype=np.int64).reshape(-1, 2)
    a = sp.coo_matrix((np.ones(2 * len(b)), (np.r_[b[:, 0], b[:, 1]], np.r_[b[:, 1], b[:, 0]])), shape=(n, n))
    a = a.tocsr()
    a.sum_duplicates()
    a.sort_indices()
    return a.indptr.astype(np.int64), a.indices.astype(np.int64)


@numba.njit(cache=True)
def _has(indptr, indices, i, k):  # pragma: no cover - compiled
    lo, hi = indptr[i], indptr[i + 1]
    while lo < hi:  # binary search in the sorted row i
        mid = (lo + hi) // 2
        v = indices[mid]
        if v == k:
            return True
        if v < k:
            lo = mid + 1
        else:
            hi = mid
    return False


@numba.njit(cache=True)
def _path_orders(indptr, indices, pairs, limit):  # pragma: no cover - compiled
    """Per pair (i, k): length of the shortest bond path between i and k if <= limit[pair] (<= 3), else 0."""
    out = np.zeros(len(pairs), dtype=np.int64)
    for p in range(len(pairs)):
        i, k = pairs[p, 0], pairs[p, 1]
        lim = limit[p]
        if lim >= 1 and _has(indptr, indices, i, k):
            out[p] = 1
            continue
        if lim < 2:
            continue
        found = False
        for a in range(indptr[i], indptr[i + 1]):
            if _has(indptr, indices, indices[a], k):
                found = True
                break
        if found:
            out[p] = 2
            continue
        if lim < 3:
            continue
        for a in range(indptr[i], indptr[i + 1]):
            j = indices[a]
            for b in range(indptr[k], indptr[k + 1]):
                if _has(indptr, indices, j, indices[b]):
                    found = True
                    break
            if found:
                break
        if found:
            out[p] = 3
    return out


def witness_orders(n, bonds, pairs, max_order=MAX_WITNESS) -> np.ndarray:
    """Per pair (i, k): the length of the shortest path of ``bonds`` joining i and k, 0 if over ``max_order``."""
    indptr, indices = _csr(n, bonds)
    return _path_orders(indptr, indices, np.asarray(pairs, np.int64), np.full(len(pairs), max_order, np.int64))


def conducting(n, bonds, alive, pairs, witness) -> np.ndarray:
    """Per pair: does it conduct once the bonds not ``alive`` have broken (the rule of the module docstring)."""
    bonds = np.asarray(bonds, dtype=np.int64).reshape(-1, 2)
    indptr, indices = _csr(n, bonds[alive])
    now = _path_orders(indptr, indices, np.asarray(pairs, np.int64), np.asarray(witness, np.int64))
    keep = (now > 0) & (now <= witness)
    zero = witness == 0
    if np.any(zero):
        # a facet with no witness path: cut once a broken bond touches i, k or a facet neighbour of theirs
        broken = bonds[~alive]
        touched = np.zeros(n, dtype=bool)
        touched[broken.ravel()] = True
        adj = sp.coo_matrix((np.ones(2 * len(pairs)), (np.r_[pairs[:, 0], pairs[:, 1]],
                                                        np.r_[pairs[:, 1], pairs[:, 0]])), shape=(n, n)).tocsr()
        near = touched | (adj @ touched.astype(float) > 0)
        keep[zero] = ~(near[pairs[zero, 0]] | near[pairs[zero, 1]])
    return keep


def laguerre_model(domain, container=None) -> LaguerreGraph:
    """``dem-laguerre``: branches on the facets of the clipped power cells (module docstring)."""
    if container is None:
        raise ValueError("dem-laguerre clips the cells by the solid: pass the packed solid as container "
                         "(build(domain, 'dem-laguerre', container)); container is None")
    cells = tessellate(domain.x, domain.r, container)
    bonds = np.zeros((0, 2), dtype=np.int64) if domain.bonds is None else domain.bonds
    witness = witness_orders(domain.n, bonds, cells.pairs)
    shape = cells.area_m2 / cells.distance_m
    return LaguerreGraph(cells.pairs, shape, cells.volume_m3, "dem-laguerre", bonds.copy(), witness,
                         cells.area_m2, cells.distance_m, dict(cells.faces))
