"""A scene to and from plain tables: what a scene file holds (:mod:`workbench.scene.file` reads and writes the
TOML), defaults left out when written."""

from __future__ import annotations

from dataclasses import fields

import dem

from .material import bodies_from, bodies_to, material_from, material_to
from .solids import solid_from_dict, solid_to_dict
from .spec import FemPlan, Joule, Measure, Sweep
from .tables import electrode, fem, joule, measure
from .values import SceneError, integers, model_name, name_of, table, text


def scene_to_dict(scene) -> dict:
    """A scene as plain tables, what :func:`workbench.scene.file.write` writes; defaults left out."""
    d = {"name": scene.name}
    if scene.title != f"Scene {scene.name}":
        d["title"] = scene.title
    if scene.description:
        d["description"] = scene.description
    if scene.bodies is not None:
        d["bodies"], contacts = bodies_to(scene.bodies, scene.regions)
        if contacts:
            d["contacts"] = contacts
    else:
        d["material"] = material_to(scene.material)
    d["solid"] = solid_to_dict(scene.solid)
    if scene.surface_h_m is not None:
        d["solid"]["surface_h_m"] = scene.surface_h_m
    d["electrodes"] = {k: {"face": e.face, **({"current_A": e.current_A} if e.driven
                                               else {"potential_V": e.potential_V})}
                       for k, e in scene.electrodes.items()}
    if scene.joule is not None:
        d["joule"] = _non_default(scene.joule, Joule(scene.joule.t_end_s))
        if scene.joule.t_end_s is not None:
            d["joule"]["t_end_s"] = scene.joule.t_end_s
        if scene.joule.convection:
            d["joule"]["convection"] = {k: {"h_W_m2K": c.h_W_m2K, "T_inf_K": c.T_inf_K}
                                        for k, c in scene.joule.convection.items()}
    md = _measure_to(scene.measure)
    if md:
        d["measure"] = md
    sw = _non_default(scene.sweep, Sweep())
    if sw:
        d["sweep"] = {k: list(v) for k, v in sw.items()}
    fd = _non_default(scene.fem, FemPlan())
    if "orders" in fd:
        fd["orders"] = list(fd["orders"])
    if "h_m" in fd:
        fd["h_m"] = {f"p{o}": list(v) for o, v in scene.fem.h_m.items()}
    if fd:
        d["fem"] = fd
    for k, default in (("solver", "ac-cg"), ("gap", dem.DEFAULT_GAP)):
        if getattr(scene, k) != default:
            d[k] = getattr(scene, k)
    return d


def _measure_to(m: Measure) -> dict:
    """The ``[measure]`` table of a scene's :class:`Measure` (empty when all is default)."""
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
    return md


def scene_from_dict(cls, d: dict, folder=None):
    """A scene of class ``cls`` from plain tables (a parsed scene file); ``folder``: where relative paths
    start."""
    table(d, "", ("name", "title", "description", "material", "bodies", "contacts", "solid", "electrodes",
                  "joule", "measure", "sweep", "fem", "solver", "gap"), required=("name", "solid", "electrodes"))
    if "bodies" in d and "material" in d:
        raise SceneError("bodies", "give either material (one) or [bodies.<name>] tables (several), not both")
    if "contacts" in d and "bodies" not in d:
        raise SceneError("contacts", "contacts join bodies: give [bodies.<name>] tables")
    material, regions = (bodies_from(d["bodies"], d.get("contacts", [])) if "bodies" in d
                         else (material_from(d.get("material", "STEEL_304L")), None))
    name = name_of(d["name"], "name", "scene")
    solid = table(d["solid"], "solid", ("builtin", "params", "step", "add", "cut", "faces", "surface_h_m",
                                        "bodies"))
    el = table(d["electrodes"], "electrodes", tuple(d["electrodes"]) if isinstance(d["electrodes"], dict) else ())
    sweep = table(d.get("sweep", {}), "sweep", ("sizes", "seeds", "models"))
    sw = Sweep(**{k: (integers(v, f"sweep.{k}", 1 if k == "sizes" else 0) if k != "models" else
                      tuple(model_name(x, f"sweep.models[{i}]") for i, x in enumerate(v)))
                  for k, v in sweep.items()})
    if "models" in sweep and not sw.models:
        raise SceneError("sweep.models", f"expected at least one model, e.g. {', '.join(dem.MODELS)}")
    return cls(name=name, solid=solid_from_dict(solid, name), material=material, regions=regions,
               electrodes={name_of(k, f"electrodes.{k}", "electrode"): electrode(v, f"electrodes.{k}")
                           for k, v in el.items()},
               joule=joule(d["joule"]) if "joule" in d else None,
               measure=measure(d.get("measure", {})), sweep=sw, fem=fem(d.get("fem", {})),
               surface_h_m=solid.get("surface_h_m"), solver=d.get("solver", "ac-cg"),
               gap=d.get("gap", dem.DEFAULT_GAP), title=text(d.get("title", f"Scene {name}"), "title"),
               description=d.get("description", ""), folder=folder)


def _non_default(obj, default) -> dict:
    """The fields of the dataclass ``obj`` that differ from ``default``'s."""
    return {f.name: getattr(obj, f.name) for f in fields(obj)
            if getattr(obj, f.name) != getattr(default, f.name)}
