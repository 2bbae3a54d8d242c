"""The gmsh session and the queries of the OCC model in it: primitives added, outer and bounding surfaces,
their 2-D meshes, sample points, re-entrant edges."""

from __future__ import annotations

import contextlib
import os
import signal
import sys
import threading
import warnings

import gmsh
import numpy as np

from dem.containers import Box, Cylinder
from dem.surface import TrueSurface, orient_outward

#: a corner's normal and curvature are asked at a point this fraction of the way towards its triangle's centroid
#: (inside the triangle's own patch of the surface: off a seam's other side and off a sphere's pole, where the
#: parametrization is singular); it moves them by a relative 1e-6 of the triangle's size
CORNER_NUDGE = 1e-6


@contextlib.contextmanager
def session(name: str):
    """A fresh gmsh model; initialises (and finalises) gmsh unless the caller already did."""
    own = not gmsh.isInitialized()
    if own:
        gmsh.initialize(readConfigFiles=False, interruptible=False)
        _ignore_sigpipe()
    gmsh.option.setNumber("General.Terminal", 0)
    gmsh.option.setNumber("General.NumThreads", 1)  # reproducible meshes
    gmsh.model.add(name)
    try:
        yield
    finally:
        gmsh.model.remove()
        if own:
            gmsh.finalize()


def _ignore_sigpipe() -> None:
    """gmsh's ``initialize`` sets SIGPIPE back to its default action (the process dies) where Python ignores it:
    a write to a pipe whose reader died (the task queue of a pool whose workers were killed after a failure)
    then killed the whole process without a word instead of raising.  Ignored again (from the main thread: a
    signal's action is the process's)."""
    if threading.current_thread() is threading.main_thread():
        signal.signal(signal.SIGPIPE, signal.SIG_IGN)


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


def max_curvature(samples: int = 16) -> float:
    """The largest curvature [1/m] of the current model's curved surfaces and curves, sampled by the CAD kernel
    on a ``samples x samples`` grid of each surface's parameters and ``samples`` points of each curve (planes and
    lines skipped); 0 for a model of planes only."""
    k = [0.0]
    for _, t in gmsh.model.getEntities(2):
        if gmsh.model.getType(2, t) == "Plane":
            continue
        (u0, v0), (u1, v1) = gmsh.model.getParametrizationBounds(2, t)
        u, v = np.meshgrid(np.linspace(u0, u1, samples), np.linspace(v0, v1, samples))
        kmax, kmin, _, _ = gmsh.model.getPrincipalCurvatures(t, np.c_[u.ravel(), v.ravel()].ravel())
        k.append(float(np.nanmax(np.abs(np.r_[kmax, kmin]), initial=0.0)))
    for _, c in gmsh.model.getEntities(1):
        if gmsh.model.getType(1, c) == "Line":
            continue
        (u0,), (u1,) = gmsh.model.getParametrizationBounds(1, c)
        k.append(float(np.nanmax(np.abs(gmsh.model.getCurvature(1, c, np.linspace(u0, u1, samples))), initial=0.0)))
    k = np.asarray(k)
    return float(k[np.isfinite(k)].max())


