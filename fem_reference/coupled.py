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
the linear extrapolation ``T^n + (T^n - T^{n-1})`` (first step: ``T^n``).  Stopping rule, in the rise:

    max|u^{k+1} - u^k| <= picard_rtol * max(max|u^{k+1} - u^n|, 1e-12 K) + 10 rtol max|u^{k+1}|,

the Picard correction small against the change the step makes, down to the noise of the linear solves
(``rtol`` their tolerance).  A constant-property material needs no iteration (one pass, exactly
:func:`solve_conduction` + :func:`solve_heat`).  Not converged within ``max_picard``: :class:`CouplingError`.
Steady (``t_end_s=None``): Picard on ``(A(T) + R) u = q(T) + b`` from ``u = 0`` (the held values on the held
surfaces), the same rule with ``u^n`` the start; it needs a held surface or a convective one with ``h > 0``.

Energy: ``joule_J = sum_n dt 1^T q(T*)``, ``stored_J = sum_n 1^T M(T*) (u^{n+1} - u^n)`` (the heat the scheme
itself stores), ``boundary_J`` = the reactions of the held DOFs plus the convected heat
``sum_n dt (1^T R u^{n+theta} - 1^T b)``; since ``A(T) 1 = 0`` they balance to the solver tolerance
(``energy_imbalance``), which checks the solve.  Steady: per second (W), ``stored_J = 0``.

Runaway: when the temperature (nodes or quadrature points, of a step or of a Picard iterate) exceeds
``max_K`` or leaves the range of a property's law (:class:`materials.OutOfRange`), ``on_runaway="raise"``
raises :class:`ThermalRunaway` (``t_s``, ``T_K``, ``reason``); ``"stop"`` returns the result up to the last good
step with ``result.runaway`` filled (a steady solve has no good state to return: it always raises).

Several bodies: ``material`` a :class:`materials.Bodies` (a material per region of the mesh, laws allowed,
evaluated per element through :meth:`materials.Bodies.per_element`) and its contacts with constant ``r_c`` and
``h_c``, as :func:`fem_reference.solve_conduction` and :func:`fem_reference.solve_heat` take them: the mesh split
along the imperfect joints, ``(1 / r_c) int [V][v] dA`` in the electrical matrix, ``h_c int [T][v] dA`` in the
thermal one, the copies tied where a field is continuous, and the contact heat ``eta [V]^2 / r_c`` (of the
electrical state at ``T*``) released half to each side.  The result's ``cond`` has the bodies (``jump_V``) and the
result ``jump_K``.

Linear solves: a sequence of matrices that drift slowly.  ``method="auto"`` (default): up to
:data:`solvers.DIRECT_MAX_UNKNOWNS` unknowns, a matrix is factorised and the factorisation is the
preconditioner of CG on the next matrices (a handful of iterations while the properties change little;
refactorised when CG needs more than 25); beyond, AMG-CG whose hierarchy is kept
(:meth:`solvers.LinearSolver.updated`) and rebuilt when the iterations grow.  ``"direct"`` factorises every
new matrix; an iterative method keeps its preconditioner as ``auto``'s AMG does.  A matrix that does not
change (a constant property) keeps its solver.
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
from skfem import Basis, BilinearForm, ElementTetP1, ElementTetP2, LinearForm
from skfem.helpers import dot, grad

from materials import Bodies, Material, OutOfRange, as_material
from solvers import DIRECT_MAX_UNKNOWNS, METHODS, LinearSolver, SolverError

from .bodies import BodyLayout, split_bodies
from .conduction import ConductionResult, Electrodes, drive, electrode_faces, resistance
from .heat import RiseField, check_eta, check_scheme, check_T0, thermal_boundary, time_steps
from .mesh import FemMesh, load_mesh, probe_matrix

#: CG iterations (on a matrix preconditioned by an earlier one's factorisation or hierarchy) beyond which the
#: next matrix is set up afresh
REUSE_ITERATIONS = 25


class CouplingError(RuntimeError):
    """The Picard iterations of a coupled step did not converge (``t_s``: the time [s] of the step's end, None
    when steady; ``T_K``: the maximum temperature of the last iterate [K])."""

    def __init__(self, message: str, t_s: float | None, T_K: float):
        super().__init__(message)
        self.t_s, self.T_K = t_s, T_K


