"""Electro-thermal coupling with temperature-dependent properties: Joule heating that changes the field.

    div(sigma(T) grad V) = 0,                 sigma = 1 / rho_e(T),
    rho_c c(T) dT/dt = div(lam(T) grad T) + eta sigma(T) |grad V|^2,    T(0) = T0,

with ``rho_e``, ``rho_c``, ``c`` and ``lam`` given as numbers or temperature laws of one
:class:`materials.Material`, electrodes held at a potential or driven by a total current (as
:func:`fem_reference.solve_conduction` takes them), surfaces held at a temperature (``fixed``) or convective
(``convection``, ``-lam dT/dn = h (T - T_inf)``), the rest insulated and adiabatic.

Space: one Lagrange basis (P1 or P2, isoparametric on a curved mesh) for ``V`` and ``T``.  The properties are
evaluated at the quadrature points from the interpolated temperature and enter the forms as fields:
``K(T)_ij = int sigma(T) grad phi_j . grad phi_i``, ``M(T)_ij = int rho_c(T) c(T) phi_j phi_i``,
``A(T)_ij = int lam(T) grad phi_j . grad phi_i``, ``q(T)_i = int eta sigma(T) |grad V|^2 phi_i`` (the same
quadrature as ``K``, so ``sum_i q_i = eta V^T K V`` is the discrete Joule power exactly), and the Robin terms
``R``, ``b`` of :func:`fem_reference.heat.thermal_boundary` (constant ``h``, ``T_inf``).  The rise
``u = T - T0`` is the unknown.

Time: the theta scheme (``"crank-nicolson"`` theta = 1/2, second order; ``"backward-euler"`` theta = 1,
first order), with the properties AND the Joule source at the intermediate temperature
``T* = T^n + theta (T^{n+1} - T^n)``:

    M(T*) (u^{n+1} - u^n) / dt + (A(T*) + R) (theta u^{n+1} + (1 - theta) u^n) = q(T*) + b,

the electrical field solved again at ``T*`` (``sigma(T*)``) for each evaluation.  For theta = 1/2 this is the
implicit midpoint rule (second order for the nonlinear system), for theta = 1 the implicit Euler step.  The
nonlinear step is solved by Picard (fixed-point) iterations ``k``: properties, field and source at
``T*_k = T^n + theta (T^{n+1,k} - T^n)``, then a linear solve for ``T^{n+1,k+1}``; the first iterate is
the linear extrapolation ``T^n + (T^n - T^{n-1})`` (first step: ``T^n``), and the first electrical solve of a step
starts from the potentials extrapolated alike.  Stopping rule, in the rise:

    max|u^{k+1} - u^k| <= coupling_rtol * max(max|u^{k+1} - u^n|, 1e-12 K) + 10 rtol max|u^{k+1}| = tol,

the Picard correction small against the change the step makes, down to the noise of the linear solves
(``rtol`` their tolerance); or, from the third iterate of a time step on, the remaining error of the iterate
estimated from the contraction (Hairer & Wanner, Solving ODEs II, IV.8): with ``d_k = max|u^{k+1} - u^k|``
and ``rho = max(d_k / d_{k-1}, d_{k-1} / d_{k-2}) < 1/2``, ``rho / (1 - rho) d_k <= PICARD_SAFETY tol``.  The
iterate accepted is then estimated within a tenth of ``tol`` of the fixed point (the first rule leaves it
about ``rho tol`` from it), one Picard iteration sooner where the iterations contract fast (the notch:
corrections 1, 1e-3, 4e-6 K, a factor 4e-3 an iteration, 3 iterations a step instead of 4).  A
constant-property material needs no iteration (one pass, exactly
:func:`solve_conduction` + :func:`solve_heat`).  Not converged within ``max_picard``:
:class:`common.thermal.CouplingError`.
Steady (``stepping=STEADY``): Picard on ``(A(T) + R) u = q(T) + b`` from ``u = 0`` (the held values on the held
surfaces), the same rule with ``u^n`` the start; it needs a held surface or a convective one with ``h > 0``.

Energy: ``joule_J = sum_n dt 1^T q(T*)``, ``stored_J = sum_n 1^T M(T*) (u^{n+1} - u^n)`` (the heat the scheme
itself stores), ``boundary_J`` = the reactions of the held DOFs plus the convected heat
``sum_n dt (1^T R u^{n+theta} - 1^T b)``; since ``A(T) 1 = 0`` they balance to the solver tolerance
(``energy_imbalance``), which checks the solve.  Steady: per second (W), ``stored_J = 0``.

Runaway: when the temperature (nodes or quadrature points, of a step or of a Picard iterate) exceeds
``max_K`` or leaves the range of a property's law (:class:`materials.OutOfRange`), ``on_runaway="raise"``
raises :class:`common.thermal.ThermalRunaway` (``t_s``, ``T_K``, ``reason``); ``"stop"`` returns the result up to
the last good step with ``result.runaway`` filled (a steady solve has no good state to return: it always raises).

Several bodies: ``material`` a :class:`materials.Bodies` (a material per region of the mesh, laws allowed,
evaluated per element through :meth:`materials.Bodies.per_element`) and its contacts with constant ``r_c`` and
``h_c``, as :func:`fem_reference.solve_conduction` and :func:`fem_reference.solve_heat` take them: the mesh split
along the imperfect joints, ``(1 / r_c) int [V][v] dA`` in the electrical matrix, ``h_c int [T][v] dA`` in the
thermal one, the copies tied where a field is continuous, and the contact heat ``eta [V]^2 / r_c`` (of the
electrical state at ``T*``) released half to each side.  The result's ``cond`` has the bodies (``jump_V``) and the
result ``jump_K``.

Linear solves: a sequence of matrices that drift slowly, each factorisation or AMG hierarchy reused as the
preconditioner of CG on the next (:class:`fem_reference.sequence.SolveSequence`; ``method="auto"``, the
default, factorises up to :data:`solvers.DIRECT_MAX_UNKNOWNS` unknowns).  A matrix that does not change (a
constant property) keeps its solver.
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import NamedTuple

import numpy as np
from skfem import Basis, BilinearForm, ElementTetP1, ElementTetP2, LinearForm
from skfem.helpers import dot, grad

from common.checks import efficiency, number
from common.thermal import (
    ON_RUNAWAY,
    ROOM_TEMPERATURE_K,
    STEADY,
    Boundary,
    Coupling,
    CouplingError,
    Drive,
    Stepping,
    ThermalRunaway,
)
from materials import Bodies, Material, OutOfRange, as_material
from solvers import METHODS

from .assembly import Forms, Reducer, coarse_space
from .bodies import BodyLayout, split_bodies
from .conduction import ConductionResult, Electrodes, electrode_faces, resistance
from .conduction import drive as electrode_drive
from .heat import RiseField, check_scheme, check_T0, thermal_boundary, time_steps
from .mesh import FemMesh, load_mesh, probe_matrix
from .sequence import SolveSequence

#: the FEM's fixed point: the Picard correction below 1e-8 of the step's change, 50 iterations
COUPLING_RTOL = 1e-8
MAX_PICARD = 50


class _Runaway(Exception):
    def __init__(self, T_K: float, reason: str):
        super().__init__(reason)
        self.T_K, self.reason = T_K, reason


@BilinearForm
def _weighted_laplace(u, v, w):
    return w["k"] * dot(grad(u), grad(v))


@BilinearForm
def _weighted_mass(u, v, w):
    return w["k"] * u * v


@LinearForm
def _weighted_load(v, w):
    return w["k"] * v


@dataclass
class CoupledResult(RiseField):
    """A coupled electro-thermal solution; SI units.  ``*_rise_K`` are rises above ``T0_K``; the arrays "per
    time" follow ``times_s`` (0 included).  Steady (``steady=True``): ``times_s`` is empty, the arrays per time
    hold the one steady value, and the energies are per second (W)."""

    cond: ConductionResult             #: the electrical state at the final temperature (sigma_qp: its field)
    rise_K: np.ndarray                 #: nodal temperature rise at the final time [K]
    T0_K: float                        #: initial temperature [K]
    times_s: np.ndarray                #: output times, 0 included [s] (up to the last good step)
    mean_rise_K: np.ndarray            #: volume-mean rise per time [K]
    max_temperature_K: np.ndarray      #: maximum temperature per time [K] (nodes and quadrature points)
    probe_rise_K: dict[str, np.ndarray]          #: requested probes, rise per time [K]
    electrode_potential_V: dict[str, np.ndarray]  #: every electrode's potential per time [V]
    electrode_current_A: dict[str, np.ndarray]    #: current into the body through each electrode per time [A]
    resistance_ohm: np.ndarray | None  #: per time, with exactly two distinct electrode potentials (else None)
    joule_J: float                     #: Joule heat released [J] (steady: W)
    stored_J: float                    #: heat stored by the scheme, sum of 1^T M(T*) (u^{n+1} - u^n) [J]
    boundary_J: float                  #: heat out through the held and convective surfaces [J] (steady: W)
    convected_J: float                 #: the convected part of boundary_J [J] (steady: W)
    picard_iterations: np.ndarray      #: Picard iterations of each step (steady: one entry)
    runaway: dict | None = None        #: ``{"t_s", "T_K", "reason"}`` when stopped by a runaway, else None
    steady: bool = False
    solver: dict = field(default_factory=dict)
    timings_s: dict[str, float] = field(default_factory=dict)


class _Electric(NamedTuple):
    """An electrical state: the nodal potential [V], the electrodes' potentials [V] and currents [A], the
    conductivity at the quadrature points [S/m] and the linear solve's result."""

    V: np.ndarray
    potentials: dict
    currents: dict
    sigma: object
    solve: object


