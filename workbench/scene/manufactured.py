"""Manufactured solutions: a scene whose reference is an exact field on any solid, so that no FEM is needed.

A scene declares ``manufactured=Manufactured(...)`` (a scene file: a ``[manufactured]`` table) in place of
electrodes and Joule heating.  Its fields are formulas of the position ``x, y, z`` [m] and named constants,
read by the safe expression library :mod:`common.expressions` (a whitelist checked on Python's syntax tree,
never evaluated as Python; SymPy for the exact derivatives):

- ``potential_V``: a potential that solves Laplace's equation (checked symbolically: a formula whose Laplacian
  is not 0 is refused, naming it), imposed at its exact value on **every** face of the solid (every surface
  the CAD kernel lists, named or not).  The field everywhere inside is then that formula.
- ``temperature_K``: a steady temperature [K], held at its exact value on every face, with the volumetric
  source that makes it exact, ``q = -lam laplacian(T)`` [W/m^3] (SymPy's exact Laplacian).
- both: the potential as above and the temperature with the network's (or the FEM's) own Joule heat
  ``eta |grad phi|^2 / rho_e`` as part of its source; the given source is the rest,
  ``q = -lam laplacian(T) - eta |grad phi|^2 / rho_e``, so that the temperature's error carries the electrical
  solution's error through the Joule heat.

How each engine holds every face at the exact value (all of them a Dirichlet condition that varies over the
face):

- ``dem-laguerre`` (and any model whose cells know their face areas): every face of the container is an
  electrode or a held face of its own (``graph.faces``: each face of a primitive; for a CAD solid, each CAD
  surface, the container triangulated from the solid re-declared with a face per surface,
  :func:`dem_container`, so that a cell at an edge has one boundary branch per face), each boundary branch
  ``a_i / (rho_e h_i)`` pulling towards the exact value at the foot of the perpendicular from the cell's centre
  to its face (:func:`dem.face_points`).  The foot, not the centroid of the cell's patch of the face: the
  tessellation keeps no centroid, and the foot is the two-point flux's consistent point (exact for a linear
  field on a plane face; the centroid is not: ``docs/scenes.md`` measures both).  The faces' areas must cover
  the solid's surface (checked);
- ``dem-paper``: the elements touching the surface (:func:`dem.on_surface`) held at the exact value at their
  centres (the paper's rule);
- the FEM: every CAD surface a physical surface of its own (the solid re-declared with a face per surface
  tag), the formula interpolated at the Dirichlet degrees of freedom; the steady heat with the source's load
  at the quadrature points (:func:`fem_reference.solve_heat`, ``source_W_m3``).

:func:`exact_fields` gives the whole-field comparison its reference (``Scene.exact_fields``): the DEM element
values against the formula at the element centres, the volume-weighted L2 norm and the max norm relative to the
field's range over the solid (:func:`exact_scales`).  The FEM is optional (``FemPlan(orders=())``; a scene file
``fem.orders = []``); where it runs, each of its meshes is scored against the exact field too
(``<field>@field_L2`` and ``@field_max`` rows of the model ``fem-p1``/``fem-p2``: the L2 norm over the
quadrature points, the max over the degrees of freedom), which checks the reference itself.  Every reference
is exact: no Richardson extrapolation.  A manufactured scene may measure points (``measure.points``, against
the formula there); lines, faces, regions and a resistance are refused (a varying potential has no one value).
Temperatures are reported as rises above ``ROOM_TEMPERATURE_K`` (293.15 K), the ``temperature_rise_K`` field.
"""

from __future__ import annotations

import functools
import math
import time
from dataclasses import dataclass, field, replace
from pathlib import Path

import numpy as np

import dem
from common.expressions import ExpressionError, check_constants, parse
from common.thermal import ROOM_TEMPERATURE_K
from dem import thermal as th
from dem.io import save_arrays
from dem.packing.cache import reused_packing_s

from .. import pipeline, quantities
from ..case import row
from ..fields import point_value
from ..kinds import fem_order
from ..surface_error import geometry_rows
from .values import SceneError, named, number, table, text

