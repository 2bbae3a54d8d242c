"""Joule heating and heat conduction on a transport graph (paper section 2.3, eqs. 11-16).

Physics
-------
Branch power (eq. 11): ``P_ij = eta du_ij w_ij`` [W], ``du_ij = u_i - u_j``, ``w_ij`` the current from ``i``
to ``j``, so ``P_ij = eta du_ij^2 / R_ij >= 0``.  *Our sharing rule*: each branch's power is split half
and half between its two elements, ``q_i = 1/2 sum_j P_ij``.  Every watt lands on exactly one element, so
``sum_i q_i = sum_ij P_ij = eta u^T K u = eta sum_e V_e I_e`` (``eta V I`` for two electrodes) to round-off.
Elements of floating clusters (NaN potential, zero current) get no power.

Heat capacity (eq. 13) ``C_i = rho_c c V_i / f_vi`` [J/K] (``rho_c c graph.volume_m3``); conduction (eq. 16)
through each pair ``g_ij = lambda S_ij / l_ij`` [W/K] (``lam graph.shape_m``), assembled as the graph
Laplacian ``G``.  Eq. 16 is forward Euler applied to the network ODE

    C dT/dt = -G T + q,

with fixed-temperature elements (Dirichlet: held at their value, the heat they absorb is counted as leaving
through them) and every other boundary adiabatic.  The initial temperature of a fixed element is its fixed
value.  With ``conduction=False`` (the paper's joule-rod: a uniform field needs no conduction) the ODE is
``dT/dt = q / C``, integrated exactly in closed form, no step bound, no stepping.

Time schemes (theta method on the free elements, written for the increment ``dT = T^{k+1} - T^k``)

    (C/dt + theta G) dT = q - G T^k,     theta = 0 explicit, 1 backward Euler, 1/2 Crank-Nicolson.

The implicit matrix is factorised / preconditioned once per run (one :class:`~dem.solvers.LinearSolver`) and
reused for every step.  All schemes march the rise ``T - T0`` so that a 293 K offset costs no digits.
Energy balance: per step the free elements store ``dt sum_f r_f`` and the fixed ones pass on ``dt sum_d r_d``,
``r = q - G T^theta``; since ``1^T G = 0`` the two add to ``dt sum q`` exactly, so
``joule_J = stored_J + boundary_J`` to round-off (to the solver tolerance for iterative solvers).

Which temperature to hold against theory: the heat-capacity-weighted mean ``sum C T / sum C`` is exactly
``T0 + eta V I t / sum C`` (conduction or not); the arithmetic mean over elements is not.  Joule rod, 5000
elements seed 1, 1 V, eta = 1, 0.01 s: weighted rise 134.57 K, arithmetic 135.91 K with conduction and
144.44 K without; eq. 13 with f_v = 1 and the DEM current gives 136.48 K (``sum V_i / f_vi`` is 1.014 of
the rod's volume), ``t / (rho_e rho_c c) (V / l)^2`` gives 138.72 K (the DEM resistance is 1.6 % high).

Explicit step bounds
--------------------
Forward Euler on the free elements is stable iff ``dt <= dt_eigen = 2 / lambda_max(C^-1 G_ff)``.
``lambda_max`` comes from the symmetric form ``C^-1/2 G_ff C^-1/2`` (dense up to 100 free elements, else
Lanczos ``eigsh`` taken as Ritz value + residual norm, an upper estimate, capped by Gershgorin), so the
guard errs on the safe side.  Cheap bounds beside it:

- ``dt_gershgorin = 2 / max_i sum_j |(C^-1 G_ff)_ij|`` (Gershgorin discs), always ``<= dt_eigen``; without
  fixed elements it is ``min_i C_i / G_ii``.  (The ``min_i C_i / (2 G_ii)`` sometimes quoted is half of it:
  valid, needlessly strict; it bounds ``1 / lambda_max``, the step below which no mode flips sign.)
- ``dt_monotone = min_i C_i / G_ii``: up to it the explicit update matrix is entrywise non-negative, so with
  ``q >= 0`` and a uniform start equal to the fixed temperatures every temperature rises monotonically
  (discrete maximum principle).  Above it the scheme may wiggle, though it stays stable to ``dt_eigen``.
- ``dt_paper = l_min^2 / (2 alpha_th)`` (eq. 14), ``alpha_th = lam / (rho_c c)``, ``l_min`` the shortest
  centre distance.  It ignores the coordination, the transmission surfaces and the volume fractions.

On a uniform 1-D chain the three coincide (``h^2 / (2 alpha)``; tested).  On the paper's rod (r = 1 mm,
l = 5 mm, AISI 304L, adiabatic, ``python -m dem.thermal --n 2000 5000``; commit 0175359 + working tree
of 2026-12-13)::

    N     seed  l_min/rbar  dt_gershgorin  dt_eigen   dt_paper   gersh/eigen  paper/eigen
    2000  1     1.629       9.42e-04 s     1.75e-03 s 3.91e-03 s 0.539        2.23
    2000  2     1.545       9.55e-04 s     1.74e-03 s 3.51e-03 s 0.549        2.02
    2000  3     1.618       9.42e-04 s     1.71e-03 s 3.84e-03 s 0.552        2.25
    5000  1     1.631       5.11e-04 s     9.29e-04 s 2.12e-03 s 0.550        2.28
    5000  2     1.648       5.38e-04 s     9.74e-04 s 2.17e-03 s 0.552        2.23
    5000  3     1.653       4.82e-04 s     8.98e-04 s 2.18e-03 s 0.536        2.43

Gershgorin is a steady ~0.55 of the true limit; the paper's eq. 14 is 2.0-2.4 times *above* it, so an
explicit run at the paper's step diverges on these packings (each element has ~6.7 neighbours, not 2).
Lanczos costs 0.03-0.07 s at these sizes.

Numerical-stability study (:func:`stability_study`, 2000-element rod seed 1, both end faces held at
293.15 K, Joule source of 1 V, t_end = 3e4 dt_eigen = 52 s ~ 8 diffusion times L^2 / alpha; error = the
largest ``max_i |T_i - T_exact,i|`` over ~200 step times of the run / the final maximum rise, against the
modal exact-in-time solution of the same ODE; ``python -m dem.thermal --n 2000 --study``, 109 s)::

    scheme          dt/dt_eigen   steps  bounded  monotone     guard     error diverged@
    explicit                0.5   60000      yes       yes  accepted  2.64e-04         -
    explicit                0.9   33333      yes       yes  accepted  4.76e-04         -
    explicit               0.99   30303      yes        no  accepted  5.24e-04         -
    explicit               1.01   29703       NO        no   refused         -       721
    explicit                1.1   27273       NO        no   refused         -        79
    explicit                  2   15000       NO        no   refused         -        13
    backward-euler            1   30000      yes       yes  accepted  5.28e-04         -
    backward-euler           10    3000      yes       yes  accepted  5.21e-03         -
    backward-euler          100     300      yes       yes  accepted  4.80e-02         -
    backward-euler         1000      30      yes       yes  accepted  2.08e-01         -
    backward-euler        10000       3      yes       yes  accepted  3.53e-02         -
    crank-nicolson            1   30000      yes       yes  accepted  2.91e-07         -
    crank-nicolson           10    3000      yes       yes  accepted  8.92e-05         -
    crank-nicolson          100     300      yes        no  accepted  1.59e-02         -
    crank-nicolson         1000      30      yes        no  accepted  2.16e-01         -
    crank-nicolson        10000       3      yes        no  accepted  8.65e-01         -

The bound is sharp: 0.99 dt_eigen is stable, 1.01 diverges (the top mode grows 1.02 per step; by step 721
the rise is 1000 times the exact one); the guard refuses exactly the divergent steps.  Backward Euler is
monotone at any step and first order; its error peaks at 1000x (1.7 s steps, as long as the transient); at
1e4x (17 s steps, beyond the diffusion time) only the near-steady state is sampled.  Crank-Nicolson is
second order at small steps but from 100x its stiff modes flip sign each step (amplification -> -1): it
oscillates and is 87 % off at 1e4x; prefer backward Euler for large steps.
"""

