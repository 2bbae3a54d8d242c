"""Quasi-static mechanics of a bonded domain: equilibrium, calibration, brittle fracture.

The beams are those of :mod:`dem.beams` (Andre et al. 2012).  Loads are prescribed motions of sets of elements
(all 6 DOFs of an element in a :class:`Supports`), given *per unit load*: a twist of 1 rad, a stretch of 1 m.
Every other element is free and in equilibrium: ``K_ff u_f = -K_fd u_d``.  The problem is linear, so the
state under a load ``theta`` is ``theta`` times the unit solution for as long as the set of beams does not
change; it is solved again only when beams break.

Why quasi-static equilibrium and not damped explicit dynamics (GranOO's route)
-----------------------------------------------------------------------------
The paper treats the torsion test as quasi-static (strain rate ~75 1/s, no rate dependence).  An explicit
scheme would need ``dt < sqrt(m / k)`` (~1e-8 s here, paper eq. 15) and millions of steps of artificial damping
to approximate the equilibrium states that a sparse solve gives exactly, and its answer would depend on the
damping and the loading rate.  With equilibrium states, the loading history is a sequence of exact
solutions; brittle failure is followed event by event (a sequentially linear analysis).

Supports and singular systems
-----------------------------
A cluster of elements joined to no prescribed element (a rattler with no bond, a fragment cut loose) has
rigid-body modes: it is *floating*, carries no load, and is taken out of the system (its DOFs are zero).

Solving
-------
The reduced, symmetrically scaled system (rotations carried as ``rbar theta``, so that all DOFs have units of
length and the matrix is well scaled) is solved by the shared :class:`solvers.LinearSolver`.  It is stored in
blocks, one 6 x 6 block an element pair (``scipy.sparse.bsr_array``).  The default ``jacobi-cg`` runs as block
Jacobi: each free element's 6 x 6 diagonal block inverted (its translations and rotations together), the
products in block storage; it has no setup to redo when a beam breaks and is warm-started from the previous
equilibrium.  A break updates the stored matrix in place (the beam's four blocks), so a re-equilibration costs
one CG solve.  Against the diagonal preconditioner on CSR: the same breaks in the same order on the torsion
case's packings, the loading to failure's solves 1.25-1.4x faster (docs/performance.md).
"""

from __future__ import annotations

import time
from dataclasses import dataclass, field

import numpy as np
import scipy.sparse as sp
from scipy.sparse.csgraph import connected_components

from common.checks import number
from solvers import METHODS, LinearSolver

from .beams import DOF, BeamParameters, beams, global_stiffness, stress


@dataclass(frozen=True)
class Supports:
    """Prescribed elements: all 6 DOFs of each, per unit load.

    elements : (k,) element indices.
    values : (k, 6) their ``(u_x, u_y, u_z, theta_x, theta_y, theta_z)`` per unit load [m or rad per unit].
    groups : (k,) int, which rigid grip each element belongs to (0 = clamped end, 1 = loaded end); the
        specimen is cut when no chain of surviving beams joins two grips.
    """

    elements: np.ndarray
    values: np.ndarray
    groups: np.ndarray

    def __post_init__(self):
        e = np.asarray(self.elements, dtype=np.int64)
        v = np.asarray(self.values, dtype=float)
        if e.ndim != 1 or v.shape != (len(e), DOF):
            raise ValueError(f"Supports: elements must be (k,) and values (k, 6), got {e.shape} and {v.shape}")
        if len(np.unique(e)) != len(e):
            raise ValueError("Supports: an element is prescribed twice (e.g. both clamped and twisted)")
        if not np.all(np.isfinite(v)):
            raise ValueError("Supports: prescribed values must be finite")
        g = np.asarray(self.groups, dtype=np.int64)
        if g.shape != e.shape:
            raise ValueError(f"Supports: groups must have shape {e.shape}, got {g.shape}")
        object.__setattr__(self, "groups", g)
        object.__setattr__(self, "elements", e)
        object.__setattr__(self, "values", v)


