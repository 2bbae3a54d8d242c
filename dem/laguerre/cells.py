"""Power cells one by one (the voro++ construction): each cell cut from a cube by its neighbours' planes.

The cell of ``x_i`` (weight ``w_i = r_i^2``) is ``{z : |z - x_i|^2 - w_i <= |z - x_j|^2 - w_j for all j}``.
Starting from a cube about ``x_i`` it is cut (:func:`_cut`: Sutherland-Hodgman on each face, the cap's cut
points sorted by angle; each face remembers the plane that made it) by the radical plane of each neighbour,
nearest plane first, the plane of ``j`` lying at ``(d^2 + w_i - w_j) / 2d`` from ``x_i``.  Every neighbour
beyond the ball searched so far (radius ``d``) has its plane beyond ``(d^2 + w_i - w_max) / 2d``, increasing in
``d`` once ``d^2 > w_max - w_i``: the cell is final when that bound passes its farthest vertex; else the ball
widens.  A cell that keeps a face of the cube is started again from a cube twice as large.

Only ``cell ∩ solid`` matters, so the cells are also cut by planes that hold the solid (:func:`hull_planes`:
a box's faces, a cylinder's caps and a circumscribed prism, a triangulated solid's bounding box and largest
convex-hull planes), and dummy points fill the hull where it is far from a concave surface
(:func:`void_points`); the dummies' facets must clip to zero area (checked by the caller).  A face on a hull
plane becomes the facet toward the cell's mirror image in that plane, so every cell is closed by its facets.

The output is that of :func:`.triangulation._rings` (pairs ``i < j``, rings of power vertices
counter-clockwise about ``x_j - x_i``): facet ``(i, j)`` is cell ``i``'s face toward ``j``.  Cells are built
in grid order (neighbours close in memory), on numba's thread count of threads (the kernel releases the GIL).
``tests/test_laguerre.py`` checks the cells against Qhull's regular triangulation to round-off on boxes,
cylinders, differences, non-convex surfaces, strongly polydisperse packings and a cubic lattice; ``make bench``
times both (``reports/bench/bench.md``).
"""

from __future__ import annotations

from concurrent.futures import ThreadPoolExecutor

import numba
import numpy as np

#: a plane within this distance [rbar] of every vertex outside it does not cut (round-off touches)
CUT_SLACK = 1e-12

#: grid bin [rbar], first search radius [rbar] of the neighbour balls, half-side [rbar] of the starting cube
BIN, FIRST_RADIUS, START_CUBE = 2.0, 3.5, 2.0

#: the hull planes are pushed out by HULL_SLACK [rbar]; a cylinder's prism stays within SIDE_GAP [rbar]; a
#: triangulated solid gives its bounding box and its hull's MAX_HULL_PLANES largest planes (any subset of the
#: hull's planes holds the solid; the void points fill what they leave)
HULL_SLACK, SIDE_GAP, MAX_HULL_PLANES = 1e-6, 0.25, 256

#: dummy points fill the hull where it is farther than VOID_MARGIN [rbar] from the solid, VOID_SPACING apart
VOID_MARGIN, VOID_SPACING = 3.0, 3.0

_MAXF, _MAXV = 256, 4096  # face and face-vertex capacity of one cell (a cell over it: error code 2)


class CellCapacityError(RuntimeError):
    """A cell outgrew the builder's buffers (:func:`~.tessellation.tessellate` then builds them from Qhull's
    hull instead)."""


