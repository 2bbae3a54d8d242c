"""The packing's driver, :func:`pack`: the quench of soft spheres by FIRE on a Verlet list, from random centres
to a jammed packing inside the container."""

from __future__ import annotations

import time
import warnings
from dataclasses import asdict, dataclass

import numpy as np

from common.checks import number

from . import cache as kept
from .fire import fire_step, fire_sums, forces
from .frame import Rescaled, in_rbar_units, project_inside
from .pairs import PairList
from .sizes import element_size, initial_positions
from .team import Team
from .verlet import Arrays, add_moved, cell_order

#: [rbar]: the returned elements are numbered cell by cell on a grid of this spacing (x fastest, z slowest)
NUMBERING_CELL = 4.0
#: iterations between two looks at the overlap energy (the ``etol`` test)
CHECK_EVERY = 50


@dataclass(frozen=True)
class PackingStats:
    """What a packing reports of itself (``Domain.meta["packing"]``): its size and how the quench ended."""

    n_elements: int
    rbar_m: float
    iterations: int
    converged: bool  # reached force equilibrium, or the energy stopped falling, before max_iter
    max_force: float  # largest residual force at the end, in units of rbar
    energy_per_element: float  # residual overlap energy / n, in rbar^2
    wall_s: float

    def as_dict(self) -> dict:
        return asdict(self)


@dataclass(frozen=True)
class QuenchOptions:
    """When the minimisation stops, and its Verlet list's skin (see :func:`pack`).

    ftol : largest residual force at equilibrium [rbar], > 0.
    etol : relative fall of the overlap energy over :data:`CHECK_EVERY` iterations below which it has settled,
        in [0, 1).
    max_iter : iteration cap, >= 1.
    skin : Verlet-list skin [rbar], >= 0.
    """

    ftol: float
    etol: float
    max_iter: int
    skin: float

    def __post_init__(self):
        object.__setattr__(self, "max_iter", number(self.max_iter, "max_iter (iterations of the minimisation)",
                                                    "-", lo=1, integer=True))
        object.__setattr__(self, "ftol", number(self.ftol, "ftol", "rbar", lo=0.0, open_lo=True))
        object.__setattr__(self, "etol", number(self.etol, "etol", "-", lo=0.0, hi=1.0, open_hi=True))
        object.__setattr__(self, "skin", number(self.skin, "skin", "rbar", lo=0.0))


class _Fire:
    """FIRE's adaptive step and mixing (Bitzek et al. 2006), unit masses, time in units of the contact period."""

    def __init__(self):
        self.dt, self.dt_max, self.alpha, self.alpha0, self.n_pos = 0.1, 1.0, 0.1, 0.1, 0

    def mixing(self, power, vv, ff):
        """``(keep, mix)`` of ``v <- keep v + mix f`` for this step, after adapting the step and ``alpha``."""
        if power > 0:  # FIRE's mixing v <- (1 - alpha) v + alpha |v| f / |f|, with the step that follows
            keep, mix = 1.0 - self.alpha, self.alpha * np.sqrt(vv / ff)
            self.n_pos += 1
            if self.n_pos > 5:
                self.dt, self.alpha = min(self.dt * 1.1, self.dt_max), self.alpha * 0.99
        else:  # uphill: stop, and take a shorter step
            keep, mix = 0.0, 0.0
            self.dt, self.alpha, self.n_pos = self.dt * 0.5, self.alpha0, 0
        return keep, mix


