"""A scene: a user's verification problem declared once, run by both DEM models and the FEM reference.

A :class:`Scene` names the solid, the material, the electrodes, the physics, what to measure and the sweep.
It is a :class:`~workbench.case.Case`: the runner, the cache, the report and the trade plots take it as they take
the built-in cases, and it writes its own FEM reference (P1 and P2 on a refinement sequence chosen from the
solid's size, the reference value extrapolated by Richardson).  Two ways in:

- Python: ``Scene(name=..., solid=..., electrodes={...}, ...)``; ``workbench.runner.run_scene(scene, jobs=2)``;
- a scene file (TOML, read by Python's own ``tomllib``): ``python -m cases run my_scene.toml``
  (:mod:`workbench.scene.file`: every key, its unit and its default; errors name the key and the line).

What a scene computes, and nothing else (:mod:`workbench.scene.points`):

- every point packs the solid, builds the model, solves the network once with each model's own electrodes
  (faces for ``dem-laguerre``, the elements touching them for ``dem-paper``); with ``joule`` it heats the
  network from that one field (``dem.thermal``: no thermal work for an electrical scene);
- the FEM reference meshes the same solid (``geometry``) and solves it (``fem_reference``), also once per
  mesh;
- measured: the resistance, each electrode's current (or its potential, when it is driven by a current), the
  potential and temperature rise at points, along lines, averaged over faces and over regions, the
  heat-capacity-weighted mean rise, and the whole field (:mod:`workbench.scene.field_compare`: the DEM element values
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
from dataclasses import dataclass, field, replace
from pathlib import Path

import numpy as np

import dem
from materials import Bodies, Material

from .. import quantities
from ..case import Case
from . import validate
from .convert import scene_from_dict, scene_to_dict
from .material import material_from
from .solids import BuiltinSolid, ShapesSolid, StepSolid
from .spec import FemPlan, Joule, Measure, Region, Sweep
from .values import SceneError, name_of, number, text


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
    contact tolerance of the bonds.  folder : where a scene file's relative paths start.  manufactured : a
    :class:`~workbench.scene.manufactured.Manufactured` (exact fields held on every face, no FEM needed) in
    place of electrodes and Joule heating.
    """

    name: str = ""
    solid: object = None
    material: Material | str | None = None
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
    #: a manufactured solution (:class:`workbench.scene.manufactured.Manufactured`) in place of electrodes
    manufactured: object = None

    report_all_models = True  # the scene's sections set the models side by side
    every_point_fields = True  # the runner gives every point a folder: its arrays feed the field comparison

    @property
    def paper_note(self) -> str:
        """The reports' line on the reference (a built-in case that is a scene sets its own)."""
        if self.manufactured is not None:
            return "A manufactured scene: every reference is exact (its formulas), the FEM's rows included."
        return "A scene: the reference is the FEM's (Richardson over its finest three meshes) unless a row says."

    def __post_init__(self):
        self.name = name_of(self.name, "name", "scene")
        if self.material is None:
            raise SceneError("material", "a scene needs its material: a name of materials.MATERIALS (e.g. "
                                         "'STEEL_304L', 'COPPER'), a materials.Material, or bodies; none is assumed")
        self.material = material_from(self.material)
        if self.solid is None:
            raise SceneError("solid", "a scene needs a solid")
        if self.manufactured is not None:  # its exact field on every face, in place of electrodes
            from .manufactured import check

            check(self)
        elif not isinstance(self.electrodes, dict) or not self.electrodes:
            raise SceneError("electrodes", "a scene needs at least one electrode {name: Electrode(face, ...)}")
        self.title = self.title or f"Scene {self.name}"
        self.surface_h_m = None if self.surface_h_m is None else number(self.surface_h_m, "solid.surface_h_m", "m", 0,
                                                                         open_low=True)
        from solvers import METHODS

        self.solver = text(self.solver, "solver", tuple(METHODS))
        self.gap = number(self.gap, "gap", "-", 0)
        self._cache = {}
        validate.check_bodies(self)
        validate.check_inputs(self)
        try:
            validate.check_declaration(self)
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

    # -- the solid's faces ------------------------------------------------------------------------------------
    def declared_faces(self) -> set | None:
        """The face names the solid declares (None when only the CAD model can tell)."""
        s = self.solid
        if isinstance(s, BuiltinSolid):
            return set(self.solid_object().faces)
        if isinstance(s, (StepSolid, ShapesSolid)):
            return set(s.faces)
        return set(getattr(s, "faces", {}) or {}) or None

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
        if self.manufactured is not None:
            return self.manufactured.fields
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
        pk = self.sweep.packings
        return tuple(sorted(pk.files)) if pk is not None and isinstance(pk.files, dict) else tuple(self.sweep.sizes)

    @property
    def seeds(self) -> tuple:
        pk = self.sweep.packings
        if pk is not None and isinstance(pk.files, dict):
            return tuple(range(1, 1 + len(next(iter(pk.files.values())))))
        return tuple(self.sweep.seeds)

    @property
    def models(self) -> tuple:
        return tuple(self.sweep.models) + tuple(self.sweep.results)

    @property
    def own_models(self) -> tuple:
        """The models whose values are read from files (``sweep.results``), not built by ``dem.models``."""
        return tuple(self.sweep.results)

    def point_inputs(self, model: str, n: int, seed: int) -> str:
        """A fingerprint of the files a DEM point reads (a packing, another code's results): a cached point
        whose files have changed since is computed again."""
        from .outside import inputs_fingerprint

        return inputs_fingerprint(self, model, n, seed)

    @property
    def headline(self) -> tuple:
        """The scalar quantities the scene measures (its error tables and trade plots)."""
        out = ["resistance_ohm"] if self.measures_resistance else []
        out += [quantities.name("potential_V" if e.driven else "current_A", at=k) for k, e in self.electrodes.items()]
        for f in self.fields:
            out += [quantities.name(f, at=k) for k in (*self.measure.points, *self.measure.faces,
                                                       *self.measure.regions)]
        if self.joule is not None:
            out += ["temperature_rise_K@mean_weighted", "temperature_rise_K@max"]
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
            from .points import fem_meshes

            self._cache["references"] = tuple((f"fem-p{o}", h) for o, hs in fem_meshes(self).items() for h in hs)
        return self._cache["references"]

    @property
    def field_reference(self) -> tuple | None:
        """The FEM point ``(model, h [m])`` whose field the DEM fields are compared with (the finest mesh of the
        highest order), or None (no FEM, or no whole-field comparison)."""
        from .points import field_reference

        return field_reference(self)

    def solid_object(self):
        """The ``geometry.Solid`` (built once per process)."""
        if "solid" not in self._cache:
            s = self.solid
            self._cache["solid"] = s.build(self.folder) if isinstance(s, (BuiltinSolid, StepSolid, ShapesSolid)) else s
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
        validate.check_cad(self)

    # -- the points ------------------------------------------------------------------------------------------
    def run_point(self, model, n, seed, artifacts=None):
        if model in self.own_models:  # another code's values, read from files
            from .outside import outside_point

            return outside_point(self, model, n, seed, artifacts)
        from .points import dem_point

        return dem_point(self, model, n, seed, artifacts)

    def run_reference(self, model, h, artifacts=None):
        from .points import fem_point

        return fem_point(self, model, h, artifacts)

    # hooks of a built-in case that is a scene plus diagnostics of its own
    def exact_fields(self, x: np.ndarray) -> dict | None:
        """The exact fields at the points ``x (k, 3)`` [m], ``{field: (k,)}``, where the case knows them (the
        whole-field comparison then needs no FEM); None (default): compare with the FEM's.  A manufactured
        scene's are its formulas (:mod:`workbench.scene.manufactured`)."""
        if self.manufactured is not None:
            from .manufactured import exact_fields

            return exact_fields(self, x)
        return None

    def exact_scales(self) -> dict:
        """With :meth:`exact_fields`: the scale of each field but the potential (the maximum rise); a manufactured
        scene's every field's (its range over the solid)."""
        if self.manufactured is not None:
            from .manufactured import exact_scales

            return exact_scales(self)
        return {}

    def reference_values(self, ref_df) -> dict:
        """The FEM's extrapolated values (:meth:`workbench.case.Case.reference_values`); none for a manufactured
        scene, whose every row carries its exact reference."""
        return {} if self.manufactured is not None else super().reference_values(ref_df)

    def diagnostics(self, point, rows: list[dict]) -> list[dict]:
        """The rows of a DEM point (``workbench.scene.points.DemPoint``), given the scene's own: add to them, or give
        them references of the case's (an analytic value).  Default: as they are."""
        return rows

    def fem_diagnostics(self, fp, model: str, h: float, rows: list[dict]) -> list[dict]:
        """The same for a FEM point (``workbench.scene.points.FemPoint``)."""
        return rows

    def assemble(self, df, out):
        """After the sweep: the field comparison and the profiles' references (:mod:`workbench.scene.field_compare`)."""
        from .field_compare import assemble

        return assemble(self, df, out)

    def assemble_point(self, out, key: str) -> None:
        """The point's field comparison, made as it is stored (:func:`workbench.scene.field_compare.compare_point`)."""
        from .field_compare import compare_point

        compare_point(self, out, key)

    def report_sections(self, df, outdir) -> str:
        from .report import sections

        return sections(self, df, outdir)

    # -- to and from plain tables (a scene file) -------------------------------------------------------------
    def to_dict(self) -> dict:
        """The scene as plain tables, what :func:`workbench.scene.file.write` writes; defaults left out."""
        return scene_to_dict(self)

    @classmethod
    def from_dict(cls, d: dict, folder=None) -> Scene:
        """A scene from plain tables (a parsed scene file); ``folder``: where relative paths start."""
        return scene_from_dict(cls, d, folder)

    def with_sweep(self, **kw) -> Scene:
        """A copy with some of ``sizes``, ``seeds``, ``models`` changed."""
        return replace(self, sweep=replace(self.sweep, **{k: tuple(v) for k, v in kw.items()}))
