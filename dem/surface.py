"""Solids bounded by a closed triangulated surface (any CAD part, a STEP file): checks, orientation, distances.

A :class:`TriangleMesh` is a container like the primitives (``bounds``, ``volume``, ``sdf``, named faces), for
a surface that is closed, edge-manifold, consistently oriented with its normals out of the solid, and free of
self-intersections (all checked when it is built, with errors that say what is wrong).

Distances are exact for the triangulated surface:

- bulk queries (``sdf``, ``sdf_gradient``, ``face_distance``: the packing's first draws, the tessellation's
  tests, the quality report) go to libigl's AABB tree (``igl.signed_distance``, the sign from the
  angle-weighted pseudo-normal of the closest feature, Baerentzen and Aanaes 2005), ~2 us a point;
- the packing's per-iteration wall forces use :meth:`TriangleMesh.near`: a wall list, like the pair Verlet
  list.  For points ``x0`` that move at most ``delta`` before the next rebuild, the triangles within
  ``|sdf(x0)| + 2 delta`` of ``x0`` hold the closest one of every later position (the distance is
  1-Lipschitz), so the exact closest point over those few candidates is the exact closest point over the
  whole surface.  The list takes ``delta`` = the skin, twice the Verlet criterion's ``skin / 2``, since a
  rebuild is detected one step after it is due.

A curved CAD face is represented by its triangles: the triangulation size sets the geometric error, of order
``h^2 / R``; ``cad_volume_m3`` and ``cad_face_areas_m2`` (given by ``geometry``) let it be reported.  A
:class:`TrueSurface` (also given by ``geometry``, from the CAD kernel at the triangulation's vertices) carries
the CAD surface itself to second order: which CAD surface each triangle lies on, the exact outward normal and
shape tensor at each of its corners and each surface's CAD area.  With it, dem-laguerre measures its face
branches to the CAD surface rather than to the triangles (:mod:`dem.laguerre.curved`), and
:meth:`TriangleMesh.deviation_m` estimates how far each triangle lies from the CAD surface.
"""

from __future__ import annotations

from dataclasses import dataclass

import igl
import numba
import numpy as np

from .containers import snap

#: |winding number - 1| (inside) or |winding number| (outside) above this, just off the surface: refused
WINDING_TOL = 0.25


def _as_points(x) -> np.ndarray:
    x = np.asarray(x, dtype=float)
    if x.ndim != 2 or x.shape[1] != 3:
        raise ValueError(f"points must have shape (k, 3), got {x.shape}")
    return x


def _edges(t: np.ndarray):
    """Undirected edge id of each triangle side (ab, bc, ca) and how many triangles share each edge."""
    e = np.concatenate([t[:, [0, 1]], t[:, [1, 2]], t[:, [2, 0]]])
    _, inv, counts = np.unique(np.sort(e, axis=1), axis=0, return_inverse=True, return_counts=True)
    return inv.reshape(3, -1).T, counts


#: the most cells a :class:`SphereGrid` tabulates its runs for (8 bytes a cell)
DENSE_CELLS = 1 << 22


class SphereGrid:
    """Bounding spheres (``centre`` (m, 3), ``reach`` (m,)) binned by centre on a grid of cells
    ``2 max(reach)`` wide, for :func:`triangles_near`."""

    def __init__(self, centre, reach):
        self.centre = np.ascontiguousarray(centre, dtype=float)
        self.reach = np.ascontiguousarray(reach, dtype=float)
        self.reach_max = float(self.reach.max()) if len(self.reach) else 0.0
        self.h = 2.0 * self.reach_max if self.reach_max > 0 else 1.0
        self.lo = self.centre.min(axis=0) if len(self.centre) else np.zeros(3)
        cell = np.floor((self.centre - self.lo) / self.h).astype(np.int64)
        self.dims = cell.max(axis=0) + 1 if len(cell) else np.ones(3, dtype=np.int64)
        keys = cell[:, 0] + self.dims[0] * (cell[:, 1] + self.dims[1] * cell[:, 2])
        self.order = np.argsort(keys, kind="stable")
        self.keys = np.ascontiguousarray(keys[self.order])
        self.centre_in_order = np.ascontiguousarray(self.centre[self.order])  # read in the order searched
        self.reach_in_order = np.ascontiguousarray(self.reach[self.order])
        # where each cell's run of keys starts (a table of every cell, where there are at most DENSE_CELLS):
        # a row of cells is then two reads instead of two binary searches; empty: search the keys
        cells = int(np.prod(self.dims))
        self.first = (np.searchsorted(self.keys, np.arange(cells + 1)) if cells <= DENSE_CELLS
                      else np.zeros(0, dtype=np.int64))


def triangles_near(grid: SphereGrid, points, radius) -> tuple[np.ndarray, np.ndarray]:
    """CSR lists ``(ptr, cand)`` of the triangles whose bounding sphere (``grid``) meets each ball (``points``
    (k, 3), ``radius`` (k,)): ``cand[ptr[i]:ptr[i + 1]]``, each list sorted.

    Compiled: the grid's cells within ``radius + max(reach)`` of each point, then the exact test
    ``|centre - point| <= radius + reach``.  It replaced a k-d tree's ball query (a Python list per point)
    with the same test after it: the same lists, 0.55 -> 0.25 s of a 20 000-element STEP rod's packing."""
    points = np.ascontiguousarray(points, dtype=float)
    radius = np.ascontiguousarray(np.broadcast_to(np.asarray(radius, dtype=float), (len(points),)))
    g = grid
    args = (points, radius, g.centre_in_order, g.reach_in_order, g.reach_max, g.lo, g.h, g.dims, g.order, g.keys,
            g.first)
    ptr = np.zeros(len(points) + 1, dtype=np.int64)
    cand = _spheres_meeting(*args, ptr, np.empty(16 * len(points) + 16, dtype=np.int64))
    return ptr, cand


