"""Containers: the solids a packing fills.

A container is anything with

- ``bounds`` -> ``(lo, hi)``, two ``(3,)`` arrays [m];
- ``volume`` -> float [m^3];
- ``sdf(x)`` -> signed distance of points ``x (k, 3)`` to the boundary [m], negative inside.  It must be
  exact for points inside (the packing keeps a sphere of radius r inside by ``sdf(x) <= -r``); outside it
  only needs the right sign;
- ``face_names`` -> the named faces, and ``face_distance(name, x)`` -> unsigned distance [m] of points to
  that face's surface, used to choose electrodes ("the elements touching face 'top'");
- optionally ``sdf_gradient(x)`` -> the unit gradient of ``sdf`` (the packing's wall-force direction;
  :func:`sdf_gradient_of` takes central differences for a container without one), and
  ``scaled(factor, grid=0.0)`` -> the same solid with every length multiplied by ``factor`` and
  rounded to a multiple of ``grid``.  :func:`dem.pack` works in units of the mean radius on
  ``container.scaled(1 / rbar, 2**-20)``, so that the same seed gives the same packing at every scale, to
  round-off (the quench is chaotic: without the rounding, a last-bit difference between 5 um and 5 m grows
  to per-cent differences in the positions).  A container without it packs in a frame that divides by rbar
  at every query: correct, but scale-invariant only to the quench's chaos.

The primitives here (``Box``, ``Cylinder``) and their constructive combination (``Difference``) are exact.
:class:`dem.surface.TriangleMesh` is the container of a closed triangulated surface (from gmsh, so from any CAD
model or STEP file).
No gmsh here: the ``geometry`` package builds containers from gmsh models.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numba
import numpy as np

from common.checks import positive


def _as_points(x) -> np.ndarray:
    x = np.asarray(x, dtype=float)
    if x.ndim != 2 or x.shape[1] != 3:
        raise ValueError(f"points must have shape (k, 3), got {x.shape}")
    return x


def snap(v, grid: float = 0.0):
    """``v`` rounded to the nearest multiple of ``grid`` (a power of two keeps it exact); ``grid = 0``:
    unchanged."""
    v = np.asarray(v, dtype=float)
    return np.round(v / grid) * grid if grid else v


# The primitives' distances and gradients, compiled: each one pass over the points, 4-6x faster than the numpy
# expressions they replace, and the same bits: the operations, their order and numpy's comparison semantics are
# kept (a 3-vector's norm sums as numpy's ``norm(axis=1)`` does, (a0 + a1) + a2; the cylinder's axial
# coordinate is numpy's own product ``d @ axis``).  The packing asks them at every iteration for the elements
# near a wall; its quench is chaotic, so a last-bit change would change the packing.
# ``tests/test_containers.py`` holds them to the numpy expressions.

@numba.njit(cache=True, nogil=True)
def _box_sdf(x, c, h):  # pragma: no cover - compiled
    out = np.empty(x.shape[0])
    for i in range(x.shape[0]):
        q0, q1, q2 = abs(x[i, 0] - c[0]) - h[0], abs(x[i, 1] - c[1]) - h[1], abs(x[i, 2] - c[2]) - h[2]
        m0, m1, m2 = max(q0, 0.0), max(q1, 0.0), max(q2, 0.0)
        mx = q0 if q0 >= q1 else q1
        mx = mx if mx >= q2 else q2
        out[i] = np.sqrt((m0 * m0 + m1 * m1) + m2 * m2) + min(mx, 0.0)
    return out


@numba.njit(cache=True, nogil=True)
def _box_gradient(x, c, h):  # pragma: no cover - compiled
    g = np.zeros_like(x)
    q, side, o = np.empty(3), np.empty(3), np.empty(3)
    for i in range(x.shape[0]):
        for k in range(3):
            side[k] = 1.0 if x[i, k] >= c[k] else -1.0
            q[k] = abs(x[i, k] - c[k]) - h[k]
            o[k] = max(q[k], 0.0)
        norm = np.sqrt((o[0] * o[0] + o[1] * o[1]) + o[2] * o[2])
        if norm == 0:  # inside: the outward normal of the nearest face (the first of equally near ones)
            k = 0
            for m in range(1, 3):
                if q[m] > q[k]:
                    k = m
            g[i, k] = side[k]
        else:
            for k in range(3):
                g[i, k] = side[k] * o[k] / norm
    return g


@numba.njit(cache=True, inline="always")
def _radial(d, z, axis, i):  # pragma: no cover - compiled
    """Point ``i``'s radial part ``d_i - z_i axis`` and its length."""
    t0, t1, t2 = d[i, 0] - z[i] * axis[0], d[i, 1] - z[i] * axis[1], d[i, 2] - z[i] * axis[2]
    return t0, t1, t2, np.sqrt((t0 * t0 + t1 * t1) + t2 * t2)


@numba.njit(cache=True, nogil=True)
def _cylinder_local(d, z, axis):  # pragma: no cover - compiled
    """(k, 3) the radial parts ``d - z axis`` and (k,) their lengths."""
    radial = np.empty_like(d)
    rho = np.empty(d.shape[0])
    for i in range(d.shape[0]):
        radial[i, 0], radial[i, 1], radial[i, 2], rho[i] = _radial(d, z, axis, i)
    return radial, rho


@numba.njit(cache=True, nogil=True)
def _cylinder_sdf(d, z, axis, radius, half):  # pragma: no cover - compiled
    out = np.empty(d.shape[0])
    for i in range(d.shape[0]):
        q0 = _radial(d, z, axis, i)[3] - radius
        q1 = abs(z[i] - half) - half
        m0, m1 = max(q0, 0.0), max(q1, 0.0)
        mx = q0 if q0 >= q1 else q1
        out[i] = np.sqrt(m0 * m0 + m1 * m1) + min(mx, 0.0)
    return out


