"""Choosing electrode elements: by a named face of the container, or by a predicate on positions."""

from __future__ import annotations

import numpy as np

from .contacts import DEFAULT_GAP


def on_face(domain, container, face: str, tol: float = DEFAULT_GAP) -> np.ndarray:
    """Indices of the elements touching ``face``: distance to the face <= ``(1 + tol) r_i``.

    This is the paper's rule (potentials "applied to nodes", the elements at the ends), with the same
    relative tolerance as the contact rule, so an element touches a face as it would touch a neighbour.
    """
    if not (np.isfinite(tol) and 0 <= tol < 1):
        raise ValueError(f"tol must be in [0, 1), got {tol!r}")
    d = container.face_distance(face, domain.x)
    idx = np.nonzero(d <= (1.0 + tol) * domain.r)[0]
    if idx.size == 0:
        raise ValueError(f"no element touches face {face!r} (tolerance {tol}): is it a face of this solid?")
    return idx


def where(domain, predicate) -> np.ndarray:
    """Indices of the elements whose centre satisfies ``predicate(x (n, 3)) -> (n,) bool``."""
    mask = np.asarray(predicate(domain.x))
    if mask.shape != (domain.n,) or mask.dtype != bool:
        raise ValueError(f"predicate must return a boolean array of shape ({domain.n},), got "
                         f"{mask.shape} {mask.dtype}")
    idx = np.nonzero(mask)[0]
    if idx.size == 0:
        raise ValueError("the predicate selects no element")
    return idx
