"""The sparse-solver layer both engines use: one contract for every symmetric positive-definite system.

The DEM network, its implicit heat steps and its mechanics, and the FEM reference's conduction and heat
systems all solve ``K x = b`` with ``K`` sparse, symmetric and positive definite.  A :class:`LinearSolver` is
built once for a matrix (factorisation or preconditioner set up there) and then solves any number of
right-hand sides: that is how time steps and loading increments reuse their setup.  Every solve returns a
:class:`SolveResult` with the solution, a convergence flag, the iteration count and the final relative
residual ``|b - K x| / |b|``, measured, not trusted.  This package belongs to neither engine (``dem`` and
``fem_reference`` both import it; it imports neither) and needs only numpy, scipy, pyamg and approx-chol.

Methods
-------
``ac-cg``      conjugate gradient preconditioned by an approximate Cholesky factorisation for graph
               Laplacians (``approx-chol``: randomized elimination, Kyng and Sachdeva's AC, seeded): for
               symmetric diagonally dominant M-matrices only (the DEM's networks and heat steps); setup
               and solve 2.2x faster than ``amg-cg`` at 200 000 unknowns, 1.9x at a million (rtol 1e-6,
               ``make bench``).
``amg-cg``     conjugate gradient preconditioned by smoothed-aggregation algebraic multigrid (pyamg); given a
               ``coarse`` space (a prolongation, e.g. the FEM's P1 functions inside its P2 space), the
               hierarchy's first coarsening is that one instead (Galerkin, ``P^T K P``), the coarse matrix solved
               by a factorisation up to :data:`DIRECT_MAX_UNKNOWNS` unknowns, by smoothed aggregation beyond:
               on P2 matrices, whose aggregates coarsen badly, 3x fewer V-cycles (p-multigrid).
``jacobi-cg``  conjugate gradient with the diagonal (Jacobi) preconditioner; with ``blocksize`` b > 1 the
               inverses of the diagonal b x b blocks (block Jacobi: the unknowns of one node together, e.g.
               a beam network's three translations and three rotations) and the products in block storage
               (BSR).
``cg``         plain conjugate gradient.
``direct``     sparse LU (SuperLU in symmetric mode: a symmetric ordering, no pivoting, as suits an SPD
               matrix), exact to round-off.
``auto``       ``direct`` up to :data:`DIRECT_MAX_UNKNOWNS` unknowns, beyond ``ac-cg`` for a symmetric
               diagonally dominant M-matrix and ``amg-cg`` otherwise (the FEM's default: a factorisation's
               fill-in grows fast on 3-D meshes).

Non-convergence raises :class:`SolverError` unless ``on_fail="warn"`` is asked for, which warns loudly.

Why
---
- The iterative methods run with one BLAS thread (a whole :meth:`LinearSolver.solve`: CG, the residual norms,
  a factorisation's triangular solves).  Their work is sparse products and vector updates, bound by memory
  bandwidth, so extra BLAS threads gain almost nothing on an idle machine, and on a loaded one they spin-wait
  (``make bench`` measures the solver stages: ``reports/bench/bench.md``).
- Re-solves reuse their setup.  :meth:`LinearSolver.solve` takes an initial guess ``x0``.
  :meth:`LinearSolver.updated` gives the solver of a modified matrix (a few broken bonds, another time step)
  that keeps the old preconditioner: it stays symmetric positive definite, so CG still converges; only its
  rate depends on how close the two matrices are.  :meth:`LinearSolver.preconditioned` does the same with a
  factorisation: CG on the new matrix, the old factorisation its preconditioner (temperature-dependent
  properties re-solved every step).
- The approximate Cholesky factor is deterministic too: its random elimination is seeded
  (:data:`AC_SEED`).
- The AMG setup is deterministic: pyamg estimates a spectral radius from a random start vector drawn from
  numpy's global generator.  We seed it (and restore the caller's state), so that repeated runs give the same
  numbers to the last digit.
"""

from __future__ import annotations

import contextlib
import time
import warnings
from dataclasses import dataclass

import numpy as np
import scipy.sparse as sp
import scipy.sparse.linalg as spla

from common.checks import number

METHODS = ("ac-cg", "amg-cg", "jacobi-cg", "cg", "direct", "auto")
#: the seed of the approximate Cholesky factor's random elimination
AC_SEED = 20160101
#: ``auto`` factorises systems up to this many unknowns
DIRECT_MAX_UNKNOWNS = 20_000
#: the residual a direct solve must reach (round-off grows with the condition number)
DIRECT_RESIDUAL = 1e-8
#: CG restarts from its own answer when the true residual is above the tolerance though CG stopped
RESTARTS = 2
#: unknowns up to which a stalled iterative solve falls back to a sparse direct one
DIRECT_FALLBACK_N = 400_000


