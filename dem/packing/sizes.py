"""The elements' sizes and first places: eq. (1) between count and mean radius, the radii's draw, and centres
drawn where each whole sphere fits."""

from __future__ import annotations

import numpy as np

from common.checks import number

RCP_FRACTION = 0.63  # eq. (1)


def mean_radius(volume_m3: float, n: int, fraction: float = RCP_FRACTION) -> float:
    """Eq. (1): mean radius [m] that puts ``n`` elements in ``volume_m3`` at volume fraction ``fraction``."""
    volume_m3 = number(volume_m3, "volume_m3", "m^3", lo=0.0, open_lo=True)
    n = number(n, "n", "-", lo=1, integer=True)
    fraction = number(fraction, "fraction (packing fraction)", "-", lo=0.0, hi=1.0, open_lo=True)
    return float((fraction * volume_m3 / (4.0 / 3.0 * np.pi * n)) ** (1.0 / 3.0))


def element_size(container, n, rbar) -> tuple[int, float]:
    """``(n, rbar [m])`` for ``container`` from exactly one of the element count ``n`` (eq. 1 gives ``rbar``)
    or the mean radius ``rbar`` [m] (``n = round(0.63 V / (4/3 pi rbar^3))``); a TypeError unless
    ``container`` has ``volume``, ``bounds`` and ``sdf``, a ValueError for a count or radius that is not
    valid."""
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
    if n is not None:
        n = number(n, "n", "-", lo=1, integer=True)
        return n, mean_radius(volume, n)
    rbar = number(rbar, "rbar", "m", lo=0.0, open_lo=True)
    n = int(round(RCP_FRACTION * volume / (4.0 / 3.0 * np.pi * rbar**3)))
    if n < 1:
        raise ValueError(f"rbar = {rbar:g} m is too large for a container of {volume:g} m^3 (no element fits)")
    return n, rbar


def initial_positions(sdf, lo, hi, r, rng, max_draws=200, distances: bool = False):
    """Centres uniform over the region where each whole sphere fits (``distances``: and the signed distance
    ``sdf`` gave each, ``(x, d)``)."""
    n = len(r)
    x = np.empty((n, 3))
    d = np.empty(n)
    todo = np.arange(n)
    for _ in range(max_draws):
        cand = lo + (hi - lo) * rng.random((len(todo), 3))
        s = sdf(cand)
        ok = s <= -r[todo]
        x[todo[ok]], d[todo[ok]] = cand[ok], s[ok]
        todo = todo[~ok]
        if len(todo) == 0:
            return (x, d) if distances else x
    # a small or tight container: a sphere inside lies inside the bounding box shrunk by its radius, so draw
    # there (only the elements the plain draws did not place; packings that did not need it are unchanged)
    room = (hi - lo)[None, :] - 2 * r[todo, None]
    if np.any(room < 0):
        raise ValueError(
            f"{int(np.sum(np.any(room < 0, axis=1)))} of {n} elements are larger than the container (radii up "
            f"to {r.max():.3g} rbar): they do not fit; choose a smaller rbar or a larger n")
    for _ in range(20 * max_draws):
        cand = lo + r[todo, None] + room * rng.random((len(todo), 3))
        s = sdf(cand)
        ok = s <= -r[todo]
        x[todo[ok]], d[todo[ok]] = cand[ok], s[ok]
        room, todo = room[~ok], todo[~ok]
        if len(todo) == 0:
            return (x, d) if distances else x
    raise ValueError(
        f"{len(todo)} of {n} elements found no place inside the container after {21 * max_draws} draws: "
        f"the radii (up to {r.max():.3g} rbar) do not fit; choose a smaller rbar or a larger n")

