"""The solid as signed convex parts, for exact clipping.

The solid is written as signed convex parts, each an intersection of half-spaces ``n . y <= d`` with at most
one infinite circular cylinder (base b, axis a, radius R): ``Box`` (6 planes), ``Cylinder`` (2 end planes and
its cylinder), ``Difference(base, cutters)`` = ``base - sum_k (base ∩ cutter_k)`` (cutters pairwise disjoint;
two cylinders in one part only if coaxial), a convex ``TriangleMesh`` (its face planes).  Each plane and
cylinder carries a tag naming the face of the solid it bounds (for :mod:`.faces`).

Not supported (NotImplementedError, never a wrong number): non-convex ``TriangleMesh`` solids, two
non-coaxial cylinders in one part, overlapping cutters, nested ``Difference``.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..containers import Box, Cylinder, Difference, TriangleMesh


@dataclass
class _Part:
    planes: list  # [(n (3,), d)]
    cyl: tuple | None  # (b (3,), a (3,), R)
    tags: list = None  # per plane, the face it bounds: (primitive, face name) or (primitive, frozenset of names)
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


def _mesh_part(c, prim=0) -> _Part:
    v, t = c.v, c.t
    p0, p1, p2 = v[t[:, 0]], v[t[:, 1]], v[t[:, 2]]
    nrm = np.cross(p1 - p0, p2 - p0)
    nrm /= np.linalg.norm(nrm, axis=1, keepdims=True)
    d = np.einsum("ij,ij->i", nrm, p0)
    scale = float(np.linalg.norm(v.max(0) - v.min(0)))
    # convex iff every vertex lies on the inner side of every face plane
    key = np.round(np.c_[nrm, d / scale] * 1e9).astype(np.int64)
    _, first = np.unique(key, axis=0, return_index=True)
    _, plane_of = np.unique(key, axis=0, return_inverse=True)
    names = [set() for _ in first]
    for tri, pl in enumerate(plane_of.ravel()):
        names[pl].add(c.label_names.get(int(c.labels[tri]), str(int(c.labels[tri]))))
    nrm, d = nrm[first], d[first]
    worst = max(float(np.max(v[k:k + 2048] @ nrm.T - d[None, :])) for k in range(0, len(v), 2048))
    if worst > 1e-9 * scale:
        raise NotImplementedError(
            "dem-laguerre clips cells exactly by convex parts; this TriangleMesh is not convex (a vertex lies "
            f"{worst:.3g} m outside a face plane). Non-convex meshes are not supported: write the solid as a "
            "Difference of primitives, or split it")
    return _Part([(nrm[k], float(d[k])) for k in range(len(d))], None,
                 [(prim, frozenset(names[k])) for k in range(len(d))])


def _convex_part(c, prim=0) -> _Part:
    if isinstance(c, Box):
        return _box_part(c, prim)
    if isinstance(c, Cylinder):
        return _cylinder_part(c, prim)
    if isinstance(c, TriangleMesh):
        return _mesh_part(c, prim)
    raise NotImplementedError(f"dem-laguerre cannot clip by a {type(c).__name__} as a convex part "
                              "(Box, Cylinder or a convex TriangleMesh)")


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
