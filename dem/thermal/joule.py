"""Joule heating: the power released in each branch and how it is shared between elements (eqs. 11, 13).

Branch power (eq. 11): ``P_ij = eta du_ij w_ij`` [W], ``du_ij = u_i - u_j``, ``w_ij`` the current from ``i``
to ``j``, so ``P_ij = eta du_ij^2 / R_ij >= 0``.  *Our sharing rule*: each branch's power is split half and
half between its two elements, ``q_i = 1/2 sum_j P_ij``.  Every watt lands on exactly one element, so
``sum_i q_i = sum_ij P_ij = eta u^T K u = eta sum_e V_e I_e`` (``eta V I`` for two electrodes) to round-off.
Elements of floating clusters (NaN potential, zero current) get no power.

A branch between two bodies (:mod:`dem.bodies`) is three resistors in series: its first element's part, the
contact, its second element's part.  Each part's heat is released along it (the contact's at the interface,
half on each side of the thermal film) and reaches the branch's two ends as the branch's own thermal
resistances carry it: a source at thermal distance ``r`` from ``i`` on a branch of thermal resistance ``R``
gives ``(R - r) / R`` of itself to ``i`` and ``r / R`` to ``j``, the exact elimination of a node there.  A part
of thermal resistance ``R_i`` from ``i`` thus gives ``i`` the share ``1 - R_i / (2 R)``; the contact's two
halves ``(R_f + R_j) / R`` and ``R_j / R``.  Within one body (equal halves) this is the half-and-half rule.
Without the conductivities (no conduction) each part's heat goes to its own element, the contact's half to
each.  With face electrodes, the power of
each face branch (element to face) goes wholly to its element: the half-cell between the centre and the face
is the element's own.
"""

from __future__ import annotations

import numpy as np

from common.checks import efficiency


def branch_power(graph, solution, eta: float = 1.0) -> np.ndarray:
    """Eq. 11: power released in each branch, ``P_ij = eta (u_i - u_j) w_ij`` [W], shape ``(m,)``, >= 0.

    Parameters
    ----------
    graph : :class:`~dem.graph.TransportGraph` the network was solved on.
    solution : :class:`~dem.network.NetworkSolution`; branches touching a floating element carry no power.
    eta : share of the electrical power released as heat, in [0, 1].
    """
    eta = efficiency(eta)
    u = np.asarray(solution.potential_V, dtype=float)
    w = np.asarray(solution.branch_current_A, dtype=float)
    pairs = np.asarray(graph.pairs)
    if u.shape != (graph.n,) or w.shape != (len(pairs),):
        raise ValueError(f"the network solution ({u.shape[0]} elements, {w.shape[0]} branches) does not "
                         f"belong to this graph ({graph.n} elements, {len(pairs)} pairs)")
    du = u[pairs[:, 0]] - u[pairs[:, 1]] if len(pairs) else np.zeros(0)
    live = np.isfinite(du)
    return np.where(live, eta * np.where(live, du, 0.0) * w, 0.0)


def element_sources(graph, power_W, share=None) -> np.ndarray:
    """Element heat sources [W], shape ``(n,)``: each branch's power shared half and half by its two elements,
    or ``share`` (m,) of it to its first element (several bodies: :func:`branch_shares`).

    ``sum(element_sources) == sum(power_W)`` to round-off, for any graph.
    """
    p = np.asarray(power_W, dtype=float)
    pairs = np.asarray(graph.pairs)
    if p.shape != (len(pairs),) or not np.all(np.isfinite(p)):
        raise ValueError(f"power_W must be a finite array of shape ({len(pairs)},)")
    if not len(pairs):
        return np.zeros(graph.n)
    if share is None:
        return 0.5 * (np.bincount(pairs[:, 0], p, graph.n) + np.bincount(pairs[:, 1], p, graph.n))
    share = np.asarray(share, dtype=float)
    return np.bincount(pairs[:, 0], share * p, graph.n) + np.bincount(pairs[:, 1], (1.0 - share) * p, graph.n)


def branch_shares(graph, parts, lam=None) -> np.ndarray:
    """The share of each branch's Joule power that its first element receives, for a graph of several bodies
    (module docstring): ``parts`` (m, 3) the fractions of its electrical resistance (``NetworkSolution.parts``),
    ``lam`` [W/(m K)] a number or one per element (n,) (None: each part's heat to its own element)."""
    f = np.asarray(parts, dtype=float)
    if lam is None:
        return f[:, 0] + 0.5 * f[:, 1]
    layout, pairs = graph.layout, np.asarray(graph.pairs)
    lam = np.asarray(lam, dtype=float)
    lam_i, lam_j = (lam, lam) if lam.ndim == 0 else (lam[pairs[:, 0]], lam[pairs[:, 1]])
    s, t = np.asarray(graph.shape_m, dtype=float), layout.split
    r_i, r_f, r_j = t / (lam_i * s), layout.joint_K_W, (1.0 - t) / (lam_j * s)
    r = r_i + r_f + r_j
    return f[:, 0] * (1.0 - 0.5 * r_i / r) + 0.5 * f[:, 1] * (r_f + 2.0 * r_j) / r + f[:, 2] * 0.5 * r_j / r


def joule_sources(graph, solution, eta: float = 1.0, lam=None) -> np.ndarray:
    """Element Joule sources [W] from a network solution: :func:`element_sources` of :func:`branch_power`,
    plus, with face electrodes, the power of each face branch, all of it to its element.  ``lam`` [W/(m K)]
    (a number or one per element): the conductivities that share the heat of a branch between two bodies
    (module docstring); not needed for one body."""
    parts = getattr(solution, "parts", None)
    share = None if parts is None else branch_shares(graph, parts, lam)
    q = element_sources(graph, branch_power(graph, solution, eta), share)
    face = getattr(solution, "face_power_W", None)
    if face is not None:
        q = q + efficiency(eta) * np.asarray(face, dtype=float)
    return q