def _check_sets(domain, *sets):
    for name, idx in sets:
        idx = np.asarray(idx)
        if idx.size == 0:
            raise ValueError(f"{name}: selects no element")
        if idx.min() < 0 or idx.max() >= domain.n:
            raise ValueError(f"{name}: element indices must lie in [0, {domain.n})")


def _unit(v, name):
    v = np.asarray(v, dtype=float).reshape(3)
    norm = np.linalg.norm(v)
    if not (np.isfinite(norm) and norm > 0):
        raise ValueError(f"{name} must be a non-zero finite 3-vector, got {v!r}")
    return v / norm


def twist(domain, clamped, twisted, axis=(0.0, 0.0, 1.0), centre=(0.0, 0.0, 0.0)) -> Supports:
    """``clamped`` elements fixed; ``twisted`` ones in a rigid rotation of 1 rad about the line ``centre + s axis``.

    Linear kinematics: ``u = a x (x - centre)``, ``theta = a`` per radian of twist.
    """
    _check_sets(domain, ("clamped", clamped), ("twisted", twisted))
    a = _unit(axis, "axis")
    c = np.asarray(centre, dtype=float).reshape(3)
    clamped, twisted = np.asarray(clamped, dtype=np.int64), np.asarray(twisted, dtype=np.int64)
    v = np.zeros((len(clamped) + len(twisted), DOF))
    v[len(clamped):, :3] = np.cross(a, domain.x[twisted] - c)
    v[len(clamped):, 3:] = a
    return Supports(np.concatenate([clamped, twisted]), v, np.repeat([0, 1], [len(clamped), len(twisted)]))


def stretch(domain, clamped, pulled, direction=(0.0, 0.0, 1.0)) -> Supports:
    """``clamped`` elements fixed; ``pulled`` ones translated by 1 m along ``direction`` (rotations held)."""
    _check_sets(domain, ("clamped", clamped), ("pulled", pulled))
    d = _unit(direction, "direction")
    clamped, pulled = np.asarray(clamped, dtype=np.int64), np.asarray(pulled, dtype=np.int64)
    v = np.zeros((len(clamped) + len(pulled), DOF))
    v[len(clamped):, :3] = d
    return Supports(np.concatenate([clamped, pulled]), v, np.repeat([0, 1], [len(clamped), len(pulled)]))