from __future__ import annotations

import math
import time
import warnings
from dataclasses import dataclass, field

import numpy as np
import scipy.linalg as sla
import scipy.sparse as sp
import scipy.sparse.linalg as spla

from .network import laplacian
from .solvers import LinearSolver

SCHEMES = {"explicit": 0.0, "backward-euler": 1.0, "crank-nicolson": 0.5}
DENSE_EIGEN_MAX = 100  # free elements up to which lambda_max is computed densely (exact)


class StabilityError(ValueError):
    """An explicit step above the stability bound, or a temperature that became non-finite."""


def _positive(name: str, value, unit: str) -> float:
    if isinstance(value, bool) or not isinstance(value, (int, float, np.integer, np.floating)) \
            or not np.isfinite(value) or value <= 0:
        raise ValueError(f"{name} must be a finite number > 0 [{unit}], got {value!r}")
    return float(value)


def _float_array(value, name: str) -> np.ndarray:
    try:
        return np.asarray(value, dtype=float)
    except (TypeError, ValueError):
        raise ValueError(f"{name} must be numeric, got {type(value).__name__} {value!r:.60}") from None


def _flag(value, name: str) -> bool:
    if not isinstance(value, (bool, np.bool_)):
        raise ValueError(f"{name} must be True or False, got {value!r}")
    return bool(value)


def _eta(eta) -> float:
    if isinstance(eta, bool) or not isinstance(eta, (int, float, np.integer, np.floating)) \
            or not (0.0 <= eta <= 1.0):
        raise ValueError(f"eta (share of electrical power released as heat) must be in [0, 1], got {eta!r}")
    return float(eta)


@dataclass(frozen=True)
class Material:
    """Thermal properties: density ``rho_c`` [kg/m^3], specific heat ``c`` [J/(kg K)], conductivity ``lam``
    [W/(m K)]; each finite and > 0."""

    rho_c: float
    c: float
    lam: float

    def __post_init__(self):
        object.__setattr__(self, "rho_c", _positive("rho_c (density)", self.rho_c, "kg/m^3"))
        object.__setattr__(self, "c", _positive("c (specific heat)", self.c, "J/(kg K)"))
        object.__setattr__(self, "lam", _positive("lam (thermal conductivity)", self.lam, "W/(m K)"))

    @property
    def diffusivity(self) -> float:
        """``alpha_th = lam / (rho_c c)`` [m^2/s]."""
        return self.lam / (self.rho_c * self.c)


#: AISI 304L, the paper's table II
AISI_304L = Material(rho_c=7900.0, c=500.0, lam=15.0)


