"""Transient heat conduction with a Joule source, on the mesh and basis of a conduction solution.

    rho_c c dT/dt = div(lam grad T) + q,    q = eta sigma |grad V|^2,    T(0) = 0,

with ``T`` the temperature rise [K] above the uniform initial temperature, ``rho_c`` the mass density
[kg/m^3] (the paper's name), ``c`` the specific heat [J/(kg K)], ``lam`` the thermal conductivity
[W/(m K)], ``eta`` the fraction of the electrical power turned into heat.  Boundaries are adiabatic
except the physical surfaces in ``fixed`` (name -> temperature rise [K]).

Galerkin in space with the conduction basis (P1 or P2, isoparametric on curved meshes): mass ``M``,
stiffness ``A``, load ``q_i = int eta sigma |grad V|^2 phi_i``; the theta scheme in time
(``"be"``: theta = 1, first order, L-stable; ``"cn"``: theta = 1/2, second order)

    (M/dt + theta A) T^{n+1} = (M/dt - (1 - theta) A) T^n + q,

with one factorisation or AMG hierarchy of the left-hand matrix reused for all steps.  The source uses
the same quadrature as the conduction stiffness, so ``sum_i q_i = eta V^T K V = eta * power`` exactly,
and since ``A 1 = 0`` an adiabatic body stores exactly ``eta P t`` (to the solver tolerance): the energy
balance checks the solve, not the discretisation.  The boundary term is the reaction at fixed DOFs.
"""

from __future__ import annotations

import time
from dataclasses import dataclass, field

import numpy as np
from skfem import BilinearForm, LinearForm
from skfem.helpers import dot, grad

from .conduction import ConductionResult, check_property
from .linsolve import LinearSolver
from .mesh import line_points, point_values, probe_matrix


@BilinearForm
def _mass(u, v, _):
    return u * v


@BilinearForm
def _stiffness(u, v, _):
    return dot(grad(u), grad(v))


@LinearForm
def _joule(v, w):
    return dot(w["gV"].grad, w["gV"].grad) * v


@dataclass
class HeatResult:
    """Transient temperature rise; SI units, temperatures in K above the initial one."""

    cond: ConductionResult
    T: np.ndarray                      #: nodal temperature rise at t_end [K]
    times_s: np.ndarray                #: output times, 0 included [s]
    mean_rise_K: np.ndarray            #: volume-mean temperature rise at each output time [K]
    probe_history_K: dict[str, np.ndarray]  #: requested probes, rise at each output time [K]
    energy_balance: dict[str, float]   #: joule_in_J, stored_J, boundary_out_J, imbalance (relative)
    solver: dict[str, float] = field(default_factory=dict)  #: method, max iterations, max residual
    timings_s: dict[str, float] = field(default_factory=dict)

    @property
    def mean_final_K(self) -> float:
        return float(self.mean_rise_K[-1])

    def probe(self, points) -> np.ndarray:
        """Temperature rise [K] at ``t_end`` at points ``(k, 3)`` [m]."""
        return point_values(self.cond.basis, self.T, points)

    def line(self, p0, p1, n: int = 201) -> tuple[np.ndarray, np.ndarray]:
        """Temperature rise along ``p0 -> p1`` [m] at ``t_end``: ``(s [m], T [K])``."""
        x = line_points(p0, p1, n)
        return np.linalg.norm(x - x[0], axis=1), self.probe(x)