@numba.njit(cache=True)
def _sort_cap(pts, k, nx, ny, nz, ang, out, off):  # pragma: no cover - compiled
    """The convex polygon of pts[:k] (in a plane of unit normal n), counter-clockwise about n, into
    out[off:off + k] (insertion sort by angle about the mean; k is small)."""
    if abs(nx) < 0.9:
        tx, ty, tz = 1.0, 0.0, 0.0
    else:
        tx, ty, tz = 0.0, 1.0, 0.0
    tn = tx * nx + ty * ny + tz * nz
    ux, uy, uz = tx - tn * nx, ty - tn * ny, tz - tn * nz
    un = np.sqrt(ux * ux + uy * uy + uz * uz)
    ux, uy, uz = ux / un, uy / un, uz / un
    vx, vy, vz = ny * uz - nz * uy, nz * ux - nx * uz, nx * uy - ny * ux
    cx = cy = cz = 0.0
    for i in range(k):
        cx += pts[i, 0]
        cy += pts[i, 1]
        cz += pts[i, 2]
    cx /= k
    cy /= k
    cz /= k
    for i in range(k):
        dx, dy, dz = pts[i, 0] - cx, pts[i, 1] - cy, pts[i, 2] - cz
        a = np.arctan2(dx * vx + dy * vy + dz * vz, dx * ux + dy * uy + dz * uz)
        m = off + i
        while m > off and ang[m - 1 - off] > a:
            ang[m - off] = ang[m - 1 - off]
            out[m, 0], out[m, 1], out[m, 2] = out[m - 1, 0], out[m - 1, 1], out[m - 1, 2]
            m -= 1
        ang[m - off] = a
        out[m, 0], out[m, 1], out[m, 2] = pts[i, 0], pts[i, 1], pts[i, 2]


@numba.njit(cache=True)
def _cut(A, As, Aid, sv, nf, nx, ny, nz, d, jid, B, Bs, Bid, cut, capbuf, ang):  # pragma: no cover - compiled
    """Cell (faces A[As[f]:As[f+1]] counter-clockwise about their outward normals, made by neighbours Aid;
    sv: each vertex's n . z - d) ∩ {n . z <= d} into B*; the cap face is made by ``jid``.  An intersection is
    computed from the inside end to the outside end, so the two faces sharing an edge get bitwise the same
    point.  Returns (face count, squared distance of the farthest vertex from the origin)."""
    m = 0
    ng = 0
    nc = 0
    r2 = 0.0
    Bs[0] = 0
    for f in range(nf):
        s0 = As[f]
        k = As[f + 1] - s0
        kk = 0
        for q in range(k):
            a = s0 + q
            b = a + 1 if q + 1 < k else s0
            sa = sv[a]
            sb = sv[b]
            pin = sa <= 0.0
            if pin:
                B[m + kk, 0], B[m + kk, 1], B[m + kk, 2] = A[a, 0], A[a, 1], A[a, 2]
                kk += 1
            if pin != (sb <= 0.0):
                if pin:
                    u, v, su, sw = a, b, sa, sb
                else:
                    u, v, su, sw = b, a, sb, sa
                t = su / (su - sw)
                for c in range(3):
                    x = A[u, c] + t * (A[v, c] - A[u, c])
                    B[m + kk, c] = x
                    cut[nc, c] = x
                kk += 1
                nc += 1
        if kk >= 3:
            for q in range(m, m + kk):
                r2 = max(r2, B[q, 0] * B[q, 0] + B[q, 1] * B[q, 1] + B[q, 2] * B[q, 2])
            Bid[ng] = Aid[f]
            m += kk
            ng += 1
            Bs[ng] = m
    if nc >= 3:  # the cap: the distinct cut points, by angle about n
        nu = 0
        for i in range(nc):
            dup = False
            for j in range(nu):
                if cut[i, 0] == capbuf[j, 0] and cut[i, 1] == capbuf[j, 1] and cut[i, 2] == capbuf[j, 2]:
                    dup = True
                    break
            if not dup:
                capbuf[nu, 0], capbuf[nu, 1], capbuf[nu, 2] = cut[i, 0], cut[i, 1], cut[i, 2]
                nu += 1
        if nu >= 3:
            _sort_cap(capbuf, nu, nx, ny, nz, ang, B, m)
            m += nu
            Bid[ng] = jid
            ng += 1
            Bs[ng] = m
    return ng, r2


