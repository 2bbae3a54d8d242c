"""Solids beyond the paper's primitives, as a user's CAD parts reach the workbench.

- :func:`bus_bar`: a U-shaped bus bar, built in OpenCASCADE, **written to a STEP file and read back** (planar
  faces, two re-entrant inner edges): the route of a user's part from CAD;
- :func:`ring`: a quarter of a torus, whose curved surface the DEM sees triangulated; its field is known in
  closed form.

Lengths in metres.
"""

from __future__ import annotations

import tempfile
from pathlib import Path

import numpy as np

from .paper import MM
from .solid import Solid, from_occ, from_step, write_step

#: the bus bar: legs and base of square section SIDE, legs LEG long (outer), inner gap GAP (x)
SIDE, LEG, GAP = 2 * MM, 8 * MM, 6 * MM
#: the ring: circular section of radius A about a centre line of radius R0 (z axis), a quarter turn
A, R0 = 1 * MM, 3 * MM


def _bus_bar_builder():
    import gmsh

    occ = gmsh.model.occ
    width = 2 * SIDE + GAP
    base = occ.addBox(0, 0, 0, width, SIDE, SIDE)
    leg_a = occ.addBox(0, 0, 0, SIDE, LEG, SIDE)
    leg_b = occ.addBox(SIDE + GAP, 0, 0, SIDE, LEG, SIDE)
    occ.fuse([(3, base)], [(3, leg_a), (3, leg_b)])


def bus_bar(folder: str | Path | None = None) -> Solid:
    """A U-shaped bus bar of square section 2 x 2 mm: a 10 mm base along x and two 8 mm legs along y (outer
    lengths), the legs 6 mm apart (volume 2 x 2 x (10 + 2 x 6) = 88 mm^3).

    Built in OpenCASCADE, written to ``<folder>/bus-bar.step`` (default: the system's temporary folder) and
    read back with :func:`~geometry.solid.from_step`, as a user's part would arrive.  Faces: "leg_a" (y = 8 mm,
    0 <= x <= 2 mm) and "leg_b" (y = 8 mm, 8 <= x <= 10 mm), the ends of the legs; the rest is free.
    Re-entrant edges (270 deg, field singular as r^(-1/3)): the two inner corners, x = 2 and 8 mm, y = 2 mm,
    along z.  Probe "base" = (5, 1, 1) mm, the middle of the base.
    """
    folder = Path(folder) if folder is not None else Path(tempfile.gettempdir()) / "demfem_step"
    path = write_step(_bus_bar_builder, folder / "bus-bar.step", "bus-bar")
    width = 2 * SIDE + GAP
    faces = {"leg_a": lambda p: abs(p[1] - LEG) < 1e-9 and p[0] < SIDE + 1e-9,
             "leg_b": lambda p: abs(p[1] - LEG) < 1e-9 and p[0] > SIDE + GAP - 1e-9}
    edges = tuple((np.array([x, SIDE, 0.0]), np.array([x, SIDE, SIDE])) for x in (SIDE, SIDE + GAP))
    solid = from_step(path, faces=faces, probes={"base": [width / 2, SIDE / 2, SIDE / 2]}, reentrant_edges=edges)
    solid.name = "bus-bar"
    return solid


def _ring_builder():
    import gmsh

    gmsh.model.occ.addTorus(0, 0, 0, R0, A, angle=np.pi / 2)


def ring() -> Solid:
    """A quarter of a torus about the z axis: circular section of radius a = 1 mm centred on the circle of radius
    R0 = 3 mm in the plane z = 0, from phi = 0 (the plane y = 0) to phi = pi / 2 (the plane x = 0); volume
    pi^2 R0 a^2 / 2 = 14.80 mm^3.

    Faces "end_a" (y = 0) and "end_b" (x = 0), planes through the axis; the torus surface is free.  With a
    potential V0 between the ends the field is exactly ``V0 phi / (pi / 2)`` (:func:`ring_resistance`).
    Probe "middle" = the centre of the section at phi = pi / 4.
    """
    faces = {"end_a": lambda p: abs(p[1]) < 1e-9, "end_b": lambda p: abs(p[0]) < 1e-9}
    c = R0 / np.sqrt(2.0)
    return from_occ("ring", _ring_builder, faces=faces, probes={"middle": [c, c, 0.0]})


def ring_resistance(rho_e: float) -> float:
    """The ring's resistance between its end faces [ohm]: the field ``V0 phi / (pi/2)`` carries the current
    density ``sigma V0 / ((pi/2) rho)`` at distance rho from the axis, so
    ``I = sigma V0 / (pi/2) * integral of dA / rho over the section = sigma V0 / (pi/2) * 2 pi (R0 - sqrt(R0^2 - a^2))``
    and ``R = rho_e (pi / 2) / (2 pi (R0 - sqrt(R0^2 - a^2)))``."""
    return rho_e * (np.pi / 2) / (2 * np.pi * (R0 - np.sqrt(R0**2 - A**2)))
