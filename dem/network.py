"""The resistor network (paper section 2.2, eqs. 6-10).

Nodes are element centres, branches the pairs of a :class:`~dem.graph.TransportGraph` with conductances
``c_ij = shape_ij / rho_e`` [S].  With the incidence matrix ``A (m x n)`` and ``C = diag(c)``, the network
matrix is the weighted graph Laplacian ``K = A^T C A`` (eq. 9).  Electrodes are sets of elements with imposed
potentials (Dirichlet); currents [A] may also be injected at any element (``f``).  Partitioning the nodes into
free (f) and imposed (d) ones,

    K_ff u_f = f_f - K_fd u_d,

is solved by the shared solver layer; branch currents ``w = C A u`` follow (eq. 8) and the current each
electrode delivers is the reaction ``(K u - f)`` summed over its elements.  For two electrodes and no injected
current the equivalent resistance is ``dV^2 / P``, ``P = sum_ij c_ij du_ij^2`` the dissipated power: in exact
arithmetic the same number as ``dV / I``, without the cancellation that costs the reaction digits where strong
and weak branches meet (2e-10 relative at six decades of conductance contrast), and, being variational, only
quadratically sensitive to the solver's error.

An electrode may also be a named face itself (a :class:`~dem.electrodes.FaceElectrode`, from models that know
the area of each face in each element's cell: ``dem-laguerre``): its elements stay free and each is joined to
the face's potential by a boundary branch of conductance ``a_i / (rho_e h_i)``; the face's current is the
sum of those branches' currents, and their power enters ``P`` (``NetworkSolution.face_power_W``).

An electrode may instead be *driven by a current* (``currents={name: (where, amperes)}``): its elements (or
its face) share one unknown potential, into which the given total current flows.  That unknown is one more
row of the same system (the elements it holds are lumped into it; a face electrode's face is its node), so a
current drive costs the same single solve as a voltage drive; ``electrode_potential_V`` gives the potential
found.  Each driven electrode must be joined to an electrode at an imposed potential, the return path.

Checked before solving (clear errors, never a NaN): an electrode that selects no element, an element in two
electrodes, non-finite or non-positive resistivity or conductances.  A cluster of elements that touches no
electrode is *floating*: its potential is undefined, so it is excluded from the solve, reported
(``n_floating``), its potentials set to NaN and its branch currents to 0.  With ``floating="refuse"`` it is an
error instead.  If no cluster joins two electrodes at different potentials (a specimen cut in two), no current
flows: the equivalent resistance is ``inf``, exactly.
"""

from __future__ import annotations

from dataclasses import dataclass, field, replace
from functools import cached_property

import numba
import numpy as np
import scipy.sparse as sp

from solvers import DIRECT_MAX_UNKNOWNS, LinearSolver, SolveResult

from .electrodes import FaceElectrode

#: an iterative solve whose Kirchhoff residual (the largest imbalance at a node over the largest branch
#: current) exceeds ``KCL_PER_RTOL`` times its tolerance ``rtol`` (a relative residual: of the right-hand
#: side's norm, which the electrodes' strong branches can make ~100x the largest branch current on our cases,
#: and 1e6x across a nearly open contact) is continued at a 1e-3 tighter tolerance, down to ``RTOL_FLOOR``
#: (each continuation restarts from the true residual; stopping at 1e-13 left a nearly open joint at 36x the
#: round-off of one product K u, 1e-15 reaches 1.9x, the direct solve's 2.2x)
KCL_PER_RTOL = 1e4
RTOL_FLOOR = 1e-15


def incidence(n: int, pairs: np.ndarray) -> sp.csr_matrix:
    """Incidence matrix ``A (m, n)``: row k has -1 at ``pairs[k, 0]`` and +1 at ``pairs[k, 1]``."""
    m = len(pairs)
    rows = np.repeat(np.arange(m), 2)
    cols = np.asarray(pairs, dtype=np.int64).reshape(-1)
    vals = np.tile([-1.0, 1.0], m)
    return sp.csr_matrix((vals, (rows, cols)), shape=(m, n))


def laplacian(n: int, pairs: np.ndarray, c: np.ndarray) -> sp.csr_matrix:
    """``K = A^T diag(c) A``, assembled directly (no incidence product)."""
    i, j = np.asarray(pairs, dtype=np.int64).T
    c = np.asarray(c, dtype=float)
    diag = np.bincount(i, c, n) + np.bincount(j, c, n)
    rows = np.concatenate([i, j, np.arange(n)])
    cols = np.concatenate([j, i, np.arange(n)])
    vals = np.concatenate([-c, -c, diag])
    return sp.csr_matrix((vals, (rows, cols)), shape=(n, n))


