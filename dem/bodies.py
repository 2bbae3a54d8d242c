"""Several bodies in one packing: a material per body, and the contacts between them.

One packing fills the whole solid; each element belongs to the body its centre lies in (:func:`assign`).  A
body's *region* is a container (anything with ``sdf``: the primitive a constructive solid's body is cut by, or
the closed triangulated surface of a CAD volume, ``geometry.Solid.regions()``), a predicate on centres
``f(x (k, 3) [m]) -> (k,) bool``, or ``None``: every element no other body claims.

The series law
--------------
A branch between two elements of one body is its two halves in series, equal halves (``t = 1/2``).  A branch
between bodies a and b crosses their interface at the point ``p`` where the centre line ``x_i -> x_j`` leaves
a (bisection on the bodies' membership, to ``2^-48`` of the branch length); its two parts ``t l_ij`` in a and
``(1 - t) l_ij`` in b are in series, and the interface adds the joint:

    R_ij = (t rho_i + (1 - t) rho_j) / (S_ij / l_ij) + r_c / a_ij,
    1 / g_ij = (t / lam_i + (1 - t) / lam_j) / (S_ij / l_ij) + 1 / (h_c a_ij),

``S_ij / l_ij`` the model's geometric factor (``graph.shape_m``: the clipped facet area for ``dem-laguerre``,
the paper's transmission surface for ``dem-paper``), ``r_c`` [ohm m^2] and ``h_c`` [W/(m^2 K)] the contact's
(:class:`materials.Contact`).  The joint sees the branch's share of the interface, ``a_ij = S_ij |n_ij . nu|``:
its transmission surface projected on the interface (``n_ij`` the branch direction, ``nu`` the interface
normal at ``p``, the gradient of the region's signed distance; floored at ``COS_FLOOR``).  For ``dem-laguerre``
on a plane interface across a prism these shares add up to the interface's area exactly, and the network then
carries a field that is linear in each body with the jump ``J r_c`` exactly (a current density J across the
interface), so ``R = rho_1 l_1 / A + r_c / A + rho_2 l_2 / A`` to round-off: the patch test of one body,
extended to two.  (``dem-paper``'s transmission surfaces carry its own calibration error to the interface.)

Joule heat: each part of a branch (``t rho_i / shape`` of its resistance on ``i``'s side, ``r_c / a_ij`` the
contact, the rest on ``j``'s) releases its heat along itself, the contact's at the film, half on each side,
and the heat reaches the branch's two ends as its own thermal resistances carry it
(:func:`dem.thermal.branch_shares`: the exact elimination of a node where the heat is released).  Every watt
lands on one element: the energy balance stays exact.  :func:`heat_across` gives the heat that crosses the
film, for the temperature jump.

A joint needs the interface normal, so at least one of its two bodies must be a container (a predicate has no
surface); a perfect joint (``r_c = 0``, ``h_c = inf``) needs none and only the crossing point.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, replace

import numpy as np

from materials import Bodies

#: the joint's projection factor |n_ij . nu| is floored here (a branch grazing the interface: a tiny share of
#: it, never an infinite resistance)
COS_FLOOR = 1e-6
#: bisection steps of the crossing point: 2^-48 of the branch length
BISECTIONS = 48


@dataclass(frozen=True)
class Layout:
    """Which body each element lies in, and what each branch crosses.

    names : (k,) the bodies.  body : (n,) each element's body (index into ``names``).
    split : (m,) the fraction of each branch's length on its first element's side (1/2 within a body).
    joint_m2 : (m,) the branch's share of an interface between bodies, ``S_ij |n_ij . nu|`` [m^2] (0 within a
        body; NaN where neither body has a surface to give the normal).
    r_c : (m,) specific contact resistance on the branch [ohm m^2] (0: none).
    h_c : (m,) thermal contact conductance on the branch [W/(m^2 K)] (inf: none).
    """

    names: tuple
    body: np.ndarray
    split: np.ndarray
    joint_m2: np.ndarray
    r_c: np.ndarray
    h_c: np.ndarray

    def select(self, keep) -> Layout:
        """The layout of the branches flagged in the boolean mask ``keep``."""
        keep = np.asarray(keep, dtype=bool)
        return replace(self, split=self.split[keep], joint_m2=self.joint_m2[keep], r_c=self.r_c[keep],
                       h_c=self.h_c[keep])

    @property
    def joint_ohm(self) -> np.ndarray:
        """(m,) each branch's contact resistance ``r_c / a_ij`` [ohm] (0 without a contact)."""
        out = np.zeros(len(self.r_c))
        on = self.r_c > 0
        out[on] = self.r_c[on] / self.joint_m2[on]
        return out

    @property
    def joint_K_W(self) -> np.ndarray:
        """(m,) each branch's thermal contact resistance ``1 / (h_c a_ij)`` [K/W] (0 without a contact)."""
        out = np.zeros(len(self.h_c))
        on = np.isfinite(self.h_c)
        out[on] = 1.0 / (self.h_c[on] * self.joint_m2[on])
        return out

    def interfaces(self, pairs) -> dict[tuple[str, str], np.ndarray]:
        """``{(a, b): branch indices}`` of the branches crossing each interface (``a``, ``b`` in alphabetical
        order, as ``materials.Bodies.contacts`` keys them)."""
        pairs = np.asarray(pairs)
        bi, bj = self.body[pairs[:, 0]], self.body[pairs[:, 1]]
        lo, hi = np.minimum(bi, bj), np.maximum(bi, bj)
        out = {}
        for a in range(len(self.names)):
            for b in range(a + 1, len(self.names)):
                sel = np.nonzero((lo == a) & (hi == b))[0]
                if len(sel):
                    out[tuple(sorted((self.names[a], self.names[b])))] = sel
        return out

    def interface_m2(self, pairs) -> dict[tuple[str, str], float]:
        """The area of each interface as the network sees it, ``sum a_ij`` [m^2]."""
        return {k: float(self.joint_m2[sel].sum()) for k, sel in self.interfaces(pairs).items()}

    def jump(self, pairs, flow, kind: str) -> dict[tuple[str, str], float]:
        """The area-mean jump across each imperfect interface, from body a to body b of each pair, given the
        branch flows ``flow`` (m,) from ``pairs[:, 0]`` to ``pairs[:, 1]``: ``kind="electrical"``, currents [A]
        -> the potential jump ``V_a - V_b`` [V], ``sum_ij w_ij r_c / a_ij * a_ij / sum a_ij = r_c I / A``;
        ``kind="thermal"``, heat flows [W] -> ``T_a - T_b`` [K], ``Q / (h_c A)``."""
        if kind not in ("electrical", "thermal"):
            raise ValueError(f"kind must be 'electrical' or 'thermal', got {kind!r}")
        pairs = np.asarray(pairs)
        flow = np.asarray(flow, dtype=float)
        drop = self.joint_ohm if kind == "electrical" else self.joint_K_W
        out = {}
        for (a, b), sel in self.interfaces(pairs).items():
            if not np.any(drop[sel]):
                continue
            sign = np.where(self.body[pairs[sel, 0]] == self.names.index(a), 1.0, -1.0)  # flow from a to b
            out[(a, b)] = float(np.sum(sign * flow[sel] * drop[sel] * self.joint_m2[sel]) / self.joint_m2[sel].sum())
        return out