@numba.njit(cache=True)
def _grown(cand, cdist, cpd):  # pragma: no cover - compiled
    """The candidate buffers (grid index or -1 - hull plane, distance, plane distance), twice as long.  The
    kernel writes a candidate in place and calls this only when they are full: a call that returned the
    three arrays for every candidate cost their reference counts (the kernel at 200 000: 3.8-4.4 -> 3.7 s)."""
    return (np.concatenate((cand, np.empty(len(cand), dtype=np.int64))),
            np.concatenate((cdist, np.empty(len(cdist)))), np.concatenate((cpd, np.empty(len(cpd)))))


@numba.njit(cache=True)
def _cube(A, As, Aid, s):  # pragma: no cover - compiled
    """The cube [-s, s]^3, faces counter-clockwise about their outward normals, made by ``CUBE``."""
    quads = ((0, 3, 2, 1), (4, 5, 6, 7), (0, 1, 5, 4), (2, 3, 7, 6), (0, 4, 7, 3), (1, 2, 6, 5))
    for f in range(6):
        for v in range(4):
            c = quads[f][v]
            A[4 * f + v, 0] = s if c in (1, 2, 5, 6) else -s
            A[4 * f + v, 1] = s if c in (2, 3, 6, 7) else -s
            A[4 * f + v, 2] = s if c >= 4 else -s
        As[f + 1] = 4 * f + 4
        Aid[f] = CUBE
    As[0] = 0
    return 6


#: face made by the starting cube (a cell that keeps one was started too small); by hull plane p: HULL - p
CUBE, HULL = -2, -3
_LAST = 1 << 40