@dataclass(frozen=True)
class NetworkSolution:
    potential_V: np.ndarray  # (n,), NaN on floating elements
    branch_current_A: np.ndarray  # (m,), from pairs[:, 0] to pairs[:, 1]
    electrode_current_A: dict  # name -> current delivered by that electrode into the network [A]
    resistance_ohm: float  # between the two electrodes of highest and lowest potential (inf if cut)
    kcl_residual: float  # max |K u - f| at free nodes / max |branch current|
    n_floating: int
    floating: np.ndarray  # (n,) bool
    solve: SolveResult | None
    #: the linear solver used (its preconditioner is reused by ``solve_network(..., reuse=this)``)
    solver: LinearSolver | None = field(default=None, repr=False, compare=False)
    free: np.ndarray | None = field(default=None, repr=False, compare=False)  # indices of the solved elements
    #: (n,) power dissipated in the face branches of face electrodes, per element [W] (zeros without them)
    face_power_W: np.ndarray | None = field(default=None, repr=False, compare=False)
    #: the potential of every electrode [V]: the imposed one, or the one found for a current-driven electrode
    electrode_potential_V: dict = field(default_factory=dict)
    #: the names of the current-driven electrodes
    driven: tuple = ()
    #: (m, 3) the fractions of each branch's resistance in its first element's part, its contact and its second
    #: element's part (None: one body, halves; several bodies: :func:`branch_parts`)
    parts: np.ndarray | None = field(default=None, repr=False, compare=False)


def _value(name, value, unit, what):
    if isinstance(value, bool) or not isinstance(value, (int, float, np.integer, np.floating)) \
            or not np.isfinite(value):
        raise ValueError(f"electrode {name!r}: {what} must be finite (a number of {unit}), got {value!r}")
    return float(value)


def _check_electrodes(n, potentials, currents):
    """-> owner (n,) electrode index of each element of an element-set electrode (-1: none), the names, the
    value of each electrode (volts for the first ``len(potentials)``, amperes for the current-driven ones) and
    the face branches ``(element (k,), electrode index (k,), geometric factor (k,) [m])``."""
    for arg, what in ((potentials, "potentials"), (currents, "currents")):
        if not isinstance(arg, dict):
            raise ValueError(f"{what} must be a dict {{name: (element indices or boolean mask, "
                             f"{'volts' if what == 'potentials' else 'amperes'})}}, got {type(arg).__name__}")
    if not potentials and not currents:
        raise ValueError("potentials: at least one electrode {name: (element indices, volts)} is needed")
    both = sorted(set(potentials) & set(currents))
    if both:
        raise ValueError(f"electrodes {both} are given both a potential and a current: give each one of them")
    owner = np.full(n, -1)
    names = list(potentials) + list(currents)
    values = np.zeros(len(names))
    face_i, face_k, face_s = [], [], []
    face_of = {}  # face -> the electrode on it: one electrode per face
    for k, name in enumerate(names):
        spec = potentials[name] if k < len(potentials) else currents[name]
        kind = ("potential", "volts") if k < len(potentials) else ("current", "amperes")
        if not (isinstance(spec, (tuple, list)) and len(spec) == 2):
            raise ValueError(f"electrode {name!r} must be an (indices, {kind[1]}) pair, got {spec!r:.80}")
        idx, value = spec
        values[k] = _value(name, value, kind[1], kind[0])
        if isinstance(idx, FaceElectrode):
            if idx.face in face_of:
                raise ValueError(f"electrodes {face_of[idx.face]!r} and {name!r} are both on face {idx.face!r}: a face "
                                 "can carry one electrode only")
            face_of[idx.face] = name
            fi = np.asarray(idx.indices)
            with np.errstate(divide="ignore", invalid="ignore"):
                fs = np.asarray(idx.shape_m, dtype=float)
            if fi.size == 0 or fi.shape != fs.shape or not np.issubdtype(fi.dtype, np.integer) \
                    or fi.min() < 0 or fi.max() >= n:
                raise ValueError(f"electrode {name!r}: face {idx.face!r} does not belong to this graph of {n} "
                                 "elements (build it with face_electrode(graph, face) on the same graph)")
            if not np.all(np.isfinite(fs)) or np.any(fs <= 0):
                raise ValueError(f"electrode {name!r}: face branch factors area / distance must be finite and "
                                 "positive [m]")
            face_i.append(fi.astype(np.int64))
            face_k.append(np.full(fi.size, k))
            face_s.append(fs)
            continue
        idx = np.asarray(idx)
        if idx.dtype == bool:
            if idx.shape != (n,):
                raise ValueError(f"electrode {name!r}: a boolean mask must have shape ({n},), got {idx.shape}")
            idx = np.nonzero(idx)[0]
        if idx.size == 0:
            raise ValueError(f"electrode {name!r} selects no element: check its face name, tolerance or predicate")
        if not np.issubdtype(idx.dtype, np.integer) or idx.min() < 0 or idx.max() >= n:
            raise ValueError(f"electrode {name!r}: indices must be integers in [0, {n})")
        clash = owner[idx] >= 0
        if np.any(clash):
            other = names[owner[idx][clash][0]]
            raise ValueError(f"electrodes {other!r} and {name!r} share {int(clash.sum())} elements: "
                             "an element can belong to one electrode only")
        owner[idx] = k
    def cat(parts, dtype):
        return np.concatenate(parts) if parts else np.zeros(0, dtype=dtype)

    return owner, names, values, (cat(face_i, np.int64), cat(face_k, np.int64), cat(face_s, float))