_CONTROLLER = None
_BLAS: list = []  #: the BLAS libraries the controller found


@contextlib.contextmanager
def _one_blas_thread():
    """Context manager: one BLAS thread for the duration (see the module's *Speed* notes).  Where every BLAS
    has one thread already (a worker process, or inside another such block) nothing is changed: setting and
    restoring the threads costs ~45 us, more than a small network's whole solve."""
    global _CONTROLLER, _BLAS
    if _CONTROLLER is None:
        import scipy.linalg  # noqa: F401  (load scipy's BLAS too, so that the controller sees it)
        from threadpoolctl import ThreadpoolController

        _CONTROLLER = ThreadpoolController()
        _BLAS = [lib for lib in _CONTROLLER.lib_controllers if lib.user_api == "blas"]
    if all(lib.get_num_threads() == 1 for lib in _BLAS):
        yield
        return
    with _CONTROLLER.limit(limits=1, user_api="blas"):
        yield


class SolverError(RuntimeError):
    """A linear solve did not reach its tolerance, or CG broke down."""


@dataclass(frozen=True)
class SolveResult:
    """The outcome of one solve: solution, convergence, iterations, final relative residual, timings."""

    x: np.ndarray
    converged: bool
    iterations: int
    residual: float  # final relative residual |b - K x| / |b|
    method: str
    setup_s: float  # time spent building the factorisation / preconditioner [s] (0 when reused)
    solve_s: float  # time of this solve [s]