# -- sources, capacities, conductances (pure functions) ------------------------------------------------------
def branch_power(graph, solution, eta: float = 1.0) -> np.ndarray:
    """Eq. 11: power released in each branch, ``P_ij = eta (u_i - u_j) w_ij`` [W], shape ``(m,)``, >= 0.

    Parameters
    ----------
    graph : :class:`~dem.surfaces.TransportGraph` the network was solved on.
    solution : :class:`~dem.network.NetworkSolution`; branches touching a floating element carry no power.
    eta : share of the electrical power released as heat, in [0, 1].
    """
    eta = _eta(eta)
    u = np.asarray(solution.potential_V, dtype=float)
    w = np.asarray(solution.branch_current_A, dtype=float)
    pairs = np.asarray(graph.pairs)
    if u.shape != (graph.n,) or w.shape != (len(pairs),):
        raise ValueError(f"the network solution ({u.shape[0]} elements, {w.shape[0]} branches) does not "
                         f"belong to this graph ({graph.n} elements, {len(pairs)} pairs)")
    du = u[pairs[:, 0]] - u[pairs[:, 1]] if len(pairs) else np.zeros(0)
    live = np.isfinite(du)
    return np.where(live, eta * np.where(live, du, 0.0) * w, 0.0)


def element_sources(graph, power_W) -> np.ndarray:
    """Element heat sources [W], shape ``(n,)``: each branch's power shared half and half by its two elements.

    ``sum(element_sources) == sum(power_W)`` to round-off, for any graph.
    """
    p = np.asarray(power_W, dtype=float)
    pairs = np.asarray(graph.pairs)
    if p.shape != (len(pairs),) or not np.all(np.isfinite(p)):
        raise ValueError(f"power_W must be a finite array of shape ({len(pairs)},)")
    if not len(pairs):
        return np.zeros(graph.n)
    return 0.5 * (np.bincount(pairs[:, 0], p, graph.n) + np.bincount(pairs[:, 1], p, graph.n))


def joule_sources(graph, solution, eta: float = 1.0) -> np.ndarray:
    """Element Joule sources [W] from a network solution: :func:`element_sources` of :func:`branch_power`,
    plus, with face electrodes, the power of each face branch (element to face), all of it to its element
    (the half-cell between the centre and the face is the element's own)."""
    q = element_sources(graph, branch_power(graph, solution, eta))
    face = getattr(solution, "face_power_W", None)
    if face is not None:
        q = q + _eta(eta) * np.asarray(face, dtype=float)
    return q


def heat_capacity(graph, material: Material) -> np.ndarray:
    """Eq. 13: ``C_i = rho_c c V_i / f_vi`` [J/K] = ``rho_c c graph.volume_m3``."""
    v = np.asarray(graph.volume_m3, dtype=float)
    if not np.all(np.isfinite(v)) or np.any(v <= 0):
        raise ValueError("element volumes V_i / f_vi must be finite and positive [m^3]")
    return material.rho_c * material.c * v


def conductance_matrix(graph, lam: float) -> sp.csr_matrix:
    """Eq. 16: the Laplacian ``G`` [W/K] of the pair conductances ``lam S_ij / l_ij``."""
    lam = _positive("lam (thermal conductivity)", lam, "W/(m K)")
    s = np.asarray(graph.shape_m, dtype=float)
    if len(s) and (not np.all(np.isfinite(s)) or np.any(s <= 0)):
        raise ValueError("branch geometric factors S_ij / l_ij must be finite and positive [m]")
    return laplacian(graph.n, graph.pairs, lam * s)


# -- the assembled ODE ---------------------------------------------------------------------------------------
@dataclass(frozen=True)
class ThermalSystem:
    """``C dT/dt = -G T + q`` with Dirichlet elements: everything a time integrator needs.

    C : (n,) heat capacities [J/K].  G : (n, n) conductance Laplacian [W/K] (all zero without conduction).
    q : (n,) heat sources [W].  fixed : (k,) indices held at ``fixed_T`` (k,) [K].
    """

    C: np.ndarray
    G: sp.csr_matrix
    q: np.ndarray
    fixed: np.ndarray
    fixed_T: np.ndarray
    conduction: bool

    @property
    def n(self) -> int:
        return len(self.C)

    @property
    def free(self) -> np.ndarray:
        mask = np.ones(self.n, dtype=bool)
        mask[self.fixed] = False
        return mask


def _fixed_sets(n: int, fixed) -> tuple[np.ndarray, np.ndarray]:
    """``{name: (indices or boolean mask, kelvin)}`` -> (indices, temperatures), checked."""
    if not fixed:
        return np.zeros(0, dtype=np.int64), np.zeros(0)
    if not isinstance(fixed, dict):
        raise ValueError("fixed must be a dict {name: (element indices or boolean mask, temperature in K)}")
    owner = np.full(n, -1)
    idx_all, t_all = [], []
    for k, (name, spec) in enumerate(fixed.items()):
        try:
            idx, value = spec
        except (TypeError, ValueError):
            raise ValueError(f"fixed[{name!r}] must be (indices, temperature in K)") from None
        idx = np.asarray(idx)
        if idx.dtype == bool:
            if idx.shape != (n,):
                raise ValueError(f"fixed[{name!r}]: a boolean mask must have shape ({n},)")
            idx = np.nonzero(idx)[0]
        idx = idx.reshape(-1)
        if idx.size == 0:
            raise ValueError(f"fixed[{name!r}] selects no element")
        if not np.issubdtype(idx.dtype, np.integer) or idx.min() < 0 or idx.max() >= n:
            raise ValueError(f"fixed[{name!r}]: indices must be integers in [0, {n})")
        if isinstance(value, bool) or not isinstance(value, (int, float, np.integer, np.floating)) \
                or not np.isfinite(value):
            raise ValueError(f"fixed[{name!r}]: temperature must be finite [K], got {value!r}")
        if np.any(owner[idx] >= 0) or len(np.unique(idx)) != len(idx):
            raise ValueError(f"fixed[{name!r}] repeats an element or shares one with another set")
        owner[idx] = k
        idx_all.append(idx.astype(np.int64))
        t_all.append(np.full(idx.size, float(value)))
    return np.concatenate(idx_all), np.concatenate(t_all)


