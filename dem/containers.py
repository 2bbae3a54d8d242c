"""Containers: the solids a packing fills.

A container is anything with

- ``bounds`` -> ``(lo, hi)``, two ``(3,)`` arrays [m];
- ``volume`` -> float [m^3];
- ``sdf(x)`` -> signed distance of points ``x (k, 3)`` to the boundary [m], negative inside.  It must be
  exact for points inside (the packing keeps a sphere of radius r inside by ``sdf(x) <= -r``); outside it
  only needs the right sign;
- ``face_names`` -> the named faces, and ``face_distance(name, x)`` -> unsigned distance [m] of points to
  that face's surface, used to choose electrodes ("the elements touching face 'top'").

The primitives here (``Box``, ``Cylinder``) and their constructive combination (``Difference``) are exact.
``TriangleMesh`` wraps a closed triangulated surface (from gmsh, so from any CAD model or STEP file).
No gmsh here: the ``geometry`` package builds containers from gmsh models.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numba
import numpy as np


def _as_points(x) -> np.ndarray:
    x = np.asarray(x, dtype=float)
    if x.ndim != 2 or x.shape[1] != 3:
        raise ValueError(f"points must have shape (k, 3), got {x.shape}")
    return x


def _vec3(v, name: str) -> np.ndarray:
    a = np.asarray(v, dtype=float).reshape(-1)
    if a.shape != (3,) or not np.all(np.isfinite(a)):
        raise ValueError(f"{name} must be 3 finite numbers, got {v!r}")
    return a


class _Faces:
    """Mixin: face names with optional renaming (``faces={"zmin": "ground"}``)."""

    _default_faces: tuple[str, ...] = ()
    rename: dict

    def _canonical(self, name: str) -> str:
        inverse = {v: k for k, v in self.rename.items()}
        canon = inverse.get(name, name)
        if canon not in self._default_faces or (canon != name and name not in inverse):
            raise KeyError(f"unknown face {name!r}; valid faces: {', '.join(self.face_names)}")
        if canon == name and canon in self.rename:
            raise KeyError(f"face {name!r} was renamed to {self.rename[canon]!r}")
        return canon

    @property
    def face_names(self) -> tuple[str, ...]:
        return tuple(self.rename.get(f, f) for f in self._default_faces)


@dataclass
class Box(_Faces):
    """Axis-aligned box ``lo <= x <= hi`` [m]. Faces: xmin, xmax, ymin, ymax, zmin, zmax."""

    lo: np.ndarray
    hi: np.ndarray
    rename: dict = field(default_factory=dict)
    _default_faces = ("xmin", "xmax", "ymin", "ymax", "zmin", "zmax")

    def __post_init__(self):
        self.lo, self.hi = _vec3(self.lo, "lo"), _vec3(self.hi, "hi")
        if np.any(self.hi <= self.lo):
            raise ValueError(f"box must have hi > lo on every axis, got lo={self.lo}, hi={self.hi}")

    @property
    def bounds(self):
        return self.lo.copy(), self.hi.copy()

    @property
    def volume(self) -> float:
        return float(np.prod(self.hi - self.lo))

    def sdf(self, x) -> np.ndarray:
        x = _as_points(x)
        c, h = 0.5 * (self.lo + self.hi), 0.5 * (self.hi - self.lo)
        q = np.abs(x - c) - h
        outside = np.linalg.norm(np.maximum(q, 0.0), axis=1)
        inside = np.minimum(q.max(axis=1), 0.0)
        return outside + inside

    def face_distance(self, name: str, x) -> np.ndarray:
        x = _as_points(x)
        canon = self._canonical(name)
        axis = "xyz".index(canon[0])
        plane = self.lo[axis] if canon.endswith("min") else self.hi[axis]
        return np.abs(x[:, axis] - plane)


@dataclass
class Cylinder(_Faces):
    """Right circular cylinder [m]: ``base`` centre, unit ``axis``, ``radius``, ``length``.

    Faces: bottom (at ``base``), top (at ``base + length * axis``), side.
    """

    base: np.ndarray
    axis: np.ndarray
    radius: float
    length: float
    rename: dict = field(default_factory=dict)
    _default_faces = ("bottom", "top", "side")

    def __post_init__(self):
        self.base = _vec3(self.base, "base")
        a = _vec3(self.axis, "axis")
        if np.linalg.norm(a) == 0:
            raise ValueError("axis must be a non-zero vector")
        self.axis = a / np.linalg.norm(a)
        for name in ("radius", "length"):
            given = getattr(self, name)
            ok = isinstance(given, (int, float, np.integer, np.floating)) and not isinstance(given, bool)
            v = float(given) if ok else float("nan")
            if not np.isfinite(v) or v <= 0:
                raise ValueError(f"{name} must be a finite positive length in m, got {given!r}")
            setattr(self, name, v)

    def _local(self, x):
        d = x - self.base
        z = d @ self.axis
        rho = np.linalg.norm(d - np.outer(z, self.axis), axis=1)
        return rho, z

    @property
    def bounds(self):
        top = self.base + self.length * self.axis
        # extent of a disc of radius R normal to the axis, per coordinate: R sqrt(1 - a_k^2)
        ext = self.radius * np.sqrt(np.clip(1.0 - self.axis**2, 0.0, 1.0))
        return np.minimum(self.base, top) - ext, np.maximum(self.base, top) + ext

    @property
    def volume(self) -> float:
        return float(np.pi * self.radius**2 * self.length)

    def sdf(self, x) -> np.ndarray:
        rho, z = self._local(_as_points(x))
        q = np.stack([rho - self.radius, np.abs(z - 0.5 * self.length) - 0.5 * self.length], axis=1)
        return np.linalg.norm(np.maximum(q, 0.0), axis=1) + np.minimum(q.max(axis=1), 0.0)

    def face_distance(self, name: str, x) -> np.ndarray:
        rho, z = self._local(_as_points(x))
        canon = self._canonical(name)
        if canon == "bottom":
            return np.abs(z)
        if canon == "top":
            return np.abs(z - self.length)
        return np.abs(rho - self.radius)


@dataclass
class Difference:
    """``base`` minus the ``cutters`` (constructive solid geometry); exact inside.

    ``volume_m3`` [m^3] must be given unless every cutter's bounding box lies inside the base's and the
    cutters' boxes are pairwise disjoint, where it is exactly ``base.volume - sum(cutter.volume)``
    (``geometry`` takes it from the CAD kernel).  Face names are looked up in the base first,
    then in each cutter; a name found in several parts is ambiguous and refused.
    """

    base: object
    cutters: tuple
    volume_m3: float | None = None

    def __post_init__(self):
        self.cutters = tuple(self.cutters)
        if self.volume_m3 is None:
            if not self._cutters_inside_and_disjoint():
                raise ValueError("volume_m3 is required: the cutters are not known to lie inside the base and "
                                 "apart (pass the volume of the solid, e.g. from the CAD kernel)")
            self.volume_m3 = self.base.volume - sum(c.volume for c in self.cutters)
        if not np.isfinite(self.volume_m3) or self.volume_m3 <= 0:
            raise ValueError(f"volume must be positive, got {self.volume_m3!r} m^3")

    def _cutters_inside_and_disjoint(self) -> bool:
        blo, bhi = self.base.bounds
        boxes = [c.bounds for c in self.cutters]
        if not all(np.all(lo >= blo) and np.all(hi <= bhi) for lo, hi in boxes):
            return False
        return all(np.any(boxes[a][1] <= boxes[b][0]) or np.any(boxes[b][1] <= boxes[a][0])
                   for a in range(len(boxes)) for b in range(a + 1, len(boxes)))

    @property
    def bounds(self):
        return self.base.bounds

    @property
    def volume(self) -> float:
        return float(self.volume_m3)

    def sdf(self, x) -> np.ndarray:
        x = _as_points(x)
        d = self.base.sdf(x)
        for c in self.cutters:
            d = np.maximum(d, -c.sdf(x))
        return d

    @property
    def face_names(self) -> tuple[str, ...]:
        names = list(self.base.face_names)
        for c in self.cutters:
            names += list(c.face_names)
        return tuple(names)

    def face_distance(self, name: str, x) -> np.ndarray:
        owners = [p for p in (self.base, *self.cutters) if name in p.face_names]
        if not owners:
            raise KeyError(f"unknown face {name!r}; valid faces: {', '.join(self.face_names)}")
        if len(owners) > 1:
            raise KeyError(f"face name {name!r} is ambiguous: rename it in one of the parts")
        return owners[0].face_distance(name, x)


@numba.njit(cache=True)
def _closest_kernel(p, cand, v, t, best_d, best_t, best_q, best_f):  # pragma: no cover - compiled
    """Update, for each point p[i], the closest triangle among ``cand[i, :]`` (indices into t; -1 = none).

    Closest point on a triangle after Ericson, Real-Time Collision Detection, 5.1.5; the feature hit is
    0 = face interior, 1/2/3 = vertex a/b/c, 4/5/6 = edge ab/bc/ca.
    """
    q = np.empty(3)
    for i in range(p.shape[0]):
        for jj in range(cand.shape[1]):
            tri = cand[i, jj]
            if tri < 0:
                continue
            a, b, c = v[t[tri, 0]], v[t[tri, 1]], v[t[tri, 2]]
            ab, ac, ap = b - a, c - a, p[i] - a
            d1, d2 = ab @ ap, ac @ ap
            bp = p[i] - b
            d3, d4 = ab @ bp, ac @ bp
            cp = p[i] - c
            d5, d6 = ab @ cp, ac @ cp
            vc = d1 * d4 - d3 * d2
            vb = d5 * d2 - d1 * d6
            va = d3 * d6 - d5 * d4
            if d1 <= 0 and d2 <= 0:
                q[:] = a
                feat = 1
            elif d3 >= 0 and d4 <= d3:
                q[:] = b
                feat = 2
            elif d6 >= 0 and d5 <= d6:
                q[:] = c
                feat = 3
            elif vc <= 0 and d1 >= 0 and d3 <= 0:
                q[:] = a + ab * (d1 / (d1 - d3))
                feat = 4
            elif vb <= 0 and d2 >= 0 and d6 <= 0:
                q[:] = a + ac * (d2 / (d2 - d6))
                feat = 6
            elif va <= 0 and (d4 - d3) >= 0 and (d5 - d6) >= 0:
                q[:] = b + (c - b) * ((d4 - d3) / ((d4 - d3) + (d5 - d6)))
                feat = 5
            else:
                den = 1.0 / (va + vb + vc)
                q[:] = a + ab * (vb * den) + ac * (vc * den)
                feat = 0
            dd = np.sqrt(np.sum((p[i] - q) ** 2))
            if dd < best_d[i]:
                best_d[i] = dd
                best_t[i] = tri
                best_q[i] = q
                best_f[i] = feat


class TriangleMesh:
    """A solid bounded by a closed, outward-oriented triangulated surface (any CAD shape, a STEP file).

    Parameters
    ----------
    vertices : (nv, 3) [m].
    triangles : (nt, 3) int, counter-clockwise seen from outside.
    labels : (nt,) int, the face each triangle belongs to; ``label_names`` maps labels to face names.

    The signed distance is exact for the triangulated surface (closest point over all triangles, found
    through a k-d tree with a bound that guarantees no closer triangle is missed); its sign comes from the
    angle-weighted pseudo-normal of the closest feature (Baerentzen and Aanaes 2005), correct for closed
    manifold surfaces.  A curved CAD face is represented by its facets: refine the triangulation to bring
    that geometric error down (it is of order h^2 / R).
    """

    def __init__(self, vertices, triangles, labels=None, label_names=None, k: int = 16):
        v = np.asarray(vertices, dtype=float)
        t = np.asarray(triangles, dtype=np.int64)
        if v.ndim != 2 or v.shape[1] != 3 or t.ndim != 2 or t.shape[1] != 3 or len(t) < 4:
            raise ValueError("a closed surface needs vertices (nv, 3) and at least 4 triangles (nt, 3)")
        if t.min() < 0 or t.max() >= len(v):
            raise ValueError("triangle indices must lie in [0, number of vertices)")
        self.v, self.t = v, t
        self.labels = np.zeros(len(t), dtype=np.int64) if labels is None else np.asarray(labels, np.int64)
        self.label_names = dict(label_names or {})
        self._check_closed()
        a, b, c = v[t[:, 0]], v[t[:, 1]], v[t[:, 2]]
        self._volume = float(np.einsum("ij,ij->i", a, np.cross(b, c)).sum() / 6.0)
        if not self._volume > 0:
            raise ValueError(f"the surface encloses volume {self._volume:.3g} m^3: it is inside out or degenerate")
        cross = np.cross(b - a, c - a)
        area2 = np.linalg.norm(cross, axis=1)
        if np.any(area2 <= 0):
            raise ValueError(f"{int(np.sum(area2 <= 0))} triangles have zero area")
        self._fn = cross / area2[:, None]
        self._pseudo_normals(a, b, c)
        self._k = k
        self._trees = {}

    def _check_closed(self):
        e = np.concatenate([self.t[:, [0, 1]], self.t[:, [1, 2]], self.t[:, [2, 0]]])
        key = np.sort(e, axis=1)
        _, inv, counts = np.unique(key, axis=0, return_inverse=True, return_counts=True)
        if np.any(counts != 2):
            raise ValueError(f"the surface is open or non-manifold: {int(np.sum(counts != 2))} edges are not "
                             "shared by exactly two triangles")
        self._edge_of = inv.reshape(3, -1).T  # per triangle: edge ids of ab, bc, ca

    def _pseudo_normals(self, a, b, c):
        nt = len(self.t)
        # edges: sum of the two face normals
        ne = np.zeros((self._edge_of.max() + 1, 3))
        for k in range(3):
            np.add.at(ne, self._edge_of[:, k], self._fn)
        self._en = ne
        # vertices: angle-weighted sum of face normals
        nv = np.zeros_like(self.v)
        corners = ((a, b, c), (b, c, a), (c, a, b))
        for k, (p, q, r) in enumerate(corners):
            u, w = q - p, r - p
            ang = np.arccos(np.clip(np.einsum("ij,ij->i", u, w) / (np.linalg.norm(u, axis=1)
                                                                   * np.linalg.norm(w, axis=1)), -1, 1))
            np.add.at(nv, self.t[:, k], self._fn * ang[:, None])
        self._vn = nv
        del nt

    def _tree(self, label):
        if label not in self._trees:
            idx = np.arange(len(self.t)) if label is None else np.nonzero(self.labels == label)[0]
            a, b, c = (self.v[self.t[idx, k]] for k in range(3))
            centroid = (a + b + c) / 3.0
            reach = np.max(np.linalg.norm(np.stack([a, b, c]) - centroid, axis=2))
            from scipy.spatial import cKDTree

            self._trees[label] = (cKDTree(centroid), idx, float(reach))
        return self._trees[label]

    def _closest(self, x, label=None):
        """Closest triangle, point and feature for each point (exact)."""
        tree, idx, reach = self._tree(label)
        k = min(self._k, len(idx))
        dc, cand = tree.query(x, k=k)
        dc, cand = dc.reshape(len(x), k), cand.reshape(len(x), k)
        best_d = np.full(len(x), np.inf)
        best = np.zeros(len(x), dtype=np.int64)
        best_q = np.zeros_like(x)
        best_f = np.zeros(len(x), dtype=np.int8)
        _closest_kernel(x, idx[cand], self.v, self.t, best_d, best, best_q, best_f)
        # a triangle whose centroid is farther than best_d + reach cannot be closer; where the k-th centroid
        # is nearer than that, look at more candidates (k doubled) until the bound holds or all are seen
        unsure = np.nonzero(dc[:, -1] < best_d + reach)[0] if k < len(idx) else np.zeros(0, dtype=np.int64)
        while len(unsure):
            k_old, k = k, min(2 * k, len(idx))
            dc, cand = tree.query(x[unsure], k=k)
            sub = [best_d[unsure], best[unsure], best_q[unsure], best_f[unsure]]
            _closest_kernel(x[unsure], np.ascontiguousarray(idx[cand[:, k_old:]]), self.v, self.t, *sub)
            best_d[unsure], best[unsure], best_q[unsure], best_f[unsure] = sub
            unsure = unsure[dc[:, -1] < best_d[unsure] + reach] if k < len(idx) else unsure[:0]
        return best_d, best, best_q, best_f

    @property
    def bounds(self):
        return self.v.min(axis=0), self.v.max(axis=0)

    @property
    def volume(self) -> float:
        return self._volume

    def sdf(self, x) -> np.ndarray:
        x = _as_points(x)
        d, tri, q, feat = self._closest(x)
        n = self._fn[tri].copy()
        for code, col in ((4, 0), (5, 1), (6, 2)):
            m = feat == code
            n[m] = self._en[self._edge_of[tri[m], col]]
        for code, col in ((1, 0), (2, 1), (3, 2)):
            m = feat == code
            n[m] = self._vn[self.t[tri[m], col]]
        side = np.einsum("ij,ij->i", x - q, n)
        return np.where(side < 0, -d, d)

    def sdf_gradient(self, x) -> np.ndarray:
        """Unit gradient of the signed distance (direction away from the closest surface point)."""
        x = _as_points(x)
        s = self.sdf(x)
        _, tri, q, _ = self._closest(x)
        g = (x - q) * np.sign(s)[:, None]
        norm = np.linalg.norm(g, axis=1, keepdims=True)
        return np.where(norm > 0, g / np.where(norm > 0, norm, 1.0), self._fn[tri])

    @property
    def face_names(self) -> tuple[str, ...]:
        return tuple(self.label_names[k] for k in sorted(self.label_names))

    def face_distance(self, name: str, x) -> np.ndarray:
        labels = [k for k, v in self.label_names.items() if v == name]
        if not labels:
            raise KeyError(f"unknown face {name!r}; valid faces: {', '.join(self.face_names)}")
        return self._closest(_as_points(x), labels[0])[0]
