"""The solid as signed convex parts, for exact clipping.

The solid is written as signed convex parts, each an intersection of half-spaces ``n . y <= d`` with at most
one infinite circular cylinder (base b, axis a, radius R): ``Box`` (6 planes), ``Cylinder`` (2 end planes and
its cylinder), ``Difference(base, cutters)`` = ``base - sum_k (base ∩ cutter_k)`` (cutters pairwise disjoint;
two cylinders in one part only if coaxial).  Each plane and
cylinder carries a tag naming the face of the solid it bounds (for :mod:`.faces`).

A ``TriangleMesh`` (any CAD solid, convex or not) takes the other route, :mod:`.mesh`.  Not supported here
(NotImplementedError, never a wrong number): two non-coaxial cylinders in one part, overlapping cutters,
nested ``Difference``.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..containers import Box, Cylinder, Difference


@dataclass
class _Part:
    planes: list  # [(n (3,), d)]
    cyl: tuple | None  # (b (3,), a (3,), R)
    tags: list = None  # per plane, the face it bounds: (primitive, face name)
    cyl_tag: tuple | None = None


def _box_part(c, prim=0) -> _Part:
    planes = []
    for k in range(3):
        e = np.zeros(3)
        e[k] = 1.0
        planes += [(-e, -float(c.lo[k])), (e, float(c.hi[k]))]
    return _Part(planes, None, [(prim, f) for f in c._default_faces])


def _cylinder_part(c, prim=0) -> _Part:
    a, b = np.asarray(c.axis, float), np.asarray(c.base, float)
    return _Part([(-a, -float(a @ b)), (a, float(a @ b) + c.length)], (b, a, float(c.radius)),
                 [(prim, "bottom"), (prim, "top")], (prim, "side"))


def _convex_part(c, prim=0) -> _Part:
    if isinstance(c, Box):
        return _box_part(c, prim)
    if isinstance(c, Cylinder):
        return _cylinder_part(c, prim)
    raise NotImplementedError(f"dem-laguerre cannot clip by a {type(c).__name__} as a convex part "
                              "(Box or Cylinder; a triangulated solid is clipped by its surface, dem.laguerre.mesh)")


def _intersect(p: _Part, q: _Part) -> _Part:
    cyl, cyl_tag = (p.cyl, p.cyl_tag) if p.cyl is not None else (q.cyl, q.cyl_tag)
    if p.cyl is not None and q.cyl is not None:
        (b1, a1, r1), (b2, a2, r2) = p.cyl, q.cyl
        off = (b2 - b1) - ((b2 - b1) @ a1) * a1
        if abs(abs(a1 @ a2) - 1.0) > 1e-12 or np.linalg.norm(off) > 1e-12 * max(r1, r2):
            raise NotImplementedError("dem-laguerre: a part bounded by two non-coaxial cylinders is not "
                                      "supported")
        cyl, cyl_tag = (p.cyl, p.cyl_tag) if r1 <= r2 else (q.cyl, q.cyl_tag)
    return _Part(p.planes + q.planes, cyl, p.tags + q.tags, cyl_tag)


def _parts(container) -> list:
    """``[(sign, _Part)]`` with solid = sum of sign * part (indicator functions)."""
    if isinstance(container, Difference):
        if isinstance(container.base, Difference) or any(isinstance(c, Difference) for c in container.cutters):
            raise NotImplementedError("dem-laguerre: nested Difference solids are not supported")
        base = _convex_part(container.base)
        boxes = [c.bounds for c in container.cutters]
        for i in range(len(boxes)):
            for j in range(i + 1, len(boxes)):
                if not (np.any(boxes[i][1] <= boxes[j][0]) or np.any(boxes[j][1] <= boxes[i][0])):
                    raise NotImplementedError("dem-laguerre needs the cutters of a Difference to be disjoint "
                                              "(their bounding boxes overlap)")
        return [(1.0, base)] + [(-1.0, _intersect(base, _convex_part(c, k + 1)))
                                for k, c in enumerate(container.cutters)]
    return [(1.0, _convex_part(container))]


def _pack_parts(parts, centre, scale):
    """Parts in units of ``scale`` about ``centre``, as arrays for the compiled kernels."""
    npl = np.array([len(p.planes) for _, p in parts], dtype=np.int64)
    planes = np.zeros((len(parts), max(1, npl.max()), 4))
    cyl = np.zeros((len(parts), 7))
    has = np.zeros(len(parts), dtype=np.bool_)
    for t, (_, p) in enumerate(parts):
        for k, (n, d) in enumerate(p.planes):
            planes[t, k, :3] = n
            planes[t, k, 3] = (d - n @ centre) / scale
        if p.cyl is not None:
            b, a, r = p.cyl
            cyl[t] = np.r_[(b - centre) / scale, a, r / scale]
            has[t] = True
    return np.array([s for s, _ in parts]), planes, npl, cyl, has
