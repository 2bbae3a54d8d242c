"""A solid, defined once, used twice: a gmsh OpenCASCADE model (the FEM mesh) and a DEM container.

A :class:`Solid` is built either *constructively* from the exact primitives of :mod:`dem.containers`
(``Box``, ``Cylinder``) as ``base minus cutters``, or from a user's own OCC model (:func:`from_occ`,
:func:`from_step`).  The same primitives give

- the DEM container: the primitive itself, or ``Difference(base, cutters, volume_m3=<OCC volume>)``, exact
  signed distance; a user's OCC solid gives a :class:`~dem.containers.TriangleMesh` of its surface;
- the gmsh model: ``occ.addBox``/``occ.addCylinder`` and ``occ.cut``; each gmsh surface gets the face
  name whose surface contains it (tested with the container's own ``face_distance``), so the physical
  surface "ground" of the mesh and the DEM face "ground" are the same set of points by construction.

Units: everything is in metres, gmsh models included (built in metres, meshes written in metres;
STEP files are converted to metres on import).  Meshes are gmsh MSH 4.1 files with the physical volume
``"domain"`` and one physical surface per named face; unnamed faces are free (insulated) boundaries.

A gmsh session is opened only when something needs the CAD kernel: a mesh, a surface triangulation, or the
volume of a solid that is not a bare primitive (:attr:`Solid.volume`, computed once).
"""

from __future__ import annotations

import contextlib
import hashlib
import os
import sys
import tempfile
import warnings
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path

import gmsh
import numpy as np

from dem.containers import Box, Cylinder, Difference
from dem.surface import TriangleMesh, orient_outward

FacePredicate = Callable[[np.ndarray], bool]
#: sizes [m] (cube root of the volume) of the parts we expect; outside, a warning suggests a unit mistake
SIZE_RANGE_M = (1e-6, 10.0)


@contextlib.contextmanager
def _session(name: str):
    """A fresh gmsh model; initialises (and finalises) gmsh unless the caller already did."""
    own = not gmsh.isInitialized()
    if own:
        gmsh.initialize(readConfigFiles=False, interruptible=False)
    gmsh.option.setNumber("General.Terminal", 0)
    gmsh.option.setNumber("General.NumThreads", 1)  # reproducible meshes
    gmsh.model.add(name)
    try:
        yield
    finally:
        gmsh.model.remove()
        if own:
            gmsh.finalize()


def _add_primitive(p) -> int:
    """Add a ``dem.containers`` primitive to the OCC model; return its volume tag."""
    occ = gmsh.model.occ
    if isinstance(p, Box):
        return occ.addBox(*p.lo, *(p.hi - p.lo))
    if isinstance(p, Cylinder):
        return occ.addCylinder(*p.base, *(p.axis * p.length), p.radius)
    raise TypeError(f"no OCC counterpart for primitive {type(p).__name__}")