@numba.njit(cache=True, nogil=True)
def _cylinder_gradient(d, z, axis, radius, half, any_normal):  # pragma: no cover - compiled
    radial, rho = _cylinder_local(d, z, axis)
    g = np.empty_like(d)
    e_rho = np.empty(3)
    for i in range(d.shape[0]):
        ri = rho[i]
        for k in range(3):
            e_rho[k] = radial[i, k] / ri if ri > 0 else any_normal[k]
        s = 1.0 if z[i] >= half else -1.0
        q_r, q_z = ri - radius, abs(z[i] - half) - half
        o_r, o_z = max(q_r, 0.0), max(q_z, 0.0)
        norm = np.hypot(o_r, o_z)
        for k in range(3):
            e_z = s * axis[k]
            if norm == 0:
                g[i, k] = e_rho[k] if q_r >= q_z else e_z
            else:
                g[i, k] = (o_r * e_rho[k] + o_z * e_z) / norm
    return g


def sdf_gradient_of(part, x, h: float = 1e-7) -> np.ndarray:
    """(k, 3) the unit gradient of a container's signed distance at ``x``: its own ``sdf_gradient``, or
    central differences with a step of ``h`` times its size (a container that has none)."""
    if hasattr(part, "sdf_gradient"):
        return part.sdf_gradient(x)
    lo, hi = part.bounds
    step = h * float(np.max(np.asarray(hi) - np.asarray(lo)))
    g = np.stack([(part.sdf(x + step * e) - part.sdf(x - step * e)) / (2 * step) for e in np.eye(3)], axis=1)
    norm = np.linalg.norm(g, axis=1, keepdims=True)
    return g / np.where(norm > 0, norm, 1.0)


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
        # |max(q, 0)| + min(max_k q_k, 0), q = |x - c| - h
        return _box_sdf(np.ascontiguousarray(_as_points(x)), 0.5 * (self.lo + self.hi), 0.5 * (self.hi - self.lo))

    def sdf_gradient(self, x) -> np.ndarray:
        """(k, 3) the unit gradient of :meth:`sdf`: outside, away from the nearest point of the box; inside, the
        outward normal of the nearest face (the first of equally near ones)."""
        x = np.ascontiguousarray(_as_points(x))
        return _box_gradient(x, 0.5 * (self.lo + self.hi), 0.5 * (self.hi - self.lo))

    def scaled(self, factor: float, grid: float = 0.0) -> Box:
        """The box with its lengths times ``factor``, rounded to multiples of ``grid``."""
        return Box(snap(self.lo * factor, grid), snap(self.hi * factor, grid), rename=dict(self.rename))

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
            setattr(self, name, positive(getattr(self, name), name, "m"))

    def _local(self, x):
        d = np.ascontiguousarray(x - self.base)
        z = d @ self.axis  # numpy's product (BLAS): the compiled kernels take it as given
        return _cylinder_local(d, z, self.axis)[1], z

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
        # |max(q, 0)| + min(max(q), 0), q = (rho - radius, |z - length/2| - length/2)
        d = np.ascontiguousarray(_as_points(x) - self.base)  # C order: the product's bits do not follow the layout
        return _cylinder_sdf(d, d @ self.axis, self.axis, self.radius, 0.5 * self.length)

    def sdf_gradient(self, x) -> np.ndarray:
        """(k, 3) the unit gradient of :meth:`sdf`: outside, away from the nearest point of the cylinder;
        inside, the outward normal of the nearest of the side and the caps."""
        d = np.ascontiguousarray(_as_points(x) - self.base)  # C order: the product's bits do not follow the layout
        # the unit radial direction; on the axis itself any normal to it (the side is then never the nearest)
        any_normal = np.cross(self.axis, np.eye(3)[np.argmin(np.abs(self.axis))])
        return _cylinder_gradient(d, d @ self.axis, self.axis, self.radius, 0.5 * self.length,
                                  any_normal / np.linalg.norm(any_normal))

    def scaled(self, factor: float, grid: float = 0.0) -> Cylinder:
        """The cylinder with its lengths times ``factor``, rounded to multiples of ``grid`` (the unit axis to
        multiples of ``grid * 2**-20``)."""
        return Cylinder(snap(self.base * factor, grid), snap(self.axis, grid * 2.0**-20),
                        float(snap(self.radius * factor, grid)), float(snap(self.length * factor, grid)),
                        rename=dict(self.rename))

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
        self.volume_m3 = positive(self.volume_m3, "volume_m3 (of the solid)", "m^3")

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

    def sdf_gradient(self, x) -> np.ndarray:
        """(k, 3) the unit gradient of :meth:`sdf`: the base's, or the negated gradient of the cutter that
        decides the distance."""
        x = _as_points(x)
        d, g = self.base.sdf(x), sdf_gradient_of(self.base, x)
        for c in self.cutters:
            dc = -c.sdf(x)
            take = dc > d
            if np.any(take):
                d = np.where(take, dc, d)
                g[take] = -sdf_gradient_of(c, x[take])
        return g

    def scaled(self, factor: float, grid: float = 0.0) -> Difference:
        """The solid with its lengths times ``factor`` (each part's rounded to multiples of ``grid``)."""
        return Difference(self.base.scaled(factor, grid), tuple(c.scaled(factor, grid) for c in self.cutters),
                          volume_m3=self.volume_m3 * factor**3)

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
