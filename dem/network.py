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

Checked before solving (clear errors, never a NaN): an electrode that selects no element, an element in two
electrodes, non-finite or non-positive resistivity or conductances.  A cluster of elements that touches no
electrode is *floating*: its potential is undefined, so it is excluded from the solve, reported
(``n_floating``), its potentials set to NaN and its branch currents to 0.  With ``floating="refuse"`` it is an
error instead.  If no cluster joins two electrodes at different potentials (a specimen cut in two), no current
flows: the equivalent resistance is ``inf``, exactly.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from functools import cached_property

import numpy as np
import scipy.sparse as sp
from scipy.sparse.csgraph import connected_components

from solvers import LinearSolver, SolveResult

from .electrodes import FaceElectrode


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


def _check_electrodes(n, potentials):
    """-> owner (n,) electrode index of each element held at its electrode's potential (-1: none), the names,
    and the face branches ``(element (k,), electrode index (k,), geometric factor (k,) [m])``."""
    if not isinstance(potentials, dict):
        raise ValueError("potentials must be a dict {name: (element indices or boolean mask, volts)}, got "
                         f"{type(potentials).__name__}")
    if not potentials:
        raise ValueError("potentials: at least one electrode {name: (element indices, volts)} is needed")
    owner = np.full(n, -1)
    names = list(potentials)
    face_i, face_k, face_s = [], [], []
    face_of = {}  # face -> the electrode on it: one electrode per face
    for k, name in enumerate(names):
        spec = potentials[name]
        if not (isinstance(spec, (tuple, list)) and len(spec) == 2):
            raise ValueError(f"electrode {name!r} must be an (indices, volts) pair, got {spec!r:.80}")
        idx, value = spec
        if isinstance(value, bool) or not isinstance(value, (int, float, np.integer, np.floating)):
            raise ValueError(f"electrode {name!r}: potential must be finite (a number of volts), got {value!r}")
        if not np.isfinite(value):
            raise ValueError(f"electrode {name!r}: potential must be finite, got {value!r} V")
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

    return owner, names, (cat(face_i, np.int64), cat(face_k, np.int64), cat(face_s, float))


@dataclass(frozen=True)
class ReducedSystem:
    """The network with its boundary conditions applied: ``Kff u_f = rhs`` on the free elements."""

    Kff: sp.csr_matrix  # free block [S]
    rhs: np.ndarray  # f_f - K_fd u_d [A]
    free: np.ndarray  # indices of the free elements
    u: np.ndarray  # (n,) potentials with the imposed values set [V]
    f: np.ndarray  # (n,) injected currents [A]
    c: np.ndarray  # (m,) branch conductances [S]
    pairs: np.ndarray  # (m, 2) the branches
    owner: np.ndarray  # (n,) electrode index or -1
    names: list
    values: np.ndarray  # potential of each electrode [V]
    label: np.ndarray  # connected component of each element
    floating: np.ndarray  # (n,) bool
    face_i: np.ndarray = None  # (k,) element of each face branch (face electrodes)
    face_k: np.ndarray = None  # (k,) its electrode index
    face_c: np.ndarray = None  # (k,) its conductance [S]

    @cached_property
    def K(self) -> sp.csr_matrix:
        """The full Laplacian (n, n) [S] (built on demand: the solve needs only ``Kff``)."""
        return laplacian(len(self.u), self.pairs, self.c)


def reduce_network(graph, rho_e: float, potentials: dict, injected_A=None, *,
                   floating: str = "exclude") -> ReducedSystem:
    """Check the inputs and apply the boundary conditions (see :func:`solve_network`).

    ``Kff`` and the right-hand side are assembled directly from the branches (no full matrix, no slicing).
    """
    if not (isinstance(rho_e, (int, float, np.floating)) and np.isfinite(rho_e) and rho_e > 0):
        raise ValueError(f"rho_e must be a finite positive resistivity in ohm m, got {rho_e!r}")
    if floating not in ("exclude", "refuse"):
        raise ValueError(f"floating must be 'exclude' or 'refuse', got {floating!r}")
    n, pairs = graph.n, np.asarray(graph.pairs, dtype=np.int64).reshape(-1, 2)
    shape = np.asarray(graph.shape_m, dtype=float)
    if len(shape) and (not np.all(np.isfinite(shape)) or np.any(shape <= 0)):
        raise ValueError("branch geometric factors S_ij / l_ij must be finite and positive")
    owner, names, (face_i, face_k, face_s) = _check_electrodes(n, potentials)
    f = np.zeros(n) if injected_A is None else np.asarray(injected_A, dtype=float).copy()
    if f.shape != (n,) or not np.all(np.isfinite(f)):
        raise ValueError(f"injected_A must be a finite array of shape ({n},)")
    c = shape / rho_e
    i, j = pairs[:, 0], pairs[:, 1]
    adj = sp.csr_matrix((np.ones(len(pairs), dtype=np.int8), (i, j)), shape=(n, n))
    _, label = connected_components(adj, directed=False)
    fixed = owner >= 0
    touching = np.zeros(label.max() + 1, dtype=bool)
    touching[label[fixed]] = True
    touching[label[face_i]] = True
    is_floating = ~touching[label]
    n_float = int(is_floating.sum())
    if n_float and floating == "refuse":
        raise ValueError(f"{n_float} elements form clusters that touch no electrode (floating); "
                         "use floating='exclude' to leave them out")
    if np.any(f[is_floating] != 0):
        raise ValueError("current is injected into a floating cluster: it has nowhere to go")
    u = np.zeros(n)
    values = np.array([potentials[k][1] for k in names], dtype=float)
    u[fixed] = values[owner[fixed]]
    free = np.nonzero(~fixed & ~is_floating)[0]
    nf = len(free)
    pos = np.full(n, -1, dtype=np.int64)
    pos[free] = np.arange(nf)
    pi, pj = pos[i], pos[j]
    both = (pi >= 0) & (pj >= 0)
    face_c = face_s / rho_e  # face branches: element to its face's potential
    diag = (np.bincount(i, c, n) + np.bincount(j, c, n) + np.bincount(face_i, face_c, n))[free]
    cb = c[both]
    rows = np.concatenate([pi[both], pj[both], np.arange(nf)])
    cols = np.concatenate([pj[both], pi[both], np.arange(nf)])
    Kff = sp.csr_matrix((np.concatenate([-cb, -cb, diag]), (rows, cols)), shape=(nf, nf))
    # f_f - K_fd u_d: a branch from a free element to an imposed one adds c u_d to the free element
    rhs = f[free].copy()
    a = (pi >= 0) & fixed[j]
    rhs += np.bincount(pi[a], c[a] * u[j[a]], nf)
    a = (pj >= 0) & fixed[i]
    rhs += np.bincount(pj[a], c[a] * u[i[a]], nf)
    # face branches: a diagonal term (above) and a source at free elements
    pf = pos[face_i]
    a = pf >= 0
    rhs += np.bincount(pf[a], face_c[a] * values[face_k[a]], nf)
    return ReducedSystem(Kff, rhs, free, u, f, c, pairs, owner, names, values, label, is_floating, face_i, face_k,
                         face_c)


