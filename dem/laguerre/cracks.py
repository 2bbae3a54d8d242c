"""What a crack cuts in a tessellation model: witness orders of the facets.

A branch of ``dem-laguerre`` is a facet, not a bond, so the rule of what a crack cuts is ours.  Keeping only
the bonded facets is wrong: a quarter to a third of the facet area lies between spheres that do not touch.
Each facet (i, k) gets a *witness order* ``L_ik``, the length of the shortest path of bonds between i and k in
the intact domain, counted up to ``MAX_WITNESS`` = 3: 1 (i and k bonded), 2 (a bridge i-j-k), 3 (a path
i-j-l-k).  The facet conducts while i and k remain joined by an intact path of at most ``L_ik`` bonds (one of
the initial shortest paths, as bonds only break).  A crack that separates i from k breaks every such path, so
it stops the current through every facet it crosses; with all bonds intact the graph is unchanged.  A few
facets (most involving a rattler, an element without bonds) have no witness within 3 bonds (``L_ik = 0``):
they follow their neighbourhood, cut once a broken bond touches i, k or a facet neighbour of either (so a
crack that passes through it cuts it; a crack elsewhere leaves it).
"""

from __future__ import annotations

import numba
import numpy as np
import scipy.sparse as sp

#: longest bond path that witnesses a facet (:mod:`.cracks`)
MAX_WITNESS = 3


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
    """Per pair: does it conduct once the bonds not ``alive`` have broken (the rule of :mod:`.cracks`)."""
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
