"""Time integration of the network heat equation: the theta scheme, its guard, and :func:`simulate`.

Eq. 16 of the paper is forward Euler applied to ``C dT/dt = -G T + q``.  With ``conduction=False`` (a uniform
field needs no conduction) the equation is ``dT/dt = q / C``, integrated exactly in closed form: no step
bound, no stepping.  Otherwise the theta method on the free elements, written for the increment
``dT = T^{k+1} - T^k``,

    (C/dt + theta G) dT = q - G T^k,     theta = 0 explicit, 1 backward Euler, 1/2 Crank-Nicolson.

The implicit matrix is factorised / preconditioned once per run (one :class:`solvers.LinearSolver`) and
reused for every step.  All schemes march the rise ``T - T0`` so that a 293 K offset costs no digits.  Energy
balance: per step the free elements store ``dt sum_f r_f`` and the fixed ones pass on ``dt sum_d r_d``,
``r = q - G T^theta``; since ``1^T G = 0`` the two add to ``dt sum q`` exactly, so
``joule_J = stored_J + boundary_J`` to round-off (to the solver tolerance for iterative solvers).

An explicit step above the stability limit ``dt_eigen`` (:mod:`.bounds`) is refused, or split into substeps
of at most ``dt_monotone`` on request (``substep=True``).

Which temperature to hold against theory: the heat-capacity-weighted mean ``sum C T / sum C`` is exactly
``T0 + eta V I t / sum C`` (conduction or not); the arithmetic mean over elements is not
(``reports/joule-rod/report.md`` compares both).
"""

from __future__ import annotations

import math
import time
import warnings
from dataclasses import dataclass, field

import numpy as np
import scipy.sparse as sp

from common.checks import efficiency, flag, float_array, positive
from common.thermal import DEFAULT_SCHEME, ROOM_TEMPERATURE_K, SCHEMES, StabilityError, scheme_theta
from materials import Material, as_material
from solvers import LinearSolver

from .bounds import StepBounds, step_bounds
from .joule import joule_sources
from .system import ThermalSystem, thermal_system


@dataclass(frozen=True)
class ThermalResult:
    """Temperatures [K] (absolute) and energies [J] at the recorded times.

    times_s (r,); mean_K, min_K, max_K (r,) over all elements (arithmetic); mean_weighted_K (r,) the
    heat-capacity-weighted mean ``sum C T / sum C``; probes (p,) indices and probe_K (r, p);
    snapshot_times_s (s,) and snapshots_K (s, n) full fields; temperature_K (n,) at the end; T0_K (n,) the
    initial temperature (the fixed ones on fixed elements); ``rise_K = temperature_K - T0_K``.
    joule_J, stored_J, boundary_J (r,), cumulative: heat released (``t sum q``), heat stored in the free
    elements (``sum_f C_f (T_f - T0_f)``, from the state), heat passed on to the fixed elements;
    energy_error = max_r |joule - stored - boundary| / max |joule|.  dt_s: the step used
    (``t_end / ceil(t_end / dt)``, <= the requested one); substeps per step; bounds: :class:`StepBounds`;
    solver: implicit solver statistics.
    """

    times_s: np.ndarray
    mean_K: np.ndarray
    mean_weighted_K: np.ndarray
    min_K: np.ndarray
    max_K: np.ndarray
    probes: np.ndarray
    probe_K: np.ndarray
    snapshot_times_s: np.ndarray
    snapshots_K: np.ndarray
    temperature_K: np.ndarray
    T0_K: np.ndarray
    joule_J: np.ndarray
    stored_J: np.ndarray
    boundary_J: np.ndarray
    energy_error: float
    scheme: str
    conduction: bool
    dt_s: float
    n_steps: int
    substeps: int
    bounds: StepBounds
    solver: dict = field(default_factory=dict)
    wall_s: float = 0.0
    #: coupled runs (:mod:`.coupled`): per record, ``t_s`` (the time of the network solve), the electrode
    #: potentials and currents (``electrode_potential_V@<name>``, ``electrode_current_A@<name>``), the resistance
    history: dict = field(default_factory=dict)
    #: coupled runs: network solves, fixed-point iterations, the largest accepted property change
    coupling: dict = field(default_factory=dict)
    #: None, or where the temperature ran away: ``{"t_s", "T_K", "reason"}`` (``on_runaway="stop"``)
    runaway: dict | None = None
    #: the steady state (one record at ``t = inf``; energies per second)
    steady: bool = False
    #: coupled runs: the network solution at the final temperature
    network: object = None

    @property
    def rise_K(self) -> np.ndarray:
        """(n,) the rise at the end, ``temperature_K - T0_K`` [K]."""
        return self.temperature_K - self.T0_K