@dataclass
class Clock:
    """Wall time [s] of the parts of a coupled solve, summed over the run: assembling forms, the electrical
    solves, the heat solves."""

    assemble: float = 0.0
    electric: float = 0.0
    heat: float = 0.0

    def as_dict(self) -> dict[str, float]:
        return {"assemble": self.assemble, "electric": self.electric, "heat": self.heat}


@dataclass
class _Energies:
    """The energies [J] of a run so far (steady: per second, W)."""

    joule: float = 0.0
    stored: float = 0.0
    held_out: float = 0.0
    convected: float = 0.0


class _History:
    """The records per time: mean rise, maximum temperature, probes, electrodes."""

    def __init__(self, electrodes: Electrodes, w_vol: np.ndarray, probes: dict | None, basis):
        self.electrodes, self.w_vol, self.volume = electrodes, w_vol, float(w_vol.sum())
        self.names = list(probes or {})
        self.Pr = probe_matrix(basis, np.reshape([probes[k] for k in self.names], (-1, 3))).tocsr() \
            if self.names else None
        self.times, self.mean, self.T_max, self.probes, self.iterations = [], [], [], [], []
        self.potentials = {e: [] for e in electrodes.dofs}
        self.currents = {e: [] for e in electrodes.dofs}

    def record(self, t: float, u: np.ndarray, p: dict, state: _Electric) -> None:
        self.times.append(t)
        self.mean.append(float(self.w_vol @ u) / self.volume)
        self.T_max.append(p["T_max"])
        if self.names:
            self.probes.append(self.Pr @ u)
        for e in self.electrodes.dofs:
            self.potentials[e].append(state.potentials[e])
            self.currents[e].append(state.currents[e])

    def resistance(self) -> np.ndarray | None:
        """Per time, with exactly two distinct electrode potentials (else None) [ohm]."""
        pots, curs = self.potentials, self.currents
        if len({v[0] for v in pots.values()}) != 2:
            return None
        return np.array([resistance({e: v[i] for e, v in pots.items()}, {e: v[i] for e, v in curs.items()})
                         for i in range(len(self.times))])


