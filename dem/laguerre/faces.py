"""The area of each named face of the solid inside each clipped cell, for face electrodes.

For every named face, ``a_i``, the area of the face inside clipped cell i, exactly: a plane face is the section
of the cell by the plane (edge crossings, ordered about the normal) clipped by the other planes and the cylinder
of each part it bounds; a cylinder face is ``R ∫ L(φ) dφ``, the cell's chord along the axis integrated in
closed form between breakpoints (:mod:`.cylarea`).  A face of the base is its surface in the signed sum of all
parts (a cutter removes its piece); a face of cutter k is its surface in part k alone.  The face's potential
reaches cell i through a boundary branch ``a_i / (rho_e h_i)``, the two-point flux between the centre and the
face (:func:`dem.face_electrode`):

* plane face: ``h_i`` the centre's distance to the plane.  A linear potential with the face as an
  equipotential solves the scheme exactly (the rod and the box: R = rho L / A to round-off);
* cylinder face of radius R: ``h_i = R |ln(rho_i / R)|``, the exact length of the radial (log) field.  At any
  curved equipotential, Laplace's equation fixes the second normal derivative (``u_ss = -kappa u_s``), so this
  length is consistent to second order for every field; the straight ``|rho_i - R|`` is first order (the
  coaxial shell of ``tests/test_face_electrodes.py`` measures both).  For a centre nearer the axis than R / 2
  (a cylinder a few elements across) the straight distance is used.

Distances are floored at ``DISTANCE_FLOOR r_i`` (a centre on the face: a nearly imposed potential, never an
infinite conductance).  The face branch's Joule power heats its own cell (``dem.thermal.joule_sources``).
(A triangulated solid's faces are integrated by :mod:`.mesh`.)
"""

from __future__ import annotations

import numba
import numpy as np

from ..containers import Difference
from .cells import on_threads
from .clipping import _clip_part, _sort_about
from .cylarea import cylinder_area
from .parts import _pack_parts, _Part

#: centre-to-face distances are floored at this fraction of the element radius (a centre on the face would
#: give an infinite conductance; the floor makes it a nearly imposed potential instead)
DISTANCE_FLOOR = 1e-3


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


@numba.njit(cache=True, nogil=True)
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
    prims = [container] if not isinstance(container, Difference) else [container.base, *container.cutters]
    owners = [k for k, p in enumerate(prims) if name in p.face_names]
    if len(owners) != 1:
        container.face_distance(name, np.zeros((1, 3)))  # the container's own error: unknown or ambiguous
        raise KeyError(f"unknown face {name!r}")
    p = prims[owners[0]]
    return owners[0], p._canonical(name)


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
            if tag != (prim, canon):
                continue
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
    factor ``sum_s a_s / h_s`` [scale] over the face's surfaces s (module docstring)."""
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
        a_s = on_threads(_face_areas, cells, cstart, cfacet, csign, pairs, start, ring, pv, pts, is_plane, surf,
                         psign, pplanes, pnpl, pcyl, phas)
        area += a_s
        shape += a_s / h
    return area, shape