@numba.njit(cache=True)
def _spheres_meeting(points, radius, centre, reach, reach_max, lo, h, dims, order, keys, first, ptr,
                     cand):  # pragma: no cover - compiled
    """The spheres meeting each ball, sorted, into ``cand[ptr[i]:ptr[i + 1]]`` (one pass: ``cand`` doubled
    when full); return ``cand`` cut to its length.  ``centre`` and ``reach`` are in the grid's ``order``."""
    c0 = np.empty(3, dtype=np.int64)
    c1 = np.empty(3, dtype=np.int64)
    at = 0
    for i in range(points.shape[0]):
        px, py, pz = points[i, 0], points[i, 1], points[i, 2]
        big = (radius[i] + reach_max) * (1.0 + 1e-9)  # the cells' bounds, a little wide against round-off
        for k in range(3):
            c0[k] = max(int(np.floor((points[i, k] - big - lo[k]) / h)), 0)
            c1[k] = min(int(np.floor((points[i, k] + big - lo[k]) / h)), dims[k] - 1)
        if c0[0] > c1[0] or c0[1] > c1[1] or c0[2] > c1[2]:  # the ball misses the grid: no cell to read
            ptr[i + 1] = at
            continue
        for jz in range(c0[2], c1[2] + 1):
            for jy in range(c0[1], c1[1] + 1):
                row = dims[0] * (jy + dims[1] * jz)  # cells c0[0]..c1[0] of this row: one run of keys
                if len(first):
                    a, b = first[row + c0[0]], first[row + c1[0] + 1]
                else:
                    a = np.searchsorted(keys, row + c0[0])
                    b = np.searchsorted(keys, row + c1[0], side="right")
                for s in range(a, b):
                    d0, d1, d2 = centre[s, 0] - px, centre[s, 1] - py, centre[s, 2] - pz
                    if np.sqrt((d0 * d0 + d1 * d1) + d2 * d2) <= radius[i] + reach[s]:
                        t = order[s]
                        if at == len(cand):
                            grown = np.empty(2 * len(cand), dtype=cand.dtype)
                            grown[:at] = cand
                            cand = grown
                        cand[at] = t
                        at += 1
        ptr[i + 1] = at
        for u in range(ptr[i] + 1, at):  # sorted by insertion (a handful each: numpy's sort of the slice took a
            key = cand[u]                # quarter of the search)
            w = u - 1
            while w >= ptr[i] and cand[w] > key:
                cand[w + 1] = cand[w]
                w -= 1
            cand[w + 1] = key
    return cand[:at].copy()


def orient_outward(vertices, triangles) -> np.ndarray:
    """The triangles of a closed, edge-manifold surface (possibly several shells, e.g. a cavity inside a part),
    reordered so that every normal points out of the solid they bound.

    Each shell is oriented consistently (breadth-first over shared edges, ``igl.bfs_orient``), then as a whole:
    a shell nested inside an even number of others bounds the solid from inside out (positive enclosed
    volume), one nested inside an odd number bounds a cavity (negative).
    """
    v = np.asarray(vertices, dtype=float)
    t = np.asarray(triangles, dtype=np.int64)
    f, comp = igl.bfs_orient(t)
    f = np.asarray(f, dtype=np.int64).copy()
    comp = np.asarray(comp).ravel()
    shells = np.unique(comp)
    for s in shells:
        sel = comp == s
        a, b, c = v[f[sel, 0]], v[f[sel, 1]], v[f[sel, 2]]
        vol = np.einsum("ij,ij->i", a, np.cross(b, c)).sum()
        probe = v[f[sel][0, 0]].reshape(1, 3)  # a vertex of this shell: inside or outside each other shell
        depth = sum(int(abs(float(np.ravel(igl.winding_number(v, f[comp == o], probe))[0])) > 0.5)
                    for o in shells if o != s)
        want = 1.0 if depth % 2 == 0 else -1.0
        if vol * want < 0:
            f[sel] = f[sel][:, [0, 2, 1]]
    return f


@dataclass(frozen=True)
class TrueSurface:
    """The CAD surface a triangulation approximates, to second order at the triangles' corners.

    surface : (nt,) int64, the CAD surface (``0 .. ns - 1``) each triangle lies on.
    normal : (nt, 3, 3), at corner k of triangle t (``normal[t, k]``) the CAD surface's unit outward normal.
    shape : (nt, 3, 3, 3) [1/m], at each corner the surface's shape tensor ``S`` (symmetric, ``S n = 0``): the
        normal curvature in a unit tangent direction ``tau`` is ``tau . S tau``, positive where the surface bends
        towards the solid (a convex face; a cylinder of radius R bounding the solid from outside has ``1 / R``
        around it and 0 along it, a hole of radius R ``-1 / R`` around it).
    curved : (ns,) bool, whether each surface is curved (a plane is False: its triangles are the surface).
    area_m2 : (ns,) the CAD area of each surface [m^2].

    ``geometry`` fills it from the CAD kernel at triangulation time (``Solid.container``); a corner lies on the
    CAD surface, so each corner's osculating geometry is exact there.
    """

    surface: np.ndarray
    normal: np.ndarray
    shape: np.ndarray
    curved: np.ndarray
    area_m2: np.ndarray

    def __post_init__(self):
        surface = np.ascontiguousarray(self.surface, dtype=np.int64)
        nt = len(surface)
        normal = np.ascontiguousarray(self.normal, dtype=float)
        shape = np.ascontiguousarray(self.shape, dtype=float)
        curved = np.ascontiguousarray(self.curved, dtype=bool)
        area = np.ascontiguousarray(self.area_m2, dtype=float)
        if normal.shape != (nt, 3, 3) or shape.shape != (nt, 3, 3, 3):
            raise ValueError(f"a true surface needs normal (nt, 3, 3) and shape (nt, 3, 3, 3) for its {nt} "
                             f"triangles, got {normal.shape} and {shape.shape}")
        if nt and (surface.min() < 0 or surface.max() >= len(curved)) or area.shape != curved.shape:
            raise ValueError(f"surface indices must lie in [0, {len(curved)}) and area_m2 hold one area per "
                             "surface")
        if not (np.all(np.isfinite(normal)) and np.all(np.isfinite(shape)) and np.all(np.isfinite(area))):
            raise ValueError("a true surface's normals, shape tensors and areas must be finite")
        for name, v in (("surface", surface), ("normal", normal), ("shape", shape), ("curved", curved),
                        ("area_m2", area)):
            object.__setattr__(self, name, v)

    def scaled(self, factor: float) -> TrueSurface:
        """The same surface with every length times ``factor`` (curvatures divided by it)."""
        return TrueSurface(self.surface, self.normal, self.shape / factor, self.curved, self.area_m2 * factor**2)

    def curved_triangles(self) -> np.ndarray:
        """(nt,) bool: the triangles on a curved surface."""
        return self.curved[self.surface]

    @classmethod
    def fitted(cls, v, t, surface, curved, area_m2) -> TrueSurface:
        """A true surface from the triangulation alone (no CAD kernel): at each vertex of each curved surface,
        the quadric ``z = a u^2 + b u w + c w^2 + d u + e w`` fitted by least squares to the vertices of the same
        surface within two rings of it, in the frame of its triangles' area-weighted normal; the fit's gradient
        corrects the normal, its Hessian is the shape tensor.  Second order where the vertices lie on the CAD
        surface (gmsh puts them there), the curvatures first order in the triangles' size (the CAD kernel's,
        ``geometry``'s default, are exact: ``benchmarks/curved.py`` compares the two)."""
        v = np.ascontiguousarray(v, dtype=float)
        t = np.ascontiguousarray(t, dtype=np.int64)
        surface = np.ascontiguousarray(surface, dtype=np.int64)
        curved = np.asarray(curved, dtype=bool)
        a, b, c = v[t[:, 0]], v[t[:, 1]], v[t[:, 2]]
        fn = np.cross(b - a, c - a)  # area-weighted (twice the area)
        normal = np.repeat((fn / np.linalg.norm(fn, axis=1, keepdims=True))[:, None, :], 3, axis=1)
        shape = np.zeros((len(t), 3, 3, 3))
        for s in np.nonzero(curved)[0]:
            sel = np.nonzero(surface == s)[0]
            ts = t[sel]
            used, local = np.unique(ts, return_inverse=True)
            local = local.reshape(-1, 3)
            nv = len(used)
            # vertex -> vertex adjacency over the surface's triangles (CSR), and each vertex's normal estimate
            e = np.concatenate([local[:, [0, 1]], local[:, [1, 2]], local[:, [2, 0]]])
            e = np.unique(np.sort(np.concatenate([e, e[:, ::-1]]), axis=1), axis=0)
            e = np.concatenate([e, e[:, ::-1]])
            e = e[np.lexsort((e[:, 1], e[:, 0]))]
            ptr = np.r_[0, np.cumsum(np.bincount(e[:, 0], minlength=nv))].astype(np.int64)
            vn = np.zeros((nv, 3))
            for k in range(3):
                np.add.at(vn, local[:, k], fn[sel])
            vn /= np.linalg.norm(vn, axis=1, keepdims=True)
            n_out, s_out = _fit_quadrics(v[used], ptr, np.ascontiguousarray(e[:, 1]), vn)
            normal[sel] = n_out[local]
            shape[sel] = s_out[local]
        return cls(surface, normal, shape, curved, area_m2)