def _properties_of(fem: FemMesh, material, bodies: Bodies | None) -> tuple[FemMesh, object, object]:
    """``(mesh, material, body mesh)``: with bodies, the mesh split along the imperfect joints and a material
    per element."""
    if bodies is None:
        return fem, material, None
    bm = split_bodies(fem, bodies, "solve_coupled")
    return bm.fem, bodies.per_element(bm.body), bm


class _CoupledSolve:
    """The discrete coupled problem of :func:`solve_coupled` on one mesh and basis: its forms (kept while
    the properties they hold are constant), the electrical and heat solves, and the Picard iterations."""

    def __init__(self, fem: FemMesh, material, bodies: Bodies | None, order: int, spec, driven,
                 boundary: Boundary, T0: float, eta: float, theta: float, coupling: Coupling, method: str,
                 rtol: float, probes: dict | None, steady: bool):
        fem, material, bm = _properties_of(fem, material, bodies)
        self.fem, self.material, self.bodies = fem, material, bodies
        self.T0, self.eta, self.theta, self.coupling = T0, eta, theta, coupling
        self.method, self.rtol = method, rtol
        self.basis = basis = Basis(fem.mesh, ElementTetP2() if order == 2 else ElementTetP1())
        self.dx = dx = np.asarray(basis.dx)
        if getattr(material, "n", dx.shape[0]) != dx.shape[0]:
            raise ValueError(f"solve_coupled: a material per element must have one entry per tetrahedron "
                             f"({dx.shape[0]}), got {material.n}")
        self.layout = rep_V = rep_T = self.C_V = self.C_T = None
        if bodies is not None:
            self.layout = layout = BodyLayout(bm, basis)
            rep_V = layout.ties(lambda k: k.r_c_ohm_m2 == 0)
            rep_T = layout.ties(lambda k: math.isinf(k.h_c_W_m2K))
            self.C_V = layout.coupling(lambda k: 1.0 / k.r_c_ohm_m2 if k.r_c_ohm_m2 > 0 else 0.0)
            self.C_T = layout.coupling(lambda k: k.h_c_W_m2K)
        self.driven = driven
        self.electrodes = Electrodes(fem, basis, spec, driven, rep_V)
        self.bc = bc = thermal_boundary(fem, basis, boundary.fixed, boundary.convection, T0, rep_T)
        if steady and not bc.closed:
            raise ValueError("steady state (t_end_s=None) needs a held surface (fixed) or a convective one with "
                             "h > 0 (convection): with every surface adiabatic it has no solution")
        self.Pf = bc.free_map()
        self.counts = np.asarray(self.Pf.sum(axis=0)).ravel()
        # the forms re-assembled at every Picard iterate: element arrays and sparse pattern kept (assembly.py)
        self.forms = forms = Forms(basis, extras=(self.C_V, self.C_T, bc.R))
        self._extra = {"K": self.C_V, "A": self.C_T}
        self._R = forms.extra(bc.R)
        self.reduce_V = _reducer(forms, self.electrodes.P)
        self.reduce_T = _reducer(forms, self.Pf)
        w_vol = _weighted_load.assemble(basis, k=np.ones_like(dx))  # int phi_i: volume means
        self.history = _History(self.electrodes, w_vol, probes, basis)
        self.coupled = material.temperature_dependent
        self.dep = {n: material.depends(n) for n in ("rho_e", "rho_c", "c", "lam")}
        P_V = self.electrodes.P
        self.esolve = SolveSequence(method, rtol, lambda m, n: coarse_space(m, n, basis, P_V))
        self.hsolve = SolveSequence(method, rtol, lambda m, n: coarse_space(m, n, basis, self.Pf))
        self.clock = Clock()
        self.energies = _Energies()
        self.runaway = None
        self._matrices: dict = {}  # the forms of constant properties, by kind: "K", "M", "A"
        self._electric = self._reduced = self._q = self._S = self._L_of = self._L = None

    def free(self, u: np.ndarray) -> np.ndarray:
        """The unknowns of a nodal field (the mean over a tied group: all equal)."""
        return (self.Pf.T @ u) / self.counts

    def props(self, u: np.ndarray) -> dict:
        """Properties at the quadrature points for the rise ``u``; raises _Runaway."""
        T = self.T0 + u
        Tq = self.forms.values(T)
        T_max = float(max(T.max(), Tq.max())) if np.all(np.isfinite(T)) else math.inf
        if not T_max <= self.coupling.max_K:
            raise _Runaway(T_max, f"the temperature exceeds max_K = {self.coupling.max_K:g} K")
        if min(T.min(), Tq.min()) < 0:
            raise _Runaway(T_max, f"the temperature falls below 0 K ({min(T.min(), Tq.min()):.6g} K)")
        material, dep = self.material, self.dep
        try:
            p = {n: material.value(n, Tq) if dep[n] else material.constant(n, "solve_coupled")
                 for n in ("rho_e", "rho_c", "c", "lam")}
        except OutOfRange as exc:
            raise _Runaway(T_max, str(exc)) from None
        for n, v in p.items():  # one value per element (bodies): at each quadrature point
            if np.ndim(v) == 1:
                p[n] = np.broadcast_to(np.asarray(v)[:, None], self.dx.shape)
        p["T_max"] = T_max
        return p

    def matrix(self, kind: str, coef, constant: bool):
        """The form of ``kind`` (``"K"`` electrical, ``"M"`` mass, ``"A"`` conduction) weighted by ``coef``."""
        t = time.perf_counter()
        if constant and kind in self._matrices:
            return self._matrices[kind]
        forms = self.forms
        k = np.ascontiguousarray(coef) if np.ndim(coef) else np.full(self.dx.shape, coef)
        K = forms.mass(k) if kind == "M" else forms.laplace(k)
        extra = self._extra.get(kind)
        if extra is not None and extra.nnz:  # the contacts' interface terms
            K = forms.combine((1.0, K), (1.0, forms.extra(extra)))
        if constant:
            self._matrices[kind] = K
        self.clock.assemble += time.perf_counter() - t
        return K

    def electric(self, p: dict, x0=None) -> _Electric:
        """The electrical state for the properties ``p``."""
        constant = not self.dep["rho_e"]
        if constant and self._electric is not None:
            return self._electric
        sig = 1.0 / p["rho_e"]
        K = self.matrix("K", sig, constant)
        t = time.perf_counter()
        Kr, rhs = self._reduced if self._reduced is not None else self.electrodes.system(K, self.reduce_V)
        if constant:
            self._reduced = (Kr, rhs)
        result = self.esolve.solve(Kr, rhs, x0=x0)
        V, pots, curs = self.electrodes.solution(K, result.x)
        self.clock.electric += time.perf_counter() - t
        out = _Electric(V, pots, curs, sig, result)
        if constant:
            self._electric = out
        return out

    def source(self, state: _Electric) -> np.ndarray:
        """The Joule load ``q_i = int eta sigma |grad V|^2 phi_i`` of an electrical state."""
        constant = not self.dep["rho_e"]
        if constant and self._q is not None:  # the one electrical state of a constant rho_e
            return self._q
        t = time.perf_counter()
        k = self.eta * state.sigma * self.forms.grad_squared(state.V)
        q = self.forms.load(k)
        if self.layout is not None:  # the contacts' Joule heat, half to each side
            q = q + self.layout.contact_load(state.V, self.eta)[0]
        self.clock.assemble += time.perf_counter() - t
        if constant:
            self._q = q
        return q

    def stiffness(self, p: dict):
        """Conduction + convection, ``A(T) + R``."""
        if self.dep["lam"] or self._S is None:
            self._S = self.forms.combine((1.0, self.matrix("A", p["lam"], not self.dep["lam"])), (1.0, self._R))
        return self._S

    def heat_system(self, S, M=None, dt=None):
        """The left-hand matrix, its reduction to the unknowns and ``P^T L u0``, kept while the matrices do not
        change."""
        of = self._L_of
        if of is not None and of[0] is S and of[1] is M:
            return self._L
        L = S if M is None else self.forms.combine((1.0 / dt, M), (self.theta, S))
        Pf = self.Pf
        L_r = self.reduce_T(L) if self.reduce_T is not None else (Pf.T @ L @ Pf).tocsr()
        self._L_of, self._L = (S, M), (L, L_r, Pf.T @ (L @ self.bc.u0))
        return self._L

    def heat_solve(self, L_r, Lu0, rhs: np.ndarray, x0: np.ndarray) -> np.ndarray:
        """The rise that solves the heat system for ``rhs`` (held values in place)."""
        t = time.perf_counter()
        u_new = self.bc.u0 + self.Pf @ self.hsolve.solve(L_r, self.Pf.T @ rhs - Lu0, x0=x0).x
        self.clock.heat += time.perf_counter() - t
        return u_new

    def tolerance(self, u_new: np.ndarray, u_ref: np.ndarray) -> float:
        """The Picard stopping tolerance [K] (module docstring)."""
        return self.coupling.coupling_rtol * max(float(np.abs(u_new - u_ref).max()), 1e-12) \
            + 10 * self.rtol * float(np.abs(u_new).max())

    def picard_step(self, u: np.ndarray, u_k: np.ndarray, t_new: float, dt: float, x_el: np.ndarray):
        """One time step from the rise ``u``, Picard from ``u_k``: ``(u_new, iterations, q, M, S, L, x_el)``,
        the matrices those of the accepted iterate; raises _Runaway or CouplingError."""
        theta, dep, bc = self.theta, self.dep, self.bc
        k = 0
        corrections = []  # max|u^{k+1} - u^k| of this step's iterates
        while True:
            k += 1
            p_k = self.props(u + theta * (u_k - u))
            st_k = self.electric(p_k, x0=x_el)
            x_el = st_k.solve.x
            q = self.source(st_k)
            M = self.matrix("M", p_k["rho_c"] * p_k["c"], not (dep["rho_c"] or dep["c"]))
            S = self.stiffness(p_k)
            L, L_r, Lu0 = self.heat_system(S, M, dt)
            rhs = (M @ u) / dt - (1.0 - theta) * (S @ u) + q + bc.b
            u_new = self.heat_solve(L_r, Lu0, rhs, self.free(u_k))
            T_hi = self.T0 + float(u_new.max()) if np.all(np.isfinite(u_new)) else math.inf
            if not math.isfinite(T_hi):
                raise CouplingError(f"solve_coupled: a Picard iterate is not finite at t = {t_new:.6g} s "
                                    f"(maximum temperature of the iterate before {p_k['T_max']:.6g} K): reduce dt_s "
                                    f"(now {dt:.6g} s)", t_new, p_k["T_max"])
            delta, tol = float(np.abs(u_new - u_k).max()), self.tolerance(u_new, u)
            corrections.append(delta)
            if not self.coupled or delta <= tol or contracted_within(corrections, tol):
                return u_new, k, q, M, S, L, x_el
            if k >= self.coupling.max_picard:
                raise CouplingError(f"solve_coupled: the Picard iterations did not converge in "
                                    f"{self.coupling.max_picard} iterations at t = {t_new:.6g} s (maximum "
                                    f"temperature {T_hi:.6g} K, last change {delta:.3g} K > {tol:.3g} K): reduce "
                                    f"dt_s (now {dt:.6g} s)", t_new, T_hi)
            u_k = u_new

    def initial_state(self, u: np.ndarray, held_T: list) -> tuple[dict, _Electric]:
        """The properties and the electrical state at the initial rise ``u``."""
        try:
            p = self.props(u)
        except _Runaway as r:
            raise OutOfRange(f"solve_coupled: the initial state (T0_K = {self.T0:g} K, held temperatures {held_T}) "
                             f"is outside a property's range: {r.reason}") from None
        return p, self.electric(p)

    def steady(self, held_T: list) -> tuple[np.ndarray, dict, _Electric]:
        """Picard on ``(A(T) + R) u = q(T) + b``: the steady rise, its properties and electrical state."""
        bc, e = self.bc, self.energies
        u = bc.u0.copy()
        p, state = self.initial_state(u, held_T)
        k = 0
        while True:
            k += 1
            q = self.source(state)
            S = self.stiffness(p)
            L, L_r, Lu0 = self.heat_system(S)
            rhs = q + bc.b
            u_new = self.heat_solve(L_r, Lu0, rhs, self.free(u))
            delta = float(np.abs(u_new - u).max())
            converged = not self.coupled or delta <= self.tolerance(u_new, bc.u0)
            try:
                p_new = self.props(u_new)
            except _Runaway as r:
                raise ThermalRunaway(math.inf, r.T_K, r.reason + " (a steady Picard iterate: there may be no "
                                     "steady state; solve the transient with t_end_s, dt_s)") from None
            if converged or k >= self.coupling.max_picard:
                break
            u, p = u_new, p_new
            state = self.electric(p, x0=state.solve.x)
        if not converged:
            raise CouplingError(f"solve_coupled: the steady Picard iterations did not converge in "
                                f"{self.coupling.max_picard} iterations (maximum temperature {p_new['T_max']:.6g} K, "
                                f"last change {delta:.3g} K): the coupling may be too strong for a steady iteration "
                                "(or there is no steady state); solve the transient (t_end_s, dt_s)", math.inf,
                                p_new["T_max"])
        r = L @ u_new - rhs
        e.convected = float((bc.R @ u_new).sum() - bc.b.sum())
        e.held_out = -float(r[bc.D].sum())
        e.joule = float(q.sum())
        u, p = u_new, p_new
        state = self.electric(p, x0=state.solve.x)
        self.history.record(math.nan, u, p, state)
        self.history.iterations.append(k)
        return u, p, state

    def transient(self, steps: tuple[float, float, int], held_T: list) -> tuple[np.ndarray, dict, _Electric]:
        """The theta scheme over ``steps``: the rise at the last good step, its properties and electrical
        state; a runaway raises, or (``on_runaway="stop"``) ends the run with ``self.runaway`` set."""
        theta, bc, e, D = self.theta, self.bc, self.energies, self.bc.D
        ones = np.ones(self.basis.N)
        t_end, dt, nsteps = steps
        u = bc.u0.copy()
        p, state = self.initial_state(u, held_T)
        self.history.record(0.0, u, p, state)
        u_prev = x_prev = None
        for n in range(nsteps):
            t_new = t_end if n == nsteps - 1 else (n + 1) * dt
            u_k = u.copy() if u_prev is None else 2 * u - u_prev
            u_k[D] = bc.u0[D]
            # the electrical unknowns extrapolated as the rise is (to T* of the first iterate): CG's start
            x_el = state.solve.x if x_prev is None else state.solve.x + theta * (state.solve.x - x_prev)
            accepted = False
            try:
                u_new, k, q, M, S, L, x_el = self.picard_step(u, u_k, t_new, dt, x_el)
                accepted = True
                p_new = self.props(u_new)
                state_new = self.electric(p_new, x0=x_el)
            except _Runaway as r:
                where = "" if accepted else (f" (in a Picard iterate of the step from t = {t_new - dt:.6g} s; if "
                                             "the temperature was far below, dt_s may be too large)")
                if self.coupling.on_runaway == "raise":
                    raise ThermalRunaway(t_new, r.T_K, r.reason + where) from None
                self.runaway = {"t_s": t_new, "T_K": r.T_K, "reason": r.reason + where}
                break
            # the energies of the accepted iterate (its matrices)
            r_D = (L[D] @ u_new) - (M[D] @ u) / dt + (1.0 - theta) * (S[D] @ u) - q[D] - bc.b[D]
            e.joule += dt * float(q.sum())
            e.stored += float(ones @ (M @ (u_new - u)))
            e.held_out -= dt * float(r_D.sum())
            if bc.R.nnz:
                e.convected += dt * (float((bc.R @ (theta * u_new + (1.0 - theta) * u)).sum()) - float(bc.b.sum()))
            self.history.iterations.append(k)
            x_prev = state.solve.x
            u_prev, u, p, state = u, u_new, p_new, state_new
            self.history.record(t_new, u, p, state)
        return u, p, state

    def conduction_result(self, p: dict, state: _Electric) -> ConductionResult:
        """The electrical state at the final temperature as a :class:`ConductionResult`."""
        dx, layout, bodies = self.dx, self.layout, self.bodies
        rho = p["rho_e"]
        rho_mean = float(np.sum(rho * dx) / dx.sum()) if np.ndim(rho) else float(rho)
        extra = {}
        if layout is not None:
            extra = {"bodies": bodies, "layout": layout,
                     "contact_power_W": {k: (itf.squared(state.V) / bodies.contact(*k).r_c_ohm_m2
                                             if bodies.contact(*k).r_c_ohm_m2 > 0 else 0.0)
                                         for k, itf in layout.interfaces.items()},
                     "interface_area_m2": {k: itf.area_m2 for k, itf in layout.interfaces.items()}}
        sig = state.sigma
        return ConductionResult(self.fem, self.basis, rho_mean, state.potentials, state.V, state.currents,
                                state.solve, {}, tuple(self.driven),
                                sigma_qp=np.ascontiguousarray(sig) if np.ndim(sig) else None, **extra)

    def result(self, u: np.ndarray, p: dict, state: _Electric, steady: bool, timings: dict) -> CoupledResult:
        h, e = self.history, self.energies
        return CoupledResult(
            self.conduction_result(p, state), u, self.T0, np.array([] if steady else h.times), np.array(h.mean),
            np.array(h.T_max), {k: np.array([v[i] for v in h.probes]) for i, k in enumerate(h.names)},
            {k: np.array(v) for k, v in h.potentials.items()}, {k: np.array(v) for k, v in h.currents.items()},
            h.resistance(), e.joule, e.stored, e.held_out + e.convected, e.convected,
            np.array(h.iterations, dtype=int), self.runaway, steady,
            {"method": self.method, "electric_setups": self.esolve.setups, "heat_setups": self.hsolve.setups,
             "max_iterations": max(self.esolve.max_iterations, self.hsolve.max_iterations),
             "max_residual": max(self.esolve.max_residual, self.hsolve.max_residual)},
            {**timings, **self.clock.as_dict()})