def thermal_system(graph, material: Material, q_W, *, fixed=None, conduction: bool = True) -> ThermalSystem:
    """Assemble ``C``, ``G`` (eqs. 13, 16) and check the sources ``q_W`` (n,) [W] and the fixed sets."""
    if not isinstance(material, Material):
        raise ValueError("material must be a dem.thermal.Material(rho_c, c, lam)")
    conduction = _flag(conduction, "conduction")
    q = _float_array(q_W, "heat sources q_W")
    if q.shape != (graph.n,) or not np.all(np.isfinite(q)):
        raise ValueError(f"heat sources must be a finite array of shape ({graph.n},) [W]")
    C = heat_capacity(graph, material)
    G = conductance_matrix(graph, material.lam) if conduction else sp.csr_matrix((graph.n, graph.n))
    idx, temps = _fixed_sets(graph.n, fixed)
    return ThermalSystem(C, G, q.copy(), idx, temps, bool(conduction))


# -- explicit step bounds ------------------------------------------------------------------------------------
@dataclass(frozen=True)
class StepBounds:
    """Explicit (forward Euler) step bounds [s] of a :class:`ThermalSystem` (``inf`` without conduction).

    dt_eigen : ``2 / lambda_max(C^-1 G_ff)``, the stability limit (the guard uses it).
    dt_gershgorin : ``2 / max_i sum_j |(C^-1 G_ff)_ij|``, <= dt_eigen.
    dt_monotone : ``min_i C_i / G_ii``, the positivity (monotone-in-time) limit.
    dt_paper : ``l_min^2 / (2 alpha_th)`` (eq. 14), NaN when ``l_min`` was not given.
    lambda_max : the upper estimate of ``lambda_max`` used [1/s]; eigen_method: "dense", "lanczos",
    "gershgorin" (Lanczos failed: fell back) or "none" (no conduction).
    """

    dt_eigen: float
    dt_gershgorin: float
    dt_monotone: float
    dt_paper: float
    lambda_max: float
    eigen_method: str

    def as_dict(self) -> dict:
        return {k: getattr(self, k) for k in self.__dataclass_fields__}


def paper_step_bound(l_min: float, diffusivity: float) -> float:
    """Eq. 14: ``l_min^2 / (2 alpha_th)`` [s]."""
    return _positive("l_min", l_min, "m") ** 2 / (2.0 * _positive("diffusivity", diffusivity, "m^2/s"))


def _reduced(system: ThermalSystem):
    fi = np.nonzero(system.free)[0]
    return fi, system.G[fi][:, fi].tocsr(), system.C[fi]


def step_bounds(system: ThermalSystem, *, l_min: float | None = None, material: Material | None = None,
                seed: int = 0) -> StepBounds:
    """Explicit step bounds of ``system`` (see :class:`StepBounds`).

    ``l_min`` [m] and ``material`` give the paper's eq. 14 beside them; ``seed`` seeds Lanczos' start vector.
    """
    dt_paper = paper_step_bound(l_min, material.diffusivity) if (l_min is not None and material) else math.nan
    _, Gff, Cf = _reduced(system)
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


# -- time integration ----------------------------------------------------------------------------------------
@dataclass(frozen=True)
class ThermalResult:
    """Temperatures [K] and energies [J] at the recorded times.

    times (r,) [s]; mean_T, min_T, max_T (r,) over all elements (arithmetic); mean_T_weighted (r,) the
    heat-capacity-weighted mean ``sum C T / sum C``; probes (p,) indices and probe_T (r, p);
    snapshot_times (s,) and snapshots (s, n) full fields; T_final (n,).
    joule_J, stored_J, boundary_J (r,), cumulative: heat released (``t sum q``), heat stored in the free
    elements (``sum_f C_f (T_f - T0_f)``, from the state), heat passed on to the fixed elements;
    energy_error = max_r |joule - stored - boundary| / max |joule|.  dt: the step used
    (``t_end / ceil(t_end / dt)``, <= the requested one); substeps per step; bounds: :class:`StepBounds`;
    solver: implicit solver statistics.
    """

    times: np.ndarray
    mean_T: np.ndarray
    mean_T_weighted: np.ndarray
    min_T: np.ndarray
    max_T: np.ndarray
    probes: np.ndarray
    probe_T: np.ndarray
    snapshot_times: np.ndarray
    snapshots: np.ndarray
    T_final: np.ndarray
    joule_J: np.ndarray
    stored_J: np.ndarray
    boundary_J: np.ndarray
    energy_error: float
    scheme: str
    conduction: bool
    dt: float
    n_steps: int
    substeps: int
    bounds: StepBounds
    solver: dict = field(default_factory=dict)
    wall_s: float = 0.0