@numba.njit(cache=True, nogil=True)
def _cells(c0, c1, todo, w, wmax, glo, h, dims, gstart, gorder, gpts, gw, hull, depth, extent):  # pragma: no cover
    """The cells of points gorder[todo[c0:c1]]; returns (pairs, start, ring, pv, empty flags, counts, error
    code).
    The grid: bin b holds points gorder[gstart[b]:gstart[b + 1]], whose centres and weights are copied in that
    order into gpts, gw (the neighbours of a cell are then close in memory).

    hull (k, 4): planes ``u . z <= h`` that hold the solid (the cells are cut by them: nothing inside the
    solid changes); depth (n,): a lower bound of each point's distance to them, in grid order; extent: the
    diameter of a box that holds the points and the region the hull planes bound (a cell still open from a
    cube of twice that side is never closed by them)."""
    nfacet = 0
    nring = 0
    npv = 0
    pairs = np.empty((16 * (c1 - c0) + 16, 2), dtype=np.int64)
    start = np.zeros(16 * (c1 - c0) + 17, dtype=np.int64)
    ring = np.empty(96 * (c1 - c0) + 64, dtype=np.int64)
    pv = np.empty((48 * (c1 - c0) + 64, 3))
    empty = np.zeros(c1 - c0, dtype=np.bool_)
    counts = np.zeros(5, dtype=np.int64)  # gathered, tested, cut, widened, restarted
    A = np.empty((_MAXV, 3))
    As = np.zeros(_MAXF + 1, dtype=np.int64)
    Aid = np.empty(_MAXF, dtype=np.int64)
    B = np.empty((_MAXV, 3))
    Bs = np.zeros(_MAXF + 1, dtype=np.int64)
    Bid = np.empty(_MAXF, dtype=np.int64)
    sv = np.empty(_MAXV)
    cut = np.empty((2 * _MAXF + 8, 3))
    capbuf = np.empty((2 * _MAXF + 8, 3))
    ang = np.empty(2 * _MAXF + 8)
    cand = np.empty(1024, dtype=np.int64)
    cdist = np.empty(1024)
    cpd = np.empty(1024)
    order = np.empty(_MAXF, dtype=np.int64)
    fkey = np.empty(_MAXF, dtype=np.int64)
    uniq = np.empty(_MAXV, dtype=np.int64)
    span = 0.0
    for c in range(3):
        span += (h * dims[c]) ** 2
    span = np.sqrt(span)
    for qq in range(c0, c1):  # in grid order: a cell's neighbours are mostly the last cell's
        qi = todo[qq]
        i = gorder[qi]
        xi0, xi1, xi2 = gpts[qi, 0], gpts[qi, 1], gpts[qi, 2]
        side = START_CUBE * max(1.0, np.sqrt(w[i]))
        while True:  # until no face of the starting cube is left
            nf = _cube(A, As, Aid, side)
            rmax = np.sqrt(3.0) * side
            inner = -1.0
            outer = FIRST_RADIUS * max(1.0, np.sqrt(w[i]))
            hull_in = depth[qi] >= rmax  # the hull planes are offered with the first ball (if they may cut)
            done = False
            while not done:
                # candidates: neighbours at inner < d <= outer (and the hull planes), by their plane's distance
                k = 0
                lo0 = max(0, int(np.floor((xi0 - outer - glo[0]) / h)))
                lo1 = max(0, int(np.floor((xi1 - outer - glo[1]) / h)))
                lo2 = max(0, int(np.floor((xi2 - outer - glo[2]) / h)))
                hi0 = min(dims[0] - 1, int(np.floor((xi0 + outer - glo[0]) / h)))
                hi1 = min(dims[1] - 1, int(np.floor((xi1 + outer - glo[1]) / h)))
                hi2 = min(dims[2] - 1, int(np.floor((xi2 + outer - glo[2]) / h)))
                for b0 in range(lo0, hi0 + 1):
                    for b1 in range(lo1, hi1 + 1):
                        for b2 in range(lo2, hi2 + 1):
                            b = (b0 * dims[1] + b1) * dims[2] + b2
                            for q in range(gstart[b], gstart[b + 1]):
                                dd = np.sqrt((gpts[q, 0] - xi0) ** 2 + (gpts[q, 1] - xi1) ** 2
                                             + (gpts[q, 2] - xi2) ** 2)
                                if dd <= inner or dd > outer or gorder[q] == i:
                                    continue
                                if dd == 0.0:  # two equal centres
                                    return pairs[:0], start[:1], ring[:0], pv[:0], empty, counts, 3
                                pd = (dd * dd + w[i] - gw[q]) / (2.0 * dd)
                                if pd >= rmax:
                                    continue
                                if k == len(cand):
                                    cand, cdist, cpd = _grown(cand, cdist, cpd)
                                cand[k], cdist[k], cpd[k] = q, dd, pd
                                k += 1
                if not hull_in:
                    hull_in = True
                    for p in range(hull.shape[0]):
                        pd = hull[p, 3] - (hull[p, 0] * xi0 + hull[p, 1] * xi1 + hull[p, 2] * xi2)
                        if pd >= rmax:
                            continue
                        if k == len(cand):
                            cand, cdist, cpd = _grown(cand, cdist, cpd)
                        cand[k], cdist[k], cpd[k] = -1 - p, 0.0, pd
                        k += 1
                counts[0] += k
                counts[3] += 1
                if k > 64:
                    srt = np.argsort(cpd[:k])
                    cand[:k] = cand[:k][srt]
                    cdist[:k] = cdist[:k][srt]
                    cpd[:k] = cpd[:k][srt]
                else:  # insertion sort
                    for q in range(1, k):
                        cq, dq, pq = cand[q], cdist[q], cpd[q]
                        m = q
                        while m > 0 and cpd[m - 1] > pq:
                            cand[m], cdist[m], cpd[m] = cand[m - 1], cdist[m - 1], cpd[m - 1]
                            m -= 1
                        cand[m], cdist[m], cpd[m] = cq, dq, pq
                for q in range(k):
                    dist = cpd[q]
                    if dist >= rmax:  # and so are the others: nothing more to cut in this ball
                        break
                    g = cand[q]
                    if g >= 0:
                        dd = cdist[q]
                        nx = (gpts[g, 0] - xi0) / dd
                        ny = (gpts[g, 1] - xi1) / dd
                        nz = (gpts[g, 2] - xi2) / dd
                        made = gorder[g]
                    else:
                        nx, ny, nz = hull[-1 - g, 0], hull[-1 - g, 1], hull[-1 - g, 2]
                        made = HULL - (-1 - g)
                    counts[1] += 1
                    far = -1.0
                    for v in range(As[nf]):
                        sv[v] = nx * A[v, 0] + ny * A[v, 1] + nz * A[v, 2] - dist
                        far = max(far, sv[v])
                    if far <= CUT_SLACK:
                        continue
                    counts[2] += 1
                    if As[nf] + 3 * nf + 8 > _MAXV or nf + 2 > _MAXF:
                        return pairs[:0], start[:1], ring[:0], pv[:0], empty, counts, 2
                    nf, r2 = _cut(A, As, Aid, sv, nf, nx, ny, nz, dist, made, B, Bs, Bid, cut, capbuf, ang)
                    A, B = B, A
                    As, Bs = Bs, As
                    Aid, Bid = Bid, Aid
                    if nf < 4:
                        nf = 0
                        break
                    rmax = np.sqrt(r2)
                if nf == 0:
                    break
                # every neighbour beyond the ball has its plane beyond (outer^2 + w_i - w_max) / (2 outer)
                if (outer * outer > wmax - w[i] and (outer * outer + w[i] - wmax) / (2.0 * outer) > rmax) \
                        or outer > 2.0 * span:
                    done = True
                else:
                    inner = outer
                    outer *= 1.5
            restart = False
            for f in range(nf):
                if Aid[f] == CUBE:
                    restart = True
            if not restart:
                break
            if side > 2.0 * max(span, extent):
                return pairs[:0], start[:1], ring[:0], pv[:0], empty, counts, 4  # the hull does not close
            side *= 2.0
            counts[4] += 1
        if nf == 0:
            empty[qq - c0] = True
            continue
        # emit the faces toward j > i by j, then those on hull planes; their vertices once each (cut copies
        # are bitwise equal)
        nk = 0
        for f in range(nf):
            if Aid[f] > i or Aid[f] <= HULL:
                key = Aid[f] if Aid[f] >= 0 else _LAST - Aid[f]
                m = nk
                while m > 0 and fkey[m - 1] > key:
                    order[m] = order[m - 1]
                    fkey[m] = fkey[m - 1]
                    m -= 1
                order[m] = f
                fkey[m] = key
                nk += 1
        need_f = nfacet + nk + 1
        if need_f >= len(pairs):
            pairs = np.concatenate((pairs, np.empty((len(pairs) + need_f, 2), dtype=np.int64)))
            start = np.concatenate((start, np.zeros(len(start) + need_f, dtype=np.int64)))
        need_r = nring + As[nf] + 1
        if need_r >= len(ring):
            ring = np.concatenate((ring, np.empty(len(ring) + need_r, dtype=np.int64)))
        if npv + As[nf] + 1 >= len(pv):
            pv = np.concatenate((pv, np.empty((len(pv) + npv + As[nf] + 1, 3))))
        nu = 0
        for q in range(nk):
            f = order[q]
            for v in range(As[f], As[f + 1]):
                idx = -1
                for u in range(nu):
                    s = uniq[u]
                    if A[s, 0] == A[v, 0] and A[s, 1] == A[v, 1] and A[s, 2] == A[v, 2]:
                        idx = u
                        break
                if idx < 0:
                    uniq[nu] = v
                    idx = nu
                    pv[npv + nu, 0] = A[v, 0] + xi0
                    pv[npv + nu, 1] = A[v, 1] + xi1
                    pv[npv + nu, 2] = A[v, 2] + xi2
                    nu += 1
                ring[nring] = npv + idx
                nring += 1
            pairs[nfacet, 0] = i
            pairs[nfacet, 1] = Aid[f]
            nfacet += 1
            start[nfacet] = nring
        npv += nu
    return pairs[:nfacet], start[:nfacet + 1], ring[:nring], pv[:npv], empty, counts, 0


