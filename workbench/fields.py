"""From element values to the quantities the cases compare with FEM (pure numpy).

- :func:`point_value`: a DEM field at a point (least-squares linear fit over the elements near it);
- :func:`binned`: weighted bin means of an element field along one coordinate (the DEM "profile");
- :func:`slope`: least-squares gradient of an element field along one coordinate within a window.
"""

from __future__ import annotations

import numpy as np


# -- element fields -> compared quantities ----------------------------------------------------------------
def point_value(x: np.ndarray, u: np.ndarray, point, radius: float, min_elements: int = 10) -> dict:
    """The element field ``u`` at ``point`` [m], three ways.

    ``fit``: the least-squares linear fit ``u ~ a + g . (x - point)`` over the elements whose centres lie
    within ``radius`` of ``point`` (at least the ``min_elements`` nearest), evaluated at the point (``a``);
    it extrapolates correctly to a point on the boundary, where all elements lie on one side.
    ``nearest``: the value of the element whose centre is nearest.  ``idw``: inverse-distance mean over the
    same elements as ``fit``.  Also returned: ``elements`` (how many were used) and ``distance_m`` (of the
    nearest centre).  Elements with a non-finite value (floating clusters) are ignored.
    """
    p = np.asarray(point, dtype=float).reshape(3)
    ok = np.isfinite(u)
    xs, us = x[ok], np.asarray(u, dtype=float)[ok]
    d = np.linalg.norm(xs - p, axis=1)
    order = np.argsort(d)
    k = max(int(np.sum(d <= radius)), min_elements)
    sel = order[:k]
    A = np.column_stack([np.ones(k), xs[sel] - p])
    coef, *_ = np.linalg.lstsq(A, us[sel], rcond=None)
    w = 1.0 / np.maximum(d[sel], 1e-12)
    return {"fit": float(coef[0]), "nearest": float(us[order[0]]), "idw": float(np.sum(w * us[sel]) / w.sum()),
            "elements": int(k), "distance_m": float(d[order[0]])}


def binned(coord: np.ndarray, values: np.ndarray, edges: np.ndarray, weights: np.ndarray | None = None):
    """Weighted means of ``values`` in the bins ``edges`` of ``coord``: ``(centres, means, counts)``.

    Empty bins give NaN.  ``weights`` default to 1 (the thermal cases pass the element volumes
    ``V_i / f_vi``, so that a temperature bin mean is the bin's heat content over its heat capacity).
    """
    w = np.ones_like(coord) if weights is None else np.asarray(weights, dtype=float)
    ok = np.isfinite(values)
    k = np.digitize(coord[ok], edges) - 1
    inside = (k >= 0) & (k < len(edges) - 1)
    nb = len(edges) - 1
    sw = np.bincount(k[inside], w[ok][inside], nb)
    swv = np.bincount(k[inside], (w * np.where(ok, values, 0.0))[ok][inside], nb)
    counts = np.bincount(k[inside], minlength=nb)
    with np.errstate(invalid="ignore", divide="ignore"):
        means = np.where(sw > 0, swv / sw, np.nan)
    return 0.5 * (edges[1:] + edges[:-1]), means, counts


def slope(coord: np.ndarray, values: np.ndarray, centre: float, half_width: float,
          weights: np.ndarray | None = None) -> tuple[float, int]:
    """Least-squares slope of ``values`` against ``coord`` over ``|coord - centre| <= half_width``.

    Returns ``(slope, number of samples used)``; ``weights`` (e.g. FEM quadrature weights) weigh the fit.
    """
    sel = (np.abs(coord - centre) <= half_width) & np.isfinite(values)
    w = np.ones(int(sel.sum())) if weights is None else np.asarray(weights, dtype=float)[sel]
    xs, vs = coord[sel] - centre, values[sel]
    xm, vm = np.sum(w * xs) / w.sum(), np.sum(w * vs) / w.sum()
    return float(np.sum(w * (xs - xm) * (vs - vm)) / np.sum(w * (xs - xm) ** 2)), int(sel.sum())
