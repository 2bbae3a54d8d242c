"""The paper's transmission surfaces: from a bonded domain to a transport graph (section 2.1, eqs. 2-5, 13).

The model ``dem-paper`` (registered in :mod:`dem.models`)
-------------------------------
``alpha(n)``: face area, in units of r^2, of the regular polyhedron with ``n`` faces whose inscribed sphere
has radius r: tetrahedron ``6 sqrt(3)``, cube 4, octahedron ``3 sqrt(3) / 2``, dodecahedron 1.3875,
icosahedron 0.7579; linear in ``n`` between them.  ``n = 3`` extends the 4-6 segment: 13.588 (the paper's
"13.6 for a corner element").
Volume fraction ``f_v(n) = 4 pi / (n alpha(n))``: on the polyhedra this is exactly the sphere's share of the
polyhedron (polyhedron volume = area x r / 3), and we keep the identity ``n alpha f_v = 4 pi`` for every n.
Eccentricity (eq. 2) ``e_i = |x_i - mean_j x_j| / r_i``; ``f = 1`` if ``e < 0.4`` else 2;
``S_i = alpha(n_i) r_i^2 / f_i`` (eq. 3), ``f_vi = f_i f_v(n_i)``; ``S_ij = sqrt(S_i S_j)`` (eq. 5),
``R_ij = rho_e l_ij / S_ij`` (eq. 4), ``l_ij`` the centre distance.

Outside the polyhedra's range (our decision; the paper is silent): ``n < 3`` uses ``n = 3`` (13.588) and
``n > 20`` uses ``n = 20`` (0.7579), in ``alpha`` and in ``f_v`` alike.  Below 3 there is no polyhedron, and a
linear extension would keep growing the surface of an element that barely touches the domain; above 20 the
12-20 segment would reach zero surface at n ~ 30.  Both are rare in our packings (``python -m cases pack``
writes the coordination histogram).
"""

from __future__ import annotations

import numpy as np

from .graph import TransportGraph

#: faces -> alpha = face area / inradius^2 of the regular polyhedra
POLYHEDRA = {
    4: 6.0 * np.sqrt(3.0),
    6: 4.0,
    8: 1.5 * np.sqrt(3.0),
    12: 12.0 * np.sqrt(25.0 + 10.0 * np.sqrt(5.0)) / (2.5 + 1.1 * np.sqrt(5.0)) / 12.0,
    20: 5.0 * np.sqrt(3.0) / ((np.sqrt(3.0) / 12.0 * (3.0 + np.sqrt(5.0))) ** 2) / 20.0,
}
N_MIN, N_MAX = 3, 20
ECCENTRICITY_LIMIT = 0.4


def alpha(n) -> np.ndarray:
    """Non-dimensional transmission surface ``alpha(n)`` (``S = alpha r^2``), clamped to 3 <= n <= 20."""
    n = np.clip(np.asarray(n, dtype=float), N_MIN, N_MAX)
    nodes = np.array(sorted(POLYHEDRA), dtype=float)
    values = np.array([POLYHEDRA[k] for k in sorted(POLYHEDRA)])
    slope = (values[1] - values[0]) / (nodes[1] - nodes[0])
    # n in [3, 4): the 4-6 segment extended
    return np.where(n < nodes[0], values[0] + slope * (n - nodes[0]), np.interp(n, nodes, values))


def volume_fraction(n) -> np.ndarray:
    """``f_v(n) = 4 pi / (n alpha(n))`` with n clamped to [3, 20] as in :func:`alpha`."""
    nc = np.clip(np.asarray(n, dtype=float), N_MIN, N_MAX)
    return 4.0 * np.pi / (nc * alpha(nc))


def eccentricity_factor(e) -> np.ndarray:
    """``f = 1`` if ``e < 0.4`` else 2 (eq. 3).

    The comparison allows a 1e-9 relative round-off, so that a face element of a cubic lattice
    (``e = 0.4`` exactly in exact arithmetic) gets ``f = 2``, as the paper intends, whatever the coordinates.
    """
    return np.where(np.asarray(e) < ECCENTRICITY_LIMIT * (1 - 1e-9), 1.0, 2.0)


def paper_surfaces(domain) -> dict:
    """Per-element quantities of the paper's model: n, e, f, alpha, S_i [m^2], f_v (with f applied)."""
    n_i = domain.neighbour_count()
    e = domain.eccentricity()
    f = eccentricity_factor(e)
    a = alpha(n_i)
    return {"n": n_i, "e": e, "f": f, "alpha": a, "S_m2": a * domain.r**2 / f,
            "f_v": volume_fraction(n_i) * f}


def paper_model(domain, container=None) -> TransportGraph:
    """``dem-paper``: the contact graph with the paper's transmission surfaces (eqs. 2-5, 13)."""
    p = paper_surfaces(domain)
    b = domain.bonds
    s_ij = np.sqrt(p["S_m2"][b[:, 0]] * p["S_m2"][b[:, 1]])
    length = domain.bond_length()
    if np.any(length <= 0):
        raise ValueError("two bonded elements share a centre: the branch length l_ij is zero")
    volume = 4.0 / 3.0 * np.pi * domain.r**3 / p["f_v"]
    return TransportGraph(b.copy(), s_ij / length, volume, "dem-paper")