@numba.njit(cache=True, nogil=True)
def _facet_counts(pairs, start, n_cell, n_vert):  # pragma: no cover - compiled
    """Add each cell's facets and ring entries in one part of the cells to ``n_cell`` and ``n_vert``."""
    for f in range(len(pairs)):
        n_cell[pairs[f, 0]] += 1
        n_vert[pairs[f, 0]] += start[f + 1] - start[f]


@numba.njit(cache=True, nogil=True)
def _copy_rows(src, dst, offset):  # pragma: no cover - compiled
    """``dst[offset:offset + len(src)] = src`` (off the GIL, so that the parts copy theirs side by side)."""
    for q in range(src.shape[0]):
        for c in range(src.shape[1]):
            dst[offset + q, c] = src[q, c]


@numba.njit(cache=True, nogil=True)
def _place(pairs, start, ring, pv_offset, first, at, out_pairs, out_start, out_ring):  # pragma: no cover
    """Copy one part's facets to their rows, cell ``i``'s from ``first[i]`` (its ring from ``at[i]``), in the
    order the part gave them, and its ring's vertices shifted by ``pv_offset`` (the part's place in ``pv``)."""
    for f in range(len(pairs)):
        i = pairs[f, 0]
        d = first[i]
        first[i] = d + 1
        out_pairs[d, 0] = i
        out_pairs[d, 1] = pairs[f, 1]
        r = at[i]
        out_start[d] = r
        for s in range(start[f], start[f + 1]):
            out_ring[r] = ring[s] + pv_offset
            r += 1
        at[i] = r


