"""Repeated assembly of the weighted forms on one basis: the element arrays and the sparse pattern built once.

The coupled solve assembles ``K(T)``, ``M(T)``, ``A(T)`` and the Joule load ``q(T)`` at every Picard iterate on
the same basis with a new weight at the quadrature points.  scikit-fem's ``BilinearForm.assemble`` evaluates the
form once per pair of local basis functions (100 Python-level kernels for P2) and converts COO to CSR (a sort)
each time: ~0.1 s at 11 500 P2 DOFs, most of a Picard iterate.  :class:`Forms` keeps, for its basis, the basis
functions' reference values and gradients, the cells' ``J^-1 J^-T`` at the quadrature points, the CSR pattern
of the element matrices and the map from each element entry to its CSR slot.  An assembly is then one dense
product for the upper triangles of all element matrices and one sparse product that adds them into the CSR
slots (a 0/1 matrix made once); interpolation (values and gradients at the quadrature points) is one product.
The result equals scikit-fem's to round-off (the same quadrature, the same integrand; only the order of the sums
differs).

:class:`Reducer` does the same for the restriction ``P^T K P`` of a matrix of that pattern to the unknowns (``P``
a 0/1 map, at most one 1 per row: free DOFs, tied copies, current-driven electrodes lumped into one unknown),
which scipy computes as two sparse products each time.

Matrices from :class:`Forms` share one ``indptr``/``indices`` pair (and say so: :meth:`Forms.of`), so sums of them
are sums of their ``data`` (:meth:`Forms.combine`) and a :class:`Reducer` recognises them.
"""

from __future__ import annotations

import numpy as np
import scipy.sparse as sp


def _pattern(keys: np.ndarray, n_rows: int, n_cols: int):
    """``(indptr, indices, slot)``: the canonical CSR pattern of the entries ``keys = row * n_cols + col`` and each
    entry's slot in it."""
    uniq, slot = np.unique(keys, return_inverse=True)
    rows = uniq // n_cols
    indices = (uniq - rows * n_cols).astype(np.int32)
    indptr = np.zeros(n_rows + 1, dtype=np.int32)
    np.cumsum(np.bincount(rows, minlength=n_rows), out=indptr[1:])
    return indptr, indices, slot.ravel()


