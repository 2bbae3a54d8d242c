"""A scene: a user's verification problem declared once, run by both DEM models and the FEM reference.

A :class:`Scene` names the solid, the material, the electrodes, the physics, what to measure and the sweep.
It is a :class:`~workbench.case.Case`: the runner, the cache, the report and the trade plots take it as they take
the built-in cases, and it writes its own FEM reference (P1 and P2 on a refinement sequence chosen from the
solid's size, the reference value extrapolated by Richardson).  Two ways in:

- Python: ``Scene(name=..., solid=..., electrodes={...}, ...)``; ``scene.run(sizes=..., jobs=2)``;
- a scene file (TOML, read by Python's own ``tomllib``): ``python -m cases run my_scene.toml``
  (:mod:`workbench.scene_file`: every key, its unit and its default; errors name the key and the line).

What a scene computes, and nothing else (:mod:`workbench.scene_points`):

- every point packs the solid, builds the model, solves the network once with each model's own electrodes
  (faces for ``dem-laguerre``, the elements touching them for ``dem-paper``); with ``joule`` it heats the
  network from that one field (``dem.thermal``: no thermal work for an electrical scene);
- the FEM reference meshes the same solid (``geometry``) and solves it (``fem_reference``), also once per
  mesh;
- measured: the resistance, each electrode's current (or its potential, when it is driven by a current), the
  potential and temperature rise at points, along lines, averaged over faces and over regions, the
  heat-capacity-weighted mean rise, and the whole field (:mod:`workbench.field_compare`: the DEM element values
  against the finest FEM field at the element centres, a volume-weighted L2 norm and a max norm).

Names in ``results.csv`` (:mod:`workbench.quantities`): ``resistance_ohm``, ``current_A@<electrode>``,
``potential_V@<electrode>`` (current-driven), ``<field>@<point|face|region>``, ``profile:<field>@<line>``
(column ``s_m``, the distance along the line), ``temperature_rise_K@mean_weighted``, ``<field>@field_L2`` and
``<field>@field_max`` (errors themselves: ``rel_error`` is the norm), with ``<field>`` one of
``potential_V``, ``temperature_rise_K``.  Several bodies add, per interface ``<a>|<b>`` (names in alphabetical
order): ``interface_area_m2`` (the area the model sees), and where the joint is imperfect
``potential_jump_V`` and ``contact_power_W`` (``r_c > 0``), ``temperature_jump_K`` (``h_c < inf``), the jumps
area means of ``a``'s side minus ``b``'s.
"""

from __future__ import annotations

import math
import re
from dataclasses import dataclass, field, fields, replace
from pathlib import Path

import numpy as np

import dem
from materials import MATERIALS, OUTSIDE, PROPERTIES, TEMPERATURE_PROPERTIES, Bodies, Contact, Linear, Material, Table

from . import quantities
from .case import Case

#: the fields a scene can measure, and the physics each needs
FIELDS = {"potential_V": "electrical", "temperature_rise_K": "joule"}
#: measurement names a scene keeps for itself
RESERVED = {"field_L2", "field_max", "mean_weighted"}
_NAME = re.compile(r"^[A-Za-z][A-Za-z0-9_.+-]*$")


class SceneError(ValueError):
    """A scene declaration that cannot be run: ``key`` is where (``electrodes.in.face``), ``message`` why."""

    def __init__(self, key: str, message: str):
        self.key, self.message = key, message
        super().__init__(f"{key}: {message}" if key else message)


# -- reading plain values (a scene file's tables, or a Python user's arguments) ------------------------------
def table(d, key: str, valid, required=()) -> dict:
    """``d`` as a dict whose keys are among ``valid`` and include ``required``; else a SceneError naming the
    key (an SI unit hint when a key differs from a valid one only by its unit suffix)."""
    if not isinstance(d, dict):
        raise SceneError(key, f"expected a table with keys {', '.join(valid)}, got {type(d).__name__} {d!r:.60}")
    for k in d:
        if k not in valid:
            stem = str(k).rsplit("_", 1)[0]
            near = [v for v in valid if v.rsplit("_", 1)[0] == stem and v != k]
            hint = f" (units are SI: did you mean {near[0]!r}?)" if near else ""
            raise SceneError(_join(key, k), f"unknown key{hint}; valid keys here: {', '.join(valid)}")
    for k in required:
        if k not in d:
            raise SceneError(_join(key, k), f"is required (keys here: {', '.join(valid)})")
    return d


def _join(key: str, k) -> str:
    return f"{key}.{k}" if key else str(k)


def number(v, key: str, unit: str, low: float | None = None, open_low: bool = False,
           high: float | None = None) -> float:
    """A finite number in ``[low, high]`` (``(low, ...`` with ``open_low``), or a SceneError saying the unit."""
    rng = ""
    if low is not None:
        rng = f" {'>' if open_low else '>='} {low:g}"
    if high is not None:
        rng += f"{' and' if rng else ''} <= {high:g}"
    if isinstance(v, bool) or not isinstance(v, (int, float, np.integer, np.floating)) or not math.isfinite(v):
        raise SceneError(key, f"expected a finite number{rng} [{unit}], got {v!r:.60}")
    v = float(v)
    if (low is not None and (v < low or (open_low and v == low))) or (high is not None and v > high):
        raise SceneError(key, f"expected a number{rng} [{unit}], got {v:g}")
    return v


def integer(v, key: str, low: int) -> int:
    if isinstance(v, bool) or not isinstance(v, (int, np.integer)) or v < low:
        raise SceneError(key, f"expected an integer >= {low}, got {v!r:.60}")
    return int(v)


def boolean(v, key: str) -> bool:
    if not isinstance(v, (bool, np.bool_)):
        raise SceneError(key, f"expected true or false, got {v!r:.60}")
    return bool(v)


def text(v, key: str, choices=None) -> str:
    if not isinstance(v, str) or not v:
        raise SceneError(key, f"expected a non-empty string, got {v!r:.60}")
    if choices is not None and v not in choices:
        raise SceneError(key, f"{v!r} is not one of {', '.join(map(str, choices))}")
    return v


def vector(v, key: str) -> tuple:
    if isinstance(v, (str, bytes)) or not hasattr(v, "__len__") or len(v) != 3:
        raise SceneError(key, f"expected a point [x, y, z] in metres, got {v!r:.60}")
    return tuple(number(x, f"{key}[{k}]", "m") for k, x in enumerate(v))


def name_of(v, key: str, what: str) -> str:
    if not isinstance(v, str) or not _NAME.match(v):
        raise SceneError(key, f"{what} names start with a letter and hold letters, digits and _ . + - only, "
                              f"got {v!r:.40}")
    if v in RESERVED:
        raise SceneError(key, f"{v!r} is kept for the scene's own quantities ({', '.join(sorted(RESERVED))})")
    return v


def integers(v, key: str, low: int) -> tuple:
    if isinstance(v, (str, bytes)) or not hasattr(v, "__iter__"):
        raise SceneError(key, f"expected a list of integers >= {low}, got {v!r:.60}")
    out = tuple(integer(x, f"{key}[{k}]", low) for k, x in enumerate(v))
    if not out:
        raise SceneError(key, "expected at least one value")
    return out


# -- the solid ------------------------------------------------------------------------------------------------
@dataclass(frozen=True)
class BuiltinSolid:
    """One of ``geometry.SOLIDS`` (``rod``, ``plate``, ...), with its keyword arguments (lengths in m)."""

    name: str
    params: dict = field(default_factory=dict)

    def build(self, folder=None):
        import geometry

        try:
            return geometry.SOLIDS[self.name](**self.params)
        except TypeError as exc:
            raise SceneError("solid.params", f"{self.name}: {exc}") from None


