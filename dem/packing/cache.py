"""Packings kept on disk for the other points of a sweep: the same packing is not computed twice.

A sweep's models share their packings: ``dem-paper`` and ``dem-laguerre`` at the same size and seed pack the
same container with the same seed, and a quench gives the same bits every time.  While the runner computes a
sweep it names a folder for the results its points share (:mod:`common.kept`); then :func:`dem.pack` keeps
each packing in its ``packings/`` (``<out>/cache/kept/packings``) and gives a later request for the same
packing the one kept (on another worker process too).  Without that folder nothing is read or written.

The key of a packing is everything it depends on: the container (its type, bounds, volume and signed
distance at 256 fixed points: what tells two solids apart without pickling them), the element count and mean
radius, the dispersion, the seed, the quench's options, and the code that packs (the sources of ``dem`` and
``common``, the numpy and numba versions).  A packing read back carries the wall time of the quench that made
it in ``meta["reused_packing_s"]``: a point's wall time then counts it as if the point had packed
(:func:`reused_packing_s`), so that one model is not charged for another's packing.
"""

from __future__ import annotations

import hashlib
import json
from pathlib import Path

import numpy as np

from common import kept

#: the points at which a container's signed distance is part of its key (fractions of its bounding box)
_PROBES = np.random.default_rng(20161225).uniform(-0.05, 1.05, (256, 3))


def folder() -> Path | None:
    """The folder packings are kept in, or None (no sweep asked for one)."""
    return kept.folder("packings")


def key(container, n: int, rbar: float, options: dict) -> str | None:
    """The packing's key (hex), or None where the container cannot be told apart (no bounds or distance)."""
    try:
        lo, hi = (np.asarray(b, dtype=float) for b in container.bounds)
        volume = float(container.volume)
        sdf = np.asarray(container.sdf(lo + (hi - lo) * _PROBES), dtype=float)
    except Exception:  # a container the packer takes but that cannot be probed here: not kept
        return None
    h = hashlib.sha256(kept.code_hash("dem", "common").encode())
    h.update(f"{type(container).__module__}.{type(container).__qualname__}".encode())
    for a in (lo, hi, np.array([volume, float(rbar)]), sdf):
        h.update(np.ascontiguousarray(a, dtype=float).tobytes())
    h.update(json.dumps({"n": int(n), **options}, sort_keys=True).encode())
    return h.hexdigest()[:32]


def load(where: Path, name: str):
    """The packing kept under ``name``, or None (none, or unreadable)."""
    from ..domain import Domain

    got = kept.read(where, name)
    if got is None or not {"x", "r"} <= got[0].keys() or "wall_s" not in got[1].get("packing", {}):
        return None
    arrays, meta = got
    meta["reused_packing_s"] = float(meta["packing"]["wall_s"])
    return Domain(x=arrays["x"], r=arrays["r"], meta=meta)


def store(where: Path, name: str, domain) -> None:
    """Keep ``domain`` (a fresh packing) under ``name``, atomically (a failure to write is not an error)."""
    kept.write(where, name, {"x": domain.x, "r": domain.r}, domain.meta)


def reused_packing_s(domain) -> float:
    """The wall time [s] of the quench that made ``domain`` when it was read back from the kept packings (what
    a point's wall time adds for it), else 0."""
    return float(getattr(domain, "meta", {}).get("reused_packing_s", 0.0))
