"""Refinement studies: observed order of convergence and Richardson extrapolation.

Given a quantity ``Q(h)`` on at least three meshes (sizes ``h`` [m], coarse to fine), the successive
differences ``|Q_i - Q_{i+1}| ~ C h_i^p`` give the observed order ``p`` as the slope of
``np.polyfit(log h_i, log |Q_i - Q_{i+1}|, 1)``; Richardson extrapolation of the two finest values

    Q_inf = Q_f + (Q_f - Q_c) / ((h_c / h_f)^p - 1)

estimates the limit, and ``|Q_inf - Q_f|`` the error of the finest value.  The estimate is only as good as
the asymptotic regime: ``asymptotic`` says whether the differences shrink monotonically and the orders of
the individual pairs agree within 0.5 with the fitted one.  With an exact value known, :func:`fit_order`
gives the order of the errors themselves.
"""

from __future__ import annotations

import time
from collections.abc import Callable
from dataclasses import dataclass, field

import numpy as np


@dataclass
class Refinement:
    """Result of a refinement study of one quantity."""

    h: np.ndarray                 #: mesh sizes, coarse to fine [m]
    values: np.ndarray            #: the quantity on each mesh (its own unit)
    order: float                  #: observed order p
    extrapolated: float           #: Richardson-extrapolated value
    error_estimate: float         #: |extrapolated - finest value|, estimated error of the finest value
    asymptotic: bool              #: monotone differences and consistent pairwise orders
    extra: dict[str, np.ndarray] = field(default_factory=dict)  #: e.g. ndofs, wall_s per mesh

    @property
    def rel_error_estimate(self) -> float:
        """``error_estimate / |extrapolated|``."""
        return float(self.error_estimate / abs(self.extrapolated))

    def table(self, name: str = "value", scale_h: float = 1e3, h_unit: str = "mm") -> str:
        """Markdown table: h, extra columns, value, difference to the extrapolated value."""
        cols = ["h [" + h_unit + "]", *self.extra, name, "Q - Q_inf (rel.)"]
        lines = ["| " + " | ".join(cols) + " |", "|" + "---|" * len(cols)]
        for i, (h, v) in enumerate(zip(self.h, self.values, strict=True)):
            ex = [f"{self.extra[k][i]:.4g}" for k in self.extra]
            rel = (v - self.extrapolated) / abs(self.extrapolated)
            lines.append("| " + " | ".join([f"{h * scale_h:.4g}", *ex, f"{v:.8g}", f"{rel:+.2e}"]) + " |")
        lines.append(f"\nobserved order p = {self.order:.2f}; Richardson Q_inf = {self.extrapolated:.8g} "
                     f"+- {self.error_estimate:.2g} (rel. {self.rel_error_estimate:.1e}); "
                     f"asymptotic: {self.asymptotic}")
        return "\n".join(lines)


def fit_order(h, err) -> float:
    """Slope of ``log |err|`` against ``log h`` (least squares)."""
    return float(np.polyfit(np.log(np.asarray(h, float)), np.log(np.abs(np.asarray(err, float))), 1)[0])


def refinement_study(h, values, **extra) -> Refinement:
    """Observed order and Richardson extrapolation from values on >= 3 meshes.

    Parameters
    ----------
    h
        Mesh sizes [m], strictly decreasing.
    values
        The quantity on each mesh.
    **extra
        Per-mesh columns kept for the table (e.g. ``ndofs=[...]``, ``wall_s=[...]``).
    """
    h, q = np.asarray(h, float), np.asarray(values, float)
    if h.shape != q.shape or len(h) < 3:
        raise ValueError(f"need >= 3 meshes with one value each, got {len(h)} sizes and {len(q)} values")
    if np.any(np.diff(h) >= 0) or np.any(h <= 0):
        raise ValueError(f"mesh sizes must be positive and strictly decreasing, got {h.tolist()}")
    d = np.abs(np.diff(q))
    if np.any(d == 0):
        raise ValueError("two successive meshes give the same value: no convergence information")
    p = fit_order(h[:-1], d)
    pairwise = np.log(d[:-1] / d[1:]) / np.log(h[:-2] / h[1:-1])
    asymptotic = bool(np.all(d[1:] < d[:-1]) and np.all(np.abs(pairwise - p) < 0.5))
    r = h[-2] / h[-1]
    q_inf = q[-1] + (q[-1] - q[-2]) / (r**p - 1.0)
    return Refinement(h, q, p, float(q_inf), float(abs(q_inf - q[-1])), asymptotic,
                      {k: np.asarray(v) for k, v in extra.items()})


def run_refinement(quantity: Callable[[float], float], h) -> Refinement:
    """Evaluate ``quantity(h)`` on each size (timing each) and study the result."""
    values, wall = [], []
    for hi in h:
        t0 = time.perf_counter()
        values.append(float(quantity(hi)))
        wall.append(time.perf_counter() - t0)
    return refinement_study(h, values, wall_s=wall)
