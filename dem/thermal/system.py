"""The network heat equation ``C dT/dt = -G T + q``: heat capacities (eq. 13), conductances (eq. 16), held
elements.

Heat capacity (eq. 13) ``C_i = rho_c c V_i / f_vi`` [J/K] (``rho_c c graph.volume_m3``); conduction (eq. 16)
through each pair ``g_ij = lam S_ij / l_ij`` [W/K] (``lam graph.shape_m``), assembled as the graph Laplacian
``G``.  Fixed-temperature elements (Dirichlet) are held at their value, and the heat they absorb is counted as
leaving through them; every other boundary is adiabatic.  Without conduction ``G`` is all zero.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import scipy.sparse as sp

from materials import Material, as_material

from ..checks import flag, float_array, positive
from ..network import laplacian


def heat_capacity(graph, material: Material) -> np.ndarray:
    """Eq. 13: ``C_i = rho_c c V_i / f_vi`` [J/K] = ``rho_c c graph.volume_m3``."""
    material = as_material(material, "heat_capacity").require("rho_c", "c", by="the heat capacity (eq. 13)")
    v = np.asarray(graph.volume_m3, dtype=float)
    if not np.all(np.isfinite(v)) or np.any(v <= 0):
        raise ValueError("element volumes V_i / f_vi must be finite and positive [m^3]")
    return material.rho_c * material.c * v


def conductance_matrix(graph, lam: float) -> sp.csr_matrix:
    """Eq. 16: the Laplacian ``G`` [W/K] of the pair conductances ``lam S_ij / l_ij``, ``lam`` [W/(m K)]."""
    lam = positive("lam (thermal conductivity)", lam, "W/(m K)")
    s = np.asarray(graph.shape_m, dtype=float)
    if len(s) and (not np.all(np.isfinite(s)) or np.any(s <= 0)):
        raise ValueError("branch geometric factors S_ij / l_ij must be finite and positive [m]")
    return laplacian(graph.n, graph.pairs, lam * s)


@dataclass(frozen=True)
class ThermalSystem:
    """``C dT/dt = -G T + q`` with Dirichlet elements: everything a time integrator needs.

    C : (n,) heat capacities [J/K].  G : (n, n) conductance Laplacian [W/K] (all zero without conduction).
    q : (n,) heat sources [W].  fixed : (k,) indices held at ``fixed_K`` (k,) [K].
    """

    C: np.ndarray
    G: sp.csr_matrix
    q: np.ndarray
    fixed: np.ndarray
    fixed_K: np.ndarray
    conduction: bool

    @property
    def n(self) -> int:
        return len(self.C)

    @property
    def free(self) -> np.ndarray:
        """(n,) bool: the elements whose temperature is solved for."""
        mask = np.ones(self.n, dtype=bool)
        mask[self.fixed] = False
        return mask

    def reduced(self):
        """``(free indices, G_ff, C_f)``: the system on the free elements."""
        fi = np.nonzero(self.free)[0]
        return fi, self.G[fi][:, fi].tocsr(), self.C[fi]


def fixed_sets(n: int, fixed) -> tuple[np.ndarray, np.ndarray]:
    """``{name: (indices or boolean mask, temperature [K])}`` -> (indices, temperatures [K]), checked."""
    if not fixed:
        return np.zeros(0, dtype=np.int64), np.zeros(0)
    if not isinstance(fixed, dict):
        raise ValueError("fixed must be a dict {name: (element indices or boolean mask, temperature in K)}")
    owner = np.full(n, -1)
    idx_all, t_all = [], []
    for k, (name, spec) in enumerate(fixed.items()):
        try:
            idx, value = spec
        except (TypeError, ValueError):
            raise ValueError(f"fixed[{name!r}] must be (indices, temperature in K)") from None
        idx = np.asarray(idx)
        if idx.dtype == bool:
            if idx.shape != (n,):
                raise ValueError(f"fixed[{name!r}]: a boolean mask must have shape ({n},)")
            idx = np.nonzero(idx)[0]
        idx = idx.reshape(-1)
        if idx.size == 0:
            raise ValueError(f"fixed[{name!r}] selects no element")
        if not np.issubdtype(idx.dtype, np.integer) or idx.min() < 0 or idx.max() >= n:
            raise ValueError(f"fixed[{name!r}]: indices must be integers in [0, {n})")
        if isinstance(value, bool) or not isinstance(value, (int, float, np.integer, np.floating)) \
                or not np.isfinite(value):
            raise ValueError(f"fixed[{name!r}]: temperature must be finite [K], got {value!r}")
        if np.any(owner[idx] >= 0) or len(np.unique(idx)) != len(idx):
            raise ValueError(f"fixed[{name!r}] repeats an element or shares one with another set")
        owner[idx] = k
        idx_all.append(idx.astype(np.int64))
        t_all.append(np.full(idx.size, float(value)))
    return np.concatenate(idx_all), np.concatenate(t_all)


def thermal_system(graph, material: Material, q_W, *, fixed=None, conduction: bool = True) -> ThermalSystem:
    """Assemble ``C``, ``G`` (eqs. 13, 16) and check the sources ``q_W`` (n,) [W] and the ``fixed`` sets
    ``{name: (indices or mask, temperature [K])}``."""
    material = as_material(material, "thermal_system")
    conduction = flag(conduction, "conduction")
    q = float_array(q_W, "heat sources q_W")
    if q.shape != (graph.n,) or not np.all(np.isfinite(q)):
        raise ValueError(f"heat sources must be a finite array of shape ({graph.n},) [W]")
    C = heat_capacity(graph, material)
    if conduction:
        material.require("lam", by="heat conduction (eq. 16)")
    G = conductance_matrix(graph, material.lam) if conduction else sp.csr_matrix((graph.n, graph.n))
    idx, temps = fixed_sets(graph.n, fixed)
    return ThermalSystem(C, G, q.copy(), idx, temps, bool(conduction))