class Forms:
    """The weighted Laplacian, mass and load forms, and interpolation, on ``basis`` (module docstring).

    ``extras``: sparse ``N x N`` matrices to be added to assembled ones (the contacts' interface terms, the Robin
    matrix): their entries join the pattern, so that :meth:`combine` adds them by their ``data``.

    How: a Lagrange basis function's gradient at quadrature point ``q`` of cell ``e`` is ``J^-T`` times its
    reference gradient ``r_iq``, the same in every cell (isoparametric cells too), so
    ``grad phi_i . grad phi_j = r_iq^T (J^-1 J^-T)_eq r_jq``.  With the six entries of the symmetric
    ``(J^-1 J^-T)_eq`` kept, the upper triangles of all the element matrices of ``int k grad phi_j . grad phi_i``
    are one dense product ``(k dx J^-1 J^-T) (nel, 6 nq) @ Z (6 nq, nb (nb + 1) / 2)``, ``Z`` made of the
    reference gradients; the mass the same with the reference values.  A sparse product adds those triangles
    into the CSR slots of both triangles (:func:`_summation`)."""

    def __init__(self, basis, extras=()):
        self.basis = basis
        self.N = N = int(basis.N)
        nb = int(basis.Nbfun)
        elem, X = basis.elem, basis.X
        self.dofs = np.ascontiguousarray(np.asarray(basis.element_dofs, dtype=np.int64).T)  # (nel, nb)
        self.dx = np.ascontiguousarray(np.asarray(basis.dx, dtype=float))                   # (nel, nq)
        nel, nq = self.dx.shape
        ref = [elem.lbasis(X, i) for i in range(nb)]
        self.phi_ref = np.array([np.broadcast_to(np.asarray(v), (nq,)) for v, _ in ref])      # (nb, nq)
        self.grad_ref = np.array([np.asarray(g) for _, g in ref])                             # (nb, 3, nq)
        self.invDF = iD = np.ascontiguousarray(basis.mapping.invDF(X))                        # (3, 3, nel, nq)
        # the element matrices are computed with the cells in the order of their lowest DOF (their CSR slots close
        # in memory: the scatter 1.6x faster than in the mesh's order)
        self._order = order = np.argsort(self.dofs.min(axis=1), kind="stable")
        self._dx_sorted = np.ascontiguousarray(self.dx[order])
        self._S = np.ascontiguousarray(np.stack([np.einsum("ceq,ceq->eq", iD[a][:, order], iD[b][:, order])
                                                 for a, b in _SYM], axis=-1))                 # (nel, nq, 6)
        iu, ju = np.triu_indices(nb)
        R = self.grad_ref
        Z = np.empty((nq, 6, len(iu)))
        for k, (a, b) in enumerate(_SYM):
            Z[:, k, :] = (R[iu, a, :] * R[ju, b, :] + (R[iu, b, :] * R[ju, a, :] if a != b else 0.0)).T
        self._Z_grad = Z.reshape(nq * 6, len(iu))
        self._Z_mass = np.ascontiguousarray((self.phi_ref[iu, :] * self.phi_ref[ju, :]).T)    # (nq, P)
        r = np.repeat(self.dofs, nb, axis=1).ravel()   # entry (e, i, j): row dofs[e, i], column dofs[e, j]
        c = np.tile(self.dofs, (1, nb)).ravel()
        keys = [r * N + c]
        given = [E for E in extras if E is not None]
        extras = [sp.coo_matrix(E) for E in given]
        keys += [E.row.astype(np.int64) * N + E.col for E in extras]
        self.indptr, self.indices, slot = _pattern(np.concatenate(keys), N, N)
        self.nnz = len(self.indices)
        full = slot[:len(r)].reshape(nel, nb, nb)[order]
        off = iu != ju
        self._sum = _summation(full[:, iu, ju], full[:, ju, iu][:, off], off, self.nnz)
        self._extra = []
        start = len(r)
        for G, E in zip(given, extras, strict=True):
            self._extra.append((G, E, slot[start:start + E.nnz]))
            start += E.nnz

    # -- sparse matrices of the pattern -----------------------------------------------------------------
    def matrix(self, data: np.ndarray) -> sp.csr_matrix:
        """The CSR matrix of ``data`` on the pattern (the pattern's arrays shared, not copied)."""
        A = sp.csr_matrix((data, self.indices, self.indptr), shape=(self.N, self.N), copy=False)
        A._demfem_forms = self  # the pattern it is on (scipy may wrap the index arrays in views)
        return A

    def of(self, A) -> bool:
        """Whether ``A`` is a matrix of this pattern (made by :meth:`matrix`, not modified since)."""
        return isinstance(A, sp.csr_matrix) and getattr(A, "_demfem_forms", None) is self \
            and len(A.data) == self.nnz and len(A.indices) == self.nnz

    def extra(self, E) -> sp.csr_matrix:
        """A registered extra matrix (``extras``) on the pattern."""
        for G, F, slot in self._extra:
            if G is E or (E is not None and F.shape == E.shape and _same(F, E)):
                return self.matrix(np.bincount(slot, weights=F.data, minlength=self.nnz))
        raise ValueError("Forms.extra: this matrix was not given to Forms(extras=...)")

    def combine(self, *terms) -> sp.csr_matrix:
        """``sum c_k A_k`` for ``(c_k, A_k)`` pairs of matrices of the pattern."""
        data = np.zeros(self.nnz)
        for c, A in terms:
            if not self.of(A):
                raise ValueError("Forms.combine: a matrix not of this pattern")
            data += c * A.data
        return self.matrix(data)

    # -- assembly ---------------------------------------------------------------------------------------
    def weight(self, k) -> np.ndarray:
        """``k`` (a number or values at the quadrature points ``(nel, nq)``) times the quadrature weights."""
        return np.asarray(k, dtype=float) * self.dx

    def _sorted_weight(self, k) -> np.ndarray:
        """:meth:`weight` with the cells in the order of the element matrices."""
        k = np.asarray(k, dtype=float)
        return (k[self._order] if k.ndim else k) * self._dx_sorted

    def _scatter(self, upper: np.ndarray) -> sp.csr_matrix:
        """The matrix of the element matrices' upper triangles ``upper (nel, P)``."""
        return self.matrix(self._sum @ upper.ravel())

    def laplace(self, k) -> sp.csr_matrix:
        """``int k grad phi_j . grad phi_i dx``."""
        C = (self._sorted_weight(k)[:, :, None] * self._S).reshape(self.dx.shape[0], -1)
        return self._scatter(C @ self._Z_grad)

    def mass(self, k) -> sp.csr_matrix:
        """``int k phi_j phi_i dx``."""
        return self._scatter(self._sorted_weight(k) @ self._Z_mass)

    def load(self, k) -> np.ndarray:
        """``int k phi_i dx`` ``(N,)``."""
        fe = self.weight(k) @ self.phi_ref.T
        return np.bincount(self.dofs.ravel(), weights=fe.ravel(), minlength=self.N)

    # -- interpolation ----------------------------------------------------------------------------------
    def values(self, u: np.ndarray) -> np.ndarray:
        """The field ``u`` (DOFs) at the quadrature points ``(nel, nq)``."""
        return np.asarray(u, dtype=float)[self.dofs] @ self.phi_ref

    def gradient(self, u: np.ndarray) -> np.ndarray:
        """The gradient of ``u`` at the quadrature points ``(3, nel, nq)``."""
        nb, _, nq = self.grad_ref.shape
        g = (np.asarray(u, dtype=float)[self.dofs] @ self.grad_ref.reshape(nb, -1)).reshape(-1, 3, nq)
        return np.einsum("abeq,eaq->beq", self.invDF, g)

    def grad_squared(self, u: np.ndarray) -> np.ndarray:
        """``|grad u|^2`` at the quadrature points ``(nel, nq)``."""
        g = self.gradient(u)
        return g[0] ** 2 + g[1] ** 2 + g[2] ** 2