@dataclass(frozen=True)
class StepSolid:
    """A STEP file (its path relative to the scene file's folder) and its named faces: CAD surface tags or
    :class:`geometry.Select` predicates.  ``data``: the file's bytes, carried when the scene travels to a
    worker on another machine (:meth:`Scene.__getstate__`), where the path may not exist."""

    path: str
    faces: dict
    data: bytes | None = field(default=None, compare=False, repr=False)
    bodies: dict = field(default_factory=dict)  # {body name: CAD volume tag(s) or None (the rest)}

    def resolve(self, folder=None) -> Path:
        path = Path(self.path)
        return path if path.is_absolute() or folder is None else Path(folder) / path

    def build(self, folder=None):
        import geometry

        path = self.resolve(folder)
        if not path.is_file() and self.data is not None:  # a worker without the file: the bytes it came with
            import hashlib
            import tempfile

            path = Path(tempfile.gettempdir()) / "demfem_step" / f"{hashlib.sha1(self.data).hexdigest()[:12]}.step"
            path.parent.mkdir(parents=True, exist_ok=True)
            if not path.is_file():
                tmp = path.with_suffix(".part")
                tmp.write_bytes(self.data)
                tmp.replace(path)
        if not path.is_file():
            raise SceneError("solid.step", f"STEP file {str(path)!r} does not exist")
        try:
            return geometry.from_step(path, self.faces, bodies=self.bodies)
        except ValueError as exc:
            raise SceneError("solid.step", str(exc)) from None


@dataclass(frozen=True)
class ShapesSolid:
    """OpenCASCADE primitives (:class:`geometry.Shape`): the union of ``add`` minus the union of ``cut``."""

    name: str
    add: tuple
    cut: tuple = ()
    faces: dict = field(default_factory=dict)

    def build(self, folder=None):
        import geometry

        return geometry.from_shapes(self.name, self.add, self.cut, self.faces)


def _face_spec(v, key: str):
    """A face of a CAD solid: a surface tag, a list of them, or a :class:`geometry.Select` table."""
    from geometry import Select

    if isinstance(v, Select) or callable(v):
        return v
    if isinstance(v, bool):
        raise SceneError(key, f"expected a CAD surface tag, a list of tags or a selector table, got {v!r}")
    if isinstance(v, (int, np.integer)):
        return int(v)
    if isinstance(v, (list, tuple)) and v and all(isinstance(t, (int, np.integer)) and not isinstance(t, bool)
                                                   for t in v):
        return tuple(int(t) for t in v)
    if isinstance(v, dict):
        try:
            return Select.from_dict(v)
        except (TypeError, ValueError) as exc:
            raise SceneError(key, f"{exc} (a selector: x_m, y_m or z_m, point_m and normal, box_m, tol_m)") from None
    raise SceneError(key, "expected a CAD surface tag (int), a list of tags, or a selector table "
                          "{x_m = ...} / {box_m = [[...], [...]]} / {point_m = [...], normal = [...]}; "
                          f"got {v!r:.60}")


def _faces_to_dict(faces: dict, key: str) -> dict:
    from geometry import Select

    out = {}
    for n, v in faces.items():
        if isinstance(v, Select):
            out[n] = v.to_dict()
        elif isinstance(v, (int, tuple, list)):
            out[n] = v if isinstance(v, int) else list(v)
        else:
            raise SceneError(_join(key, n), "a Python function cannot be written to a scene file: give the face "
                                            "as CAD surface tags or a geometry.Select")
    return out


def solid_from_dict(d: dict, name: str):
    from geometry import SOLIDS, Shape

    kinds = [k for k in ("builtin", "step", "add") if k in d]
    if len(kinds) != 1:
        raise SceneError("solid", "give exactly one of builtin = \"<name>\" (" + ", ".join(SOLIDS) + "), "
                                  "step = \"<file>\", or add = [<shapes>] (OCC primitives)")
    if kinds == ["builtin"]:
        table(d, "solid", ("builtin", "params", "surface_h_m"))
        params = table(d.get("params", {}), "solid.params", tuple(d.get("params", {})))
        return BuiltinSolid(text(d["builtin"], "solid.builtin", tuple(SOLIDS)), dict(params))
    faces = table(d.get("faces", {}), "solid.faces", tuple(d.get("faces", {})))
    faces = {name_of(k, f"solid.faces.{k}", "face"): _face_spec(v, f"solid.faces.{k}") for k, v in faces.items()}
    if kinds == ["step"]:
        table(d, "solid", ("step", "faces", "surface_h_m", "bodies"))
        bodies = table(d.get("bodies", {}), "solid.bodies", tuple(d.get("bodies", {})))
        for k, v in bodies.items():
            if not (isinstance(v, int) and not isinstance(v, bool)) and not (
                    isinstance(v, list) and v and all(isinstance(t, int) and not isinstance(t, bool) for t in v)):
                raise SceneError(f"solid.bodies.{k}", "expected a CAD volume tag (int) or a list of them "
                                                      f"(geometry.Solid.volumes() lists them), got {v!r:.60}")
        return StepSolid(text(d["step"], "solid.step"), faces,
                         bodies={name_of(k, f"solid.bodies.{k}", "body"): v for k, v in bodies.items()})
    table(d, "solid", ("add", "cut", "faces", "surface_h_m"))
    shapes = {}
    for part in ("add", "cut"):
        items = d.get(part, [])
        if not isinstance(items, list) or (part == "add" and not items):
            raise SceneError(f"solid.{part}", "expected a list of shapes, each {box = {...}} / {cylinder = {...}} / "
                                              "{sphere = {...}} / {torus = {...}}")
        out = []
        for k, s in enumerate(items):
            try:
                out.append(Shape.from_dict(s))
            except ValueError as exc:
                raise SceneError(f"solid.{part}[{k}]", str(exc)) from None
        shapes[part] = tuple(out)
    return ShapesSolid(name, shapes["add"], shapes["cut"], faces)


def solid_to_dict(s) -> dict:
    if isinstance(s, BuiltinSolid):
        return {"builtin": s.name, **({"params": dict(s.params)} if s.params else {})}
    if isinstance(s, StepSolid):
        return {"step": s.path, "faces": _faces_to_dict(s.faces, "solid.faces"),
                **({"bodies": dict(s.bodies)} if s.bodies else {})}
    if isinstance(s, ShapesSolid):
        out = {"add": [p.to_dict() for p in s.add]}
        if s.cut:
            out["cut"] = [p.to_dict() for p in s.cut]
        return {**out, "faces": _faces_to_dict(s.faces, "solid.faces")}
    raise SceneError("solid", "a geometry.Solid built in Python cannot be written to a scene file: give the solid "
                              "as builtin, step or add (shapes)")


# -- electrodes, physics, measurements, sweep, FEM -----------------------------------------------------------
@dataclass(frozen=True)
class Electrode:
    """A named face at a potential [V], or driven by a total current [A] into the body (an equipotential
    whose potential is found); exactly one of the two."""

    face: str
    potential_V: float | None = None
    current_A: float | None = None

    @property
    def driven(self) -> bool:
        return self.current_A is not None

    @property
    def value(self) -> float:
        return self.current_A if self.driven else self.potential_V


@dataclass(frozen=True)
class Convection:
    """A face cooled by convection, ``-lam dT/dn = h (T - T_inf)``: ``h_W_m2K`` [W/(m^2 K)] >= 0 (0: insulated)
    and the ambient ``T_inf_K`` [K]."""

    h_W_m2K: float
    T_inf_K: float = 293.15


