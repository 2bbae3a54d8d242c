"""gmsh meshes into scikit-fem: tetrahedra, boundaries by physical name, point evaluation.

:func:`load_mesh` reads a MSH file written by ``geometry.Solid.mesh`` (through meshio, no gmsh
here) and returns a :class:`FemMesh`: a ``MeshTet1`` (4-node tetrahedra) or ``MeshTet2`` (10-node,
curved, isoparametric) with the facets of each physical surface and the tetrahedra of each physical volume
(its regions: one per body of a multi-material solid, see :mod:`fem_reference.bodies`).  Coordinates are in
metres.

:func:`point_values` evaluates a finite-element field at arbitrary points, boundary points included:
the containing element is found among the nearest ones by barycentric coordinates (with a tolerance of
1e-9 of the element size, so points on faces, edges and corners are found), then, for curved elements,
the reference coordinates are refined by Newton iteration on the isoparametric map.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import meshio
import numpy as np
from scipy.sparse import coo_matrix
from scipy.spatial import cKDTree
from skfem import MeshTet1, MeshTet2


@dataclass
class FemMesh:
    """A tetrahedral mesh [m] with named boundaries.

    Attributes
    ----------
    mesh
        ``skfem.MeshTet1`` or ``skfem.MeshTet2`` (curved).
    boundaries
        Physical surface name -> facet indices of ``mesh``.
    path
        The file it came from.
    regions
        Physical volume name -> tetrahedron indices of ``mesh`` (a body each); every tetrahedron lies in exactly
        one region.  A mesh without physical volumes (or ``None`` given) has one region, ``"domain"``: all.
    """

    mesh: MeshTet1
    boundaries: dict[str, np.ndarray]
    path: Path | None = None
    regions: dict[str, np.ndarray] | None = None

    def __post_init__(self):
        if self.regions is None:
            self.regions = {"domain": np.arange(self.mesh.t.shape[1], dtype=np.int64)}

    @property
    def curved(self) -> bool:
        return isinstance(self.mesh, MeshTet2)

    @property
    def volume_m3(self) -> float:
        """Volume of the (possibly curved) mesh [m^3]."""
        from skfem import Basis, ElementTetP0, Functional

        basis = Basis(self.mesh, ElementTetP0(), intorder=4 if self.curved else 1)
        return float(Functional(lambda w: 1.0 + 0.0 * w.x[0]).assemble(basis))

    def facets(self, name: str) -> np.ndarray:
        """Facet indices of a physical surface; raises if it does not exist or is empty."""
        if name not in self.boundaries:
            raise KeyError(f"no physical surface {name!r} in mesh {self.path}; "
                           f"valid names: {', '.join(sorted(self.boundaries)) or '(none)'}")
        f = self.boundaries[name]
        if len(f) == 0:
            raise ValueError(f"physical surface {name!r} of mesh {self.path} has no facets")
        return f


def load_mesh(path: str | Path) -> FemMesh:
    """Read a gmsh MSH file (first or second order tetrahedra) with physical surfaces.

    Parameters
    ----------
    path
        MSH file, coordinates in metres.

    Returns
    -------
    FemMesh
        ``MeshTet2`` when the file holds 10-node tetrahedra, else ``MeshTet1``; ``regions``: the tetrahedra of
        each physical volume (``{"domain": all}`` without physical volumes).  A tetrahedron in two physical
        volumes, or (when there are physical volumes) in none, is refused.
    """
    path = Path(path)
    if not path.is_file():
        raise FileNotFoundError(f"mesh file {str(path)!r} does not exist (expected a gmsh MSH file)")
    try:
        m = meshio.read(path, file_format="gmsh")
    except (Exception, SystemExit) as exc:  # meshio calls sys.exit on some unreadable files
        raise ValueError(f"mesh file {str(path)!r} is not a readable gmsh MSH file (corrupt or truncated?): "
                         f"{type(exc).__name__} {exc}") from None
    cells = m.cells_dict
    kind = "tetra10" if "tetra10" in cells else "tetra"
    if kind not in cells:
        raise ValueError(f"mesh {path} has no tetrahedra (cells: {sorted(cells)})")
    tri = "triangle6" if kind == "tetra10" else "triangle"
    t = cells[kind].T.astype(np.int64)  # meshio (VTK) order: vertices, then edges 01 12 02 03 13 23
    used, inv = np.unique(t, return_inverse=True)
    t = inv.reshape(t.shape)  # compact numbering: only the nodes of the tetrahedra
    p = m.points[used].T
    mesh = (MeshTet2 if kind == "tetra10" else MeshTet1)(np.ascontiguousarray(p),
                                                            np.ascontiguousarray(t, dtype=np.int32))
    # vertex numbering inside skfem: MeshTet2 renumbers the vertices to np.unique(t[:4])
    vert = np.unique(t[:4])
    old_to_new = np.full(len(used), -1, dtype=np.int64)
    old_to_new[vert] = np.arange(len(vert))
    file_to_used = np.full(m.points.shape[0], -1, dtype=np.int64)
    file_to_used[used] = np.arange(len(used))

    nv = mesh.p.shape[1]
    bf = mesh.boundary_facets()
    key = facet_keys(mesh.facets[:, bf].T, nv)
    order = np.argsort(key)
    boundaries = {}
    tags = m.cell_data_dict.get("gmsh:physical", {}).get(tri)
    for name, (tag, dim) in m.field_data.items():
        if dim != 2:
            continue
        if tags is None:
            boundaries[name] = np.zeros(0, dtype=np.int64)
            continue
        verts = old_to_new[file_to_used[cells[tri][tags == tag][:, :3]]]
        k = facet_keys(verts, nv)
        pos = np.clip(np.searchsorted(key[order], k), 0, len(key) - 1)
        if np.any(key[order][pos] != k):
            raise ValueError(f"physical surface {name!r} of {path} has triangles that are not "
                             "boundary facets")
        boundaries[name] = bf[order[pos]]
    return FemMesh(mesh, boundaries, path, _regions(m, kind, t.shape[1], path))


def _regions(m, kind: str, nt: int, path: Path) -> dict[str, np.ndarray] | None:
    """Tetrahedra of each physical volume (the order of ``m.cells_dict[kind]``), checked: each in exactly one."""
    names = [name for name, (_, dim) in m.field_data.items() if dim == 3]
    if not names:
        return None
    sets = m.cell_sets_dict
    regions = {n: np.unique(np.asarray(sets.get(n, {}).get(kind, []), dtype=np.int64)) for n in names}
    count = np.zeros(nt, dtype=np.int64)
    for idx in regions.values():
        count[idx] += 1
    if np.any(count > 1):
        both = [n for n, idx in regions.items() if np.any(count[idx] > 1)]
        raise ValueError(f"mesh {path}: {int(np.sum(count > 1))} tetrahedra lie in two or more physical volumes "
                         f"({', '.join(both)}): each tetrahedron must belong to one body")
    if np.any(count == 0):
        raise ValueError(f"mesh {path}: {int(np.sum(count == 0))} of {nt} tetrahedra lie in no physical volume "
                         f"(physical volumes: {', '.join(names)}): each tetrahedron must belong to one body")
    return regions


def facet_keys(tri: np.ndarray, nv: int) -> np.ndarray:
    """One integer per triangle ``(k, 3)`` of vertex indices below ``nv``, the same for any vertex order."""
    s = np.sort(np.asarray(tri, dtype=np.int64), axis=1)
    return (s[:, 0] * nv + s[:, 1]) * nv + s[:, 2]


def line_points(p0, p1, n: int) -> np.ndarray:
    """``n`` equally spaced points [m] from ``p0`` to ``p1`` (both included), shape ``(n, 3)``."""
    p0, p1 = np.asarray(p0, float), np.asarray(p1, float)
    return p0 + np.linspace(0.0, 1.0, int(n))[:, None] * (p1 - p0)


def probe_matrix(basis, points, outside: str = "raise") -> coo_matrix:
    """Sparse ``P`` such that ``P @ u`` is the field ``u`` of ``basis`` at ``points (k, 3)`` [m].

    ``outside``: ``"raise"`` (default) refuses points outside the mesh; ``"zero"`` gives them an empty row."""
    if outside not in ("raise", "zero"):
        raise ValueError(f"outside must be 'raise' or 'zero', got {outside!r}")
    return _probe(basis, points, strict=outside == "raise")[0]


def _probe(basis, points, strict: bool):
    """``(P, outside (k,) bool)``: the probe matrix (empty rows at points outside the mesh) and those points."""
    x = np.atleast_2d(np.asarray(points, dtype=float))
    mesh = basis.mesh
    cells, X, bad = _locate(mesh, basis.mapping, x, strict=strict)
    X[:, bad] = 0.25  # any reference point: their rows are emptied below
    phis = np.array([np.asarray(basis.elem.gbasis(basis.mapping, X[:, :, None], k, tind=cells)[0]).ravel()
                     for k in range(basis.Nbfun)])
    phis[:, bad] = 0.0
    rows = np.tile(np.arange(len(x)), basis.Nbfun)
    cols = basis.element_dofs[:, cells].ravel()
    return coo_matrix((phis.ravel(), (rows, cols)), shape=(len(x), basis.N)), bad


def point_values(basis, u: np.ndarray, points, outside: str = "raise") -> np.ndarray:
    """Values of the finite-element field ``u`` (of ``basis``) at ``points (k, 3)`` [m].

    ``outside``: ``"raise"`` (default) refuses points outside the mesh, ``"nan"`` gives them NaN (a DEM element
    centre beyond a faceted surface, a probe on a curved face of a straight-sided mesh)."""
    if outside not in ("raise", "nan"):
        raise ValueError(f"outside must be 'raise' or 'nan', got {outside!r}")
    P, bad = _probe(basis, points, strict=outside == "raise")
    v = P @ u
    v[bad] = np.nan
    return v


def field_values(basis, fields: dict, points, outside: str = "raise") -> dict:
    """:func:`point_values` of several fields of one basis (``{name: DOF values}``) at the same ``points``: the
    points located in the mesh once for all of them."""
    if outside not in ("raise", "nan"):
        raise ValueError(f"outside must be 'raise' or 'nan', got {outside!r}")
    P, bad = _probe(basis, points, strict=outside == "raise")
    out = {}
    for name, u in fields.items():
        out[name] = P @ u
        out[name][bad] = np.nan
    return out


def _affine_candidates(mesh, x: np.ndarray, k: int, every: bool = False, far: list | None = None):
    """Best of the ``k`` cells with the nearest centroids: (cell, barycentric lam (npts, 3), worst coord);
    with ``every``, all ``k`` of them: (cells (npts, k), lam (npts, k, 3), worst (npts, k)).  ``far``: a list that
    gets each point's distance to the farthest of those centroids, then the distances to all of them (npts, k)."""
    p, t = mesh.p, mesh.t[:4]
    dist, cand = mesh._demfem_tree.query(x, min(k, t.shape[1]))
    cand = cand.reshape(len(x), -1)
    if far is not None:  # the farthest candidate's distance; with ``every``, each candidate's
        far.append(np.reshape(dist, (len(x), -1))[:, -1])
        far.append(np.reshape(dist, (len(x), -1)))
    v0 = p[:, t[0, cand]]                                    # (3, npts, k)
    J = np.stack([p[:, t[i, cand]] - v0 for i in (1, 2, 3)], axis=-1)  # (3, npts, k, 3)
    lam = np.linalg.solve(np.moveaxis(J, 0, -2), np.moveaxis(x.T[:, :, None] - v0, 0, -1)[..., None])[..., 0]
    bary = np.concatenate([1 - lam.sum(axis=-1, keepdims=True), lam], axis=-1)
    if every:
        return cand, lam, bary.min(axis=-1)
    best = np.argmax(bary.min(axis=-1), axis=1)
    rows = np.arange(len(x))
    return cand[rows, best], lam[rows, best], bary.min(axis=-1)[rows, best]


