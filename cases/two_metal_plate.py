"""Two metals meeting along a curved interface: a steel plate with a copper insert, the field against the FEM.

The plate of ``geometry.two_metal_plate``: 22 x 22 x 5 mm of AISI 304L with a copper insert of radius 5 mm
through its thickness at the centre (the two meet along a cylinder, a perfect joint), 10 mV on the face x = 0
("left"), 0 V on x = 22 mm ("right"); electrical only.  Copper conducts 42 times better than the steel: the
current crowds into the insert, which is nearly an equipotential, and the field bends round it.

Each model's bodies (:mod:`dem.bodies`): an element belongs to the body its centre lies in; a branch between
them is its two parts in series, ``t rho_i + (1 - t) rho_j`` over its geometric factor, ``t`` the share of its
length on ``i``'s side (bisection on the cylinder).  The cells that straddle the interface carry their
centre's material: the scheme is first order there (the two-bar case, whose interface is a plane across a
prism, is exact).  The FEM (curved P2) meshes the two bodies conformally (``occ.fragment``), each with its
conductivity.

Compared: R, the potential at the insert's centre, beside it and at its edge, and the whole field (the DEM
element values against the finest FEM field at the element centres).
"""

from __future__ import annotations

from materials import COPPER, STEEL_304L, Bodies
from workbench.scene import BuiltinSolid, Electrode, FemPlan, Measure, Scene, Sweep

CASE = Scene(
    name="two-metal-plate", title="A steel plate with a copper insert: two metals along a curved interface",
    description=__doc__, solid=BuiltinSolid("two-metal-plate"),
    material=Bodies({"insert": COPPER, "plate": STEEL_304L}),
    electrodes={"left": Electrode("left", potential_V=0.01), "right": Electrode("right", potential_V=0.0)},
    measure=Measure(points={"centre": (11e-3, 11e-3, 2.5e-3), "beside": (11e-3, 3e-3, 2.5e-3),
                            "edge": (16e-3, 11e-3, 2.5e-3)}),
    sweep=Sweep(sizes=(2000, 5000, 10000), seeds=(1, 2, 3), models=("dem-paper", "dem-laguerre")),
    fem=FemPlan(orders=(2,), h_m={2: (2e-3, 1.4e-3, 1e-3)}))
