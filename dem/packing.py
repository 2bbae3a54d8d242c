"""The packing generator (the paper's "Cooker", section 2.1).

Fills a container with spherical elements at the random-close-packing density.

Radii are uniform in ``rbar [1 - d/2, 1 + d/2]`` (the paper: dispersion ``d = 0.25``); when the element count
``N`` is given, ``rbar = (0.63 V / (4/3 pi N))^(1/3)`` (eq. 1), otherwise ``N = round(0.63 V / (4/3 pi rbar^3))``.

Algorithm (a quench of soft spheres, O'Hern et al. 2003):

1. centres drawn uniformly where the whole sphere fits (``sdf(x) <= -r``), with ``np.random.default_rng(seed)``;
2. the overlap energy ``E = 1/2 sum_pairs delta_ij^2 + 1/2 sum_i max(0, sdf(x_i) + r_i)^2`` (pair overlaps
   ``delta_ij = r_i + r_j - |x_i - x_j|`` and wall penetrations) is minimised by FIRE (Bitzek et al. 2006) on a
   Verlet neighbour list (a cell grid, rebuilt when an element has moved half the skin; elements are kept
   sorted by cell so that neighbours are close in memory);
3. it stops at mechanical equilibrium (largest residual force below ``ftol`` rbar), once the energy has
   settled (it fell by less than ``etol`` over 50 iterations), or at ``max_iter``;
4. every element is projected back inside the container, so that all spheres lie inside exactly.

The wall forces ask the container's signed distance for the elements near its surface only (those that can
reach it before the next Verlet rebuild), and its exact gradient (``sdf_gradient``; central differences for
a container without one: six more distance queries, 40 % of a 50 000-element rod's packing time before the
primitives had theirs) for those that touch it; a container with a wall list (``near``: a triangulated surface)
gives them their candidate triangles at each rebuild instead, so that a CAD solid packs at the speed of a
primitive (``make bench``).

Speed, with every packing the same to the last bit (the quench is chaotic: any change of a sum's order would
grow to per-cent differences in the positions): the Verlet list is each element's partners as int32 rows,
built in one pass from a counting sort of the cells; the pair forces are summed without a branch on the
overlap; above :data:`TEAM_MIN_ELEMENTS` elements per thread both run on numba's threads, each thread summing
a contiguous share of the elements in the sequential pass's order (:func:`_pair_scatter`) while the
calling thread asks the walls, the cut between the shares following the load (:class:`_Team`); the
primitives' distances are compiled (:mod:`dem.containers`); a rebuild writes into arrays allocated once
(:class:`_Arrays`); the FIRE step reads the displacement since the rebuild in its own pass, so that the sums
need not read the positions.  In ``make bench`` a 200 000-element rod packs in 34 s (63 s two stops before)
and a million in 154 s (439 s), the same packings.

The target density (0.63 by eq. 1, 0.64 with the 25 % dispersion's <r^3>) sits at jamming, so the final state
keeps small residual overlaps: they are returned in the statistics, never hidden.
All lengths are worked in units of ``rbar`` internally, SI [m] outside: the container is rescaled once, its
lengths rounded to 2^-20 rbar, so that a packing is the same at every scale (see :func:`_in_rbar_units`).
"""

from __future__ import annotations

import time
import warnings
from dataclasses import asdict, dataclass

import numba
import numpy as np

from .containers import sdf_gradient_of

RCP_FRACTION = 0.63  # eq. (1)


@dataclass(frozen=True)
class PackingStats:
    n_elements: int
    rbar_m: float
    iterations: int
    converged: bool  # reached force equilibrium, or the energy stopped falling, before max_iter
    max_force: float  # largest residual force at the end, in units of rbar
    energy_per_element: float  # residual overlap energy / n, in rbar^2
    wall_s: float

    def as_dict(self) -> dict:
        return asdict(self)


