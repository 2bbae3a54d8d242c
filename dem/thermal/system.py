"""The network heat equation ``C dT/dt = -G T + q``: heat capacities (eq. 13), conductances (eq. 16), held
elements and held faces.

Heat capacity (eq. 13) ``C_i = rho_c c V_i / f_vi`` [J/K] (``rho_c c graph.volume_m3``); conduction (eq. 16)
through each pair ``g_ij = lam S_ij / l_ij`` [W/K] (``lam graph.shape_m``), assembled as the graph Laplacian
``G``.  A boundary is held at a temperature one of two ways:

- *held elements* (Dirichlet; the paper's rule, for any model): the elements touching a face are held at its
  temperature, and the heat they absorb is counted as leaving through them;
- *a held face* (a :class:`~dem.electrodes.FaceElectrode`, for models that know their cells' face areas): the
  elements stay free and each is joined to the face's temperature by a boundary branch ``lam a_i / h_i``, the
  two-point flux between the cell centre and the face, as for a face electrode.  These branches add
  ``lam a_i / h_i`` to the diagonal of ``G`` and ``lam a_i / h_i T_face`` to the right-hand side
  (:meth:`ThermalSystem.rate`); the heat through them is counted as leaving through the face.

Every other boundary is adiabatic.  Without conduction ``G`` is all zero, and a held face (a conduction
boundary) is refused.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
import scipy.sparse as sp

from materials import Material, as_material

from ..checks import flag, float_array, positive
from ..electrodes import FaceElectrode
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

    C : (n,) heat capacities [J/K].  G : (n, n) conductance matrix [W/K]: the Laplacian of the pairs plus the
    held faces' boundary branches on its diagonal (all zero without conduction).  q : (n,) heat sources [W].
    fixed : (k,) indices held at ``fixed_K`` (k,) [K].  face_i (b,), face_g (b,) [W/K], face_K (b,) [K]: the
    boundary branches of held faces, element, conductance and the face's temperature.
    """

    C: np.ndarray
    G: sp.csr_matrix
    q: np.ndarray
    fixed: np.ndarray
    fixed_K: np.ndarray
    conduction: bool
    face_i: np.ndarray = field(default_factory=lambda: np.zeros(0, dtype=np.int64))
    face_g: np.ndarray = field(default_factory=lambda: np.zeros(0))
    face_K: np.ndarray = field(default_factory=lambda: np.zeros(0))

    def rate(self, T: np.ndarray) -> np.ndarray:
        """``C dT/dt`` at the temperatures ``T`` (n,) [K]: ``q - G T`` plus the held faces' pull
        ``g_b T_face`` [W]."""
        return self.q - self.G @ T + np.bincount(self.face_i, self.face_g * self.face_K, self.n)

    def face_heat_W(self, T: np.ndarray) -> float:
        """Heat leaving through the held faces at the temperatures ``T`` (n,) [K]: ``sum g_b (T_i - T_face)``."""
        return float(np.sum(self.face_g * (T[self.face_i] - self.face_K)))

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
    """``{name: (indices or boolean mask, temperature [K])}`` -> (indices, temperatures [K]), checked.

    Held faces (a :class:`~dem.electrodes.FaceElectrode` in place of the indices) are left to
    :func:`held_faces`."""
    if not fixed:
        return np.zeros(0, dtype=np.int64), np.zeros(0)
    if not isinstance(fixed, dict):
        raise ValueError("fixed must be a dict {name: (element indices, boolean mask or FaceElectrode, "
                         "temperature in K)}")
    owner = np.full(n, -1)
    idx_all, t_all = [np.zeros(0, dtype=np.int64)], [np.zeros(0)]
    for k, (name, spec) in enumerate(fixed.items()):
        idx, value = _held(name, spec)
        if isinstance(idx, FaceElectrode):
            continue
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
        if np.any(owner[idx] >= 0) or len(np.unique(idx)) != len(idx):
            raise ValueError(f"fixed[{name!r}] repeats an element or shares one with another set")
        owner[idx] = k
        idx_all.append(idx.astype(np.int64))
        t_all.append(np.full(idx.size, float(value)))
    return np.concatenate(idx_all), np.concatenate(t_all)


def _held(name, spec):
    try:
        idx, value = spec
    except (TypeError, ValueError):
        raise ValueError(f"fixed[{name!r}] must be (indices, boolean mask or FaceElectrode, temperature in K)") \
            from None
    if isinstance(value, bool) or not isinstance(value, (int, float, np.integer, np.floating)) \
            or not np.isfinite(value) or value < 0:
        raise ValueError(f"fixed[{name!r}]: temperature must be finite and absolute (>= 0 K), got {value!r}")
    return idx, float(value)


def held_faces(n: int, fixed, lam: float | None) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """The boundary branches of the held faces in ``fixed``: ``(element (b,), conductance lam a_i / h_i (b,)
    [W/K], face temperature (b,) [K])``; ``lam`` [W/(m K)] (``None``: no conduction, and a held face is
    refused)."""
    out_i, out_g, out_t = [np.zeros(0, dtype=np.int64)], [np.zeros(0)], [np.zeros(0)]
    faces = {}
    for name, spec in (fixed or {}).items():
        face, value = _held(name, spec)
        if not isinstance(face, FaceElectrode):
            continue
        if lam is None:
            raise ValueError(f"fixed[{name!r}]: a held face exchanges heat by conduction; with conduction=False "
                             "give held elements (e.g. dem.on_face) or none")
        if face.face in faces:
            raise ValueError(f"fixed[{faces[face.face]!r}] and fixed[{name!r}] both hold face {face.face!r}")
        faces[face.face] = name
        idx = np.asarray(face.indices)
        if idx.size == 0 or not np.issubdtype(idx.dtype, np.integer) or idx.min() < 0 or idx.max() >= n:
            raise ValueError(f"fixed[{name!r}]: face {face.face!r} does not belong to this graph of {n} elements")
        g = lam * np.asarray(face.shape_m, dtype=float)
        if g.shape != idx.shape or not np.all(np.isfinite(g)) or np.any(g <= 0):
            raise ValueError(f"fixed[{name!r}]: face branch factors area / distance must be finite and positive [m]")
        out_i.append(idx.astype(np.int64))
        out_g.append(g)
        out_t.append(np.full(idx.size, value))
    return np.concatenate(out_i), np.concatenate(out_g), np.concatenate(out_t)


def thermal_system(graph, material: Material, q_W, *, fixed=None, conduction: bool = True) -> ThermalSystem:
    """Assemble ``C``, ``G`` (eqs. 13, 16) and check the sources ``q_W`` (n,) [W] and the ``fixed`` sets
    ``{name: (indices, boolean mask or FaceElectrode, temperature [K])}`` (held elements, or held faces:
    ``dem.face_electrode(graph, face)``)."""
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
    fi, fg, ft = held_faces(graph.n, fixed, material.lam if conduction else None)
    if len(fi):
        G = (G + sp.csr_matrix((fg, (fi, fi)), shape=G.shape)).tocsr()
    return ThermalSystem(C, G, q.copy(), idx, temps, bool(conduction), fi, fg, ft)
