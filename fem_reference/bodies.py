"""Several bodies (materials) in one FEM model, and imperfect contacts between them.

A multi-material solid is a mesh whose tetrahedra are grouped into regions (one physical volume per body, the
bodies' volumes made conformal by ``gmsh.model.occ.fragment``, so that they share the nodes of their
interfaces; or regions chosen afterwards by :func:`assign_regions`) and a :class:`materials.Bodies`: a material
per body and a :class:`materials.Contact` ``(r_c [ohm m^2], h_c [W/(m^2 K)])`` per imperfect joint.  The
interfaces are found from the mesh itself: the facets whose two tetrahedra lie in two different bodies.

Imperfect joints.  Where a joint is imperfect (``r_c > 0`` or ``h_c < inf``) the mesh is *split* along the
interface (:func:`split_bodies`): every body that uses a node of the interface gets its own copy of it (the
lowest-numbered body keeps the original), so each side has its own trace.  Both fields live on that one
split mesh:

- where a field is discontinuous (``V`` where ``r_c > 0``, ``T`` where ``h_c < inf``) the two traces are
  coupled by the interface term ``k int_G [u][v] dA``, ``[u] = u_a - u_b``, ``k = 1 / r_c`` or ``h_c``;
- where it is continuous (``r_c = 0``, ``h_c = inf``) the copies are tied: the unknowns are the groups of
  coincident DOFs, ``u = P u_r`` and ``K_r = P^T K P`` (:meth:`BodyLayout.ties`).

The interface matrix is assembled on side a (a ``FacetBasis`` on its facets): ``C = E^T m E``, ``m`` the
trace mass matrix of side a's interface DOFs and ``E`` the jump operator ``(E u)_k = u[a_k] - u[b_k]``, the
side-b DOF ``b_k`` matched to ``a_k`` by its coordinates (the copies of a node lie at the same point, and the
traces of two Lagrange spaces on the same (curved) triangle with the same nodes are the same functions).
``C 1 = 0``, so charge and heat are conserved exactly.

Limits: two imperfect interfaces that share nodes (three bodies meeting along a line, two of the joints
imperfect) are refused; an imperfect joint meeting perfect ones along a line has its nodes on that line tied
(the field continuous there, a line of measure zero).  Regions given by predicates (:func:`assign_regions`)
follow the mesh facets: a staircase approximation of a curved or oblique interface.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field, replace

import numpy as np
import scipy.sparse as sp
from scipy.sparse.csgraph import connected_components
from scipy.spatial import cKDTree
from skfem import BilinearForm, FacetBasis, LinearForm, MeshTet1, MeshTet2

from materials import Bodies

from .mesh import FemMesh, facet_keys, load_mesh

#: the refusal of imperfect interfaces that share nodes
LINE_MESSAGE = "contacts meeting along a line are not supported by the FEM reference"


@BilinearForm
def _mass(u, v, _):
    return u * v


@LinearForm
def _unit(v, _):
    return v


@LinearForm
def _squared(v, w):
    return w["j"] * w["j"] * v


def pair_key(a: str, b: str) -> tuple[str, str]:
    """The key of the interface between bodies ``a`` and ``b`` (as :attr:`materials.Bodies.contacts` keys it):
    the two names sorted; side a of the interface is the first."""
    return tuple(sorted((a, b)))


def centroids(fem: FemMesh) -> np.ndarray:
    """The vertex centroid of each tetrahedron, ``(n_tets, 3)`` [m]."""
    m = fem.mesh
    return m.p[:, m.t[:4]].mean(axis=1).T


def assign_regions(fem: FemMesh, predicates: dict) -> FemMesh:
    """The mesh with regions (bodies) chosen by each tetrahedron's centroid.

    Parameters
    ----------
    fem
        A loaded mesh (its own regions are replaced).
    predicates
        ``{body name: predicate or None}``; ``predicate(x (k, 3) [m]) -> (k,) bool`` says which centroids lie
        in the body; at most one ``None``: the body of every tetrahedron no predicate claims.

    The interface between two such regions is a staircase of mesh facets (the faces of the tetrahedra whose
    centroids fall on either side), not the surface the predicates describe: fine for a conservation or
    linearity check, first order in h for anything measured at the interface.  A mesh whose bodies are
    fragmented in gmsh (one physical volume each) has exact interfaces.  A tetrahedron claimed by two
    predicates, or by none (without a ``None`` body), and a body that claims no tetrahedron are refused.
    """
    if not isinstance(fem, FemMesh):
        raise ValueError(f"assign_regions: fem must be a FemMesh (fem_reference.load_mesh), got {type(fem).__name__}")
    if not isinstance(predicates, dict) or not predicates:
        raise ValueError("assign_regions: predicates must be a non-empty dict {body name: predicate(x) or None}")
    rest = [n for n, f in predicates.items() if f is None]
    if len(rest) > 1:
        raise ValueError(f"assign_regions: at most one body may be None (the rest of the mesh), got {rest}")
    for n, f in predicates.items():
        if not isinstance(n, str) or not n:
            raise ValueError(f"assign_regions: body names must be non-empty strings, got {n!r}")
        if f is not None and not callable(f):
            raise ValueError(f"assign_regions: the predicate of body {n!r} must be callable (x (k, 3) [m] -> (k,) "
                             f"bool) or None, got {type(f).__name__}")
    x = centroids(fem)
    nt = len(x)
    claims = {}
    for n, f in predicates.items():
        if f is None:
            continue
        c = np.asarray(f(x))
        if c.shape != (nt,):
            raise ValueError(f"assign_regions: the predicate of body {n!r} must return one bool per point, shape "
                             f"({nt},), got shape {c.shape}")
        claims[n] = c.astype(bool)
    count = np.sum(list(claims.values()), axis=0) if claims else np.zeros(nt, dtype=int)
    if np.any(count > 1):
        both = [n for n, c in claims.items() if np.any(c & (count > 1))]
        raise ValueError(f"assign_regions: {int(np.sum(count > 1))} tetrahedra are claimed by two or more bodies "
                         f"({', '.join(both)}): make the predicates exclusive")
    regions = {n: np.nonzero(c)[0].astype(np.int64) for n, c in claims.items()}
    if rest:
        regions[rest[0]] = np.nonzero(count == 0)[0].astype(np.int64)
    elif np.any(count == 0):
        raise ValueError(f"assign_regions: {int(np.sum(count == 0))} of {nt} tetrahedra are claimed by no body: "
                         "widen a predicate, or give one body None (the rest of the mesh)")
    empty = [n for n in predicates if len(regions[n]) == 0]
    if empty:
        raise ValueError(f"assign_regions: bodies {empty} claim no tetrahedron (no centroid satisfies the "
                         "predicate): is the body inside the mesh, and larger than an element?")
    return replace(fem, regions={n: regions[n] for n in predicates})


def body_index(fem: FemMesh, bodies: Bodies, by: str = "solve_conduction") -> np.ndarray:
    """``(n_tets,)`` index of each tetrahedron's body in ``bodies.names``; each body must be a region of the
    mesh and each region a body."""
    if not isinstance(bodies, Bodies):
        raise ValueError(f"{by}: bodies must be a materials.Bodies, got {type(bodies).__name__}")
    regions = fem.regions
    for b in bodies.names:
        if b not in regions:
            raise ValueError(f"{by}: body {b!r} has no region in the mesh (its regions: {', '.join(regions)}); "
                             "name the physical volumes as the bodies, or choose them with "
                             "fem_reference.assign_regions")
    for r in regions:
        if r not in bodies.materials:
            raise ValueError(f"{by}: region {r!r} of the mesh has no material (the bodies: "
                             f"{', '.join(bodies.names)})")
    nt = fem.mesh.t.shape[1]
    index = np.full(nt, -1, dtype=np.int64)
    for k, b in enumerate(bodies.names):
        if len(regions[b]) == 0:
            raise ValueError(f"{by}: region {b!r} of the mesh holds no tetrahedron")
        taken = index[regions[b]] >= 0
        if np.any(taken):
            raise ValueError(f"{by}: {int(taken.sum())} tetrahedra lie in region {b!r} and in region "
                             f"{bodies.names[index[regions[b]][taken][0]]!r}: each must belong to one body")
        index[regions[b]] = k
    if np.any(index < 0):
        raise ValueError(f"{by}: {int(np.sum(index < 0))} tetrahedra lie in no region of the mesh")
    return index


@dataclass
class BodyMesh:
    """A mesh of bodies, split along its imperfect interfaces (see the module docstring).

    fem : the mesh the fields live on (split; its regions and tetrahedron numbering are those of ``source``,
    its physical surfaces follow the copies).  source : the mesh as given.  bodies : the :class:`materials.Bodies`.
    body : ``(n_tets,)`` each tetrahedron's body (index into ``bodies.names``).  interfaces : ``{(a, b): (facets of
    side a, facets of side b)}`` in ``fem.mesh``, one entry per pair of bodies that share facets (the same facets
    twice where the pair is not split).  split : the pairs whose interface is split.
    """

    fem: FemMesh
    source: FemMesh
    bodies: Bodies
    body: np.ndarray
    interfaces: dict[tuple[str, str], tuple[np.ndarray, np.ndarray]]
    split: frozenset = field(default_factory=frozenset)



def _coincident(x: np.ndarray, scale: float) -> np.ndarray:
    """Pairs ``(k, 2)`` of the points ``x (n, 3)`` closer than ``1e-9 scale``."""
    if len(x) < 2:
        return np.zeros((0, 2), dtype=np.int64)
    return cKDTree(x).query_pairs(1e-9 * scale, output_type="ndarray").astype(np.int64)


def _scale(p: np.ndarray) -> float:
    return float(np.linalg.norm(p.max(axis=1) - p.min(axis=1))) or 1.0


def split_bodies(fem: FemMesh, bodies: Bodies, by: str = "solve_conduction") -> BodyMesh:
    """The :class:`BodyMesh` of ``fem`` for ``bodies``: split wherever a joint is imperfect (``r_c > 0`` or
    ``h_c < inf``).  Refuses a contact between bodies that share no facet, coincident nodes (bodies not
    fragmented) and imperfect interfaces that share nodes."""
    index = body_index(fem, bodies, by)
    names = bodies.names
    m = fem.mesh
    nb = len(names)
    t = m.t[:4].astype(np.int64)
    nv = int(t.max()) + 1
    if nb > 1:
        twins = _coincident(m.p[:, :nv].T, _scale(m.p))
        if len(twins):
            raise ValueError(f"{by}: the mesh has {len(twins)} pairs of coincident nodes (e.g. at "
                             f"{m.p[:, twins[0, 0]].tolist()} m): the bodies do not share their interface nodes; "
                             "make the volumes conformal with gmsh.model.occ.fragment before meshing")
    # the interfaces: interior facets between two bodies
    f2t = m.f2t
    inner = np.nonzero(f2t[1] >= 0)[0]
    b0, b1 = index[f2t[0, inner]], index[f2t[1, inner]]
    cross = inner[b0 != b1]
    pairs: dict[tuple[str, str], np.ndarray] = {}
    for f, i, j in zip(cross, index[f2t[0, cross]], index[f2t[1, cross]], strict=True):
        pairs.setdefault(pair_key(names[i], names[j]), []).append(f)
    pairs = {k: np.array(v, dtype=np.int64) for k, v in pairs.items()}
    for key, c in bodies.contacts.items():
        if key not in pairs and not c.perfect:
            raise ValueError(f"{by}: contact {key} joins bodies that share no facet in the mesh (they do not "
                             "touch, or the mesh is not conformal: fragment the volumes)")
    split = frozenset(k for k in pairs if not bodies.contact(*k).perfect)
    pos = {n: k for k, n in enumerate(names)}

    # the nodes to split: those used by both bodies of a split pair; every body using one gets its own copy
    R = np.tile(np.arange(nv, dtype=np.int64), (nb, 1))
    if split:
        uses = np.zeros((nv, nb), dtype=bool)
        uses[t, index[None, :]] = True
        on = np.zeros(nv, dtype=bool)
        count = np.zeros(nv, dtype=np.int64)
        for a, b in split:
            s = uses[:, pos[a]] & uses[:, pos[b]]
            on |= s
            count += s
        if np.any(count > 1):
            where = m.p[:, np.nonzero(count > 1)[0][0]].tolist()
            raise ValueError(f"{by}: {LINE_MESSAGE} (interfaces {sorted(split)}, {int(np.sum(count > 1))} "
                             f"shared nodes, e.g. at {where} m)")
        first = np.argmax(uses, axis=1)
        nxt = nv
        for k in range(nb):
            sel = np.nonzero(on & uses[:, k] & (first != k))[0]
            R[k, sel] = nxt + np.arange(len(sel))
            nxt += len(sel)
        copy_of = np.concatenate([np.arange(nv)] + [np.nonzero(R[k] >= nv)[0] for k in range(nb)])
        order = np.argsort(np.concatenate([np.arange(nv)] + [R[k][R[k] >= nv] for k in range(nb)]))
        copy_of = copy_of[order]  # the original node of each new vertex
        t_new = R[index[None, :], t]
        if isinstance(m, MeshTet2):
            ed = np.asarray(m.dofs.element_dofs, dtype=np.int64)  # vertices, then the 6 edge nodes
            edges = np.asarray(m.refdom.edges)
            nvn = len(copy_of)
            ek = np.sort(np.stack([t_new[edges[:, 0]], t_new[edges[:, 1]]]), axis=0)  # (2, 6, nt)
            key = (ek[0] * nvn + ek[1]).ravel()
            uniq, first_at, inv = np.unique(key, return_index=True, return_inverse=True)
            edge_xyz = m.doflocs[:, ed[4:].ravel()[first_at]]
            conn = np.vstack([t_new, nvn + inv.reshape(6, -1)])
            mesh = MeshTet2(np.hstack([m.doflocs[:, copy_of], edge_xyz]), conn.astype(np.int32))
        else:
            mesh = MeshTet1(np.ascontiguousarray(m.p[:, copy_of]), t_new.astype(np.int32))
    else:
        mesh = m
    nvn = int(mesh.t.max()) + 1
    fkey = facet_keys(mesh.facets.T, nvn)
    forder = np.argsort(fkey)

    def lookup(verts: np.ndarray, what: str) -> np.ndarray:
        k = facet_keys(verts.T, nvn)
        p = np.clip(np.searchsorted(fkey[forder], k), 0, len(fkey) - 1)
        if np.any(fkey[forder][p] != k):
            raise RuntimeError(f"split_bodies: facets of {what} not found in the split mesh")
        return forder[p]

    boundaries = {}
    for name, f in fem.boundaries.items():
        owner = index[f2t[0, f]]
        boundaries[name] = lookup(R[owner[None, :], m.facets[:, f]], f"physical surface {name!r}") if len(f) \
            else f
    interfaces = {}
    for key, f in pairs.items():
        ia, ib = pos[key[0]], pos[key[1]]
        verts = m.facets[:, f]
        interfaces[key] = (lookup(R[ia][verts], f"interface {key}"), lookup(R[ib][verts], f"interface {key}"))
    out = FemMesh(mesh, boundaries, fem.path, dict(fem.regions)) if split else fem
    return BodyMesh(out, fem, bodies, index, interfaces, split)


@dataclass
class Interface:
    """The operators of one interface on a basis: side a's facet basis ``fb``, its trace DOFs ``a`` and the
    matching side-b DOFs ``b``, the trace mass matrix ``m`` [m^2], ``w = int phi_k dA`` [m^2], the area [m^2]
    and the jump operator ``E`` (``(E u)_k = u[a_k] - u[b_k]``; None where the interface is not split)."""

    key: tuple[str, str]
    fb: FacetBasis
    a: np.ndarray
    b: np.ndarray
    m: sp.csr_matrix
    w: np.ndarray
    area_m2: float
    E: sp.csr_matrix | None

    def coupling(self) -> sp.csr_matrix:
        """``C = E^T m E``: ``v^T C u = int [u][v] dA`` (N x N)."""
        return (self.E.T @ self.m @ self.E).tocsr()

    def jump(self, u: np.ndarray) -> np.ndarray:
        """The trace DOFs of ``[u] = u_a - u_b``."""
        return self.E @ u if self.E is not None else np.zeros(len(self.a))

    def mean_jump(self, u: np.ndarray) -> float:
        """Area mean of ``u_a - u_b`` over the interface."""
        return float(self.w @ self.jump(u)) / self.area_m2

    def squared(self, u: np.ndarray) -> float:
        """``int [u]^2 dA``."""
        j = self.jump(u)
        return float(j @ (self.m @ j))

    def squared_load(self, u: np.ndarray, N: int) -> np.ndarray:
        """``l_i = int [u]^2 (phi_i^a + phi_i^b) / 2 dA`` (N,): a surface load of ``[u]^2`` released half to each
        side's trace; ``sum l = int [u]^2 dA``."""
        full = np.zeros(N)
        if self.E is None:
            return full
        full[self.a] = self.jump(u)
        la = np.asarray(_squared.assemble(self.fb, j=self.fb.interpolate(full)))[self.a]
        out = np.zeros(N)
        np.add.at(out, self.a, 0.5 * la)
        np.add.at(out, self.b, 0.5 * la)
        return out