#: a cell holds no point farther from its centroid than this many times the mesh's largest centroid-vertex
#: distance (a curved cell bulges by a fraction of its size)
REACH = 2.0


def _newton(mapping, x: np.ndarray, cells: np.ndarray, X: np.ndarray, iterations: int = 30) -> np.ndarray:
    """Reference coordinates ``(3, npts)`` of the points ``x`` in ``cells`` (isoparametric map), from ``X``."""
    for _ in range(iterations):
        F = mapping.F(X[:, :, None], tind=cells)[:, :, 0]
        dX = np.einsum("ijk,jk->ik", mapping.invDF(X[:, :, None], tind=cells)[:, :, :, 0], x.T - F)
        X = X + dX
        if np.max(np.abs(dX)) < 1e-13:
            break
    return X


def _outside(X: np.ndarray) -> np.ndarray:
    return ~(np.minimum(X.min(axis=0), 1 - X.sum(axis=0)) >= -1e-6)  # NaN (a diverged Newton) is outside


def _locate(mesh, mapping, x: np.ndarray, k: int = 24, tol: float = 1e-9, strict: bool = True):
    """Containing element, reference coordinates ``(3, npts)`` of each point, and which points lie outside
    (refused when ``strict``).

    Candidates are the cells with the nearest centroids; where none of them contains a point (graded meshes
    have long thin cells whose centroids lie far from points they contain), the search widens (k x 8) until
    the point is found, every cell has been tried, or every cell whose centroid lies within twice the largest
    centroid-vertex distance of the mesh (:data:`REACH` times it; no cell, straight or curved, reaches a point
    farther than that) has been: a point outside the mesh (a line across a hole) no longer tries them all.
    """
    if not hasattr(mesh, "_demfem_tree"):
        c = mesh.p[:, mesh.t[:4]].mean(axis=1)
        mesh._demfem_tree = cKDTree(c.T)
        mesh._demfem_reach = REACH * float(np.linalg.norm(mesh.p[:, mesh.t[:4]] - c[:, None, :], axis=0).max())
    ncell = mesh.t.shape[1]
    cells, lam, worst = _affine_candidates(mesh, x, k)
    todo = np.nonzero(worst < -tol)[0]
    while len(todo) and k < ncell:
        k = min(8 * k, ncell)
        far = []
        c2, l2, w2 = _affine_candidates(mesh, x[todo], k, far=far)
        better = w2 > worst[todo]
        idx = todo[better]
        cells[idx], lam[idx], worst[idx] = c2[better], l2[better], w2[better]
        todo = todo[(worst[todo] < -tol) & (far[0] <= mesh._demfem_reach)]
    X = lam.T.copy()                                         # (3, npts)
    if mesh.affine:
        bad = worst < -tol
    else:  # Newton on the isoparametric map, from the affine guess
        X = _newton(mapping, x, cells, X)
        bad = _outside(X)
        # a point near a curved face may lie in the curved neighbour of the straight cell that holds it: try
        # the other nearby cells (those whose centroid is within reach), best affine guess first; Newton on all
        # of those (point, cell) pairs at once
        idx = np.nonzero(bad)[0]
        if len(idx):
            far = []
            c2, l2, w2 = _affine_candidates(mesh, x[idx], min(k, ncell), every=True, far=far)
            near = far[1] <= mesh._demfem_reach                 # (npts, k): the cells that may hold the point
            rank = np.argsort(-np.where(near, w2, -np.inf), axis=1, kind="stable")
            pi, cj = np.nonzero(near)
            with np.errstate(all="ignore"):                     # Newton diverges in the cells that do not
                Xp = _newton(mapping, x[idx][pi], c2[pi, cj], l2[pi, cj].T.copy())
            ok = np.zeros(near.shape, dtype=bool)
            ok[pi, cj] = ~_outside(Xp)
            where = np.full(near.shape, -1, dtype=np.int64)
            where[pi, cj] = np.arange(len(pi))
            ranked = np.take_along_axis(ok, rank, axis=1)
            for r in np.nonzero(ranked.any(axis=1))[0]:
                j = rank[r, np.argmax(ranked[r])]
                i = idx[r]
                cells[i], X[:, i], bad[i] = c2[r, j], Xp[:, where[r, j]], False
    if strict and np.any(bad):
        raise ValueError(f"points outside the mesh (coordinates in m): {x[bad][:5].tolist()}")
    return cells, X, bad


