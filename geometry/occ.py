"""The gmsh session and the queries of the OCC model in it: primitives added, outer and bounding surfaces,
their 2-D meshes, sample points, re-entrant edges."""

from __future__ import annotations

import contextlib
import os
import sys

import gmsh
import numpy as np

from dem.containers import Box, Cylinder
from dem.surface import orient_outward


@contextlib.contextmanager
def session(name: str):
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


def add_primitive(p) -> int:
    """Add a ``dem.containers`` primitive to the OCC model; return its volume tag."""
    occ = gmsh.model.occ
    if isinstance(p, Box):
        return occ.addBox(*p.lo, *(p.hi - p.lo))
    if isinstance(p, Cylinder):
        return occ.addCylinder(*p.base, *(p.axis * p.length), p.radius)
    raise TypeError(f"no OCC counterpart for primitive {type(p).__name__}")


def outer_surfaces() -> list[int]:
    """The surfaces of the current model that bound the solid (not the interfaces between its bodies)."""
    vols = gmsh.model.getEntities(3)
    return sorted({abs(t) for _, t in gmsh.model.getBoundary(vols, combined=True, oriented=False)})


def boundary(volumes) -> list[int]:
    """The surfaces bounding the union of the given volume tags."""
    return sorted({abs(t) for _, t in gmsh.model.getBoundary([(3, v) for v in volumes], combined=True,
                                                             oriented=False)})


def surface_mesh(surfaces) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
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


def surface_samples(tag: int, n: int = 7) -> np.ndarray:
    """Points [m] on a gmsh surface: points along its boundary curves and its projected centre of mass."""
    pts = [gmsh.model.getClosestPoint(2, tag, gmsh.model.occ.getCenterOfMass(2, tag))[0]]
    for _, c in gmsh.model.getBoundary([(2, tag)], oriented=False):
        (u0,), (u1,) = gmsh.model.getParametrizationBounds(1, abs(c))
        pts.append(gmsh.model.getValue(1, abs(c), np.linspace(u0, u1, n)))
    return np.concatenate([np.reshape(p, (-1, 3)) for p in pts])


def reentrant_curves(samples: int = 36) -> list[tuple[int, float, np.ndarray]]:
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


def curves_on_segments(segments) -> list[int]:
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


@contextlib.contextmanager
def quiet_stdout():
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