class BodyLayout:
    """A :class:`BodyMesh` on a basis: each tetrahedron's body, the interfaces' operators, the coincident DOFs
    (the copies of the split nodes) and the ties of a continuous field."""

    def __init__(self, bm: BodyMesh, basis):
        self.bm, self.basis = bm, basis
        self.bodies, self.body = bm.bodies, bm.body
        N = basis.N
        x = np.asarray(basis.doflocs)
        scale = _scale(x)
        ed = np.asarray(basis.element_dofs)
        bmin = np.full(N, len(self.bodies.names), dtype=np.int64)
        bmax = np.full(N, -1, dtype=np.int64)
        np.minimum.at(bmin, ed.ravel(), np.broadcast_to(self.body, ed.shape).ravel())
        np.maximum.at(bmax, ed.ravel(), np.broadcast_to(self.body, ed.shape).ravel())
        twins = _coincident(x.T, scale) if bm.split else np.zeros((0, 2), dtype=np.int64)
        if len(twins) and np.any(bmin[twins] != bmax[twins]):
            raise RuntimeError("BodyLayout: a copied DOF is shared by two bodies (internal error of the split)")
        self.twins = twins
        names = self.bodies.names
        self.twin_keys = [pair_key(names[i], names[j]) for i, j in zip(bmin[twins[:, 0]], bmin[twins[:, 1]],
                                                                          strict=True)]
        tree_tol = 1e-9 * scale
        self.interfaces: dict[tuple[str, str], Interface] = {}
        for key, (fa, fb_) in bm.interfaces.items():
            fb = FacetBasis(basis.mesh, basis.elem, facets=fa)
            a = np.unique(basis.get_dofs(fa).all())
            if key in bm.split:
                b = np.unique(basis.get_dofs(fb_).all())
                d, j = cKDTree(x[:, b].T).query(x[:, a].T)
                if len(a) != len(b) or np.any(d > tree_tol) or len(np.unique(j)) != len(a):
                    raise RuntimeError(f"BodyLayout: the DOFs of the two sides of interface {key} do not match")
                b = b[j]
                n = len(a)
                E = sp.csr_matrix((np.r_[np.ones(n), -np.ones(n)], (np.r_[np.arange(n), np.arange(n)], np.r_[a, b])),
                                  shape=(n, N))
            else:
                b, E = a, None
            m = _mass.assemble(fb).tocsr()[a][:, a]
            w = np.asarray(_unit.assemble(fb))[a]
            self.interfaces[key] = Interface(key, fb, a, b, m, w, float(w.sum()), E)

    def ties(self, continuous, bodies: Bodies | None = None) -> np.ndarray | None:
        """The group of each DOF (N,) for a field continuous across the joints where ``continuous(contact)``
        holds (the copies there are one unknown; the contacts those of ``bodies``, default the layout's own);
        None when nothing is tied."""
        bodies = bodies or self.bodies
        sel = [k for k, key in enumerate(self.twin_keys) if continuous(bodies.contact(*key))]
        if not sel:
            return None
        N = self.basis.N
        pr = self.twins[sel]
        g = sp.coo_matrix((np.ones(len(pr)), (pr[:, 0], pr[:, 1])), shape=(N, N))
        return connected_components(g, directed=False)[1].astype(np.int64)

    def coupling(self, coefficient, bodies: Bodies | None = None) -> sp.csr_matrix:
        """``sum_G k_G E^T m E`` over the split interfaces, ``k_G = coefficient(contact)`` (0 or inf: skipped; the
        contacts those of ``bodies``, default the layout's own)."""
        bodies = bodies or self.bodies
        N = self.basis.N
        out = sp.csr_matrix((N, N))
        for key, itf in self.interfaces.items():
            if itf.E is None:
                continue
            k = coefficient(bodies.contact(*key))
            if k and math.isfinite(k):
                out = out + k * itf.coupling()
        return out.tocsr()

    def jump(self, a: str, b: str, u: np.ndarray, what: str = "jump") -> float:
        """Area mean of ``u_a - u_b`` over the interface of bodies ``a`` and ``b``."""
        key = pair_key(a, b)
        if key not in self.interfaces:
            raise ValueError(f"{what}: bodies {a!r} and {b!r} share no interface (interfaces: "
                             f"{', '.join(map(str, self.interfaces)) or 'none'})")
        j = self.interfaces[key].mean_jump(u)
        return j if key == (a, b) else -j

    def contact_load(self, V: np.ndarray, eta: float) -> tuple[np.ndarray, float]:
        """The contact Joule heat of the potential ``V``: the load (N,) ``eta int [V]^2 / r_c (phi^a + phi^b) / 2 dA``
        over the interfaces with ``r_c > 0`` (half to each side's trace) and its total [W]."""
        N = self.basis.N
        q = np.zeros(N)
        for key, itf in self.interfaces.items():
            r_c = self.bodies.contact(*key).r_c_ohm_m2
            if itf.E is not None and r_c > 0:
                q += (eta / r_c) * itf.squared_load(V, N)
        return q, float(q.sum())

    def check_thermal(self, bodies: Bodies, by: str = "solve_heat") -> None:
        """Refuse ``bodies`` unless they are this layout's bodies and every imperfect thermal joint is split."""
        if set(bodies.names) != set(self.bodies.names):
            raise ValueError(f"{by}: the bodies ({', '.join(bodies.names)}) are not those of the conduction "
                             f"({', '.join(self.bodies.names)}): give the same materials.Bodies to solve_conduction "
                             "and here")
        for key in self.interfaces:
            if not math.isinf(bodies.contact(*key).h_c_W_m2K) and key not in self.bm.split:
                raise ValueError(f"{by}: the contact {key} has h_c = {bodies.contact(*key).h_c_W_m2K:g} W/(m^2 K), "
                                 "but the conduction's bodies join them perfectly, so its mesh is not split there: "
                                 "give the same materials.Bodies to solve_conduction and here")

    def per_tet(self, values) -> np.ndarray:
        """``(n_tets,)`` of one value per body (in ``bodies.names`` order)."""
        return np.asarray(values, dtype=float)[self.body]


