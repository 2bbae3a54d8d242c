"""Packing quality report (paper section 2.1, figs. 2 and 4).

Numbers a user checks before trusting a domain: element count, mean radius, packing fraction (overall and in
the core away from the walls), coordination and eccentricity distributions, overlaps, isolated elements and
connected components, and whether every element lies inside its container.

The packing fraction is the fraction of the container covered by the union of the spheres, estimated from
uniform random sample points (so overlaps are not counted twice); its standard error is given.  The core is
the part of the container deeper than ``core_depth`` mean radii from the boundary.
"""

from __future__ import annotations

import numpy as np
from scipy.spatial import cKDTree

from common.checks import number


def _covered_fraction(tree, r, points, k=8):
    kk = min(k, len(r))
    d, idx = tree.query(points, k=kk)
    d, idx = d.reshape(len(points), kk), idx.reshape(len(points), kk)
    covered = np.any(d <= r[idx], axis=1)
    p = float(covered.mean()) if len(points) else float("nan")
    se = float(np.sqrt(p * (1 - p) / len(points))) if len(points) else float("nan")
    return p, se


def quality(domain, container, samples: int = 200_000, core_depth: float = 3.0, seed: int = 0) -> dict:
    """Quality figures of a bonded domain as a JSON-serialisable dict (lengths in m, overlaps in rbar).

    ``samples``: random points of the packing-fraction estimate (>= 1); ``core_depth``: the core's depth below
    the boundary [rbar] (>= 0); ``seed``: of the points' ``np.random.default_rng`` (>= 0)."""
    number(samples, "samples (points of the packing-fraction estimate)", "-", lo=1, integer=True)
    number(core_depth, "core_depth", "rbar", lo=0.0)
    number(seed, "seed", "-", lo=0, integer=True)
    rng = np.random.default_rng(seed)
    x, r = domain.x, domain.r
    rbar = float(r.mean())
    lo, hi = (np.asarray(b, float) for b in container.bounds)
    pts = lo + (hi - lo) * rng.random((samples, 3))
    s = container.sdf(pts)
    inside = s <= 0
    core = s <= -core_depth * rbar
    tree = cKDTree(x)
    phi, phi_se = _covered_fraction(tree, r, pts[inside])
    phi_core, phi_core_se = _covered_fraction(tree, r, pts[core])
    z = domain.neighbour_count()
    e = domain.eccentricity()
    i, j = domain.bonds.T
    delta = (r[i] + r[j] - domain.bond_length()) / rbar
    ov = delta[delta > 0]
    n_comp, labels = domain.components()
    sizes = np.bincount(labels)
    protrusion = container.sdf(x) + r
    return {
        "n_elements": int(domain.n),
        "n_bonds": int(len(domain.bonds)),
        "rbar_m": rbar,
        "r_min_m": float(r.min()),
        "r_max_m": float(r.max()),
        "fraction_nominal": float(np.sum(4 / 3 * np.pi * r**3) / container.volume),
        "fraction": phi,
        "fraction_se": phi_se,
        "fraction_core": phi_core,
        "fraction_core_se": phi_core_se,
        "core_depth_rbar": core_depth,
        "coordination_mean": float(z.mean()),
        "coordination_std": float(z.std()),
        "coordination_min": int(z.min()),
        "coordination_max": int(z.max()),
        "coordination_hist": np.bincount(z).tolist(),
        "eccentricity_below_0.4": float(np.mean(e < 0.4)),
        "eccentricity_above_0.7": float(np.mean(e >= 0.7)),
        "eccentricity_above_1.2": float(np.mean(e >= 1.2)),
        "eccentricity_hist_edges": np.round(np.arange(0, 2.01, 0.1), 2).tolist(),
        "eccentricity_hist": np.histogram(np.minimum(e, 2.0), bins=np.arange(0, 2.01, 0.1))[0].tolist(),
        "overlap_fraction_of_bonds": float(len(ov) / max(len(delta), 1)),
        "overlap_mean_rbar": float(ov.mean()) if len(ov) else 0.0,
        "overlap_p95_rbar": float(np.percentile(ov, 95)) if len(ov) else 0.0,
        "overlap_max_rbar": float(ov.max()) if len(ov) else 0.0,
        "isolated_elements": int(np.sum(z == 0)),
        "components": int(n_comp),
        "largest_component": int(sizes.max()) if len(sizes) else 0,
        "max_protrusion_m": float(protrusion.max()),
        "all_inside": bool(np.all(protrusion <= 1e-12 * rbar)),
    }