@dataclass(frozen=True)
class ReducedSystem:
    """The network with its boundary conditions applied: ``Kff x = rhs``.

    The unknowns ``x`` are the potentials of the free elements (``free``) followed by one potential per
    current-driven electrode (``driven``): the elements of such an electrode share its one unknown, and a face
    electrode's face is that unknown's node.
    """

    Kff: sp.csr_matrix  # [S]
    rhs: np.ndarray  # f_f - K_fd u_d, plus each driven electrode's current [A]
    free: np.ndarray  # indices of the free elements
    u: np.ndarray  # (n,) potentials with the imposed values set [V]
    f: np.ndarray  # (n,) injected currents [A]
    c: np.ndarray  # (m,) branch conductances [S]
    pairs: np.ndarray  # (m, 2) the branches
    owner: np.ndarray  # (n,) electrode index or -1
    names: list
    values: np.ndarray  # imposed potential [V] of each potential electrode, current [A] of each driven one
    label: np.ndarray  # connected component of each element
    floating: np.ndarray  # (n,) bool
    face_i: np.ndarray = None  # (k,) element of each face branch (face electrodes)
    face_k: np.ndarray = None  # (k,) its electrode index
    face_c: np.ndarray = None  # (k,) its conductance [S]
    n_potential: int = 0  # electrodes 0 .. n_potential - 1 impose a potential, the others a current
    pos: np.ndarray = None  # (n,) each element's unknown (-1: imposed or floating)
    #: every conductance's two ends as unknowns (``a_p``, ``a_q``, -1: imposed) and the potentials imposed there
    #: (``v_p``, ``v_q``): what :class:`Resolver` re-assembles ``Kff`` and ``rhs`` from for new conductances
    ends: tuple = None
    #: (m, 3) the parts of each branch's resistance: first element's, contact, second element's (None: halves)
    parts: np.ndarray | None = None

    @property
    def driven(self) -> np.ndarray:
        """Indices (into ``names``) of the current-driven electrodes; their unknowns follow the free elements."""
        return np.arange(self.n_potential, len(self.names))

    @cached_property
    def K(self) -> sp.csr_matrix:
        """The full Laplacian (n, n) [S] (built on demand: the solve needs only ``Kff``)."""
        return laplacian(len(self.u), self.pairs, self.c)


def element_resistivity(rho_e, n: int) -> np.ndarray:
    """``rho_e`` [ohm m] checked: a number (0-d array) or one per element ``(n,)``, finite and > 0."""
    if isinstance(rho_e, (bool, str, bytes)):
        raise ValueError(f"rho_e must be a finite positive resistivity in ohm m, got {rho_e!r}")
    try:
        rho = np.asarray(rho_e, dtype=float)
    except (TypeError, ValueError):
        raise ValueError(f"rho_e must be a finite positive resistivity in ohm m (a number or one per element), "
                         f"got {type(rho_e).__name__}") from None
    if rho.shape not in ((), (n,)):
        raise ValueError(f"rho_e must be a number or an array of shape ({n},) (one per element) [ohm m], "
                         f"got shape {rho.shape}")
    if not np.all(np.isfinite(rho)) or np.any(rho <= 0):
        bad = rho if rho.ndim == 0 else rho[~(np.isfinite(rho) & (rho > 0))][0]
        raise ValueError(f"rho_e must be a finite positive resistivity in ohm m, got {float(bad)!r}")
    return rho


def branch_conductances(shape_m, pairs, rho, layout=None) -> np.ndarray:
    """``S_ij / l_ij / rho_ij`` [S]; ``rho`` a number or one per element, a branch taking the mean of its two
    elements' (its two half-cells in series, equal halves).  With a :class:`~dem.bodies.Layout` (several
    bodies), the two parts of a branch are its ``split`` and the rest, in series with its contact
    resistance: ``1 / ((t rho_i + (1 - t) rho_j) / shape + r_c / a_ij)`` (:mod:`dem.bodies`)."""
    if layout is None:
        return shape_m / (rho if rho.ndim == 0 else 0.5 * (rho[pairs[:, 0]] + rho[pairs[:, 1]]))
    t = layout.split
    rho_i, rho_j = (rho, rho) if rho.ndim == 0 else (rho[pairs[:, 0]], rho[pairs[:, 1]])
    return 1.0 / ((t * rho_i + (1.0 - t) * rho_j) / shape_m + layout.joint_ohm)


def branch_parts(shape_m, pairs, rho, layout=None) -> np.ndarray | None:
    """``(m, 3)``: the fractions of each branch's resistance in its first element's part, its contact and its
    second element's part (``None`` for one body: halves; :mod:`dem.bodies`), what the Joule heat of each part
    is shared by (:func:`dem.thermal.joule_sources`)."""
    if layout is None:
        return None
    t = layout.split
    rho_i, rho_j = (rho, rho) if rho.ndim == 0 else (rho[pairs[:, 0]], rho[pairs[:, 1]])
    parts = np.stack([t * rho_i / shape_m, layout.joint_ohm, (1.0 - t) * rho_j / shape_m], axis=1)
    return parts / parts.sum(axis=1, keepdims=True)


