"""The tessellation of a packing, clipped by the solid: :func:`tessellate` and the :class:`Cells` it returns.

The driver: the facets of the power cells (built one by one, :mod:`.cells`, or from Qhull's regular
triangulation, :mod:`.triangulation`), then facet areas, cell volumes and the named faces' areas per cell,
clipped exactly, by one of two routes: a solid made of primitives as signed convex parts (:mod:`.parts`,
:mod:`.clipping`, :mod:`.faces`: planes and exact cylinders), or a triangulated surface, convex or not
(:mod:`.mesh`).  Costs: ``make bench`` (``reports/bench/bench.md``).
"""

from __future__ import annotations

import time
import warnings
from dataclasses import dataclass

import numpy as np
from scipy.spatial import ConvexHull

from ..surface import TriangleMesh
from .cells import CellCapacityError, hull_planes, on_threads, power_cells, void_points
from .clipping import _TOL, AREA_FLOOR, _cell_volumes, _clipped_areas
from .faces import DISTANCE_FLOOR, _face_plans, _run_face
from .mesh import MeshSolid
from .parts import _pack_parts, _parts
from .triangulation import FRAME_MARGIN, FRAME_SPACING, _cell_lists, _facet_geometry, _frame, _power_vertices, _rings


def _qhull_facets(pts, w, n):
    """The facets from the regular triangulation (Qhull's lower hull of the lifted points)."""
    lift = np.c_[pts, np.einsum("ij,ij->i", pts, pts) - w]
    hull = ConvexHull(lift)
    low = hull.equations[:, 3] < 0.0
    tets = np.ascontiguousarray(hull.simplices[low].astype(np.int64))
    remap = np.full(len(low), -1, dtype=np.int64)
    remap[low] = np.arange(int(low.sum()))
    nbr = np.ascontiguousarray(remap[hull.neighbors[low]])
    pv, n_flat = _power_vertices(pts, w, tets, hull.equations[low])
    pairs, start, ring, n_open = _rings(tets, nbr, n, pv, pts)
    empty = np.ones(n, dtype=bool)
    empty[tets[tets < n]] = False
    return pairs, start, ring, pv, empty, n_open, n_flat