#: the six entries of a symmetric 3 x 3 matrix
_SYM = ((0, 0), (1, 1), (2, 2), (0, 1), (0, 2), (1, 2))


def _summation(up, lo_off, off, nnz) -> sp.csr_matrix:
    """The sparse 0/1 matrix ``(nnz, nel P)`` that adds the upper triangles of the element matrices (flat,
    ``(nel, P)``) into the CSR data of the pattern: each entry into its slot ``up`` and, off the diagonal
    (``off``), into its mirror's slot ``lo_off``.  Made once; an assembly is then one sparse product (3x faster
    than two weighted ``bincount`` passes into the same slots, which scatter at random: the product gathers)."""
    nel, P = up.shape
    flat = np.arange(nel * P, dtype=np.int64).reshape(nel, P)
    rows = np.concatenate([up.ravel(), lo_off.ravel()])
    cols = np.concatenate([flat.ravel(), flat[:, off].ravel()])
    index = np.int32 if max(nnz, nel * P) < 2**31 else np.int64
    T = sp.csr_matrix((np.ones(len(rows)), (rows.astype(index), cols.astype(index))), shape=(nnz, nel * P))
    T.sum_duplicates()
    return T


def _same(A: sp.coo_matrix, B) -> bool:
    B = sp.coo_matrix(B)
    return A.nnz == B.nnz and np.array_equal(A.row, B.row) and np.array_equal(A.col, B.col) \
        and np.array_equal(A.data, B.data)


class Reducer:
    """``P^T K P`` for the matrices ``K`` of one :class:`Forms` pattern, ``P`` (``N x n``) with at most one nonzero
    per row, equal to 1 (the unknowns' map): the reduced pattern and each entry's slot computed once."""

    def __init__(self, forms: Forms, P):
        P = sp.csr_matrix(P)
        if P.shape[0] != forms.N:
            raise ValueError(f"Reducer: P must have {forms.N} rows, got {P.shape}")
        counts = np.diff(P.indptr)
        if np.any(counts > 1) or not np.all(P.data == 1.0):
            raise ValueError("Reducer: P must have at most one nonzero per row, equal to 1")
        self.forms, self.P, self.n = forms, P, P.shape[1]
        col = np.full(forms.N, -1, dtype=np.int64)
        col[np.nonzero(counts)[0]] = P.indices
        rows = np.repeat(np.arange(forms.N), np.diff(forms.indptr))
        a, b = col[rows], col[forms.indices]
        self._keep = np.nonzero((a >= 0) & (b >= 0))[0]
        self.indptr, self.indices, self._slot = _pattern(a[self._keep] * self.n + b[self._keep], self.n, self.n)
        self.nnz = len(self.indices)

    def __call__(self, K) -> sp.csr_matrix:
        """``P^T K P`` (csr); a matrix not of the pattern goes through scipy's products."""
        if not self.forms.of(K):
            return (self.P.T @ K @ self.P).tocsr()
        data = np.bincount(self._slot, weights=K.data[self._keep], minlength=self.nnz)
        return sp.csr_matrix((data, self.indices, self.indptr), shape=(self.n, self.n), copy=False)