def face_conductances(face_s, face_i, rho) -> np.ndarray:
    """The face branches' conductances [S]: geometric factor over their element's resistivity."""
    return face_s / (rho if rho.ndim == 0 else rho[face_i])


@numba.njit(cache=True)
def _root(parent, v):  # pragma: no cover - compiled
    while parent[v] != v:
        parent[v] = parent[parent[v]]  # path halving
        v = parent[v]
    return v


@numba.njit(cache=True)
def _clusters(n_nodes, ei, ej):  # pragma: no cover - compiled
    """Connected components of the graph with edges ``(ei[k], ej[k])`` on ``n_nodes`` nodes: each node's
    label, the components numbered in the order of their lowest node (as ``scipy.sparse.csgraph.
    connected_components`` numbers them).  Union-find, each root its set's lowest node: 4.6x faster than building
    scipy's adjacency matrix and searching it (484 -> 105 ms at a million elements, one after the other)."""
    parent = np.arange(n_nodes)
    for k in range(ei.shape[0]):
        a, b = _root(parent, ei[k]), _root(parent, ej[k])
        if a < b:
            parent[b] = a
        elif b < a:
            parent[a] = b
    label = np.empty(n_nodes, dtype=np.int32)
    count = 0
    for v in range(n_nodes):
        r = _root(parent, v)
        if r == v:
            label[v] = count
            count += 1
        else:
            label[v] = label[r]  # r < v: labelled already
    return label


@numba.njit(cache=True)
def _branch_sums(nu, a_p, a_q, c, v_p, v_q):  # pragma: no cover - compiled
    """One pass over the conductances ``c`` between unknowns ``a_p``, ``a_q`` (-1: an imposed potential,
    ``v_p`` or ``v_q``): the diagonal of ``Kff``, the right-hand side's share of the imposed potentials, and
    the number of branches between two distinct unknowns.  The same bits as the numpy expressions
    ``0 + (bincount(p, c) + bincount(q, c)) + (bincount(p1, c1) + bincount(q1, c1))`` over the branches
    between unknowns and those with one end imposed, and ``bincount(p1, c1 v_q1) + bincount(q1, c1 v_p1)``:
    each sum keeps its terms and their order."""
    both_p = np.zeros(nu)
    both_q = np.zeros(nu)
    one_p = np.zeros(nu)
    one_q = np.zeros(nu)
    src_p = np.zeros(nu)
    src_q = np.zeros(nu)
    n_both = 0
    for k in range(a_p.shape[0]):
        p, q, ck = a_p[k], a_q[k], c[k]
        if p >= 0 and q >= 0:
            if p != q:
                both_p[p] += ck
                both_q[q] += ck
                n_both += 1
        elif p >= 0:
            one_p[p] += ck
            src_p[p] += ck * v_q[k]
        elif q >= 0:
            one_q[q] += ck
            src_q[q] += ck * v_p[k]
    diag = np.zeros(nu)
    src = np.empty(nu)
    for t in range(nu):
        diag[t] += both_p[t] + both_q[t]
        diag[t] += one_p[t] + one_q[t]
        src[t] = src_p[t] + src_q[t]
    return diag, src, n_both


@numba.njit(cache=True)
def _laplacian_csr(nu, a_p, a_q, c, diag, indptr, indices, data):  # pragma: no cover - compiled
    """Fill the CSR arrays (``indptr`` zeroed, ``indices``, ``data``: twice the branches between two distinct
    unknowns, plus ``nu`` entries) of the matrix with ``-c[k]`` at ``(a_p[k], a_q[k])`` and ``(a_q[k],
    a_p[k])`` for every ``k`` with ``a_p[k] >= 0``, ``a_q[k] >= 0`` and ``a_p[k] != a_q[k]`` (the others are
    left out) and ``diag`` on the diagonal, columns sorted; return False if two entries share a place (then
    the caller sums them, as scipy does).  The same matrix as scipy's COO to CSR conversion, without its sort
    of the whole entry list (1.7x faster at a million elements: 480 -> 290 ms)."""
    for k in range(a_p.shape[0]):
        p, q = a_p[k], a_q[k]
        if p >= 0 and q >= 0 and p != q:
            indptr[p + 1] += 1
            indptr[q + 1] += 1
    for i in range(nu):
        indptr[i + 1] += indptr[i] + 1
    fill = indptr[:-1].copy()
    for k in range(a_p.shape[0]):
        p, q = a_p[k], a_q[k]
        if p >= 0 and q >= 0 and p != q:
            indices[fill[p]], data[fill[p]] = q, -c[k]
            fill[p] += 1
            indices[fill[q]], data[fill[q]] = p, -c[k]
            fill[q] += 1
    for i in range(nu):
        indices[fill[i]], data[fill[i]] = i, diag[i]
        fill[i] += 1
    ok = True
    for i in range(nu):  # rows are short (about 13 entries): insertion sort by column
        for t in range(indptr[i] + 1, indptr[i + 1]):
            col, val = indices[t], data[t]
            u = t - 1
            while u >= indptr[i] and indices[u] > col:
                indices[u + 1], data[u + 1] = indices[u], data[u]
                u -= 1
            indices[u + 1], data[u + 1] = col, val
            if u >= indptr[i] and indices[u] == col:
                ok = False
    return ok


