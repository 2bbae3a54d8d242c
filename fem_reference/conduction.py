"""Steady electrical conduction: ``div(grad V / rho_e) = 0``, potentials on electrodes, insulated elsewhere.

Weak form on the mesh: ``K V = 0`` with ``K_ij = int sigma grad phi_j . grad phi_i dx``, ``sigma = 1 / rho_e``
(P1 or P2 Lagrange; on a ``MeshTet2`` the map is isoparametric, so curved boundaries are followed).  Dirichlet
potentials [V] are imposed on the DOFs of each electrode's facets; all other boundaries are insulated
(natural condition).  Electrodes are given as the DEM engine takes them, ``{name: (where, volts)}``, where
``where`` is a physical surface of the mesh (or a tuple of them).

Currents come from the reaction ``r = K V`` at the electrode DOFs: ``I_e = sum_{i in e} r_i`` is the
current [A] flowing *into* the body through electrode ``e`` (positive at the source).  For a Galerkin
solution this equals the exact discrete power balance ``sum_e V_e I_e = V^T K V`` and converges at twice
the rate of the field (it is an energy), unlike a flux integral of ``grad V``.

Example
-------
>>> from geometry import rod
>>> res = solve_conduction(rod().mesh(0.5e-3, order=2), rho_e=0.73e-6,
...                        potentials={"top": ("top", 1.0), "bottom": ("bottom", 0.0)}, order=2)
>>> res.resistance_ohm, res.electrode_current_A["top"], res.probe([[0, 0, 2.5e-3]])
"""

from __future__ import annotations

import time
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
import scipy.sparse as sp
from skfem import Basis, BilinearForm, ElementTetP1, ElementTetP2
from skfem.helpers import dot, grad

from solvers import LinearSolver, SolveResult

from .mesh import FemMesh, face_mean, line_points, load_mesh, point_values


@BilinearForm
def _laplace(u, v, _):
    return dot(grad(u), grad(v))


def check_property(value, name: str, unit: str) -> float:
    """A material property as a float; raises unless finite and > 0."""
    if isinstance(value, bool) or not isinstance(value, (int, float, np.integer, np.floating)):
        raise ValueError(f"{name} must be a finite number > 0 (in {unit}), got {value!r}")
    v = float(value)
    if not np.isfinite(v) or v <= 0:
        raise ValueError(f"{name} must be finite and > 0 (in {unit}), got {value!r}")
    return v


@dataclass
class ConductionResult:
    """Solution of a conduction problem; all values SI."""

    fem: FemMesh
    basis: Basis
    rho_e: float                          #: electrical resistivity [ohm m]
    potentials: dict[str, float]          #: potential of each electrode [V]: imposed, or found (current-driven)
    potential_V: np.ndarray               #: nodal potential [V]
    electrode_current_A: dict[str, float]  #: current into the body through each electrode [A]
    solve: SolveResult
    timings_s: dict[str, float] = field(default_factory=dict)
    driven: tuple = ()                    #: the current-driven electrodes
    #: conductivity [S/m] at the quadrature points of ``basis`` ``(cells, points)`` where it varies (the state of
    #: a coupled solve, whose ``rho_e`` is then the volume mean of rho_e(T)); None: uniform, ``1 / rho_e``
    sigma_qp: np.ndarray | None = None

    def face_mean(self, face: str | tuple) -> float:
        """Mean potential [V] over a physical surface (or several): ``int V dA / int dA``."""
        return face_mean(self.fem, self.basis, self.potential_V, face)

    @property
    def ndofs(self) -> int:
        return int(self.basis.N)

    @property
    def power_W(self) -> float:
        """Dissipated power ``sum_e V_e I_e`` [W]."""
        return float(sum(self.potentials[e] * i for e, i in self.electrode_current_A.items()))

    @property
    def resistance_ohm(self) -> float:
        """``(V_max - V_min) / I`` [ohm], I the current entering through the electrodes at ``V_max``."""
        return resistance(self.potentials, self.electrode_current_A)

    def probe(self, points) -> np.ndarray:
        """Potential [V] at points ``(k, 3)`` [m] (boundary points included)."""
        return point_values(self.basis, self.potential_V, points)

    def line(self, p0, p1, n: int = 201) -> tuple[np.ndarray, np.ndarray]:
        """Potential along the segment ``p0 -> p1`` [m]: ``(s [m] from p0, V [V])``, ``n`` points."""
        x = line_points(p0, p1, n)
        return np.linalg.norm(x - x[0], axis=1), self.probe(x)