def heat_across(graph, T_K, lam, solution=None, eta: float = 1.0) -> np.ndarray:
    """(m,) the heat [W] each branch carries across its thermal film, from its first element to its second, at
    the temperatures ``T_K`` (n,) [K]; ``lam`` [W/(m K)] a number or one per element; ``solution`` the network
    solution whose Joule heat (times ``eta``) the branch releases along itself.

    The nodal flow ``g_ij (T_i - T_j)`` is the heat through a branch with its sources moved to its ends
    (:func:`dem.thermal.joule_sources`); at the film it differs by what the sources between the two send
    across: a source ``S`` at thermal distance ``r`` from ``i`` sends ``S r / R`` towards ``j`` and
    ``S (R - r) / R`` towards ``i``.  For the parts (heat spread along them) and the contact's two halves (at
    the film) that adds ``(P_i R_i / 2 + P_c R_i / 2 - P_c R_j / 2 - P_j R_j / 2) / R``.  The area-mean
    temperature jump follows by :meth:`Layout.jump` (``kind="thermal"``).
    """
    from .thermal.joule import branch_power
    from .thermal.system import branch_conductances

    layout, pairs = graph.layout, np.asarray(graph.pairs)
    T = np.asarray(T_K, dtype=float)
    flow = branch_conductances(graph, lam) * (T[pairs[:, 0]] - T[pairs[:, 1]])
    parts = getattr(solution, "parts", None)
    if solution is None or parts is None:
        return flow
    lam = np.asarray(lam, dtype=float)
    lam_i, lam_j = (lam, lam) if lam.ndim == 0 else (lam[pairs[:, 0]], lam[pairs[:, 1]])
    s, t = np.asarray(graph.shape_m, dtype=float), layout.split
    r_i, r_f, r_j = t / (lam_i * s), layout.joint_K_W, (1.0 - t) / (lam_j * s)
    p = branch_power(graph, solution, eta)[:, None] * np.asarray(parts)
    return flow + (p[:, 0] * r_i + p[:, 1] * (r_i - r_j) - p[:, 2] * r_j) / (2.0 * (r_i + r_f + r_j))


