"""FIRE's compiled step and sums, and the forces of one iteration (pair overlaps and wall penetrations)."""

from __future__ import annotations

import numba
import numpy as np

from ..containers import sdf_gradient_of


@numba.njit(cache=True, nogil=True)
def fire_step(x, v, f, x_ref, keep, mix, dt):  # pragma: no cover - compiled
    """``v <- keep v + mix f``, then the semi-implicit Euler step ``v += dt f``, ``x += dt v``, in one pass;
    return ``max_i |x_i - x_ref_i|^2`` before the step (read in the same pass: the sums need not read the
    positions)."""
    dmax2 = 0.0
    for i in range(x.shape[0]):
        di2 = 0.0
        for k in range(3):
            d = x[i, k] - x_ref[i, k]
            di2 += d * d
            vik = keep * v[i, k] + mix * f[i, k] + dt * f[i, k]
            v[i, k] = vik
            x[i, k] += dt * vik
        dmax2 = max(dmax2, di2)
    return dmax2


@numba.njit(cache=True)
def fire_sums(f, v):  # pragma: no cover - compiled
    """f.v, |f|^2, |v|^2, max_i |f_i|^2 in one pass (no BLAS threads)."""
    fv = ff = vv = fmax2 = 0.0
    for i in range(f.shape[0]):
        fi2 = 0.0
        for k in range(3):
            fv += f[i, k] * v[i, k]
            fi2 += f[i, k] * f[i, k]
            vv += v[i, k] * v[i, k]
        ff += fi2
        fmax2 = max(fmax2, fi2)
    return fv, ff, vv, fmax2


@numba.njit(cache=True)
def _wall_hits(near, s, r, g, f, pen_out, hit_out):  # pragma: no cover - compiled
    """The elements ``near[k]`` whose spheres cross the wall (``pen = s[k] + r[near[k]] > 0``, ``s`` their
    signed distances): their indices and penetrations into ``hit_out``, ``pen_out`` (in order); with their
    gradients ``g`` given (a 2-d array), also ``f[near[k]] -= pen * g[k]`` (numpy's ``f[near] -= pen[:, None] *
    g``, element by element: the same bits).  Returns how many."""
    m = 0
    for k in range(near.shape[0]):
        i = near[k]
        pen = s[k] + r[i]
        if pen > 0:
            if g.ndim == 2:
                for c in range(3):
                    f[i, c] = f[i, c] - pen * g[k, c]
            pen_out[m] = pen
            hit_out[m] = i
            m += 1
    return m


@numba.njit(cache=True)
def _push(f, hit, pen, g):  # pragma: no cover - compiled
    """``f[hit] -= pen[:, None] * g`` element by element (the same bits)."""
    for k in range(hit.shape[0]):
        i = hit[k]
        for c in range(3):
            f[i, c] = f[i, c] - pen[k] * g[k, c]


_NO_GRADIENT = np.empty(0)


def forces(team, x, r, plist, frame, near, f, wall=None):
    """Forces ``-dE/dx`` (into ``f``) of pair overlaps and wall penetrations; return the walls' energy (the
    pairs' is ``plist.energy()``, from the same pass: the total is asked for only every few iterations).

    Only the elements in ``near`` can touch a wall (see the Verlet rebuild in :mod:`dem.packing.quench`).  ``wall``: the
    container's wall list for them (``x -> (sdf, gradient)``, in rbar units), or ``None`` to ask ``frame``
    (the container in rbar units) its distance and gradient.  On several threads the pair forces run beside
    the caller's distance queries, or, for a wall list that shares its points out (``shares_points``: a
    triangulated surface's, compiled), after them on all threads.
    """
    shared = wall is not None and team.k > 1 and getattr(wall, "shares_points", False)
    if shared:  # a wall list that shares its points out between the team's threads: it first, the pairs after
        s, g = wall(np.take(x, near, axis=0), team=team)
    handle = plist.start_forces(x, r, f)  # on the team's other threads, while this one asks the walls
    try:
        if len(near):
            if not shared:
                p = np.take(x, near, axis=0)
                s, g = (frame.sdf(p), None) if wall is None else wall(p)
    finally:
        if handle is not None:
            team.finish(handle)  # this thread's share of the pairs
    if not len(near):
        return 0.0
    # after the pairs (``f`` is theirs until then): the crossing spheres, pushed where their gradients are known
    pen, hit = np.empty(len(near)), np.empty(len(near), dtype=near.dtype)
    s = np.ascontiguousarray(s, dtype=float)  # (a user's container may answer in float32 or a list)
    m = _wall_hits(near, s, r, _NO_GRADIENT if g is None else g, f, pen, hit)
    pen, hit = pen[:m], hit[:m]
    if g is None and m:  # a primitive: its gradient at the crossing spheres only
        _push(f, hit, pen, np.ascontiguousarray(sdf_gradient_of(frame, np.take(x, hit, axis=0)), dtype=float))
    return 0.5 * float(pen @ pen)
