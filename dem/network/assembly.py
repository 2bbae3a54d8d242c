"""The network's matrices and conductances: the Laplacian ``K = A^T C A`` (eq. 9), the branch and face
conductances from the resistivity, and the reduced matrix ``Kff`` assembled in compiled passes over the
branches (the same bits as the numpy and scipy expressions they replace)."""

from __future__ import annotations

import numba
import numpy as np
import scipy.sparse as sp


def incidence(n: int, pairs: np.ndarray) -> sp.csr_matrix:
    """Incidence matrix ``A (m, n)``: row k has -1 at ``pairs[k, 0]`` and +1 at ``pairs[k, 1]``."""
    m = len(pairs)
    rows = np.repeat(np.arange(m), 2)
    cols = np.asarray(pairs, dtype=np.int64).reshape(-1)
    vals = np.tile([-1.0, 1.0], m)
    return sp.csr_matrix((vals, (rows, cols)), shape=(m, n))


def laplacian(n: int, pairs: np.ndarray, c: np.ndarray) -> sp.csr_matrix:
    """``K = A^T diag(c) A``, assembled directly (no incidence product)."""
    i, j = np.asarray(pairs, dtype=np.int64).T
    c = np.asarray(c, dtype=float)
    diag = np.bincount(i, c, n) + np.bincount(j, c, n)
    rows = np.concatenate([i, j, np.arange(n)])
    cols = np.concatenate([j, i, np.arange(n)])
    vals = np.concatenate([-c, -c, diag])
    return sp.csr_matrix((vals, (rows, cols)), shape=(n, n))


def element_resistivity(rho_e, n: int) -> np.ndarray:
    """``rho_e`` [ohm m] checked: a number (0-d array) or one per element ``(n,)``, finite and > 0."""
    if isinstance(rho_e, (bool, str, bytes)):
        raise ValueError(f"rho_e must be a finite positive resistivity in ohm m, got {rho_e!r}")
    try:
        rho = np.asarray(rho_e, dtype=float)
    except (TypeError, ValueError):
        raise ValueError(f"rho_e must be a finite positive resistivity in ohm m (a number or one per element), "
                         f"got {type(rho_e).__name__}") from None
    if rho.shape not in ((), (n,)):
        raise ValueError(f"rho_e must be a number or an array of shape ({n},) (one per element) [ohm m], "
                         f"got shape {rho.shape}")
    if not np.all(np.isfinite(rho)) or np.any(rho <= 0):
        bad = rho if rho.ndim == 0 else rho[~(np.isfinite(rho) & (rho > 0))][0]
        raise ValueError(f"rho_e must be a finite positive resistivity in ohm m, got {float(bad)!r}")
    return rho


def branch_conductances(shape_m, pairs, rho, layout=None) -> np.ndarray:
    """``S_ij / l_ij / rho_ij`` [S]; ``rho`` a number or one per element, a branch taking the mean of its two
    elements' (its two half-cells in series, equal halves).  With a :class:`~dem.bodies.Layout` (several
    bodies), the two parts of a branch are its ``split`` and the rest, in series with its contact
    resistance: ``1 / ((t rho_i + (1 - t) rho_j) / shape + r_c / a_ij)`` (:mod:`dem.bodies`)."""
    if layout is None:
        return shape_m / (rho if rho.ndim == 0 else 0.5 * (rho[pairs[:, 0]] + rho[pairs[:, 1]]))
    t = layout.split
    rho_i, rho_j = (rho, rho) if rho.ndim == 0 else (rho[pairs[:, 0]], rho[pairs[:, 1]])
    return 1.0 / ((t * rho_i + (1.0 - t) * rho_j) / shape_m + layout.joint_ohm)


def branch_parts(shape_m, pairs, rho, layout=None) -> np.ndarray | None:
    """``(m, 3)``: the fractions of each branch's resistance in its first element's part, its contact and its
    second element's part (``None`` for one body: halves; :mod:`dem.bodies`), what the Joule heat of each part
    is shared by (:func:`dem.thermal.joule_sources`)."""
    if layout is None:
        return None
    t = layout.split
    rho_i, rho_j = (rho, rho) if rho.ndim == 0 else (rho[pairs[:, 0]], rho[pairs[:, 1]])
    parts = np.stack([t * rho_i / shape_m, layout.joint_ohm, (1.0 - t) * rho_j / shape_m], axis=1)
    return parts / parts.sum(axis=1, keepdims=True)


def face_conductances(face_s, face_i, rho) -> np.ndarray:
    """The face branches' conductances [S]: geometric factor over their element's resistivity."""
    return face_s / (rho if rho.ndim == 0 else rho[face_i])