@numba.njit(cache=True)
def _fit_quadrics(x, ptr, nbr, vn):  # pragma: no cover - compiled
    """Per vertex i: the quadric fitted to its neighbours within two rings (:meth:`TrueSurface.fitted`):
    ``(unit normal (nv, 3), shape tensor (nv, 3, 3))``."""
    nv = len(x)
    n_out = np.empty((nv, 3))
    s_out = np.zeros((nv, 3, 3))
    mark = np.full(nv, -1, dtype=np.int64)
    ring = np.empty(nv, dtype=np.int64)
    for i in range(nv):
        m = 0
        mark[i] = i
        for q in range(ptr[i], ptr[i + 1]):
            j = nbr[q]
            if mark[j] != i:
                mark[j] = i
                ring[m] = j
                m += 1
        m1 = m
        for r in range(m1):
            j = ring[r]
            for q in range(ptr[j], ptr[j + 1]):
                k = nbr[q]
                if mark[k] != i:
                    mark[k] = i
                    ring[m] = k
                    m += 1
        n0 = vn[i]
        if abs(n0[0]) < 0.9:
            e1 = np.array([1.0, 0.0, 0.0]) - n0[0] * n0
        else:
            e1 = np.array([0.0, 1.0, 0.0]) - n0[1] * n0
        e1 /= np.sqrt(e1[0] ** 2 + e1[1] ** 2 + e1[2] ** 2)
        e2 = np.array([n0[1] * e1[2] - n0[2] * e1[1], n0[2] * e1[0] - n0[0] * e1[2], n0[0] * e1[1] - n0[1] * e1[0]])
        if m < 5:
            n_out[i] = n0
            continue
        A = np.empty((m, 5))
        z = np.empty(m)
        for r in range(m):
            d = x[ring[r]] - x[i]
            u, w = d @ e1, d @ e2
            A[r, 0], A[r, 1], A[r, 2], A[r, 3], A[r, 4] = u * u, u * w, w * w, u, w
            z[r] = d @ n0
        sol = np.linalg.lstsq(A, z)[0]
        ca, cb, cc, cd, ce = sol[0], sol[1], sol[2], sol[3], sol[4]
        nn = n0 - cd * e1 - ce * e2
        nn /= np.sqrt(nn[0] ** 2 + nn[1] ** 2 + nn[2] ** 2)
        n_out[i] = nn
        # the Hessian [[2a, b], [b, 2c]] of the height along the outward normal; the tensor bends inwards: minus it
        for p in range(3):
            for q in range(3):
                s_out[i, p, q] = -(2.0 * ca * e1[p] * e1[q] + cb * (e1[p] * e2[q] + e2[p] * e1[q])
                                   + 2.0 * cc * e2[p] * e2[q])
    return n_out, s_out


def edge_sags(v, t, shape) -> np.ndarray:
    """(nt, 3): for each triangle of vertices ``v[t]`` and corner shape tensors ``shape`` (nt, 3, 3, 3), the
    distance by which the surface passes outside the midpoint of each edge (ab, bc, ca), ``e . S e / 8`` with
    ``S`` the mean of the edge's two corners' tensors (second order: exact for a quadric through the corners)."""
    p = np.asarray(v, dtype=float)[np.asarray(t)]
    out = np.empty((len(p), 3))
    for k, (a, b) in enumerate(((0, 1), (1, 2), (2, 0))):
        e = p[:, b] - p[:, a]
        s = 0.5 * (shape[:, a] + shape[:, b])
        out[:, k] = np.einsum("ti,tij,tj->t", e, s, e) / 8.0
    return out