#: the temperature the rises are measured from [K]
T0_K = ROOM_TEMPERATURE_K
#: the lattice (per axis) on which the fields' ranges are sampled inside the solid
LATTICE = 41
#: how far the cells' face areas may sum from the solid's surface area (relative): a face left out (a name given
#: twice) misses a whole face; a triangulated solid's cells sum to its area within about 1e-5 (clipping's own)
COVERAGE_RTOL = 1e-3
FIT_RADIUS = 2.5  # rbar: the elements of a point value (as workbench.scene.points)


@functools.lru_cache(maxsize=64)
def _expression(text_: str, constants: tuple):
    return parse(text_, dict(constants))


@dataclass(frozen=True)
class Manufactured:
    """The exact fields of a manufactured scene (module docstring): ``potential_V`` a harmonic formula [V],
    ``temperature_K`` a formula [K] (steady heat with its exact source), or both; ``constants`` the named
    numbers they use (``{"k": 500.0}``); ``eta`` (both fields) the share of the Joule power that heats, in
    [0, 1].  Formulas in ``x, y, z`` [m] (:mod:`common.expressions`)."""

    potential_V: str | None = None
    temperature_K: str | None = None
    constants: dict = field(default_factory=dict)
    eta: float = 1.0

    def __post_init__(self):
        if self.potential_V is None and self.temperature_K is None:
            raise SceneError("manufactured", "give potential_V (a harmonic formula), temperature_K (a formula, "
                                             "steady heat with its exact source) or both")
        try:
            object.__setattr__(self, "constants", check_constants(self.constants))
        except ValueError as exc:
            raise SceneError("manufactured.constants", str(exc)) from None
        object.__setattr__(self, "eta", number(self.eta, "manufactured.eta", "-", 0, high=1))
        for key in ("potential_V", "temperature_K"):
            v = getattr(self, key)
            if v is None:
                continue
            text(v, f"manufactured.{key}")
            try:
                e = self.expression(key)
            except ExpressionError as exc:
                raise SceneError(f"manufactured.{key}", exc.message) from None
            if key == "potential_V":
                lap = e.laplacian()
                if not lap.is_zero:
                    raise SceneError("manufactured.potential_V",
                                     f"the potential must be harmonic (Laplace's equation, no source): the "
                                     f"Laplacian of {v!r} is {lap.text}, not 0")

    def expression(self, key: str):
        """The :class:`common.expressions.Expression` of ``potential_V`` or ``temperature_K`` (None if not
        given)."""
        v = getattr(self, key)
        return None if v is None else _expression(v, tuple(sorted(self.constants.items())))

    @property
    def fields(self) -> tuple:
        """The fields it gives: ``potential_V``, ``temperature_rise_K`` or both."""
        return (("potential_V",) if self.potential_V is not None else ()) + \
            (("temperature_rise_K",) if self.temperature_K is not None else ())

    def source(self, material):
        """The volumetric heat source [W/m^3] that makes ``temperature_K`` exact, an Expression:
        ``-lam laplacian(T)``, less ``eta |grad phi|^2 / rho_e`` (the Joule heat the solves add) with a
        potential."""
        import sympy

        T = self.expression("temperature_K")
        lam = float(material.constant("lam", "a manufactured temperature"))
        q = -lam * T.laplacian().sympy
        phi = self.expression("potential_V")
        if phi is not None:
            rho = float(material.constant("rho_e", "a manufactured temperature with a potential"))
            q = q - self.eta * sum(g.sympy**2 for g in phi.gradient()) / rho
        return type(T)(str(q), T.constants, sympy.simplify(q))

    def to_dict(self) -> dict:
        d = {k: getattr(self, k) for k in ("potential_V", "temperature_K") if getattr(self, k) is not None}
        if self.constants:
            d["constants"] = dict(self.constants)
        if self.eta != 1.0:
            d["eta"] = self.eta
        return d


def from_dict(d) -> Manufactured:
    """A scene file's ``[manufactured]`` table: ``potential_V``, ``temperature_K`` (formulas), ``constants``
    (a table of numbers), ``eta``."""
    table(d, "manufactured", ("potential_V", "temperature_K", "constants", "eta"))
    c = named(d.get("constants", {}), "manufactured.constants")
    constants = {k: number(v, f"manufactured.constants.{k}", "-") for k, v in c.items()}
    return Manufactured(potential_V=d.get("potential_V"), temperature_K=d.get("temperature_K"), constants=constants,
                        eta=d.get("eta", 1.0))