def mean_radius(volume_m3: float, n: int, fraction: float = RCP_FRACTION) -> float:
    """Eq. (1): mean radius [m] that puts ``n`` elements in ``volume_m3`` at volume fraction ``fraction``."""
    for name, v in (("volume_m3", volume_m3), ("n", n), ("fraction", fraction)):
        if isinstance(v, bool) or not isinstance(v, (int, float, np.integer, np.floating)) \
                or not np.isfinite(v) or v <= 0:
            raise ValueError(f"{name} must be a finite number > 0, got {v!r}")
    return float((fraction * volume_m3 / (4.0 / 3.0 * np.pi * n)) ** (1.0 / 3.0))


def _check_inputs(container, n, rbar, dispersion):
    if not all(hasattr(container, a) for a in ("volume", "bounds")):
        raise TypeError(f"container must be a dem container (Box, Cylinder, Difference, TriangleMesh, or an "
                        f"object with bounds, volume, sdf), got {type(container).__name__}")
    volume = float(container.volume)
    if not np.isfinite(volume) or volume <= 0:
        raise ValueError(f"container volume must be positive and finite, got {volume!r} m^3")
    if not callable(getattr(container, "sdf", None)):
        raise TypeError(f"container must have a signed distance sdf(x (k, 3)) [m], {type(container).__name__} "
                        "has none")
    if (n is None) == (rbar is None):
        raise ValueError("give exactly one of n (element count) or rbar (mean radius in m)")
    if isinstance(dispersion, bool) or not (isinstance(dispersion, (int, float, np.integer, np.floating))
                                            and 0 <= dispersion < 1):
        raise ValueError(f"dispersion must be in [0, 1), got {dispersion!r}")
    if n is not None:
        if isinstance(n, bool) or not isinstance(n, (int, np.integer)) or n <= 0:
            raise ValueError(f"n must be a positive integer, got {n!r}")
        return int(n), mean_radius(volume, int(n))
    if isinstance(rbar, bool) or not (isinstance(rbar, (int, float, np.integer, np.floating))
                                      and np.isfinite(rbar) and rbar > 0):
        raise ValueError(f"rbar must be a positive length in m, got {rbar!r}")
    n = int(round(RCP_FRACTION * volume / (4.0 / 3.0 * np.pi * rbar**3)))
    if n < 1:
        raise ValueError(f"rbar = {rbar:g} m is too large for a container of {volume:g} m^3 (no element fits)")
    return n, float(rbar)


def _initial_positions(sdf, lo, hi, r, rng, max_draws=200):
    """Centres uniform over the region where each whole sphere fits."""
    n = len(r)
    x = np.empty((n, 3))
    todo = np.arange(n)
    for _ in range(max_draws):
        cand = lo + (hi - lo) * rng.random((len(todo), 3))
        ok = sdf(cand) <= -r[todo]
        x[todo[ok]] = cand[ok]
        todo = todo[~ok]
        if len(todo) == 0:
            return x
    # a small or tight container: a sphere inside lies inside the bounding box shrunk by its radius, so draw
    # there (only the elements the plain draws did not place; packings that did not need it are unchanged)
    room = (hi - lo)[None, :] - 2 * r[todo, None]
    if np.any(room < 0):
        raise ValueError(
            f"{int(np.sum(np.any(room < 0, axis=1)))} of {n} elements are larger than the container (radii up "
            f"to {r.max():.3g} rbar): they do not fit; choose a smaller rbar or a larger n")
    for _ in range(20 * max_draws):
        cand = lo + r[todo, None] + room * rng.random((len(todo), 3))
        ok = sdf(cand) <= -r[todo]
        x[todo[ok]] = cand[ok]
        room, todo = room[~ok], todo[~ok]
        if len(todo) == 0:
            return x
    raise ValueError(
        f"{len(todo)} of {n} elements found no place inside the container after {21 * max_draws} draws: "
        f"the radii (up to {r.max():.3g} rbar) do not fit; choose a smaller rbar or a larger n")


@numba.njit(cache=True, inline="always")
def _push(x, r, i, j):  # pragma: no cover - compiled
    """``w (x_j - x_i)``, ``w = max(delta, 0) / dist``: pair ``(i, j)``'s overlap force on ``j`` (on ``i``: minus)."""
    dx, dy, dz = x[j, 0] - x[i, 0], x[j, 1] - x[i, 1], x[j, 2] - x[i, 2]
    dist = np.sqrt(dx * dx + dy * dy + dz * dz)
    w = max(r[i] + r[j] - dist, 0.0) / max(dist, 1e-12)
    return w * dx, w * dy, w * dz


