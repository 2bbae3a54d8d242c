"""The packing generator (the paper's "Cooker", section 2.1).

Fills a container with spherical elements at the random-close-packing density.

Radii are uniform in ``rbar [1 - d/2, 1 + d/2]`` (the paper: dispersion ``d = 0.25``); when the element count
``N`` is given, ``rbar = (0.63 V / (4/3 pi N))^(1/3)`` (eq. 1), otherwise ``N = round(0.63 V / (4/3 pi rbar^3))``.

Algorithm (a quench of soft spheres, O'Hern et al. 2003):

1. centres drawn uniformly where the whole sphere fits (``sdf(x) <= -r``), with ``np.random.default_rng(seed)``;
2. the overlap energy ``E = 1/2 sum_pairs delta_ij^2 + 1/2 sum_i max(0, sdf(x_i) + r_i)^2`` (pair overlaps
   ``delta_ij = r_i + r_j - |x_i - x_j|`` and wall penetrations) is minimised by FIRE (Bitzek et al. 2006) on a
   Verlet neighbour list (a cell grid, rebuilt when an element has moved half the skin; elements are kept
   sorted by cell so that neighbours are close in memory);
3. it stops at mechanical equilibrium (largest residual force below ``ftol`` rbar), once the energy has
   settled (it fell by less than ``etol`` over 50 iterations), or at ``max_iter``;
4. every element is projected back inside the container, so that all spheres lie inside exactly.

The wall forces ask the container's signed distance for the elements near its surface only (those that can
reach it before the next Verlet rebuild), and its exact gradient (``sdf_gradient``; central differences for
a container without one: six more distance queries, 40 % of a 50 000-element rod's packing time before the
primitives had theirs) for those that touch it; a container with a wall list (``near``: a triangulated surface)
gives them their candidate triangles at each rebuild instead, so that a CAD solid packs at the speed of a
primitive (``make bench``).

Speed, with every packing the same to the last bit (the quench is chaotic: any change of a sum's order would
grow to per-cent differences in the positions): the Verlet list is each element's partners as int32 rows,
built in one pass from a counting sort of the cells; the pair forces are summed without a branch on the
overlap; above :data:`~dem.packing.team.TEAM_MIN_ELEMENTS` elements per thread both run on numba's threads,
each thread summing a contiguous share of the elements in the sequential pass's order
(:func:`dem.packing.pairs._pair_scatter`) while the calling thread asks the walls, the cut between the shares
following the load (:class:`dem.packing.team.Team`); the primitives' distances are compiled
(:mod:`dem.containers`); a rebuild writes into arrays allocated once (:class:`dem.packing.verlet.Arrays`); the
FIRE step reads the displacement since the rebuild in its own pass, so that the sums need not read the
positions.  In ``make bench`` a 200 000-element rod packs in 34 s (63 s two stops before)
and a million in 154 s (439 s), the same packings.

The target density (0.63 by eq. 1, 0.64 with the 25 % dispersion's <r^3>) sits at jamming, so the final state
keeps small residual overlaps: they are returned in the statistics, never hidden.
All lengths are worked in units of ``rbar`` internally, SI [m] outside: the container is rescaled once, its
lengths rounded to 2^-20 rbar, so that a packing is the same at every scale (see
:func:`dem.packing.frame.in_rbar_units`).

Modules: :mod:`~dem.packing.sizes` (eq. 1, the radii, the first centres), :mod:`~dem.packing.quench` (the
driver :func:`pack`), :mod:`~dem.packing.verlet` (cell grid and Verlet list), :mod:`~dem.packing.pairs` (the
pair forces), :mod:`~dem.packing.fire` (FIRE's step and an iteration's forces), :mod:`~dem.packing.team` (the
threads), :mod:`~dem.packing.frame` (the container in rbar units, the final projection).
"""

from .quench import NUMBERING_CELL, PackingStats, QuenchOptions, pack
from .sizes import RCP_FRACTION, mean_radius

__all__ = ["NUMBERING_CELL", "PackingStats", "QuenchOptions", "RCP_FRACTION", "mean_radius", "pack"]