class TriangleMesh:
    """A solid bounded by a closed, outward-oriented triangulated surface.

    Parameters
    ----------
    vertices : (nv, 3) [m].
    triangles : (nt, 3) int, counter-clockwise seen from outside (:func:`orient_outward` makes them so).
    labels : (nt,) int, the face each triangle belongs to; ``label_names`` maps labels to face names.
    cad_volume_m3, cad_face_areas_m2 : the exact solid's volume [m^3] and named faces' areas [m^2], when the
        surface approximates a CAD model (``geometry`` gives them): :meth:`geometric_error` compares.
    true_surface : the CAD surface itself at the triangles' corners (:class:`TrueSurface`, ``geometry`` gives
        it), for second-order face branches (:mod:`dem.laguerre.curved`) and :meth:`deviation_m`; ``None``: the
        triangles are all there is (face branches to the triangles' planes, first order on curved faces).
    """

    #: :meth:`sdf_within` can keep the triangles it found (``keep=``) for :meth:`near` (``nearby=``)
    keeps_nearby = True

    def __init__(self, vertices, triangles, labels=None, label_names=None, *, cad_volume_m3=None,
                 cad_face_areas_m2=None, true_surface: TrueSurface | None = None, _edge_of=None):
        # ``_edge_of``: the edges of a surface already checked closed, oriented and free of self-intersection,
        # of which this one is a scaled copy (:meth:`scaled`): its checks are not run again
        v = np.ascontiguousarray(vertices, dtype=float)
        t = np.ascontiguousarray(triangles, dtype=np.int64)
        if v.ndim != 2 or v.shape[1] != 3 or t.ndim != 2 or t.shape[1] != 3 or len(t) < 4:
            raise ValueError("a closed surface needs vertices (nv, 3) and at least 4 triangles (nt, 3)")
        if t.min() < 0 or t.max() >= len(v):
            raise ValueError("triangle indices must lie in [0, number of vertices)")
        if not np.all(np.isfinite(v)):
            raise ValueError("vertices contain NaN or inf")
        self.v, self.t = v, t
        self.labels = np.zeros(len(t), dtype=np.int64) if labels is None else np.asarray(labels, np.int64)
        if self.labels.shape != (len(t),):
            raise ValueError(f"labels must hold one face label per triangle ({len(t)}), got {self.labels.shape}")
        self.label_names = dict(label_names or {})
        a, b, c = v[t[:, 0]], v[t[:, 1]], v[t[:, 2]]
        cross = np.cross(b - a, c - a)
        area2 = np.linalg.norm(cross, axis=1)
        if np.any(area2 <= 1e-14 * np.max(area2)):
            raise ValueError(f"{int(np.sum(area2 <= 1e-14 * np.max(area2)))} triangles have zero area")
        if _edge_of is None:
            self._check_closed()
        else:
            self._edge_of = _edge_of
        self._volume = float(np.einsum("ij,ij->i", a, np.cross(b, c)).sum() / 6.0)
        if not self._volume > 0:
            raise ValueError(f"the surface encloses volume {self._volume:.3g} m^3: it is inside out or degenerate "
                             "(orient it with dem.surface.orient_outward)")
        self._fn = cross / area2[:, None]
        self._area = 0.5 * area2
        self._pseudo_normals(a, b, c)
        # the kernels' tables, one contiguous row a triangle (a gather through ``t`` into ``v`` cost the
        # closest-point search 2-3x its time): its corner a, edges b - a, c - a and face normal; the
        # pseudo-normal of each feature (0 face, 1-3 vertex a/b/c, 4-6 edge ab/bc/ca)
        self._corner = np.ascontiguousarray(np.concatenate([a, b - a, c - a, self._fn], axis=1))
        self._pn = np.ascontiguousarray(np.concatenate([self._fn[:, None], self._vn[t], self._en[self._edge_of]],
                                                       axis=1))
        self._centroid = (a + b + c) / 3.0
        self._reach = np.max(np.linalg.norm(np.stack([a, b, c]) - self._centroid, axis=2), axis=0)
        self._grid = self._aabb = None
        if _edge_of is None:
            self._check_winding()
        self.cad_volume_m3 = cad_volume_m3
        self.cad_face_areas_m2 = dict(cad_face_areas_m2 or {})
        if true_surface is not None and len(true_surface.surface) != len(t):
            raise ValueError(f"true_surface describes {len(true_surface.surface)} triangles, the surface has {len(t)}")
        self.true_surface = true_surface

    # -- checks -------------------------------------------------------------------------------------------
    def _check_closed(self):
        self._edge_of, counts = _edges(self.t)
        if np.any(counts != 2):
            raise ValueError(f"the surface is open or non-manifold: {int(np.sum(counts != 2))} edges are not "
                             "shared by exactly two triangles")
        directed = np.concatenate([self.t[:, [0, 1]], self.t[:, [1, 2]], self.t[:, [2, 0]]])
        if len(np.unique(directed, axis=0)) != len(directed):
            raise ValueError("the surface is not consistently oriented (two triangles run an edge the same way): "
                             "orient it with dem.surface.orient_outward")

    def _check_winding(self, samples: int = 2000):
        """Just inside every (sampled) triangle the winding number is 1, just outside 0: otherwise the
        surface intersects itself (or a shell is inside out)."""
        rng = np.random.default_rng(0)
        idx = np.arange(len(self.t)) if len(self.t) <= samples else rng.choice(len(self.t), samples, replace=False)
        eps = 1e-3 * np.sqrt(self._area[idx])
        c, n = self._centroid[idx], self._fn[idx]
        pts = np.concatenate([c - eps[:, None] * n, c + eps[:, None] * n])
        w = np.asarray(igl.fast_winding_number(self.v, self.t, pts)).ravel()
        inside, outside = w[:len(idx)], w[len(idx):]
        bad = (np.abs(inside - 1) > WINDING_TOL) | (np.abs(outside) > WINDING_TOL)
        if np.any(bad):
            k = int(np.argmax(bad))
            raise ValueError(f"the surface intersects itself or is inside out: {int(bad.sum())} of {len(idx)} "
                             f"sampled triangles see a winding number of {inside[k]:.2f} just inside and "
                             f"{outside[k]:.2f} just outside (1 and 0 for a closed, outward surface), e.g. near "
                             f"{self._centroid[idx[k]].tolist()} m")

    def _pseudo_normals(self, a, b, c):
        ne = np.zeros((self._edge_of.max() + 1, 3))
        for k in range(3):
            np.add.at(ne, self._edge_of[:, k], self._fn)
        self._en = ne / np.linalg.norm(ne, axis=1, keepdims=True)
        nv = np.zeros_like(self.v)
        for k, (p, q, r) in enumerate(((a, b, c), (b, c, a), (c, a, b))):
            u, w = q - p, r - p
            ang = np.arccos(np.clip(np.einsum("ij,ij->i", u, w) / (np.linalg.norm(u, axis=1)
                                                                   * np.linalg.norm(w, axis=1)), -1, 1))
            np.add.at(nv, self.t[:, k], self._fn * ang[:, None])
        self._vn = nv / np.linalg.norm(nv, axis=1, keepdims=True)

    # -- the container protocol ------------------------------------------------------------------------------
    def scaled(self, factor: float, grid: float = 0.0) -> TriangleMesh:
        """The surface with its vertices times ``factor``, rounded to multiples of ``grid`` (unrounded if the
        rounding would flatten a triangle: a sliver finer than ``grid``).  The same triangles: the checks of
        closure, orientation and self-intersection are not run again (a rounding to ``grid``, the packing's
        2**-20 rbar, moves a vertex by far less than the winding check's probes lie from the surface, 1e-3 of
        a triangle's size; 0.1 s of a 1000-element packing of the STEP rod)."""
        cad = dict(cad_volume_m3=None if self.cad_volume_m3 is None else self.cad_volume_m3 * factor**3,
                   cad_face_areas_m2={k: a * factor**2 for k, a in self.cad_face_areas_m2.items()},
                   true_surface=None if self.true_surface is None else self.true_surface.scaled(factor))
        args = (self.t, self.labels, self.label_names)
        cad["_edge_of"] = self._edge_of
        if grid:
            try:
                return TriangleMesh(snap(self.v * factor, grid), *args, **cad)
            except ValueError:
                pass
        return TriangleMesh(self.v * factor, *args, **cad)

    @property
    def bounds(self):
        return self.v.min(axis=0), self.v.max(axis=0)

    @property
    def volume(self) -> float:
        return self._volume

    @property
    def area_m2(self) -> float:
        return float(self._area.sum())

    def _closest(self, x) -> np.ndarray:
        """(k,) the triangle closest to each point ``x`` (k, 3) [m], from libigl's AABB tree (built once)."""
        if self._aabb is None:
            self._aabb = igl.AABB()
            self._aabb.init(self.v, self.t)
        return np.ascontiguousarray(self._aabb.squared_distance(self.v, self.t, x)[1], dtype=np.int64)

    def _signed(self, x):
        """``(sdf, gradient)`` of points ``x`` (k, 3) [m]: the closest triangle from libigl's AABB tree (built
        once), then the closest point, the sign from the pseudo-normal of the feature hit and the gradient
        from :func:`_local_sdf` on that one triangle."""
        x = np.ascontiguousarray(_as_points(x))
        s, g = np.empty(len(x)), np.empty((len(x), 3))
        if len(x):
            tri = self._closest(x)
            _local_sdf(x, np.arange(len(x) + 1, dtype=np.int64), tri, np.take(self._corner, tri, axis=0),
                       self._pn, 0, len(x), s, g)
        return s, g

    def sdf(self, x) -> np.ndarray:
        return self._signed(x)[0]

    def normal_at(self, x) -> np.ndarray:
        """(k, 3) the unit outward normal of the triangle closest to each point ``x`` (k, 3) [m]: the surface's
        normal at a point on it, where the signed distance's gradient (a difference of nearly equal points) is
        noise."""
        x = np.ascontiguousarray(_as_points(x))
        if not len(x):
            return np.zeros((0, 3))
        n = self._fn[self._closest(x)]
        return n / np.linalg.norm(n, axis=1, keepdims=True)

    def sdf_gradient(self, x) -> np.ndarray:
        """Unit gradient of the signed distance (away from the closest surface point, outward on it)."""
        return self._signed(x)[1]

    @property
    def face_names(self) -> tuple[str, ...]:
        return tuple(self.label_names[k] for k in sorted(self.label_names))

    def face_labels(self, name: str) -> list[int]:
        labels = [k for k, v in self.label_names.items() if v == name]
        if not labels:
            raise KeyError(f"unknown face {name!r}; valid faces: {', '.join(self.face_names)}")
        return labels

    def face_triangles(self, name: str) -> np.ndarray:
        """Indices of the triangles of the named face."""
        return np.nonzero(np.isin(self.labels, self.face_labels(name)))[0]

    def face_distance(self, name: str, x) -> np.ndarray:
        x = _as_points(x)
        tri = self.t[self.face_triangles(name)]
        d2 = igl.point_mesh_squared_distance(x, self.v, tri)[0]
        return np.sqrt(np.asarray(d2))

    def face_area_m2(self, name: str) -> float:
        return float(self._area[self.face_triangles(name)].sum())

    def geometric_error(self) -> dict:
        """The triangulated surface against the CAD model it approximates: relative errors of the volume and
        of each named face's area (``{}`` for what the CAD values do not give)."""
        out = {}
        if self.cad_volume_m3:
            out["volume"] = self._volume / self.cad_volume_m3 - 1.0
        for name, area in self.cad_face_areas_m2.items():
            if area and name in self.face_names:
                out[f"area@{name}"] = self.face_area_m2(name) / area - 1.0
        return out

    def deviation_m(self) -> np.ndarray:
        """(nt,) [m] how far each triangle lies from the CAD surface at most: the largest of the surface's
        distances from its edges' midpoints and its centroid (second order, from :attr:`true_surface`: the
        surface through the corners as a quadric; 0 on plane surfaces).  NaN without a true surface."""
        if self.true_surface is None:
            return np.full(len(self.t), np.nan)
        m = edge_sags(self.v, self.t, self.true_surface.shape)
        dev = np.maximum(np.abs(m).max(axis=1), np.abs(4.0 / 9.0 * m.sum(axis=1)))
        return np.where(self.true_surface.curved_triangles(), dev, 0.0)

    def sag_m(self) -> np.ndarray:
        """(nt,) [m] the mean distance by which the CAD surface passes outside each triangle (positive where
        the surface bulges out of the triangles, a convex face; second order, from :attr:`true_surface`:
        ``sum_e e . S e / 24`` over the edges e; 0 on plane surfaces): the sliver of solid between the
        triangle and the CAD surface has volume ``area * sag``."""
        if self.true_surface is None:
            return np.zeros(len(self.t))
        sag = edge_sags(self.v, self.t, self.true_surface.shape).sum(axis=1) / 3.0
        return np.where(self.true_surface.curved_triangles(), sag, 0.0)

    def face_deviation_m(self) -> dict:
        """``{face: largest distance [m] of its triangles from the CAD surface}`` (:meth:`deviation_m`); ``{}``
        without a true surface."""
        if self.true_surface is None:
            return {}
        dev = self.deviation_m()
        return {name: float(dev[self.face_triangles(name)].max(initial=0.0)) for name in dict.fromkeys(self.face_names)}

    # -- wall lists ---------------------------------------------------------------------------------------
    def near(self, x0, skin: float, sdf=None, radius=None, nearby=None) -> LocalSurface:
        """A :class:`LocalSurface` for points ``x0`` (k, 3) [m] that will each move at most ``skin / 2`` [m],
        exact up to ``skin`` (a Verlet rebuild is detected a step late) (``sdf``: their signed distances, if
        already known).

        ``radius`` (k,) [m]: the spheres' radii, when only their contacts with the wall matter (the packing's
        wall forces).  A point inside at ``x0`` (``d0 = sdf(x0) <= 0``) that later touches the wall or crosses
        it, within ``skin`` of ``x0``, has its closest surface point within ``max(radius, skin)`` of where it
        is, so within ``max(radius + skin, 2 skin)`` of ``x0``: only the triangles that near are listed (instead
        of all within ``|d0| + 2 skin``), and the list answers exactly for every sphere that touches or
        crosses the wall (the same bits as without ``radius``) and with a signed distance ``<= -radius`` for
        every other.

        ``nearby``: ``(Nearby, rows)``, the triangles :meth:`sdf_within` found near points of which ``x0`` are
        the rows ``rows`` (the same positions): a point whose bound lies within theirs takes its list from
        them instead of a new search (the same lists)."""
        x0 = _as_points(x0)
        if self._grid is None:
            self._grid = SphereGrid(self._centroid, self._reach)
        d0 = np.asarray(self.sdf(x0) if sdf is None else sdf, dtype=float)
        bound = np.abs(d0) + 2 * skin  # nearer triangles: candidates
        if radius is not None:
            radius = np.broadcast_to(np.asarray(radius, dtype=float), d0.shape)
            bound = np.where(d0 <= 0, np.minimum(bound, np.maximum(radius + skin, 2 * skin)), bound)
        if nearby is not None and radius is not None:
            known, rows = nearby
            x0 = np.ascontiguousarray(x0)
            lists = known.within(rows, bound * (1 + 1e-9))
            fresh = np.nonzero(bound * (1 + 1e-9) > known.keep[rows])[0]  # beyond what was searched: search
            if len(fresh):
                s0, c0 = triangles_near(self._grid, x0[fresh], bound[fresh])
                more = _within_nearest_first(x0[fresh], bound[fresh] * (1 + 1e-9), s0, c0, self._corner)
                lists = _replace_lists(*lists, fresh, *more)
            return LocalSurface(self, lists[0], lists[1],
                                contact=(x0, d0, radius, np.maximum(radius, skin), lists[2], lists[3]))
        start, cand = triangles_near(self._grid, x0, bound)
        # of those, the triangles within the bound themselves (a bounding sphere reaches past its triangle);
        # a margin of 1e-9 of the bound against round-off
        x0 = np.ascontiguousarray(x0)
        if radius is None:
            return LocalSurface(self, *_within(x0, bound * (1 + 1e-9), start, cand, self._corner))
        start, cand, dist0, rank = _within_nearest_first(x0, bound * (1 + 1e-9), start, cand, self._corner)
        return LocalSurface(self, start, cand, contact=(x0, d0, radius, np.maximum(radius, skin), dist0, rank))

    def sdf_within(self, x, bound, deeper: bool = False, keep=None):
        """(k,) the exact signed distance of points ``x`` (k, 3) [m] known to lie within ``bound`` (k,) [m] of
        the surface: the closest triangle among those within ``bound`` (:func:`triangles_near`), the same
        answer as :meth:`sdf` without its tree (the packing's rebuilds, where ``bound`` follows from the last
        exact distance and how far each point moved since).

        ``deeper=True``: the caller knows only that each point is within ``bound`` of the surface *or* inside
        deeper than that; a point with no triangle within ``bound`` then gets ``-bound`` (an upper bound of its
        signed distance) instead of a refusal.

        ``keep`` (k,) [m]: also return the triangles within ``keep`` of each point with their distances
        (:class:`Nearby`, searched once with the bound ``max(bound, keep)``), from which :meth:`near` takes
        its wall lists for the same points: ``(sdf, nearby)``.  The same distances."""
        x = np.ascontiguousarray(_as_points(x))
        bound = np.broadcast_to(np.asarray(bound, dtype=float), (len(x),)) * (1 + 1e-9)
        s, g = np.empty(len(x)), np.empty((len(x), 3))
        reach = bound if keep is None else np.maximum(bound, np.broadcast_to(keep, bound.shape) * (1 + 1e-9))
        start, cand = np.zeros(len(x) + 1, dtype=np.int64), np.zeros(0, dtype=np.int64)
        dist = np.zeros(0)
        if len(x):
            if self._grid is None:
                self._grid = SphereGrid(self._centroid, self._reach)
            start, cand = triangles_near(self._grid, x, reach)
            if not deeper and np.any(start[1:] == start[:-1]):
                raise ValueError("sdf_within: a point has no triangle within its bound: the bound is not an upper "
                                 "bound of its distance")
            dist = np.empty(len(cand))
            _local_sdf_kept(x, start, cand, self._corner, self._pn, s, g, dist)
            if deeper:  # no candidate, or one beyond the bound (not the closest): deeper than the bound
                s = np.where(np.abs(s) <= bound, s, -bound / (1 + 1e-9))
            elif np.any(np.abs(s) > bound):  # the closest within reach lies beyond the bound
                raise ValueError("sdf_within: a point has no triangle within its bound: the bound is not an upper "
                                 "bound of its distance")
        if keep is None:
            return s
        return s, Nearby(start, cand, dist, reach)