def electrode_faces(potentials: dict, what: str = "potentials") -> dict[str, tuple[tuple[str, ...], float]]:
    """``{name: (face or faces, value)}`` checked -> ``{name: (faces, value)}``; values finite numbers."""
    if not isinstance(potentials, dict) or not potentials:
        raise ValueError(f"{what} must be a non-empty dict {{name: (physical surface name(s), value)}}")
    out = {}
    for name, spec in potentials.items():
        if not (isinstance(spec, (tuple, list)) and len(spec) == 2):
            raise ValueError(f"{what}[{name!r}] must be a (physical surface name(s), value) pair, got {spec!r:.80}")
        where, v = spec
        faces = (where,) if isinstance(where, str) else tuple(where)
        if not faces or not all(isinstance(f, str) for f in faces):
            raise ValueError(f"{what}[{name!r}]: the surface must be a physical surface name or a tuple of "
                             f"them, got {where!r}")
        if isinstance(v, bool) or not isinstance(v, (int, float, np.integer, np.floating)) or not np.isfinite(v):
            raise ValueError(f"{what}[{name!r}]: the value must be a finite number, got {v!r}")
        out[name] = (faces, float(v))
    return out


class Electrodes:
    """The electrode DOFs of a conduction problem and its reduced system, built once for a basis and shared
    by :func:`solve_conduction` and the coupled solve (which re-solves with a conductivity that changes).

    ``spec``: ``{name: (faces, potential [V])}``, ``driven``: ``{name: (faces, current [A])}``, both checked by
    :func:`electrode_faces`.  The unknowns of the reduced system are the free DOFs, then one potential per
    current-driven electrode (``P``: unknowns -> DOFs).
    """

    def __init__(self, fem: FemMesh, basis: Basis, spec: dict, driven: dict):
        self.dofs = {e: basis.get_dofs(np.concatenate([fem.facets(f) for f in faces])).all()
                     for e, (faces, _) in {**spec, **driven}.items()}
        self.imposed = {e: v for e, (_, v) in spec.items()}
        self.driven = {e: i for e, (_, i) in driven.items()}
        self.V_D = np.zeros(basis.N)  # the imposed potentials on their DOFs
        owner = np.full(basis.N, "", dtype=object)
        for e, d in self.dofs.items():
            clash = [o for o in set(owner[d]) - {""}
                     if o in driven or e in driven or self.imposed[o] != self.imposed[e]]
            if clash:
                raise ValueError(f"electrodes {e!r} and {clash[0]!r} touch but have different potentials")
            owner[d] = e
            if e in self.imposed:
                self.V_D[d] = self.imposed[e]
        self.D = np.unique(np.concatenate([self.dofs[e] for e in spec]))
        lumped = np.concatenate([self.dofs[e] for e in driven]) if driven else np.zeros(0, dtype=np.int64)
        free = np.setdiff1d(np.arange(basis.N), np.concatenate([self.D, lumped]))
        self.nf, nd = len(free), len(driven)
        rows = np.concatenate([free, lumped])
        cols = np.concatenate([np.arange(self.nf)]
                              + [np.full(len(self.dofs[e]), self.nf + k) for k, e in enumerate(driven)])
        self.P = sp.csr_matrix((np.ones(len(rows)), (rows, cols)), shape=(basis.N, self.nf + nd))

    def system(self, K) -> tuple[sp.csr_matrix, np.ndarray]:
        """The reduced matrix and right-hand side for the conductance matrix ``K`` (N x N)."""
        rhs = -(self.P.T @ (K[:, self.D] @ self.V_D[self.D]))
        rhs[self.nf:] += list(self.driven.values())
        return (self.P.T @ K @ self.P).tocsr(), rhs

    def solution(self, K, x: np.ndarray) -> tuple[np.ndarray, dict[str, float], dict[str, float]]:
        """``(nodal potential [V], electrode potentials [V], electrode currents [A])`` from the reduced
        solution ``x``; the currents are the reactions ``K V`` summed over each electrode's DOFs."""
        V = self.V_D + self.P @ x
        values = dict(self.imposed)
        values.update({e: float(x[self.nf + k]) for k, e in enumerate(self.driven)})
        r = K @ V
        return V, values, {e: float(r[d].sum()) for e, d in self.dofs.items()}