@dataclass(frozen=True)
class Joule:
    """Joule heating over ``t_end_s`` [s] from ``T0_K`` [K], or its steady state (``steady``).

    eta : share of the electrical power turned into heat, in [0, 1].  conduction : heat conduction between
    elements (eq. 16) on or off (off: each element heats by its own source, exactly in time).  fixed_K :
    ``{face: temperature [K]}`` held faces; convection : ``{face: Convection}`` cooled faces (both need
    conduction); every other face is insulated.  steady : solve the steady state once (``t_end_s`` is then
    ignored; it needs a held or cooled face).  scheme, dt_s : the DEM's time scheme (``explicit``,
    ``backward-euler``, ``crank-nicolson``) and step [s] (``None``: ``dt_monotone`` for the explicit scheme,
    ``t_end_s / 20`` for the implicit ones).  fem_scheme, fem_steps : the FEM's (``crank-nicolson`` or
    ``backward-euler``) and its number of steps.

    With a material whose properties depend on temperature (a :mod:`materials` law) the network is re-solved
    as the body heats (``dem.thermal.simulate_coupled``, ``fem_reference.solve_coupled``): coupling_rtol, the
    fixed-point tolerance of a step; max_K [K], the temperature taken as a runaway (the run stops there and
    the scene reports when, ``runaway_t_s``, and how hot, ``runaway_T_K``).
    """

    t_end_s: float | None
    T0_K: float = 293.15
    eta: float = 1.0
    conduction: bool = True
    fixed_K: dict = field(default_factory=dict)
    convection: dict = field(default_factory=dict)
    steady: bool = False
    scheme: str = "explicit"
    dt_s: float | None = None
    fem_scheme: str = "crank-nicolson"
    fem_steps: int = 20
    coupling_rtol: float = 1e-4
    max_K: float = 3000.0


@dataclass(frozen=True)
class Line:
    """A segment ``start_m -> end_m`` [m]: the DEM elements within ``band_m`` of it (default 2 rbar) binned in
    ``bins`` along it (volume-weighted means), the FEM along the segment at the bin centres."""

    start_m: tuple
    end_m: tuple
    bins: int = 16
    band_m: float | None = None


@dataclass(frozen=True)
class Region:
    """A box (``box_m = ((x0, y0, z0), (x1, y1, z1))``) or a sphere (``centre_m``, ``radius_m``) [m]: the
    volume-weighted mean over the DEM elements whose centres lie in it and over the FEM's quadrature points
    in it."""

    box_m: tuple | None = None
    centre_m: tuple | None = None
    radius_m: float | None = None

    def inside(self, x: np.ndarray) -> np.ndarray:
        x = np.atleast_2d(x)
        if self.box_m is not None:
            lo, hi = np.asarray(self.box_m[0]), np.asarray(self.box_m[1])
            return np.all((x >= lo) & (x <= hi), axis=1)
        return np.linalg.norm(x - np.asarray(self.centre_m), axis=1) <= self.radius_m


@dataclass(frozen=True)
class Measure:
    """What a scene measures besides the field norms (each location measures every field of ``fields``).

    resistance : the two electrodes' resistance (``None``: when the scene has exactly two electrodes).
    fields : which fields (``potential_V``, ``temperature_rise_K``); ``None``: every one the physics gives.
    points : ``{name: (x, y, z) [m]}``; lines : ``{name: Line}``; faces : ``{name: face}`` (face means);
    regions : ``{name: Region}``.  field : compare the whole field with the FEM's (default true).
    """

    resistance: bool | None = None
    fields: tuple | None = None
    points: dict = field(default_factory=dict)
    lines: dict = field(default_factory=dict)
    faces: dict = field(default_factory=dict)
    regions: dict = field(default_factory=dict)
    field: bool = True


@dataclass(frozen=True)
class Sweep:
    """Element counts, packing seeds and conductance models (``dem.MODELS``)."""

    sizes: tuple = (2000, 5000)
    seeds: tuple = (1, 2, 3)
    models: tuple = ("dem-paper", "dem-laguerre")


#: explicit FEM mesh sizes may give up to this many times ``FemPlan.max_dofs`` (estimated) degrees of freedom
FEM_DOFS_FACTOR = 10


@dataclass(frozen=True)
class FemPlan:
    """The FEM reference: Lagrange ``orders`` (1, 2) on the meshes ``h_m`` ``{order: (h [m], ...)}``.

    ``h_m=None`` chooses them from the solid's size: ``levels`` sizes falling by sqrt 2 from ``h0 = V / A`` (volume
    over surface: half the thickness of a plate, half the radius of a rod), the finest P2 mesh kept under
    ``max_dofs`` degrees of freedom.  The reference value of each quantity is the Richardson extrapolation of
    the finest three meshes of the highest order (the finest value where they are not yet asymptotic); the
    field reference is that order's finest field.  ``grading``: refine towards the solid's re-entrant edges
    (declared, or found by the CAD kernel) to a quarter of h there, growing back to h over ``grading_m`` [m]
    (default ``2 h0``).  ``orders=()`` (Python only): no FEM, for a case whose references are exact.
    """

    orders: tuple = (1, 2)
    h_m: dict | None = None
    levels: int = 4
    max_dofs: int = 150_000
    grading: bool = True
    grading_m: float | None = None


def _electrode(d, key: str) -> Electrode:
    table(d, key, ("face", "potential_V", "current_A"), required=("face",))
    if ("potential_V" in d) == ("current_A" in d):
        raise SceneError(key, "give exactly one of potential_V [V] or current_A [A]")
    face = text(d["face"], f"{key}.face")
    if "potential_V" in d:
        return Electrode(face, potential_V=number(d["potential_V"], f"{key}.potential_V", "V"))
    return Electrode(face, current_A=number(d["current_A"], f"{key}.current_A", "A"))


def _convection(d, key: str) -> Convection:
    if isinstance(d, Convection):
        return d
    table(d, key, ("h_W_m2K", "T_inf_K"), required=("h_W_m2K",))
    return Convection(number(d["h_W_m2K"], f"{key}.h_W_m2K", "W/(m^2 K)", 0),
                      number(d.get("T_inf_K", 293.15), f"{key}.T_inf_K", "K", 0))


def _joule(d) -> Joule:
    valid = tuple(f.name for f in fields(Joule))
    steady = boolean(d.get("steady", False), "joule.steady") if isinstance(d, dict) else False
    table(d, "joule", valid, required=() if steady else ("t_end_s",))
    fixed = table(d.get("fixed_K", {}), "joule.fixed_K", tuple(d.get("fixed_K", {})))
    conv = table(d.get("convection", {}), "joule.convection", tuple(d.get("convection", {})))
    dt = d.get("dt_s")
    t_end = d.get("t_end_s")
    return Joule(t_end_s=None if t_end is None else number(t_end, "joule.t_end_s", "s", 0, open_low=True),
                 convection={text(k, f"joule.convection.{k}"): _convection(v, f"joule.convection.{k}")
                             for k, v in conv.items()},
                 steady=steady,
                 coupling_rtol=number(d.get("coupling_rtol", 1e-4), "joule.coupling_rtol", "-", 0, open_low=True,
                                      high=0.1),
                 max_K=number(d.get("max_K", 3000.0), "joule.max_K", "K", 0, open_low=True),
                 T0_K=number(d.get("T0_K", 293.15), "joule.T0_K", "K", 0),
                 eta=number(d.get("eta", 1.0), "joule.eta", "-", 0, high=1),
                 conduction=boolean(d.get("conduction", True), "joule.conduction"),
                 fixed_K={text(k, f"joule.fixed_K.{k}"): number(v, f"joule.fixed_K.{k}", "K", 0)
                          for k, v in fixed.items()},
                 scheme=text(d.get("scheme", "explicit"), "joule.scheme", tuple(dem.thermal.SCHEMES)),
                 dt_s=None if dt is None else number(dt, "joule.dt_s", "s", 0, open_low=True),
                 fem_scheme=text(d.get("fem_scheme", "crank-nicolson"), "joule.fem_scheme",
                                 ("crank-nicolson", "backward-euler")),
                 fem_steps=integer(d.get("fem_steps", 20), "joule.fem_steps", 1))


