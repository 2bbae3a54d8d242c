"""The transport graph: what a conductance model hands to the electrical and thermal solves.

A graph holds the pairs of elements that exchange current and heat, the geometric factor ``S_ij / l_ij`` [m]
of each pair (electrical conductance ``S_ij / (rho_e l_ij)`` [S], thermal conductance ``lam S_ij / l_ij``
[W/K]) and the volume each element stands for (``V_i / f_vi`` [m^3]; heat capacity ``rho_c c V_i / f_vi``,
eq. 13).  For the paper's model the pairs are the contacts (:mod:`dem.surfaces`); for the tessellation model
they are the cells sharing a facet (:mod:`dem.laguerre`); for a cracked domain, what survives.  Electrical and
thermal solves take any such graph.
"""

from __future__ import annotations

from dataclasses import dataclass, replace

import numpy as np


@dataclass(frozen=True)
class TransportGraph:
    """Pairs that exchange current and heat, with their geometry.

    pairs : (m, 2) int64, ``i < j``.
    shape_m : (m,) ``S_ij / l_ij`` [m]; conductance = ``shape_m / rho_e`` [S], ``lambda * shape_m`` [W/K].
    volume_m3 : (n,) volume each element stands for, ``V_i / f_vi`` [m^3] (heat capacity / (rho_c c)).
    model : name of the model that built it.
    layout : for a packing of several bodies, which body each element lies in and what each pair crosses
        (:class:`dem.bodies.Layout`: the series law of two materials, the contacts); ``None``: one body.
    faces : ``{face name: (elements (k,), area_m2 (k,), distance_m (k,))}`` for a model that knows the area of
        each named face of the solid in each cell (``dem-laguerre``); ``None``: a model that does not.
    """

    pairs: np.ndarray
    shape_m: np.ndarray
    volume_m3: np.ndarray
    model: str
    layout: object = None
    faces: dict | None = None

    @property
    def n(self) -> int:
        return len(self.volume_m3)

    def without(self, broken) -> TransportGraph:
        """The graph with the pairs flagged in the boolean mask ``broken`` removed."""
        keep = ~np.asarray(broken, dtype=bool)
        return replace(self, pairs=self.pairs[keep], shape_m=self.shape_m[keep],
                       layout=None if self.layout is None else self.layout.select(keep))

    def after_breakage(self, alive) -> TransportGraph:
        """The graph once the domain's bonds flagged ``False`` in ``alive`` (one flag per bond) have broken.

        In a contact model each pair is a bond, so a broken bond removes its pair.  Models whose pairs are not
        the bonds override this with their own rule of what a crack cuts.
        """
        alive = np.asarray(alive, dtype=bool)
        if alive.shape != (len(self.pairs),):
            raise ValueError(f"alive must hold one flag per pair ({len(self.pairs)}), got shape {alive.shape}")
        return self.without(~alive)