def _initial(system: ThermalSystem, T0) -> np.ndarray:
    T0 = _float_array(T0, "T0 (initial temperature [K])")
    if T0.ndim == 0:
        T0 = np.full(system.n, float(T0))
    if T0.shape != (system.n,) or not np.all(np.isfinite(T0)):
        raise ValueError(f"T0 must be a finite temperature [K], scalar or shape ({system.n},)")
    T0 = T0.copy()
    T0[system.fixed] = system.fixed_T
    return T0


class _Stepper:
    """One theta-scheme step of the rise ``D = T - T0`` (``D = 0`` on fixed elements), setup done once."""

    def __init__(self, system: ThermalSystem, T0: np.ndarray, dt: float, theta: float, method: str,
                 rtol: float):
        self.s, self.dt, self.theta = system, dt, theta
        self.fi = np.nonzero(system.free)[0]
        self.b = system.q - system.G @ T0  # rate at D = 0, all elements [W]
        self.solver = None
        if theta > 0 and system.conduction:
            Gff = system.G[self.fi][:, self.fi]
            K = sp.diags(system.C[self.fi] / dt) + theta * Gff
            self.solver = LinearSolver(K, method=method, rtol=rtol)
        self.iterations, self.max_residual, self.setup_s = 0, 0.0, getattr(self.solver, "setup_s", 0.0)
        self._last = None  # the previous increment: the iterative solvers' initial guess (increments vary slowly)

    def step(self, D: np.ndarray) -> tuple[np.ndarray, float]:
        """``D^{k+1}`` and the heat passed on to the fixed elements in this step, ``dt sum_d r_d`` [J]."""
        s, fi, dt = self.s, self.fi, self.dt
        r = self.b - s.G @ D
        dD = np.zeros_like(D)
        if self.solver is None:
            dD[fi] = dt * r[fi] / s.C[fi]
        else:
            res = self.solver.solve(r[fi], x0=None if self.solver.method == "direct" else self._last)
            self._last = res.x
            self.iterations += res.iterations
            self.max_residual = max(self.max_residual, res.residual)
            dD[fi] = res.x
            r = r - self.theta * (s.G @ dD)
        return D + dD, dt * float(np.sum(r[s.fixed]))


def _check_time(t_end, dt, record_every):
    if isinstance(t_end, bool) or not isinstance(t_end, (int, float, np.integer, np.floating)) \
            or not np.isfinite(t_end) or t_end < 0:
        raise ValueError(f"t_end must be a finite time >= 0 [s], got {t_end!r}")
    if dt is not None:
        _positive("dt (time step)", dt, "s")
    if isinstance(record_every, bool) or not isinstance(record_every, (int, np.integer)) or record_every < 1:
        raise ValueError(f"record_every must be an integer >= 1 (steps between records), "
                         f"got {record_every!r}")


