"""Shared helpers of the thermal cases: DEM values at points and along lines, profile plots, field pictures.

Pure numpy functions turn element values into the quantities the cases compare with FEM:

- :func:`point_value`: a DEM field at a point (least-squares linear fit over the elements near it);
- :func:`binned`: weighted bin means of an element field along one coordinate (the DEM "profile");
- :func:`slope`: least-squares gradient of an element field along one coordinate within a window.

The plotting functions render off-screen (matplotlib, Agg backend, imported inside them) and write PNGs
atomically: :func:`profile_plot` (DEM bins beside FEM lines), :func:`history_plot` (a quantity vs time),
:func:`field_picture` (3-D scatter of the elements coloured by a field, optionally cut by a plane).
"""

from __future__ import annotations

import numpy as np

from dem.io import atomic_path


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


# -- plots ------------------------------------------------------------------------------------------------
def _plt():
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    return plt


def _save(fig, path) -> None:
    with atomic_path(path) as tmp:
        fig.savefig(tmp, format="png", dpi=110)
    _plt().close(fig)


def profile_plot(path, dem: list, fem: list, xlabel: str, ylabel: str, title: str = "", shade=None,
                 xscale: float = 1e3) -> None:
    """DEM bin means (``dem``: list of ``(label, x [m], y, style dict)``) beside FEM curves (``fem``: the same).

    ``shade``: ``(x0, x1)`` [m] greyed (e.g. the +-2 rbar window of the notch); x is plotted in mm.
    """
    plt = _plt()
    fig, ax = plt.subplots(figsize=(7, 4))
    if shade is not None:
        ax.axvspan(xscale * shade[0], xscale * shade[1], color="0.85", zorder=0)
    for label, xs, ys, style in fem:
        ax.plot(xscale * np.asarray(xs), ys, label=label, **({"color": "k", "lw": 1.2} | style))
    for label, xs, ys, style in dem:
        ax.plot(xscale * np.asarray(xs), ys, label=label, **({"marker": ".", "ls": "none", "ms": 4} | style))
    _finish(fig, ax, path, xlabel, ylabel, title)


def _finish(fig, ax, path, xlabel: str, ylabel: str, title: str) -> None:
    ax.set_xlabel(xlabel)
    ax.set_ylabel(ylabel)
    ax.grid(True, alpha=0.3)
    ax.legend(fontsize=7)
    ax.set_title(title, fontsize=9)
    fig.tight_layout()
    _save(fig, path)


def history_plot(path, curves: list, xlabel: str, ylabel: str, title: str = "") -> None:
    """Curves ``(label, t, y, style dict)`` against time (t in ms)."""
    plt = _plt()
    fig, ax = plt.subplots(figsize=(6, 4))
    for label, t, y, style in curves:
        ax.plot(1e3 * np.asarray(t), y, label=label, **style)
    _finish(fig, ax, path, xlabel, ylabel, title)


def field_picture(path, x: np.ndarray, r: np.ndarray, values: np.ndarray, label: str, title: str = "",
                  cut=None, cmap: str = "viridis", max_points: int = 30000, view=None) -> None:
    """3-D scatter of the elements (mm), coloured by ``values``, rendered off-screen.

    ``cut``: ``(axis, level [m])``: only the elements with ``x[:, axis] <= level`` are drawn, so that the
    inside of the solid shows (a half-model).  At most ``max_points`` elements are drawn (a fixed subsample).
    ``view``: ``(elevation, azimuth)`` of the camera [deg].
    """
    plt = _plt()
    keep = np.isfinite(values)
    if cut is not None:
        keep &= x[:, cut[0]] <= cut[1]
    idx = np.nonzero(keep)[0]
    if len(idx) > max_points:
        idx = np.sort(np.random.default_rng(0).choice(idx, max_points, replace=False))
    fig = plt.figure(figsize=(7, 5))
    ax = fig.add_subplot(projection="3d")
    xs = 1e3 * x[idx]
    size = 4.0 * (r[idx] / r.mean()) ** 2 * min(1.0, (3000 / max(len(idx), 1)) ** 0.5) * 3
    sc = ax.scatter(xs[:, 0], xs[:, 1], xs[:, 2], c=values[idx], s=size, cmap=cmap, depthshade=False,
                    linewidths=0)
    ext = xs.max(axis=0) - xs.min(axis=0)
    ax.set_box_aspect(np.maximum(ext, 0.05 * ext.max()))
    if view is not None:
        ax.view_init(*view)
    ax.set_xlabel("x (mm)")
    ax.set_ylabel("y (mm)")
    ax.set_zlabel("z (mm)")
    fig.colorbar(sc, ax=ax, shrink=0.6, label=label)
    ax.set_title(title, fontsize=9)
    fig.tight_layout()
    _save(fig, path)