def _regions(regions, names) -> list:
    if not isinstance(regions, dict):
        raise ValueError("regions must be a dict {body name: container, predicate f(x (k, 3)) -> (k,) bool, or "
                         "None (the rest)}")
    missing = [b for b in names if b not in regions]
    extra = [b for b in regions if b not in names]
    if missing:
        raise ValueError(f"bodies {missing} have a material but no region: give each body its region "
                         f"(regions: {', '.join(map(str, regions)) or 'none'})")
    if extra:
        raise ValueError(f"regions {extra} have no material: every region is a body of materials.Bodies "
                         f"(bodies: {', '.join(names)})")
    rest = [b for b in names if regions[b] is None]
    if len(rest) > 1:
        raise ValueError(f"bodies {rest} are all 'the rest' (None): at most one may be")
    out = []
    for b in names:
        reg = regions[b]
        if reg is not None and not hasattr(reg, "sdf") and not callable(reg):
            raise ValueError(f"the region of body {b!r} must be a container (with sdf), a predicate f(x (k, 3)) -> "
                             f"(k,) bool or None, got {type(reg).__name__}")
        out.append(reg)
    return out


def _depths(x, regs, scale: float) -> tuple[np.ndarray, np.ndarray]:
    """``(claims (k, n) bool, depth (k, n))``: which bodies claim each point (``depth`` their signed distance
    inside [m], inf for a predicate; a container claims points within ``1e-9 scale`` outside it)."""
    claims = np.zeros((len(regs), len(x)), dtype=bool)
    depth = np.zeros((len(regs), len(x)))
    for k, reg in enumerate(regs):
        if reg is None:
            continue
        if hasattr(reg, "sdf"):
            d = -np.asarray(reg.sdf(x), dtype=float)
            claims[k] = d >= -1e-9 * scale
            depth[k] = d
        else:
            m = np.asarray(reg(x))
            if m.shape != (len(x),) or m.dtype != bool:
                raise ValueError(f"a region predicate must return a boolean array of shape ({len(x)},), got "
                                 f"{m.shape} {m.dtype}")
            claims[k] = m
            depth[k] = np.where(m, np.inf, -np.inf)
    return claims, depth


def _label(x, regs, scale: float) -> np.ndarray:
    """Each point's body: the deepest claim, else the rest (-1 where none)."""
    claims, depth = _depths(x, regs, scale)
    label = np.where(claims.any(axis=0), np.argmax(np.where(claims, depth, -np.inf), axis=0), -1)
    rest = [k for k, r in enumerate(regs) if r is None]
    if rest:
        label[label < 0] = rest[0]
    return label


def body_of(x, regions: dict, names, scale: float = 1.0) -> np.ndarray:
    """The body of each point ``x`` (k, 3) [m], indices into ``names``, without :func:`assign`'s refusals: the
    region it lies deepest in (on a shared surface, within ``1e-9 scale``: the deeper one), else the rest
    (-1 where there is none)."""
    return _label(np.asarray(x, dtype=float), _regions(regions, tuple(names)), scale)


def assign(x, regions: dict, names, scale: float = 1.0) -> np.ndarray:
    """Each point's body, ``(n,)`` indices into ``names``: the body whose region holds its centre.

    A point on the shared surface of two containers (within ``1e-9 scale`` [m]) goes to the one it lies deeper
    in; two bodies that both hold a point deeper than that overlap, and a point in no body is left without a
    material: both are refused, naming the bodies and the point.
    """
    names = tuple(names)
    regs = _regions(regions, names)
    x = np.asarray(x, dtype=float)
    claims, depth = _depths(x, regs, scale)
    deep = claims & (depth > 1e-9 * scale)
    two = deep.sum(axis=0) > 1
    if np.any(two):
        k = int(np.argmax(two))
        both = [names[b] for b in np.nonzero(deep[:, k])[0]]
        raise ValueError(f"bodies {both} both claim {int(two.sum())} elements (first at {x[k].tolist()} m): two "
                         "materials cannot claim one element (do the regions overlap?)")
    label = _label(x, regs, scale)
    if np.any(label < 0):
        k = int(np.argmax(label < 0))
        raise ValueError(f"{int((label < 0).sum())} elements lie in no body (first at {x[k].tolist()} m): a region "
                         "is left without a material (the bodies must cover the solid; give one body None, the rest)")
    return label


