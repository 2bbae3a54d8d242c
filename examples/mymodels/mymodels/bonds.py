"""Two conductance models of one's own, each a function ``model(domain, container) -> dem.TransportGraph``
(the contract: the docstring of ``dem.models``).

``cylinders``  each bond a cylinder of the smaller sphere's radius between the two centres: the branch's
               ``S / l = pi min(r_i, r_j)^2 / |x_i - x_j|`` [m]; each element stands for its sphere over the
               packing fraction of eq. (1), ``4/3 pi r^3 / 0.63`` [m^3].  A plain law, no calibration: it
               reads high in a dense packing (the cylinders of neighbouring bonds overlap).
``paper``      the paper's model itself (``dem-paper``), called through this package: the workbench gives it
               the same numbers as the built-in name.
"""

import numpy as np

import dem
from dem.surfaces import paper_model

#: the random-close-packing fraction of eq. (1)
FRACTION = 0.63


def cylinders(domain, container=None) -> dem.TransportGraph:
    """The bonds of ``domain`` as cylinders of the smaller radius (module docstring)."""
    pairs = np.asarray(domain.bonds, dtype=np.int64).reshape(-1, 2)
    i, j = pairs[:, 0], pairs[:, 1]
    length_m = np.linalg.norm(domain.x[i] - domain.x[j], axis=1)
    shape_m = np.pi * np.minimum(domain.r[i], domain.r[j]) ** 2 / length_m
    volume_m3 = 4.0 / 3.0 * np.pi * domain.r**3 / FRACTION
    return dem.TransportGraph(pairs, shape_m, volume_m3, "my-cylinders")


def paper(domain, container=None) -> dem.TransportGraph:
    """``dem-paper``, through this package."""
    return paper_model(domain, container)