class Nearby:
    """The triangles within ``keep`` (k,) [m] of each of k points, with their distances:
    ``cand[start[i]:start[i + 1]]`` (sorted by triangle), ``dist`` alongside (:meth:`TriangleMesh.sdf_within`)."""

    def __init__(self, start, cand, dist, keep):
        self.start, self.cand, self.dist, self.keep = start, cand, dist, keep

    def within(self, rows, bound):
        """:func:`_within_nearest_first`'s lists for the points ``rows`` and their ``bound`` (<= keep): the
        triangles within the bound, nearest first, from the distances already known."""
        return _nearest_first_of(np.ascontiguousarray(rows, dtype=np.int64), np.ascontiguousarray(bound, float),
                                 self.start, self.cand, self.dist)


class LocalSurface:
    """The triangles near each of k points, from :meth:`TriangleMesh.near`; ``(sdf, gradient)`` of the points'
    new positions, exact while each is within ``skin`` of where the list was made (with ``contact``: exact
    where the sphere touches or crosses the wall, ``<= -radius`` elsewhere, gradient then unset)."""

    #: its queries can be shared out between threads (``team=``): :func:`dem.packing.pack` does so
    shares_points = True

    def __init__(self, mesh: TriangleMesh, start: np.ndarray, cand: np.ndarray, contact=None):
        self.mesh, self.start, self.cand = mesh, start, cand
        # (x0, d0, radius, beyond, dist0, rank): where the list was made, the signed distances there, the
        # spheres' radii, the candidate distance beyond which a sphere inside at x0 neither touches nor crosses
        # the wall, and each candidate's distance from x0 (each list nearest first) and place in the list as the
        # grid gave it (the tie-break of equally close triangles: the same answer as that list's)
        self.contact = contact
        # what a query reads, in two tables read in sequence: a row a candidate (its triangle's corner row,
        # TriangleMesh._corner, and with contact its dist0 and rank) and with contact a row a point (x0, d0,
        # radius, beyond).  Read through the triangle numbers into ``t`` and ``v``, the packing's query of the
        # STEP rod's wall took 1.38 ms at 20 000 elements, 0.8-0.9 ms so, and 0.44 ms once the packing's own
        # fancy indexing around it went (dem.packing.fire): what evicts these tables between two queries costs
        # them (1.1 against 0.55 ms a query with and without a 32 MB read between)
        rows = np.take(mesh._corner, cand, axis=0)  # (numpy's row fancy indexing: 3x slower)
        self.points = None
        if contact is not None:
            x0, d0, radius, beyond, dist0, rank = contact
            rows = np.concatenate([rows, dist0[:, None], rank[:, None].astype(float)], axis=1)
            self.points = np.ascontiguousarray(np.column_stack([x0, d0, radius, beyond]))
        self.rows = np.ascontiguousarray(rows)

    def __call__(self, x, team=None) -> tuple[np.ndarray, np.ndarray]:
        """``(sdf, gradient)`` at ``x`` (the points' new positions, in the order they were listed).
        ``team``: a runner of GIL-free kernels over index ranges (``team.run(kernel, n, *args)``, the packing's
        threads) that shares the points out; each point's answer is the same either way."""
        m = self.mesh
        x = np.ascontiguousarray(x, dtype=float)
        s, g = np.empty(len(x)), np.empty((len(x), 3))
        args = (x, self.start, self.cand, self.rows, m._pn)
        kernel = _local_sdf
        if self.contact is not None:
            kernel, args = _local_contact, (*args, self.points)
        if team is None:
            kernel(*args, 0, len(x), s, g)
        else:
            team.run(kernel, len(x), *args, ..., s, g)
        return s, g