#: the share of the Picard tolerance the estimated remaining error of an iterate must fall within
#: (:func:`contracted_within`; Hairer & Wanner's kappa, 0.03-0.1)
PICARD_SAFETY = 0.1


def contracted_within(corrections: list[float], tol: float) -> bool:
    """Whether Picard iterations whose corrections (max norm [K]) were ``corrections`` have an iterate within
    ``PICARD_SAFETY * tol`` of the fixed point: from three corrections on, with the contraction factor ``rho``
    the larger of the last two ratios (< 1/2, else no estimate), ``rho / (1 - rho) * corrections[-1]``."""
    if len(corrections) < 3 or not (corrections[-2] > 0 and corrections[-3] > 0):
        return False
    rho = max(corrections[-1] / corrections[-2], corrections[-2] / corrections[-3])
    return rho < 0.5 and rho / (1.0 - rho) * corrections[-1] <= PICARD_SAFETY * tol


def _reducer(forms: Forms, P) -> Reducer | None:
    """The :class:`Reducer` of ``P`` (None where ``P`` is not a 0/1 map with one entry a row at most)."""
    try:
        return Reducer(forms, P)
    except ValueError:
        return None


def _checked_material(material, bodies: Bodies | None):
    """The material, its properties required (each body's, with bodies)."""
    if bodies is not None:
        for b, m in bodies.materials.items():
            try:
                m.require("rho_e", "rho_c", "c", "lam", by="solve_coupled")
            except ValueError as exc:
                raise ValueError(f"solve_coupled: body {b!r}: {exc}") from None
        return material
    return as_material(material, "solve_coupled").require("rho_e", "rho_c", "c", "lam", by="solve_coupled")