# -- the declaration --------------------------------------------------------------------------------------------
def check(scene) -> None:
    """What a manufactured scene may declare besides its fields (no CAD kernel needed)."""
    m = scene.manufactured
    if not isinstance(m, Manufactured):
        raise SceneError("manufactured", f"expected a Manufactured(potential_V=..., temperature_K=...), got "
                                         f"{type(m).__name__}")
    if scene.electrodes:
        raise SceneError("electrodes", "a manufactured scene holds every face at its exact field: give no "
                                       "electrodes")
    if scene.joule is not None:
        raise SceneError("joule", "a manufactured scene's heat is the steady state of its temperature_K: give no "
                                  "[joule] table")
    if scene.bodies is not None:
        raise SceneError("bodies", "a manufactured scene is of one material")
    meas = scene.measure
    if meas.resistance:
        raise SceneError("measure.resistance", "a manufactured scene has no electrodes: no resistance")
    for kind in ("lines", "faces", "regions"):
        if getattr(meas, kind):
            raise SceneError(f"measure.{kind}", "a manufactured scene measures the whole field against the exact "
                                                "one, and points (measure.points); not lines, faces or regions")
    if not meas.field:
        raise SceneError("measure.field", "a manufactured scene is the whole-field comparison: keep field = true")
    for f in meas.fields or ():
        if f not in m.fields:
            raise SceneError("measure.fields", f"{f} is not a field of this manufactured scene ({', '.join(m.fields)})")
    mat = scene.material
    need = (("rho_e",) if m.potential_V is not None else ()) + (("lam",) if m.temperature_K is not None else ())
    for k in need:
        mat.require(k, by=f"scene {scene.name!r} (manufactured)")
        if mat.depends(k):
            raise SceneError("material", f"a manufactured scene needs constant properties: {k} of "
                                         f"{mat.name!r} depends on temperature")
    if m.temperature_K is not None:
        m.source(mat)  # the exact source, once (a material without lam is refused above)


def check_cad(scene) -> None:
    """The fields are finite over the solid (sampled as :func:`exact_scales` samples it)."""
    exact_scales(scene)


# -- the exact fields ------------------------------------------------------------------------------------------
def exact_fields(scene, x) -> dict:
    """``{field: (k,)}`` at the points ``x (k, 3)`` [m]: the potential [V], the temperature rise above
    :data:`T0_K` [K]."""
    m = scene.manufactured
    x = np.atleast_2d(np.asarray(x, dtype=float))
    out = {}
    if m.potential_V is not None:
        out["potential_V"] = m.expression("potential_V")(x)
    if m.temperature_K is not None:
        out["temperature_rise_K"] = m.expression("temperature_K")(x) - T0_K
    return out


def samples(scene) -> np.ndarray:
    """Points of the solid where the fields' ranges are taken: the vertices of a triangulation of its CAD surface
    (size: the cube root of its volume / 20) and a :data:`LATTICE`^3 lattice of its bounding box inside it."""
    if "manufactured_samples" not in scene._cache:
        from geometry.meshing import surface_triangulation

        solid = scene.solid_object()
        v = surface_triangulation(solid, float(np.cbrt(solid.volume)) / 20.0)[0]
        c = scene.container()
        lo, hi = (np.asarray(b, float) for b in c.bounds)
        axes = [np.linspace(lo[k], hi[k], LATTICE) for k in range(3)]
        grid = np.stack(np.meshgrid(*axes, indexing="ij"), axis=-1).reshape(-1, 3)
        scene._cache["manufactured_samples"] = np.concatenate([v, grid[np.asarray(c.sdf(grid)) <= 0]])
    return scene._cache["manufactured_samples"]


def exact_scales(scene) -> dict:
    """Each field's scale for the norms: its range (max - min) over the solid (:func:`samples`); a field that
    is not finite there, or constant, is refused naming the key."""
    if "manufactured_scales" not in scene._cache:
        x = samples(scene)
        out = {}
        for f, v in exact_fields(scene, x).items():
            key = "manufactured.potential_V" if f == "potential_V" else "manufactured.temperature_K"
            bad = ~np.isfinite(v)
            if bad.any():
                raise SceneError(key, f"not finite on the solid, e.g. at {np.round(1e3 * x[bad][0], 4).tolist()} mm")
            out[f] = float(np.ptp(v))
            if not out[f] > 0:
                raise SceneError(key, "constant over the solid: nothing to compare (no gradient)")
        scene._cache["manufactured_scales"] = out
    return dict(scene._cache["manufactured_scales"])


