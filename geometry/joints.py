"""Solids of two bodies, each to get its own material: where current crosses from one part into another.

- :func:`contact_bars`: two round bars pressed end to end (the ``contact`` case: copper against steel, a
  contact resistance on the joint); its resistance and temperature are known in closed form;
- :func:`two_metal_plate`: a plate with a round insert of another metal, the two meeting along a cylinder
  (the ``two-metal-plate`` case: a curved interface, the field against the FEM).

Both are constructive (primitives of :mod:`dem.containers`): the DEM container is the whole solid, each body
the solid inside a primitive (``Solid(bodies=...)``), the FEM mesh conformal on the interface.  Lengths in
metres.
"""

from __future__ import annotations

import numpy as np

from dem.containers import Box, Cylinder

from .paper import MM
from .solid import Solid

#: the bars: radius, length of the first bar (z from 0), total length
BAR_RADIUS, BAR_1, BAR_LENGTH = 2.5 * MM, 10 * MM, 20 * MM
#: the plate: side, thickness, the insert's radius and centre (x, y)
PLATE_SIDE, PLATE_THICKNESS, INSERT_RADIUS = 22 * MM, 5 * MM, 5 * MM


def contact_bars(radius: float = BAR_RADIUS, first: float = BAR_1, length: float = BAR_LENGTH,
                 names: tuple = ("copper", "steel")) -> Solid:
    """Two bars of radius 2.5 mm along z: ``names[0]`` for 0 <= z <= 10 mm, ``names[1]`` for 10 < z <= 20 mm
    (volume pi r^2 l = 392.7 mm^3); their interface is the disc z = 10 mm (area 19.635 mm^2).

    Faces "bottom" (z = 0), "top" (z = l), "side".  Probes "interface" (0, 0, 10 mm), "first" and "second"
    (mid-length of each bar, on the axis).
    """
    bar = Cylinder([0, 0, 0], [0, 0, 1], radius, length)
    cutter = Cylinder([0, 0, -length], [0, 0, 1], 2 * radius, length + first)  # the first bar: z <= first
    return Solid("contact-bars", base=bar, faces=dict.fromkeys(("bottom", "top", "side")),
                 probes={"interface": [0, 0, first], "first": [0, 0, first / 2],
                         "second": [0, 0, (first + length) / 2]},
                 bodies={names[0]: cutter, names[1]: None})


def two_metal_plate(names: tuple = ("insert", "plate")) -> Solid:
    """A 22 x 22 x 5 mm plate (x, y, z) with a round insert of radius 5 mm through its thickness at its
    centre (11, 11) mm: body ``names[0]`` the insert, ``names[1]`` the rest.

    Faces "left" (x = 0) and "right" (x = 22 mm), the electrodes; the others free.  Probes "centre" (11, 11,
    2.5) mm, in the insert; "beside" (11, 3, 2.5) mm, in the plate beside it; "edge" (11 + 5, 11, 2.5) mm, on
    the interface where the current enters the insert.
    """
    box = Box([0, 0, 0], [PLATE_SIDE, PLATE_SIDE, PLATE_THICKNESS], rename={"xmin": "left", "xmax": "right"})
    c = PLATE_SIDE / 2
    insert = Cylinder([c, c, -PLATE_THICKNESS], [0, 0, 1], INSERT_RADIUS, 3 * PLATE_THICKNESS)
    mid = PLATE_THICKNESS / 2
    return Solid("two-metal-plate", base=box, faces=dict.fromkeys(("left", "right")),
                 probes={"centre": np.array([c, c, mid]), "beside": np.array([c, 3 * MM, mid]),
                         "edge": np.array([c + INSERT_RADIUS, c, mid])},
                 bodies={names[0]: insert, names[1]: None})