def _checked_coupling(coupling: Coupling, T0: float) -> Coupling:
    """``coupling`` with the FEM's defaults filled in, checked (``max_K`` above ``T0`` [K])."""
    c = coupling.with_defaults(COUPLING_RTOL, MAX_PICARD)
    rtol = number(c.coupling_rtol, "coupling_rtol", "-", lo=0.0, hi=1.0, open_lo=True, open_hi=True)
    max_picard = number(c.max_picard, "max_picard", "-", lo=0, open_lo=True, integer=True)
    max_K = number(c.max_K, "max_K (above T0_K)", "K", lo=T0, open_lo=True)
    if c.on_runaway not in ON_RUNAWAY:
        raise ValueError(f"on_runaway must be 'raise' or 'stop', got {c.on_runaway!r}")
    return Coupling(rtol, max_picard, max_K, c.on_runaway)


def solve_coupled(mesh: str | Path | FemMesh, material: Material | Bodies, drive: Drive, *,
                  stepping: Stepping = STEADY, boundary: Boundary | None = None, coupling: Coupling | None = None,
                  order: int = 1, eta: float = 1.0, T0_K: float = ROOM_TEMPERATURE_K, probes: dict | None = None,
                  method: str = "auto", rtol: float = 1e-10) -> CoupledResult:
    """Coupled conduction and Joule heating with temperature-dependent properties (module docstring).

    Parameters
    ----------
    mesh
        A MSH file or a loaded :class:`FemMesh` [m].
    material
        A :class:`materials.Material` with ``rho_e``, ``rho_c``, ``c``, ``lam``, numbers or temperature laws; or
        a :class:`materials.Bodies` (each body a region of the mesh, each region a body; contacts with constant
        ``r_c``, ``h_c``: see the module docstring).
    drive
        A :class:`common.thermal.Drive`: electrodes as :func:`solve_conduction` takes them, ``potentials``
        ``{name: (surface(s), potential [V])}`` and current-driven equipotential electrodes ``currents``
        ``{name: (surface(s), total current [A])}``.
    stepping
        A :class:`common.thermal.Stepping`: end time and step [s] (> 0; the step is adjusted down to
        ``t_end / ceil(t_end / dt)``) and the scheme, ``"crank-nicolson"`` (the default) or
        ``"backward-euler"``; :data:`common.thermal.STEADY` (the default): the steady state.
    boundary
        A :class:`common.thermal.Boundary` (None: adiabatic): ``fixed`` ``{name: (surface(s), T [K])}`` held
        surfaces, ``convection`` ``{name: (surface(s), h [W/(m^2 K)], T_inf [K])}`` convective ones
        (``h >= 0``); not both on one surface; the rest adiabatic.
    coupling
        A :class:`common.thermal.Coupling` (None: the defaults): ``coupling_rtol`` the Picard stopping rule
        (module docstring), in (0, 1), default 1e-8; ``max_picard`` the iteration cap (then
        :class:`common.thermal.CouplingError`), default 50; ``max_K`` the temperature [K] taken as a runaway;
        ``on_runaway`` ``"raise"`` (:class:`common.thermal.ThermalRunaway`) or ``"stop"`` (the result up to the
        last good step, ``result.runaway`` set).
    order
        Lagrange degree, 1 or 2.
    eta, T0_K
        The Joule efficiency in [0, 1]; the initial (and reference) temperature [K].
    probes
        Name -> point ``(3,)`` [m] whose rise is recorded per time.
    method, rtol
        Linear solver (:data:`solvers.METHODS`) and its tolerance.
    """
    t_start = time.perf_counter()
    boundary, coupling = boundary or Boundary(), coupling or Coupling()
    fem = mesh if isinstance(mesh, FemMesh) else load_mesh(mesh)
    bodies = material if isinstance(material, Bodies) else None
    material = _checked_material(material, bodies)
    if order not in (1, 2) or isinstance(order, bool):
        raise ValueError(f"order must be 1 or 2, got {order!r}")
    spec, driven = electrode_drive(drive.potentials, drive.currents)
    theta = check_scheme(stepping.scheme)
    steps = time_steps(stepping.t_end_s, stepping.dt_s)
    eta = efficiency(eta)
    T0 = check_T0(T0_K)
    if method not in METHODS:
        raise ValueError(f"method must be one of {', '.join(METHODS)}, got {method!r}")
    rtol = number(rtol, "rtol", "-", lo=0.0, hi=1.0, open_lo=True, open_hi=True)
    coupling = _checked_coupling(coupling, T0)
    fixed = boundary.fixed
    held_T = [v for _, v in electrode_faces(fixed, "fixed").values()] if fixed else []
    if any(not 0.0 <= v <= coupling.max_K for v in held_T):
        raise ValueError(f"fixed: held temperatures must be absolute (>= 0 K) and <= max_K = {coupling.max_K:g} K, "
                         f"got {held_T}")
    solve = _CoupledSolve(fem, material, bodies, order, spec, driven, boundary, T0, eta, theta, coupling, method,
                          rtol, probes, steps is None)
    t1 = time.perf_counter()
    u, p, state = solve.steady(held_T) if steps is None else solve.transient(steps, held_T)
    t2 = time.perf_counter()
    return solve.result(u, p, state, steps is None, {"setup": t1 - t_start, "steps": t2 - t1})