def _planes(container, rbar):
    """(k, 4) planes ``u . z <= h`` [m] whose intersection holds the solid, close to its convex hull."""
    from ..containers import Cylinder, Difference
    from ..surface import TriangleMesh

    while isinstance(container, Difference):
        container = container.base
    if isinstance(container, Cylinder):  # the end caps and a circumscribed prism (gap <= SIDE_GAP rbar)
        a, b, R, L = container.axis, container.base, container.radius, container.length
        k = int(np.clip(np.ceil(np.pi / np.arccos(1.0 / (1.0 + SIDE_GAP * rbar / R))), 8, 4096))
        e1 = np.cross(a, [1.0, 0.0, 0.0] if abs(a[0]) < 0.9 else [0.0, 1.0, 0.0])
        e1 /= np.linalg.norm(e1)
        e2 = np.cross(a, e1)
        phi = 2.0 * np.pi * np.arange(k) / k
        u = np.cos(phi)[:, None] * e1 + np.sin(phi)[:, None] * e2
        side = np.c_[u, u @ b + R / np.cos(np.pi / k)]
        return np.r_[[np.r_[a, a @ b + L], np.r_[-a, -(a @ b)]], side]
    lo, hi = (np.asarray(v, float) for v in container.bounds)  # a box: exact; any other solid: its box's
    box = np.r_[np.c_[np.eye(3), hi], np.c_[-np.eye(3), -lo]]
    if isinstance(container, TriangleMesh):  # and the largest planes of the hull of its vertices
        from scipy.spatial import ConvexHull

        hull = ConvexHull(container.v)
        eq = hull.equations  # n . z + c <= 0
        t = container.v[hull.simplices]
        area = 0.5 * np.linalg.norm(np.cross(t[:, 1] - t[:, 0], t[:, 2] - t[:, 0]), axis=1)
        key = np.round(eq / (np.abs(eq[:, 3:]).max() + 1e-300) * 1e9)
        _, plane, = np.unique(key, axis=0, return_inverse=True)
        plane = plane.reshape(-1)
        total = np.bincount(plane, area)
        first = np.full(len(total), len(eq))
        np.minimum.at(first, plane, np.arange(len(eq)))
        keep = first[np.argsort(-total, kind="stable")[:MAX_HULL_PLANES]]
        return np.r_[box, np.c_[eq[keep, :3], -eq[keep, 3]]]
    return box


