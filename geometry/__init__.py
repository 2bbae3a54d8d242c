"""Solids, defined once: the gmsh OpenCASCADE model that the FEM meshes and the container that the DEM packs.

gmsh is imported in this package only.  ``geometry`` sits below ``cases`` and beside the two engines: it uses
``dem.containers`` (the DEM's primitives and triangulated surfaces) and writes mesh files that
``fem_reference`` reads, importing neither engine's solvers.

>>> from geometry import rod
>>> solid = rod()
>>> container = solid.container()        # dem.Cylinder: no CAD kernel needed
>>> path = solid.mesh(0.5e-3, order=2)   # curved 10-node tetrahedra, physical surfaces "top", "bottom", "side"
"""

from .joints import contact_bars, two_metal_plate
from .meshing import surface_triangulation
from .paper import MM, coax, notch, plate, rod
from .parts import bus_bar, ring, ring_resistance
from .select import SHAPES, Select, Shape, from_shapes
from .solid import Solid, from_occ, from_step, write_step

#: the built-in solids by name
SOLIDS = {"rod": rod, "plate": plate, "notch": notch, "coax": coax, "bus-bar": bus_bar, "ring": ring,
          "contact-bars": contact_bars, "two-metal-plate": two_metal_plate}

__all__ = ["MM", "SHAPES", "SOLIDS", "Select", "Shape", "Solid", "bus_bar", "coax", "contact_bars", "from_occ",
           "from_shapes", "from_step", "notch", "plate", "ring", "ring_resistance", "rod", "surface_triangulation",
           "two_metal_plate", "write_step"]