def integrate(system: ThermalSystem, *, t_end: float, dt: float | None = None, scheme: str = "explicit",
              T0=293.15, record_every: int = 1, probes=None, snapshot_times=(),
              bounds: StepBounds | None = None, substep: bool = False, guard: bool = True,
              method: str = "direct", rtol: float = 1e-12) -> ThermalResult:
    """March ``C dT/dt = -G T + q`` from ``T0`` to ``t_end``; see :func:`simulate` for the parameters."""
    wall0 = time.perf_counter()
    _check_time(t_end, dt, record_every)
    substep, guard = _flag(substep, "substep"), _flag(guard, "guard")
    if scheme not in SCHEMES:
        raise ValueError(f"scheme must be one of {', '.join(SCHEMES)}, got {scheme!r}")
    T0 = _initial(system, T0)
    probes = np.zeros(0, dtype=np.int64) if probes is None else np.asarray(probes).reshape(-1)
    if probes.size and (not np.issubdtype(probes.dtype, np.integer) or probes.min() < 0
                        or probes.max() >= system.n):
        raise ValueError(f"probes must be element indices in [0, {system.n})")
    snapshot_times = np.asarray(snapshot_times, dtype=float).reshape(-1)
    if snapshot_times.size and (not np.all(np.isfinite(snapshot_times)) or snapshot_times.min() < 0
                                or snapshot_times.max() > t_end):
        raise ValueError(f"snapshot_times must lie in [0, t_end = {t_end}] s")
    bounds = bounds or step_bounds(system)
    fi = np.nonzero(system.free)[0]
    C_sum = float(system.C.sum())

    # the step actually taken: uniform, landing on t_end
    if not system.conduction:
        dt_req = t_end if dt is None else dt  # exact for any step: sampling only
    elif dt is None:
        if scheme != "explicit":
            raise ValueError(f"dt is required for scheme {scheme!r}")
        dt_req = bounds.dt_monotone
    else:
        dt_req = dt
    if t_end == 0:
        n_steps = 0
    elif not math.isfinite(dt_req):  # conduction on a graph without pairs: nothing limits the step
        n_steps = 1
    else:
        n_steps = math.ceil(t_end / dt_req - 1e-9)
    dt_used = t_end / n_steps if n_steps else (dt_req if math.isfinite(dt_req) else 0.0)
    substeps = 1
    if system.conduction and scheme == "explicit" and n_steps and dt_used > bounds.dt_eigen:
        if substep:
            substeps = math.ceil(dt_used / bounds.dt_monotone)
            warnings.warn(f"explicit step dt = {dt_used:.4g} s exceeds the stability bound dt_eigen = "
                          f"{bounds.dt_eigen:.4g} s: split into {substeps} substeps of "
                          f"{dt_used / substeps:.4g} s "
                          f"(<= dt_monotone = {bounds.dt_monotone:.4g} s)", RuntimeWarning, stacklevel=3)
        elif guard:
            raise StabilityError(f"explicit step dt = {dt_used:.4g} s exceeds the stability bound dt_eigen = "
                                 f"{bounds.dt_eigen:.4g} s (2 / lambda_max of C^-1 G; Gershgorin "
                                 f"{bounds.dt_gershgorin:.4g} s): use dt <= {bounds.dt_eigen:.4g} s, an "
                                 "implicit scheme, or substep=True")

    rec_steps = set(range(0, n_steps + 1, record_every)) | {n_steps}
    # snapshots: at the step nearest each requested time (exact times without conduction)
    snap_steps = {j: min(n_steps, math.floor(t / dt_used + 0.5)) if dt_used > 0 else 0
                  for j, t in enumerate(snapshot_times)}
    out = {k: [] for k in ("t", "mean", "wmean", "min", "max", "probe", "joule", "stored", "boundary")}
    snaps = [None] * len(snapshot_times)
    sumq, sumq_fixed = float(system.q.sum()), float(system.q[system.fixed].sum())

    def record(D, boundary, t):
        T = T0 + D
        out["t"].append(t)
        out["mean"].append(float(T.mean()))
        out["wmean"].append(float(system.C @ T) / C_sum)
        out["min"].append(float(T.min()))
        out["max"].append(float(T.max()))
        out["probe"].append(T[probes])
        out["joule"].append(sumq * t)
        out["stored"].append(float(system.C[fi] @ D[fi]))
        out["boundary"].append(boundary)

    info = {}
    if not system.conduction:  # dT/dt = q / C on free elements: exact at any time
        rate = np.zeros(system.n)
        rate[fi] = system.q[fi] / system.C[fi]
        for k in sorted(rec_steps):
            record(rate * (k * dt_used), sumq_fixed * k * dt_used, k * dt_used)
        snaps = [(float(t), T0 + rate * t) for t in snapshot_times]
        D = rate * t_end
    else:
        stepper = _Stepper(system, T0, dt_used / substeps, SCHEMES[scheme], method, rtol)
        D, boundary = np.zeros(system.n), 0.0
        for k in range(n_steps + 1):
            if k > 0:
                for _ in range(substeps):
                    D, db = stepper.step(D)
                    boundary += db
                if not np.all(np.isfinite(D)):
                    raise StabilityError(f"temperature became non-finite at step {k} "
                                         f"(t = {k * dt_used:.4g} s, dt = {dt_used:.4g} s, "
                                         f"dt_eigen = {bounds.dt_eigen:.4g} s)")
            if k in rec_steps:
                record(D, boundary, k * dt_used)
            for j, ks in snap_steps.items():
                if ks == k:
                    snaps[j] = (k * dt_used, T0 + D)
        if stepper.solver is not None:
            info = {"method": method, "rtol": rtol, "setup_s": stepper.setup_s,
                    "iterations": stepper.iterations, "max_residual": stepper.max_residual}
    a = {key: np.array(v) for key, v in out.items()}
    err = np.abs(a["joule"] - a["stored"] - a["boundary"])
    scale = max(float(np.max(np.abs(a["joule"]))), float(np.max(np.abs(a["stored"]))), 1e-300)
    return ThermalResult(
        times=a["t"], mean_T=a["mean"], mean_T_weighted=a["wmean"], min_T=a["min"], max_T=a["max"],
        probes=probes, probe_T=a["probe"].reshape(len(a["t"]), probes.size),
        snapshot_times=np.array([t for t, _ in snaps]),
        snapshots=np.array([T for _, T in snaps]).reshape(len(snaps), system.n),
        T_final=T0 + D, joule_J=a["joule"], stored_J=a["stored"], boundary_J=a["boundary"],
        energy_error=float(err.max() / scale), scheme=scheme if system.conduction else "exact",
        conduction=system.conduction, dt=float(dt_used), n_steps=int(n_steps), substeps=int(substeps),
        bounds=bounds, solver=info, wall_s=time.perf_counter() - wall0)