def hull_planes(container, centre, rbar) -> np.ndarray:
    """(k, 4): planes ``u . y <= h`` (y in rbar about ``centre``) that hold the solid, each pushed out
    by ``HULL_SLACK`` rbar: a cell is cut by those near it, which changes nothing inside the solid."""
    p = _planes(container, rbar)
    u = p[:, :3] / np.linalg.norm(p[:, :3], axis=1)[:, None]
    h = (p[:, 3] / np.linalg.norm(p[:, :3], axis=1) - u @ centre) / rbar + HULL_SLACK
    return np.ascontiguousarray(np.c_[u, h])


def void_points(container, centre, rbar, hull) -> np.ndarray:
    """Dummy points (rbar about ``centre``) in the solid's hull but at least ``VOID_MARGIN`` rbar outside the
    solid, on a jittered grid of spacing ``VOID_SPACING`` rbar: they bound the cells that face a concave part
    of the surface, which the hull planes leave open.  Their facets must clip to zero area (checked)."""
    lo, hi = (np.asarray(b, float) for b in container.bounds)
    lo, hi = (lo - centre) / rbar, (hi - centre) / rbar
    n = np.maximum(1, np.ceil((hi - lo) / VOID_SPACING).astype(int))
    if np.prod(n) > 4e7:
        return np.zeros((0, 3))
    axes = [lo[k] + (np.arange(n[k]) + 0.5) * (hi[k] - lo[k]) / n[k] for k in range(3)]
    g = np.stack(np.meshgrid(*axes, indexing="ij"), axis=-1).reshape(-1, 3)
    g += np.random.default_rng(7).uniform(-0.1, 0.1, g.shape) * VOID_SPACING
    g = g[container.sdf(g * rbar + centre) > VOID_MARGIN * rbar]
    if len(g):
        g = g[np.all(g @ hull[:, :3].T < hull[:, 3] - VOID_MARGIN, axis=1)]
    return np.ascontiguousarray(g)


def threads() -> int:
    """Threads for the cells: numba's thread count (``NUMBA_NUM_THREADS``, ``numba.set_num_threads``; the
    runner's workers set it to 1)."""
    return max(1, int(numba.get_num_threads()))


#: the fewest cells (or facets) a thread takes, in :func:`power_cells` and :func:`on_threads`
PART_MIN = 2000