class _Quench:
    """The state of a quench in rbar units: the elements (kept sorted by cell), their velocities and forces,
    the Verlet list and the elements that can reach a wall before its next rebuild."""

    def __init__(self, frame, x, r, skin: float, d=None):
        self.frame, self.skin = frame, skin
        n = len(r)
        self.x, self.r = x, r
        self.v = np.zeros_like(x)
        self.f = np.zeros_like(x)
        self.cell = 2 * r.max() + skin
        self.ids = np.arange(n)  # original index of the element in each slot (slots are kept sorted by cell)
        self.arrays = Arrays(x, r, self.v, self.f, self.ids)  # the rebuilds' arrays, reused
        self.x_ref, self.plist, self.dmax2 = None, None, 0.0
        # each element's signed distance at its last exact query and how far it has moved since, so that
        # elements provably deep inside are not asked again (the same elements come out near the wall as with
        # exact distances)
        # (``d``: the signed distances at x, if known)
        self.d_known, self.moved = None, np.zeros(n)
        self.d_first = d
        self.near, self.wall = None, None
        self.team = Team(n)  # the kernels on numba's threads (the same bits on any number)

    def needs_rebuild(self) -> bool:
        return self.x_ref is None or self.dmax2 > (0.5 * self.skin) ** 2

    def rebuild(self):
        """Verlet list from a cell grid; elements re-ordered by cell so that neighbours sit close in memory."""
        skin, sdf = self.skin, self.frame.sdf
        if self.d_known is not None:
            add_moved(self.moved, self.x, self.x_ref)  # how far each element went since the last rebuild
        order, cid, nc, start = cell_order(self.x, self.cell)
        x, r, v, f, ids = self.arrays.reorder(order, self.x, self.r, self.v, self.f, self.ids)
        self.x, self.r, self.v, self.f, self.ids = x, r, v, f, ids
        self.plist = PairList(*self.arrays.pairs(self.team, x, r, skin, cid, nc, start), self.team)
        self.x_ref = self.arrays.x_ref
        self.x_ref[:] = x
        # sdf is 1-Lipschitz and no element moves more than skin/2 before the next rebuild, so only these can
        # reach the wall until then
        nearby = None
        if self.d_known is None:  # the first: every element's distance (the draw's, in the new order)
            d = self.d_known = sdf(x) if self.d_first is None else self.d_first[order]
            self.d_first = None
        else:  # an upper bound d_known + moved (sdf is 1-Lipschitz); exact where it might be near a wall
            self.d_known, self.moved = self.d_known[order], self.moved[order]
            upper = self.d_known + self.moved
            ask = np.nonzero(upper + r > -0.5 * skin)[0]
            self.d_known[ask], nearby = self._sdf_within(x[ask], upper[ask],
                                                         np.abs(self.d_known[ask]) + self.moved[ask], r[ask] + skin)
            self.moved[ask] = 0.0
            d = self.d_known + self.moved
        self.near = np.nonzero(d + r > -0.5 * skin)[0]
        near = self.near
        if nearby is not None:  # every element near the wall was asked: its triangles are known
            nearby = (nearby, np.searchsorted(ask, near))
        self.wall = self._wall_list(x[near], d[near], r[near], nearby) if len(near) else None

    def _sdf_within(self, p, upper, bound, deep):
        """The signed distance at ``p``, known to be at most ``upper`` and at most ``bound`` from the wall in
        size: exact where it is above ``-deep`` (all that decides which elements are near the wall), else
        exact or an upper bound below ``-deep``.  The container's own query for such points if it has one (a
        triangulated surface's: no tree, and only the triangles within ``max(deep, upper)``), else its
        ``sdf``.  Returns ``(sdf, nearby)``: with a triangulated surface, the triangles found near each point
        (within the bound of its wall list, :meth:`dem.surface.TriangleMesh.near`), else None."""
        if not hasattr(self.frame, "sdf_within"):
            return self.frame.sdf(p), None
        # a point with no triangle within max(deep, upper) >= upper lies inside, deeper than that
        bound = np.minimum(bound, np.maximum(deep, upper))
        if not getattr(self.frame, "keeps_nearby", False):
            return self.frame.sdf_within(p, bound, deeper=True), None
        return self.frame.sdf_within(p, bound, deeper=True, keep=np.maximum(deep, 2 * self.skin))

    def _wall_list(self, p, d, r, nearby=None):  # the container's own wall list for the spheres at p, if any
        if not hasattr(self.frame, "near"):
            return None
        if nearby is None:
            return self.frame.near(p, self.skin, d, radius=r)
        return self.frame.near(p, self.skin, d, radius=r, nearby=nearby)

    def forces(self) -> float:
        """The forces at the present positions into ``f``; return the walls' energy."""
        return forces(self.team, self.x, self.r, self.plist, self.frame, self.near, self.f, self.wall)

    def energy(self, wall_energy: float) -> float:
        return self.plist.energy(self.x, self.r) + wall_energy

    def minimise(self, opts: QuenchOptions, bar):
        """FIRE until equilibrium, a settled energy or ``max_iter``: ``(iterations, largest force [rbar],
        energy [rbar^2], stalled)``."""
        fire = _Fire()
        it, fmax, energy_ref, stalled = 0, np.inf, None, False
        energy = wall_energy = None
        for it in range(1, opts.max_iter + 1):
            if self.needs_rebuild():
                self.rebuild()
            wall_energy = self.forces()
            energy = None
            power, ff, vv, fmax2 = fire_sums(self.f, self.v)
            fmax = float(np.sqrt(fmax2))
            if fmax < opts.ftol:
                break
            if it % CHECK_EVERY == 0:
                energy = self.energy(wall_energy)
                if bar is not None:
                    bar.update(CHECK_EVERY)
                    bar.set_postfix(energy=f"{energy:.3e}")
                if energy_ref is not None and energy > (1.0 - opts.etol) * energy_ref:
                    stalled = True
                    break
                energy_ref = energy
            if it == opts.max_iter:  # the energy of the last forces, before the step moves the elements
                energy = self.energy(wall_energy)
            keep, mix = fire.mixing(power, vv, ff)
            # how far the elements went since the rebuild, before this step: the next iteration's rebuild test
            self.dmax2 = fire_step(self.x, self.v, self.f, self.x_ref, keep, mix, fire.dt)  # memory-bound
        if energy is None:  # stopped at equilibrium: the elements are where the last forces were computed
            energy = self.energy(wall_energy)
        return it, fmax, energy, stalled

    def in_insertion_order(self):
        """``(x, r, upper)`` in the order the elements were drawn in: ``upper``, an upper bound of each one's
        signed distance (the last exact one and how far it went since: sdf is 1-Lipschitz), or None before any
        rebuild."""
        x_out, r_out = np.empty_like(self.x), np.empty_like(self.r)
        x_out[self.ids], r_out[self.ids] = self.x, self.r
        upper = None
        if self.d_known is not None:
            moved = self.moved.copy()
            add_moved(moved, self.x, self.x_ref)
            upper = np.empty_like(self.r)
            upper[self.ids] = self.d_known + moved
        return x_out, r_out, upper