def _region(d, key: str) -> Region:
    table(d, key, ("box_m", "sphere"))
    if ("box_m" in d) == ("sphere" in d):
        raise SceneError(key, "give exactly one of box_m = [[x0, y0, z0], [x1, y1, z1]] or "
                              "sphere = {centre_m = [...], radius_m = ...}")
    if "box_m" in d:
        b = d["box_m"]
        if not isinstance(b, (list, tuple)) or len(b) != 2:
            raise SceneError(f"{key}.box_m", "expected [[x0, y0, z0], [x1, y1, z1]] [m]")
        lo, hi = vector(b[0], f"{key}.box_m[0]"), vector(b[1], f"{key}.box_m[1]")
        if any(a >= c for a, c in zip(lo, hi, strict=True)):
            raise SceneError(f"{key}.box_m", f"each lower bound must be below the upper one, got {lo} and {hi}")
        return Region(box_m=(lo, hi))
    s = table(d["sphere"], f"{key}.sphere", ("centre_m", "radius_m"), required=("centre_m", "radius_m"))
    return Region(centre_m=vector(s["centre_m"], f"{key}.sphere.centre_m"),
                  radius_m=number(s["radius_m"], f"{key}.sphere.radius_m", "m", 0, open_low=True))


def _measure(d) -> Measure:
    table(d, "measure", tuple(f.name for f in fields(Measure)))
    fl = d.get("fields")
    if fl is not None:
        if isinstance(fl, str) or not isinstance(fl, (list, tuple)) or not fl:
            raise SceneError("measure.fields", f"expected a list of fields among {', '.join(FIELDS)}")
        fl = tuple(text(f, f"measure.fields[{k}]", tuple(FIELDS)) for k, f in enumerate(fl))
    res = d.get("resistance")
    out = {"resistance": None if res is None else boolean(res, "measure.resistance"), "fields": fl,
           "field": boolean(d.get("field", True), "measure.field")}
    pts = table(d.get("points", {}), "measure.points", tuple(d.get("points", {})))
    out["points"] = {name_of(k, f"measure.points.{k}", "point"): vector(v, f"measure.points.{k}")
                     for k, v in pts.items()}
    lines = table(d.get("lines", {}), "measure.lines", tuple(d.get("lines", {})))
    out["lines"] = {}
    for k, v in lines.items():
        key = f"measure.lines.{k}"
        table(v, key, ("start_m", "end_m", "bins", "band_m"), required=("start_m", "end_m"))
        a, b = vector(v["start_m"], f"{key}.start_m"), vector(v["end_m"], f"{key}.end_m")
        if a == b:
            raise SceneError(key, "start_m and end_m must differ")
        band = v.get("band_m")
        out["lines"][name_of(k, key, "line")] = Line(a, b, integer(v.get("bins", 16), f"{key}.bins", 1),
                                                     None if band is None else number(band, f"{key}.band_m", "m", 0,
                                                                                      open_low=True))
    faces = table(d.get("faces", {}), "measure.faces", tuple(d.get("faces", {})))
    out["faces"] = {name_of(k, f"measure.faces.{k}", "face mean"): text(v, f"measure.faces.{k}")
                    for k, v in faces.items()}
    regions = table(d.get("regions", {}), "measure.regions", tuple(d.get("regions", {})))
    out["regions"] = {name_of(k, f"measure.regions.{k}", "region"): _region(v, f"measure.regions.{k}")
                      for k, v in regions.items()}
    return Measure(**out)


def _fem(d) -> FemPlan:
    table(d, "fem", tuple(f.name for f in fields(FemPlan)))
    orders = integers(d.get("orders", (1, 2)), "fem.orders", 1)
    for k, o in enumerate(orders):
        if o not in (1, 2):
            raise SceneError(f"fem.orders[{k}]", f"FEM orders are 1 and 2, got {o}")
    h = d.get("h_m")
    if h is not None:
        if isinstance(h, dict):
            table(h, "fem.h_m", tuple(f"p{o}" for o in orders))
            h = {int(k[1:]): v for k, v in h.items()}
        else:
            h = dict.fromkeys(orders, h)
        for o in orders:
            if o not in h:
                raise SceneError("fem.h_m", f"no mesh sizes for order {o} (give p{o} = [...])")
        h = {o: _sizes(v, f"fem.h_m.p{o}") for o, v in h.items()}
    g = d.get("grading_m")
    return FemPlan(orders=tuple(sorted(set(orders))), h_m=h, levels=integer(d.get("levels", 4), "fem.levels", 1),
                   max_dofs=integer(d.get("max_dofs", 150_000), "fem.max_dofs", 1000),
                   grading=boolean(d.get("grading", True), "fem.grading"),
                   grading_m=None if g is None else number(g, "fem.grading_m", "m", 0, open_low=True))


def _sizes(v, key: str) -> tuple:
    if isinstance(v, (str, bytes)) or not hasattr(v, "__iter__") or not len(v):
        raise SceneError(key, "expected a list of mesh sizes [m]")
    return tuple(sorted((number(x, f"{key}[{k}]", "m", 0, open_low=True) for k, x in enumerate(v)), reverse=True))


def _material(v) -> Material | Bodies:
    if isinstance(v, (Material, Bodies)):
        return v
    if isinstance(v, str):
        if v not in MATERIALS:
            raise SceneError("material", f"unknown material {v!r}; built-in: {', '.join(MATERIALS)}, or a table "
                                         "[material] with name and "
                                         + ", ".join(f"{k} [{u}]" for k, (_, u) in PROPERTIES.items()))
        return MATERIALS[v]
    table(v, "material", ("name", *PROPERTIES), required=("name",))
    props = {}
    for k, val in v.items():
        if k == "name":
            continue
        if isinstance(val, dict) and k in TEMPERATURE_PROPERTIES:
            props[k] = _law(val, f"material.{k}", PROPERTIES[k][1])
        else:
            props[k] = number(val, f"material.{k}", PROPERTIES[k][1], 0, open_low=True)
    try:
        return Material(v["name"], **props)
    except ValueError as exc:
        raise SceneError("material", str(exc)) from None