# -- DEM -------------------------------------------------------------------------------------------------------
def boundary(scene, graph, domain, container, info: dict) -> tuple[dict, float]:
    """``({name: (where, points (k, 3) [m])}, coverage)``: what holds the surface at the exact field, where each
    entry's value is taken, and the share of the solid's surface area the cells' face areas sum to (NaN for
    held elements).  A model that knows its cells' face areas: each face (``graph.faces``) as a face electrode,
    its branches' points the feet of the perpendiculars from the cell centres (:func:`dem.face_points`), the
    faces' areas checked to cover the surface (``info``: the CAD kernel's look at the solid,
    ``workbench.scene.points.inspection``); otherwise the elements touching the surface, at their centres."""
    faces = graph.faces or {}
    if not faces:
        idx = dem.on_surface(domain, container)
        return {"surface": (idx, np.asarray(domain.x, float)[idx])}, math.nan
    out = {}
    covered = 0.0
    for name, (idx, area, _) in faces.items():
        if len(idx) == 0:
            continue
        fe = dem.face_electrode(graph, name)
        out[name] = (fe, dem.face_points(container, name, np.asarray(domain.x, float)[fe.indices]))
        covered += float(np.sum(area))
    total = float(container.area_m2) if hasattr(container, "area_m2") else \
        float(sum(s["area_m2"] for s in info["surfaces"]))
    if abs(covered / total - 1.0) > COVERAGE_RTOL:
        raise ValueError(f"scene {scene.name!r}: the cells' face areas cover {covered / total:.6f} of the solid's "
                         f"surface ({1e6 * total:.4g} mm^2) with the faces {', '.join(faces)}: every face must be a "
                         "face of the container once (a face name given twice is left out)")
    return out, covered / total


@dataclass
class ManufacturedPoint:
    """A solved DEM point of a manufactured scene: the domain, graph, container, network solution (or None),
    the fields and the stages' wall times [s]."""

    domain: dem.Domain
    graph: dem.TransportGraph
    container: object
    solution: dem.NetworkSolution | None
    fields: dict
    stages_s: dict
    started: float
    #: the cells' face areas over the solid's surface area (NaN: held elements, no face areas)
    coverage: float = math.nan


def solve_dem(scene, model: str, n: int, seed: int, info: dict) -> ManufacturedPoint:
    """Pack, build, hold every face at the exact field; the network solve and/or the steady heat."""
    m, mat = scene.manufactured, scene.material
    t0 = time.perf_counter()
    container = dem_container(scene, info)
    domain = dem.pack(container, n=n, seed=seed)
    t0 -= reused_packing_s(domain)  # a packing another point made counts as if made here (dem.packing.cache)
    domain = domain.with_contacts(scene.gap)
    t1 = time.perf_counter()
    graph = dem.build(domain, model, container)
    held, coverage = boundary(scene, graph, domain, container, info)
    fields, sol, stages = {}, None, {"pack": t1 - t0}
    phi = m.expression("potential_V")
    if phi is not None:
        sol = dem.solve_network(graph, float(mat.constant("rho_e")), {k: (w, phi(p)) for k, (w, p) in held.items()},
                                method=scene.solver)
        fields["potential_V"] = sol.potential_V
    t2 = time.perf_counter()
    stages["network"] = t2 - t1
    T = m.expression("temperature_K")
    if T is not None:
        q = th.joule_sources(graph, sol, m.eta) if sol is not None else np.zeros(graph.n)
        system = th.thermal_system(graph, mat, q, fixed={k: (w, T(p)) for k, (w, p) in held.items()},
                                   source_W_m3=m.source(mat), x_m=domain.x)
        # (elements without a bond to the rest, floating: no temperature, NaN, as their potential)
        fields["temperature_rise_K"] = th.steady_temperature(system, floating="exclude") - T0_K
        stages["thermal"] = time.perf_counter() - t2
    return ManufacturedPoint(domain, graph, container, sol, fields, stages, t0, coverage)