@dataclass
class Solid:
    """A named solid: its OCC construction, named faces, probe points [m] and volume [m^3].

    Parameters
    ----------
    name
        Identifier (file names, reports).
    base, cutters
        Constructive solids: ``base`` minus ``cutters``, primitives of :mod:`dem.containers` [m].
        ``None``/empty for user solids, which give ``builder`` instead.
    faces
        Named faces exposed as physical surfaces, each a predicate ``f(x (3,) [m]) -> bool`` true on that face
        (a gmsh surface takes the name whose predicate holds at all its sample points) or the CAD model's own
        surface tag(s) (an int or a list: :meth:`surfaces` lists them).  Constructive solids give ``None``:
        their predicates are ``container().face_distance(name) ~ 0``.
    probes
        Named probe points, name -> ``(3,)`` array [m].
    reentrant_edges
        Segments ``(p0, p1)`` [m] along re-entrant edges, refined by ``mesh(grading=...)``.
    builder
        For user solids: a function adding OCC entities to the current gmsh model (no synchronize needed).
    volume_m3
        Volume [m^3], if known; otherwise :attr:`volume` asks the OCC kernel (``occ.getMass``) once: at once
        for a user's OCC model (which checks it builds), when first needed for a constructive solid (a bare
        primitive needs no CAD kernel at all).
    bodies
        The solid's parts, each to get its own material: ``{body name: spec}``, two or more, or empty (one
        body).  A constructive solid gives each body as a primitive of :mod:`dem.containers` (the body is the
        solid inside it) and at most one ``None`` (the rest of the solid); a user's OCC model gives the tag(s)
        of its own volumes (``Solid.volumes()`` lists them) or ``None`` (the volumes no other body names).
        The bodies are made conformal (``occ.fragment``: one mesh node set on each interface); the mesh then
        has one physical volume per body, named as the body, in place of ``"domain"``; :meth:`regions` gives
        the DEM each body's region.  Bodies must cover the solid and not overlap (refused by name).
    """

    name: str
    base: object | None = None
    cutters: tuple = ()
    faces: dict[str, FacePredicate] = field(default_factory=dict)
    probes: dict[str, np.ndarray] = field(default_factory=dict)
    reentrant_edges: tuple = ()
    builder: Callable[[], None] | None = None
    volume_m3: float | None = None
    bodies: dict = field(default_factory=dict)

    def __post_init__(self):
        if (self.base is None) == (self.builder is None):
            raise ValueError("give exactly one of base (constructive solid) or builder (OCC function)")
        self.bodies = _check_bodies(self.bodies, self.name, self.base is not None)
        self.cutters = tuple(self.cutters)
        self.probes = {k: np.asarray(v, dtype=float).reshape(3) for k, v in self.probes.items()}
        if self.volume_m3 is not None:
            self.volume_m3 = _positive(self.volume_m3, f"solid {self.name!r}: volume_m3", "m^3")
        elif self.builder is not None:
            _ = self.volume  # a user's OCC model or STEP file: built once now, so that a bad one fails here
            size = float(np.cbrt(self.volume))
            if not SIZE_RANGE_M[0] <= size <= SIZE_RANGE_M[1]:
                warnings.warn(f"solid {self.name!r} is {size:.3g} m across (the cube root of its volume), outside "
                              f"{SIZE_RANGE_M[0]:g}-{SIZE_RANGE_M[1]:g} m: is the CAD file in other units than it "
                              "says (mm read as m)? gmsh converts STEP files to metres from the units they declare",
                              UserWarning, stacklevel=3)

    @property
    def volume(self) -> float:
        """Volume [m^3]: the given ``volume_m3``, a bare primitive's own, or the OCC kernel's (computed once)."""
        if self.volume_m3 is None:
            if self.base is not None and not self.cutters:
                self.volume_m3 = float(self.base.volume)
            else:
                with _session(self.name):
                    self._build()
                    v = sum(gmsh.model.occ.getMass(3, t) for _, t in gmsh.model.getEntities(3))
                if not np.isfinite(v) or v <= 0:
                    raise ValueError(f"solid {self.name!r}: OCC volume is {v!r} m^3, not positive")
                self.volume_m3 = float(v)
        return self.volume_m3

    # ---- the two uses ---------------------------------------------------------------------------
    def container(self, h: float | None = None):
        """The DEM container: the exact primitive/``Difference``, or a ``TriangleMesh`` for user solids.

        ``h`` [m] is the triangulation size of user solids (default: cube root of the volume / 20); curved
        faces are then faceted with an error of order h^2 / R, which ``TriangleMesh.geometric_error()``
        reports against the CAD volume and face areas.
        """
        if self.base is not None:
            if not self.cutters:
                return self.base
            return Difference(self.base, self.cutters, volume_m3=self.volume)
        h = float(np.cbrt(self.volume)) / 20.0 if h is None else h
        v, t, labels, names, areas = surface_triangulation(self, h)
        return TriangleMesh(v, t, labels, names, cad_volume_m3=self.volume, cad_face_areas_m2=areas)

    def mesh(self, h: float, order: int = 1, path: str | Path | None = None,
             grading: dict | None = None) -> Path:
        """Mesh the solid with tetrahedra and write a gmsh MSH 4.1 file (metres).

        Parameters
        ----------
        h
            Target element size [m] (gmsh ``Mesh.MeshSizeMax``).
        order
            1: linear tetrahedra; 2: curved 10-node tetrahedra whose edge nodes lie on the CAD surfaces.
        path
            Output file; default a file in the system temporary folder named after the arguments.
        grading
            Finer size near ``reentrant_edges``: ``{"h_min": [m], "dist_min": [m], "dist_max": [m]}``:
            size ``h_min`` within ``dist_min`` of the edges, growing linearly to ``h`` at ``dist_max``
            (defaults: ``dist_min = 0``, ``dist_max = 10 h_min``).

        Returns
        -------
        Path
            The written mesh: physical volume ``"domain"``, physical surfaces named as ``faces``.
        """
        h = _positive(h, "h", "m")
        if order not in (1, 2):
            raise ValueError(f"order must be 1 or 2, got {order!r}")
        if path is None:
            spec = (self.base, self.cutters, h, order, sorted((grading or {}).items()))
            if self.bodies:
                spec += (tuple(self.bodies.items()),)
            key = hashlib.sha1(repr(spec).encode()).hexdigest()[:10]
            path = Path(tempfile.gettempdir()) / "demfem_meshes" / f"{self.name}-{key}.msh"
        path = Path(path)
        path.parent.mkdir(parents=True, exist_ok=True)
        with _session(self.name):
            self._physical_groups(self._build())
            opt = gmsh.option.setNumber
            opt("Mesh.MeshSizeMax", h)
            opt("Mesh.MeshSizeMin", 0.0)
            opt("Mesh.Algorithm3D", 1)
            if grading:
                self._grading_field(h, grading)
            gmsh.model.mesh.generate(3)
            if order == 2:
                opt("Mesh.SecondOrderLinear", 0)  # new nodes on the CAD geometry
                gmsh.model.mesh.setOrder(2)
            opt("Mesh.MshFileVersion", 4.1)
            opt("Mesh.Binary", 1)
            tmp = path.with_name(f"{path.stem}.{os.getpid()}.part.msh")  # atomic write
            gmsh.write(str(tmp))
            tmp.replace(path)
        return path

    # ---- gmsh helpers ---------------------------------------------------------------------------
    def _build(self, fragment: bool = True) -> dict[str, list[int]]:
        """Add the solid to the current gmsh model; with bodies (and ``fragment``), fragment it into them.
        Returns ``{body name: volume tags}`` (``{"domain": all}`` without bodies)."""
        occ = gmsh.model.occ
        if self.builder is not None:
            self.builder()
        else:
            base = [(3, _add_primitive(self.base))]
            if self.cutters:
                occ.cut(base, [(3, _add_primitive(c)) for c in self.cutters])
        occ.synchronize()
        if not self.bodies or not fragment:
            return {"domain": [t for _, t in gmsh.model.getEntities(3)]}
        return _fragment_bodies(self)

    # ---- bodies ---------------------------------------------------------------------------------
    def volumes(self) -> list[dict]:
        """The OCC model's own volumes (before any fragment): ``{"tag", "volume_m3", "centre_m"}`` each, to name
        bodies by tag (``bodies={"insert": 2, "frame": None}``)."""
        with _session(self.name):
            self._build(fragment=False)
            return [{"tag": t, "volume_m3": float(gmsh.model.occ.getMass(3, t)),
                     "centre_m": np.array(gmsh.model.occ.getCenterOfMass(3, t))} for _, t in gmsh.model.getEntities(3)]

    def regions(self, h: float | None = None) -> dict:
        """Each body's region for the DEM, ``{body name: region}``: the body's primitive (``None``: the rest of
        the solid) for a constructive solid, a closed :class:`~dem.surface.TriangleMesh` of the body's own
        surface (triangulation size ``h`` [m], default the cube root of the volume / 20) for a user's OCC
        model.  Empty without bodies."""
        if not self.bodies:
            return {}
        if self.base is not None:
            return dict(self.bodies)
        h = _positive(float(np.cbrt(self.volume)) / 20.0 if h is None else h, "h", "m")
        out = {}
        with _session(self.name):
            volumes = self._build()
            gmsh.option.setNumber("Mesh.MeshSizeMax", h)
            gmsh.model.mesh.generate(2)
            for body, tags in volumes.items():
                x, tri, _ = _surface_mesh(_boundary(tags))
                out[body] = TriangleMesh(x, tri, cad_volume_m3=sum(gmsh.model.occ.getMass(3, t) for t in tags))
        return out

    def interfaces(self) -> dict[tuple[str, str], float]:
        """The CAD area [m^2] of the interface between each pair of bodies that touch, ``{(a, b): area}``
        (``a``, ``b`` in the order of :attr:`bodies`)."""
        if not self.bodies:
            return {}
        with _session(self.name):
            volumes = self._build()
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

    def _surface_names(self, strict: bool = True) -> dict[int, str]:
        """Map gmsh surface tags to face names, requiring each named face to own >= 1 surface.

        A face is given by a predicate (true at every sample point of its surfaces) or by the CAD model's own
        surface tags (an int or a sequence of them: ``Solid.surfaces()`` lists them); a surface claimed by
        two names is refused."""
        lo, hi = np.array(gmsh.model.getBoundingBox(-1, -1)).reshape(2, 3)
        tol = 1e-6 * float(np.linalg.norm(hi - lo))
        surfaces = set(_outer_surfaces())
        preds, tagged = {}, {}
        for n, spec in self.faces.items():
            if spec is None and self.base is not None:
                c = self.container()
                preds[n] = lambda x, n=n, c=c: c.face_distance(n, x[None])[0] <= tol
            elif callable(spec):
                preds[n] = spec
            else:
                tags = _surface_tags(spec, n, self.name)
                unknown = sorted(tags - surfaces)
                if unknown:
                    raise ValueError(f"solid {self.name!r}: face {n!r} names surfaces {unknown} that the model does "
                                     f"not have (its surfaces: {sorted(surfaces)}; Solid.surfaces() lists them)")
                tagged[n] = tags
        names = {}
        for s in sorted(surfaces):
            hits = [n for n, tags in tagged.items() if s in tags]
            if preds:
                pts = _surface_samples(s)
                hits += [n for n, f in preds.items() if all(bool(f(x)) for x in pts)]
            if len(hits) > 1:
                raise ValueError(f"solid {self.name!r}: surface {s} matches several faces {hits}: give each surface "
                                 "one name")
            if hits:
                names[s] = hits[0]
        missing = set(self.faces) - set(names.values())
        if missing and strict:
            raise ValueError(f"solid {self.name!r}: faces {sorted(missing)} select no surface of the model")
        return names

    def surfaces(self) -> list[dict]:
        """The CAD model's surfaces: ``{"tag", "area_m2", "centre_m", "name"}`` each (``name``: the face this
        solid gives it, or ``None``), to choose faces by tag (``faces={"end": 7}``)."""
        with _session(self.name):
            self._build()
            names = self._surface_names()
            return [{"tag": s, "area_m2": float(gmsh.model.occ.getMass(2, s)),
                     "centre_m": np.array(gmsh.model.occ.getCenterOfMass(2, s)), "name": names.get(s)}
                    for s in _outer_surfaces()]

    def contains(self, points) -> np.ndarray:
        """Whether each point ``(k, 3)`` [m] lies in the solid, its surface included, by the CAD kernel itself
        (``gmsh.model.isInside``): exact on curved faces, where a triangulated surface is not."""
        x = np.atleast_2d(np.asarray(points, dtype=float))
        with _session(self.name):
            self._build()
            vols = [t for _, t in gmsh.model.getEntities(3)]
            return np.array([any(gmsh.model.isInside(3, v, list(p)) for v in vols) for p in x], dtype=bool)

    def inspect(self) -> dict:
        """One look at the CAD model, for checking a declaration before any work: ``{"surfaces": [...],
        "missing": [...], "touching": [...], "reentrant": [...]}``: every surface (as :meth:`surfaces`, ``name``
        None where no face claims it), the named faces that select no surface, the pairs of named faces that share
        an edge (electrodes there would meet at different potentials), and the re-entrant edges
        ``(curve tag, interior angle [deg], midpoint [m])`` (where a field is singular)."""
        with _session(self.name):
            self._build()
            names = self._surface_names(strict=False)
            edges: dict[int, set] = {}
            for s, n in names.items():
                for _, c in gmsh.model.getBoundary([(2, s)], oriented=False):
                    edges.setdefault(abs(c), set()).add(n)
            touching = sorted({tuple(sorted((a, b))) for ns in edges.values() for a in ns for b in ns if a != b})
            reentrant = _reentrant_curves()
            surfaces = [{"tag": s, "area_m2": float(gmsh.model.occ.getMass(2, s)),
                         "centre_m": np.array(gmsh.model.occ.getCenterOfMass(2, s)), "name": names.get(s)}
                        for s in _outer_surfaces()]
        return {"surfaces": surfaces, "missing": sorted(set(self.faces) - set(names.values())), "touching": touching,
                "reentrant": reentrant}

    def _physical_groups(self, volumes: dict[str, list[int]]) -> dict[int, str]:
        for body, tags in volumes.items():
            gmsh.model.addPhysicalGroup(3, tags, name=body)
        names = self._surface_names()
        for n in self.faces:
            gmsh.model.addPhysicalGroup(2, [s for s, m in names.items() if m == n], name=n)
        return names

    def _grading_field(self, h: float, grading: dict) -> None:
        h_min = _positive(grading["h_min"], "grading['h_min']", "m")
        d_min = float(grading.get("dist_min", 0.0))
        d_max = _positive(grading.get("dist_max", 10 * h_min), "grading['dist_max']", "m")
        curves = _curves_on_segments(self.reentrant_edges) if self.reentrant_edges else \
            [c for c, _, _ in _reentrant_curves()]
        if not curves:
            raise ValueError(f"solid {self.name!r} has no re-entrant edges to grade the mesh towards")
        f = gmsh.model.mesh.field
        dist = f.add("Distance")
        f.setNumbers(dist, "CurvesList", curves)
        length = max(gmsh.model.occ.getMass(1, c) for c in curves)
        f.setNumber(dist, "Sampling", int(max(20, 4 * length / h_min)))
        thr = f.add("Threshold")
        f.setNumber(thr, "InField", dist)
        for k, v in (("SizeMin", h_min), ("SizeMax", h), ("DistMin", d_min), ("DistMax", d_max)):
            f.setNumber(thr, k, v)
        f.setAsBackgroundMesh(thr)
        for k in ("MeshSizeExtendFromBoundary", "MeshSizeFromPoints", "MeshSizeFromCurvature"):
            gmsh.option.setNumber(f"Mesh.{k}", 0)


