"""Declarative pieces of a solid: face selectors and OpenCASCADE shapes that a scene file can name.

A face of a user's solid is chosen by the CAD model's own surface tags, or by a predicate ``f(x (3,) [m]) ->
bool`` that holds on every sample point of the face's surfaces (:class:`~geometry.solid.Solid`).  A Python
function cannot be written to a scene file; :class:`Select` is a predicate that can: a plane, a box, or both
at once, and a dict of plain numbers either way (:meth:`Select.to_dict`, :meth:`Select.from_dict`).

:class:`Shape` is one OpenCASCADE primitive (box, cylinder, sphere, torus) by its dimensions in metres;
:func:`from_shapes` fuses some and cuts others into a solid, the way a scene file declares a part without a
CAD file.  gmsh is called here (the only package that may).
"""

from __future__ import annotations

from dataclasses import dataclass, field, fields

import numpy as np

from common.checks import number, positive

#: absolute tolerance [m] of "on the plane" and "in the box" (also relative to the coordinates' size)
TOL_M = 1e-9


def _vector(value, name: str, length: int = 3) -> tuple[float, ...]:
    try:
        v = tuple(float(x) for x in value)
    except (TypeError, ValueError):
        raise ValueError(f"{name} must be a list of {length} numbers [m], got {value!r:.60}") from None
    if len(v) != length or not all(np.isfinite(v)):
        raise ValueError(f"{name} must be a list of {length} finite numbers [m], got {value!r:.60}")
    return v


@dataclass(frozen=True)
class Select:
    """A face predicate made of plain numbers: the surfaces lying in a plane, inside a box, or both.

    plane : ``(point [m], normal)``: every sample point of the surface on the plane through ``point`` normal to
        ``normal`` (any length); ``x_m`` / ``y_m`` / ``z_m`` are the coordinate planes, shorthands for it.
    box_m : ``((x0, y0, z0), (x1, y1, z1))`` [m]: every sample point inside the box (bounds included).
    tol_m : tolerance [m], ``1e-9`` m plus ``1e-9`` of the coordinates' size by default.

    At least one condition; several must all hold.  ``Select(x_m=0.0)`` is the face x = 0;
    ``Select(y_m=8e-3, box_m=((0, 0, 0), (2e-3, 9e-3, 2e-3)))`` the part of the plane y = 8 mm in that box.
    """

    x_m: float | None = None
    y_m: float | None = None
    z_m: float | None = None
    point_m: tuple | None = None
    normal: tuple | None = None
    box_m: tuple | None = None
    tol_m: float = TOL_M
    _planes: tuple = field(default=(), init=False, repr=False, compare=False)

    def __post_init__(self):
        planes = []
        for k, axis in enumerate(("x_m", "y_m", "z_m")):
            v = getattr(self, axis)
            if v is not None:
                v = number(v, axis, "m")
                object.__setattr__(self, axis, v)
                n = np.zeros(3)
                n[k] = 1.0
                planes.append((n * v, n))
        if (self.point_m is None) != (self.normal is None):
            raise ValueError("a plane needs both point_m [m] and normal (or use x_m, y_m or z_m)")
        if self.point_m is not None:
            p, n = _vector(self.point_m, "point_m"), _vector(self.normal, "normal")
            if np.linalg.norm(n) == 0:
                raise ValueError("normal must not be the zero vector")
            object.__setattr__(self, "point_m", p)
            object.__setattr__(self, "normal", n)
            planes.append((np.array(p), np.array(n) / np.linalg.norm(n)))
        if self.box_m is not None:
            try:
                lo, hi = self.box_m
            except (TypeError, ValueError):
                raise ValueError(f"box_m must be [[x0, y0, z0], [x1, y1, z1]] [m], got {self.box_m!r:.60}") from None
            lo, hi = _vector(lo, "box_m[0]"), _vector(hi, "box_m[1]")
            if any(a > b for a, b in zip(lo, hi, strict=True)):
                raise ValueError(f"box_m: each lower bound must not exceed the upper one, got {lo} and {hi}")
            object.__setattr__(self, "box_m", (lo, hi))
        object.__setattr__(self, "tol_m", positive(self.tol_m, "tol_m", "m"))
        if not planes and self.box_m is None:
            raise ValueError("a face selector needs a plane (x_m, y_m, z_m, or point_m and normal) or a box_m")
        object.__setattr__(self, "_planes", tuple(planes))

    def __call__(self, x) -> bool:
        x = np.asarray(x, dtype=float).reshape(3)
        tol = self.tol_m * (1.0 + float(np.abs(x).max()))
        for p, n in self._planes:
            if abs(float(np.dot(x - p, n))) > tol:
                return False
        if self.box_m is not None:
            lo, hi = np.asarray(self.box_m[0]), np.asarray(self.box_m[1])
            if np.any(x < lo - tol) or np.any(x > hi + tol):
                return False
        return True

    def to_dict(self) -> dict:
        """The selector as plain numbers and lists (what a scene file holds); defaults left out."""
        out = {}
        for f in fields(self):
            v = getattr(self, f.name)
            if f.name.startswith("_") or v is None or (f.name == "tol_m" and v == TOL_M):
                continue
            out[f.name] = [list(b) for b in v] if f.name == "box_m" else (list(v) if isinstance(v, tuple) else v)
        return out

    @classmethod
    def from_dict(cls, d: dict) -> Select:
        valid = [f.name for f in fields(cls) if not f.name.startswith("_")]
        unknown = sorted(set(d) - set(valid))
        if unknown:
            raise ValueError(f"unknown face selector keys {unknown}; valid: {', '.join(valid)}")
        return cls(**d)