#: the local edges of a tetrahedron in the order of scikit-fem's P2 edge DOFs (VTK's: 01 12 02 03 13 23)
EDGES = ((0, 1), (1, 2), (0, 2), (0, 3), (1, 3), (2, 3))


def coarse_space(method: str, n: int, basis, P):
    """The ``coarse`` a :class:`solvers.LinearSolver` of ``method`` on ``n`` unknowns gets: the P1 space of a P2
    basis (:func:`p1_coarse`) where the method is or resolves to ``amg-cg``, else None (not built)."""
    from solvers import DIRECT_MAX_UNKNOWNS

    if method == "amg-cg" or (method == "auto" and n > DIRECT_MAX_UNKNOWNS):
        return p1_coarse(basis, P)
    return None


def p1_coarse(basis, P) -> sp.csr_matrix | None:
    """The P1 functions of a P2 basis as a coarse space of a reduced system's unknowns: ``(n, m)``, ``m`` the
    unknowns that hold a vertex DOF, for :class:`solvers.LinearSolver`'s ``coarse`` (p-multigrid: the P1 space is
    inside the P2 one, also on curved cells: a P1 function is linear in the reference coordinates, its value at an
    edge node the mean of the edge's vertices).  ``P`` ``(N, n)``: the unknowns -> the DOFs (at most one 1 a row:
    free DOFs, tied copies, lumped electrodes; imposed DOFs have none).  An unknown holding a vertex DOF is a
    coarse unknown of its own; one of edge DOFs only takes half of each endpoint's unknown (none for an imposed
    endpoint).  None for a P1 basis (or any other element)."""
    if int(basis.Nbfun) != 10 or basis.elem.maxdeg != 2:
        return None
    P = sp.csr_matrix(P)
    N, n = P.shape
    counts = np.diff(P.indptr)
    if np.any(counts > 1):
        return None
    unknown = np.full(N, -1, dtype=np.int64)
    unknown[np.nonzero(counts)[0]] = P.indices
    ed = np.asarray(basis.element_dofs, dtype=np.int64)
    vertex = np.zeros(N, dtype=bool)
    vertex[ed[:4].ravel()] = True
    held = unknown[vertex]
    coarse = np.unique(held[held >= 0])
    index = np.full(n, -1, dtype=np.int64)
    index[coarse] = np.arange(len(coarse))
    rows, cols, vals = [coarse], [np.arange(len(coarse))], [np.ones(len(coarse))]
    d = ed[4:].ravel()                                          # edge DOFs, local edge k of cell e: d[k * nel + e]
    ends = np.array([[ed[a], ed[b]] for a, b in EDGES])         # (6, 2, nel)
    a, b = ends[:, 0].ravel(), ends[:, 1].ravel()
    x = unknown[d]
    mine = (x >= 0) & (index[np.maximum(x, 0)] < 0)             # unknowns of edge DOFs only
    x, a, b = x[mine], a[mine], b[mine]
    _, first = np.unique(x, return_index=True)                  # one edge DOF per unknown (tied copies agree)
    x, a, b = x[first], a[first], b[first]
    for end in (a, b):
        c = index[np.maximum(unknown[end], 0)]
        ok = (unknown[end] >= 0) & (c >= 0)
        rows.append(x[ok])
        cols.append(c[ok])
        vals.append(np.full(int(ok.sum()), 0.5))
    return sp.csr_matrix((np.concatenate(vals), (np.concatenate(rows), np.concatenate(cols))),
                         shape=(n, len(coarse)))