def _check_bodies(bodies, solid: str, constructive: bool) -> dict:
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
            out[name] = sorted(_surface_tags(spec, name, solid, what="body", entity="volume"))
    return out


def _fragment_bodies(solid: Solid) -> dict[str, list[int]]:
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
                out, _ = occ.intersect(occ.copy(whole), [(3, _add_primitive(spec))])
                pieces[name] = [d for d in out if d[0] == 3]
        if rest:
            out, _ = occ.cut(whole, [(3, _add_primitive(s)) for s in solid.bodies.values() if s is not None])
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


def _outer_surfaces() -> list[int]:
    """The surfaces of the current model that bound the solid (not the interfaces between its bodies)."""
    vols = gmsh.model.getEntities(3)
    return sorted({abs(t) for _, t in gmsh.model.getBoundary(vols, combined=True, oriented=False)})


def _boundary(volumes) -> list[int]:
    """The surfaces bounding the union of the given volume tags."""
    return sorted({abs(t) for _, t in gmsh.model.getBoundary([(3, v) for v in volumes], combined=True,
                                                             oriented=False)})


def _surface_mesh(surfaces) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """The meshed (2-D) triangles of ``surfaces`` in the current model: ``(vertices (nv, 3) [m], triangles
    (nt, 3) oriented outward, surface tag of each triangle (nt,))``."""
    tags, xyz, _ = gmsh.model.mesh.getNodes()
    tris, surf = [], []
    for s in surfaces:
        _, _, nodes = gmsh.model.mesh.getElements(2, s)
        t = np.reshape(nodes[0], (-1, 3))
        tris.append(t)
        surf.append(np.full(len(t), s))
    index = np.zeros(int(tags.max()) + 1, dtype=np.int64)
    index[tags.astype(np.int64)] = np.arange(len(tags))
    x = np.reshape(xyz, (-1, 3))
    tri = index[np.concatenate(tris).astype(np.int64)]
    used, tri = np.unique(tri, return_inverse=True)
    x, tri = x[used], tri.reshape(-1, 3)
    return x, orient_outward(x, tri), np.concatenate(surf)