def simulate(graph, source, material: Material, *, t_end: float, dt: float | None = None,
             scheme: str = "explicit", eta: float = 1.0, conduction: bool = True, fixed=None, T0=293.15,
             record_every: int = 1, probes=None, snapshot_times=(), l_min: float | None = None,
             substep: bool = False, guard: bool = True, method: str = "direct",
             rtol: float = 1e-12) -> ThermalResult:
    """Joule heating (and conduction) of ``graph`` from ``T0`` over ``[0, t_end]``.

    Parameters
    ----------
    graph : :class:`~dem.surfaces.TransportGraph`.
    source : :class:`~dem.network.NetworkSolution` on ``graph`` (sources by :func:`joule_sources`), or an
        ``(n,)`` array of element heat sources [W]; either way multiplied by ``eta``.
    material : :class:`Material` (rho_c, c, lam).
    t_end : end time [s], >= 0.  dt : requested step [s], > 0; the step used is ``t_end / ceil(t_end / dt)``.
        ``None``: explicit takes ``dt_monotone``; without conduction a single exact step.
    scheme : ``"explicit"`` (forward Euler, eq. 16), ``"backward-euler"`` or ``"crank-nicolson"``.
    eta : share of electrical power released as heat, in [0, 1] (eq. 11).
    conduction : ``False`` integrates ``dT/dt = q / C`` exactly (no conduction, no step bound).
    fixed : ``{name: (indices or boolean mask, T [K])}`` fixed-temperature elements; the rest is adiabatic.
    T0 : initial temperature [K], scalar or (n,) (overridden on fixed elements).
    record_every : steps between records; probes : element indices whose history is kept;
        snapshot_times : times [s] at which the whole field is kept (nearest step).
    l_min : shortest centre distance [m], for the paper's bound (eq. 14) in ``bounds``.
    substep : split an explicit step above ``dt_eigen`` into substeps <= ``dt_monotone`` (with a warning)
        instead of refusing it.  guard : ``False`` lets an unstable explicit step run (studies only); a
        non-finite temperature still raises :class:`StabilityError`.
    method, rtol : linear solver of the implicit schemes (:mod:`dem.solvers`), set up once, reused each step.

    Raises
    ------
    ValueError on bad input (naming the parameter and its valid range); :class:`StabilityError` for an
    explicit step above the bound or a temperature that became non-finite.
    """
    if not isinstance(material, Material):
        raise ValueError("material must be a dem.thermal.Material(rho_c [kg/m^3], c [J/(kg K)], "
                         "lam [W/(m K)])")
    eta = _eta(eta)
    _check_time(t_end, dt, record_every)
    if hasattr(source, "potential_V"):
        q = joule_sources(graph, source, eta)
    else:
        q = eta * _float_array(source, "source (element heat sources [W] or a NetworkSolution)")
    system = thermal_system(graph, material, q, fixed=fixed, conduction=conduction)
    bounds = step_bounds(system, l_min=l_min, material=material)
    return integrate(system, t_end=t_end, dt=dt, scheme=scheme, T0=T0, record_every=record_every,
                     probes=probes, snapshot_times=snapshot_times, bounds=bounds, substep=substep,
                     guard=guard, method=method, rtol=rtol)


# -- exact-in-time reference and the stability study ---------------------------------------------------------
def _modal(system: ThermalSystem, T0: np.ndarray, max_free: int):
    """``t -> T(t) - T0`` (n,), exact, from the eigenpairs of ``A = C^-1/2 G_ff C^-1/2`` (dense)."""
    fi, Gff, Cf = _reduced(system)
    if len(fi) > max_free:
        raise ValueError(f"the modal solution is dense: {len(fi)} free elements > max_free = {max_free}")
    s = 1.0 / np.sqrt(Cf)
    lam, V = np.linalg.eigh((sp.diags(s) @ Gff @ sp.diags(s)).toarray())
    lam = np.clip(lam, 0.0, None)
    coef = V.T @ (s * (system.q - system.G @ T0)[fi])

    def rise(t: float) -> np.ndarray:
        lt = lam * t
        phi = np.where(lt < 1e-8, t * (1 - 0.5 * lt), -np.expm1(-lt) / np.where(lam > 0, lam, 1.0))
        out = np.zeros(system.n)
        out[fi] = s * (V @ (phi * coef))
        return out

    return rise


def exact_rise(system: ThermalSystem, T0, times, *, method: str = "expm", max_free: int = 6000) -> np.ndarray:
    """Exact-in-time solution of the network ODE, ``T(t) - T0`` at ``times`` [s], shape ``(len(times), n)``.

    ``method="expm"``: ``scipy.sparse.linalg.expm_multiply`` on the affine system augmented by one row
    (``y' = [[-C^-1 G_ff, C^-1 b], [0, 0]] y``, ``b = q - G T0``); sparse, any size, cost ~ ``lambda_max t``
    matrix-vector products.  ``method="modal"``: with ``A = C^-1/2 G_ff C^-1/2 = V diag(lam) V^T``,
    ``C^1/2 (T - T0)_f = V diag((1 - exp(-lam t)) / lam) V^T C^-1/2 b_f``; dense, up to ``max_free`` free
    elements, any horizon.
    """
    T0 = _initial(system, T0)
    times = np.atleast_1d(np.asarray(times, dtype=float))
    if not np.all(np.isfinite(times)) or np.any(times < 0):
        raise ValueError("times must be finite and >= 0 [s]")
    if method == "modal":
        rise = _modal(system, T0, max_free)
        return np.array([rise(t) for t in times]).reshape(len(times), system.n)
    if method != "expm":
        raise ValueError(f"method must be 'expm' or 'modal', got {method!r}")
    fi, Gff, Cf = _reduced(system)
    b = (system.q - system.G @ T0)[fi] / Cf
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


