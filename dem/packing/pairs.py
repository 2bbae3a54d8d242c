"""The quench's pair-overlap forces and energy over the Verlet list (compiled), summed in one fixed order."""

from __future__ import annotations

import numba
import numpy as np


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


class PairList:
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