def initial_temperature(system: ThermalSystem, T0_K) -> np.ndarray:
    """``T0_K`` (scalar or (n,), absolute, >= 0 K) as an (n,) array, the fixed temperatures on fixed
    elements."""
    T0 = float_array(T0_K, "T0_K (initial temperature [K])")
    if T0.ndim == 0:
        T0 = np.full(system.n, float(T0))
    if T0.shape != (system.n,) or not np.all(np.isfinite(T0)):
        raise ValueError(f"T0_K must be a finite temperature [K], scalar or shape ({system.n},)")
    if np.any(T0 < 0):
        raise ValueError(f"T0_K is an absolute temperature and must be >= 0 K, got {T0.min()!r} K")
    T0 = T0.copy()
    T0[system.fixed] = system.fixed_K
    return T0


class Stepper:
    """One theta-scheme step of the rise ``D = T - T0`` (``D = 0`` on fixed elements), its setup done once.

    system : the :class:`ThermalSystem`; T0 : (n,) initial temperature [K] (:func:`initial_temperature`);
    dt_s : the step [s]; theta : the scheme's (:data:`common.thermal.SCHEMES`); method, rtol : the implicit
    schemes' linear solver (:mod:`solvers`), set up here and reused for every step.
    """

    def __init__(self, system: ThermalSystem, T0: np.ndarray, dt_s: float, theta: float, method: str,
                 rtol: float):
        self.s, self.dt, self.theta = system, dt_s, theta
        self.fi = np.nonzero(system.free)[0]
        self.T0 = T0
        self.b = system.rate(T0)  # rate at D = 0, all elements [W]
        self.solver = None
        if theta > 0 and system.conduction:
            Gff = system.G[self.fi][:, self.fi]
            K = sp.diags(system.C[self.fi] / dt_s) + theta * Gff
            self.solver = LinearSolver(K, method=method, rtol=rtol)
        self.iterations, self.max_residual, self.setup_s = 0, 0.0, getattr(self.solver, "setup_s", 0.0)
        # the last two increments: the iterative solvers' initial guess extrapolates them linearly (increments
        # vary slowly; against the last one alone at 200 000 elements, jacobi-cg: 22.6 iterations a step instead
        # of 24.9 at rtol 1e-10, 4.7 instead of 6.5 at 1e-4)
        self._last = self._before = None
        # the heat balance needs the rate after the step at the fixed elements only: their rows of G (a full
        # product a step saved: a Jacobi-CG step at rtol 1e-5, 200 000 elements, 48 -> 40 ms; the same numbers)
        self._G_fixed = system.G[system.fixed]
        # the explicit step's capacities, infinite on the held elements (their increment dt r / inf = +-0: D + dD
        # keeps their D = 0 exactly, with no gather of the free elements nor scatter back; a third of a step's
        # time at 5000 elements)
        self._C_free = system.C[self.fi]
        self._C_held_inf = system.C.astype(float, copy=True)
        self._C_held_inf[system.fixed] = np.inf

    def step(self, D: np.ndarray) -> tuple[np.ndarray, float]:
        """``D^{k+1}`` and the heat that left in this step [J]: passed on to the fixed elements,
        ``dt sum_d r_d``, and through the held faces, ``dt sum_b g_b (T^theta_i - T_face)``."""
        s, fi, dt = self.s, self.fi, self.dt
        r = self.b - s.G @ D
        if self.solver is None and self.theta == 0:  # explicit: the same bits as below, fewer passes
            dD = dt * r / self._C_held_inf
            faces = s.face_heat_W(self.T0 + D) if len(s.face_i) else 0.0  # theta = 0: at the step's start
            return D + dD, dt * (float(np.sum(r[s.fixed])) + faces)
        dD = np.zeros_like(D)
        if self.solver is None:
            dD[fi] = dt * r[fi] / self._C_free
        else:
            x0 = None
            if self.solver.method != "direct" and self._last is not None:
                x0 = self._last if self._before is None else 2.0 * self._last - self._before
            res = self.solver.solve(r[fi], x0=x0)
            self._before, self._last = self._last, res.x
            self.iterations += res.iterations
            self.max_residual = max(self.max_residual, res.residual)
            dD[fi] = res.x
        r_fixed = r[s.fixed] if self.solver is None else r[s.fixed] - self.theta * (self._G_fixed @ dD)
        faces = s.face_heat_W(self.T0 + D + self.theta * dD) if len(s.face_i) else 0.0
        return D + dD, dt * (float(np.sum(r_fixed)) + faces)