def _surface_tags(spec, face: str, solid: str, what: str = "face", entity: str = "surface") -> set[int]:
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


def _positive(v, name: str, unit: str) -> float:
    try:
        v = float(v)
    except (TypeError, ValueError):
        raise ValueError(f"{name} must be a finite positive value in {unit}, got {v!r}") from None
    if not np.isfinite(v) or v <= 0:
        raise ValueError(f"{name} must be a finite positive value in {unit}, got {v!r}")
    return v


def _surface_samples(tag: int, n: int = 7) -> np.ndarray:
    """Points [m] on a gmsh surface: points along its boundary curves and its projected centre of mass."""
    pts = [gmsh.model.getClosestPoint(2, tag, gmsh.model.occ.getCenterOfMass(2, tag))[0]]
    for _, c in gmsh.model.getBoundary([(2, tag)], oriented=False):
        (u0,), (u1,) = gmsh.model.getParametrizationBounds(1, abs(c))
        pts.append(gmsh.model.getValue(1, abs(c), np.linspace(u0, u1, n)))
    return np.concatenate([np.reshape(p, (-1, 3)) for p in pts])


def _reentrant_curves(samples: int = 36) -> list[tuple[int, float, np.ndarray]]:
    """The model's re-entrant edges: ``(curve tag, interior angle [deg], midpoint [m])`` of each curve whose
    interior angle exceeds 200 deg, measured by the OCC kernel (``gmsh.model.isInside``) on a small circle about
    the curve's midpoint (radius 1e-4 of the model's size, ``samples`` points: the angle to 10 deg)."""
    lo, hi = np.array(gmsh.model.getBoundingBox(-1, -1)).reshape(2, 3)
    eps = 1e-4 * float(np.linalg.norm(hi - lo))
    vols = [t for _, t in gmsh.model.getEntities(3)]
    ang = np.linspace(0.0, 2 * np.pi, samples, endpoint=False)
    out = []
    for _, c in gmsh.model.getEntities(1):
        (u0,), (u1,) = gmsh.model.getParametrizationBounds(1, c)
        um = 0.5 * (u0 + u1)
        m = np.array(gmsh.model.getValue(1, c, [um]))
        d = np.array(gmsh.model.getDerivative(1, c, [um]))
        if np.linalg.norm(d) == 0:
            continue
        d /= np.linalg.norm(d)
        e1 = np.cross(d, [1.0, 0, 0] if abs(d[0]) < 0.9 else [0, 1.0, 0])
        e1 /= np.linalg.norm(e1)
        e2 = np.cross(d, e1)
        pts = m + eps * (np.outer(np.cos(ang), e1) + np.outer(np.sin(ang), e2))
        inside = sum(any(gmsh.model.isInside(3, v, list(p)) for v in vols) for p in pts)
        angle = 360.0 * inside / samples
        if angle > 200.0:
            out.append((c, angle, m))
    return out