def stability_study(graph, source, material: Material, *, fixed=None, T0=293.15, eta: float = 1.0,
                    explicit_factors=(0.5, 0.9, 0.99, 1.01, 1.1, 2.0),
                    implicit_factors=(1, 10, 100, 1e3, 1e4),
                    t_end: float | None = None, method: str = "direct", blowup: float = 1e3,
                    samples: int = 200, max_free: int = 6000) -> list[dict]:
    """Explicit and implicit steps at multiples of ``dt_eigen``, against the exact-in-time solution.

    Every run goes to the same ``t_end`` (default ``3 max(implicit_factors) dt_eigen``) from ``T0``; the
    explicit ones run with the guard off.  One row per run: ``scheme, factor`` (dt / dt_eigen), ``dt_s``,
    ``steps``, ``bounded`` (finite and ``max |T - T0|`` never above ``blowup`` times the exact final rise;
    a run is stopped there), ``monotone`` (no element's temperature ever fell by more than 1e-9 of the rise:
    the exact solution rises monotonically when ``q >= 0`` and ``T0`` equals the fixed temperatures),
    ``guard`` ("accepted"/"refused": what :func:`simulate` does with that step), ``error`` (the largest
    ``max_i |T_i - T_exact,i| / max rise at t_end`` over ~``samples`` step times of the run, NaN if
    diverged), ``diverged_at_step``, ``wall_s``.  The reference is the modal exact-in-time solution of the
    same network ODE (dense: up to ``max_free`` free elements), so ``error`` is the time-discretisation
    error alone.
    """
    eta = _eta(eta)
    if hasattr(source, "potential_V"):
        q = joule_sources(graph, source, eta)
    else:
        q = eta * _float_array(source, "source (element heat sources [W] or a NetworkSolution)")
    system = thermal_system(graph, material, q, fixed=fixed, conduction=True)
    bounds = step_bounds(system)
    t_end = float(t_end if t_end is not None else 3 * max(implicit_factors) * bounds.dt_eigen)
    T0v = _initial(system, T0)
    rise = _modal(system, T0v, max_free)
    scale = float(np.max(np.abs(rise(t_end))))
    rows = []
    runs = [("explicit", f) for f in explicit_factors] + \
           [(s, f) for s in ("backward-euler", "crank-nicolson") for f in implicit_factors]
    for scheme, factor in runs:
        wall0 = time.perf_counter()
        n_steps = max(1, round(t_end / (factor * bounds.dt_eigen)))
        dt = t_end / n_steps
        stepper = _Stepper(system, T0v, dt, SCHEMES[scheme], method, 1e-12)
        D = np.zeros(system.n)
        monotone, diverged, error = True, None, 0.0
        stride = max(1, n_steps // samples)
        for k in range(1, n_steps + 1):
            D_new, _ = stepper.step(D)
            if not np.all(np.isfinite(D_new)) or np.max(np.abs(D_new)) > blowup * scale:
                diverged = k
                break
            if np.min(D_new - D) < -1e-9 * scale:
                monotone = False
            D = D_new
            if k % stride == 0 or k == n_steps:
                error = max(error, float(np.max(np.abs(D - rise(k * dt)))) / scale)
        accepted = scheme != "explicit" or dt <= bounds.dt_eigen
        rows.append({"scheme": scheme, "factor": float(factor), "dt_s": dt, "steps": n_steps,
                     "bounded": diverged is None, "monotone": monotone and diverged is None,
                     "guard": "accepted" if accepted else "refused",
                     "error": error if diverged is None else math.nan,
                     "diverged_at_step": diverged, "wall_s": time.perf_counter() - wall0})
    return rows


def format_table(rows: list[dict]) -> str:
    """The study's rows as a fixed-width text table."""
    head = f"{'scheme':<15} {'dt/dt_eigen':>11} {'steps':>7} {'bounded':>8} {'monotone':>9} {'guard':>9} " \
           f"{'error':>9} {'diverged@':>9}"
    lines = [head]
    for r in rows:
        err = "-" if math.isnan(r["error"]) else f"{r['error']:.2e}"
        div = "-" if r["diverged_at_step"] is None else str(r["diverged_at_step"])
        bounded, monotone = "yes" if r["bounded"] else "NO", "yes" if r["monotone"] else "no"
        lines.append(f"{r['scheme']:<15} {r['factor']:>11g} {r['steps']:>7d} {bounded:>8} {monotone:>9} "
                     f"{r['guard']:>9} {err:>9} {div:>9}")
    return "\n".join(lines)


def _rod(n: int, seed: int = 1):
    from . import Cylinder, build, on_face, pack, solve_network

    c = Cylinder((0, 0, 0), (0, 0, 1), 1e-3, 5e-3)
    d = pack(c, n=n, seed=seed).with_contacts()
    g = build(d)
    top, bottom = on_face(d, c, "top"), on_face(d, c, "bottom")
    sol = solve_network(g, 0.73e-6, {"top": (top, 1.0), "bottom": (bottom, 0.0)}, method="direct")
    return d, g, sol, top, bottom


def _main(argv=None) -> None:
    import argparse

    ap = argparse.ArgumentParser(description="dt bounds on the paper's rod; --study: the stability table")
    ap.add_argument("--n", type=int, nargs="+", default=[2000, 5000])
    ap.add_argument("--seed", type=int, default=1)
    ap.add_argument("--study", action="store_true")
    args = ap.parse_args(argv)
    print(f"{'N':>6} {'dt_gershgorin':>13} {'dt_monotone':>11} {'dt_eigen':>10} {'dt_paper':>10} "
          f"{'gersh/eigen':>11} {'paper/eigen':>11} {'eigen_s':>8}")
    for n in args.n:
        d, g, sol, top, bottom = _rod(n, args.seed)
        system = thermal_system(g, AISI_304L, joule_sources(g, sol))
        t0 = time.perf_counter()
        b = step_bounds(system, l_min=float(d.bond_length().min()), material=AISI_304L)
        te = time.perf_counter() - t0
        print(f"{d.n:>6} {b.dt_gershgorin:>13.3e} {b.dt_monotone:>11.3e} {b.dt_eigen:>10.3e} "
              f"{b.dt_paper:>10.3e} {b.dt_gershgorin / b.dt_eigen:>11.3f} "
              f"{b.dt_paper / b.dt_eigen:>11.3f} {te:>8.2f}")
        if args.study:
            fixed = {"top": (top, 293.15), "bottom": (bottom, 293.15)}
            rows = stability_study(g, sol, AISI_304L, fixed=fixed)
            print(format_table(rows))


if __name__ == "__main__":
    _main()