def face_mean(fem: FemMesh, basis, u: np.ndarray, face) -> float:
    """Mean of the field ``u`` (of ``basis``) over a physical surface or a tuple of them: ``int u dA / int dA``
    (on a curved mesh the facets' own isoparametric map)."""
    from skfem import FacetBasis, Functional

    faces = (face,) if isinstance(face, str) else tuple(face)
    fb = FacetBasis(fem.mesh, basis.elem, facets=np.concatenate([fem.facets(f) for f in faces]))
    integral = Functional(lambda w: w["u"]).assemble(fb, u=fb.interpolate(u))
    area = Functional(lambda w: 1.0 + 0.0 * w.x[0]).assemble(fb)
    return float(integral / area)


def quadrature(basis) -> tuple[np.ndarray, np.ndarray]:
    """The quadrature points ``(q, 3)`` [m] of ``basis`` and their weights ``(q,)`` [m^3]: volume integrals as
    weighted sums (region means, fits over a slab)."""
    x = basis.mapping.F(basis.X).reshape(3, -1).T
    return x, np.asarray(basis.dx).ravel()


def region_mean(basis, u: np.ndarray, inside) -> tuple[float, float]:
    """Volume mean of the field ``u`` over the points where ``inside(x (q, 3)) -> (q,) bool`` holds, from the
    quadrature points: ``(mean, volume [m^3])``.  A region whose boundary cuts cells is integrated to the
    resolution of the quadrature (first order in h at the region's edge)."""
    x, w = quadrature(basis)
    m = np.asarray(inside(x), dtype=bool)
    if not m.any():
        raise ValueError("the region holds no quadrature point of the mesh: is it inside the solid?")
    v = np.asarray(basis.interpolate(u)).ravel()
    return float(np.sum(w[m] * v[m]) / np.sum(w[m])), float(np.sum(w[m]))


def write_vtu(basis, path, point_data: dict) -> Path:
    """The field for ParaView (``.vtu``): each array of ``point_data`` (degrees of freedom of ``basis``) at its
    nodes, on the basis' own cells: a P2 field on second-order tetrahedra (VTK's quadratic tetra, 10 nodes:
    the vertices, then the edges 01 12 02 03 13 23, which is scikit-fem's order), so ParaView interpolates it
    as the solver does; a P1 field on linear ones.  Written to a temporary name, then renamed."""
    import os

    path = Path(path)
    p2 = basis.elem.maxdeg == 2
    nodes = np.asarray(basis.element_dofs[:10 if p2 else 4]).T
    data = {k: np.asarray(v, float) for k, v in point_data.items()}
    tmp = path.with_name(f".{path.name}.{os.getpid()}.part")
    mesh = meshio.Mesh(np.asarray(basis.doflocs).T, [("tetra10" if p2 else "tetra", nodes)], point_data=data)
    meshio.write(tmp, mesh, file_format="vtu")
    tmp.replace(path)
    return path