def _reduced_matrix(nu, a_p, a_q, c, diag, n_both=None) -> sp.csr_matrix:
    """``Kff`` [S] from the conductances ``c`` between unknowns ``a_p``, ``a_q`` (those with an end at -1, an
    imposed potential, or both ends the same, are left out; ``n_both``: how many are not, if known) and its
    diagonal (see :func:`_laplacian_csr`)."""
    a_p, a_q = np.asarray(a_p), np.asarray(a_q)
    if n_both is None:
        n_both = int(np.count_nonzero((a_p >= 0) & (a_q >= 0) & (a_p != a_q)))
    nnz = 2 * n_both + nu
    it = np.int32 if max(nu, nnz) < 2**31 else np.int64  # scipy's choice
    indptr, indices, data = np.zeros(nu + 1, dtype=it), np.empty(nnz, dtype=it), np.empty(nnz)
    if not _laplacian_csr(nu, a_p, a_q, c, diag, indptr, indices, data):
        # parallel branches between two unknowns (to a driven electrode's elements): scipy sums them
        both = (a_p >= 0) & (a_q >= 0) & (a_p != a_q)
        a_p, a_q, c = a_p[both], a_q[both], c[both]
        rows = np.concatenate([a_p, a_q, np.arange(nu)])
        cols = np.concatenate([a_q, a_p, np.arange(nu)])
        return sp.csr_matrix((np.concatenate([-c, -c, diag]), (rows, cols)), shape=(nu, nu))
    K = sp.csr_matrix((data, indices, indptr), shape=(nu, nu))
    K.has_sorted_indices = True
    K.has_canonical_format = True
    return K


def _scatter(rs, u: np.ndarray, x: np.ndarray) -> None:
    """The solved unknowns ``x`` into the potentials ``u`` (n,): the free elements, then each driven
    electrode's potential onto the elements it holds."""
    u[rs.free] = x[:len(rs.free)]
    held = rs.owner >= rs.n_potential
    u[held] = x[len(rs.free) + rs.owner[held] - rs.n_potential]


def reduce_network(graph, rho_e: float, potentials: dict, injected_A=None, *, currents: dict | None = None,
                   floating: str = "exclude") -> ReducedSystem:
    """Check the inputs and apply the boundary conditions (see :func:`solve_network`).

    ``Kff`` and the right-hand side are assembled directly from the branches (no full matrix, no slicing).
    """
    if floating not in ("exclude", "refuse"):
        raise ValueError(f"floating must be 'exclude' or 'refuse', got {floating!r}")
    n, pairs = graph.n, np.asarray(graph.pairs, dtype=np.int64).reshape(-1, 2)
    rho_i = element_resistivity(rho_e, n)
    shape = np.asarray(graph.shape_m, dtype=float)
    if len(shape) and (not np.all(np.isfinite(shape)) or np.any(shape <= 0)):
        raise ValueError("branch geometric factors S_ij / l_ij must be finite and positive")
    currents = {} if currents is None else currents
    owner, names, values, (face_i, face_k, face_s) = _check_electrodes(n, potentials, currents)
    n_pot, n_el = len(potentials), len(names)
    f = np.zeros(n) if injected_A is None else np.asarray(injected_A, dtype=float).copy()
    if f.shape != (n,) or not np.all(np.isfinite(f)):
        raise ValueError(f"injected_A must be a finite array of shape ({n},)")
    if n_pot == 1 and not currents and not np.any(f):
        raise ValueError(f"potentials: one electrode ({names[0]!r}) and no current source drive nothing (every "
                         "element would sit at its potential, R infinite): give a second electrode at another "
                         "potential, or a current-driven one (currents=) or injected currents (injected_A=)")
    i, j = pairs[:, 0], pairs[:, 1]
    layout = getattr(graph, "layout", None)
    c = branch_conductances(shape, pairs, rho_i, layout)
    # clusters, a driven electrode joining the elements it holds or faces (its node: n + its index)
    held = np.nonzero(owner >= 0)[0]
    ei = np.concatenate([i, held, face_i])
    ej = np.concatenate([j, n + owner[held], n + face_k])
    label_all = _clusters(n + n_el, ei, ej)
    # a cluster is grounded when it holds an element or a face branch of a potential electrode
    grounded = np.zeros(label_all.max() + 1, dtype=bool)
    grounded[label_all[n + np.arange(n_pot)]] = True
    for k in range(n_pot, n_el):
        if not grounded[label_all[n + k]]:
            raise ValueError(f"current electrode {names[k]!r} is not joined to any electrode with an imposed "
                             "potential: the current has nowhere to return (add a grounded electrode, "
                             "potentials={name: (where, 0.0)}, on the same body)")
    label = label_all[:n]
    fixed = (owner >= 0) & (owner < n_pot)
    is_floating = ~grounded[label]
    n_float = int(is_floating.sum())
    if n_float and floating == "refuse":
        raise ValueError(f"{n_float} elements form clusters that touch no electrode (floating); "
                         "use floating='exclude' to leave them out")
    if np.any(f[is_floating] != 0):
        raise ValueError("current is injected into a floating cluster: it has nowhere to go")
    u = np.zeros(n)
    volts = np.where(np.arange(n_el) < n_pot, values, 0.0)
    u[fixed] = volts[owner[fixed]]
    driven_el = owner >= n_pot
    free = np.nonzero(~fixed & ~driven_el & ~is_floating)[0]
    nf, nd = len(free), n_el - n_pot
    nu = nf + nd
    pos = np.full(n, -1, dtype=np.int64)
    pos[free] = np.arange(nf)
    pos[driven_el] = nf + owner[driven_el] - n_pot
    node = np.concatenate([np.full(n_pot, -1), nf + np.arange(nd)])  # each electrode's unknown (-1: imposed)
    face_c = face_conductances(face_s, face_i, rho_i)  # face branches: element to its face
    # every conductance between two unknowns p != q, or from an unknown p to an imposed potential v
    pi, pj = pos[i], pos[j]
    pf, qf = pos[face_i], node[face_k]
    a_p = np.concatenate([pi, pf])
    a_q = np.concatenate([pj, qf])
    a_c = np.concatenate([c, face_c])
    v_p = np.concatenate([u[i], u[face_i]])  # the imposed potential at either end, where it is imposed
    v_q = np.concatenate([u[j], volts[face_k]])
    # the diagonal, and the imposed potentials' share of the right-hand side, in one pass
    diag, src, n_both = _branch_sums(nu, a_p, a_q, a_c, v_p, v_q)
    Kff = _reduced_matrix(nu, a_p, a_q, a_c, diag, n_both)
    rhs = np.zeros(nu)
    rhs += np.bincount(pos[pos >= 0], f[pos >= 0], nu)
    rhs += src
    rhs[nf:] += values[n_pot:]
    return ReducedSystem(Kff, rhs, free, u, f, c, pairs, owner, names, values, label, is_floating, face_i, face_k,
                         face_c, n_pot, pos, (a_p, a_q, v_p, v_q), branch_parts(shape, pairs, rho_i, layout))