class ThermalRunaway(RuntimeError):
    """The temperature exceeded ``max_K`` or left a property law's range: ``t_s`` the time [s] where it was
    found (None when steady), ``T_K`` the maximum temperature [K], ``reason`` what happened."""

    def __init__(self, t_s: float | None, T_K: float, reason: str):
        when = "in the steady solve" if t_s is None else f"at t = {t_s:.6g} s"
        super().__init__(f"thermal runaway {when}: maximum temperature {T_K:.6g} K; {reason}")
        self.t_s, self.T_K, self.reason = t_s, T_K, reason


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


class _Solves:
    """``K x = b`` for a sequence of SPD matrices that drift slowly (see the module docstring)."""

    def __init__(self, method: str, rtol: float):
        self.method, self.rtol = method, rtol
        self.base = None     # the solver whose factorisation / preconditioner is reused
        self.last = None     # (K, solver) of the last matrix
        self.setups, self.max_iterations, self.max_residual = 0, 0, 0.0

    def _fresh(self, K) -> LinearSolver:
        method = self.method
        if method == "auto":
            method = "direct" if K.shape[0] <= DIRECT_MAX_UNKNOWNS else "amg-cg"
        self.base = LinearSolver(K, method=method, rtol=self.rtol)
        self.setups += 1
        return self.base

    def _reused(self, K) -> LinearSolver | None:
        base = self.base
        if base is None or self.method == "direct" or base.K.shape != K.shape:
            return None
        # the earlier matrix's factorisation (or AMG hierarchy) as CG's preconditioner
        return base.preconditioned(K, rtol=self.rtol, maxiter=4 * REUSE_ITERATIONS)

    def solve(self, K, b, x0=None):
        if self.last is not None and self.last[0] is K:
            solver = self.last[1]
            result = solver.solve(b, x0=x0)
        else:
            solver = self._reused(K)
            result = None
            if solver is not None:
                try:
                    result = solver.solve(b, x0=x0)
                except SolverError:
                    result = None
                if result is not None and result.iterations > REUSE_ITERATIONS:
                    self.base = None  # drifted: the next matrix is set up afresh
            if result is None:
                solver = self._fresh(K)
                result = solver.solve(b, x0=x0)
            self.last = (K, solver)
        self.max_iterations = max(self.max_iterations, result.iterations)
        self.max_residual = max(self.max_residual, result.residual)
        return result


def _check_number(v, name: str, lo: float, hi: float, unit: str, integer: bool = False) -> float:
    ok = not isinstance(v, bool) and isinstance(v, (int, np.integer) if integer else (int, float, np.integer,
                                                                                          np.floating))
    if not ok or not math.isfinite(v) or not lo < v < hi:
        kind = "an integer" if integer else "a finite number"
        raise ValueError(f"{name} must be {kind} in ({lo:g}, {hi:g}){f' ({unit})' if unit else ''}, got {v!r}")
    return int(v) if integer else float(v)