class Equilibrium:
    """Linear equilibrium of a bonded domain under :class:`Supports`, for a shrinking set of beams.

    Parameters
    ----------
    domain : bonded :class:`~dem.domain.Domain`.
    params : :class:`~dem.beams.BeamParameters`.
    supports : prescribed elements and their motion per unit load.
    method : a :data:`solvers.METHODS` name; ``jacobi-cg`` (default; block Jacobi, 6 x 6 blocks) is set up for
        free after a break.
    rtol : relative residual of the iterative solves.

    ``solve()`` returns the unit-load state ``u (n, 6)`` [m per unit, rad per unit], cached until
    ``remove(...)`` breaks beams.  ``timings`` lists the wall time of every solve [s].
    """

    def __init__(self, domain, params: BeamParameters, supports: Supports, *, method: str = "jacobi-cg",
                 rtol: float = 1e-9):
        if method not in METHODS:
            raise ValueError(f"unknown solver method {method!r}; valid: {', '.join(METHODS)}")
        self.domain, self.params, self.supports = domain, params, supports
        self.method, self.rtol = method, float(rtol)
        self.beams = beams(domain, params)
        n, m = domain.n, self.beams.m
        self.scale = np.tile(np.r_[np.ones(3), np.full(3, 1.0 / domain.rbar)], n)  # u = scale * x
        dofs = self.beams.dofs()
        self._dofs = dofs
        self._ke_si = global_stiffness(self.beams)  # (m, 12, 12) [SI]
        self._ke = self._ke_si * self.scale[dofs][:, :, None] * self.scale[dofs][:, None, :]  # scaled
        self.prescribed = np.zeros(n, dtype=bool)
        self.prescribed[supports.elements] = True
        self._ud = np.zeros(DOF * n)  # prescribed values, scaled
        pd = (DOF * supports.elements[:, None] + np.arange(DOF)).ravel()
        self._ud[pd] = supports.values.ravel() / self.scale[pd]
        self.alive = np.ones(m, dtype=bool)
        self.timings: list[float] = []
        self._xfull = np.zeros(DOF * n)  # last solution, scaled, all DOFs: the warm start of the next solve
        self._u = None
        self._build()

    # -- the reduced system --------------------------------------------------------------------------
    def _components(self):
        n, b = self.domain.n, self.beams.bonds[self.alive]
        g = sp.coo_matrix((np.ones(len(b)), (b[:, 0], b[:, 1])), shape=(n, n))
        count, label = connected_components(g, directed=False)
        held = np.zeros(count, dtype=bool)
        held[label[self.prescribed]] = True
        return ~held[label]

    def _build(self):
        """Assemble ``K_ff`` (block storage, one 6 x 6 block an element pair) and the unit right-hand side for the
        current beams (floating clusters left out)."""
        n = self.domain.n
        self.floating = self._components() & ~self.prescribed
        free_el = ~self.prescribed & ~self.floating
        self.free = np.nonzero(np.repeat(free_el, DOF))[0]
        nb = int(np.count_nonzero(free_el))
        block = np.full(n, -1)  # an element's block row among the free ones (its DOFs are all free or none)
        block[free_el] = np.arange(nb)
        self._block, self._nb = block, nb
        active = np.nonzero(self.alive & ~self.floating[self.beams.bonds[:, 0]])[0]  # floating: both ends floating
        keys, blocks = self._blocks(active)
        order = np.argsort(keys, kind="stable")
        keys, blocks = keys[order], blocks[order]
        self._keys, first = np.unique(keys, return_index=True)
        data = np.add.reduceat(blocks, first, axis=0) if len(keys) else np.zeros((0, DOF, DOF))
        indptr = np.searchsorted(self._keys // max(nb, 1), np.arange(nb + 1))
        self._K = sp.bsr_array((data, self._keys % max(nb, 1), indptr), shape=(DOF * nb, DOF * nb))
        # force on every DOF from the prescribed motions: f = sum_b ke_b ud_b; rhs = -f on the free DOFs
        ke, dofs = self._ke[active], self._dofs[active]
        f = np.zeros(DOF * n)
        np.add.at(f, dofs.ravel(), np.einsum("mij,mj->mi", ke, self._ud[dofs]).ravel())
        self._f_presc = f
        self._u = None

    def _blocks(self, k):
        """The free-free 6 x 6 blocks of beams ``k`` (scaled stiffness): their keys ``row * nb + col`` among the
        free elements' block rows, and the blocks; a block with a prescribed end is left out."""
        ends = self._block[self.beams.bonds[k]]  # (q, 2): the two ends' block rows, -1 where not free
        ke = self._ke[k].reshape(len(k), 2, DOF, 2, DOF).transpose(0, 1, 3, 2, 4)  # (q, end a, end b, 6, 6)
        r, c = ends[:, :, None], ends[:, None, :]
        r, c = np.broadcast_to(r, ke.shape[:3]), np.broadcast_to(c, ke.shape[:3])
        ok = (r >= 0) & (c >= 0)
        return r[ok].astype(np.int64) * self._nb + c[ok], ke[ok]

    def remove(self, k) -> None:
        """Break the beams ``k`` (indices or a boolean mask over the bonds)."""
        k = np.asarray(k)
        k = np.nonzero(k)[0] if k.dtype == bool else k.astype(np.int64)
        k = k[self.alive[k]]
        if k.size == 0:
            return
        self.alive[k] = False
        if np.any(self._components()[~self.prescribed & ~self.floating]):
            self._build()  # a cluster came loose: new free set
            return
        keys, blocks = self._blocks(k)
        np.subtract.at(self._K.data, np.searchsorted(self._keys, keys), blocks)
        dofs = self._dofs[k]
        np.add.at(self._f_presc, dofs.ravel(), -np.einsum("mij,mj->mi", self._ke[k], self._ud[dofs]).ravel())
        self._u = None

    # -- solutions -------------------------------------------------------------------------------------
    def solve(self) -> np.ndarray:
        """Unit-load equilibrium ``u (n, 6)`` [m, rad per unit load]; floating elements get 0."""
        if self._u is not None:
            return self._u
        t0 = time.perf_counter()
        rhs = -self._f_presc[self.free]
        x0 = self._xfull[self.free]
        block = self.method == "jacobi-cg"  # block Jacobi: an element's six DOFs together
        solver = LinearSolver(self._K if block else self._K.tocsr(), method=self.method, rtol=self.rtol,
                              maxiter=max(5000, len(self.free) // 4), blocksize=DOF if block else 1)
        self.last = solver.solve(rhs, x0=x0 if np.any(x0) else None)
        full = self._ud.copy()
        full[self.free] = self.last.x
        self._xfull = full
        self._u = (full * self.scale).reshape(-1, DOF)
        self.timings.append(time.perf_counter() - t0)
        return self._u

    def forces(self, u=None) -> np.ndarray:
        """Resultant force and moment ``(n, 6)`` [N, N m] the surviving beams exert on each element, negated:
        the external load that holds it (the reaction, on prescribed elements)."""
        u = self.solve() if u is None else u
        alive = self.alive
        dofs = self._dofs[alive]
        ke = self._ke_si[alive]
        fe = np.einsum("mij,mj->mi", ke, np.asarray(u).reshape(-1)[dofs])
        f = np.zeros(DOF * self.domain.n)
        np.add.at(f, dofs.ravel(), fe.ravel())
        return f.reshape(-1, DOF)

    def stress(self, u=None, measure: str = "principal") -> np.ndarray:
        """Outer-fibre stress of every beam [Pa per unit load]; 0 for broken beams."""
        u = self.solve() if u is None else u
        s = stress(self.beams, np.asarray(u).reshape(-1), measure)
        return np.where(self.alive, s, 0.0)

    def cut(self) -> bool:
        """True when no chain of surviving beams joins two different grips (``supports.groups``)."""
        n, b = self.domain.n, self.beams.bonds[self.alive]
        g = sp.coo_matrix((np.ones(len(b)), (b[:, 0], b[:, 1])), shape=(n, n))
        _, label = connected_components(g, directed=False)
        lab, grp = label[self.supports.elements], self.supports.groups
        pairs = np.unique(np.stack([lab, grp], axis=1), axis=0)  # (component, grip) present
        return bool(len(np.unique(pairs[:, 0])) == len(pairs))  # every component holds one grip at most


def torque(eq: Equilibrium, elements, axis=(0.0, 0.0, 1.0), centre=(0.0, 0.0, 0.0), u=None) -> float:
    """Moment about the axis [N m per unit load] applied to ``elements`` to hold the state ``u``."""
    a = _unit(axis, "axis")
    f = eq.forces(u)[elements]
    arm = eq.domain.x[elements] - np.asarray(centre, dtype=float)
    return float(np.sum(np.cross(arm, f[:, :3]) @ a + f[:, 3:] @ a))


def axial_force(eq: Equilibrium, elements, direction=(0.0, 0.0, 1.0), u=None) -> float:
    """Force along ``direction`` [N per unit load] applied to ``elements`` to hold the state ``u``."""
    d = _unit(direction, "direction")
    return float(np.sum(eq.forces(u)[elements, :3] @ d))


# -- calibration -------------------------------------------------------------------------------------------
def rescale(eq: Equilibrium, E_mu: float) -> None:
    """Change the beams' Young's modulus of ``eq`` in place; the unit solution is unchanged (``K`` is linear
    in ``E_mu`` and so is the right-hand side), so no solve is needed."""
    factor = E_mu / eq.params.E_mu
    eq.params = BeamParameters(E_mu, eq.params.radius_ratio, eq.params.nu_mu)
    eq.beams = type(eq.beams)(eq.beams.bonds, eq.beams.length, eq.beams.frame, eq.beams.radius, eq.params)
    for name in ("_ke", "_ke_si", "_f_presc"):
        setattr(eq, name, getattr(eq, name) * factor)
    eq._K = eq._K * factor


@dataclass(frozen=True)
class Calibration:
    """Micro parameters fitted to a macroscopic stiffness (and the failure threshold, when asked)."""

    params: BeamParameters
    stiffness: float  # measured load / unit load with the calibrated parameters (T / theta [N m / rad])
    target: float  # the macroscopic stiffness aimed at
    stiffness_per_E: float  # stiffness / E_mu at this radius ratio [m^3 for torsion]
    threshold_Pa: float = float("nan")  # beam stress at which a beam breaks
    measure: str = "principal"
    solve_s: float = 0.0

    @property
    def rel_error(self) -> float:
        return self.stiffness / self.target - 1.0


def calibrate(domain, supports: Supports, response, target: float, *, radius_ratio: float = 0.5,
              nu_mu: float = 0.3, method: str = "jacobi-cg", rtol: float = 1e-9) -> tuple[Calibration, Equilibrium]:
    """Fit ``E_mu`` so that ``response(eq)`` (the reaction per unit load) equals ``target``.

    The reaction is linear in ``E_mu`` at fixed radius ratio and micro Poisson ratio, so one solve at a
    reference modulus fixes it: the secant step is exact.  Returns the calibration and the calibrated, solved
    :class:`Equilibrium`.
    """
    number(target, "target (stiffness)", "the response's unit: N/m, N m/rad", lo=0.0, open_lo=True)
    e_ref = 1e9
    eq = Equilibrium(domain, BeamParameters(e_ref, radius_ratio, nu_mu), supports, method=method, rtol=rtol)
    eq.solve()
    k_ref = response(eq)
    if not k_ref > 0:
        raise ValueError("the domain carries no load: are the two grips joined by bonds?")
    rescale(eq, e_ref * target / k_ref)
    return Calibration(eq.params, response(eq), float(target), k_ref / e_ref, solve_s=sum(eq.timings)), eq


def calibrate_torsion(domain, clamped, twisted, target: float, *, radius_ratio: float = 0.5,
                      nu_mu: float = 0.3, theta_y: float | None = None, measure: str = "principal",
                      axis=(0.0, 0.0, 1.0), centre=(0.0, 0.0, 0.0), method: str = "jacobi-cg",
                      rtol: float = 1e-9) -> tuple[Calibration, Equilibrium]:
    """Fit ``E_mu`` so that the torsional stiffness ``T / theta`` equals ``target`` [N m / rad] (see
    :func:`calibrate`), and the failure threshold when ``theta_y`` [rad] is given.

    The threshold is the largest beam stress of the linear solution at ``theta_y``: on this packing the first
    beam breaks exactly at ``theta_y``, where the theory puts the onset of yield at the surface.
    """
    if theta_y is not None:
        number(theta_y, "theta_y (twist at the onset of yield)", "rad", lo=0.0, open_lo=True)
    sup = twist(domain, clamped, twisted, axis, centre)
    cal, eq = calibrate(domain, sup, lambda e: torque(e, twisted, axis, centre), target,
                        radius_ratio=radius_ratio, nu_mu=nu_mu, method=method, rtol=rtol)
    if theta_y is not None:
        threshold = float(theta_y * eq.stress(measure=measure).max())
        cal = Calibration(cal.params, cal.stiffness, cal.target, cal.stiffness_per_E, threshold, measure,
                          cal.solve_s)
    return cal, eq


# -- brittle failure under an increasing load -----------------------------------------------------------------
@dataclass(frozen=True)
class Increment:
    """The equilibrium state at the end of one load increment."""

    load: float  # prescribed load (twist [rad]) at the end of the increment
    response: float  # reaction at that load (torque [N m])
    n_broken: int  # beams broken so far
    new_breaks: int  # beams broken during this increment
    max_stress_ratio: float  # largest beam stress / threshold at this state (<= 1)
    solve_s: float  # wall time of the equilibrium solves during the increment [s]
    n_solves: int


@dataclass
class FractureHistory:
    """What a loading to failure produced."""

    increments: list[Increment] = field(default_factory=list)
    broken_at: np.ndarray | None = None  # (m,) load at which each beam broke; NaN for a surviving beam
    order: list = field(default_factory=list)  # beam indices in the order they broke
    cut_at: float | None = None  # load at which the specimen came apart (None if it did not)
    first_break: float = float("nan")  # load of the first break

    @property
    def cut(self) -> bool:
        return self.cut_at is not None


def load_to_failure(eq: Equilibrium, threshold: float, loads, response, *, measure: str = "principal",
                    batch_radius: float | None = None, on_increment=None) -> FractureHistory:
    """Raise the load through ``loads`` (increasing), breaking beams one event at a time.

    Between two breaks the state is the unit solution times the load, so the load at which the most stressed
    surviving beam reaches ``threshold`` [Pa] is known exactly: the load is raised to that event (never past
    the increment's end), that beam breaks, equilibrium is found again *at the same load*, and the next
    event is sought: a cascade proceeds at constant load until every surviving beam is below the threshold.
    Then the load goes on increasing.  Loading stops when the specimen is cut (:meth:`Equilibrium.cut`).

    An event breaks the most stressed beam only (``batch_radius=None``, the strict rule).  With a
    ``batch_radius`` [m] it also breaks, in decreasing order of stress, every other beam above the threshold
    whose midpoint lies farther than ``batch_radius`` from those already chosen for the event: beams that far
    apart barely interact, and a cascade with several crack fronts then needs fewer solves.  ``0`` breaks
    every beam above the threshold at once.

    Parameters
    ----------
    eq : the solved :class:`Equilibrium` (modified in place: its beams break).
    threshold : beam failure stress [Pa], > 0.
    loads : increasing positive loads at which the state is recorded (twists [rad]).
    response : ``response(eq) -> float``, the reaction per unit load (e.g. the torque per radian).
    on_increment : optional ``on_increment(increment, eq)``, called at the end of each increment.
    """
    number(threshold, "threshold (beam failure stress)", "Pa", lo=0.0, open_lo=True)
    loads = np.asarray(loads, dtype=float)
    if loads.ndim != 1 or len(loads) == 0 or np.any(loads <= 0) or np.any(np.diff(loads) <= 0):
        raise ValueError("loads must be a non-empty, strictly increasing sequence of positive values")
    if batch_radius is not None:
        number(batch_radius, "batch_radius", "m", lo=0.0)
    hist = FractureHistory(broken_at=np.full(eq.beams.m, np.nan))
    mid = 0.5 * (eq.domain.x[eq.beams.bonds[:, 0]] + eq.domain.x[eq.beams.bonds[:, 1]])
    load = 0.0
    for target in loads:
        n0, t0, s0 = len(hist.order), sum(eq.timings), len(eq.timings)
        while True:
            eq.solve()
            s = eq.stress(measure=measure)
            k = int(np.argmax(s))
            event = threshold / s[k] if s[k] > 0 else np.inf
            if event > target:
                break
            load = max(load, event)
            chosen = [k]
            if batch_radius is not None:
                over = np.nonzero(s * load >= threshold)[0]
                for b in over[np.argsort(-s[over])]:
                    if b != k and np.min(np.linalg.norm(mid[chosen] - mid[b], axis=1)) > batch_radius:
                        chosen.append(int(b))
            eq.remove(chosen)
            hist.broken_at[chosen] = load
            first = not hist.order
            hist.order.extend(chosen)
            if first:
                hist.first_break = load
            if eq.cut():
                hist.cut_at = load
                break
        load = target if hist.cut_at is None else hist.cut_at
        u = eq.solve()
        s = eq.stress(u, measure=measure)
        inc = Increment(load, load * response(eq), len(hist.order), len(hist.order) - n0,
                        load * float(s.max()) / threshold, sum(eq.timings) - t0, len(eq.timings) - s0)
        hist.increments.append(inc)
        if on_increment is not None:
            on_increment(inc, eq)
        if hist.cut:
            break
    return hist