def dem_point(scene, model: str, n: int, seed: int, artifacts, stem: str, info: dict) -> list[dict]:
    """``run_point`` of a manufactured scene (``workbench.scene.points.dem_point`` hands it on): rows (the
    whole-field norms come from the field comparison, which reads the arrays written here: ``<stem>.npz``,
    ``stem`` the point's, ``.vtp`` at the field points); ``info`` the CAD kernel's look at the solid."""
    p = solve_dem(scene, model, n, seed, info)
    wall = time.perf_counter() - p.started
    domain, sol = p.domain, p.solution
    rows = []
    names = list(scene.measure.points)
    if names:
        exact = exact_fields(scene, np.array([scene.measure.points[k] for k in names]))
        for f, u in p.fields.items():
            if f in scene.fields:
                rows += [row(quantities.name(f, at=k), point_value(domain.x, u, scene.measure.points[k],
                                                                   FIT_RADIUS * domain.rbar)["fit"], exact[f][i])
                         for i, k in enumerate(names)]
    if sol is not None:
        rows += [row("floating_elements", sol.n_floating), row("kcl_residual", sol.kcl_residual)]
    if np.isfinite(p.coverage):
        rows.append(row("face_area_coverage", p.coverage))
    rows += [row("rbar_m", domain.rbar), *geometry_rows(p.container),
             *[row(quantities.stage(k), v) for k, v in p.stages_s.items()]]
    if artifacts is not None:
        folder = Path(artifacts)
        save_arrays(folder / f"{stem}.npz", {"model": model, "n": int(n), "seed": int(seed)}, x=domain.x, r=domain.r,
                    volume_m3=np.asarray(p.graph.volume_m3, float), **p.fields)
        if (model, n, seed) in scene.field_points():
            domain.export_vtp(folder / f"{stem}.vtp", point_data=dict(p.fields))
    return pipeline.finish(rows, domain.n, wall, headline=scene.headline)


def dem_container(scene, info: dict):
    """The DEM's container with every CAD surface a face of its own: a primitive's faces as they are (one per
    plane or cylinder), a triangulated CAD solid triangulated from :func:`every_face`'s solid (the same surface,
    the same triangles as the scene's container, each labelled with its CAD surface), so that a cell at an edge
    gets one boundary branch per face, each with its own point (the scene's container labels every unnamed
    surface ``"free"``, one face: a cell at an edge of two would get one branch and one point for both)."""
    solid = scene.solid_object()
    if solid.base is not None:
        return scene.container()
    if "manufactured_container" not in scene._cache:
        scene._cache["manufactured_container"] = every_face(scene, info)[0].container(scene.surface_h_m)
    return scene._cache["manufactured_container"]


# -- FEM -------------------------------------------------------------------------------------------------------
def every_face(scene, info: dict):
    """``(solid, face names)``: the scene's solid with every CAD surface (``info["surfaces"]``) a named face of
    its own (``surface<tag>``), for the FEM's Dirichlet condition on the whole boundary (once per process)."""
    if "manufactured_solid" not in scene._cache:
        solid = scene.solid_object()
        tags = [s["tag"] for s in info["surfaces"]]
        faces = {f"surface{t}": t for t in tags}
        scene._cache["manufactured_solid"] = (replace(solid, name=f"{solid.name}-every-face", faces=faces),
                                              tuple(faces))
    return scene._cache["manufactured_solid"]


def fem_norms(basis, u: np.ndarray, exact, scale: float) -> tuple[float, float]:
    """``(L2, max)`` of ``u - exact``: the L2 norm over the quadrature points (``sqrt(int e^2 / V)``), the max over
    the degrees of freedom, both relative to ``scale``."""
    xq = np.asarray(basis.mapping.F(basis.X), dtype=float)
    uq = np.asarray(basis.interpolate(u))
    dx = np.asarray(basis.dx)
    e = uq - exact(np.ascontiguousarray(xq.reshape(3, -1).T)).reshape(uq.shape)
    l2 = math.sqrt(float(np.sum(dx * e * e)) / float(np.sum(dx)))
    mx = float(np.max(np.abs(u - exact(np.ascontiguousarray(np.asarray(basis.doflocs, float).T)))))
    return l2 / scale, mx / scale