def _normals(p, a, b, regs, scale) -> np.ndarray:
    """Unit normals (k, 3) of the interface at the points ``p`` from body ``a``'s region (or ``b``'s, where
    ``a``'s is no container): the gradient of its signed distance (central differences), or for a
    triangulated surface the normal of its closest triangle; NaN where neither is a container."""
    nu = np.full(p.shape, np.nan)
    for k, reg in enumerate(regs):
        if reg is None or not hasattr(reg, "sdf"):
            continue
        use = np.nonzero(((a == k) | (b == k)) & np.isnan(nu[:, 0]))[0]
        if not len(use):
            continue
        q = p[use]
        if hasattr(reg, "normal_at"):  # a triangulated surface: its closest triangle's normal
            g = np.asarray(reg.normal_at(q), dtype=float)
        else:
            e = 1e-7 * scale
            g = np.stack([(reg.sdf(q + e * d) - reg.sdf(q - e * d)) / (2 * e) for d in np.eye(3)], axis=1)
        norm = np.linalg.norm(g, axis=1)
        ok = norm > 0
        nu[use[ok]] = g[ok] / norm[ok, None]
    return nu


def join(graph, domain, bodies: Bodies, regions: dict):
    """The graph of a packing of several bodies, and the material of each element: ``(graph, material)``.

    graph : a :class:`~dem.graph.TransportGraph` of ``domain`` (any model).  bodies : a
    :class:`materials.Bodies` (a material per body, contacts between pairs).  regions : ``{body name: region}``
    (module docstring; ``geometry.Solid.regions()`` gives them for a solid's bodies).

    Returns the graph with its :class:`Layout` (the series law, the joints; read by the network and heat
    solves) and a :class:`materials.PerElement` material, to pass wherever a material goes.
    """
    if not isinstance(bodies, Bodies):
        raise ValueError(f"bodies must be a materials.Bodies, got {type(bodies).__name__}")
    names = bodies.names
    regs = _regions(regions, names)
    scale = float(domain.rbar)
    body = assign(domain.x, regions, names, scale)
    pairs = np.asarray(graph.pairs, dtype=np.int64).reshape(-1, 2)
    m = len(pairs)
    split, joint = np.full(m, 0.5), np.zeros(m)
    r_c, h_c = np.zeros(m), np.full(m, math.inf)
    cross = np.nonzero(body[pairs[:, 0]] != body[pairs[:, 1]])[0]
    if len(cross):
        i, j = pairs[cross, 0], pairs[cross, 1]
        xi, xj = domain.x[i], domain.x[j]
        a = body[i]
        lo, hi = np.zeros(len(cross)), np.ones(len(cross))
        for _ in range(BISECTIONS):
            mid = 0.5 * (lo + hi)
            inside = _label(xi + mid[:, None] * (xj - xi), regs, scale) == a
            lo = np.where(inside, mid, lo)
            hi = np.where(inside, hi, mid)
        t = 0.5 * (lo + hi)
        split[cross] = t
        p = xi + t[:, None] * (xj - xi)
        length = np.linalg.norm(xj - xi, axis=1)
        nu = _normals(p, a, body[j], regs, scale)
        cos = np.maximum(np.abs(np.einsum("ij,ij->i", (xj - xi) / length[:, None], nu)), COS_FLOOR)
        joint[cross] = np.asarray(graph.shape_m, dtype=float)[cross] * length * cos  # NaN without a normal
        bi, bj = a, body[j]
        for (na, nb), c in bodies.contacts.items():
            if c.perfect:  # r_c = 0, h_c = inf: a contact that adds nothing (and needs no normal)
                continue
            ka, kb = names.index(na), names.index(nb)
            sel = ((bi == ka) & (bj == kb)) | ((bi == kb) & (bj == ka))
            if not sel.any():
                continue
            if np.any(np.isnan(joint[cross[sel]])):
                raise ValueError(f"the contact between bodies {na!r} and {nb!r} needs the interface's normal: give "
                                 "one of the two as a container (a solid's body), not a predicate")
            r_c[cross[sel]] = c.r_c_ohm_m2
            h_c[cross[sel]] = c.h_c_W_m2K
    layout = Layout(names, body, split, joint, r_c, h_c)
    return replace(graph, layout=layout), bodies.per_element(body)