def _bodies(d: dict, contacts) -> tuple[Bodies, dict | None]:
    """``[bodies.<name>]`` tables (``material``, optional ``region``) and ``[[contacts]]`` -> ``(Bodies,
    regions or None)``."""
    table(d, "bodies", tuple(d))
    if len(d) < 2:
        raise SceneError("bodies", "give two or more bodies [bodies.<name>], each with its material")
    mats, regions = {}, {}
    for k, v in d.items():
        key = f"bodies.{k}"
        name_of(k, key, "body")
        table(v, key, ("material", "region"), required=("material",))
        try:
            mats[k] = _material(v["material"])
        except SceneError as exc:  # the key within the body's table
            raise SceneError(f"{key}.{exc.key}", exc.message) from None
        regions[k] = _region(v["region"], f"{key}.region") if "region" in v else None
    out = {}
    if not isinstance(contacts, list):
        raise SceneError("contacts", "expected [[contacts]] tables: between = [a, b], r_c_ohm_m2, h_c_W_m2K")
    for i, c in enumerate(contacts):
        key = f"contacts[{i}]"
        table(c, key, ("between", "r_c_ohm_m2", "h_c_W_m2K"), required=("between",))
        pair = c["between"]
        if not (isinstance(pair, list) and len(pair) == 2 and all(isinstance(b, str) for b in pair)):
            raise SceneError(f"{key}.between", f"expected two body names [a, b], got {pair!r:.60}")
        for b in pair:
            if b not in mats:
                raise SceneError(f"{key}.between", f"no body {b!r}; bodies: {', '.join(mats)}")
        h = c.get("h_c_W_m2K", math.inf)
        try:
            out[tuple(pair)] = Contact(number(c.get("r_c_ohm_m2", 0.0), f"{key}.r_c_ohm_m2", "ohm m^2", 0),
                                       h if (isinstance(h, float) and math.isinf(h) and h > 0) else
                                       number(h, f"{key}.h_c_W_m2K", "W/(m^2 K)", 0, open_low=True))
        except ValueError as exc:
            raise SceneError(key, str(exc)) from None
    try:
        bodies = Bodies(mats, out)
    except ValueError as exc:
        raise SceneError("contacts", str(exc)) from None
    return bodies, (regions if any(r is not None for r in regions.values()) else None)


def _bodies_to(b: Bodies, regions) -> tuple[dict, list]:
    def region(r):
        if r is None:
            return {}
        if not isinstance(r, Region):
            raise SceneError("regions", "a Python predicate cannot be written to a scene file: give the region as a "
                                        "Region (box_m or sphere)")
        return {"region": ({"box_m": [list(r.box_m[0]), list(r.box_m[1])]} if r.box_m is not None else
                           {"sphere": {"centre_m": list(r.centre_m), "radius_m": r.radius_m}})}

    d = {k: {"material": _material_to(m), **region((regions or {}).get(k))} for k, m in b.materials.items()}
    contacts = [{"between": list(pair), "r_c_ohm_m2": c.r_c_ohm_m2,
                 **({"h_c_W_m2K": c.h_c_W_m2K} if math.isfinite(c.h_c_W_m2K) else {})}
                for pair, c in b.contacts.items()]
    return d, contacts


def _law(d, key: str, unit: str):
    """``{value, alpha_per_K, T_ref_K}`` (a :class:`materials.Linear`) or ``{T_K, values, outside}`` (a
    :class:`materials.Table`)."""
    if "T_K" in d or "values" in d:
        table(d, key, ("T_K", "values", "outside"), required=("T_K", "values"))
        try:
            return Table(tuple(d["T_K"]), tuple(d["values"]), text(d.get("outside", "refuse"), f"{key}.outside",
                                                                    OUTSIDE))
        except (TypeError, ValueError) as exc:
            raise SceneError(key, str(exc)) from None
    table(d, key, ("value", "alpha_per_K", "T_ref_K"), required=("value", "alpha_per_K"))
    return Linear(number(d["value"], f"{key}.value", unit, 0, open_low=True),
                  number(d["alpha_per_K"], f"{key}.alpha_per_K", "1/K"),
                  number(d.get("T_ref_K", 293.15), f"{key}.T_ref_K", "K", 0))


def _law_to(v):
    if isinstance(v, Linear):
        return {"value": v.value, "alpha_per_K": v.alpha_per_K, "T_ref_K": v.T_ref_K}
    if isinstance(v, Table):
        return {"T_K": list(v.T_K), "values": list(v.values), "outside": v.outside}
    return v


def _material_to(m: Material):
    for k, v in MATERIALS.items():
        if v == m:
            return k
    return {f.name: _law_to(getattr(m, f.name)) for f in fields(m) if getattr(m, f.name) is not None}