def solve_network(graph, rho_e: float, potentials: dict, injected_A=None, *, currents: dict | None = None,
                  method: str = "ac-cg", rtol: float = 1e-10, floating: str = "exclude",
                  reuse: NetworkSolution | None = None) -> NetworkSolution:
    """Solve the resistor network of ``graph`` for resistivity ``rho_e`` [ohm m].

    Parameters
    ----------
    graph : :class:`~dem.graph.TransportGraph`.
    rho_e : electrical resistivity [ohm m], finite and > 0: a number, or one per element ``(n,)`` (a
        temperature-dependent resistivity): a branch takes the mean of its two elements' (its two half-cells in
        series, equal halves), a face branch its element's.
    potentials : ``{name: (indices, boolean mask or FaceElectrode, potential [V])}``, electrodes at an imposed
        potential.
    injected_A : optional ``(n,)`` currents injected at elements [A] (positive into the network).
    currents : ``{name: (indices, boolean mask or FaceElectrode, current [A])}``, current-driven electrodes:
        each an equipotential (its elements, or its face, share one potential) into which the given total
        current flows; the potential is found (``electrode_potential_V``).  Each must be joined to an electrode
        of ``potentials`` (the return path).  One solve, whatever their number.
    method, rtol : linear solver (see :mod:`solvers`).  ``rtol`` bounds the residual; the resistance, from
        the dissipated power, is quadratic in the solver's error (at rtol 1e-6 it is within 1e-10 of a tight
        solve: ``reports/bench/bench.md``).
    floating : ``"exclude"`` (default) or ``"refuse"`` clusters that touch no electrode.
    reuse : an earlier solution of a closely related network (the same elements and electrodes, some
        conductances changed or branches removed: a loading increment, a time step).  Its preconditioner and
        its potentials (as the initial guess) are reused when the method matches and the free elements are
        the same or a subset of its own (elements that came loose); otherwise the network is solved afresh.
        The answer is the same either way, to ``rtol``.
    """
    rs = reduce_network(graph, rho_e, potentials, injected_A, currents=currents, floating=floating)
    u = rs.u.copy()
    result = solver = None
    x = np.zeros(0)
    if rs.Kff.shape[0]:
        x0 = None
        old = None if reuse is None or reuse.solver is None or reuse.solver.method != method else reuse.free
        driven = [rs.names[k] for k in rs.driven]
        if old is not None and len(old) and list(reuse.driven) == driven:
            # where this network's free elements sit among the old ones (fewer if some came loose since)
            keep = np.minimum(np.searchsorted(old, rs.free), len(old) - 1)
            if np.array_equal(old[keep], rs.free) and (not driven or len(keep) == len(old)):
                solver = reuse.solver.updated(rs.Kff, keep=None if len(keep) == len(old) else keep, rtol=rtol)
                x0 = np.concatenate([reuse.potential_V[rs.free],
                                     [reuse.electrode_potential_V[k] for k in driven]])
                x0 = x0 if np.all(np.isfinite(x0)) else None
        if solver is None:
            solver = LinearSolver(rs.Kff, method=method, rtol=rtol)
        result = solver.solve(rs.rhs, x0=x0)
        x = result.x
        _scatter(rs, u, x)
        out = _finish(rs, u.copy(), x[len(rs.free):], result, solver)
        tight = solver.rtol
        while out.kcl_residual > KCL_PER_RTOL * rtol and solver.method != "direct" and tight > RTOL_FLOOR:
            # the residual relative to the right-hand side hides a Kirchhoff imbalance where conductances span
            # many decades (a near-open contact): continue from here at a tighter tolerance
            tight = max(tight * 1e-3, RTOL_FLOOR)
            more = solver.updated(rs.Kff, rtol=tight).solve(rs.rhs, x0=x)
            result = replace(more, iterations=result.iterations + more.iterations,
                             setup_s=result.setup_s, solve_s=result.solve_s + more.solve_s)
            x = result.x
            _scatter(rs, u, x)
            out = _finish(rs, u.copy(), x[len(rs.free):], result, solver)
        return out
    return _finish(rs, u, x[len(rs.free):], result, solver)