def tie_matrix(rep: np.ndarray | None, rows: np.ndarray, N: int) -> tuple[sp.csr_matrix, int]:
    """``(P, n)``: the map (N x n) from the unknowns of the DOFs ``rows`` (one per group of ``rep``, or one each
    without ties) to the DOFs."""
    if rep is None:
        cols, n = np.arange(len(rows)), len(rows)
    else:
        _, cols = np.unique(rep[rows], return_inverse=True)
        n = int(cols.max()) + 1 if len(cols) else 0
    return sp.csr_matrix((np.ones(len(rows)), (rows, cols)), shape=(N, n)), n


def expand(rep: np.ndarray | None, dofs: np.ndarray) -> np.ndarray:
    """``dofs`` with every DOF tied to one of them (``rep``: the groups)."""
    if rep is None or len(dofs) == 0:
        return dofs
    return np.nonzero(np.isin(rep, rep[dofs]))[0]


def load_field(path, order: int, bodies=None):
    """A mesh file and the Lagrange basis of ``order`` on it, ``(FemMesh, basis)``: a field written as degrees
    of freedom (e.g. a finished reference's) evaluated again, anywhere (:func:`fem_reference.point_values`).
    ``bodies``: the :class:`materials.Bodies` the field was solved with, whose imperfect joints split the mesh
    (its DOFs are those of the split mesh, :func:`split_bodies`); None: the mesh as written."""
    from skfem import Basis, ElementTetP1, ElementTetP2

    if order not in (1, 2):
        raise ValueError(f"order must be 1 or 2, got {order!r}")
    fem = load_mesh(path)
    if bodies is not None:
        fem = split_bodies(fem, bodies, "load_field").fem
    return fem, Basis(fem.mesh, ElementTetP2() if order == 2 else ElementTetP1())
