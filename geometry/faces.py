"""A solid's named faces: the CAD surfaces each name selects (by predicate or by tag), the surfaces listed,
and one look at the model (faces that select nothing, faces that touch, re-entrant edges) before any work."""

from __future__ import annotations

import gmsh
import numpy as np

from .occ import outer_surfaces, reentrant_curves, session, surface_samples


def surface_tags(spec, face: str, solid: str, what: str = "face", entity: str = "surface") -> set[int]:
    """A face (or a body) given by CAD surface (volume) tags: an int or a sequence of ints."""
    tags = [spec] if isinstance(spec, (int, np.integer)) and not isinstance(spec, bool) else spec
    try:
        tags = {int(t) for t in tags if not isinstance(t, bool) and int(t) == t}
    except (TypeError, ValueError):
        tags = set()
    if not tags:
        if what == "body":
            raise ValueError(f"solid {solid!r}: body {face!r} must be CAD volume tag(s) (an int or a list of ints; "
                             f"Solid.volumes() lists them) or None (the rest), got {spec!r:.80}")
        raise ValueError(f"solid {solid!r}: face {face!r} must be a predicate f(x (3,) [m]) -> bool or CAD surface "
                         f"tag(s) (int or a list of ints), got {spec!r:.80}")
    return tags


def surface_names(solid, strict: bool = True) -> dict[int, str]:
    """Map gmsh surface tags to face names, requiring each named face to own >= 1 surface.

    A face is given by a predicate (true at every sample point of its surfaces) or by the CAD model's own
    surface tags (an int or a sequence of them: ``Solid.surfaces()`` lists them); a surface claimed by
    two names is refused."""
    lo, hi = np.array(gmsh.model.getBoundingBox(-1, -1)).reshape(2, 3)
    tol = 1e-6 * float(np.linalg.norm(hi - lo))
    surfaces = set(outer_surfaces())
    preds, tagged = {}, {}
    for n, spec in solid.faces.items():
        if spec is None and solid.base is not None:
            c = solid.container()
            preds[n] = lambda x, n=n, c=c: c.face_distance(n, x[None])[0] <= tol
        elif callable(spec):
            preds[n] = spec
        else:
            tags = surface_tags(spec, n, solid.name)
            unknown = sorted(tags - surfaces)
            if unknown:
                raise ValueError(f"solid {solid.name!r}: face {n!r} names surfaces {unknown} that the model does "
                                 f"not have (its surfaces: {sorted(surfaces)}; Solid.surfaces() lists them)")
            tagged[n] = tags
    names = {}
    for s in sorted(surfaces):
        hits = [n for n, tags in tagged.items() if s in tags]
        if preds:
            pts = surface_samples(s)
            hits += [n for n, f in preds.items() if all(bool(f(x)) for x in pts)]
        if len(hits) > 1:
            raise ValueError(f"solid {solid.name!r}: surface {s} matches several faces {hits}: give each surface "
                             "one name")
        if hits:
            names[s] = hits[0]
    missing = set(solid.faces) - set(names.values())
    if missing and strict:
        raise ValueError(f"solid {solid.name!r}: faces {sorted(missing)} select no surface of the model")
    return names


def surfaces(solid) -> list[dict]:
    """The CAD model's surfaces: ``{"tag", "area_m2", "centre_m", "name"}`` each (``name``: the face this
    solid gives it, or ``None``), to choose faces by tag (``faces={"end": 7}``)."""
    with session(solid.name):
        solid.build()
        names = surface_names(solid)
        return [{"tag": s, "area_m2": float(gmsh.model.occ.getMass(2, s)),
                 "centre_m": np.array(gmsh.model.occ.getCenterOfMass(2, s)), "name": names.get(s)}
                for s in outer_surfaces()]


def inspect(solid) -> dict:
    """One look at the CAD model, for checking a declaration before any work: ``{"surfaces": [...],
    "missing": [...], "touching": [...], "reentrant": [...]}``: every surface (as :meth:`surfaces`, ``name``
    None where no face claims it), the named faces that select no surface, the pairs of named faces that share
    an edge (electrodes there would meet at different potentials), and the re-entrant edges
    ``(curve tag, interior angle [deg], midpoint [m])`` (where a field is singular)."""
    with session(solid.name):
        solid.build()
        names = surface_names(solid, strict=False)
        edges: dict[int, set] = {}
        for s, n in names.items():
            for _, c in gmsh.model.getBoundary([(2, s)], oriented=False):
                edges.setdefault(abs(c), set()).add(n)
        touching = sorted({tuple(sorted((a, b))) for ns in edges.values() for a in ns for b in ns if a != b})
        reentrant = reentrant_curves()
        surfaces = [{"tag": s, "area_m2": float(gmsh.model.occ.getMass(2, s)),
                     "centre_m": np.array(gmsh.model.occ.getCenterOfMass(2, s)), "name": names.get(s)}
                    for s in outer_surfaces()]
    return {"surfaces": surfaces, "missing": sorted(set(solid.faces) - set(names.values())), "touching": touching,
            "reentrant": reentrant}


def physical_groups(solid, volumes: dict[str, list[int]]) -> dict[int, str]:
    for body, tags in volumes.items():
        gmsh.model.addPhysicalGroup(3, tags, name=body)
    names = surface_names(solid)
    for n in solid.faces:
        gmsh.model.addPhysicalGroup(2, [s for s, m in names.items() if m == n], name=n)
    return names
