"""A solid's bodies (parts of their own materials): checked, fragmented into conformal volumes by the OCC
kernel, listed, and the areas of their interfaces."""

from __future__ import annotations

import gmsh
import numpy as np

from dem.containers import Box, Cylinder

from .faces import surface_tags
from .occ import add_primitive, session


def check_bodies(bodies, solid: str, constructive: bool) -> dict:
    """The ``bodies`` of a solid, checked (see :class:`Solid`)."""
    if bodies is None or bodies == {}:
        return {}
    if not isinstance(bodies, dict) or len(bodies) < 2:
        raise ValueError(f"solid {solid!r}: bodies must be a dict {{body name: spec}} with two or more bodies, got "
                         f"{bodies!r:.80}")
    rest = [n for n, spec in bodies.items() if spec is None]
    if len(rest) > 1:
        raise ValueError(f"solid {solid!r}: bodies {rest} are all 'the rest' (None): at most one may be")
    out = {}
    for name, spec in bodies.items():
        if not isinstance(name, str) or not name or name == "domain":
            raise ValueError(f"solid {solid!r}: body names must be non-empty strings other than 'domain', got "
                             f"{name!r}")
        if spec is None:
            out[name] = None
        elif constructive:
            if not isinstance(spec, (Box, Cylinder)):
                raise ValueError(f"solid {solid!r}: body {name!r} must be a dem.containers.Box or Cylinder (the "
                                 f"solid inside it) or None (the rest), got {type(spec).__name__}")
            out[name] = spec
        else:
            out[name] = sorted(surface_tags(spec, name, solid, what="body", entity="volume"))
    return out


def fragment_bodies(solid) -> dict[str, list[int]]:
    """Split the solid in the current gmsh model into its bodies, made conformal by ``occ.fragment``;
    ``{body name: volume tags}``.  Refuses bodies that miss the solid, overlap, or leave part of it bare."""
    occ = gmsh.model.occ
    whole = [(3, t) for _, t in gmsh.model.getEntities(3)]
    total = sum(occ.getMass(3, t) for _, t in whole)
    rest = [n for n, spec in solid.bodies.items() if spec is None]
    pieces: dict[str, list] = {}
    if solid.base is not None:
        for name, spec in solid.bodies.items():
            if spec is not None:
                out, _ = occ.intersect(occ.copy(whole), [(3, add_primitive(spec))])
                pieces[name] = [d for d in out if d[0] == 3]
        if rest:
            out, _ = occ.cut(whole, [(3, add_primitive(s)) for s in solid.bodies.values() if s is not None])
            pieces[rest[0]] = [d for d in out if d[0] == 3]
        else:
            occ.remove(whole, recursive=True)
    else:
        tags = {t for _, t in whole}
        owner = {}
        for name, spec in solid.bodies.items():
            for t in spec or ():
                if t not in tags:
                    raise ValueError(f"solid {solid.name!r}: body {name!r} names volume {t}, which the model does not "
                                     f"have (its volumes: {sorted(tags)}; Solid.volumes() lists them)")
                if t in owner:
                    raise ValueError(f"solid {solid.name!r}: volume {t} is claimed by bodies {owner[t]!r} and "
                                     f"{name!r}: give each volume one body")
                owner[t] = name
        bare = sorted(tags - set(owner))
        if bare and not rest:
            raise ValueError(f"solid {solid.name!r}: volumes {bare} belong to no body: name them, or give one body "
                             "None (the rest)")
        pieces = {name: [(3, t) for t in spec] for name, spec in solid.bodies.items() if spec is not None}
        if rest:
            pieces[rest[0]] = [(3, t) for t in bare]
    empty = [n for n, p in pieces.items() if not p]
    if empty:
        raise ValueError(f"solid {solid.name!r}: bodies {empty} do not meet the solid (no volume)")
    ordered = [(n, d) for n, ds in pieces.items() for d in ds]
    _, parts = occ.fragment([d for _, d in ordered], [])
    occ.synchronize()
    volumes = {n: [] for n in solid.bodies}
    claimed = {}
    for (name, _), out in zip(ordered, parts, strict=True):
        for dim, t in out:
            if dim != 3:
                continue
            if claimed.get(t, name) != name:
                raise ValueError(f"solid {solid.name!r}: bodies {claimed[t]!r} and {name!r} overlap (they share "
                                 f"{occ.getMass(3, t):.4g} m^3): two materials cannot claim one region")
            claimed[t] = name
            if t not in volumes[name]:
                volumes[name].append(t)
    covered = sum(occ.getMass(3, t) for t in claimed)
    if abs(covered - total) > 1e-9 * total:
        raise ValueError(f"solid {solid.name!r}: the bodies cover {covered:.6g} m^3 of its {total:.6g} m^3: "
                         f"{total - covered:.4g} m^3 is left without a material (give one body None, the rest)")
    return volumes


def volumes(solid) -> list[dict]:
    """The OCC model's own volumes (before any fragment): ``{"tag", "volume_m3", "centre_m"}`` each, to name
    bodies by tag (``bodies={"insert": 2, "frame": None}``)."""
    with session(solid.name):
        solid.build(fragment=False)
        return [{"tag": t, "volume_m3": float(gmsh.model.occ.getMass(3, t)),
                 "centre_m": np.array(gmsh.model.occ.getCenterOfMass(3, t))} for _, t in gmsh.model.getEntities(3)]


def interfaces(solid) -> dict[tuple[str, str], float]:
    """The CAD area [m^2] of the interface between each pair of bodies that touch, ``{(a, b): area}``
    (``a``, ``b`` in the order of :attr:`bodies`)."""
    if not solid.bodies:
        return {}
    with session(solid.name):
        volumes = solid.build()
        own = {b: {abs(t) for _, t in gmsh.model.getBoundary([(3, v) for v in tags], combined=False,
                                                                oriented=False)} for b, tags in volumes.items()}
        names = list(volumes)
        out = {}
        for i, a in enumerate(names):
            for b in names[i + 1:]:
                shared = own[a] & own[b]
                if shared:
                    out[(a, b)] = float(sum(gmsh.model.occ.getMass(2, s) for s in shared))
    return out
