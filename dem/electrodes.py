"""Choosing electrode elements: by a named face of the container, or by a predicate on positions."""

from __future__ import annotations

import numpy as np

#: relative tolerance of "touching a face": the packing leaves wall elements at ``r_i (1 + 1e-9)`` or nearer
FACE_TOL = 0.01


def on_face(domain, container, face: str, tol: float = FACE_TOL) -> np.ndarray:
    """Indices of the elements touching ``face``: distance to the face <= ``(1 + tol) r_i``.

    This is the paper's rule: potentials are "applied to nodes", the elements at the ends.  On our rod
    packings the selected centres lie on average 1.00 rbar from their face (``make rod``), as the paper's
    reference length ``l - 2 rbar`` assumes.
    """
    if isinstance(tol, bool) or not isinstance(tol, (int, float, np.integer, np.floating)) \
            or not (np.isfinite(tol) and 0 <= tol < 1):
        raise ValueError(f"tol must be in [0, 1), got {tol!r}")
    d = container.face_distance(face, domain.x)
    idx = np.nonzero(d <= (1.0 + tol) * domain.r)[0]
    if idx.size == 0:
        raise ValueError(f"no element touches face {face!r} (tolerance {tol}): is it a face of this solid?")
    return idx


def where(domain, predicate) -> np.ndarray:
    """Indices of the elements whose centre satisfies ``predicate(x (n, 3)) -> (n,) bool``."""
    if not callable(predicate):
        raise TypeError(f"predicate must be a function x (n, 3) -> (n,) bool, got {type(predicate).__name__}")
    mask = np.asarray(predicate(domain.x))
    if mask.shape != (domain.n,) or mask.dtype != bool:
        raise ValueError(f"predicate must return a boolean array of shape ({domain.n},), got "
                         f"{mask.shape} {mask.dtype}")
    idx = np.nonzero(mask)[0]
    if idx.size == 0:
        raise ValueError("the predicate selects no element")
    return idx