@numba.njit(cache=True, inline="always")
def _closest_on(px, py, pz, tri, corner):  # pragma: no cover - compiled
    """The closest point of triangle ``tri`` to ``p`` (Ericson, Real-Time Collision Detection, 5.1.5):
    ``(distance, feature (0 face, 1-3 vertex a/b/c, 4-6 edge ab/bc/ca), qx, qy, qz)``; ``corner[tri]``: its
    corner a, edges b - a, c - a (and face normal; :attr:`TriangleMesh._corner`)."""
    ax, ay, az = corner[tri, 0], corner[tri, 1], corner[tri, 2]
    abx, aby, abz = corner[tri, 3], corner[tri, 4], corner[tri, 5]
    acx, acy, acz = corner[tri, 6], corner[tri, 7], corner[tri, 8]
    u, w, feat = closest_weights(px - ax, py - ay, pz - az, abx, aby, abz, acx, acy, acz)
    qx, qy, qz = ax + abx * u + acx * w, ay + aby * u + acy * w, az + abz * u + acz * w
    dd = np.sqrt((px - qx) ** 2 + (py - qy) ** 2 + (pz - qz) ** 2)
    return dd, feat, qx, qy, qz


@numba.njit(cache=True, inline="always")
def closest_weights(apx, apy, apz, abx, aby, abz, acx, acy, acz):  # pragma: no cover - compiled
    """The point of a triangle (a, b, c) closest to p, from ``ap = p - a``, ``ab`` and ``ac`` (Ericson,
    Real-Time Collision Detection, 5.1.5): ``(weight of b, weight of c, feature)`` (a's weight is the rest;
    feature 0 face, 1-3 vertex a/b/c, 4-6 edge ab/bc/ca)."""
    d1 = abx * apx + aby * apy + abz * apz
    d2 = acx * apx + acy * apy + acz * apz
    bpx, bpy, bpz = apx - abx, apy - aby, apz - abz
    d3 = abx * bpx + aby * bpy + abz * bpz
    d4 = acx * bpx + acy * bpy + acz * bpz
    cpx, cpy, cpz = apx - acx, apy - acy, apz - acz
    d5 = abx * cpx + aby * cpy + abz * cpz
    d6 = acx * cpx + acy * cpy + acz * cpz
    vc = d1 * d4 - d3 * d2
    vb = d5 * d2 - d1 * d6
    va = d3 * d6 - d5 * d4
    if d1 <= 0 and d2 <= 0:
        u, w, feat = 0.0, 0.0, 1
    elif d3 >= 0 and d4 <= d3:
        u, w, feat = 1.0, 0.0, 2
    elif d6 >= 0 and d5 <= d6:
        u, w, feat = 0.0, 1.0, 3
    elif vc <= 0 and d1 >= 0 and d3 <= 0:
        u, w, feat = d1 / (d1 - d3), 0.0, 4
    elif vb <= 0 and d2 >= 0 and d6 <= 0:
        u, w, feat = 0.0, d2 / (d2 - d6), 6
    elif va <= 0 and (d4 - d3) >= 0 and (d5 - d6) >= 0:
        w = (d4 - d3) / ((d4 - d3) + (d5 - d6))
        u, feat = 1.0 - w, 5
    else:
        den = 1.0 / (va + vb + vc)
        u, w, feat = vb * den, vc * den, 0
    return u, w, feat


