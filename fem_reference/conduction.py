"""Steady electrical conduction: ``div(sigma grad V) = 0``, potentials on electrodes, insulated elsewhere.

Weak form on the mesh: ``K V = 0`` with ``K_ij = int sigma grad phi_j . grad phi_i dx`` (P1 or P2
Lagrange; on a ``MeshTet2`` the map is isoparametric, so curved boundaries are followed).  Dirichlet
potentials [V] are imposed on the DOFs of each electrode's facets; all other boundaries are insulated
(natural condition).

Currents come from the reaction ``r = K V`` at the electrode DOFs: ``I_e = sum_{i in e} r_i`` is the
current [A] flowing *into* the body through electrode ``e`` (positive at the source).  For a Galerkin
solution this equals the exact discrete power balance ``sum_e V_e I_e = V^T K V`` and converges at twice
the rate of the field (it is an energy), unlike a flux integral of ``grad V``.

Example
-------
>>> from cases.geometry import rod
>>> res = solve_conduction(rod().mesh(0.5e-3, order=2), sigma=1 / 0.73e-6,
...                        potentials={"top": 1.0, "bottom": 0.0}, order=2)
>>> res.resistance_ohm, res.currents_A["top"], res.probe([[0, 0, 2.5e-3]])
"""

from __future__ import annotations

import time
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
from skfem import Basis, BilinearForm, ElementTetP1, ElementTetP2
from skfem.helpers import dot, grad

from .linsolve import LinearSolver, SolveInfo
from .mesh import FemMesh, line_points, load_mesh, point_values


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
    sigma: float                          #: electrical conductivity [S/m]
    potentials: dict[str, float]          #: imposed electrode potentials [V]
    V: np.ndarray                         #: nodal potential [V]
    currents_A: dict[str, float]          #: current into the body through each electrode [A]
    info: SolveInfo
    timings_s: dict[str, float] = field(default_factory=dict)

    @property
    def ndofs(self) -> int:
        return int(self.basis.N)

    @property
    def power_W(self) -> float:
        """Dissipated power ``sum_e V_e I_e`` [W]."""
        return float(sum(self.potentials[e] * i for e, i in self.currents_A.items()))

    @property
    def resistance_ohm(self) -> float:
        """``(V_max - V_min) / I`` [ohm], I the current entering through the electrodes at ``V_max``."""
        levels = sorted(set(self.potentials.values()))
        if len(levels) != 2:
            raise ValueError(f"resistance needs exactly two distinct electrode potentials, got {levels}")
        i_in = sum(i for e, i in self.currents_A.items() if self.potentials[e] == levels[1])
        return (levels[1] - levels[0]) / i_in

    def probe(self, points) -> np.ndarray:
        """Potential [V] at points ``(k, 3)`` [m] (boundary points included)."""
        return point_values(self.basis, self.V, points)

    def line(self, p0, p1, n: int = 201) -> tuple[np.ndarray, np.ndarray]:
        """Potential along the segment ``p0 -> p1`` [m]: ``(s [m] from p0, V [V])``, ``n`` points."""
        x = line_points(p0, p1, n)
        return np.linalg.norm(x - x[0], axis=1), self.probe(x)


def solve_conduction(mesh: str | Path | FemMesh, sigma: float, potentials: dict[str, float],
                     order: int = 1, method: str = "auto", rtol: float = 1e-10) -> ConductionResult:
    """Solve steady conduction with Dirichlet electrodes.

    Parameters
    ----------
    mesh
        A MSH file from ``cases.geometry`` or a loaded :class:`FemMesh` (coordinates in m).
    sigma
        Electrical conductivity [S/m] (``1 / rho_e``), finite and > 0.
    potentials
        Physical surface name -> potential [V]; at least one electrode.
    order
        Lagrange degree, 1 or 2 (use a second-order mesh for curved P2).
    method, rtol
        Linear solver (``"auto"``, ``"direct"``, ``"amg"``) and CG relative tolerance.
    """
    t0 = time.perf_counter()
    fem = mesh if isinstance(mesh, FemMesh) else load_mesh(mesh)
    sigma = check_property(sigma, "sigma", "S/m")
    if order not in (1, 2):
        raise ValueError(f"order must be 1 or 2, got {order!r}")
    if not potentials:
        raise ValueError("potentials must name at least one electrode (physical surface -> volts)")
    if not isinstance(potentials, dict):
        raise ValueError("potentials must be a dict {physical surface name: volts}")
    for e, v in potentials.items():
        if isinstance(v, bool) or not isinstance(v, (int, float, np.integer, np.floating)) or not np.isfinite(v):
            raise ValueError(f"potential of electrode {e!r} must be finite, got {v!r}")
    t1 = time.perf_counter()
    basis = Basis(fem.mesh, ElementTetP2() if order == 2 else ElementTetP1())
    K = (sigma * _laplace.assemble(basis)).tocsr()
    t2 = time.perf_counter()

    electrode_dofs = {e: basis.get_dofs(fem.facets(e)).all() for e in potentials}
    V = np.zeros(basis.N)
    owner = np.full(basis.N, "", dtype=object)
    for e, d in electrode_dofs.items():
        clash = [o for o in set(owner[d]) - {""} if potentials[o] != potentials[e]]
        if clash:
            raise ValueError(f"electrodes {e!r} and {clash[0]!r} touch but have different potentials")
        owner[d], V[d] = e, potentials[e]
    D = np.unique(np.concatenate(list(electrode_dofs.values())))
    free = np.setdiff1d(np.arange(basis.N), D)
    solver = LinearSolver(K[free][:, free], method=method, rtol=rtol)
    V[free], info = solver.solve(-(K[free][:, D] @ V[D]))
    t3 = time.perf_counter()

    r = K @ V
    currents = {e: float(r[d].sum()) for e, d in electrode_dofs.items()}
    timings = {"load": t1 - t0, "assemble": t2 - t1, "solve": t3 - t2}
    return ConductionResult(fem, basis, sigma, dict(potentials), V, currents, info, timings)