def _check_time(t_end_s, dt_s, record_every):
    if isinstance(t_end_s, bool) or not isinstance(t_end_s, (int, float, np.integer, np.floating)) \
            or not np.isfinite(t_end_s) or t_end_s < 0:
        raise ValueError(f"t_end_s must be a finite time >= 0 [s], got {t_end_s!r}")
    if dt_s is not None:
        positive(dt_s, "dt_s (time step)", "s")
    if isinstance(record_every, bool) or not isinstance(record_every, (int, np.integer)) or record_every < 1:
        raise ValueError(f"record_every must be an integer >= 1 (steps between records), "
                         f"got {record_every!r}")


def _step_plan(system: ThermalSystem, t_end: float, dt: float | None, scheme: str, bounds: StepBounds,
               substep: bool, guard: bool) -> tuple[float, int, int]:
    """``(dt_used [s], n_steps, substeps)``: the uniform step that lands on ``t_end``, and the explicit
    scheme's substeps (or its refusal, :class:`StabilityError`) above the stability bound."""
    if not system.conduction:
        dt_req = t_end if dt is None else dt  # exact for any step: sampling only
    elif dt is None:
        if scheme != "explicit":
            raise ValueError(f"dt_s is required for scheme {scheme!r}")
        dt_req = bounds.dt_monotone_s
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
    if system.conduction and scheme == "explicit" and n_steps and dt_used > bounds.dt_eigen_s:
        if substep:
            substeps = math.ceil(dt_used / bounds.dt_monotone_s)
            warnings.warn(f"explicit step dt = {dt_used:.4g} s exceeds the stability bound dt_eigen = "
                          f"{bounds.dt_eigen_s:.4g} s: split into {substeps} substeps of "
                          f"{dt_used / substeps:.4g} s "
                          f"(<= dt_monotone = {bounds.dt_monotone_s:.4g} s)", RuntimeWarning, stacklevel=4)
        elif guard:
            raise StabilityError(f"explicit step dt = {dt_used:.4g} s exceeds the stability bound dt_eigen = "
                                 f"{bounds.dt_eigen_s:.4g} s (2 / lambda_max of C^-1 G; Gershgorin "
                                 f"{bounds.dt_gershgorin_s:.4g} s): use dt_s <= {bounds.dt_eigen_s:.4g} s, an "
                                 "implicit scheme, or substep=True")
    return dt_used, n_steps, substeps


def _check_probes(probes, n: int) -> np.ndarray:
    """``probes`` (element indices, or None) as an integer array."""
    probes = np.zeros(0, dtype=np.int64) if probes is None else np.asarray(probes).reshape(-1)
    if probes.size and (not np.issubdtype(probes.dtype, np.integer) or probes.min() < 0 or probes.max() >= n):
        raise ValueError(f"probes must be element indices in [0, {n})")
    return probes


class _History:
    """The recorded temperatures and energies of a run (:class:`ThermalResult`'s arrays)."""

    def __init__(self, system: ThermalSystem, T0: np.ndarray, probes: np.ndarray):
        self.system, self.T0, self.probes = system, T0, probes
        self.fi = np.nonzero(system.free)[0]
        self.C_sum = float(system.C.sum())
        self.sumq = float(system.q.sum())
        self.rows = {k: [] for k in ("t", "mean", "wmean", "min", "max", "probe", "joule", "stored", "boundary")}

    def record(self, D: np.ndarray, boundary: float, t: float) -> None:
        """The state ``T0 + D`` at ``t`` [s], the heat passed on so far ``boundary`` [J]."""
        system, fi, out = self.system, self.fi, self.rows
        T = self.T0 + D
        out["t"].append(t)
        out["mean"].append(float(T.mean()))
        out["wmean"].append(float(system.C @ T) / self.C_sum)
        out["min"].append(float(T.min()))
        out["max"].append(float(T.max()))
        out["probe"].append(T[self.probes])
        out["joule"].append(self.sumq * t)
        out["stored"].append(float(system.C[fi] @ D[fi]))
        out["boundary"].append(boundary)

    def arrays(self) -> tuple[dict, float]:
        """The records as arrays, and the energy error ``max |joule - stored - boundary| / max |joule|``."""
        a = {key: np.array(v) for key, v in self.rows.items()}
        err = np.abs(a["joule"] - a["stored"] - a["boundary"])
        scale = max(float(np.max(np.abs(a["joule"]))), float(np.max(np.abs(a["stored"]))), 1e-300)
        return a, float(err.max() / scale)