def fem_point(scene, model: str, h: float, artifacts, info: dict) -> list[dict]:
    """``run_reference`` of a manufactured scene (``workbench.scene.points.fem_point`` hands it on): the FEM at
    order ``model`` and size ``h`` [m] with every face held at the exact field; its field errors against the
    exact one (and the points'), every reference exact.  ``info``: the CAD kernel's look at the solid (its
    surfaces, its re-entrant edges: the mesh is graded as any scene's)."""
    from fem_reference import point_values, solve_conduction, solve_heat

    order = fem_order(model)
    m, mat = scene.manufactured, scene.material
    t0 = time.perf_counter()
    solid, faces = every_face(scene, info)
    grading = None
    if scene.fem.grading and (solid.reentrant_edges or info["reentrant"]):
        area = sum(s["area_m2"] for s in info["surfaces"])
        dist = scene.fem.grading_m if scene.fem.grading_m is not None else 2 * float(solid.volume / area)
        grading = {"h_min": h / 4, "dist_max": dist}
    path = solid.mesh(h, order=order, grading=grading)
    phi, T = m.expression("potential_V"), m.expression("temperature_K")
    rho = float(mat.constant("rho_e")) if phi is not None else 1.0
    cond = solve_conduction(path, rho, {"surface": (faces, phi if phi is not None else 0.0)}, order=order)
    fields = {"potential_V": cond.potential_V} if phi is not None else {}
    if T is not None:
        heat = solve_heat(cond, mat, fixed={"surface": (faces, T)}, source_W_m3=m.source(mat),
                          eta=m.eta if phi is not None else 0.0, T0_K=T0_K)
        fields["temperature_rise_K"] = heat.rise_K
    wall = time.perf_counter() - t0
    scales = exact_scales(scene)
    rows = []
    names = list(scene.measure.points)
    exact_at = exact_fields(scene, np.array([scene.measure.points[k] for k in names])) if names else {}
    for f, u in fields.items():
        l2, mx = fem_norms(cond.basis, u, lambda x, f=f: exact_fields(scene, x)[f], scales[f])
        rows += [row(quantities.name(f, at="field_L2"), l2) | {"rel_error": l2},
                 row(quantities.name(f, at="field_max"), mx) | {"rel_error": mx}]
        if names:
            v = point_values(cond.basis, u, np.array([scene.measure.points[k] for k in names]), outside="nan")
            rows += [row(quantities.name(f, at=k), float(v[i]), exact_at[f][i]) for i, k in enumerate(names)]
    for r in rows:
        r.update(n_elements=cond.ndofs, wall_s=wall)
    return rows


# -- the report ------------------------------------------------------------------------------------------------
def describe(scene) -> str:
    """The declaration's line: the fields and how every face is held."""
    m = scene.manufactured
    parts = []
    if m.potential_V is not None:
        parts.append(f"potential `{m.potential_V}` V (harmonic)")
    if m.temperature_K is not None:
        src = m.source(scene.material)
        parts.append(f"steady temperature `{m.temperature_K}` K with the source `{src.text}` W/m^3"
                     + (f" besides the Joule heat (eta {m.eta:g})" if m.potential_V is not None else ""))
    consts = ", ".join(f"{k} = {v:g}" for k, v in m.constants.items())
    return ("manufactured solution: " + "; ".join(parts) + (f" ({consts})" if consts else "")
            + ", held at the exact value on every face of the solid (x, y, z in m)")


def report_lines(scene, df) -> list[str]:
    """The FEM's own error against the exact field, per mesh (where the FEM ran)."""
    from ..kinds import fem_rows

    d = df[fem_rows(df) & df.quantity.str.contains("@field_", regex=False)]
    if d.empty:
        return []
    t = d.groupby(["model", "h_m", "quantity"]).value.first().unstack("quantity")
    out = ["## The FEM against the exact field", "",
           "Each FEM mesh's field against the formula, in % of the field's range over the solid: the L2 norm over "
           "the quadrature points, the largest difference at a degree of freedom (a check of the reference "
           "itself; the DEM is compared with the exact field, not with these).", "",
           "| model | h (mm) | " + " | ".join(f"`{c}`" for c in t.columns) + " |", "|---" * (2 + len(t.columns)) + "|"]
    for (mdl, h), r in t.iterrows():
        out.append(f"| {mdl} | {1e3 * h:.3g} | " + " | ".join(f"{100 * v:.3g}" for v in r) + " |")
    return out + [""]