class LinearSolver:
    """Solver for one sparse SPD matrix ``K``, set up once, reused for many right-hand sides.

    Parameters
    ----------
    K : sparse matrix (n, n), symmetric positive definite.
    method : one of :data:`METHODS` (``auto`` resolves to ``direct`` or ``amg-cg`` by the size of ``K``;
        :attr:`method` is then the one chosen).
    rtol : relative residual tolerance of the iterative methods; a direct solve is checked against
        ``max(10 rtol, DIRECT_RESIDUAL)``.
    maxiter : iteration cap of the iterative methods (default ``max(1000, n)`` for plain CG, 2000 with a
        preconditioner).
    on_fail : ``"raise"`` (default) or ``"warn"`` when the tolerance is not reached.
    coarse : for ``amg-cg``, a prolongation ``(n, m)``, ``m < n``, full column rank: the first coarse level of the
        hierarchy (see *Methods*); None (default): smoothed aggregation's own.
    blocksize : for ``jacobi-cg``, the size b of the diagonal blocks its preconditioner inverts (default 1: the
        diagonal); ``n`` must be a multiple of b.  ``K`` may then be given in block storage
        (``scipy.sparse.bsr_array`` with blocks b x b), which is used as it is: no conversion per solver.
    """

    def __init__(self, K, method: str = "amg-cg", rtol: float = 1e-10, maxiter: int | None = None,
                 on_fail: str = "raise", _preconditioner=None, coarse=None, blocksize: int = 1):
        if method not in METHODS:
            raise ValueError(f"unknown solver method {method!r}; valid: {', '.join(METHODS)}")
        rtol = number(rtol, "rtol (relative residual tolerance)", "-", lo=0.0, hi=1.0, open_lo=True, open_hi=True)
        if maxiter is not None:
            maxiter = number(maxiter, "maxiter (iterations of the iterative methods)", "-", lo=1, integer=True)
        if on_fail not in ("raise", "warn"):
            raise ValueError(f"on_fail must be 'raise' or 'warn', got {on_fail!r}")
        blocksize = number(blocksize, "blocksize (of the block Jacobi preconditioner)", "-", lo=1, integer=True)
        if blocksize > 1 and method != "jacobi-cg":
            raise ValueError(f"blocksize > 1 is for method 'jacobi-cg' only, got method {method!r}")
        if blocksize > 1:
            if not sp.issparse(K) or K.shape[0] % blocksize or K.shape[0] != K.shape[1]:
                raise ValueError(f"blocksize {blocksize}: K must be a square sparse matrix whose size is a multiple "
                                 f"of it, got shape {getattr(K, 'shape', None)}")
            K = K if K.format == "bsr" and K.blocksize == (blocksize, blocksize) and K.dtype == float else \
                sp.bsr_matrix(sp.csr_matrix(K, dtype=float), blocksize=(blocksize, blocksize))
        else:
            K = sp.csr_matrix(K, dtype=float)
        if K.shape[0] != K.shape[1]:
            raise ValueError(f"K must be square, got shape {K.shape}")
        if K.nnz and not np.all(np.isfinite(K.data)):
            raise ValueError("K contains NaN or inf entries: check the conductances / properties")
        n = K.shape[0]
        if method == "auto":
            method = "direct" if n <= DIRECT_MAX_UNKNOWNS else ("ac-cg" if is_sddm(K) else "amg-cg")
        self.K, self.method, self.rtol, self.on_fail = K, method, float(rtol), on_fail
        self.blocksize = blocksize
        self.maxiter = maxiter or (max(1000, n) if method == "cg" else 2000)
        t0 = time.perf_counter()
        self._M = None
        self._lu = None
        if n == 0:
            pass
        elif method == "direct":
            # SPD: a symmetric ordering and no pivoting (10-20x faster than SuperLU's default on 3-D P2)
            self._lu = spla.splu(K.tocsc(), permc_spec="MMD_AT_PLUS_A", diag_pivot_thresh=0.0,
                                 options={"SymmetricMode": True})
        elif _preconditioner is not None:
            self._M = _preconditioner
        elif method == "ac-cg":
            import approx_chol

            if not is_sddm(K):
                raise ValueError("ac-cg needs a symmetric diagonally dominant M-matrix (off-diagonal entries <= 0, "
                                 "each diagonal entry >= its row's off-diagonal sum: a network's Laplacian with its "
                                 "boundary conditions); use amg-cg for this matrix")
            self._M = approx_chol.factorize(K, approx_chol.Config(seed=AC_SEED))
        elif method == "jacobi-cg" and blocksize > 1:
            self._M = _block_jacobi(K)
        elif method == "jacobi-cg":
            d = K.diagonal()
            if np.any(d <= 0):
                raise ValueError("K has a non-positive diagonal entry: it is not positive definite")
            self._M = sp.diags(1.0 / d)
        elif method == "amg-cg":
            state = np.random.get_state()  # noqa: NPY002 (pyamg draws from the legacy global RNG)
            np.random.seed(20160101)  # noqa: NPY002 (pyamg: spectral-radius estimate from np.random.rand)
            try:
                with _one_blas_thread():
                    amg = _sa(K) if coarse is None else _two_level(K, coarse)
            finally:
                np.random.set_state(state)  # noqa: NPY002
            self._M = amg.aspreconditioner(cycle="V")
        self.setup_s = time.perf_counter() - t0
        self._fresh = True

    def updated(self, K, keep=None, rtol: float | None = None) -> LinearSolver:
        """A solver for the modified matrix ``K`` that reuses this one's preconditioner (``rtol``: this
        one's unless given).

        ``keep``: the indices (into this solver's unknowns, increasing) that ``K``'s unknowns are, when some
        unknowns have dropped out (elements that came loose); the preconditioner is then restricted to
        them, ``P^T M P`` with ``P`` the injection, which stays symmetric positive definite.  ``direct``
        factorises ``K`` afresh (a factorisation cannot be reused for another matrix).
        """
        K = sp.csr_matrix(K, dtype=float)
        n_old = self.K.shape[0]
        if keep is not None:
            keep = np.asarray(keep, dtype=np.int64)
            if keep.ndim != 1 or len(keep) != K.shape[0] or (len(keep) and (keep.min() < 0 or keep.max() >= n_old)):
                raise ValueError(f"updated: keep must hold K's {K.shape[0]} unknowns as indices in [0, {n_old})")
        elif K.shape != self.K.shape:
            raise ValueError(f"updated: K must keep the shape {self.K.shape}, got {K.shape}")
        M = None if self.method == "direct" else self._M
        if M is not None and keep is not None:
            old = spla.aslinearoperator(M)

            def restricted(v, old=old, keep=keep):
                w = np.zeros(n_old)
                w[keep] = np.ravel(v)
                return np.ravel(old.matvec(w))[keep]

            M = spla.LinearOperator((len(keep), len(keep)), matvec=restricted, dtype=float)
        return LinearSolver(K, self.method, self.rtol if rtol is None else rtol, self.maxiter, self.on_fail,
                            _preconditioner=M, blocksize=self.blocksize if keep is None else 1)

    def preconditioned(self, K, rtol: float | None = None, maxiter: int | None = None) -> LinearSolver:
        """CG on a nearby matrix ``K`` (same unknowns) preconditioned by this solver's setup: its factorisation
        (``direct``: ``K_old^-1`` as the preconditioner, so a matrix that moved by a few % converges in a handful
        of iterations, each one pair of triangular solves) or its AMG hierarchy (:meth:`updated`).  The
        returned solver's method is ``cg`` (or this one's); ``rtol``, ``maxiter``: this one's unless given."""
        K = sp.csr_matrix(K, dtype=float)
        if K.shape != self.K.shape:
            raise ValueError(f"preconditioned: K must keep the shape {self.K.shape}, got {K.shape}")
        if self.method != "direct":
            return self.updated(K, rtol=rtol)
        lu = self._lu
        M = None if lu is None else spla.LinearOperator(K.shape, matvec=lambda v: lu.solve(np.ravel(v)), dtype=float)
        return LinearSolver(K, "cg", self.rtol if rtol is None else rtol, maxiter, self.on_fail, _preconditioner=M)

    def solve(self, b, x0=None) -> SolveResult:
        """``K x = b`` from ``x0`` (default 0), checked: a :class:`SolveResult`.  The whole solve (CG, the
        factorisation's solve, the residual norms) runs with one BLAS thread (a vector norm on a loaded 2-core
        machine took 4 ms with two)."""
        with _one_blas_thread():
            return self._solve(b, x0)

    def _solve(self, b, x0=None) -> SolveResult:
        b = np.asarray(b, dtype=float)
        n = self.K.shape[0]
        if b.shape != (n,):
            raise ValueError(f"right-hand side must have shape ({n},), got {b.shape}")
        if not np.all(np.isfinite(b)):
            raise ValueError("right-hand side contains NaN or inf")
        setup_s = self.setup_s if self._fresh else 0.0
        self._fresh = False
        t0 = time.perf_counter()
        bnorm = float(np.linalg.norm(b))
        if n == 0 or bnorm == 0.0:
            return SolveResult(np.zeros(n), True, 0, 0.0, self.method, setup_s, time.perf_counter() - t0)
        iterations = 0
        if self.method == "direct":
            x = self._lu.solve(b)
        else:
            count = [0]

            def _cb(_xk):
                count[0] += 1

            if x0 is not None:
                x0 = np.asarray(x0, dtype=float)
                if x0.shape != (n,) or not np.all(np.isfinite(x0)):
                    raise ValueError(f"x0 must be a finite array of shape ({n},)")
            with _one_blas_thread():
                x, info = spla.cg(self.K, b, x0=x0, rtol=self.rtol, atol=0.0, maxiter=self.maxiter, M=self._M,
                                  callback=_cb)
            iterations = count[0]
            if info < 0:
                raise SolverError(f"{self.method} broke down (scipy cg info = {info}, n = {n}): is K positive "
                                  "definite?")
        residual = float(np.linalg.norm(b - self.K @ x) / bnorm)
        # CG's own stopping test uses the recursive residual; check the true one with a little slack
        floor = DIRECT_RESIDUAL if self.method == "direct" else 1e-13
        ok = max(10 * self.rtol, floor)
        method = self.method
        if self.method != "direct" and np.all(np.isfinite(x)) and residual > ok:
            # the recursive residual drifted from the true one (an ill-conditioned system near round-off): CG
            # restarted from its own answer reaches the tolerance in a few iterations; failing that, a direct
            # solve where the matrix is small enough to factorise, before a point is given up
            for _ in range(RESTARTS):
                with _one_blas_thread():
                    x, _info = spla.cg(self.K, b, x0=x, rtol=self.rtol, atol=0.0, maxiter=self.maxiter, M=self._M,
                                       callback=_cb)
                iterations = count[0]
                residual = float(np.linalg.norm(b - self.K @ x) / bnorm)
                if residual <= ok:
                    break
            if residual > ok and n <= DIRECT_FALLBACK_N:
                x = spla.spsolve(self.K.tocsc(), b)
                residual = float(np.linalg.norm(b - self.K @ x) / bnorm)
                method = f"{self.method}+direct"
                warnings.warn(f"{self.method} stalled at a relative residual above {ok:.1e} (n = {n}); solved "
                              f"directly instead (residual {residual:.2e})", RuntimeWarning, stacklevel=3)
        limit = ok if method == self.method else max(ok, DIRECT_RESIDUAL)  # the fallback: a direct solve's
        converged = bool(np.all(np.isfinite(x)) and residual <= limit)
        result = SolveResult(x, converged, iterations, residual, method, setup_s, time.perf_counter() - t0)
        if not converged:
            msg = (f"{self.method} did not converge: relative residual {residual:.3e} > rtol {self.rtol:.1e} "
                   f"after {iterations} iterations (n = {n})")
            if self.on_fail == "raise":
                raise SolverError(msg)
            warnings.warn(msg, RuntimeWarning, stacklevel=3)
        return result