def solve_heat(cond: ConductionResult, rho_c: float, c: float, lam: float, t_end: float, dt: float,
               eta: float = 1.0, scheme: str = "cn", fixed: dict[str, float] | None = None,
               probes: dict[str, np.ndarray] | None = None, method: str = "auto",
               rtol: float = 1e-12) -> HeatResult:
    """Joule heating from a conduction solution.

    Parameters
    ----------
    cond
        The electrical solution (mesh, basis, sigma, V).
    rho_c, c, lam
        Density [kg/m^3], specific heat [J/(kg K)], thermal conductivity [W/(m K)]; finite and > 0.
    t_end, dt
        End time and time step [s], both > 0; the step is adjusted down to ``t_end / ceil(t_end / dt)``.
    eta
        Joule efficiency in [0, 1].
    scheme
        ``"be"`` (backward Euler) or ``"cn"`` (Crank-Nicolson).
    fixed
        Physical surface name -> fixed temperature rise [K]; the rest is adiabatic.
    probes
        Name -> point ``(3,)`` [m] whose temperature is recorded at every step.
    method, rtol
        Linear solver, see :class:`fem_reference.linsolve.LinearSolver`.
    """
    t0 = time.perf_counter()
    rho_c = check_property(rho_c, "rho_c", "kg/m^3")
    c = check_property(c, "c", "J/(kg K)")
    lam = check_property(lam, "lam", "W/(m K)")
    t_end = check_property(t_end, "t_end", "s")
    dt = check_property(dt, "dt", "s")
    eta = float(eta)
    if not 0.0 <= eta <= 1.0:
        raise ValueError(f"eta must be in [0, 1], got {eta!r}")
    if scheme not in ("be", "cn"):
        raise ValueError(f"scheme must be 'be' (backward Euler) or 'cn' (Crank-Nicolson), got {scheme!r}")
    theta = 1.0 if scheme == "be" else 0.5
    nsteps = int(np.ceil(t_end / dt - 1e-9))
    dt = t_end / nsteps

    basis = cond.basis
    M = (rho_c * c) * _mass.assemble(basis).tocsr()
    A = lam * _stiffness.assemble(basis).tocsr()
    q = eta * cond.sigma * _joule.assemble(basis, gV=basis.interpolate(cond.V))
    L = (M / dt + theta * A).tocsr()
    R = (M / dt - (1.0 - theta) * A).tocsr()

    T = np.zeros(basis.N)
    fixed = dict(fixed or {})
    D = [np.zeros(0, dtype=np.int64)]
    for name, value in fixed.items():
        if not np.isfinite(value):
            raise ValueError(f"fixed temperature of {name!r} must be finite, got {value!r}")
        d = basis.get_dofs(cond.fem.facets(name)).all()
        T[d] = value
        D.append(d)
    D = np.unique(np.concatenate(D))
    F = np.setdiff1d(np.arange(basis.N), D)
    solver = LinearSolver(L[F][:, F], method=method, rtol=rtol)
    L_FD, L_D = L[F][:, D], L[D]
    names = list(probes or {})
    P = probe_matrix(basis, np.reshape([probes[k] for k in names], (-1, 3))).tocsr() if names else None
    t1 = time.perf_counter()

    ones_M = M.T @ np.ones(basis.N)  # row sums: stored energy = ones_M . T
    heat_capacity = ones_M.sum()     # rho_c c Vol [J/K]
    mean = [0.0]
    hist = [P @ T] if names else []
    out_J, its, res = 0.0, 0, 0.0
    for _ in range(nsteps):
        b = R @ T + q
        T_old = T.copy()
        T[F], info = solver.solve(b[F] - L_FD @ T[D], x0=T[F])
        if len(D):
            out_J -= dt * float((L_D @ T - R[D] @ T_old - q[D]).sum())
        its, res = max(its, info.iterations), max(res, info.residual)
        mean.append(float(ones_M @ T) / heat_capacity)
        if names:
            hist.append(P @ T)
    t2 = time.perf_counter()

    joule_J = float(q.sum()) * t_end
    stored_J = float(ones_M @ T)
    balance = {"joule_in_J": joule_J, "stored_J": stored_J, "boundary_out_J": out_J,
               "imbalance": (joule_J - stored_J - out_J) / joule_J if joule_J else 0.0}
    return HeatResult(cond, T, np.linspace(0.0, t_end, nsteps + 1), np.array(mean),
                      {k: np.array([h[i] for h in hist]) for i, k in enumerate(names)}, balance,
                      {"method": solver.method, "max_iterations": its, "max_residual": res},
                      {"setup": t1 - t0, "steps": t2 - t1})