def true_surface(x, tri, surf) -> TrueSurface:
    """The CAD surfaces of the current model at the corners of the meshed triangles ``x[tri]`` (``surf``: each
    triangle's surface tag; ``tri`` oriented outward): a :class:`~dem.surface.TrueSurface`.

    At each corner (nudged by ``CORNER_NUDGE`` towards its triangle's centroid) the kernel's parametrization
    gives the first and second derivatives ``r_u, r_v, r_uu, r_uv, r_vv``; with the unit normal ``N`` the first
    and second fundamental forms ``I = J^T J`` (``J = [r_u r_v]``) and ``II_ab = r_ab . N`` give the shape tensor
    ``S_N = J I^-1 II I^-1 J^T`` (``tau . S_N tau`` the normal curvature towards ``N``); the outward normal and
    the tensor are then signed by the triangle's own outward normal (the CAD normal's orientation is the
    parametrization's).  A surface is curved unless the kernel calls it a plane and its tensors vanish."""
    x = np.asarray(x, dtype=float)
    tri = np.asarray(tri, dtype=np.int64)
    surf = np.asarray(surf)
    tags = sorted({int(s) for s in surf})
    index = {t: k for k, t in enumerate(tags)}
    surface = np.array([index[int(s)] for s in surf], dtype=np.int64)
    p = x[tri]
    fn = np.cross(p[:, 1] - p[:, 0], p[:, 2] - p[:, 0])
    fn /= np.linalg.norm(fn, axis=1, keepdims=True)
    normal = np.repeat(fn[:, None, :], 3, axis=1)
    shape = np.zeros((len(tri), 3, 3, 3))
    curved = np.zeros(len(tags), dtype=bool)
    area = np.array([float(gmsh.model.occ.getMass(2, t)) for t in tags])
    for t in tags:
        sel = np.nonzero(surface == index[t])[0]
        if gmsh.model.getType(2, t) == "Plane":
            continue
        corner = p[sel] + CORNER_NUDGE * (p[sel].mean(axis=1, keepdims=True) - p[sel])  # (k, 3, 3)
        pts = corner.reshape(-1, 3)
        uv = np.asarray(gmsh.model.getParametrization(2, t, pts.ravel()), dtype=float)
        d1 = np.reshape(gmsh.model.getDerivative(2, t, uv), (-1, 2, 3))  # r_u, r_v
        d2 = np.reshape(gmsh.model.getSecondDerivative(2, t, uv), (-1, 3, 3))  # r_uu, r_vv, r_uv
        n = np.cross(d1[:, 0], d1[:, 1])
        n /= np.linalg.norm(n, axis=1, keepdims=True)
        first = np.einsum("kai,kbi->kab", d1, d1)
        second = np.stack([np.einsum("ki,ki->k", d2[:, 0], n), np.einsum("ki,ki->k", d2[:, 2], n),
                           np.einsum("ki,ki->k", d2[:, 2], n), np.einsum("ki,ki->k", d2[:, 1], n)],
                          axis=1).reshape(-1, 2, 2)
        det = first[:, 0, 0] * first[:, 1, 1] - first[:, 0, 1] ** 2
        inv = np.stack([first[:, 1, 1], -first[:, 0, 1], -first[:, 1, 0], first[:, 0, 0]], axis=1).reshape(-1, 2, 2)
        with np.errstate(divide="ignore", invalid="ignore"):
            inv = inv / det[:, None, None]
        j = np.einsum("kab,kbi->kai", inv, d1)  # I^-1 J^T: (k, 2, 3)
        s_n = np.einsum("kai,kab,kbj->kij", j, second, j)  # J I^-1 II I^-1 J^T
        # each corner found on the surface, at a regular point of its parametrization
        back = np.reshape(gmsh.model.getValue(2, t, uv), (-1, 3))
        edge = np.repeat(np.linalg.norm(p[sel][:, 1] - p[sel][:, 0], axis=1), 3)
        ok = (np.linalg.norm(back - pts, axis=1) <= 1e-3 * edge) & (det > 1e-12 * first[:, 0, 0] * first[:, 1, 1]) \
            & np.all(np.isfinite(s_n), axis=(1, 2)) & np.all(np.isfinite(n), axis=1)
        if not ok.all():
            warnings.warn(f"CAD surface {t} ({gmsh.model.getType(2, t)}): the kernel's parametrization does not give "
                          f"{int((~ok).sum())} of its {len(ok)} triangle corners; the branches to it stay first order "
                          "(to its triangles' planes)", RuntimeWarning, stacklevel=2)
            continue
        out = np.sign(np.einsum("ki,ki->k", n, np.repeat(fn[sel], 3, axis=0)))  # +1: N is outward
        out[out == 0] = 1.0
        normal[sel] = (out[:, None] * n).reshape(-1, 3, 3)
        shape[sel] = (-out[:, None, None] * s_n).reshape(-1, 3, 3, 3)
        size = float(np.ptp(p[sel].reshape(-1, 3), axis=0).max())
        curved[index[t]] = bool(np.abs(shape[sel]).max() * size > 1e-9)
    return TrueSurface(surface, normal, shape, curved, area)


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