def _block_jacobi(K):
    """The block-diagonal inverse of the block-sparse ``K`` (BSR, square blocks), in block storage."""
    b = K.blocksize[0]
    nb = K.shape[0] // b
    K.sort_indices()
    rows = np.repeat(np.arange(nb), np.diff(K.indptr))
    on = rows == K.indices
    if np.count_nonzero(on) != nb:
        raise ValueError("K has a zero diagonal block: it is not positive definite")
    D = K.data[on]  # one diagonal block a block row, in row order
    try:
        L = np.linalg.cholesky(D)
    except np.linalg.LinAlgError:
        raise ValueError(f"K has a diagonal {b} x {b} block that is not positive definite: K is not") from None
    Linv = np.linalg.inv(L)
    inv = np.einsum("kji,kjl->kil", Linv, Linv)  # D^-1 = L^-T L^-1, symmetric by construction
    return sp.bsr_matrix((inv, np.arange(nb), np.arange(nb + 1)), shape=K.shape)


def _sa(K):
    import pyamg

    return pyamg.smoothed_aggregation_solver(K, symmetry="symmetric", max_coarse=500, coarse_solver="splu")


def _two_level(K, coarse):
    """The multigrid hierarchy whose first coarse level is ``coarse`` (Galerkin), then a factorisation of the coarse
    matrix (up to :data:`DIRECT_MAX_UNKNOWNS` unknowns) or smoothed aggregation on it; symmetric Gauss-Seidel
    smoothing on every level (smoothed aggregation's default)."""
    from pyamg.multilevel import MultilevelSolver
    from pyamg.relaxation.smoothing import change_smoothers

    P = sp.csr_matrix(coarse, dtype=float)
    if P.shape[0] != K.shape[0] or P.shape[1] >= K.shape[0]:
        raise ValueError(f"coarse must be a prolongation of shape ({K.shape[0]}, m < {K.shape[0]}), got {P.shape}")

    class Level:
        pass

    fine = Level()
    fine.A, fine.P, fine.R = K, P, P.T.tocsr()
    Ac = (fine.R @ K @ P).tocsr()
    if Ac.shape[0] <= DIRECT_MAX_UNKNOWNS:
        last = Level()
        last.A = Ac
        levels = [fine, last]
    else:
        levels = [fine, *_sa(Ac).levels]
    # the coarse factorisation as LinearSolver's direct one (a symmetric ordering, no pivoting: SPD)
    ml = MultilevelSolver(levels, coarse_solver=("splu", {"permc_spec": "MMD_AT_PLUS_A", "diag_pivot_thresh": 0.0,
                                                          "options": {"SymmetricMode": True}}))
    smoother = ("gauss_seidel", {"sweep": "symmetric"})
    change_smoothers(ml, smoother, smoother)
    return ml


def is_sddm(K) -> bool:
    """Whether the sparse symmetric ``K`` is a diagonally dominant M-matrix: off-diagonal entries <= 0 and each
    diagonal entry at least its row's off-diagonal sum (to 1e-12 of the diagonal): the matrices of resistor and
    heat networks, which :mod:`approx_chol` factorises."""
    K = sp.csr_matrix(K)
    if not K.has_canonical_format:
        K = K.copy()
        K.sum_duplicates()
    d = K.diagonal()
    if not np.all(d > 0):
        return False
    if np.count_nonzero(K.data > 0) != len(d):  # a positive entry beside the (positive) diagonal ones
        return False
    s = d - K @ np.ones(K.shape[1])  # the row's off-diagonal sum, negated (no COO copy: 30 -> 10 ms at 200 000)
    return bool(np.all(d >= s * (1 - 1e-12)))


def solve(K, b, method: str = "amg-cg", rtol: float = 1e-10, **kw) -> SolveResult:
    """Solve ``K x = b`` once (see :class:`LinearSolver`)."""
    return LinearSolver(K, method=method, rtol=rtol, **kw).solve(b)
