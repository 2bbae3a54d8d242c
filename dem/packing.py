"""The packing generator (the paper's "Cooker", section 2.1).

Fills a container with spherical elements at the random-close-packing density.

Radii are uniform in ``rbar [1 - d/2, 1 + d/2]`` (the paper: dispersion ``d = 0.25``); when the element count
``N`` is given, ``rbar = (0.63 V / (4/3 pi N))^(1/3)`` (eq. 1), otherwise ``N = round(0.63 V / (4/3 pi rbar^3))``.

Algorithm (a quench of soft spheres, O'Hern et al. 2003):

1. centres drawn uniformly where the whole sphere fits (``sdf(x) <= -r``), with ``np.random.default_rng(seed)``;
2. the overlap energy ``E = 1/2 sum_pairs delta_ij^2 + 1/2 sum_i max(0, sdf(x_i) + r_i)^2`` (pair overlaps
   ``delta_ij = r_i + r_j - |x_i - x_j|`` and wall penetrations) is minimised by FIRE (Bitzek et al. 2006) on a
   Verlet neighbour list (a cell grid, rebuilt when an element has moved half the skin; elements are kept
   sorted by cell so that neighbours are close in memory);
3. it stops at mechanical equilibrium (largest residual force below ``ftol`` rbar), once the energy has
   settled (it fell by less than ``etol`` over 50 iterations), or at ``max_iter``;
4. every element is projected back inside the container, so that all spheres lie inside exactly.

The wall forces ask the container's signed distance for the elements near its surface only (those that can
reach it before the next Verlet rebuild), and its exact gradient (``sdf_gradient``; central differences for
a container without one: six more distance queries, 40 % of a 50 000-element rod's packing time before the
primitives had theirs) for those that touch it; a container with a wall list (``near``: a triangulated surface)
gives them their candidate triangles at each rebuild instead, so that a CAD solid packs at the speed of a
primitive (``make bench``).

The target density (0.63 by eq. 1, 0.64 with the 25 % dispersion's <r^3>) sits at jamming, so the final state
keeps small residual overlaps: they are returned in the statistics, never hidden.
All lengths are worked in units of ``rbar`` internally, SI [m] outside: the container is rescaled once, its
lengths rounded to 2^-20 rbar, so that a packing is the same at every scale (see :func:`_in_rbar_units`).
"""

from __future__ import annotations

import time
import warnings
from dataclasses import asdict, dataclass

import numba
import numpy as np

from .containers import sdf_gradient_of

RCP_FRACTION = 0.63  # eq. (1)


@dataclass(frozen=True)
class PackingStats:
    n_elements: int
    rbar_m: float
    iterations: int
    converged: bool  # reached force equilibrium, or the energy stopped falling, before max_iter
    max_force: float  # largest residual force at the end, in units of rbar
    energy_per_element: float  # residual overlap energy / n, in rbar^2
    wall_s: float

    def as_dict(self) -> dict:
        return asdict(self)


def mean_radius(volume_m3: float, n: int, fraction: float = RCP_FRACTION) -> float:
    """Eq. (1): mean radius [m] that puts ``n`` elements in ``volume_m3`` at volume fraction ``fraction``."""
    for name, v in (("volume_m3", volume_m3), ("n", n), ("fraction", fraction)):
        if isinstance(v, bool) or not isinstance(v, (int, float, np.integer, np.floating)) \
                or not np.isfinite(v) or v <= 0:
            raise ValueError(f"{name} must be a finite number > 0, got {v!r}")
    return float((fraction * volume_m3 / (4.0 / 3.0 * np.pi * n)) ** (1.0 / 3.0))