def resistance(potentials: dict, currents: dict) -> float:
    """``(V_max - V_min) / I`` [ohm] of electrodes at two distinct potentials ``{name: V}`` with their currents
    ``{name: A}`` into the body, I entering through those at ``V_max``."""
    levels = sorted(set(potentials.values()))
    if len(levels) != 2:
        raise ValueError(f"resistance needs exactly two distinct electrode potentials, got {levels}")
    i_in = sum(i for e, i in currents.items() if potentials[e] == levels[1])
    return (levels[1] - levels[0]) / i_in


def drive(potentials: dict, currents: dict | None) -> tuple[dict, dict]:
    """The voltage- and the current-driven electrodes, checked (:func:`electrode_faces`; no electrode in both)."""
    spec = electrode_faces(potentials)
    driven = electrode_faces(currents, "currents") if currents else {}
    both = sorted(set(spec) & set(driven))
    if both:
        raise ValueError(f"electrodes {both} are given both a potential and a current: give each one of them")
    return spec, driven


def solve_conduction(mesh: str | Path | FemMesh, rho_e: float, potentials: dict, order: int = 1,
                     method: str = "auto", rtol: float = 1e-10, currents: dict | None = None) -> ConductionResult:
    """Solve steady conduction with Dirichlet electrodes, and current-driven ones.

    Parameters
    ----------
    mesh
        A MSH file (e.g. from ``geometry.Solid.mesh``) or a loaded :class:`FemMesh` (coordinates in m).
    rho_e
        Electrical resistivity [ohm m], finite and > 0.
    potentials
        ``{electrode name: (physical surface name or tuple of names, potential [V])}``; at least one.
    order
        Lagrange degree, 1 or 2 (use a second-order mesh for curved P2).
    method, rtol
        Linear solver (a :data:`solvers.METHODS` name; ``"auto"``: direct up to 20 000 unknowns, else
        AMG-CG) and its relative tolerance.
    currents
        ``{electrode name: (physical surface name(s), current [A])}``: perfect electrodes driven by a total
        current into the body.  The DOFs of each such surface share one unknown potential (the surface is an
        equipotential, as a DEM current electrode is), found in the same single solve; the result's
        ``potentials`` holds it.  At least one electrode of ``potentials`` is needed as the return path.
    """
    t0 = time.perf_counter()
    fem = mesh if isinstance(mesh, FemMesh) else load_mesh(mesh)
    rho_e = check_property(rho_e, "rho_e (electrical resistivity)", "ohm m")
    if order not in (1, 2):
        raise ValueError(f"order must be 1 or 2, got {order!r}")
    spec, driven = drive(potentials, currents)
    t1 = time.perf_counter()
    basis = Basis(fem.mesh, ElementTetP2() if order == 2 else ElementTetP1())
    K = ((1.0 / rho_e) * _laplace.assemble(basis)).tocsr()
    t2 = time.perf_counter()

    electrodes = Electrodes(fem, basis, spec, driven)
    Kr, rhs = electrodes.system(K)
    solver = LinearSolver(Kr, method=method, rtol=rtol)
    result = solver.solve(rhs)
    t3 = time.perf_counter()

    V, values, currents = electrodes.solution(K, result.x)
    timings = {"load": t1 - t0, "assemble": t2 - t1, "solve": t3 - t2}
    return ConductionResult(fem, basis, rho_e, values, V, currents, result, timings, tuple(driven))
