"""Packings kept on disk for the other points of a sweep: the same packing is not computed twice.

A sweep's models share their packings: ``dem-paper`` and ``dem-laguerre`` at the same size and seed pack the
same container with the same seed, and a quench gives the same bits every time.  While the runner computes a
sweep it names a folder (``<out>/cache/packings``) in the environment variable :data:`ENV`; then
:func:`dem.pack` keeps each packing there and gives a later request for the same packing the one kept (on
another worker process too).  Without the variable nothing is read or written.

The key of a packing is everything it depends on: the container (its type, bounds, volume and signed
distance at 256 fixed points: what tells two solids apart without pickling them), the element count and mean
radius, the dispersion, the seed, the quench's options, and the code that packs (the sources of ``dem`` and
``common``, the numpy and numba versions).  A packing read back carries the wall time of the quench that made
it in ``meta["reused_packing_s"]``: a point's wall time then counts it as if the point had packed
(:func:`reused_packing_s`), so that one model is not charged for another's packing.
"""

from __future__ import annotations

import functools
import hashlib
import json
import os
from pathlib import Path

import numpy as np

from common.files import atomic_path

#: the environment variable naming the folder of kept packings (set by the sweep runner)
ENV = "DEMFEM_PACKING_CACHE"
#: the points at which a container's signed distance is part of its key (fractions of its bounding box)
_PROBES = np.random.default_rng(20161225).uniform(-0.05, 1.05, (256, 3))


def folder() -> Path | None:
    """The folder packings are kept in, or None (no sweep asked for one)."""
    value = os.environ.get(ENV, "")
    return Path(value) if value else None


@functools.cache
def _code() -> str:
    """The packer's code and numerical dependencies, hashed."""
    import numba

    h = hashlib.sha256(f"numpy {np.__version__}; numba {numba.__version__}".encode())
    root = Path(__file__).resolve().parents[2]
    for package in ("dem", "common"):
        for path in sorted((root / package).rglob("*.py")):
            h.update(str(path.relative_to(root)).encode())
            h.update(path.read_bytes())
    return h.hexdigest()


def key(container, n: int, rbar: float, options: dict) -> str | None:
    """The packing's key (hex), or None where the container cannot be told apart (no bounds or distance)."""
    try:
        lo, hi = (np.asarray(b, dtype=float) for b in container.bounds)
        volume = float(container.volume)
        sdf = np.asarray(container.sdf(lo + (hi - lo) * _PROBES), dtype=float)
    except Exception:  # a container the packer takes but that cannot be probed here: not kept
        return None
    h = hashlib.sha256(_code().encode())
    h.update(f"{type(container).__module__}.{type(container).__qualname__}".encode())
    for a in (lo, hi, np.array([volume, float(rbar)]), sdf):
        h.update(np.ascontiguousarray(a, dtype=float).tobytes())
    h.update(json.dumps({"n": int(n), **options}, sort_keys=True).encode())
    return h.hexdigest()[:32]


def load(where: Path, name: str):
    """The packing kept under ``name``, or None (none, or unreadable)."""
    from ..domain import Domain

    path = where / f"{name}.npz"
    try:
        with np.load(path, allow_pickle=False) as z:
            x, r, meta = z["x"], z["r"], json.loads(str(z["meta_json"]))
    except (OSError, ValueError, KeyError):
        return None
    meta["reused_packing_s"] = float(meta["packing"]["wall_s"])
    return Domain(x=x, r=r, meta=meta)


def store(where: Path, name: str, domain) -> None:
    """Keep ``domain`` (a fresh packing) under ``name``, atomically (a failure to write is not an error)."""
    try:
        where.mkdir(parents=True, exist_ok=True)
        with atomic_path(where / f"{name}.npz") as tmp, open(tmp, "wb") as fh:
            np.savez(fh, x=domain.x, r=domain.r, meta_json=np.array(json.dumps(domain.meta)))
    except OSError:
        pass


def reused_packing_s(domain) -> float:
    """The wall time [s] of the quench that made ``domain`` when it was read back from the kept packings (what
    a point's wall time adds for it), else 0."""
    return float(getattr(domain, "meta", {}).get("reused_packing_s", 0.0))