@numba.njit(cache=True, nogil=True)
def _pair_scatter(x, r, ptr, nb, lo, hi, first, f):  # pragma: no cover - compiled
    """The pair-overlap forces on the elements ``lo <= p < hi`` into ``f`` (zeroed here), as one sequential
    pass over the pairs ``(i, nb[ptr[i]:ptr[i + 1]])`` in order sums them (``f[j] += push``, ``f[i] -= push``),
    written by one thread: first the pairs ``(i, p)`` with ``first <= i < lo`` (an earlier share's elements;
    ``first``: the lowest ``i`` with a partner at or above ``lo``), then the share's own pairs in order, adding
    to ``f[j]`` only for ``j < hi``.  Each element receives the same terms in the same order as in the one
    pass over everything (``lo, hi, first = 0, n, 0``): the same bits, whatever the number of shares.  The
    pairs that straddle a share's start are evaluated twice.

    Without a branch on ``delta > 0`` (a pair of the Verlet list overlaps or not about as often: the branch
    was mispredicted half the time) the pass is 2.1x faster at 200 000 elements; a pair that does not
    overlap adds a zero, which changes no sum.
    """
    for p in range(lo, hi):
        f[p, 0] = 0.0
        f[p, 1] = 0.0
        f[p, 2] = 0.0
    for i in range(first, lo):
        for t in range(ptr[i], ptr[i + 1]):
            j = nb[t]
            if lo <= j < hi:
                px, py, pz = _push(x, r, i, j)
                f[j, 0] += px
                f[j, 1] += py
                f[j, 2] += pz
    for i in range(lo, hi):
        a0, a1, a2 = f[i, 0], f[i, 1], f[i, 2]  # no partner j > i writes to f[i]
        for t in range(ptr[i], ptr[i + 1]):
            j = nb[t]
            px, py, pz = _push(x, r, i, j)
            if j < hi:
                f[j, 0] += px
                f[j, 1] += py
                f[j, 2] += pz
            a0 -= px
            a1 -= py
            a2 -= pz
        f[i, 0], f[i, 1], f[i, 2] = a0, a1, a2


@numba.njit(cache=True)
def _pair_energy(x, r, ptr, nb):  # pragma: no cover - compiled
    """The pair energy 1/2 sum delta^2, summed in :func:`_pair_scatter`'s order."""
    energy = 0.0
    for i in range(ptr.shape[0] - 1):
        for t in range(ptr[i], ptr[i + 1]):
            j = nb[t]
            dx, dy, dz = x[j, 0] - x[i, 0], x[j, 1] - x[i, 1], x[j, 2] - x[i, 2]
            delta = max(r[i] + r[j] - np.sqrt(dx * dx + dy * dy + dz * dz), 0.0)
            energy += 0.5 * delta * delta
    return energy


@numba.njit(cache=True)
def _first_reaching(ptr, nb, edges):  # pragma: no cover - compiled
    """For each share start ``edges[t]``: the lowest element ``i < edges[t]`` with a partner ``j >= edges[t]``
    (``edges[t]`` if none)."""
    first = edges.copy()
    for i in range(ptr.shape[0] - 1):
        for t in range(ptr[i], ptr[i + 1]):
            j = nb[t]
            for s in range(edges.shape[0]):
                if i < edges[s] <= j and i < first[s]:
                    first[s] = i
    return first