#: shape kind -> its parameters, in the order gmsh's OCC kernel takes them
SHAPES = {
    "box": ("corner_m", "size_m"),
    "cylinder": ("base_m", "axis_m", "radius_m"),
    "sphere": ("centre_m", "radius_m"),
    "torus": ("centre_m", "major_radius_m", "minor_radius_m", "angle_rad"),
}
_VECTORS = {"corner_m", "size_m", "base_m", "axis_m", "centre_m"}


@dataclass(frozen=True)
class Shape:
    """One OpenCASCADE primitive, in metres: ``Shape("box", corner_m=..., size_m=...)``,
    ``Shape("cylinder", base_m=..., axis_m=... (its length too), radius_m=...)``,
    ``Shape("sphere", centre_m=..., radius_m=...)``, ``Shape("torus", centre_m=..., major_radius_m=...,
    minor_radius_m=..., angle_rad=2 pi)`` (a torus about the z axis through ``centre_m``)."""

    kind: str
    params: dict

    def __post_init__(self):
        if self.kind not in SHAPES:
            raise ValueError(f"unknown shape {self.kind!r}; valid: {', '.join(SHAPES)}")
        names = SHAPES[self.kind]
        given = dict(self.params)
        if self.kind == "torus":
            given.setdefault("angle_rad", 2 * np.pi)
        unknown, missing = sorted(set(given) - set(names)), [n for n in names if n not in given]
        if unknown or missing:
            extra = (f"; unknown: {unknown}" if unknown else "") + (f"; missing: {missing}" if missing else "")
            raise ValueError(f"shape {self.kind!r} takes {', '.join(names)}{extra}")
        clean = {}
        for n in names:
            if n in _VECTORS:
                clean[n] = _vector(given[n], f"{self.kind}.{n}")
            else:
                clean[n] = positive(given[n], f"{self.kind}.{n}", "rad" if n.endswith("_rad") else "m")
        if self.kind == "box" and min(clean["size_m"]) <= 0:
            raise ValueError(f"box.size_m must be positive in each direction, got {clean['size_m']}")
        if self.kind == "cylinder" and np.linalg.norm(clean["axis_m"]) == 0:
            raise ValueError("cylinder.axis_m must not be the zero vector (it gives the axis and the length)")
        if self.kind == "torus" and clean["minor_radius_m"] >= clean["major_radius_m"]:
            raise ValueError("torus.minor_radius_m must be smaller than major_radius_m")
        object.__setattr__(self, "params", clean)

    def add(self) -> int:
        """Add the shape to the current gmsh OCC model; return its volume tag."""
        import gmsh

        occ, p = gmsh.model.occ, self.params
        if self.kind == "box":
            return occ.addBox(*p["corner_m"], *p["size_m"])
        if self.kind == "cylinder":
            return occ.addCylinder(*p["base_m"], *p["axis_m"], p["radius_m"])
        if self.kind == "sphere":
            return occ.addSphere(*p["centre_m"], p["radius_m"])
        return occ.addTorus(*p["centre_m"], p["major_radius_m"], p["minor_radius_m"], angle=p["angle_rad"])

    def to_dict(self) -> dict:
        return {self.kind: {k: list(v) if isinstance(v, tuple) else v for k, v in self.params.items()}}

    @classmethod
    def from_dict(cls, d: dict) -> Shape:
        if not isinstance(d, dict) or len(d) != 1:
            raise ValueError(f"a shape is one table {{kind = {{...}}}}, kind one of {', '.join(SHAPES)}; got {d!r:.80}")
        (kind, params), = d.items()
        if not isinstance(params, dict):
            raise ValueError(f"shape {kind!r}: its parameters must be a table ({', '.join(SHAPES.get(kind, ()))})")
        return cls(kind, params)


def from_shapes(name: str, add, cut=(), faces: dict | None = None, probes: dict | None = None):
    """A solid from OCC primitives: the union of ``add``, minus the union of ``cut`` (:class:`Shape` each);
    ``faces`` as for :func:`~geometry.solid.from_occ` (predicates, e.g. :class:`Select`, or surface tags)."""
    from .solid import from_occ

    add, cut = tuple(add), tuple(cut)
    if not add:
        raise ValueError("a solid from shapes needs at least one shape to add")

    def builder():
        import gmsh

        occ = gmsh.model.occ
        parts = [(3, s.add()) for s in add]
        if len(parts) > 1:
            parts, _ = occ.fuse(parts[:1], parts[1:])
        if cut:
            occ.cut(parts, [(3, s.add()) for s in cut])

    return from_occ(name, builder, faces=faces or {}, probes=probes)