@numba.njit(cache=True)
def branch_sums(nu, a_p, a_q, c, v_p, v_q):  # pragma: no cover - compiled
    """One pass over the conductances ``c`` between unknowns ``a_p``, ``a_q`` (-1: an imposed potential,
    ``v_p`` or ``v_q``): the diagonal of ``Kff``, the right-hand side's share of the imposed potentials, and
    the number of branches between two distinct unknowns.  The same bits as the numpy expressions
    ``0 + (bincount(p, c) + bincount(q, c)) + (bincount(p1, c1) + bincount(q1, c1))`` over the branches
    between unknowns and those with one end imposed, and ``bincount(p1, c1 v_q1) + bincount(q1, c1 v_p1)``:
    each sum keeps its terms and their order."""
    both_p = np.zeros(nu)
    both_q = np.zeros(nu)
    one_p = np.zeros(nu)
    one_q = np.zeros(nu)
    src_p = np.zeros(nu)
    src_q = np.zeros(nu)
    n_both = 0
    for k in range(a_p.shape[0]):
        p, q, ck = a_p[k], a_q[k], c[k]
        if p >= 0 and q >= 0:
            if p != q:
                both_p[p] += ck
                both_q[q] += ck
                n_both += 1
        elif p >= 0:
            one_p[p] += ck
            src_p[p] += ck * v_q[k]
        elif q >= 0:
            one_q[q] += ck
            src_q[q] += ck * v_p[k]
    diag = np.zeros(nu)
    src = np.empty(nu)
    for t in range(nu):
        diag[t] += both_p[t] + both_q[t]
        diag[t] += one_p[t] + one_q[t]
        src[t] = src_p[t] + src_q[t]
    return diag, src, n_both


@numba.njit(cache=True)
def _laplacian_csr(nu, a_p, a_q, c, diag, indptr, indices, data):  # pragma: no cover - compiled
    """Fill the CSR arrays (``indptr`` zeroed, ``indices``, ``data``: twice the branches between two distinct
    unknowns, plus ``nu`` entries) of the matrix with ``-c[k]`` at ``(a_p[k], a_q[k])`` and ``(a_q[k],
    a_p[k])`` for every ``k`` with ``a_p[k] >= 0``, ``a_q[k] >= 0`` and ``a_p[k] != a_q[k]`` (the others are
    left out) and ``diag`` on the diagonal, columns sorted; return False if two entries share a place (then
    the caller sums them, as scipy does).  The same matrix as scipy's COO to CSR conversion, without its sort
    of the whole entry list (1.7x faster at a million elements: 480 -> 290 ms)."""
    for k in range(a_p.shape[0]):
        p, q = a_p[k], a_q[k]
        if p >= 0 and q >= 0 and p != q:
            indptr[p + 1] += 1
            indptr[q + 1] += 1
    for i in range(nu):
        indptr[i + 1] += indptr[i] + 1
    fill = indptr[:-1].copy()
    for k in range(a_p.shape[0]):
        p, q = a_p[k], a_q[k]
        if p >= 0 and q >= 0 and p != q:
            indices[fill[p]], data[fill[p]] = q, -c[k]
            fill[p] += 1
            indices[fill[q]], data[fill[q]] = p, -c[k]
            fill[q] += 1
    for i in range(nu):
        indices[fill[i]], data[fill[i]] = i, diag[i]
        fill[i] += 1
    ok = True
    for i in range(nu):  # rows are short (about 13 entries): insertion sort by column
        for t in range(indptr[i] + 1, indptr[i + 1]):
            col, val = indices[t], data[t]
            u = t - 1
            while u >= indptr[i] and indices[u] > col:
                indices[u + 1], data[u + 1] = indices[u], data[u]
                u -= 1
            indices[u + 1], data[u + 1] = col, val
            if u >= indptr[i] and indices[u] == col:
                ok = False
    return ok


def reduced_matrix(nu, a_p, a_q, c, diag, n_both=None) -> sp.csr_matrix:
    """``Kff`` [S] from the conductances ``c`` between unknowns ``a_p``, ``a_q`` (those with an end at -1, an
    imposed potential, or both ends the same, are left out; ``n_both``: how many are not, if known) and its
    diagonal (see :func:`_laplacian_csr`)."""
    a_p, a_q = np.asarray(a_p), np.asarray(a_q)
    if n_both is None:
        n_both = int(np.count_nonzero((a_p >= 0) & (a_q >= 0) & (a_p != a_q)))
    nnz = 2 * n_both + nu
    it = np.int32 if max(nu, nnz) < 2**31 else np.int64  # scipy's choice
    indptr, indices, data = np.zeros(nu + 1, dtype=it), np.empty(nnz, dtype=it), np.empty(nnz)
    if not _laplacian_csr(nu, a_p, a_q, c, diag, indptr, indices, data):
        # parallel branches between two unknowns (to a driven electrode's elements): scipy sums them
        both = (a_p >= 0) & (a_q >= 0) & (a_p != a_q)
        a_p, a_q, c = a_p[both], a_q[both], c[both]
        rows = np.concatenate([a_p, a_q, np.arange(nu)])
        cols = np.concatenate([a_q, a_p, np.arange(nu)])
        return sp.csr_matrix((np.concatenate([-c, -c, diag]), (rows, cols)), shape=(nu, nu))
    K = sp.csr_matrix((data, indices, indptr), shape=(nu, nu))
    K.has_sorted_indices = True
    K.has_canonical_format = True
    return K