def solve_coupled(mesh: str | Path | FemMesh, material: Material | Bodies, potentials: dict, *,
                  currents: dict | None = None,
                  order: int = 1, t_end_s: float | None = None, dt_s: float | None = None,
                  scheme: str = "crank-nicolson", eta: float = 1.0, T0_K: float = 293.15, fixed: dict | None = None,
                  convection: dict | None = None, probes: dict | None = None, method: str = "auto",
                  rtol: float = 1e-10, picard_rtol: float = 1e-8, max_picard: int = 50, max_K: float = 3000.0,
                  on_runaway: str = "raise") -> CoupledResult:
    """Coupled conduction and Joule heating with temperature-dependent properties (module docstring).

    Parameters
    ----------
    mesh
        A MSH file or a loaded :class:`FemMesh` [m].
    material
        A :class:`materials.Material` with ``rho_e``, ``rho_c``, ``c``, ``lam``, numbers or temperature laws; or
        a :class:`materials.Bodies` (each body a region of the mesh, each region a body; contacts with constant
        ``r_c``, ``h_c``: see the module docstring).
    potentials, currents
        Electrodes as :func:`solve_conduction` takes them: ``{name: (surface(s), potential [V])}`` and
        current-driven equipotential electrodes ``{name: (surface(s), total current [A])}``.
    order
        Lagrange degree, 1 or 2.
    t_end_s, dt_s
        End time and step [s] (> 0; the step is adjusted down to ``t_end / ceil(t_end / dt)``); both None:
        the steady state.
    scheme, eta, T0_K
        ``"crank-nicolson"`` or ``"backward-euler"``; the Joule efficiency in [0, 1]; the initial (and
        reference) temperature [K].
    fixed, convection
        ``{name: (surface(s), T [K])}`` held surfaces; ``{name: (surface(s), h [W/(m^2 K)], T_inf [K])}``
        convective ones (``h >= 0``); not both on one surface; the rest adiabatic.
    probes
        Name -> point ``(3,)`` [m] whose rise is recorded per time.
    method, rtol
        Linear solver (:data:`solvers.METHODS`) and its tolerance.
    picard_rtol, max_picard
        The Picard stopping rule (module docstring), in (0, 1), and the iteration cap (then
        :class:`CouplingError`).
    max_K, on_runaway
        The temperature [K] taken as a runaway; ``"raise"`` (:class:`ThermalRunaway`) or ``"stop"`` (the
        result up to the last good step, ``result.runaway`` set).
    """
    t_start = time.perf_counter()
    fem = mesh if isinstance(mesh, FemMesh) else load_mesh(mesh)
    bodies = material if isinstance(material, Bodies) else None
    if bodies is not None:
        for b, m in bodies.materials.items():
            try:
                m.require("rho_e", "rho_c", "c", "lam", by="solve_coupled")
            except ValueError as exc:
                raise ValueError(f"solve_coupled: body {b!r}: {exc}") from None
    else:
        material = as_material(material, "solve_coupled").require("rho_e", "rho_c", "c", "lam", by="solve_coupled")
    if order not in (1, 2) or isinstance(order, bool):
        raise ValueError(f"order must be 1 or 2, got {order!r}")
    spec, driven = drive(potentials, currents)
    theta = check_scheme(scheme)
    steps = time_steps(t_end_s, dt_s)
    eta = check_eta(eta)
    T0 = check_T0(T0_K)
    if method not in METHODS:
        raise ValueError(f"method must be one of {', '.join(METHODS)}, got {method!r}")
    rtol = _check_number(rtol, "rtol", 0.0, 1.0, "")
    picard_rtol = _check_number(picard_rtol, "picard_rtol", 0.0, 1.0, "")
    max_picard = _check_number(max_picard, "max_picard", 0, math.inf, "", integer=True)
    max_K = _check_number(max_K, "max_K", T0, math.inf, "K, above T0_K")
    if on_runaway not in ("raise", "stop"):
        raise ValueError(f"on_runaway must be 'raise' or 'stop', got {on_runaway!r}")
    held_T = [v for _, v in electrode_faces(fixed, "fixed").values()] if fixed else []
    if any(not 0.0 <= v <= max_K for v in held_T):
        raise ValueError(f"fixed: held temperatures must be absolute (>= 0 K) and <= max_K = {max_K:g} K, "
                         f"got {held_T}")

    layout = rep_V = rep_T = None
    if bodies is not None:
        bm = split_bodies(fem, bodies, "solve_coupled")
        fem = bm.fem
        material = bodies.per_element(bm.body)
    basis = Basis(fem.mesh, ElementTetP2() if order == 2 else ElementTetP1())
    dx = np.asarray(basis.dx)
    if getattr(material, "n", dx.shape[0]) != dx.shape[0]:
        raise ValueError(f"solve_coupled: a material per element must have one entry per tetrahedron "
                         f"({dx.shape[0]}), got {material.n}")
    C_V = C_T = None
    if bodies is not None:
        layout = BodyLayout(bm, basis)
        rep_V = layout.ties(lambda k: k.r_c_ohm_m2 == 0)
        rep_T = layout.ties(lambda k: math.isinf(k.h_c_W_m2K))
        C_V = layout.coupling(lambda k: 1.0 / k.r_c_ohm_m2 if k.r_c_ohm_m2 > 0 else 0.0)
        C_T = layout.coupling(lambda k: k.h_c_W_m2K)
    electrodes = Electrodes(fem, basis, spec, driven, rep_V)
    bc = thermal_boundary(fem, basis, fixed, convection, T0, rep_T)
    if steps is None and not bc.closed:
        raise ValueError("steady state (t_end_s=None) needs a held surface (fixed) or a convective one with "
                         "h > 0 (convection): with every surface adiabatic it has no solution")
    D = bc.D
    Pf = bc.free_map()
    counts = np.asarray(Pf.sum(axis=0)).ravel()

    def free(u):  # the unknowns of a nodal field (the mean over a tied group: all equal)
        return (Pf.T @ u) / counts

    names = list(probes or {})
    Pr = probe_matrix(basis, np.reshape([probes[k] for k in names], (-1, 3))).tocsr() if names else None
    w_vol = _weighted_load.assemble(basis, k=np.ones_like(dx))  # int phi_i: volume means
    volume = float(w_vol.sum())
    coupled = material.temperature_dependent
    dep = {n: material.depends(n) for n in ("rho_e", "rho_c", "c", "lam")}
    esolve, hsolve = _Solves(method, rtol), _Solves(method, rtol)
    clock = {"assemble": 0.0, "electric": 0.0, "heat": 0.0}
    cache: dict = {}

    def props(u: np.ndarray) -> dict:
        """Properties at the quadrature points for the rise ``u``; raises _Runaway."""
        T = T0 + u
        Tq = np.asarray(basis.interpolate(T))
        T_max = float(max(T.max(), Tq.max())) if np.all(np.isfinite(T)) else math.inf
        if not T_max <= max_K:
            raise _Runaway(T_max, f"the temperature exceeds max_K = {max_K:g} K")
        if min(T.min(), Tq.min()) < 0:
            raise _Runaway(T_max, f"the temperature falls below 0 K ({min(T.min(), Tq.min()):.6g} K)")
        try:
            p = {n: material.value(n, Tq) if dep[n] else material.constant(n, "solve_coupled")
                 for n in ("rho_e", "rho_c", "c", "lam")}
        except OutOfRange as exc:
            raise _Runaway(T_max, str(exc)) from None
        for n, v in p.items():  # one value per element (bodies): at each quadrature point
            if np.ndim(v) == 1:
                p[n] = np.broadcast_to(np.asarray(v)[:, None], dx.shape)
        p["T_max"] = T_max
        return p

    def matrix(kind, coef, constant: bool):
        t = time.perf_counter()
        if constant and kind in cache:
            return cache[kind]
        form = _weighted_mass if kind == "M" else _weighted_laplace
        k = np.ascontiguousarray(coef) if np.ndim(coef) else np.full(dx.shape, coef)
        K = form.assemble(basis, k=k).tocsr()
        extra = {"K": C_V, "A": C_T}.get(kind)
        if extra is not None and extra.nnz:  # the contacts' interface terms
            K = (K + extra).tocsr()
        if constant:
            cache[kind] = K
        clock["assemble"] += time.perf_counter() - t
        return K

    def electric(p, x0=None):
        """(V, potentials, currents, sigma at the qp, solve result) for the properties ``p``."""
        if not dep["rho_e"] and "electric" in cache:
            return cache["electric"]
        sig = 1.0 / p["rho_e"]
        K = matrix("K", sig, not dep["rho_e"])
        t = time.perf_counter()
        Kr, rhs = (cache["Kr"] if "Kr" in cache else electrodes.system(K))
        if not dep["rho_e"]:
            cache["Kr"] = (Kr, rhs)
        result = esolve.solve(Kr, rhs, x0=x0)
        V, pots, curs = electrodes.solution(K, result.x)
        clock["electric"] += time.perf_counter() - t
        out = (V, pots, curs, sig, result)
        if not dep["rho_e"]:
            cache["electric"] = out
        return out

    def source(p, state):
        """The Joule load ``q_i = int eta sigma |grad V|^2 phi_i`` of an electrical state."""
        if not dep["rho_e"] and "q" in cache:  # the one electrical state of a constant rho_e
            return cache["q"]
        V, sig = state[0], state[3]
        t = time.perf_counter()
        g = basis.interpolate(V).grad
        k = eta * sig * (g[0] ** 2 + g[1] ** 2 + g[2] ** 2)
        q = _weighted_load.assemble(basis, k=k)
        if layout is not None:  # the contacts' Joule heat, half to each side
            q = q + layout.contact_load(V, eta)[0]
        clock["assemble"] += time.perf_counter() - t
        if not dep["rho_e"]:
            cache["q"] = q
        return q

    def stiffness(p):
        """Conduction + convection, ``A(T) + R``."""
        if dep["lam"] or "S" not in cache:
            cache["S"] = (matrix("A", p["lam"], not dep["lam"]) + bc.R).tocsr()
        return cache["S"]

    def heat_system(S, M=None, dt=None):
        """The left-hand matrix, its reduction to the unknowns and ``P^T L u0``, kept while the matrices do not
        change."""
        of = cache.get("L_of")
        if of is not None and of[0] is S and of[1] is M:
            return cache["L"]
        L = (S if M is None else (M / dt + theta * S)).tocsr()
        cache["L_of"], cache["L"] = (S, M), (L, (Pf.T @ L @ Pf).tocsr(), Pf.T @ (L @ bc.u0))
        return cache["L"]

    def tolerance(u_new, u_ref):
        return picard_rtol * max(float(np.abs(u_new - u_ref).max()), 1e-12) + 10 * rtol * float(np.abs(u_new).max())

    def picard_step(u, u_k, t_new, dt, x_el):
        """One time step from the rise ``u``, Picard from ``u_k``: ``(u_new, iterations, q, M, S, L, x_el)``,
        the matrices those of the accepted iterate; raises _Runaway or CouplingError."""
        k = 0
        while True:
            k += 1
            p_k = props(u + theta * (u_k - u))
            st_k = electric(p_k, x0=x_el)
            x_el = st_k[4].x
            q = source(p_k, st_k)
            M = matrix("M", p_k["rho_c"] * p_k["c"], not (dep["rho_c"] or dep["c"]))
            S = stiffness(p_k)
            L, L_r, Lu0 = heat_system(S, M, dt)
            rhs = (M @ u) / dt - (1.0 - theta) * (S @ u) + q + bc.b
            t = time.perf_counter()
            u_new = bc.u0 + Pf @ hsolve.solve(L_r, Pf.T @ rhs - Lu0, x0=free(u_k)).x
            clock["heat"] += time.perf_counter() - t
            T_hi = T0 + float(u_new.max()) if np.all(np.isfinite(u_new)) else math.inf
            if not math.isfinite(T_hi):
                raise CouplingError(f"solve_coupled: a Picard iterate is not finite at t = {t_new:.6g} s "
                                    f"(maximum temperature of the iterate before {p_k['T_max']:.6g} K): reduce dt_s "
                                    f"(now {dt:.6g} s)", t_new, p_k["T_max"])
            delta, tol = float(np.abs(u_new - u_k).max()), tolerance(u_new, u)
            if not coupled or delta <= tol:
                return u_new, k, q, M, S, L, x_el
            if k >= max_picard:
                raise CouplingError(f"solve_coupled: the Picard iterations did not converge in {max_picard} "
                                    f"iterations at t = {t_new:.6g} s (maximum temperature {T_hi:.6g} K, last "
                                    f"change {delta:.3g} K > {tol:.3g} K): reduce dt_s (now {dt:.6g} s)",
                                    t_new, T_hi)
            u_k = u_new

    # the records
    times, mean, T_max_hist, probe_hist, its = [], [], [], [], []
    pot_hist = {e: [] for e in electrodes.dofs}
    cur_hist = {e: [] for e in electrodes.dofs}

    def record(t, u, p, state):
        times.append(t)
        mean.append(float(w_vol @ u) / volume)
        T_max_hist.append(p["T_max"])
        if names:
            probe_hist.append(Pr @ u)
        for e in electrodes.dofs:
            pot_hist[e].append(state[1][e])
            cur_hist[e].append(state[2][e])

    def initial_state(u):
        try:
            p = props(u)
        except _Runaway as r:
            raise OutOfRange(f"solve_coupled: the initial state (T0_K = {T0:g} K, held temperatures {held_T}) "
                             f"is outside a property's range: {r.reason}") from None
        return p, electric(p)

    t1 = time.perf_counter()
    runaway = None
    joule = stored = held_out = conv_out = 0.0
    ones = np.ones(basis.N)
    u = bc.u0.copy()

    if steps is None:
        p, state = initial_state(u)
        k = 0
        while True:
            k += 1
            q = source(p, state)
            S = stiffness(p)
            L, L_r, Lu0 = heat_system(S)
            rhs = q + bc.b
            t = time.perf_counter()
            u_new = bc.u0 + Pf @ hsolve.solve(L_r, Pf.T @ rhs - Lu0, x0=free(u)).x
            clock["heat"] += time.perf_counter() - t
            delta = float(np.abs(u_new - u).max())
            converged = not coupled or delta <= tolerance(u_new, bc.u0)
            try:
                p_new = props(u_new)
            except _Runaway as r:
                raise ThermalRunaway(None, r.T_K, r.reason + " (a steady Picard iterate: there may be no steady "
                                     "state; solve the transient with t_end_s, dt_s)") from None
            if converged or k >= max_picard:
                break
            u, p = u_new, p_new
            state = electric(p, x0=state[4].x)
        if not converged:
            raise CouplingError(f"solve_coupled: the steady Picard iterations did not converge in {max_picard} "
                                f"iterations (maximum temperature {p_new['T_max']:.6g} K, last change {delta:.3g} K): "
                                "the coupling may be too strong for a steady iteration (or there is no steady "
                                "state); solve the transient (t_end_s, dt_s)", None, p_new["T_max"])
        r = L @ u_new - rhs
        conv_out = float((bc.R @ u_new).sum() - bc.b.sum())
        held_out = -float(r[D].sum())
        joule = float(q.sum())
        u, p = u_new, p_new
        state = electric(p, x0=state[4].x)
        record(math.nan, u, p, state)
        its.append(k)
    else:
        t_end, dt, nsteps = steps
        p, state = initial_state(u)
        record(0.0, u, p, state)
        u_prev = None
        for n in range(nsteps):
            t_new = t_end if n == nsteps - 1 else (n + 1) * dt
            u_k = u.copy() if u_prev is None else 2 * u - u_prev
            u_k[D] = bc.u0[D]
            accepted = False
            try:
                u_new, k, q, M, S, L, x_el = picard_step(u, u_k, t_new, dt, state[4].x)
                accepted = True
                p_new = props(u_new)
                state_new = electric(p_new, x0=x_el)
            except _Runaway as r:
                where = "" if accepted else (f" (in a Picard iterate of the step from t = {t_new - dt:.6g} s; if "
                                             "the temperature was far below, dt_s may be too large)")
                if on_runaway == "raise":
                    raise ThermalRunaway(t_new, r.T_K, r.reason + where) from None
                runaway = {"t_s": t_new, "T_K": r.T_K, "reason": r.reason + where}
                break
            # the energies of the accepted iterate (its matrices)
            r_D = (L[D] @ u_new) - (M[D] @ u) / dt + (1.0 - theta) * (S[D] @ u) - q[D] - bc.b[D]
            joule += dt * float(q.sum())
            stored += float(ones @ (M @ (u_new - u)))
            held_out -= dt * float(r_D.sum())
            if bc.R.nnz:
                conv_out += dt * (float((bc.R @ (theta * u_new + (1.0 - theta) * u)).sum()) - float(bc.b.sum()))
            its.append(k)
            u_prev, u, p, state = u, u_new, p_new, state_new
            record(t_new, u, p, state)
    t2 = time.perf_counter()

    V, pots, curs, sig, result = state
    rho = p["rho_e"]
    rho_mean = float(np.sum(rho * dx) / dx.sum()) if np.ndim(rho) else float(rho)
    extra = {}
    if layout is not None:
        extra = {"bodies": bodies, "layout": layout,
                 "contact_power_W": {k: (itf.squared(V) / bodies.contact(*k).r_c_ohm_m2
                                         if bodies.contact(*k).r_c_ohm_m2 > 0 else 0.0)
                                     for k, itf in layout.interfaces.items()},
                 "interface_area_m2": {k: itf.area_m2 for k, itf in layout.interfaces.items()}}
    cond = ConductionResult(fem, basis, rho_mean, pots, V, curs, result, {}, tuple(driven),
                            sigma_qp=np.ascontiguousarray(sig) if np.ndim(sig) else None, **extra)
    resistance_hist = None
    if len({v[0] for v in pot_hist.values()}) == 2:
        resistance_hist = np.array([resistance({e: v[i] for e, v in pot_hist.items()},
                                               {e: v[i] for e, v in cur_hist.items()}) for i in range(len(times))])
    steady = steps is None
    return CoupledResult(
        cond, u, T0, np.array([] if steady else times), np.array(mean), np.array(T_max_hist),
        {k: np.array([h[i] for h in probe_hist]) for i, k in enumerate(names)},
        {e: np.array(v) for e, v in pot_hist.items()}, {e: np.array(v) for e, v in cur_hist.items()},
        resistance_hist, joule, stored, held_out + conv_out, conv_out, np.array(its, dtype=int), runaway, steady,
        {"method": method, "electric_setups": esolve.setups, "heat_setups": hsolve.setups,
         "max_iterations": max(esolve.max_iterations, hsolve.max_iterations),
         "max_residual": max(esolve.max_residual, hsolve.max_residual)},
        {"setup": t1 - t_start, "steps": t2 - t1, **clock})