def _check_inputs(container, n, rbar, dispersion):
    if not all(hasattr(container, a) for a in ("volume", "bounds")):
        raise TypeError(f"container must be a dem container (Box, Cylinder, Difference, TriangleMesh, or an "
                        f"object with bounds, volume, sdf), got {type(container).__name__}")
    volume = float(container.volume)
    if not np.isfinite(volume) or volume <= 0:
        raise ValueError(f"container volume must be positive and finite, got {volume!r} m^3")
    if not callable(getattr(container, "sdf", None)):
        raise TypeError(f"container must have a signed distance sdf(x (k, 3)) [m], {type(container).__name__} "
                        "has none")
    if (n is None) == (rbar is None):
        raise ValueError("give exactly one of n (element count) or rbar (mean radius in m)")
    if isinstance(dispersion, bool) or not (isinstance(dispersion, (int, float, np.integer, np.floating))
                                            and 0 <= dispersion < 1):
        raise ValueError(f"dispersion must be in [0, 1), got {dispersion!r}")
    if n is not None:
        if isinstance(n, bool) or not isinstance(n, (int, np.integer)) or n <= 0:
            raise ValueError(f"n must be a positive integer, got {n!r}")
        return int(n), mean_radius(volume, int(n))
    if isinstance(rbar, bool) or not (isinstance(rbar, (int, float, np.integer, np.floating))
                                      and np.isfinite(rbar) and rbar > 0):
        raise ValueError(f"rbar must be a positive length in m, got {rbar!r}")
    n = int(round(RCP_FRACTION * volume / (4.0 / 3.0 * np.pi * rbar**3)))
    if n < 1:
        raise ValueError(f"rbar = {rbar:g} m is too large for a container of {volume:g} m^3 (no element fits)")
    return n, float(rbar)


def _initial_positions(sdf, lo, hi, r, rng, max_draws=200):
    """Centres uniform over the region where each whole sphere fits."""
    n = len(r)
    x = np.empty((n, 3))
    todo = np.arange(n)
    for _ in range(max_draws):
        cand = lo + (hi - lo) * rng.random((len(todo), 3))
        ok = sdf(cand) <= -r[todo]
        x[todo[ok]] = cand[ok]
        todo = todo[~ok]
        if len(todo) == 0:
            return x
    # a small or tight container: a sphere inside lies inside the bounding box shrunk by its radius, so draw
    # there (only the elements the plain draws did not place; packings that did not need it are unchanged)
    room = (hi - lo)[None, :] - 2 * r[todo, None]
    if np.any(room < 0):
        raise ValueError(
            f"{int(np.sum(np.any(room < 0, axis=1)))} of {n} elements are larger than the container (radii up "
            f"to {r.max():.3g} rbar): they do not fit; choose a smaller rbar or a larger n")
    for _ in range(20 * max_draws):
        cand = lo + r[todo, None] + room * rng.random((len(todo), 3))
        ok = sdf(cand) <= -r[todo]
        x[todo[ok]] = cand[ok]
        room, todo = room[~ok], todo[~ok]
        if len(todo) == 0:
            return x
    raise ValueError(
        f"{len(todo)} of {n} elements found no place inside the container after {21 * max_draws} draws: "
        f"the radii (up to {r.max():.3g} rbar) do not fit; choose a smaller rbar or a larger n")


@numba.njit(cache=True, fastmath=False)
def _pair_forces(x, r, pairs, f):  # pragma: no cover - compiled
    """Add the pair-overlap forces to ``f`` (zeroed here); return the pair energy 1/2 sum delta^2."""
    f[:] = 0.0
    energy = 0.0
    for k in range(pairs.shape[0]):
        i, j = pairs[k, 0], pairs[k, 1]
        dx, dy, dz = x[j, 0] - x[i, 0], x[j, 1] - x[i, 1], x[j, 2] - x[i, 2]
        dist = np.sqrt(dx * dx + dy * dy + dz * dz)
        delta = r[i] + r[j] - dist
        if delta > 0.0:
            energy += 0.5 * delta * delta
            w = delta / max(dist, 1e-12)
            f[j, 0] += w * dx
            f[j, 1] += w * dy
            f[j, 2] += w * dz
            f[i, 0] -= w * dx
            f[i, 1] -= w * dy
            f[i, 2] -= w * dz
    return energy


@numba.njit(cache=True)
def _cell_order(x, cell):  # pragma: no cover - compiled
    """Cell of each point on a grid of spacing ``cell``: (order sorting points by cell, sorted cell ids,
    grid shape)."""
    n = x.shape[0]
    lo = np.empty(3)
    nc = np.empty(3, dtype=np.int64)
    for k in range(3):
        lo[k] = x[:, k].min()
        nc[k] = int((x[:, k].max() - lo[k]) / cell) + 1
    cid = np.empty(n, dtype=np.int64)
    for i in range(n):
        ix = int((x[i, 0] - lo[0]) / cell)
        iy = int((x[i, 1] - lo[1]) / cell)
        iz = int((x[i, 2] - lo[2]) / cell)
        cid[i] = ix + nc[0] * (iy + nc[1] * iz)
    order = np.argsort(cid, kind="mergesort")
    return order, cid[order], nc


