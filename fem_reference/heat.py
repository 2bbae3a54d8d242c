"""Transient heat conduction with a Joule source, on the mesh and basis of a conduction solution.

    rho_c c dT/dt = div(lam grad T) + q,    q = eta |grad V|^2 / rho_e,    T(0) = T0,

``rho_c`` the mass density [kg/m^3] (the paper's name), ``c`` the specific heat [J/(kg K)], ``lam`` the thermal
conductivity [W/(m K)] (all from one :class:`materials.Material`), ``eta`` the fraction of the electrical
power turned into heat.  Boundaries are adiabatic except the physical surfaces in ``fixed``, held at a
temperature [K].  The rise ``T - T0`` is what is marched and stored (``rise_K``), so that a 293 K offset costs
no digits; ``temperature_K`` adds ``T0_K`` back.

Galerkin in space with the conduction basis (P1 or P2, isoparametric on curved meshes): mass ``M``,
stiffness ``A``, load ``q_i = int eta |grad V|^2 / rho_e phi_i``; the theta scheme in time
(``"backward-euler"``: theta = 1, first order, L-stable; ``"crank-nicolson"``: theta = 1/2, second order)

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
import scipy.sparse as sp
from skfem import BilinearForm, LinearForm
from skfem.helpers import dot, grad

from materials import Material, as_material
from solvers import LinearSolver

from .conduction import ConductionResult, check_property, electrode_faces
from .mesh import face_mean, line_points, point_values, probe_matrix

#: the time schemes, by name: theta
SCHEMES = {"backward-euler": 1.0, "crank-nicolson": 0.5}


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
    """Transient temperature; SI units.  ``*_rise_K`` are rises above ``T0_K``, ``temperature_K`` absolute."""

    cond: ConductionResult
    rise_K: np.ndarray                 #: nodal temperature rise at t_end [K]
    T0_K: float                        #: initial temperature [K]
    times_s: np.ndarray                #: output times, 0 included [s]
    mean_rise_K: np.ndarray            #: volume-mean temperature rise at each output time [K]
    probe_rise_K: dict[str, np.ndarray]  #: requested probes, rise at each output time [K]
    joule_J: float                     #: Joule heat released over the run [J]
    stored_J: float                    #: heat stored in the body at t_end [J]
    boundary_J: float                  #: heat passed out through the fixed surfaces [J]
    solver: dict[str, float] = field(default_factory=dict)  #: method, max iterations, max residual
    timings_s: dict[str, float] = field(default_factory=dict)

    @property
    def temperature_K(self) -> np.ndarray:
        """Nodal temperature at t_end [K]."""
        return self.T0_K + self.rise_K

    @property
    def energy_imbalance(self) -> float:
        """``(joule - stored - boundary) / joule``, signed (0 without heat)."""
        return (self.joule_J - self.stored_J - self.boundary_J) / self.joule_J if self.joule_J else 0.0

    def face_mean(self, face: str | tuple) -> float:
        """Mean temperature rise [K] at ``t_end`` over a physical surface (or several)."""
        return face_mean(self.cond.fem, self.cond.basis, self.rise_K, face)

    def probe(self, points) -> np.ndarray:
        """Temperature rise [K] at ``t_end`` at points ``(k, 3)`` [m]."""
        return point_values(self.cond.basis, self.rise_K, points)

    def line(self, p0, p1, n: int = 201) -> tuple[np.ndarray, np.ndarray]:
        """Temperature rise along ``p0 -> p1`` [m] at ``t_end``: ``(s [m], rise [K])``."""
        x = line_points(p0, p1, n)
        return np.linalg.norm(x - x[0], axis=1), self.probe(x)


def solve_heat(cond: ConductionResult, material: Material, *, t_end_s: float, dt_s: float, eta: float = 1.0,
               scheme: str = "crank-nicolson", T0_K: float = 293.15, fixed: dict | None = None,
               probes: dict[str, np.ndarray] | None = None, method: str = "auto",
               rtol: float = 1e-12, conduction: bool = True) -> HeatResult:
    """Joule heating from a conduction solution.

    Parameters
    ----------
    cond
        The electrical solution (mesh, basis, rho_e, potential).
    material
        A :class:`materials.Material` with ``rho_c`` [kg/m^3], ``c`` [J/(kg K)], ``lam`` [W/(m K)].
    t_end_s, dt_s
        End time and time step [s], both > 0; the step is adjusted down to ``t_end / ceil(t_end / dt)``.
    eta
        Joule efficiency in [0, 1].
    scheme
        ``"backward-euler"`` or ``"crank-nicolson"``.
    T0_K
        Initial temperature [K], absolute (>= 0).
    fixed
        ``{name: (physical surface name(s), temperature [K])}`` held surfaces; the rest is adiabatic.
    probes
        Name -> point ``(3,)`` [m] whose temperature rise is recorded at every step.
    method, rtol
        Linear solver (:mod:`solvers`).
    conduction
        ``False``: no heat flows (``lam`` is not needed, nor read): ``M dT/dt = q``, which every theta scheme
        integrates exactly (the source is constant), so ``dt_s`` only samples the history.  Held surfaces
        need conduction.
    """
    t0 = time.perf_counter()
    if not isinstance(conduction, (bool, np.bool_)):
        raise ValueError(f"conduction must be True or False, got {conduction!r}")
    material = as_material(material, "solve_heat").require("rho_c", "c", *(("lam",) if conduction else ()),
                                                           by="solve_heat")
    if fixed and not conduction:
        raise ValueError("fixed: held surfaces exchange heat by conduction only; with conduction=False give none")
    rho_c, c, lam = material.rho_c, material.c, material.lam
    t_end = check_property(t_end_s, "t_end_s", "s")
    dt = check_property(dt_s, "dt_s", "s")
    if isinstance(T0_K, bool) or not isinstance(T0_K, (int, float, np.integer, np.floating)) \
            or not np.isfinite(T0_K) or T0_K < 0:
        raise ValueError(f"T0_K must be an absolute temperature >= 0 K, got {T0_K!r}")
    eta = float(eta)
    if not 0.0 <= eta <= 1.0:
        raise ValueError(f"eta must be in [0, 1], got {eta!r}")
    if scheme not in SCHEMES:
        raise ValueError(f"scheme must be one of {', '.join(SCHEMES)}, got {scheme!r}")
    theta = SCHEMES[scheme]
    nsteps = int(np.ceil(t_end / dt - 1e-9))
    dt = t_end / nsteps

    basis = cond.basis
    sigma = 1.0 / cond.rho_e
    M = (rho_c * c) * _mass.assemble(basis).tocsr()
    A = lam * _stiffness.assemble(basis).tocsr() if conduction else sp.csr_matrix((basis.N, basis.N))
    q = eta * sigma * _joule.assemble(basis, gV=basis.interpolate(cond.potential_V))
    L = (M / dt + theta * A).tocsr()
    R = (M / dt - (1.0 - theta) * A).tocsr()

    T = np.zeros(basis.N)  # the rise above T0
    D = [np.zeros(0, dtype=np.int64)]
    for _name, (faces, value) in electrode_faces(fixed, "fixed").items() if fixed else ():
        d = basis.get_dofs(np.concatenate([cond.fem.facets(f) for f in faces])).all()
        T[d] = value - float(T0_K)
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
        step = solver.solve(b[F] - L_FD @ T[D], x0=T[F])
        T[F] = step.x
        if len(D):
            out_J -= dt * float((L_D @ T - R[D] @ T_old - q[D]).sum())
        its, res = max(its, step.iterations), max(res, step.residual)
        mean.append(float(ones_M @ T) / heat_capacity)
        if names:
            hist.append(P @ T)
    t2 = time.perf_counter()

    return HeatResult(cond, T, float(T0_K), np.linspace(0.0, t_end, nsteps + 1), np.array(mean),
                      {k: np.array([h[i] for h in hist]) for i, k in enumerate(names)},
                      float(q.sum()) * t_end, float(ones_M @ T), out_J,
                      {"method": solver.method, "max_iterations": its, "max_residual": res},
                      {"setup": t1 - t0, "steps": t2 - t1})
