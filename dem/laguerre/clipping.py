"""Exact clipping of facets and cells by the convex parts of the solid (compiled kernels).

* A facet polygon is clipped by the planes (Sutherland-Hodgman) and then by the cylinder: in the facet's plane
  the cylinder is an ellipse (semi-axes R and R / |cos theta|); an affine map takes it to the unit disc, where
  polygon ∩ disc = the polygon of the clipped vertices and chords (its area computed in 3-D) plus the circular
  segments (Δφ - sin Δφ) / 2, scaled back by R^2 / |cos theta|.  A facet parallel to the axis
  (|cos theta| < ``PARALLEL_COS``) is clipped by the strip instead.  Only facets whose bounding ball meets the
  surface (from ``container.sdf``) are clipped; the others are wholly inside (full area) or outside (0).
* Cell volumes: cells whose bounding ball lies inside the solid: ``sum_f A_f h_f / 3`` (pyramids from
  ``x_i``).  The others: the cell polyhedron is clipped by each part's planes (faces clipped, a cap face added
  per plane), then, if the part has a cylinder, the divergence theorem with the axial field
  ``F = ((x - b) . a) a`` (div F = 1, no flux through the curved surface):
  ``V = sum_faces (N_f . a) ∫_{face ∩ cylinder} (x - b) . a dA``, with the exact area and first moment of each
  polygon ∩ ellipse (segment centroids in closed form).  So volumes are exact to round-off for every supported
  solid, curved ones included (``tests/test_laguerre.py``).
* Facets of clipped area < ``AREA_FLOOR`` rbar^2 (round-off slivers) carry no branch; no division by an area.
"""

from __future__ import annotations

import numba
import numpy as np

#: facets of clipped area below this many rbar^2 carry no branch (round-off slivers)
AREA_FLOOR = 1e-12


#: a facet is parallel to the cylinder axis (strip, not ellipse) below this |cos theta|
PARALLEL_COS = 1e-12


_TOL = 1e-9  # geometric slack of the inside/outside tests, in rbar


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


@numba.njit(cache=True, nogil=True)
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


@numba.njit(cache=True, nogil=True)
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
