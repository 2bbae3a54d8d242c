"""The cell grid and the Verlet list of the quench: a counting sort of the cells, one scan for the pairs
(compiled), and the arrays the rebuilds reuse."""

from __future__ import annotations

import numba
import numpy as np


@numba.njit(cache=True)
def cell_order(x, cell):  # pragma: no cover - compiled
    """Cell of each point on a grid of spacing ``cell``: (the stable order sorting the points by cell id, the
    sorted cell ids, the grid shape, where each cell's points start in that order (ncell + 1,)).  A counting
    sort: the permutation of a stable sort (``argsort(kind="mergesort")``), in O(n + ncell)."""
    n = x.shape[0]
    lo = np.empty(3)
    nc = np.empty(3, dtype=np.int64)
    for k in range(3):
        lo[k] = x[:, k].min()
        nc[k] = int((x[:, k].max() - lo[k]) / cell) + 1
    cid = np.empty(n, dtype=np.int64)
    for i in range(n):
        ix = int((x[i, 0] - lo[0]) / cell)
        iy = int((x[i, 1] - lo[1]) / cell)
        iz = int((x[i, 2] - lo[2]) / cell)
        cid[i] = ix + nc[0] * (iy + nc[1] * iz)
    ncell = nc[0] * nc[1] * nc[2]
    start = np.zeros(ncell + 1, dtype=np.int64)
    for i in range(n):
        start[cid[i] + 1] += 1
    for c in range(ncell):
        start[c + 1] += start[c]
    fill = start[:-1].copy()
    order = np.empty(n, dtype=np.int64)
    for i in range(n):
        order[fill[cid[i]]] = i
        fill[cid[i]] += 1
    return order, cid[order], nc, start


@numba.njit(cache=True)
def _reorder(order, x, r, v, f, ids, x2, r2, v2, f2, ids2):  # pragma: no cover - compiled
    """``x[order], r[order], v[order], f[order], ids[order]`` into ``x2 ...`` in one pass (fancy indexing: 10x
    slower)."""
    n = order.shape[0]
    for t in range(n):
        i = order[t]
        for k in range(3):
            x2[t, k] = x[i, k]
            v2[t, k] = v[i, k]
            f2[t, k] = f[i, k]
        r2[t] = r[i]
        ids2[t] = ids[i]


@numba.njit(cache=True, nogil=True)
def _cell_scan(x, r, skin, cid, nc, start, lo, hi, counts, rows):  # pragma: no cover - compiled
    """For the points ``lo <= i < hi`` (sorted by cell id): their partners ``j > i`` within
    ``r_i + r_j + skin``, into ``rows[i, :counts[i]]`` in the cells' order; ``counts[i]`` is the number found,
    more than ``rows.shape[1]`` if the row overflowed (then only the count is right)."""
    cap = rows.shape[1]
    for i in range(lo, hi):
        c = cid[i]
        iz = c // (nc[0] * nc[1])
        iy = (c // nc[0]) % nc[1]
        ix = c % nc[0]
        at = 0
        for dz in range(-1, 2):
            jz = iz + dz
            if jz < 0 or jz >= nc[2]:
                continue
            for dy in range(-1, 2):
                jy = iy + dy
                if jy < 0 or jy >= nc[1]:
                    continue
                for dx in range(-1, 2):
                    jx = ix + dx
                    if jx < 0 or jx >= nc[0]:
                        continue
                    cj = jx + nc[0] * (jy + nc[1] * jz)
                    for j in range(max(start[cj], i + 1), start[cj + 1]):
                        d0 = x[j, 0] - x[i, 0]
                        d1 = x[j, 1] - x[i, 1]
                        d2 = x[j, 2] - x[i, 2]
                        lim = r[i] + r[j] + skin
                        # no branch on the test (taken about as often as not): a slot is written, and kept
                        # only if the pair is in
                        if at < cap:
                            rows[i, at] = j
                        at += d0 * d0 + d1 * d1 + d2 * d2 < lim * lim
        counts[i] = at


@numba.njit(cache=True)
def _compact(rows, counts, ptr, nb):  # pragma: no cover - compiled
    """The rows' first ``counts[i]`` entries, concatenated into ``nb`` (at least their sum long), their starts
    into ``ptr (n + 1,)``."""
    n = counts.shape[0]
    ptr[0] = 0
    for i in range(n):
        ptr[i + 1] = ptr[i] + counts[i]
    for i in range(n):
        for t in range(counts[i]):
            nb[ptr[i] + t] = rows[i, t]


#: partners ``j > i`` kept per element in the Verlet list's one pass (a jammed packing has about 5, at most ~15;
#: if an element has more, the scan runs again with room for all)
ROW_CAP = 24


@numba.njit(cache=True, nogil=True)
def add_moved(moved, x, x_ref):  # pragma: no cover - compiled
    """``moved += |x - x_ref|`` per element (the norm summed as numpy's ``norm(axis=1)``: the same bits)."""
    for i in range(x.shape[0]):
        d0, d1, d2 = x[i, 0] - x_ref[i, 0], x[i, 1] - x_ref[i, 1], x[i, 2] - x_ref[i, 2]
        moved[i] += np.sqrt((d0 * d0 + d1 * d1) + d2 * d2)


class Arrays:
    """The arrays a packing's Verlet rebuilds write, allocated once and reused.

    A rebuild used to allocate ~90 bytes per element afresh (the Verlet rows alone 96 MB at a million
    elements); arrays that large are fresh pages from the system, and their first touch cost more than the
    scan that fills them: at a million elements a scan took 145-165 ms on reused memory and 150-800 ms
    inside the packing (on this machine a fresh page costs about 4 ms a MB at its first touch, reused memory
    0.16 ms a MB).  Two sets of the per-element arrays take turns: the reorder reads one and writes the
    other.
    """

    def __init__(self, x, r, v, f, ids):
        n = len(x)
        self.rows = np.empty((n, ROW_CAP), dtype=np.int32)
        self.counts = np.empty(n, dtype=np.int64)
        self.ptr = np.empty(n + 1, dtype=np.int64)
        self.nb = np.empty(0, dtype=np.int32)
        self.x_ref = np.empty_like(x)
        self.spare = tuple(np.empty_like(a) for a in (x, r, v, f, ids))

    def reorder(self, order, *arrays):
        """``a[order]`` for ``x, r, v, f, ids``, into the spare set (the given one becomes the spare)."""
        out = self.spare
        _reorder(order, *arrays, *out)
        self.spare = arrays
        return out

    def pairs(self, team, x, r, skin, cid, nc, start):
        """The pairs ``i < j`` with ``|x_i - x_j| < r_i + r_j + skin`` (points sorted by cell id ``cid``, cells
        starting at ``start``), as each ``i``'s partners ``nb[ptr[i]:ptr[i + 1]]``: ``(ptr (n + 1,), nb (m,)
        int32)``, views of this object's arrays (valid until the next call)."""
        n = len(x)
        rows, counts = self.rows, self.counts
        team.run(_cell_scan, n, x, r, skin, cid, nc, start, ..., counts, rows)
        most = int(counts.max()) if n else 0
        if most > ROW_CAP:  # a dense spot (the first iterations, from random positions): again with room for all
            rows = np.empty((n, most), dtype=np.int32)
            team.run(_cell_scan, n, x, r, skin, cid, nc, start, ..., counts, rows)
        m = int(counts.sum())
        if len(self.nb) < m:
            self.nb = np.empty(m + m // 8, dtype=np.int32)  # room for the list to grow as the packing settles
        _compact(rows, counts, self.ptr, self.nb)
        return self.ptr, self.nb[:m]
