"""The regular triangulation of the weighted centres, its power vertices and the facet of each edge.

* Regular triangulation = lower convex hull of the lifted points ``(x, |x|^2 - r^2)`` in 4-D (scipy's Qhull,
  triangulated output).  Far "dummy" points (weight 0, a jittered grid on a box ``FRAME_MARGIN`` rbar outside
  the container's bounding box) make every real cell bounded; facets between a real cell and a dummy are used
  only to close the cells and must clip to zero area (checked by :func:`~.tessellation.tessellate`).
* Power vertices are the orthocentres of the tetrahedra (3x3 solve on edge vectors; for a flat tetrahedron,
  as from 5 co-spherical points, the vertex of Qhull's hyperplane instead, which the triangulated pieces of a
  merged facet share).  The facet of an edge is the ring of power vertices of the tetrahedra around it, in
  adjacency order (walked through the tetrahedra's neighbours), oriented along ``x_j - x_i``.
* Empty cells: a sphere whose lifted point is above the lower hull (a small sphere swallowed by its
  neighbours' cells) has an empty power cell: its element gets volume 0 and no branch.  The network leaves it
  floating (excluded, potential NaN); ``dem.thermal.heat_capacity`` refuses zero volumes.
"""

from __future__ import annotations

import numba
import numpy as np

#: dummy frame: margin outside the bounding box and grid spacing, in rbar
FRAME_MARGIN, FRAME_SPACING = 4.0, 4.0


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


@numba.njit(cache=True)
def _cell_lists(pairs, pts, cen, rad, area, n):  # pragma: no cover - compiled
    """Per facet: unit normal ``(x_j - x_i) / d``, d, the distances h_i, h_j of its plane from x_i, x_j; per
    real cell (the first n points): its bounding radius about x_i (facet centres plus radii), its pyramid
    volume ``sum A h / 3``, and its facet list (facets as i, then as j, each in facet order; sign +1 / -1)."""
    m = pairs.shape[0]
    nrm = np.empty((m, 3))
    dist = np.empty(m)
    hi = np.empty(m)
    hj = np.empty(m)
    creach = np.zeros(n)
    vol = np.zeros(n)
    count = np.zeros(n + 1, dtype=np.int64)
    for f in range(m):
        i, j = pairs[f, 0], pairs[f, 1]
        dx, dy, dz = pts[j, 0] - pts[i, 0], pts[j, 1] - pts[i, 1], pts[j, 2] - pts[i, 2]
        d = np.sqrt(dx * dx + dy * dy + dz * dz)
        dx, dy, dz = dx / d, dy / d, dz / d
        nrm[f, 0], nrm[f, 1], nrm[f, 2] = dx, dy, dz
        dist[f] = d
        ex, ey, ez = cen[f, 0] - pts[i, 0], cen[f, 1] - pts[i, 1], cen[f, 2] - pts[i, 2]
        hi[f] = ex * dx + ey * dy + ez * dz
        creach[i] = max(creach[i], np.sqrt(ex * ex + ey * ey + ez * ez) + rad[f])
        vol[i] += area[f] * hi[f] / 3.0
        count[i + 1] += 1
        ex, ey, ez = pts[j, 0] - cen[f, 0], pts[j, 1] - cen[f, 1], pts[j, 2] - cen[f, 2]
        hj[f] = ex * dx + ey * dy + ez * dz
        if j < n:
            creach[j] = max(creach[j], np.sqrt(ex * ex + ey * ey + ez * ez) + rad[f])
            vol[j] += area[f] * hj[f] / 3.0
            count[j + 1] += 1
    cstart = np.cumsum(count)
    fill = cstart[:-1].copy()
    cfacet = np.empty(cstart[-1], dtype=np.int64)
    csign = np.empty(cstart[-1])
    for f in range(m):
        i = pairs[f, 0]
        cfacet[fill[i]] = f
        csign[fill[i]] = 1.0
        fill[i] += 1
    for f in range(m):
        j = pairs[f, 1]
        if j < n:
            cfacet[fill[j]] = f
            csign[fill[j]] = -1.0
            fill[j] += 1
    return nrm, dist, hi, hj, creach, vol, cstart, cfacet, csign