class Resolver:
    """One network re-solved for new resistivities (a body whose resistivity follows its temperature): the
    boundary conditions, the clusters and the assembly are worked out once, each re-solve only re-weights them.

    ``Kff`` and ``rhs`` are linear in the branch conductances, so each :meth:`solve` re-assembles them by one
    weighted ``bincount`` over a map made at construction (no sorting, no cluster search), and solves by CG
    preconditioned with the first solve's factorisation (``direct``), approximate Cholesky factor (``ac-cg``) or
    AMG hierarchy (``amg-cg``), from the
    previous potentials: for conductances that moved by a few % between solves that is a handful of iterations.
    When a re-solve needs more than ``refresh_after`` iterations, the preconditioner is rebuilt on the current
    matrix.  ``graph``, ``potentials``, ``currents``, ``floating``: as :func:`solve_network`; ``method``:
    ``"direct"``, ``"ac-cg"``, ``"amg-cg"`` or ``"auto"`` (direct up to 20 000 unknowns, ``ac-cg`` beyond).  The
    answer is
    :func:`solve_network`'s for the same ``rho_e``, to the solver tolerance ``rtol``.
    """

    def __init__(self, graph, potentials: dict, currents: dict | None = None, *, method: str = "auto",
                 rtol: float = 1e-10, floating: str = "exclude", refresh_after: int = 25):
        if method not in ("direct", "ac-cg", "amg-cg", "auto"):
            raise ValueError(f"Resolver: method must be 'direct', 'ac-cg', 'amg-cg' or 'auto', got {method!r}")
        self.graph, self.rtol, self.refresh_after = graph, rtol, refresh_after
        self.rs = reduce_network(graph, 1.0, potentials, currents=currents, floating=floating)
        rs = self.rs
        nu = rs.Kff.shape[0]
        self.method = ("direct" if nu <= DIRECT_MAX_UNKNOWNS else "ac-cg") if method == "auto" else method
        a_p, a_q, v_p, v_q = rs.ends
        both = (a_p >= 0) & (a_q >= 0) & (a_p != a_q)
        one_p = (a_p >= 0) & (a_q < 0)
        one_q = (a_q >= 0) & (a_p < 0)
        b = np.arange(len(a_p))
        rows = np.concatenate([a_p[both], a_q[both], a_p[both], a_q[both], a_p[one_p], a_q[one_q]])
        cols = np.concatenate([a_q[both], a_p[both], a_p[both], a_q[both], a_p[one_p], a_q[one_q]])
        self._sign = np.concatenate([-np.ones(2 * both.sum()), np.ones(2 * both.sum() + one_p.sum() + one_q.sum())])
        self._branch = np.concatenate([b[both], b[both], b[both], b[both], b[one_p], b[one_q]])
        keys, self._slot = np.unique(rows * max(nu, 1) + cols, return_inverse=True)
        self._indptr = np.searchsorted(keys // max(nu, 1), np.arange(nu + 1))
        self._indices = keys % max(nu, 1)
        self._rhs_rows = np.concatenate([a_p[one_p], a_q[one_q]])
        self._rhs_branch = np.concatenate([b[one_p], b[one_q]])
        self._rhs_volts = np.concatenate([v_q[one_p], v_p[one_q]])
        self._base = np.zeros(nu)
        self._base += np.bincount(rs.pos[rs.pos >= 0], rs.f[rs.pos >= 0], nu)
        self._base[len(rs.free):] += rs.values[rs.n_potential:]
        self.shape = np.asarray(graph.shape_m, dtype=float)
        self.layout = getattr(graph, "layout", None)
        self.face_s = rs.face_c.copy()  # at rho = 1: the face branches' geometric factors
        self.solver = None
        self.x = None  # the last solution: the next solve's initial guess

    def assemble(self, rho_e):
        """``(Kff, rhs, c, face_c, parts)`` at the resistivity ``rho_e`` (a number or one per element (n,))."""
        rs = self.rs
        rho = element_resistivity(rho_e, len(rs.u))
        c = branch_conductances(self.shape, rs.pairs, rho, self.layout)
        face_c = face_conductances(self.face_s, rs.face_i, rho)
        a_c = np.concatenate([c, face_c])
        nu = rs.Kff.shape[0]
        data = np.bincount(self._slot, self._sign * a_c[self._branch], len(self._indices))
        K = sp.csr_matrix((data, self._indices, self._indptr), shape=(nu, nu))
        rhs = self._base + np.bincount(self._rhs_rows, a_c[self._rhs_branch] * self._rhs_volts, nu)
        return K, rhs, c, face_c, branch_parts(self.shape, rs.pairs, rho, self.layout)

    def solve(self, rho_e) -> NetworkSolution:
        """The network at ``rho_e`` [ohm m] (a number or one per element)."""
        K, rhs, c, face_c, parts = self.assemble(rho_e)
        rs = replace(self.rs, Kff=K, rhs=rhs, c=c, face_c=face_c, parts=parts)
        u = rs.u.copy()
        result, x = None, np.zeros(0)
        if K.shape[0]:
            if self.solver is None:
                self.solver = LinearSolver(K, method=self.method, rtol=self.rtol)
                result = self.solver.solve(rhs)
            else:
                pcg = self.solver.preconditioned(K)
                result = pcg.solve(rhs, x0=self.x)
                if result.iterations > self.refresh_after:  # the matrix has drifted: anchor on the current one
                    self.solver = None
            x = self.x = result.x
            _scatter(rs, u, x)
        return _finish(rs, u, x[len(rs.free):], result, self.solver)

def _finish(rs: ReducedSystem, u, x_driven, result, solver=None) -> NetworkSolution:
    pairs = rs.pairs
    n = len(u)
    u[rs.floating] = 0.0
    volts = rs.values.copy()  # each electrode's potential: imposed, or solved for
    volts[rs.n_potential:] = x_driven
    du = u[pairs[:, 0]] - u[pairs[:, 1]]
    w = rs.c * du  # from pairs[:, 0] to pairs[:, 1]
    fv = volts[rs.face_k]
    wf = rs.face_c * (fv - u[rs.face_i])  # face branches: from the face into the element
    # K u - f, from the branches (face branches as currents delivered to their elements): > 0 where current
    # leaves a node into the network
    reaction = np.bincount(pairs[:, 0], w, n) - np.bincount(pairs[:, 1], w, n) - rs.f - np.bincount(rs.face_i, wf, n)
    # current delivered by an electrode = reaction summed over its elements, or the current of its face branches
    per_owner = np.bincount(rs.owner + 1, reaction, len(rs.names) + 1)[1:] \
        + np.bincount(rs.face_k, wf, len(rs.names))
    currents = {k: float(per_owner[idx]) for idx, k in enumerate(rs.names)}
    wmax = max(float(np.max(np.abs(w))) if len(w) else 0.0, float(np.max(np.abs(wf))) if len(wf) else 0.0)
    # Kirchhoff at every unknown: the free elements, and each driven electrode (its current in, its branches out)
    balance = np.concatenate([reaction[rs.free], per_owner[rs.n_potential:] - rs.values[rs.n_potential:]])
    kcl = float(np.max(np.abs(balance)) / wmax) if (len(balance) and wmax > 0) else 0.0
    members = [np.concatenate([np.nonzero(rs.owner == k)[0], rs.face_i[rs.face_k == k]]) for k in range(len(rs.names))]
    resistance = _resistance(rs.label, members, rs.names, volts, currents)
    face_power = np.bincount(rs.face_i, wf * (fv - u[rs.face_i]), n)
    if len(rs.names) == 2 and np.isfinite(resistance) and not np.any(rs.f):
        # Thomson: R = dV^2 / P with P = sum c du^2, a sum of positive terms; the electrode current (a
        # reaction, a difference of nearly equal terms next to strong branches) loses digits to cancellation
        dv = float(volts.max() - volts.min())
        resistance = dv * dv / (float(np.sum(w * du)) + float(face_power.sum()))
    u[rs.floating] = np.nan
    return NetworkSolution(u, w, currents, resistance, kcl, int(rs.floating.sum()), rs.floating, result,
                           solver, rs.free, face_power, dict(zip(rs.names, map(float, volts), strict=True)),
                           tuple(rs.names[k] for k in rs.driven), rs.parts)


def _resistance(label, members, names, values, currents) -> float:
    """R between the highest- and lowest-potential electrodes; inf when no cluster joins them."""
    if len(names) < 2:
        return float("inf")
    hi, lo = int(np.argmax(values)), int(np.argmin(values))
    dv = values[hi] - values[lo]
    if dv == 0:
        raise ValueError("all electrodes are at the same potential: no resistance can be measured")
    if not set(label[members[hi]]) & set(label[members[lo]]):
        return float("inf")
    current = currents[names[hi]]
    return float(dv / current) if current > 0 else float("inf")
