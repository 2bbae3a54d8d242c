"""The DEM domain: arrays, not objects per element.

``x (n, 3)`` centres [m], ``r (n,)`` radii [m], ``bonds (m, 2)`` int64 pairs ``i < j`` (the contact graph),
``meta`` a JSON-serialisable dict (seed, packing statistics, ...).  Derived per-element quantities (neighbour
count, eccentricity) are functions of these arrays.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
import scipy.sparse as sp
from scipy.sparse.csgraph import connected_components

from . import io
from .contacts import DEFAULT_GAP, detect_contacts


@dataclass
class Domain:
    x: np.ndarray
    r: np.ndarray
    bonds: np.ndarray | None = None
    meta: dict = field(default_factory=dict)

    def __post_init__(self):
        for name in ("x", "r"):
            try:
                setattr(self, name, np.ascontiguousarray(getattr(self, name), dtype=float))
            except (TypeError, ValueError):
                raise ValueError(f"{name} must be a numeric array ({'(n, 3) centres' if name == 'x' else '(n,) radii'}"
                                 f" [m]), got {type(getattr(self, name)).__name__}") from None
        if self.x.ndim != 2 or self.x.shape[1] != 3:
            raise ValueError(f"x must have shape (n, 3), got {self.x.shape}")
        if self.r.shape != (len(self.x),):
            raise ValueError(f"r must have shape ({len(self.x)},), got {self.r.shape}")
        if not np.all(np.isfinite(self.x)):
            raise ValueError("x (element centres) contains NaN or inf")
        if not np.all(np.isfinite(self.r)) or np.any(self.r <= 0):
            raise ValueError("r (radii) must be finite and positive [m]")
        if self.bonds is not None:
            b = np.asarray(self.bonds)
            if b.size == 0:
                b = np.zeros((0, 2), dtype=np.int64)
            if b.ndim != 2 or b.shape[1] != 2 or not np.issubdtype(b.dtype, np.integer):
                raise ValueError(f"bonds must be an integer array of shape (m, 2), got {b.shape} {b.dtype}")
            if len(b) and (b.min() < 0 or b.max() >= self.n or np.any(b[:, 0] == b[:, 1])):
                raise ValueError("bonds must join two different elements with indices in [0, n)")
            self.bonds = b.astype(np.int64)

    @property
    def n(self) -> int:
        return len(self.x)

    @property
    def rbar(self) -> float:
        return float(self.r.mean())

    def with_contacts(self, gap: float = DEFAULT_GAP) -> Domain:
        """A copy bonded by the contact rule of :mod:`dem.contacts`."""
        meta = dict(self.meta, contact_gap=float(gap))
        return Domain(self.x, self.r, detect_contacts(self.x, self.r, gap), meta)

    def _need_bonds(self) -> np.ndarray:
        if self.bonds is None:
            raise ValueError("the domain has no bonds yet: call with_contacts() first")
        return self.bonds

    def neighbour_count(self) -> np.ndarray:
        b = self._need_bonds()
        return np.bincount(b.ravel(), minlength=self.n)

    def eccentricity(self) -> np.ndarray:
        """Eq. (2): ``|x_i - mean_j x_j| / r_i`` over bonded neighbours (0 for an element with none)."""
        b = self._need_bonds()
        n_i = self.neighbour_count()
        s = np.zeros_like(self.x)
        for k in range(3):
            s[:, k] = np.bincount(b[:, 0], self.x[b[:, 1], k], self.n) + np.bincount(b[:, 1], self.x[b[:, 0], k],
                                                                                     self.n)
        has = n_i > 0
        e = np.zeros(self.n)
        e[has] = np.linalg.norm(self.x[has] - s[has] / n_i[has, None], axis=1) / self.r[has]
        return e

    def bond_length(self) -> np.ndarray:
        b = self._need_bonds()
        return np.linalg.norm(self.x[b[:, 1]] - self.x[b[:, 0]], axis=1)

    def components(self) -> tuple[int, np.ndarray]:
        """Connected components of the bond graph: ``(count, label per element)``."""
        b = self._need_bonds()
        g = sp.coo_matrix((np.ones(len(b)), (b[:, 0], b[:, 1])), shape=(self.n, self.n))
        return connected_components(g, directed=False)

    # -- files ---------------------------------------------------------------------------------------------
    def save(self, path) -> None:
        arrays = {"x": self.x, "r": self.r}
        if self.bonds is not None:
            arrays["bonds"] = self.bonds
        io.save_arrays(path, self.meta, **arrays)

    @classmethod
    def load(cls, path) -> Domain:
        meta, a = io.load_arrays(path)
        missing = {"x", "r"} - set(a)
        if missing:
            raise ValueError(f"{str(path)!r} lacks arrays {sorted(missing)}: not a demfem domain file")
        return cls(a["x"], a["r"], a.get("bonds"), meta)

    def export_vtp(self, path, point_data: dict | None = None, bonds_path=None, bond_data: dict | None = None):
        """Elements to ``path`` (vertices, ``radius`` and ``point_data``); bonds to ``bonds_path`` if given."""
        data = {"radius": self.r}
        if self.bonds is not None:
            data["neighbours"] = self.neighbour_count().astype(np.int32)
        data.update(point_data or {})
        io.write_vtp(path, self.x, point_data=data)
        if bonds_path is not None:
            io.write_vtp(bonds_path, self.x, lines=self._need_bonds(), point_data=point_data,
                         cell_data=bond_data)