# -- the scene ------------------------------------------------------------------------------------------------
@dataclass(eq=False)
class Scene(Case):
    """A verification scene (see the module docstring); every length in m, every property SI.

    name : identifier (folders, file names).  solid : :class:`BuiltinSolid`, :class:`StepSolid`,
    :class:`ShapesSolid` or a ``geometry.Solid`` (Python only).  material : a :class:`materials.Material`, a
    name of ``materials.MATERIALS``, or a :class:`materials.Bodies` (a material per body, contacts between
    them): the bodies are the solid's own (``geometry.Solid(bodies=...)``: conformal FEM meshes, exact
    interfaces) or, for a solid of one piece, chosen by ``regions``.  regions : ``{body name: Region,
    predicate f(x (k, 3) [m]) -> (k,) bool, or None (the rest)}``: the bodies by position (the DEM's element
    centres, the FEM's element centroids: a staircase interface there); only for a solid without bodies.
    electrodes : ``{name: Electrode}``.  joule : :class:`Joule` or None (electrical only).  measure, sweep,
    fem : :class:`Measure`, :class:`Sweep`, :class:`FemPlan`.
    surface_h_m : triangulation size [m] of a CAD solid's surface for the DEM (default: the solid's cube root
    of volume / 20, see ``geometry.Solid.container``).  solver : the DEM network's linear solver.  gap :
    contact tolerance of the bonds.  folder : where a scene file's relative paths start.
    """

    name: str = ""
    solid: object = None
    material: Material | str = "STEEL_304L"
    electrodes: dict = field(default_factory=dict)
    joule: Joule | None = None
    measure: Measure = field(default_factory=Measure)
    sweep: Sweep = field(default_factory=Sweep)
    fem: FemPlan = field(default_factory=FemPlan)
    surface_h_m: float | None = None
    solver: str = "ac-cg"
    gap: float = dem.DEFAULT_GAP
    title: str = ""
    description: str = ""
    folder: Path | None = None
    regions: dict | None = None

    report_all_models = True  # the scene's sections set the models side by side
    every_point_fields = True  # the runner gives every point a folder: its arrays feed the field comparison
    paper_note = "A scene: the reference is the FEM's (Richardson over its finest three meshes) unless a row says."

    def __post_init__(self):
        self.name = name_of(self.name, "name", "scene")
        self.material = _material(self.material)
        if self.solid is None:
            raise SceneError("solid", "a scene needs a solid")
        if not isinstance(self.electrodes, dict) or not self.electrodes:
            raise SceneError("electrodes", "a scene needs at least one electrode {name: Electrode(face, ...)}")
        self.title = self.title or f"Scene {self.name}"
        self.surface_h_m = None if self.surface_h_m is None else number(self.surface_h_m, "solid.surface_h_m", "m", 0,
                                                                         open_low=True)
        from solvers import METHODS

        self.solver = text(self.solver, "solver", tuple(METHODS))
        self.gap = number(self.gap, "gap", "-", 0)
        self._cache = {}
        self._check_bodies()
        try:
            self._check()
        except SceneError:
            raise
        except ValueError as exc:  # the material lacks a property the physics needs
            raise SceneError("material", str(exc)) from None

    # -- bodies -------------------------------------------------------------------------------------------------
    @property
    def bodies(self) -> Bodies | None:
        """The scene's :class:`materials.Bodies`, or None (one material)."""
        return self.material if isinstance(self.material, Bodies) else None

    def solid_bodies(self) -> tuple | None:
        """The body names the solid declares (None when it has none or only the CAD model can tell)."""
        s = self.solid
        if hasattr(s, "bodies") and isinstance(s.bodies, dict):
            return tuple(s.bodies) or None
        if isinstance(s, BuiltinSolid):
            return tuple(self.solid_object().bodies) or None
        return None

    def _check_bodies(self) -> None:
        b, solid = self.bodies, self.solid_bodies()
        if b is None:
            if self.regions:
                raise SceneError("regions", "regions choose the bodies of a materials.Bodies material; the material "
                                            "is one")
            if solid:
                raise SceneError("material", f"the solid has bodies {list(solid)}: give each its material "
                                             "(materials.Bodies, or [bodies.<name>] in a scene file)")
            return
        if solid is not None and self.regions:
            raise SceneError("regions", f"the solid has bodies of its own ({', '.join(solid)}): regions are for a "
                                        "solid of one piece")
        names = solid if solid is not None else tuple(self.regions or ())
        if not names:
            raise SceneError("regions", f"bodies {list(b.names)} need regions: the solid's own bodies "
                                        "(geometry.Solid(bodies=...)) or regions {name: Region, predicate or None}")
        missing, extra = [n for n in b.names if n not in names], [n for n in names if n not in b.names]
        where = "solid.bodies" if solid is not None else "regions"
        if missing:
            raise SceneError(f"bodies.{missing[0]}", f"body {missing[0]!r} has a material but no region ({where}: "
                                                     f"{', '.join(names)})")
        if extra:
            raise SceneError(f"{where}.{extra[0]}", f"body {extra[0]!r} has no material (bodies: "
                                                    f"{', '.join(b.names)})")
        if self.regions:
            rest = [k for k, v in self.regions.items() if v is None]
            if len(rest) > 1:
                raise SceneError(f"regions.{rest[1]}", f"bodies {rest} are all 'the rest' (None): at most one may be")
            for k, v in self.regions.items():
                if v is not None and not isinstance(v, Region) and not callable(v):
                    raise SceneError(f"regions.{k}", f"expected a Region, a predicate or None, got {v!r:.60}")
            for pair, c in b.contacts.items():
                if not c.perfect and all(self.regions[n] is None or not hasattr(self.regions[n], "sdf")
                                         for n in pair):
                    raise SceneError("contacts", f"the contact between {pair[0]!r} and {pair[1]!r} needs its interface "
                                                 "as a surface: give the bodies as the solid's own "
                                                 "(geometry.Solid(bodies=...)), not as regions by position")

    def body_regions(self) -> dict:
        """``{body name: region}`` for the DEM (:func:`dem.join`): the solid's own (once per process), or the
        scene's ``regions`` (a :class:`Region` as its predicate)."""
        if "regions" not in self._cache:
            if self.regions:
                self._cache["regions"] = {k: (v.inside if isinstance(v, Region) else v)
                                          for k, v in self.regions.items()}
            else:
                self._cache["regions"] = self.solid_object().regions(self.surface_h_m)
        return self._cache["regions"]

    # -- checks that need no CAD kernel ----------------------------------------------------------------------
    def declared_faces(self) -> set | None:
        """The face names the solid declares (None when only the CAD model can tell)."""
        s = self.solid
        if isinstance(s, BuiltinSolid):
            return set(self.solid_object().faces)
        if isinstance(s, (StepSolid, ShapesSolid)):
            return set(s.faces)
        return set(getattr(s, "faces", {}) or {}) or None

    def _check(self) -> None:
        faces = self.declared_faces()

        def face(v, key):
            if faces is not None and v not in faces:
                raise SceneError(key, f"the solid has no face {v!r}; its faces: {', '.join(sorted(faces)) or '(none)'}")

        seen = {}
        for k, e in self.electrodes.items():
            name_of(k, f"electrodes.{k}", "electrode")
            if not isinstance(e, Electrode):
                raise SceneError(f"electrodes.{k}", f"expected an Electrode(face, potential_V=... or current_A=...), "
                                                    f"got {type(e).__name__}")
            face(e.face, f"electrodes.{k}.face")
            if e.face in seen:
                raise SceneError(f"electrodes.{k}.face", f"face {e.face!r} already carries electrode {seen[e.face]!r}: "
                                                         "electrodes may not overlap")
            seen[e.face] = k
        if not any(not e.driven for e in self.electrodes.values()):
            raise SceneError("electrodes", "at least one electrode needs a potential_V (the return path of the "
                                           "current: a ground)")
        if len({e.potential_V for e in self.electrodes.values() if not e.driven}) < 2 \
                and not any(e.driven and e.current_A for e in self.electrodes.values()):
            raise SceneError("electrodes", "no current flows: give two electrodes at different potentials, or a "
                                           "current_A")
        m = self.measure
        if m.resistance and len(self.electrodes) != 2:
            raise SceneError("measure.resistance", f"a resistance is measured between two electrodes; this scene has "
                                                   f"{len(self.electrodes)}")
        for f in self.fields:
            if FIELDS[f] == "joule" and self.joule is None:
                raise SceneError("measure.fields", f"{f} needs Joule heating: add a [joule] table (t_end_s, ...)")
        names = dict.fromkeys(self.electrodes, "electrodes")
        types = {"points": None, "lines": Line, "faces": str, "regions": Region}
        for kind in ("points", "lines", "faces", "regions"):
            for k, v in getattr(m, kind).items():
                name_of(k, f"measure.{kind}.{k}", kind[:-1])
                if kind == "points":
                    vector(v, f"measure.points.{k}")
                elif not isinstance(v, types[kind]):
                    raise SceneError(f"measure.{kind}.{k}", f"expected a {types[kind].__name__}, got {v!r:.60}")
                if k in names:
                    raise SceneError(f"measure.{kind}.{k}", f"the name {k!r} is already used in {names[k]}: names of "
                                                            "electrodes and measurements must differ")
                names[k] = f"measure.{kind}"
        for k, v in m.faces.items():
            face(v, f"measure.faces.{k}")
        j = self.joule
        if j is not None:
            self.material.require("rho_c", "c", *(("lam",) if j.conduction else ()), by=f"scene {self.name!r} (joule)")
            for kind, faces in (("fixed_K", j.fixed_K), ("convection", j.convection)):
                for k in faces:
                    face(k, f"joule.{kind}.{k}")
                    if not j.conduction:
                        raise SceneError(f"joule.{kind}.{k}", "a held or cooled face exchanges heat by conduction: "
                                                              "set conduction = true, or give no such face")
                    if kind == "convection":
                        if k in j.fixed_K:
                            raise SceneError(f"joule.convection.{k}", "the face is also held (joule.fixed_K): a "
                                                                      "face is held or cooled, not both")
                        if not isinstance(faces[k], Convection):
                            raise SceneError(f"joule.convection.{k}", f"expected a Convection, got {faces[k]!r:.60}")
            if j.steady:
                if not j.fixed_K and not any(c.h_W_m2K > 0 for c in j.convection.values()):
                    raise SceneError("joule.steady", "a steady state needs a held face (fixed_K) or a cooled one "
                                                     "(convection with h_W_m2K > 0)")
            elif j.t_end_s is None:
                raise SceneError("joule.t_end_s", "expected the end time [s] > 0 (or steady = true)")
        self.material.require("rho_e", by=f"scene {self.name!r}")
        sw = self.sweep
        integers(sw.sizes, "sweep.sizes", 1)
        integers(sw.seeds, "sweep.seeds", 0)
        if not sw.models:
            raise SceneError("sweep.models", f"expected at least one of {', '.join(dem.MODELS)}")
        for k, mdl in enumerate(sw.models):
            text(mdl, f"sweep.models[{k}]", tuple(dem.MODELS))

    # -- what the runner and the report read ------------------------------------------------------------------
    @property
    def knows_exact_field(self) -> bool:
        """Whether the whole field is compared with :meth:`exact_fields` rather than with the FEM's."""
        return self.exact_fields(np.zeros((1, 3))) is not None

    @property
    def fields(self) -> tuple:
        """The fields measured: the declared ones, or every one the physics gives."""
        if self.measure.fields is not None:
            return tuple(self.measure.fields)
        return ("potential_V",) + (("temperature_rise_K",) if self.joule is not None else ())

    @property
    def coupled(self) -> bool:
        """Whether the DEM runs the coupled solve (``dem.thermal.simulate_coupled``): properties that depend on
        temperature, cooled faces or the steady state; otherwise the network is solved once and heats the
        body by ``dem.thermal.integrate``."""
        j = self.joule
        return j is not None and (self.material.temperature_dependent or bool(j.convection) or j.steady)

    @property
    def measures_resistance(self) -> bool:
        return self.measure.resistance if self.measure.resistance is not None else len(self.electrodes) == 2

    @property
    def physics(self) -> frozenset:
        return frozenset({"electrical"} | ({"thermal"} if self.joule is not None else set()))

    @property
    def sizes(self) -> tuple:
        return tuple(self.sweep.sizes)

    @property
    def seeds(self) -> tuple:
        return tuple(self.sweep.seeds)

    @property
    def models(self) -> tuple:
        return tuple(self.sweep.models)

    @property
    def headline(self) -> tuple:
        """The scalar quantities the scene measures (its error tables and trade plots)."""
        out = ["resistance_ohm"] if self.measures_resistance else []
        out += [quantities.name("potential_V" if e.driven else "current_A", at=k) for k, e in self.electrodes.items()]
        for f in self.fields:
            out += [quantities.name(f, at=k) for k in (*self.measure.points, *self.measure.faces,
                                                       *self.measure.regions)]
        if self.joule is not None:
            out.append("temperature_rise_K@mean_weighted")
        for (a, b), c in (self.bodies.contacts.items() if self.bodies is not None else ()):
            if c.r_c_ohm_m2 > 0:
                out.append(quantities.name("potential_jump_V", at=f"{a}|{b}"))
            if self.joule is not None and self.joule.conduction and math.isfinite(c.h_c_W_m2K):
                out.append(quantities.name("temperature_jump_K", at=f"{a}|{b}"))
        if self.measure.field:
            out += [quantities.name(f, at=norm) for f in self.fields for norm in ("field_L2", "field_max")]
        return tuple(out)

    @property
    def paper(self) -> dict:
        """The quantities that get an error table, a convergence plot and a trade plot of their own: the
        headline ones but the field's max norm, and the electrodes' currents when the resistance says it all."""
        skip = {q for q in self.headline if q.endswith("@field_max")}
        if self.measures_resistance:
            skip |= {quantities.name("current_A", at=k) for k in self.electrodes}
        return {q: {} for q in self.headline if q not in skip}

    @property
    def field_point(self):
        """The point whose field files (``.vtp``) are written: the first model's largest size, first seed."""
        return (self.models[0], max(self.sizes), self.seeds[0])

    def field_points(self) -> set:
        """Every model's largest size at the first seed (error fields for ParaView)."""
        return {(m, max(self.sizes), self.seeds[0]) for m in self.models}

    @property
    def references(self) -> tuple:
        if not self.fem.orders:
            return ()
        if "references" not in self._cache:
            from .scene_points import fem_meshes

            self._cache["references"] = tuple((f"fem-p{o}", h) for o, hs in fem_meshes(self).items() for h in hs)
        return self._cache["references"]

    def solid_object(self):
        """The ``geometry.Solid`` (built once per process)."""
        if "solid" not in self._cache:
            s = self.solid
            self._cache["solid"] = s.build(self.folder) if hasattr(s, "build") else s
        return self._cache["solid"]

    def container(self):
        """The DEM container: the exact primitive, or the CAD surface triangulated at ``surface_h_m`` (once per
        process)."""
        if "container" not in self._cache:
            solid = self.solid_object()
            exact = solid.base is not None  # a primitive, or a difference of them: no triangulation
            self._cache["container"] = solid.container() if exact else solid.container(self.surface_h_m)
        return self._cache["container"]

    def __getstate__(self):  # worker processes rebuild the solid and its container themselves
        state = dict(self.__dict__)
        state["_cache"] = {k: v for k, v in self._cache.items() if k == "references"}
        s = self.solid
        if isinstance(s, StepSolid) and s.data is None and s.resolve(self.folder).is_file():
            state["solid"] = replace(s, data=s.resolve(self.folder).read_bytes())  # for a worker elsewhere
        return state

    # -- a checked look at the CAD model, before any work ----------------------------------------------------
    def check(self) -> None:
        """Build the solid and check what needs the CAD kernel: every declared face selects a surface, the
        electrodes do not touch one another, and the measured points lie in the solid."""
        from .scene_points import _inspect

        solid = self.solid_object()
        info = _inspect(self)
        for f in info["missing"]:
            where = "solid.faces." + f if isinstance(self.solid, (StepSolid, ShapesSolid)) else "solid"
            listing = "; ".join(f"tag {s['tag']} (centre {np.round(1e3 * s['centre_m'], 3).tolist()} mm, "
                                f"area {1e6 * s['area_m2']:.4g} mm^2)" for s in info["surfaces"][:12])
            raise SceneError(where, f"face {f!r} selects no surface of the model; its surfaces: {listing}")
        faces = {e.face: k for k, e in self.electrodes.items()}
        for a, b in info["touching"]:
            if a in faces and b in faces:
                ea, eb = self.electrodes[faces[a]], self.electrodes[faces[b]]
                if ea.driven or eb.driven or ea.potential_V != eb.potential_V:
                    raise SceneError(f"electrodes.{faces[b]}.face", f"faces {a!r} and {b!r} share an edge: electrodes "
                                                                    f"{faces[a]!r} and {faces[b]!r} would meet at "
                                                                    "different potentials (a singular field)")
        self._check_fem_size(solid)
        pts = {f"measure.points.{k}": p for k, p in self.measure.points.items()}
        for k, ln in self.measure.lines.items():
            pts[f"measure.lines.{k}.start_m"], pts[f"measure.lines.{k}.end_m"] = ln.start_m, ln.end_m
        if pts:
            inside = solid.contains(list(pts.values()))
            for (key, p), ok in zip(pts.items(), inside, strict=True):
                if not ok:
                    d = float(self.container().sdf(np.asarray([p], float))[0])
                    raise SceneError(key, f"{np.round(np.asarray(p) * 1e3, 4).tolist()} mm lies {d * 1e3:.3g} mm "
                                          "outside the solid")

    def _check_fem_size(self, solid) -> None:
        """Mesh sizes given in ``fem.h_m`` that would make a mesh far above ``fem.max_dofs`` (a length in mm
        given as m, or a part in mm drawn in m) are refused before any mesh is made."""
        from .scene_points import DOFS_PER_VOLUME

        plan = self.fem
        if plan.h_m is None:
            return
        cap = FEM_DOFS_FACTOR * plan.max_dofs
        vol = float(solid.volume)
        for order in plan.orders:
            for h in plan.h_m[order]:
                dofs = DOFS_PER_VOLUME * vol / h**3 / (8.0 if order == 1 else 1.0)
                if dofs > cap:
                    raise SceneError("fem.h_m", f"h = {h:g} m gives about {dofs:.2g} P{order} degrees of freedom on "
                                                f"this solid (volume {vol:.3g} m^3, a cube of {vol ** (1 / 3):.3g} m), "
                                                f"above {cap:.3g} ({FEM_DOFS_FACTOR} x fem.max_dofs): lengths are in "
                                                "m (is a length in mm?); raise fem.max_dofs to allow it")

    # -- the points ------------------------------------------------------------------------------------------
    def run_point(self, model, n, seed, artifacts=None):
        from .scene_points import dem_point

        return dem_point(self, model, n, seed, artifacts)

    def run_reference(self, model, h, artifacts=None):
        from .scene_points import fem_point

        return fem_point(self, model, h, artifacts)

    # hooks of a built-in case that is a scene plus diagnostics of its own
    def exact_fields(self, x: np.ndarray) -> dict | None:
        """The exact fields at the points ``x (k, 3)`` [m], ``{field: (k,)}``, where the case knows them (the
        whole-field comparison then needs no FEM); None (default): compare with the FEM's."""
        return None

    def exact_scales(self) -> dict:
        """With :meth:`exact_fields`: the scale of each field but the potential (the maximum rise)."""
        return {}

    def diagnostics(self, point, rows: list[dict]) -> list[dict]:
        """The rows of a DEM point (``workbench.scene_points.DemPoint``), given the scene's own: add to them, or give
        them references of the case's (an analytic value).  Default: as they are."""
        return rows

    def fem_diagnostics(self, fp, model: str, h: float, rows: list[dict]) -> list[dict]:
        """The same for a FEM point (``workbench.scene_points.FemPoint``)."""
        return rows

    def assemble(self, df, out):
        """After the sweep: the field comparison and the profiles' references (:mod:`workbench.field_compare`)."""
        from .field_compare import assemble

        return assemble(self, df, out)

    def report_sections(self, df, outdir) -> str:
        from .scene_report import sections

        return sections(self, df, outdir)

    def run(self, sizes=None, seeds=None, models=None, out=None, jobs: int = 1, progress: bool = True,
            force: bool = False):
        """Run the sweep (``runner.run_sweep``), write ``results.csv`` and ``report.md`` into ``out`` (default
        ``reports/<name>``); return the results."""
        from . import runner
        from .report import write_case_report

        self.check()
        df = runner.run_sweep(self, sizes, seeds, models, out, jobs, progress=progress, force=force)
        write_case_report(self, df, Path(out) if out else runner.REPORTS / self.name)
        return df

    # -- to and from plain tables (a scene file) -------------------------------------------------------------
    def to_dict(self) -> dict:
        """The scene as plain tables, what ``workbench.scene_file.write`` writes; defaults left out."""
        d = {"name": self.name}
        if self.title != f"Scene {self.name}":
            d["title"] = self.title
        if self.description:
            d["description"] = self.description
        if self.bodies is not None:
            d["bodies"], contacts = _bodies_to(self.bodies, self.regions)
            if contacts:
                d["contacts"] = contacts
        else:
            d["material"] = _material_to(self.material)
        d["solid"] = solid_to_dict(self.solid)
        if self.surface_h_m is not None:
            d["solid"]["surface_h_m"] = self.surface_h_m
        d["electrodes"] = {k: {"face": e.face, **({"current_A": e.current_A} if e.driven
                                                   else {"potential_V": e.potential_V})}
                           for k, e in self.electrodes.items()}
        if self.joule is not None:
            d["joule"] = _non_default(self.joule, Joule(self.joule.t_end_s))
            if self.joule.t_end_s is not None:
                d["joule"]["t_end_s"] = self.joule.t_end_s
            if self.joule.convection:
                d["joule"]["convection"] = {k: {"h_W_m2K": c.h_W_m2K, "T_inf_K": c.T_inf_K}
                                            for k, c in self.joule.convection.items()}
        m = self.measure
        md = _non_default(m, Measure())
        md.pop("points", None), md.pop("lines", None), md.pop("regions", None)
        if m.fields is not None:
            md["fields"] = list(m.fields)
        if m.points:
            md["points"] = {k: list(p) for k, p in m.points.items()}
        if m.lines:
            md["lines"] = {k: {"start_m": list(v.start_m), "end_m": list(v.end_m), **({"bins": v.bins} if v.bins != 16
                                                                                     else {}),
                               **({"band_m": v.band_m} if v.band_m is not None else {})} for k, v in m.lines.items()}
        if m.regions:
            md["regions"] = {k: ({"box_m": [list(v.box_m[0]), list(v.box_m[1])]} if v.box_m is not None else
                                 {"sphere": {"centre_m": list(v.centre_m), "radius_m": v.radius_m}})
                             for k, v in m.regions.items()}
        if md:
            d["measure"] = md
        sw = _non_default(self.sweep, Sweep())
        if sw:
            d["sweep"] = {k: list(v) for k, v in sw.items()}
        fd = _non_default(self.fem, FemPlan())
        if "orders" in fd:
            fd["orders"] = list(fd["orders"])
        if "h_m" in fd:
            fd["h_m"] = {f"p{o}": list(v) for o, v in self.fem.h_m.items()}
        if fd:
            d["fem"] = fd
        for k, default in (("solver", "ac-cg"), ("gap", dem.DEFAULT_GAP)):
            if getattr(self, k) != default:
                d[k] = getattr(self, k)
        return d

    @classmethod
    def from_dict(cls, d: dict, folder=None) -> Scene:
        """A scene from plain tables (a parsed scene file); ``folder``: where relative paths start."""
        table(d, "", ("name", "title", "description", "material", "bodies", "contacts", "solid", "electrodes",
                      "joule", "measure", "sweep", "fem", "solver", "gap"), required=("name", "solid", "electrodes"))
        if "bodies" in d and "material" in d:
            raise SceneError("bodies", "give either material (one) or [bodies.<name>] tables (several), not both")
        if "contacts" in d and "bodies" not in d:
            raise SceneError("contacts", "contacts join bodies: give [bodies.<name>] tables")
        material, regions = (_bodies(d["bodies"], d.get("contacts", [])) if "bodies" in d
                             else (_material(d.get("material", "STEEL_304L")), None))
        name = name_of(d["name"], "name", "scene")
        solid = table(d["solid"], "solid", ("builtin", "params", "step", "add", "cut", "faces", "surface_h_m",
                                            "bodies"))
        el = table(d["electrodes"], "electrodes", tuple(d["electrodes"]) if isinstance(d["electrodes"], dict) else ())
        sweep = table(d.get("sweep", {}), "sweep", ("sizes", "seeds", "models"))
        sw = Sweep(**{k: (integers(v, f"sweep.{k}", 1 if k == "sizes" else 0) if k != "models" else
                          tuple(text(x, f"sweep.models[{i}]", tuple(dem.MODELS)) for i, x in enumerate(v)))
                      for k, v in sweep.items()})
        if "models" in sweep and not sw.models:
            raise SceneError("sweep.models", f"expected at least one of {', '.join(dem.MODELS)}")
        return cls(name=name, solid=solid_from_dict(solid, name), material=material, regions=regions,
                   electrodes={name_of(k, f"electrodes.{k}", "electrode"): _electrode(v, f"electrodes.{k}")
                               for k, v in el.items()},
                   joule=_joule(d["joule"]) if "joule" in d else None,
                   measure=_measure(d.get("measure", {})), sweep=sw, fem=_fem(d.get("fem", {})),
                   surface_h_m=solid.get("surface_h_m"), solver=d.get("solver", "ac-cg"),
                   gap=d.get("gap", dem.DEFAULT_GAP), title=text(d.get("title", f"Scene {name}"), "title"),
                   description=d.get("description", ""), folder=folder)

    def with_sweep(self, **kw) -> Scene:
        """A copy with some of ``sizes``, ``seeds``, ``models`` changed."""
        return replace(self, sweep=replace(self.sweep, **{k: tuple(v) for k, v in kw.items()}))


def _non_default(obj, default) -> dict:
    return {f.name: getattr(obj, f.name) for f in fields(obj)
            if getattr(obj, f.name) != getattr(default, f.name)}