def on_threads(kernel, idx, *args) -> np.ndarray:
    """``kernel(idx, *args)``, a compiled kernel (without the GIL) giving one value per index of ``idx`` from
    that index alone, on :func:`threads` threads, each on a contiguous share of ``idx``: the same numbers as
    one call."""
    k = max(1, min(threads(), len(idx) // PART_MIN))
    if k == 1:
        return kernel(idx, *args)
    cuts = np.linspace(0, len(idx), k + 1).astype(int)
    with ThreadPoolExecutor(k) as ex:
        return np.concatenate(list(ex.map(lambda q: kernel(idx[cuts[q]:cuts[q + 1]], *args), range(k))))


def power_cells(y, w, hull, depth=None, n_real=None, n_threads=None, extent=None):
    """Facets of the power cells of the first ``n_real`` (default: all) of the points ``y`` (N, 3) with
    weights ``w`` (N,) (units of rbar; the others are dummies that only bound the cells), cut by
    the ``hull`` planes (``depth``: each point's depth in the solid, a lower bound of its distance to them;
    default 0), as :func:`.triangulation._rings` gives them: ``pairs, start, ring, pv, empty``; a face on a
    hull plane is the facet toward a point of its own, the cell's mirror image in the plane (``mirror``
    (k, 3), point ``N + q``), so every cell is closed by its facets; and the kernel's
    counts (candidates gathered, tested, cuts, balls widened, cells restarted).  ``extent``: the diameter of a
    box holding the points and the solid (default: the points' own box; a cluster of points in a corner of a
    large solid needs the solid's)."""
    y = np.ascontiguousarray(y, dtype=float)
    w = np.ascontiguousarray(w, dtype=float)
    n = len(y) if n_real is None else n_real
    lo, hi = y.min(axis=0), y.max(axis=0)
    dims = np.maximum(1, np.ceil((hi - lo) / BIN).astype(np.int64) + 1)
    b = np.floor((y - lo) / BIN).astype(np.int64)
    key = (b[:, 0] * dims[1] + b[:, 1]) * dims[2] + b[:, 2]
    gorder = np.argsort(key, kind="stable").astype(np.int64)
    gstart = np.zeros(int(np.prod(dims)) + 1, dtype=np.int64)
    gstart[1:] = np.cumsum(np.bincount(key, minlength=int(np.prod(dims))))
    k = max(1, min(n_threads or threads(), n // PART_MIN or 1))
    cuts = np.linspace(0, n, k + 1).astype(int)
    todo = np.nonzero(gorder < n)[0]  # the real points, in grid order
    dep = np.zeros(len(y)) if depth is None else np.r_[np.asarray(depth, float), np.zeros(len(y) - n)]
    args = (todo, w, float(w.max()), lo, BIN, dims, gstart, gorder, np.ascontiguousarray(y[gorder]),
            np.ascontiguousarray(w[gorder]), np.ascontiguousarray(hull, dtype=float),
            np.ascontiguousarray(dep[gorder]), float(np.linalg.norm(hi - lo) if extent is None else extent))
    if k == 1:
        parts = [_cells(0, n, *args)]
    else:
        with ThreadPoolExecutor(k) as ex:
            parts = list(ex.map(lambda c: _cells(c[0], c[1], *args), zip(cuts[:-1], cuts[1:], strict=True)))
    for p in parts:
        if p[6] == 2:
            raise CellCapacityError("dem-laguerre: a power cell has more faces than the cell builder holds "
                                    f"({_MAXF} faces, {_MAXV} face vertices)")
        if p[6] == 3:
            raise ValueError("dem-laguerre: two elements have the same centre; their power cells are not defined")
        if p[6] == 4:
            raise RuntimeError("dem-laguerre: the solid's hull planes do not close a cell")
    # the facets by (i, j): each cell gave its own by j, in one part, so a counting sort by i keeps them so
    offs = np.cumsum([0] + [len(p[3]) for p in parts])
    n_cell = np.zeros(n, dtype=np.int64)
    n_vert = np.zeros(n, dtype=np.int64)
    for p in parts:
        _facet_counts(p[0], p[1], n_cell, n_vert)
    first = np.zeros(n, dtype=np.int64)
    np.cumsum(n_cell[:-1], out=first[1:])
    at = np.zeros(n, dtype=np.int64)
    np.cumsum(n_vert[:-1], out=at[1:])
    m, n_ring = int(n_cell.sum()), int(n_vert.sum())
    pairs = np.empty((m, 2), dtype=np.int64)
    start = np.empty(m + 1, dtype=np.int64)
    start[m] = n_ring
    ring = np.empty(n_ring, dtype=np.int64)
    if k == 1:  # its vertices as they are
        pv = parts[0][3]
        _place(*parts[0][:3], 0, first, at, pairs, start, ring)
    else:  # the parts hold disjoint cells and vertices: each fills its own rows
        pv = np.empty((offs[-1], 3))

        def fill(q):
            _place(*parts[q][:3], offs[q], first, at, pairs, start, ring)
            _copy_rows(parts[q][3], pv, offs[q])

        with ThreadPoolExecutor(k) as ex:
            list(ex.map(fill, range(k)))
    empty = np.zeros(n, dtype=bool)
    empty[gorder[todo]] = np.concatenate([p[4] for p in parts])
    # a face on hull plane p: the facet toward x_i's mirror image in it (same weight), a point of its own
    on = np.nonzero(pairs[:, 1] < 0)[0]
    cell, plane = pairs[on, 0], HULL - pairs[on, 1]
    u, h = hull[plane, :3], hull[plane, 3]
    mirror = y[cell] + 2.0 * (h - np.einsum("ij,ij->i", u, y[cell]))[:, None] * u
    pairs[on, 1] = len(y) + np.arange(len(on))
    return pairs, start, ring, pv, empty, mirror, sum(p[5] for p in parts)
