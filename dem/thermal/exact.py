"""The exact-in-time solution of the network heat equation: the yardstick of the time schemes.

It solves the same ``C dT/dt = -G T + q`` as :mod:`.stepping` without time discretisation, so the difference
between the two is the time error alone (``reports/notch/report.md``: ``time_error@notch``;
``reports/stability/report.md``: steps at and past the stability limit).
"""

from __future__ import annotations

import numpy as np
import scipy.sparse as sp
import scipy.sparse.linalg as spla

from .stepping import initial_temperature
from .system import ThermalSystem


def modal_rise(system: ThermalSystem, T0: np.ndarray, max_free: int):
    """``t -> T(t) - T0`` (n,) [K], exact, from the eigenpairs of ``A = C^-1/2 G_ff C^-1/2`` (dense, up to
    ``max_free`` free elements); ``T0`` (n,) [K] as :func:`~.stepping.initial_temperature` gives it."""
    fi, Gff, Cf = system.reduced()
    if len(fi) > max_free:
        raise ValueError(f"the modal solution is dense: {len(fi)} free elements > max_free = {max_free}")
    s = 1.0 / np.sqrt(Cf)
    lam, V = np.linalg.eigh((sp.diags(s) @ Gff @ sp.diags(s)).toarray())
    lam = np.clip(lam, 0.0, None)
    coef = V.T @ (s * system.rate(T0)[fi])

    def rise(t: float) -> np.ndarray:
        lt = lam * t
        phi = np.where(lt < 1e-8, t * (1 - 0.5 * lt), -np.expm1(-lt) / np.where(lam > 0, lam, 1.0))
        out = np.zeros(system.n)
        out[fi] = s * (V @ (phi * coef))
        return out

    return rise


def exact_rise(system: ThermalSystem, T0_K, times_s, *, method: str = "expm", max_free: int = 6000) -> np.ndarray:
    """Exact-in-time solution of the network ODE, ``T(t) - T0`` [K] at ``times_s`` [s], shape
    ``(len(times_s), n)``; ``T0_K`` the initial temperature [K] (scalar or (n,)).

    ``method="expm"``: ``scipy.sparse.linalg.expm_multiply`` on the affine system augmented by one row
    (``y' = [[-C^-1 G_ff, C^-1 b], [0, 0]] y``, ``b = q - G T0`` plus the held faces' pull); sparse, any size,
    cost ~ ``lambda_max t`` matrix-vector products.  ``method="modal"``: with
    ``A = C^-1/2 G_ff C^-1/2 = V diag(lam) V^T``,
    ``C^1/2 (T - T0)_f = V diag((1 - exp(-lam t)) / lam) V^T C^-1/2 b_f``; dense, up to ``max_free`` free
    elements, any horizon.
    """
    T0 = initial_temperature(system, T0_K)
    times = np.atleast_1d(np.asarray(times_s, dtype=float))
    if not np.all(np.isfinite(times)) or np.any(times < 0):
        raise ValueError("times_s must be finite and >= 0 [s]")
    if method == "modal":
        rise = modal_rise(system, T0, max_free)
        return np.array([rise(t) for t in times]).reshape(len(times), system.n)
    if method != "expm":
        raise ValueError(f"method must be 'expm' or 'modal', got {method!r}")
    fi, Gff, Cf = system.reduced()
    b = system.rate(T0)[fi] / Cf
    M = sp.bmat([[-(sp.diags(1.0 / Cf) @ Gff), sp.csr_matrix(b[:, None])],
                 [None, sp.csr_matrix((1, 1))]]).tocsr()
    out = np.zeros((len(times), system.n))
    y, t_prev = np.zeros(len(fi) + 1), 0.0
    y[-1] = 1.0
    for k in np.argsort(times, kind="stable"):  # march from one requested time to the next
        if times[k] > t_prev:
            y = spla.expm_multiply((times[k] - t_prev) * M, y)
            t_prev = times[k]
        out[k, fi] = y[:-1]
    return out
