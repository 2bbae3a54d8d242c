"""Electrodes: elements chosen by a named face of the container or by a predicate on positions (potentials
imposed on them), or a named face itself (:func:`face_electrode`: the potential imposed on the face, for models
whose cells know their face areas)."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from common.checks import number

#: relative tolerance of "touching a face": the packing leaves wall elements at ``r_i (1 + 1e-9)`` or nearer
FACE_TOL = 0.01


def on_face(domain, container, face: str, tol: float = FACE_TOL) -> np.ndarray:
    """Indices of the elements touching ``face``: distance to the face <= ``(1 + tol) r_i``.

    This is the paper's rule: potentials are "applied to nodes", the elements at the ends.  On our rod
    packings the selected centres lie on average 1.00 rbar from their face (``make rod``), as the paper's
    reference length ``l - 2 rbar`` assumes.
    """
    tol = number(tol, "tol (relative tolerance of touching a face)", "-", lo=0.0, hi=1.0, open_hi=True)
    d = container.face_distance(face, domain.x)
    idx = np.nonzero(d <= (1.0 + tol) * domain.r)[0]
    if idx.size == 0:
        raise ValueError(f"no element touches face {face!r} (tolerance {tol}): is it a face of this solid?")
    return idx


def where(domain, predicate) -> np.ndarray:
    """Indices of the elements whose centre satisfies ``predicate(x (n, 3)) -> (n,) bool``."""
    if not callable(predicate):
        raise TypeError(f"predicate must be a function x (n, 3) -> (n,) bool, got {type(predicate).__name__}")
    mask = np.asarray(predicate(domain.x))
    if mask.shape != (domain.n,) or mask.dtype != bool:
        raise ValueError(f"predicate must return a boolean array of shape ({domain.n},), got "
                         f"{mask.shape} {mask.dtype}")
    idx = np.nonzero(mask)[0]
    if idx.size == 0:
        raise ValueError("the predicate selects no element")
    return idx


@dataclass(frozen=True)
class FaceElectrode:
    """A named face of the solid held at one potential, as a boundary condition on the face itself.

    Each element whose cell covers part of the face (area ``area_m2`` [m^2], centre at ``distance_m`` [m] from
    a plane face; for a cylinder face of radius R, ``R |ln(rho_i / R)|``) is joined to the face's potential by
    a boundary branch of geometric factor
    ``shape_m = area_m2 / distance_m`` [m] (conductance ``shape_m / rho_e``): the two-point flux between a cell
    centre and its boundary face, the same rule as between two cells.  The elements stay free; the face's
    potential enters through those branches.  Build it with :func:`face_electrode`; pass it where an electrode
    takes its element indices: ``solve_network(graph, rho_e, {"top": (face_electrode(graph, "top"), 1.0)})``.
    """

    face: str
    indices: np.ndarray  # (k,) elements whose cells touch the face
    area_m2: np.ndarray  # (k,) area of the face in each cell [m^2]
    distance_m: np.ndarray  # (k,) effective centre-to-face distance [m] (dem.laguerre, "Face electrodes")

    @property
    def shape_m(self) -> np.ndarray:
        """(k,) the boundary branches' geometric factors ``area_m2 / distance_m`` [m]."""
        return self.area_m2 / self.distance_m


def face_electrode(graph, face: str) -> FaceElectrode:
    """The named ``face`` of the solid as an electrode of ``graph`` (a model that knows its cells' face areas).

    ``dem-laguerre`` does: its cells are clipped by the solid, so the area of each face in each cell is exact.
    ``dem-paper`` does not (its elements are spheres); there, electrodes are the elements touching the face
    (:func:`on_face`, the paper's rule).
    """
    faces = graph.faces
    if not faces:
        raise ValueError(f"model {getattr(graph, 'model', '?')!r} does not know the area of the solid's faces per "
                         "element: face electrodes need 'dem-laguerre'; with 'dem-paper' use on_face (the "
                         "elements touching the face, the paper's rule)")
    if face not in faces:
        raise ValueError(f"unknown face {face!r}; valid faces: {', '.join(faces)}")
    idx, area, dist = faces[face]
    if len(idx) == 0:
        raise ValueError(f"no cell covers face {face!r}: is the solid packed up to it?")
    return FaceElectrode(face, idx, area, dist)


def face_patch(domain, container, face: str, area_m2: float, tol: float = FACE_TOL) -> FaceElectrode:
    """The elements touching ``face`` (:func:`on_face`) as the patch of a cooled face, for a model that does
    not know its cells' face areas (``dem-paper``).

    The face's area ``area_m2`` [m^2] is shared between them in proportion to ``r_i^2``, so that the patch
    covers the face exactly, and each is taken to be at the face (``distance_m = 0``, as the paper's held
    elements are): a convection branch ``h a_i`` (:mod:`dem.thermal.system`).  For convection only: its
    zero distances make it no electrode and no held face.
    """
    area = number(area_m2, f"area_m2 (the area of face {face!r})", "m^2", lo=0.0, open_lo=True)
    idx = on_face(domain, container, face, tol)
    r2 = np.asarray(domain.r, dtype=float)[idx] ** 2
    return FaceElectrode(face, idx, area * r2 / r2.sum(), np.zeros(len(idx)))


#: electrode rules of :func:`electrodes`
RULES = ("auto", "face", "touching")


def electrodes(graph, domain, container, faces: dict, rule: str = "auto") -> dict:
    """``{name: (face name, volts)}`` -> the ``potentials`` of :func:`dem.solve_network`.

    rule : ``"face"``: the potential on the face itself (:func:`face_electrode`, needs a model that knows its
        cells' face areas, i.e. ``dem-laguerre``); ``"touching"``: the paper's rule, the potential on the
        elements touching the face (:func:`on_face`); ``"auto"`` (default): ``"face"`` where the graph knows
        its face areas, ``"touching"`` otherwise.
    """
    if rule not in RULES:
        raise ValueError(f"rule must be one of {', '.join(RULES)}, got {rule!r}")
    if not isinstance(faces, dict) or not faces:
        raise ValueError("faces must be a non-empty dict {electrode name: (face name, volts)}")
    use_face = rule == "face" or (rule == "auto" and bool(graph.faces))
    out = {}
    for name, spec in faces.items():
        if not (isinstance(spec, (tuple, list)) and len(spec) == 2 and isinstance(spec[0], str)):
            raise ValueError(f"electrode {name!r} must be a (face name, volts) pair, got {spec!r:.80}")
        face, volts = spec
        out[name] = (face_electrode(graph, face) if use_face else on_face(domain, container, face), volts)
    return out