@numba.njit(cache=True)
def _cell_pairs(x, r, skin, cid, nc):  # pragma: no cover - compiled
    """Pairs ``i < j`` with ``|x_i - x_j| < r_i + r_j + skin``; points sorted by cell id ``cid``."""
    n = x.shape[0]
    ncell = nc[0] * nc[1] * nc[2]
    start = np.zeros(ncell + 1, dtype=np.int64)
    for i in range(n):
        start[cid[i] + 1] += 1
    for c in range(ncell):
        start[c + 1] += start[c]
    counts = np.zeros(n, dtype=np.int64)
    for sweep in range(2):
        if sweep == 1:
            offs = np.zeros(n + 1, dtype=np.int64)
            for i in range(n):
                offs[i + 1] = offs[i] + counts[i]
            pairs = np.empty((offs[n], 2), dtype=np.int64)
            fill = offs[:-1].copy()
        for i in range(n):
            c = cid[i]
            iz = c // (nc[0] * nc[1])
            iy = (c // nc[0]) % nc[1]
            ix = c % nc[0]
            for dz in range(-1, 2):
                jz = iz + dz
                if jz < 0 or jz >= nc[2]:
                    continue
                for dy in range(-1, 2):
                    jy = iy + dy
                    if jy < 0 or jy >= nc[1]:
                        continue
                    for dx in range(-1, 2):
                        jx = ix + dx
                        if jx < 0 or jx >= nc[0]:
                            continue
                        cj = jx + nc[0] * (jy + nc[1] * jz)
                        for j in range(max(start[cj], i + 1), start[cj + 1]):
                            d0 = x[j, 0] - x[i, 0]
                            d1 = x[j, 1] - x[i, 1]
                            d2 = x[j, 2] - x[i, 2]
                            lim = r[i] + r[j] + skin
                            if d0 * d0 + d1 * d1 + d2 * d2 < lim * lim:
                                if sweep == 0:
                                    counts[i] += 1
                                else:
                                    pairs[fill[i], 0] = i
                                    pairs[fill[i], 1] = j
                                    fill[i] += 1
    return pairs


@numba.njit(cache=True)
def _fire_step(x, v, f, keep, mix, dt):  # pragma: no cover - compiled
    """``v <- keep v + mix f``, then the semi-implicit Euler step ``v += dt f``, ``x += dt v``, in one pass."""
    for i in range(x.shape[0]):
        for k in range(3):
            vik = keep * v[i, k] + mix * f[i, k] + dt * f[i, k]
            v[i, k] = vik
            x[i, k] += dt * vik


@numba.njit(cache=True)
def _fire_sums(f, v, x, x_ref):  # pragma: no cover - compiled
    """f.v, |f|^2, |v|^2, max_i |f_i|^2, max_i |x_i - x_ref_i|^2 in one pass (no BLAS threads)."""
    fv = ff = vv = fmax2 = dmax2 = 0.0
    for i in range(f.shape[0]):
        fi2 = 0.0
        di2 = 0.0
        for k in range(3):
            fv += f[i, k] * v[i, k]
            fi2 += f[i, k] * f[i, k]
            vv += v[i, k] * v[i, k]
            d = x[i, k] - x_ref[i, k]
            di2 += d * d
        ff += fi2
        fmax2 = max(fmax2, fi2)
        dmax2 = max(dmax2, di2)
    return fv, ff, vv, fmax2, dmax2


def _forces(x, r, pairs, frame, near, f, wall=None):
    """Forces ``-dE/dx`` (into ``f``) and the energy ``E`` of pair overlaps and wall penetrations.

    Only the elements in ``near`` can touch a wall (see the Verlet update in :func:`pack`).  ``wall``: the
    container's wall list for them (``x -> (sdf, gradient)``, in rbar units), or ``None`` to ask ``frame``
    (the container in rbar units) its distance and gradient.
    """
    energy = _pair_forces(x, r, pairs, f)
    if len(near):
        if wall is None:
            pen = frame.sdf(x[near]) + r[near]
            hit = pen > 0
            near, pen = near[hit], pen[hit]
            grad = sdf_gradient_of(frame, x[near]) if len(near) else None
        else:
            s, g = wall(x[near])
            pen = s + r[near]
            hit = pen > 0
            near, pen, grad = near[hit], pen[hit], g[hit]
        if len(near):
            f[near] -= pen[:, None] * grad
            energy += 0.5 * float(pen @ pen)
    return energy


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
    """
    from .domain import Domain

    if isinstance(seed, bool) or not isinstance(seed, (int, np.integer)) or seed < 0:
        raise ValueError(f"seed must be an integer >= 0, got {seed!r}")
    if isinstance(max_iter, bool) or not (isinstance(max_iter, (int, np.integer)) and max_iter >= 1):
        raise ValueError(f"max_iter must be a positive integer (iterations of the minimisation), got {max_iter!r}")
    for name, v, lo, hi in (("ftol", ftol, 0.0, np.inf), ("etol", etol, 0.0, 1.0), ("skin", skin, 0.0, np.inf)):
        if isinstance(v, bool) or not isinstance(v, (int, float, np.integer, np.floating)) \
                or not (np.isfinite(v) and lo <= v < hi) or (name == "ftol" and v == 0):
            valid = "(0, inf)" if name == "ftol" else f"[{lo:g}, {hi:g})"
            raise ValueError(f"{name} must be a finite number in {valid}, got {v!r}")
    n, rbar = _check_inputs(container, n, rbar, dispersion)
    t0 = time.perf_counter()
    rng = np.random.default_rng(seed)
    frame = _in_rbar_units(container, rbar)
    lo, hi = (np.asarray(b, float) for b in frame.bounds)
    sdf = frame.sdf

    def wall_list(p, skin_rbar, d):  # the container's own wall list for the elements at p, if it has one
        return frame.near(p, skin_rbar, d) if hasattr(frame, "near") else None

    r = 1.0 + dispersion * (rng.random(n) - 0.5)
    x = _initial_positions(sdf, lo, hi, r, rng)

    # FIRE parameters (Bitzek et al. 2006), unit masses, time in units of the contact period
    dt, dt_max, alpha, alpha0, n_pos = 0.1, 1.0, 0.1, 0.1, 0
    v = np.zeros_like(x)
    f = np.zeros_like(x)
    cell = 2 * r.max() + skin
    ids = np.arange(n)  # original index of the element in each slot (slots are kept sorted by cell)
    x_ref, pairs, dmax2 = None, None, 0.0
    # with a wall list: each element's signed distance at its last exact query and how far it has moved since,
    # so that elements provably deep inside are not asked again
    d_known, moved = None, np.zeros(n)
    it, fmax, energy_ref, stalled, check_every = 0, np.inf, None, False, 50
    bar = _progress(progress, max_iter, n)
    for it in range(1, max_iter + 1):
        if x_ref is None or dmax2 > (0.5 * skin) ** 2:
            # Verlet list from a cell grid; elements re-ordered by cell so that neighbours sit close in memory
            if d_known is not None:
                moved += np.linalg.norm(x - x_ref, axis=1)  # how far each element went since the last rebuild
            order, cid, nc = _cell_order(x, cell)
            x, r, v, f, ids = x[order], r[order], v[order], f[order], ids[order]
            pairs = _cell_pairs(x, r, skin, cid, nc)
            x_ref = x.copy()
            # sdf is 1-Lipschitz and no element moves more than skin/2 before the next rebuild, so only
            # these can reach the wall until then
            if not hasattr(frame, "near"):
                d = sdf(x)
            elif d_known is None:
                d = d_known = sdf(x)
            else:  # an upper bound d_known + moved (sdf is 1-Lipschitz); exact where it might be near a wall
                d_known, moved = d_known[order], moved[order]
                ask = np.nonzero(d_known + moved + r > -0.5 * skin)[0]
                d_known[ask], moved[ask] = sdf(x[ask]), 0.0
                d = d_known + moved
            near = np.nonzero(d + r > -0.5 * skin)[0]
            wall = wall_list(x[near], skin, d[near]) if len(near) else None
        energy = _forces(x, r, pairs, frame, near, f, wall)
        power, ff, vv, fmax2, dmax2 = _fire_sums(f, v, x, x_ref)
        fmax = float(np.sqrt(fmax2))
        if fmax < ftol:
            break
        if it % check_every == 0:
            if bar is not None:
                bar.update(check_every)
                bar.set_postfix(energy=f"{energy:.3e}")
            if energy_ref is not None and energy > (1.0 - etol) * energy_ref:
                stalled = True
                break
            energy_ref = energy
        if power > 0:  # FIRE's mixing v <- (1 - alpha) v + alpha |v| f / |f|, with the step that follows
            keep, mix = 1.0 - alpha, alpha * np.sqrt(vv / ff)
            n_pos += 1
            if n_pos > 5:
                dt, alpha = min(dt * 1.1, dt_max), alpha * 0.99
        else:  # uphill: stop, and take a shorter step
            keep, mix = 0.0, 0.0
            dt, alpha, n_pos = dt * 0.5, alpha0, 0
        _fire_step(x, v, f, keep, mix, dt)
    if bar is not None:
        bar.close()
    converged = bool(fmax < ftol or stalled)
    if not converged:
        warnings.warn(f"packing of {n} elements stopped at max_iter = {max_iter} before settling (largest "
                      f"residual force {fmax:.2e} rbar, energy {energy / max(n, 1):.2e} rbar^2 per element); "
                      "raise max_iter or accept the overlaps reported in the quality report", RuntimeWarning,
                      stacklevel=2)
    x_out, r_out = np.empty_like(x), np.empty_like(r)
    x_out[ids], r_out[ids] = x, r
    x, r = _project_inside(_Rescaled(container, rbar), x_out, r_out)  # inside the solid as given
    stats = PackingStats(n, rbar, it, converged, fmax, float(energy / max(n, 1)), time.perf_counter() - t0)
    return Domain(x=x * rbar, r=r * rbar, meta={"packing": stats.as_dict(), "seed": int(seed),
                                                  "dispersion": float(dispersion),
                                                  "container_volume_m3": float(container.volume)})


CANONICAL_GRID = 2.0**-20  # [rbar]: the container's lengths in units of rbar are rounded to multiples of it


def _in_rbar_units(container, rbar):
    """The container in units of ``rbar``, its lengths rounded to multiples of :data:`CANONICAL_GRID`: the
    same solid at any scale gives the same bits, so the quench (chaotic: a last-bit difference grows ~e-fold
    every 6.5 iterations to per-cent differences in the positions) gives the same packing, to round-off.  The
    rounding moves the walls by at most 2**-21 rbar; the final projection puts every sphere inside the solid
    as given.  A container without ``scaled`` is divided by rbar at each query instead."""
    if callable(getattr(container, "scaled", None)):
        return container.scaled(1.0 / rbar, CANONICAL_GRID)
    return _Rescaled(container, rbar)


class _Rescaled:
    """A container seen in units of ``rbar``: each query scaled to metres and back."""

    def __init__(self, container, rbar):
        self.container, self.rbar = container, rbar
        self.bounds = tuple(np.asarray(b, float) / rbar for b in container.bounds)
        if hasattr(container, "sdf_gradient"):
            self.sdf_gradient = lambda p: container.sdf_gradient(p * rbar)
        if hasattr(container, "near"):
            self.near = self._near

    def sdf(self, p):
        return self.container.sdf(p * self.rbar) / self.rbar

    def _near(self, p, skin, d):
        local = self.container.near(p * self.rbar, skin * self.rbar, d * self.rbar)

        def wall(q):
            s_m, g = local(q * self.rbar)
            return s_m / self.rbar, g

        return wall


def _project_inside(frame, x, r, rounds=100):
    """Move every element whose sphere pokes out back inside ``frame`` (a container in rbar units):
    ``sdf(x_i) <= -r_i`` for all i.

    Each round steps the protruding elements along the gradient by their protrusion and a margin.  In a wedge
    between two faces (the corners of a box, the edges of a CAD part) the steps alternate between the faces and
    the protrusion falls by |cos| of the angle between their normals a round: a right angle takes two rounds,
    an acute wedge more; after ``rounds`` rounds the margin grows threefold a round (to 1e-3 rbar at most)
    until every element is in."""
    x = x.copy()
    margin = 1e-9
    for k in range(rounds + 20):
        pen = frame.sdf(x) + r
        out = np.nonzero(pen > -margin)[0]
        if len(out) == 0:
            return x, r
        if k >= rounds:
            margin = min(3.0 * margin, 1e-3)
        x[out] -= (pen[out] + 2 * margin)[:, None] * sdf_gradient_of(frame, x[out])
    pen = frame.sdf(x) + r
    if np.any(pen > 0):
        raise RuntimeError(f"{int(np.sum(pen > 0))} elements could not be moved inside the container "
                           f"(largest protrusion {pen.max():.3g} rbar): is its signed distance exact inside?")
    return x, r


def _progress(enabled, total, n):
    if not enabled:
        return None
    from tqdm import tqdm

    return tqdm(total=total, desc=f"packing {n} elements", unit="it", leave=False)