def _curves_on_segments(segments) -> list[int]:
    """gmsh curve tags whose sample points all lie on one of the given segments [m]."""
    lo, hi = np.array(gmsh.model.getBoundingBox(-1, -1)).reshape(2, 3)
    tol = 1e-6 * float(np.linalg.norm(hi - lo))
    out = []
    for _, c in gmsh.model.getEntities(1):
        (u0,), (u1,) = gmsh.model.getParametrizationBounds(1, c)
        x = np.reshape(gmsh.model.getValue(1, c, np.linspace(u0, u1, 5)), (-1, 3))
        for a, b in segments:
            a, b = np.asarray(a, float), np.asarray(b, float)
            s = np.clip((x - a) @ (b - a) / np.dot(b - a, b - a), 0.0, 1.0)
            if np.all(np.linalg.norm(x - a - s[:, None] * (b - a), axis=1) <= tol):
                out.append(c)
                break
    return out


def surface_triangulation(solid: Solid, h: float):
    """Closed, outward-oriented surface triangulation of a solid (for a ``TriangleMesh`` container).

    Parameters
    ----------
    solid
        Any :class:`Solid`.
    h
        Element size [m] of the surface mesh (gmsh 2-D meshing only; no volume mesh is made).

    Returns
    -------
    vertices : (nv, 3) float array [m]
    triangles : (nt, 3) int array, counter-clockwise seen from outside (``dem.surface.orient_outward``)
    labels : (nt,) int array, the face of each triangle
    label_names : dict int -> str; the named faces, and ``"free"`` for all unnamed surfaces
    cad_face_areas : dict str -> float, the CAD area of each named face [m^2]
    """
    h = _positive(h, "h", "m")
    with _session(solid.name):
        solid._build()
        names = solid._surface_names()
        gmsh.option.setNumber("Mesh.MeshSizeMax", h)
        gmsh.model.mesh.generate(2)
        x, tri, surf = _surface_mesh(_outer_surfaces())
        cad_area = {}
        for s, n in names.items():
            cad_area[n] = cad_area.get(n, 0.0) + float(gmsh.model.occ.getMass(2, s))
    face_names = list(solid.faces) + ["free"]
    labels = np.array([face_names.index(names.get(s, "free")) for s in surf], dtype=np.int64)
    return x, tri, labels, dict(enumerate(face_names)), cad_area