def _march(system: ThermalSystem, history: _History, plan, scheme: str, rec_steps: set, snap_steps: dict,
           snaps: list, bounds: StepBounds, method: str, rtol: float) -> tuple[np.ndarray, dict]:
    """March the theta scheme over the plan ``(dt_used, n_steps, substeps)``, recording as asked: the final
    rise and the implicit solver's statistics."""
    dt_used, n_steps, substeps = plan
    T0 = history.T0
    stepper = Stepper(system, T0, dt_used / substeps, SCHEMES[scheme], method, rtol)
    D, boundary = np.zeros(system.n), 0.0
    for k in range(n_steps + 1):
        if k > 0:
            for _ in range(substeps):
                D, db = stepper.step(D)
                boundary += db
            if not np.all(np.isfinite(D)):
                raise StabilityError(f"temperature became non-finite at step {k} "
                                     f"(t = {k * dt_used:.4g} s, dt = {dt_used:.4g} s, "
                                     f"dt_eigen = {bounds.dt_eigen_s:.4g} s)")
        if k in rec_steps:
            history.record(D, boundary, k * dt_used)
        for j, ks in snap_steps.items():
            if ks == k:
                snaps[j] = (k * dt_used, T0 + D)
    info = {}
    if stepper.solver is not None:
        info = {"method": method, "rtol": rtol, "setup_s": stepper.setup_s,
                "iterations": stepper.iterations, "max_residual": stepper.max_residual}
    return D, info


def integrate(system: ThermalSystem, *, t_end_s: float, dt_s: float | None = None, scheme: str = DEFAULT_SCHEME,
              T0_K=ROOM_TEMPERATURE_K, record_every: int = 1, probes=None, snapshot_times_s=(),
              bounds: StepBounds | None = None, substep: bool = False, guard: bool = True,
              method: str = "direct", rtol: float = 1e-12) -> ThermalResult:
    """March ``C dT/dt = -G T + q`` from ``T0_K`` to ``t_end_s``; see :func:`simulate` for the parameters."""
    wall0 = time.perf_counter()
    _check_time(t_end_s, dt_s, record_every)
    t_end = t_end_s
    substep, guard = flag(substep, "substep"), flag(guard, "guard")
    scheme_theta(scheme)
    T0 = initial_temperature(system, T0_K)
    probes = _check_probes(probes, system.n)
    snapshot_times = np.asarray(snapshot_times_s, dtype=float).reshape(-1)
    if snapshot_times.size and (not np.all(np.isfinite(snapshot_times)) or snapshot_times.min() < 0
                                or snapshot_times.max() > t_end):
        raise ValueError(f"snapshot_times_s must lie in [0, t_end_s = {t_end}] s")
    bounds = bounds or step_bounds(system)
    plan = _step_plan(system, t_end, dt_s, scheme, bounds, substep, guard)
    dt_used, n_steps, substeps = plan

    rec_steps = set(range(0, n_steps + 1, record_every)) | {n_steps}
    # snapshots: at the step nearest each requested time (exact times without conduction)
    snap_steps = {j: min(n_steps, math.floor(t / dt_used + 0.5)) if dt_used > 0 else 0
                  for j, t in enumerate(snapshot_times)}
    snaps = [None] * len(snapshot_times)
    history = _History(system, T0, probes)
    info = {}
    if not system.conduction:  # dT/dt = q / C on free elements: exact at any time
        fi = history.fi
        sumq_fixed = float(system.q[system.fixed].sum())
        rate = np.zeros(system.n)
        rate[fi] = system.q[fi] / system.C[fi]
        for k in sorted(rec_steps):
            history.record(rate * (k * dt_used), sumq_fixed * k * dt_used, k * dt_used)
        snaps = [(float(t), T0 + rate * t) for t in snapshot_times]
        D = rate * t_end
    else:
        D, info = _march(system, history, plan, scheme, rec_steps, snap_steps, snaps, bounds, method, rtol)
    a, energy_error = history.arrays()
    return ThermalResult(
        times_s=a["t"], mean_K=a["mean"], mean_weighted_K=a["wmean"], min_K=a["min"], max_K=a["max"],
        probes=probes, probe_K=a["probe"].reshape(len(a["t"]), probes.size),
        snapshot_times_s=np.array([t for t, _ in snaps]),
        snapshots_K=np.array([T for _, T in snaps]).reshape(len(snaps), system.n),
        temperature_K=T0 + D, T0_K=T0, joule_J=a["joule"], stored_J=a["stored"], boundary_J=a["boundary"],
        energy_error=energy_error, scheme=scheme if system.conduction else "exact",
        conduction=system.conduction, dt_s=float(dt_used), n_steps=int(n_steps), substeps=int(substeps),
        bounds=bounds, solver=info, wall_s=time.perf_counter() - wall0)