@numba.njit(cache=True, nogil=True)
def _within(x, bound, start, cand, corner):  # pragma: no cover - compiled
    """The candidate lists ``(start, cand)`` (point ``i``'s ``cand[start[i]:start[i + 1]]``) cut to the
    triangles that lie within ``bound[i]`` of point ``i``, in their order."""
    out_start = np.zeros(x.shape[0] + 1, dtype=np.int64)
    out = np.empty_like(cand)
    m = 0
    for i in range(x.shape[0]):
        for jj in range(start[i], start[i + 1]):
            if _closest_on(x[i, 0], x[i, 1], x[i, 2], cand[jj], corner)[0] <= bound[i]:
                out[m] = cand[jj]
                m += 1
        out_start[i + 1] = m
    return out_start, out[:m].copy()


@numba.njit(cache=True, inline="always")
def _insert_nearest(out, dist, rank, first, m, tri, dd):  # pragma: no cover - compiled
    """Triangle ``tri`` at distance ``dd`` into the list ``out[first:m + 1]`` kept nearest first, after the
    equally near ones; its rank the list's length before it."""
    k = m
    while k > first and dist[k - 1] > dd:
        out[k], dist[k], rank[k] = out[k - 1], dist[k - 1], rank[k - 1]
        k -= 1
    out[k], dist[k], rank[k] = tri, dd, m - first


@numba.njit(cache=True, nogil=True)
def _within_nearest_first(x, bound, start, cand, corner):  # pragma: no cover - compiled
    """:func:`_within`, each list sorted nearest first (stable): ``(start, cand, dist, rank)`` with each kept
    triangle's distance from its point and its place in the list :func:`_within` gives."""
    out_start = np.zeros(x.shape[0] + 1, dtype=np.int64)
    out = np.empty_like(cand)
    dist = np.empty(len(cand))
    rank = np.empty(len(cand), dtype=np.int64)
    m = 0
    for i in range(x.shape[0]):
        first = m
        for jj in range(start[i], start[i + 1]):
            dd = _closest_on(x[i, 0], x[i, 1], x[i, 2], cand[jj], corner)[0]
            if dd <= bound[i]:
                _insert_nearest(out, dist, rank, first, m, cand[jj], dd)
                m += 1
        out_start[i + 1] = m
    return out_start, out[:m].copy(), dist[:m].copy(), rank[:m].copy()


@numba.njit(cache=True, nogil=True)
def _nearest_first_of(rows, bound, start, cand, dist):  # pragma: no cover - compiled
    """The lists of :func:`_within_nearest_first` for points ``rows`` of the CSR lists ``(start, cand)`` whose
    distances ``dist`` are known: the triangles within ``bound`` (in the lists' order), sorted nearest first
    (stable), with their place among those kept (``rank``)."""
    n = len(rows)
    out_start = np.zeros(n + 1, dtype=np.int64)
    total = 0
    for i in range(n):
        total += start[rows[i] + 1] - start[rows[i]]
    out = np.empty(total, dtype=np.int64)
    od = np.empty(total)
    rank = np.empty(total, dtype=np.int64)
    m = 0
    for i in range(n):
        first = m
        for jj in range(start[rows[i]], start[rows[i] + 1]):
            dd = dist[jj]
            if dd <= bound[i]:
                _insert_nearest(out, od, rank, first, m, cand[jj], dd)
                m += 1
        out_start[i + 1] = m
    return out_start, out[:m].copy(), od[:m].copy(), rank[:m].copy()


@numba.njit(cache=True)
def _replace_lists(start, cand, dist, rank, rows, s2, c2, d2, r2):  # pragma: no cover - compiled
    """CSR lists ``(start, cand, dist, rank)`` with the lists of points ``rows`` (sorted) replaced by
    ``(s2, c2, d2, r2)``'s."""
    n = len(start) - 1
    size = len(cand) + len(c2)
    for k in range(len(rows)):
        size -= start[rows[k] + 1] - start[rows[k]]
    out_start = np.zeros(n + 1, dtype=np.int64)
    oc, od, orank = np.empty(size, dtype=np.int64), np.empty(size), np.empty(size, dtype=np.int64)
    m, k = 0, 0
    for i in range(n):
        if k < len(rows) and rows[k] == i:
            a, b = s2[k], s2[k + 1]
            oc[m:m + b - a], od[m:m + b - a], orank[m:m + b - a] = c2[a:b], d2[a:b], r2[a:b]
            k += 1
        else:
            a, b = start[i], start[i + 1]
            oc[m:m + b - a], od[m:m + b - a], orank[m:m + b - a] = cand[a:b], dist[a:b], rank[a:b]
        m += b - a
        out_start[i + 1] = m
    return out_start, oc, od, orank