def solve_network(graph, rho_e: float, potentials: dict, injected_A=None, *, method: str = "amg-cg",
                  rtol: float = 1e-10, floating: str = "exclude",
                  reuse: NetworkSolution | None = None) -> NetworkSolution:
    """Solve the resistor network of ``graph`` for resistivity ``rho_e`` [ohm m].

    Parameters
    ----------
    graph : :class:`~dem.graph.TransportGraph`.
    rho_e : electrical resistivity [ohm m], finite and > 0.
    potentials : ``{name: (indices or boolean mask, potential [V])}``.
    injected_A : optional ``(n,)`` currents injected at elements [A] (positive into the network).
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
    rs = reduce_network(graph, rho_e, potentials, injected_A, floating=floating)
    u = rs.u.copy()
    result = solver = None
    if len(rs.free):
        x0 = None
        old = None if reuse is None or reuse.solver is None or reuse.solver.method != method else reuse.free
        if old is not None and len(old):
            # where this network's free elements sit among the old ones (fewer if some came loose since)
            keep = np.minimum(np.searchsorted(old, rs.free), len(old) - 1)
            if np.array_equal(old[keep], rs.free):
                solver = reuse.solver.updated(rs.Kff, keep=None if len(keep) == len(old) else keep, rtol=rtol)
                x0 = reuse.potential_V[rs.free]
                x0 = x0 if np.all(np.isfinite(x0)) else None
        if solver is None:
            solver = LinearSolver(rs.Kff, method=method, rtol=rtol)
        result = solver.solve(rs.rhs, x0=x0)
        u[rs.free] = result.x
    return _finish(rs, u, result, solver)


def _finish(rs: ReducedSystem, u, result, solver=None) -> NetworkSolution:
    pairs = rs.pairs
    n = len(u)
    u[rs.floating] = 0.0
    du = u[pairs[:, 0]] - u[pairs[:, 1]]
    w = rs.c * du  # from pairs[:, 0] to pairs[:, 1]
    fv = rs.values[rs.face_k]
    wf = rs.face_c * (fv - u[rs.face_i])  # face branches: from the face into the element
    # K u - f, from the branches (face branches as currents delivered to their elements): > 0 where current
    # leaves a node into the network
    reaction = np.bincount(pairs[:, 0], w, n) - np.bincount(pairs[:, 1], w, n) - rs.f - np.bincount(rs.face_i, wf, n)
    # current delivered by an electrode = reaction summed over its elements, or the current of its face branches
    per_owner = np.bincount(rs.owner + 1, reaction, len(rs.names) + 1)[1:] \
        + np.bincount(rs.face_k, wf, len(rs.names))
    currents = {k: float(per_owner[idx]) for idx, k in enumerate(rs.names)}
    wmax = max(float(np.max(np.abs(w))) if len(w) else 0.0, float(np.max(np.abs(wf))) if len(wf) else 0.0)
    kcl = float(np.max(np.abs(reaction[rs.free])) / wmax) if (len(rs.free) and wmax > 0) else 0.0
    members = [np.concatenate([np.nonzero(rs.owner == k)[0], rs.face_i[rs.face_k == k]]) for k in range(len(rs.names))]
    resistance = _resistance(rs.label, members, rs.names, rs.values, currents)
    face_power = np.bincount(rs.face_i, wf * (fv - u[rs.face_i]), n)
    if len(rs.names) == 2 and np.isfinite(resistance) and not np.any(rs.f):
        # Thomson: R = dV^2 / P with P = sum c du^2, a sum of positive terms; the electrode current (a
        # reaction, a difference of nearly equal terms next to strong branches) loses digits to cancellation
        dv = float(rs.values.max() - rs.values.min())
        resistance = dv * dv / (float(np.sum(w * du)) + float(face_power.sum()))
    u[rs.floating] = np.nan
    return NetworkSolution(u, w, currents, resistance, kcl, int(rs.floating.sum()), rs.floating, result,
                           solver, rs.free, face_power)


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
