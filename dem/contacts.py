"""Contact detection: which elements are bonded.

Rule: elements i and j are in contact (and bonded) when their centre distance is at most the sum of their
radii enlarged by a relative gap tolerance,

    |x_i - x_j| <= (1 + gap) (r_i + r_j).

A packing quenched at jamming has overlapping pairs (delta > 0) and near-touching pairs separated by small
gaps; ``gap`` decides how many of the latter count.  The default is ``gap = 0``: bonded when touching or
overlapping, the plain DEM definition, which gives the paper's mean coordination (fig. 2: 6.7) with a few
rattlers (elements with no contact, left floating by the network).  A looser rule adds contacts; the
paper's model is sensitive to it (more contacts, smaller alpha(n), higher resistance): ``make rod`` measures
R at gap 0, 0.01 and 0.02 (``reports/rod/report.md``, "What the error is made of").  ``python -m cases pack
--gap`` changes it.
"""

from __future__ import annotations

import numpy as np
from scipy.spatial import cKDTree

from common.checks import number

DEFAULT_GAP = 0.0


def detect_contacts(x, r, gap: float = DEFAULT_GAP) -> np.ndarray:
    """Bonds ``(m, 2)`` int64, ``i < j``, sorted, for ``|x_i - x_j| <= (1 + gap)(r_i + r_j)``."""
    x = np.asarray(x, dtype=float)
    r = np.asarray(r, dtype=float)
    gap = number(gap, "gap (relative contact tolerance)", "-", lo=0.0, hi=1.0, open_hi=True)
    if len(x) < 2:
        return np.zeros((0, 2), dtype=np.int64)
    cutoff = 2.0 * (1.0 + gap) * r.max()
    pairs = cKDTree(x).query_pairs(cutoff, output_type="ndarray").astype(np.int64)
    if len(pairs) == 0:
        return np.zeros((0, 2), dtype=np.int64)
    i, j = pairs[:, 0], pairs[:, 1]
    keep = np.linalg.norm(x[i] - x[j], axis=1) <= (1.0 + gap) * (r[i] + r[j])
    pairs = np.sort(pairs[keep], axis=1)
    order = np.lexsort((pairs[:, 1], pairs[:, 0]))
    return pairs[order]