@numba.njit(cache=True, inline="always")
def _closest_of_nearest_first(px, py, pz, a, b, moved, cc):  # pragma: no cover - compiled
    """:func:`_closest_of` over a list sorted by the distance ``dist0 = cc[jj, 12]`` of each candidate from
    where the list was made, ``p`` having moved ``moved`` since: a triangle is at least ``dist0 - moved`` from
    ``p`` (triangle inequality), so the search stops at the first candidate that cannot be nearer than the best
    so far (a margin of 1e-12 of the distances against round-off); equally near ones are told apart by
    ``rank = cc[jj, 13]``.  The same answer as :func:`_closest_of` over the list in its unsorted order."""
    best = np.inf
    jj_b, feat_b, rank_b = -1, 0, -1.0
    qbx = qby = qbz = 0.0
    for jj in range(a, b):
        dist0 = cc[jj, 12]
        if dist0 - moved > best + 1e-12 * (dist0 + moved):
            break
        dd, feat, qx, qy, qz = _closest_on(px, py, pz, jj, cc)
        if dd < best or (dd == best and cc[jj, 13] < rank_b):
            best, jj_b, feat_b, rank_b = dd, jj, feat, cc[jj, 13]
            qbx, qby, qbz = qx, qy, qz
    return best, jj_b, feat_b, qbx, qby, qbz


@numba.njit(cache=True, inline="always")
def _closest_of(px, py, pz, a, b, cand, cc):  # pragma: no cover - compiled
    """The closest of the candidate triangles ``cand[a:b]`` to ``p`` (the first of equally close ones):
    ``(distance, the candidate's place jj, feature, qx, qy, qz)``; ``cc[jj]``: candidate ``jj``'s corner row
    (``TriangleMesh._corner[cand]``, read in sequence)."""
    best = np.inf
    jj_b, feat_b = -1, 0
    qbx = qby = qbz = 0.0
    for jj in range(a, b):
        dd, feat, qx, qy, qz = _closest_on(px, py, pz, jj, cc)
        if dd < best:
            best, jj_b, feat_b = dd, jj, feat
            qbx, qby, qbz = qx, qy, qz
    return best, jj_b, feat_b, qbx, qby, qbz


@numba.njit(cache=True, inline="always")
def _signed_at(i, px, py, pz, best, row, tri_b, feat_b, qbx, qby, qbz, pn, s_out, g_out):  # pragma: no cover
    """The sign from the pseudo-normal of the feature hit (0 face: its normal ``row[9:12]``, the triangle's
    corner row; 1-3 vertex a/b/c, 4-6 edge ab/bc/ca: ``pn[tri_b, feat_b]``, :attr:`TriangleMesh._pn`) and the
    unit gradient (away from the closest point; the pseudo-normal on the surface) into row ``i``."""
    if feat_b == 0:
        nx, ny, nz = row[9], row[10], row[11]
    else:
        nx, ny, nz = pn[tri_b, feat_b, 0], pn[tri_b, feat_b, 1], pn[tri_b, feat_b, 2]
    side = (px - qbx) * nx + (py - qby) * ny + (pz - qbz) * nz
    sign = -1.0 if side < 0 else 1.0
    s_out[i] = sign * best
    if best > 0:
        g_out[i, 0] = sign * (px - qbx) / best
        g_out[i, 1] = sign * (py - qby) / best
        g_out[i, 2] = sign * (pz - qbz) / best
    else:
        g_out[i, 0], g_out[i, 1], g_out[i, 2] = nx, ny, nz


@numba.njit(cache=True, nogil=True)
def _local_sdf(x, start, cand, cc, pn, lo, hi, s_out, g_out):  # pragma: no cover - compiled
    """For each point ``lo <= i < hi``: the closest point over its candidate triangles (Ericson, Real-Time
    Collision Detection, 5.1.5), the sign from the pseudo-normal of the feature hit and the unit gradient
    (``cc``: the candidates' corner rows, ``TriangleMesh._corner[cand]``)."""
    for i in range(lo, hi):
        px, py, pz = x[i, 0], x[i, 1], x[i, 2]
        best, jj, feat_b, qbx, qby, qbz = _closest_of(px, py, pz, start[i], start[i + 1], cand, cc)
        _signed_at(i, px, py, pz, best, cc[jj], cand[jj], feat_b, qbx, qby, qbz, pn, s_out, g_out)


@numba.njit(cache=True, nogil=True)
def _local_sdf_kept(x, start, cand, corner, pn, s_out, g_out, dist):  # pragma: no cover
    """:func:`_local_sdf` over every point, keeping each candidate's distance in ``dist`` (aligned with
    ``cand``)."""
    for i in range(x.shape[0]):
        px, py, pz = x[i, 0], x[i, 1], x[i, 2]
        best = np.inf
        tri_b, feat_b = -1, 0
        qbx = qby = qbz = 0.0
        for jj in range(start[i], start[i + 1]):
            tri = cand[jj]
            dd, feat, qx, qy, qz = _closest_on(px, py, pz, tri, corner)
            dist[jj] = dd
            if dd < best:
                best, tri_b, feat_b = dd, tri, feat
                qbx, qby, qbz = qx, qy, qz
        _signed_at(i, px, py, pz, best, corner[tri_b], tri_b, feat_b, qbx, qby, qbz, pn, s_out, g_out)


@numba.njit(cache=True, nogil=True)
def _local_contact(x, start, cand, cc, pn, pts, lo, hi, s_out, g_out):  # pragma: no cover - compiled
    """:func:`_local_sdf` for spheres of ``radius`` whose contacts with the wall alone matter: a sphere that
    provably does not touch (``d0 + |x - x0| <= -radius``: sdf is 1-Lipschitz) is not searched; one inside at
    ``x0`` whose closest candidate lies beyond ``beyond`` neither touches nor crosses the wall (see
    :meth:`TriangleMesh.near`).  Both get a signed distance ``<= -radius`` and no gradient.  The lists are
    nearest first (:func:`_within_nearest_first`), searched as far as a candidate can still be nearer.
    ``pts[i]``: point i's ``(x0 (3), d0, radius, beyond)``; ``cc[jj]``: candidate jj's corner row, ``dist0``,
    ``rank`` (:class:`LocalSurface`)."""
    for i in range(lo, hi):
        px, py, pz = x[i, 0], x[i, 1], x[i, 2]
        moved = np.sqrt((px - pts[i, 0]) ** 2 + (py - pts[i, 1]) ** 2 + (pz - pts[i, 2]) ** 2)
        d0 = pts[i, 3]
        if d0 + moved <= -pts[i, 4]:
            s_out[i] = d0 + moved
            continue
        best, jj, feat_b, qbx, qby, qbz = _closest_of_nearest_first(px, py, pz, start[i], start[i + 1], moved, cc)
        if d0 <= 0 and best > pts[i, 5]:
            s_out[i] = -best
            continue
        _signed_at(i, px, py, pz, best, cc[jj], cand[jj], feat_b, qbx, qby, qbz, pn, s_out, g_out)
