r"""The paper's solids (Hubert et al. 2016, sections 3.1-3.3) and a coaxial check, as :class:`Solid`\s.

Figures 8 and 10 of the paper give no dimensions: the ones chosen here match the volumes quoted in its
text.  :func:`rod`, :func:`plate`, :func:`notch`; :func:`coax` is a FEM check with an analytic resistance.
Lengths in metres (``MM`` = one millimetre).
"""

from __future__ import annotations

import numpy as np

from dem.containers import Box, Cylinder

from .solid import Solid

MM = 1e-3  #: one millimetre [m]


def _hole(base, axis, radius: float, length: float, name: str) -> Cylinder:
    """A cylindrical cutter whose side is the face ``name`` and whose ends are outside the solid."""
    return Cylinder(base, axis, radius, length, rename={"side": name, "bottom": f"{name}_cut_bottom",
                                                         "top": f"{name}_cut_top"})


def _box_cutter(lo, hi, prefix: str) -> Box:
    names = ("xmin", "xmax", "ymin", "ymax", "zmin", "zmax")
    return Box(lo, hi, rename={f: f"{prefix}_{f}" for f in names})


def rod(radius: float = 1 * MM, length: float = 5 * MM) -> Solid:
    """Paper section 3.1 rod: cylinder r = 1 mm, l = 5 mm along z from z = 0 (volume 15.708 mm^3).

    Faces "bottom" (z = 0), "top" (z = l), "side".  Probe "centre" = (0, 0, l/2).
    """
    c = Cylinder([0, 0, 0], [0, 0, 1], radius, length)
    return Solid("rod", base=c, faces=dict.fromkeys(("bottom", "top", "side")),
                 probes={"centre": [0, 0, length / 2]})


def plate() -> Solid:
    """Paper section 3.2 plate: 22 mm (x) x 22 mm (y) x 5 mm (z) with a 6 mm hole at (11, 11) mm.

    Volume 22*22*5 - pi 3^2 5 = 2278.6 mm^3 (paper: ~2260).  Faces "ground" (the edge face y = 0, 0 V)
    and "source" (the hole's cylindrical surface, 1 V); the others are free.  Probes "P1" = (11, 4, 2.5) mm,
    halfway between ground and source; "P2" = (0, 22, 2.5) mm, the top-left corner (on the boundary).
    """
    box = Box([0, 0, 0], [22 * MM, 22 * MM, 5 * MM], rename={"ymin": "ground"})
    hole = _hole([11 * MM, 11 * MM, -1 * MM], [0, 0, 1], 3 * MM, 7 * MM, "source")
    return Solid("plate", base=box, cutters=(hole,), faces=dict.fromkeys(("ground", "source")),
                 probes={"P1": np.array([11, 4, 2.5]) * MM, "P2": np.array([0, 22, 2.5]) * MM})


def notch() -> Solid:
    """Paper section 3.3 notched bar: 7 x 1 x 1 mm (x, y, z) from the origin, two symmetric notches.

    The notches are cut into the faces y = 0 and y = 1 mm at mid-length, 0.5 mm long in x
    (3.25 <= x <= 3.75 mm) and 0.25 mm deep in y, through the thickness: the notch section is
    0.5 mm (y) x 1 mm (z).  Volume 7 - 2 * 0.5 * 0.25 = 6.75 mm^3 (paper: ~7).  Faces "left" (x = 0, 0 V)
    and "right" (x = 7 mm, 1 V).  Probe "notch" = (3.5, 0.5, 0.5) mm; profiles run along x through
    (., 0.5, 0.5) mm.  Re-entrant edges (interior angle 270 deg, field singular as r^(-1/3)): the 4 notch
    floor edges parallel to z at x = 3.25 / 3.75 mm, y = 0.25 / 0.75 mm.  The 4 mouth edges (y = 0, 1 mm)
    are convex (90 deg) and carry no singularity.
    """
    bar = Box([0, 0, 0], [7 * MM, 1 * MM, 1 * MM], rename={"xmin": "left", "xmax": "right"})
    lower = _box_cutter(np.array([3.25, -0.25, -0.5]) * MM, np.array([3.75, 0.25, 1.5]) * MM, "notch_lo")
    upper = _box_cutter(np.array([3.25, 0.75, -0.5]) * MM, np.array([3.75, 1.25, 1.5]) * MM, "notch_hi")
    edges = tuple((np.array([x, y, 0.0]) * MM, np.array([x, y, 1.0]) * MM)
                  for x in (3.25, 3.75) for y in (0.25, 0.75))
    return Solid("notch", base=bar, cutters=(lower, upper), faces=dict.fromkeys(("left", "right")),
                 probes={"notch": np.array([3.5, 0.5, 0.5]) * MM}, reentrant_edges=edges)


def coax(r1: float = 1 * MM, r2: float = 2 * MM, length: float = 1 * MM) -> Solid:
    """Coaxial shell r1 = 1 mm < r < r2 = 2 mm, l = 1 mm along z (FEM check, R = rho ln(r2/r1)/(2 pi l)).

    Faces "inner" (r = r1) and "outer" (r = r2); the ends are free.  Probe "mid" = ((r1+r2)/2, 0, l/2).
    """
    outer = Cylinder([0, 0, 0], [0, 0, 1], r2, length, rename={"side": "outer"})
    inner = _hole([0, 0, -length], [0, 0, 1], r1, 3 * length, "inner")
    return Solid("coax", base=outer, cutters=(inner,), faces=dict.fromkeys(("inner", "outer")),
                 probes={"mid": [(r1 + r2) / 2, 0, length / 2]})