def from_occ(name: str, builder: Callable[[], None], faces: dict, probes: dict[str, np.ndarray] | None = None,
             reentrant_edges=(), bodies: dict | None = None) -> Solid:
    """A user's solid from a function that adds OCC entities (in metres) to the current gmsh model.

    ``faces`` maps each face name to a predicate ``f(x (3,) [m]) -> bool`` true on that face, or to the
    model's own surface tag(s) (``Solid.surfaces()`` lists them).  ``reentrant_edges``: segments
    ``(p0, p1)`` [m] along re-entrant edges, where ``Solid.mesh(grading=...)`` refines.  ``bodies``: the
    model's volumes grouped into bodies of their own materials, ``{body name: volume tag(s) or None}``
    (:class:`Solid`).
    """
    return Solid(name, builder=builder, faces=dict(faces), probes=dict(probes or {}),
                 reentrant_edges=tuple(reentrant_edges), bodies=dict(bodies or {}))


def from_step(path: str | Path, faces: dict, probes: dict[str, np.ndarray] | None = None,
              reentrant_edges=(), bodies: dict | None = None) -> Solid:
    """A user's solid from a STEP file, converted to metres on import (see :func:`from_occ`).

    gmsh converts the file to metres from the units it declares; a part whose size comes out outside
    1 um - 10 m is warned about (a file in mm read as m).  Faces may be chosen by the surface tags gmsh gives
    the file's faces (stable for a given file; ``Solid.surfaces()`` lists them with their areas and centres).
    """
    path = Path(path)
    if not path.is_file():
        raise FileNotFoundError(f"STEP file {path} does not exist")

    def builder():
        gmsh.option.setString("Geometry.OCCTargetUnit", "M")
        try:
            gmsh.model.occ.importShapes(str(path))
        except Exception as exc:  # gmsh raises a bare Exception for an unreadable file
            raise ValueError(f"STEP file {path} could not be read (is it an ISO 10303-21 STEP file?): "
                             f"{exc}") from None

    return from_occ(path.stem, builder, faces, probes, reentrant_edges, bodies)


def write_step(builder: Callable[[], None], path: str | Path, name: str = "part") -> Path:
    """Write the OCC model that ``builder`` adds (in metres) to a STEP file, atomically; returns the path."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    with _session(name):
        builder()
        gmsh.model.occ.synchronize()
        # the STEP writer declares the target unit with the model's numbers (millimetres unless told): the model
        # is in metres, so say metres, whatever an earlier session left set
        gmsh.option.setString("Geometry.OCCTargetUnit", "M")
        tmp = path.with_name(f".{path.stem}.{os.getpid()}.part.step")
        with _quiet_stdout():  # OpenCASCADE's STEP writer prints its statistics to the process's stdout
            gmsh.write(str(tmp))
        tmp.replace(path)
    return path


@contextlib.contextmanager
def _quiet_stdout():
    """Send the process's file descriptor 1 to /dev/null for the duration (C++ code that prints)."""
    sys.stdout.flush()
    saved = os.dup(1)
    try:
        with open(os.devnull, "w") as null:
            os.dup2(null.fileno(), 1)
        yield
    finally:
        os.dup2(saved, 1)
        os.close(saved)
