"""Explicit (forward Euler) step bounds of the network heat equation, and the paper's eq. 14 beside them.

Forward Euler on the free elements is stable iff ``dt <= dt_eigen = 2 / lambda_max(C^-1 G_ff)``.
``lambda_max`` comes from the symmetric form ``C^-1/2 G_ff C^-1/2`` (dense up to ``DENSE_EIGEN_MAX`` free
elements, else Lanczos ``eigsh`` taken as Ritz value + residual norm, an upper estimate, capped by
Gershgorin), so the guard errs on the safe side.  Cheap bounds beside it:

- ``dt_gershgorin = 2 / max_i sum_j |(C^-1 G_ff)_ij|`` (Gershgorin discs), always ``<= dt_eigen``; without
  fixed elements it is ``min_i C_i / G_ii``.  (The ``min_i C_i / (2 G_ii)`` sometimes quoted is half of it:
  valid, needlessly strict; it bounds ``1 / lambda_max``, the step below which no mode flips sign.)
- ``dt_monotone = min_i C_i / G_ii``: up to it the explicit update matrix is entrywise non-negative, so with
  ``q >= 0`` and a uniform start equal to the fixed temperatures every temperature rises monotonically
  (discrete maximum principle).  Above it the scheme may wiggle, though it stays stable to ``dt_eigen``.
- ``dt_paper = l_min^2 / (2 alpha_th)`` (eq. 14), ``alpha_th = lam / (rho_c c)``, ``l_min`` the shortest
  centre distance.  It ignores the coordination, the transmission surfaces and the volume fractions: on the
  paper's packings (about 6.7 neighbours an element, not 2) it lies above the true limit, so an explicit run
  at the paper's step diverges.  On a uniform 1-D chain the three coincide (``h^2 / (2 alpha)``; tested).

The ratios on the paper's solids are in ``reports/notch/report.md`` (``dt / dt_eigen``, ``dt_paper /
dt_eigen``) and the sharpness of the bound (0.99 ``dt_eigen`` stable, 1.01 divergent) in
``reports/stability/report.md``.
"""

from __future__ import annotations

import math
import warnings
from dataclasses import dataclass, fields

import numpy as np
import scipy.linalg as sla
import scipy.sparse as sp
import scipy.sparse.linalg as spla

from common.checks import positive
from materials import Material

from .system import ThermalSystem

DENSE_EIGEN_MAX = 100  # free elements up to which lambda_max is computed densely (exact)


@dataclass(frozen=True)
class StepBounds:
    """Explicit step bounds [s] of a :class:`~dem.thermal.ThermalSystem` (``inf`` without conduction).

    dt_eigen_s : ``2 / lambda_max(C^-1 G_ff)``, the stability limit (the guard uses it).
    dt_gershgorin_s : ``2 / max_i sum_j |(C^-1 G_ff)_ij|``, <= dt_eigen_s.
    dt_monotone_s : ``min_i C_i / G_ii``, the positivity (monotone-in-time) limit.
    dt_paper_s : ``l_min^2 / (2 alpha_th)`` (eq. 14), NaN when ``l_min`` was not given.
    lambda_max_per_s : the upper estimate of ``lambda_max`` used [1/s]; eigen_method: "dense", "lanczos",
    "gershgorin" (Lanczos failed: fell back) or "none" (no conduction).
    """

    dt_eigen_s: float
    dt_gershgorin_s: float
    dt_monotone_s: float
    dt_paper_s: float
    lambda_max_per_s: float
    eigen_method: str

    def as_dict(self) -> dict:
        return {f.name: getattr(self, f.name) for f in fields(self)}


def paper_step_bound(l_min: float, diffusivity: float) -> float:
    """Eq. 14: ``l_min^2 / (2 alpha_th)`` [s]; ``l_min`` [m], ``diffusivity`` [m^2/s]."""
    return positive(l_min, "l_min", "m") ** 2 / (2.0 * positive(diffusivity, "diffusivity", "m^2/s"))


def step_bounds(system: ThermalSystem, *, l_min: float | None = None, material: Material | None = None,
                seed: int = 0) -> StepBounds:
    """Explicit step bounds of ``system`` (see :class:`StepBounds`).

    ``l_min`` [m] and ``material`` give the paper's eq. 14 beside them; ``seed`` seeds Lanczos' start vector.
    """
    dt_paper = paper_step_bound(l_min, material.diffusivity) if (l_min is not None and material) else math.nan
    _, Gff, Cf = system.reduced()
    if Gff.nnz == 0 or not np.any(Gff.data):
        return StepBounds(math.inf, math.inf, math.inf, dt_paper, 0.0, "none")
    diag = Gff.diagonal()
    row_abs = np.asarray(abs(Gff).sum(axis=1)).ravel()
    lam_g = float(np.max(row_abs / Cf))
    dt_mono = float(np.min(Cf[diag > 0] / diag[diag > 0]))
    s = 1.0 / np.sqrt(Cf)
    A = sp.diags(s) @ Gff @ sp.diags(s)
    if A.shape[0] <= DENSE_EIGEN_MAX:
        lam, how = float(sla.eigvalsh(A.toarray())[-1]), "dense"
    else:
        v0 = np.random.default_rng(seed).standard_normal(A.shape[0])
        try:
            theta, vec = spla.eigsh(A, k=1, which="LA", tol=1e-8, v0=v0, maxiter=20 * A.shape[0])
            v = vec[:, 0] / np.linalg.norm(vec[:, 0])
            lam = float(theta[0]) + float(np.linalg.norm(A @ v - theta[0] * v))
            how = "lanczos"
        except spla.ArpackNoConvergence:
            warnings.warn("Lanczos did not converge for lambda_max(C^-1 G): the explicit bound falls back to "
                          "Gershgorin (safe, possibly ~2x too strict)", RuntimeWarning, stacklevel=2)
            lam, how = lam_g, "gershgorin"
    lam = min(lam, lam_g)
    return StepBounds(2.0 / lam, 2.0 / lam_g, dt_mono, dt_paper, lam, how)