def heat_sources(graph, source, eta: float, lam=None) -> np.ndarray:
    """Element heat sources [W]: the Joule sources of a network solution, or a given ``(n,)`` array; times
    ``eta``.  ``lam``: the conductivities that share a branch between two bodies (:func:`joule_sources`)."""
    eta = efficiency(eta)
    if hasattr(source, "potential_V"):
        return joule_sources(graph, source, eta, lam)
    return eta * float_array(source, "source (element heat sources [W] or a NetworkSolution)")


def simulate(graph, source, material: Material, *, t_end_s: float, dt_s: float | None = None,
             scheme: str = DEFAULT_SCHEME, eta: float = 1.0, conduction: bool = True, fixed=None, convection=None,
             T0_K=ROOM_TEMPERATURE_K, record_every: int = 1, probes=None, snapshot_times_s=(),
             l_min: float | None = None, substep: bool = False, guard: bool = True, method: str = "direct",
             rtol: float = 1e-12) -> ThermalResult:
    """Joule heating (and conduction) of ``graph`` from ``T0_K`` over ``[0, t_end_s]``.

    Parameters
    ----------
    graph : :class:`~dem.graph.TransportGraph`.
    source : :class:`~dem.network.NetworkSolution` on ``graph`` (sources by :func:`joule_sources`), or an
        ``(n,)`` array of element heat sources [W]; either way multiplied by ``eta``.
    material : :class:`materials.Material` with ``rho_c``, ``c`` (and ``lam`` with conduction), constant (a
        temperature law is refused here: :func:`dem.thermal.simulate_coupled` models it).
    t_end_s : end time [s], >= 0.  dt_s : requested step [s], > 0; the step used is
        ``t_end_s / ceil(t_end_s / dt_s)``.  ``None``: explicit takes ``dt_monotone``; without conduction a
        single exact step.
    scheme : ``"explicit"`` (forward Euler, eq. 16), ``"backward-euler"`` or ``"crank-nicolson"`` (the
        default, :data:`common.thermal.DEFAULT_SCHEME`; it needs ``dt_s`` with conduction).
    eta : share of electrical power released as heat, in [0, 1] (eq. 11).
    conduction : ``False`` integrates ``dT/dt = q / C`` exactly (no conduction, no step bound).
    fixed : ``{name: (indices, boolean mask or FaceElectrode, temperature [K])}`` held elements or held faces.
    convection : ``{name: (patch, h [W/(m^2 K)], T_inf [K])}`` cooled faces (``dem.face_electrode`` or
        ``dem.face_patch``, :mod:`.system`); the rest is adiabatic.
    T0_K : initial temperature [K], absolute (>= 0), scalar or (n,) (overridden on fixed elements).
    record_every : steps between records; probes : element indices whose history is kept;
        snapshot_times_s : times [s] at which the whole field is kept (nearest step).
    l_min : shortest centre distance [m], for the paper's bound (eq. 14) in ``bounds``.
    substep : split an explicit step above ``dt_eigen`` into substeps <= ``dt_monotone`` (with a warning)
        instead of refusing it.  guard : ``False`` lets an unstable explicit step run (studies only); a
        non-finite temperature still raises :class:`common.thermal.StabilityError`.
    method, rtol : linear solver of the implicit schemes (:mod:`solvers`), set up once, reused each step.

    Raises
    ------
    ValueError on bad input (naming the parameter and its valid range); :class:`common.thermal.StabilityError`
    for an explicit step above the bound or a temperature that became non-finite.
    """
    material = as_material(material, "simulate")
    eta = efficiency(eta)
    _check_time(t_end_s, dt_s, record_every)
    lam = (material.constant("lam", "heat conduction (eq. 16)")
           if conduction and getattr(graph, "layout", None) is not None else None)
    q = heat_sources(graph, source, eta, lam)
    system = thermal_system(graph, material, q, fixed=fixed, convection=convection, conduction=conduction)
    bounds = step_bounds(system, l_min=l_min, material=material)
    return integrate(system, t_end_s=t_end_s, dt_s=dt_s, scheme=scheme, T0_K=T0_K, record_every=record_every,
                     probes=probes, snapshot_times_s=snapshot_times_s, bounds=bounds, substep=substep,
                     guard=guard, method=method, rtol=rtol)