@dataclass(frozen=True)
class Cells:
    """The clipped power cells of a packing [SI].

    pairs (m, 2) int64 i < j: cells sharing a facet of clipped area > AREA_FLOOR rbar^2; area_m2 (m,) that
    clipped area; distance_m (m,) ``|x_i - x_j|``; volume_m3 (n,) clipped cell volumes; normal (m, 3) unit
    ``(x_j - x_i) / d_ij``; full_area_m2 (m,) unclipped facet areas; empty (n,) bool: empty power cell;
    faces: ``{face name: (cells (k,) int64, area_m2 (k,), distance_m (k,))}``, the area of each named face of
    the solid that each cell covers (cells with area > AREA_FLOOR rbar^2), exact for plane and cylinder faces,
    and the effective centre-to-face distance (:mod:`.faces`, :mod:`.mesh`);
    stats: counts and timings; boundary_m2 (n, 3): for a triangulated solid, ``sum_t A_it n_t``, the
    area-weighted outward normal of the solid's surface inside each cell (with the facets', it closes the
    cell), else None.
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
    boundary_m2: np.ndarray | None = None


#: how the power cells are built: one by one (:mod:`.cells`), or from Qhull's 4-D hull (:mod:`.triangulation`)
METHODS = ("cells", "qhull")


def tessellate(x, r, container, faces=None, method="cells") -> Cells:
    """Power cells of spheres (centres ``x`` (n, 3), radii ``r`` (n,) [m]) clipped by ``container``.

    faces : the named faces of the solid whose area per cell to compute (default: all of them; ``()``: none).
    method : ``"cells"`` (each cell cut from its neighbours' planes, both cores) or ``"qhull"`` (the regular
    triangulation as a 4-D lower hull); the two agree to round-off (``tests/test_laguerre.py``).
    """
    if method not in METHODS:
        raise ValueError(f"method must be one of {METHODS}, got {method!r}")
    t0 = time.perf_counter()
    x = np.ascontiguousarray(x, dtype=float)
    r = np.ascontiguousarray(r, dtype=float)
    n = len(x)
    surface = isinstance(container, TriangleMesh)
    parts = None if surface else _parts(container)
    rbar = float(r.mean())
    centre = x.mean(axis=0)
    y = (x - centre) / rbar
    lo, hi = (np.asarray(b, float) for b in container.bounds)
    lo = np.minimum((lo - centre) / rbar, y.min(axis=0))
    hi = np.maximum((hi - centre) / rbar, y.max(axis=0))
    if surface:
        solid = MeshSolid(container, centre, rbar)
    else:
        tsign, planes, npl, cyl, has_cyl = _pack_parts(parts, centre, rbar)
    extent = float(np.max(hi - lo))
    # the frame must lie farther (in power distance) from every point of the solid than the nearest element;
    # 4 rbar suffices for a packing; a sparse cloud of spheres gets a frame farther out
    csd = container.sdf(x) / rbar  # each element's signed distance to the surface [rbar]
    attempts = 0
    counts = None
    n_flat = 0
    for margin in (FRAME_MARGIN, FRAME_MARGIN + extent, FRAME_MARGIN + 8.0 * extent):
        attempts += 1
        if method == "cells":  # no frame: the cells are cut by planes that hold the solid instead
            hull = hull_planes(container, centre, rbar)
            void = void_points(container, centre, rbar, hull)
            pts = np.concatenate([y, void])
            try:
                pairs, start, ring, pv, empty, mirror, counts = power_cells(
                    pts, np.r_[(r / rbar) ** 2, np.zeros(len(void))], hull, np.maximum(-csd, 0.0), n_real=n,
                    extent=float(np.linalg.norm(hi - lo)))
                pts = np.ascontiguousarray(np.concatenate([pts, mirror]))
            except CellCapacityError:  # a pathological cell: the regular triangulation instead
                warnings.warn("dem-laguerre: a power cell outgrew the cell builder; building the cells from "
                              "Qhull's hull instead", RuntimeWarning, stacklevel=2)
                return tessellate(x, r, container, faces, method="qhull")
            n_open = 0
        else:
            pts = np.ascontiguousarray(np.concatenate([y, _frame(lo, hi, margin, max(FRAME_SPACING, margin))]))
            w = np.concatenate([(r / rbar) ** 2, np.zeros(len(pts) - n)])
            pairs, start, ring, pv, empty, n_open, n_flat = _qhull_facets(pts, w, n)
        if n_open:
            raise RuntimeError(f"dem-laguerre: {n_open} edges at a real element have an open ring of "
                               "tetrahedra (a real cell is unbounded): the dummy frame failed")
        area, cen, rad = _facet_geometry(pairs, start, ring, pv, pts)
        # clip the facets: wholly inside (full area), wholly outside (0), or exactly
        sd = container.sdf(cen * rbar + centre) / rbar
        clipped = np.where(sd <= -(rad + _TOL), area, 0.0)
        near = np.nonzero(np.abs(sd) < rad + _TOL)[0]
        if surface:
            clipped[near] = solid.facet_areas(near, pairs, start, ring, pv, pts, cen, rad)
        else:
            clipped[near] = on_threads(_clipped_areas, near, pairs, start, ring, pv, pts, tsign, planes, npl, cyl,
                                       has_cyl)
        clipped[clipped < AREA_FLOOR] = 0.0
        real = pairs[:, 1] < n
        leak = clipped[~real]
        if not (len(leak) and leak.max() > 0.0):
            break
        if method == "cells":
            raise RuntimeError(f"dem-laguerre: a hull plane cuts into the solid (facet area {leak.max():.3g} "
                               "rbar^2 inside it)")
    else:
        raise RuntimeError(f"dem-laguerre: a dummy cell reaches into the solid (facet area {leak.max():.3g} "
                           "rbar^2) even with a far frame: do the spheres fill the container?")
    t_clip = time.perf_counter() - t0

    # volumes: pyramids from x_i on wholly interior cells, exact polyhedron clipping on the others
    nrm, dist, hi_, hj_, creach, vol, cstart, cfacet, csign = _cell_lists(pairs, pts, cen, rad, area, n)
    bcells = np.nonzero(csd > -(creach + _TOL))[0]
    if surface:  # the divergence theorem over the cell's clipped facets and the surface inside it (.mesh)
        t_cell, t_tri, t_area, t_dist = solid.cell_surfaces(bcells, cstart, cfacet, csign, pairs, start,
                                                            ring, pv, pts, creach)
        closed = (np.bincount(pairs[:, 0], clipped * hi_, n) + np.bincount(pairs[real, 1], clipped[real] * hj_[real], n)
                  + np.bincount(t_cell, t_area * t_dist, n)) / 3.0
        vol[bcells] = closed[bcells]
    else:
        vol[bcells] = on_threads(_cell_volumes, bcells, cstart, cfacet, csign, pairs, start, ring, pv, pts, tsign,
                                 planes, npl, cyl, has_cyl)
    vol = np.maximum(vol, 0.0)
    t_vol = time.perf_counter() - t0 - t_clip

    # the named faces: cells whose bounding ball meets the face's surface
    names = tuple(faces) if faces is not None else tuple(
        f for f in container.face_names if container.face_names.count(f) == 1)  # (an ambiguous name: none)
    face_area = {}
    if surface:  # a face's area in a cell: its triangles' areas inside the cell; the length: to each one's plane
        for name in names:
            sel = np.isin(t_tri, container.face_triangles(name)) & (t_area > 0)
            length = np.maximum(t_dist[sel], DISTANCE_FLOOR * r[t_cell[sel]] / rbar)
            a = np.bincount(t_cell[sel], t_area[sel], n)
            shape = np.bincount(t_cell[sel], t_area[sel] / length, n)
            hit = np.nonzero(a > AREA_FLOOR)[0]
            face_area[name] = (hit.astype(np.int64), a[hit] * rbar**2, (a[hit] / shape[hit]) * rbar)
    plans = _face_plans(container, parts, names) if names and not surface else {}
    cell_lists = (cstart, cfacet, csign)
    tess = (pairs, start, ring, pv, pts)
    for name, plan in plans.items():
        near_face = np.nonzero(container.face_distance(name, x) / rbar <= creach + _TOL)[0]
        a, shape = _run_face(plan, near_face, cell_lists, tess, parts, centre, rbar, y, r / rbar)
        hit = a > AREA_FLOOR
        face_area[name] = (near_face[hit].astype(np.int64), a[hit] * rbar**2, (a[hit] / shape[hit]) * rbar)
    t_faces = time.perf_counter() - t0 - t_clip - t_vol

    keep = real & (clipped > 0.0)
    boundary = None
    if surface:
        vec = t_area[:, None] * solid.fn[t_tri] * rbar**2
        boundary = np.stack([np.bincount(t_cell, vec[:, k], n) for k in range(3)], axis=1)
    stats = {"method": method, "n_dummy": len(pts) - n, "n_power_vertices": len(pv), "n_flat_tetrahedra": n_flat,
             "n_facets": int(real.sum()), "n_branches": int(keep.sum()), "n_near_facets": len(near),
             "n_boundary_cells": len(bcells), "n_empty_cells": int(empty.sum()),
             "frame_attempts": attempts, "facets_s": t_clip, "volume_s": t_vol, "faces_s": t_faces,
             "wall_s": time.perf_counter() - t0}
    if counts is not None:  # the cell builder's work: candidate planes, tested, cut; balls searched; restarts
        stats["cell_counts"] = dict(zip(("candidates", "tested", "cuts", "balls", "restarts"), counts.tolist(),
                                        strict=True))
    return Cells(pairs[keep], clipped[keep] * rbar**2, dist[keep] * rbar, vol * rbar**3, nrm[keep],
                 area[keep] * rbar**2, empty, face_area, stats, boundary)