def pack(container, n: int | None = None, rbar: float | None = None, dispersion: float = 0.25,
         seed: int = 0, *, ftol: float = 1e-4, etol: float = 5e-3, max_iter: int = 5000, skin: float = 0.4,
         progress: bool = False):
    """Pack a container with spheres; return a :class:`dem.domain.Domain` (no bonds yet).

    Parameters
    ----------
    container : a container (see :mod:`dem.containers`), SI lengths.
    n : target element count (eq. 1 gives rbar), or
    rbar : mean radius [m] (the count follows).
    dispersion : total relative width of the uniform radius distribution, in [0, 1) (paper: 0.25).
    seed : seed of ``np.random.default_rng``; the same seed gives the same packing.
    ftol : equilibrium tolerance on the largest residual force, in units of rbar (overlap units).
    etol : the minimisation also stops when the overlap energy fell by less than this fraction over the
        last 50 iterations (a jammed packing keeps a finite energy; it has then settled).
    max_iter : iteration cap of the minimisation; reaching it is reported (``stats.converged``), not fatal.
    skin : Verlet-list skin, in units of rbar.

    The elements are numbered in grid order (cells of :data:`NUMBERING_CELL` rbar), not in their random order
    of insertion: a contact's two elements then lie close in memory, which makes the network's assembly,
    factorisation and solve faster on large domains (``reports/bench/bench.md``).
    """
    seed = number(seed, "seed", "-", lo=0, integer=True)
    opts = QuenchOptions(ftol, etol, max_iter, skin)
    dispersion = number(dispersion, "dispersion", "-", lo=0.0, hi=1.0, open_hi=True)
    n, rbar = element_size(container, n, rbar)
    where = kept.folder()  # a sweep's kept packings (dem.packing.cache): the same packing is not made twice
    name = None if where is None else kept.key(container, n, rbar, {"dispersion": dispersion, "seed": seed,
                                                                   **asdict(opts)})
    domain = None if name is None else kept.load(where, name)
    if domain is None:
        domain = _pack(container, n, rbar, dispersion, seed, opts, progress)
        if name is not None:
            kept.store(where, name, domain)
    stats = domain.meta["packing"]
    if not stats["converged"]:
        warnings.warn(f"packing of {n} elements stopped at max_iter = {opts.max_iter} before settling (largest "
                      f"residual force {stats['max_force']:.2e} rbar, energy {stats['energy_per_element']:.2e} "
                      "rbar^2 per element); raise max_iter or accept the overlaps reported in the quality report",
                      RuntimeWarning, stacklevel=2)
    return domain


def _pack(container, n: int, rbar: float, dispersion: float, seed: int, opts: QuenchOptions, progress: bool):
    from ..domain import Domain

    t0 = time.perf_counter()
    rng = np.random.default_rng(seed)
    frame = in_rbar_units(container, rbar)
    lo, hi = (np.asarray(b, float) for b in frame.bounds)
    r = 1.0 + dispersion * (rng.random(n) - 0.5)
    x, d = initial_positions(frame.sdf, lo, hi, r, rng, distances=True)
    quench = _Quench(frame, x, r, opts.skin, d)
    bar = _progress(progress, opts.max_iter, n)
    try:
        it, fmax, energy, stalled = quench.minimise(opts, bar)
    finally:
        quench.team.close()
        if bar is not None:
            bar.close()
    converged = bool(fmax < opts.ftol or stalled)
    x, r, upper = quench.in_insertion_order()
    x, r = project_inside(Rescaled(container, rbar), x, r, upper=upper)  # inside the solid as given
    # numbered in grid order, so that neighbours sit close in memory for every later sparse product,
    # assembly and factorisation (the order of insertion is random)
    order = cell_order(x, NUMBERING_CELL)[0]
    x, r = x[order], r[order]
    stats = PackingStats(n, rbar, it, converged, fmax, float(energy / max(n, 1)), time.perf_counter() - t0)
    return Domain(x=x * rbar, r=r * rbar, meta={"packing": stats.as_dict(), "seed": seed,
                                                  "dispersion": dispersion,
                                                  "container_volume_m3": float(container.volume)})


def _progress(enabled, total, n):
    if not enabled:
        return None
    from tqdm import tqdm

    return tqdm(total=total, desc=f"packing {n} elements", unit="it", leave=False)