class _Team:
    """Kernels that release the GIL, run over index ranges ("shares") split between ``k`` threads: the calling
    thread takes share 0, a pool the others.

    Every kernel it runs writes each output once, from one thread, in a fixed order: the results are the same
    to the last bit whatever ``k`` is (numba's thread count, 1 in the runner's workers) and wherever the shares
    are cut.  So the cut can follow the load: :meth:`start` hands shares 1..k-1 to the pool, the caller does
    other work (the walls' distance queries) and then its own share in :meth:`finish`, and :meth:`rebalance`
    moves the cut so that both end together.  Below :data:`TEAM_MIN_ELEMENTS` elements per thread the threads'
    start costs more than they save.
    """

    def __init__(self, n: int):
        self.n = n
        self.k = max(1, min(_threads(), n // TEAM_MIN_ELEMENTS))
        self._pool = None
        self.n0 = n // self.k  # the caller's share of the balanced cut
        # since the last rebalance, over the balanced runs: their count, the caller's other work before its
        # share [s], the pool's busiest share [s]
        self._runs, self._other_s, self._pool_s = 0, 0.0, 0.0
        if self.k > 1:
            from concurrent.futures import ThreadPoolExecutor

            self._pool = ThreadPoolExecutor(self.k - 1)

    def edges(self, n, balanced=False):
        """The shares' bounds over ``[0, n)`` (k + 1,): equal, or share 0 of :attr:`n0` (``balanced``)."""
        if not balanced or self.k == 1:
            return np.linspace(0, n, self.k + 1).astype(np.int64)
        return np.concatenate([[0], np.linspace(self.n0, n, self.k).astype(np.int64)])

    def start(self, kernel, n, *args, per_share=None, balanced=False):
        """Start ``kernel(*head, lo, hi, *tail)`` on shares 1..k-1 of ``[0, n)`` (``args`` holds ``...`` where
        ``lo, hi`` go; ``per_share[t]``, if given, follows ``hi`` for share ``t``); the caller's share runs in
        :meth:`finish`, which waits for the others."""
        cut = next(k for k, a in enumerate(args) if a is Ellipsis)
        head, tail = args[:cut], args[cut + 1:]
        edges = self.edges(n, balanced)
        calls = [(*head, int(edges[t]), int(edges[t + 1]), *(() if per_share is None else (per_share[t],)), *tail)
                 for t in range(self.k)]

        def timed(call):
            t0 = time.perf_counter()
            kernel(*call)
            return time.perf_counter() - t0

        jobs = [self._pool.submit(timed, call) for call in calls[1:]] if self._pool is not None else []
        return kernel, calls[0], jobs, time.perf_counter(), balanced

    def finish(self, handle):
        """Run the caller's share of :meth:`start`'s ``handle``, wait for the others; for a balanced run, note
        how long the caller worked before its share and how long the busiest pool share took."""
        kernel, call, jobs, t_start, balanced = handle
        t_own = time.perf_counter()
        kernel(*call)
        pool_s = max((job.result() for job in jobs), default=0.0)
        if balanced:
            self._runs += 1
            self._other_s += t_own - t_start
            self._pool_s += pool_s

    def run(self, kernel, n, *args, per_share=None):
        """:meth:`start` on equal shares, then :meth:`finish` (nothing else to do meanwhile)."""
        self.finish(self.start(kernel, n, *args, per_share=per_share))

    def rebalance(self):
        """Move the balanced cut so that the caller's other work plus its share takes as long as a pool
        thread's share, from the balanced runs since the last call."""
        if self.k > 1 and self._runs and self._pool_s > 0:
            per = self._pool_s / self._runs / max((self.n - self.n0) / (self.k - 1), 1)  # pool [s] per element
            # other + n0 per = (n - n0) per / (k - 1)
            n0 = (self.n * per - (self.k - 1) * self._other_s / self._runs) / (self.k * per)
            self.n0 = int(np.clip(n0, 0, self.n // self.k))
        self._runs, self._other_s, self._pool_s = 0, 0.0, 0.0

    def close(self):
        if self._pool is not None:
            self._pool.shutdown()


#: elements per thread below which the packing's kernels run on one thread
TEAM_MIN_ELEMENTS = 10_000


def _threads() -> int:
    """The packing's threads: numba's thread count (``NUMBA_NUM_THREADS``, ``numba.set_num_threads``)."""
    return max(1, int(numba.get_num_threads()))


class _PairList:
    """The Verlet list: each element's partners ``j > i``, ``nb[ptr[i]:ptr[i + 1]]`` (int32, half the memory
    traffic of ``(m, 2)`` int64 pairs).  On one thread the forces are one scatter pass over it; on several,
    each thread sums a contiguous share of the elements (:func:`_pair_scatter`), the same bits either
    way."""

    def __init__(self, ptr, nb, team):
        self.ptr, self.nb, self.team = ptr, nb, team
        n = len(ptr) - 1
        team.rebalance()
        self.first = _first_reaching(ptr, nb, team.edges(n, balanced=True)[:-1]) if team.k > 1 else None
        self._energy = None

    def start_forces(self, x, r, f):
        """Start the pair-overlap forces into ``f`` (overwritten); ``team.finish`` the handle returned (the
        caller's share) before reading ``f``.  On one thread they are done on return (handle ``None``)."""
        self._energy = None
        if self.team.k == 1:
            _pair_scatter(x, r, self.ptr, self.nb, 0, len(x), 0, f)
            return None
        return self.team.start(_pair_scatter, len(x), x, r, self.ptr, self.nb, ..., f, per_share=self.first,
                               balanced=True)

    def energy(self, x, r) -> float:
        """The pair energy at ``x`` (the positions of the last :meth:`start_forces`): a pass of its own, asked
        for every 50 iterations."""
        if self._energy is None:
            self._energy = _pair_energy(x, r, self.ptr, self.nb)
        return self._energy


@numba.njit(cache=True)
def _cell_order(x, cell):  # pragma: no cover - compiled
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
def _add_moved(moved, x, x_ref):  # pragma: no cover - compiled
    """``moved += |x - x_ref|`` per element (the norm summed as numpy's ``norm(axis=1)``: the same bits)."""
    for i in range(x.shape[0]):
        d0, d1, d2 = x[i, 0] - x_ref[i, 0], x[i, 1] - x_ref[i, 1], x[i, 2] - x_ref[i, 2]
        moved[i] += np.sqrt((d0 * d0 + d1 * d1) + d2 * d2)


class _Arrays:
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


@numba.njit(cache=True, nogil=True)
def _fire_step(x, v, f, x_ref, keep, mix, dt):  # pragma: no cover - compiled
    """``v <- keep v + mix f``, then the semi-implicit Euler step ``v += dt f``, ``x += dt v``, in one pass;
    return ``max_i |x_i - x_ref_i|^2`` before the step (read in the same pass: the sums need not read the
    positions)."""
    dmax2 = 0.0
    for i in range(x.shape[0]):
        di2 = 0.0
        for k in range(3):
            d = x[i, k] - x_ref[i, k]
            di2 += d * d
            vik = keep * v[i, k] + mix * f[i, k] + dt * f[i, k]
            v[i, k] = vik
            x[i, k] += dt * vik
        dmax2 = max(dmax2, di2)
    return dmax2


@numba.njit(cache=True)
def _fire_sums(f, v):  # pragma: no cover - compiled
    """f.v, |f|^2, |v|^2, max_i |f_i|^2 in one pass (no BLAS threads)."""
    fv = ff = vv = fmax2 = 0.0
    for i in range(f.shape[0]):
        fi2 = 0.0
        for k in range(3):
            fv += f[i, k] * v[i, k]
            fi2 += f[i, k] * f[i, k]
            vv += v[i, k] * v[i, k]
        ff += fi2
        fmax2 = max(fmax2, fi2)
    return fv, ff, vv, fmax2


def _forces(team, x, r, plist, frame, near, f, wall=None):
    """Forces ``-dE/dx`` (into ``f``) of pair overlaps and wall penetrations; return the walls' energy (the
    pairs' is ``plist.energy()``, from the same pass: the total is asked for only every few iterations).

    Only the elements in ``near`` can touch a wall (see the Verlet update in :func:`pack`).  ``wall``: the
    container's wall list for them (``x -> (sdf, gradient)``, in rbar units), or ``None`` to ask ``frame``
    (the container in rbar units) its distance and gradient.  On several threads the pair forces run beside
    the caller's distance queries, or, for a wall list that shares its points out (``shares_points``: a
    triangulated surface's, compiled), after them on all threads.
    """
    shared = wall is not None and team.k > 1 and getattr(wall, "shares_points", False)
    if shared:  # a wall list that shares its points out between the team's threads: it first, the pairs after
        s, g = wall(x[near], team=team)
    handle = plist.start_forces(x, r, f)  # on the team's other threads, while this one asks the walls
    try:
        if len(near):
            if not shared:
                s, g = (frame.sdf(x[near]), None) if wall is None else wall(x[near])
            pen = s + r[near]
            hit = pen > 0
            near, pen = near[hit], pen[hit]
            grad = g[hit] if g is not None else (sdf_gradient_of(frame, x[near]) if len(near) else None)
    finally:
        if handle is not None:
            team.finish(handle)  # this thread's share of the pairs
    if len(near):
        f[near] -= pen[:, None] * grad
        return 0.5 * float(pen @ pen)
    return 0.0


def pack(container, n: int | None = None, rbar: float | None = None, dispersion: float = 0.25,
         seed: int = 0, *, ftol: float = 1e-4, etol: float = 5e-3, max_iter: int = 5000, skin: float = 0.4,
         progress: bool = False):
    """Pack a container with spheres; return a :class:`dem.domain.Domain` (no bonds yet).

    Parameters
    ----------
    container : a container (see :mod:`dem.containers`), SI lengths.
    n : target element count (eq. 1 gives rbar), or
    rbar : mean radius [m] (the count follows).
    dispersion : total relative width of the uniform radius distribution, in [0, 1) (paper: 0.25).
    seed : seed of ``np.random.default_rng``; the same seed gives the same packing.
    ftol : equilibrium tolerance on the largest residual force, in units of rbar (overlap units).
    etol : the minimisation also stops when the overlap energy fell by less than this fraction over the
        last 50 iterations (a jammed packing keeps a finite energy; it has then settled).
    max_iter : iteration cap of the minimisation; reaching it is reported (``stats.converged``), not fatal.
    skin : Verlet-list skin, in units of rbar.

    The elements are numbered in grid order (cells of :data:`NUMBERING_CELL` rbar), not in their random order
    of insertion: a contact's two elements then lie close in memory, which makes the network's assembly,
    factorisation and solve faster on large domains (``reports/bench/bench.md``).
    """
    from .domain import Domain

    if isinstance(seed, bool) or not isinstance(seed, (int, np.integer)) or seed < 0:
        raise ValueError(f"seed must be an integer >= 0, got {seed!r}")
    if isinstance(max_iter, bool) or not (isinstance(max_iter, (int, np.integer)) and max_iter >= 1):
        raise ValueError(f"max_iter must be a positive integer (iterations of the minimisation), got {max_iter!r}")
    for name, v, lo, hi in (("ftol", ftol, 0.0, np.inf), ("etol", etol, 0.0, 1.0), ("skin", skin, 0.0, np.inf)):
        if isinstance(v, bool) or not isinstance(v, (int, float, np.integer, np.floating)) \
                or not (np.isfinite(v) and lo <= v < hi) or (name == "ftol" and v == 0):
            valid = "(0, inf)" if name == "ftol" else f"[{lo:g}, {hi:g})"
            raise ValueError(f"{name} must be a finite number in {valid}, got {v!r}")
    n, rbar = _check_inputs(container, n, rbar, dispersion)
    t0 = time.perf_counter()
    rng = np.random.default_rng(seed)
    frame = _in_rbar_units(container, rbar)
    lo, hi = (np.asarray(b, float) for b in frame.bounds)
    sdf = frame.sdf

    def wall_list(p, skin_rbar, d):  # the container's own wall list for the elements at p, if it has one
        return frame.near(p, skin_rbar, d) if hasattr(frame, "near") else None

    r = 1.0 + dispersion * (rng.random(n) - 0.5)
    x = _initial_positions(sdf, lo, hi, r, rng)

    # FIRE parameters (Bitzek et al. 2006), unit masses, time in units of the contact period
    dt, dt_max, alpha, alpha0, n_pos = 0.1, 1.0, 0.1, 0.1, 0
    v = np.zeros_like(x)
    f = np.zeros_like(x)
    cell = 2 * r.max() + skin
    ids = np.arange(n)  # original index of the element in each slot (slots are kept sorted by cell)
    arrays = _Arrays(x, r, v, f, ids)  # the rebuilds' arrays, reused
    x_ref, plist, dmax2 = None, None, 0.0
    # each element's signed distance at its last exact query and how far it has moved since, so that elements
    # provably deep inside are not asked again (the same elements come out near the wall as with exact distances)
    d_known, moved = None, np.zeros(n)
    it, fmax, energy_ref, stalled, check_every = 0, np.inf, None, False, 50
    bar = _progress(progress, max_iter, n)
    team = _Team(n)  # the kernels on numba's threads (the same bits on any number)
    try:
        for it in range(1, max_iter + 1):
            if x_ref is None or dmax2 > (0.5 * skin) ** 2:
                # Verlet list from a cell grid; elements re-ordered by cell so that neighbours sit close in memory
                if d_known is not None:
                    _add_moved(moved, x, x_ref)  # how far each element went since the last rebuild
                order, cid, nc, start = _cell_order(x, cell)
                x, r, v, f, ids = arrays.reorder(order, x, r, v, f, ids)
                plist = _PairList(*arrays.pairs(team, x, r, skin, cid, nc, start), team)
                x_ref = arrays.x_ref
                x_ref[:] = x
                # sdf is 1-Lipschitz and no element moves more than skin/2 before the next rebuild, so only
                # these can reach the wall until then
                if d_known is None:
                    d = d_known = sdf(x)
                else:  # an upper bound d_known + moved (sdf is 1-Lipschitz); exact where it might be near a wall
                    d_known, moved = d_known[order], moved[order]
                    ask = np.nonzero(d_known + moved + r > -0.5 * skin)[0]
                    d_known[ask], moved[ask] = sdf(x[ask]), 0.0
                    d = d_known + moved
                near = np.nonzero(d + r > -0.5 * skin)[0]
                wall = wall_list(x[near], skin, d[near]) if len(near) else None
            wall_energy = _forces(team, x, r, plist, frame, near, f, wall)
            energy = None
            power, ff, vv, fmax2 = _fire_sums(f, v)
            fmax = float(np.sqrt(fmax2))
            if fmax < ftol:
                break
            if it % check_every == 0:
                energy = plist.energy(x, r) + wall_energy
                if bar is not None:
                    bar.update(check_every)
                    bar.set_postfix(energy=f"{energy:.3e}")
                if energy_ref is not None and energy > (1.0 - etol) * energy_ref:
                    stalled = True
                    break
                energy_ref = energy
            if it == max_iter:  # the energy of the last forces, before the step moves the elements
                energy = plist.energy(x, r) + wall_energy
            if power > 0:  # FIRE's mixing v <- (1 - alpha) v + alpha |v| f / |f|, with the step that follows
                keep, mix = 1.0 - alpha, alpha * np.sqrt(vv / ff)
                n_pos += 1
                if n_pos > 5:
                    dt, alpha = min(dt * 1.1, dt_max), alpha * 0.99
            else:  # uphill: stop, and take a shorter step
                keep, mix = 0.0, 0.0
                dt, alpha, n_pos = dt * 0.5, alpha0, 0
            # how far the elements went since the rebuild, before this step: the next iteration's rebuild test
            dmax2 = _fire_step(x, v, f, x_ref, keep, mix, dt)  # memory-bound: threads would not pay
    finally:
        team.close()
        if bar is not None:
            bar.close()
    if energy is None:  # stopped at equilibrium: the elements are where the last forces were computed
        energy = plist.energy(x, r) + wall_energy
    converged = bool(fmax < ftol or stalled)
    if not converged:
        warnings.warn(f"packing of {n} elements stopped at max_iter = {max_iter} before settling (largest "
                      f"residual force {fmax:.2e} rbar, energy {energy / max(n, 1):.2e} rbar^2 per element); "
                      "raise max_iter or accept the overlaps reported in the quality report", RuntimeWarning,
                      stacklevel=2)
    x_out, r_out = np.empty_like(x), np.empty_like(r)
    x_out[ids], r_out[ids] = x, r
    x, r = _project_inside(_Rescaled(container, rbar), x_out, r_out)  # inside the solid as given
    # numbered in grid order, so that neighbours sit close in memory for every later sparse product,
    # assembly and factorisation (the order of insertion is random)
    order = _cell_order(x, NUMBERING_CELL)[0]
    x, r = x[order], r[order]
    stats = PackingStats(n, rbar, it, converged, fmax, float(energy / max(n, 1)), time.perf_counter() - t0)
    return Domain(x=x * rbar, r=r * rbar, meta={"packing": stats.as_dict(), "seed": int(seed),
                                                  "dispersion": float(dispersion),
                                                  "container_volume_m3": float(container.volume)})


#: [rbar]: the returned elements are numbered cell by cell on a grid of this spacing (x fastest, z slowest)
NUMBERING_CELL = 4.0

CANONICAL_GRID = 2.0**-20  # [rbar]: the container's lengths in units of rbar are rounded to multiples of it


def _in_rbar_units(container, rbar):
    """The container in units of ``rbar``, its lengths rounded to multiples of :data:`CANONICAL_GRID`: the
    same solid at any scale gives the same bits, so the quench (chaotic: a last-bit difference grows ~e-fold
    every 6.5 iterations to per-cent differences in the positions) gives the same packing, to round-off.  The
    rounding moves the walls by at most 2**-21 rbar; the final projection puts every sphere inside the solid
    as given.  A container without ``scaled`` is divided by rbar at each query instead."""
    if callable(getattr(container, "scaled", None)):
        return container.scaled(1.0 / rbar, CANONICAL_GRID)
    return _Rescaled(container, rbar)


class _Rescaled:
    """A container seen in units of ``rbar``: each query scaled to metres and back."""

    def __init__(self, container, rbar):
        self.container, self.rbar = container, rbar
        self.bounds = tuple(np.asarray(b, float) / rbar for b in container.bounds)
        if hasattr(container, "sdf_gradient"):
            self.sdf_gradient = lambda p: container.sdf_gradient(p * rbar)
        if hasattr(container, "near"):
            self.near = self._near

    def sdf(self, p):
        return self.container.sdf(p * self.rbar) / self.rbar

    def _near(self, p, skin, d):
        local = self.container.near(p * self.rbar, skin * self.rbar, d * self.rbar)

        def wall(q):
            s_m, g = local(q * self.rbar)
            return s_m / self.rbar, g

        return wall


def _project_inside(frame, x, r, rounds=100):
    """Move every element whose sphere pokes out back inside ``frame`` (a container in rbar units):
    ``sdf(x_i) <= -r_i`` for all i.

    Each round steps the protruding elements along the gradient by their protrusion and a margin.  In a wedge
    between two faces (the corners of a box, the edges of a CAD part) the steps alternate between the faces and
    the protrusion falls by |cos| of the angle between their normals a round: a right angle takes two rounds,
    an acute wedge more; after ``rounds`` rounds the margin grows threefold a round (to 1e-3 rbar at most)
    until every element is in."""
    x = x.copy()
    margin = 1e-9
    for k in range(rounds + 20):
        pen = frame.sdf(x) + r
        out = np.nonzero(pen > -margin)[0]
        if len(out) == 0:
            return x, r
        if k >= rounds:
            margin = min(3.0 * margin, 1e-3)
        x[out] -= (pen[out] + 2 * margin)[:, None] * sdf_gradient_of(frame, x[out])
    pen = frame.sdf(x) + r
    if np.any(pen > 0):
        raise RuntimeError(f"{int(np.sum(pen > 0))} elements could not be moved inside the container "
                           f"(largest protrusion {pen.max():.3g} rbar): is its signed distance exact inside?")
    return x, r


def _progress(enabled, total, n):
    if not enabled:
        return None
    from tqdm import tqdm

    return tqdm(total=total, desc=f"packing {n} elements", unit="it", leave=False)
