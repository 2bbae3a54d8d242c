"""FEM reference solver (scikit-fem): steady conduction and transient Joule heating on a tetrahedral mesh.

It takes a mesh file with physical surfaces (electrodes, held faces) and numbers (a resistivity, a
:class:`materials.Material`); it never sees a case or a solid object, and it solves through the shared
:mod:`solvers` layer.  Electrodes and held faces are given as the DEM engine takes them,
``{name: (physical surface, value)}``.

>>> from geometry import rod
>>> from materials import STEEL_304L
>>> from fem_reference import solve_conduction, solve_heat
>>> res = solve_conduction(rod().mesh(0.5e-3, order=2), STEEL_304L.rho_e,
...                        {"top": ("top", 1.0), "bottom": ("bottom", 0.0)}, order=2)
>>> heat = solve_heat(res, STEEL_304L, t_end_s=0.01, dt_s=1e-3)

Temperature-dependent properties (:class:`materials.Linear`, :class:`materials.Table` laws) need the coupled,
nonlinear solve, :func:`solve_coupled` (``solve_heat`` refuses them):

>>> from materials import STEEL_304L_RHO_T
>>> from fem_reference import solve_coupled
>>> from common.thermal import Drive, Stepping
>>> hot = solve_coupled(rod().mesh(0.5e-3), STEEL_304L_RHO_T,
...                     Drive({"bottom": ("bottom", 0.0)}, currents={"top": ("top", 50.0)}),
...                     stepping=Stepping(t_end_s=0.01, dt_s=1e-3))

Several bodies (one physical volume per body, or :func:`assign_regions`) of their own materials, and imperfect
contacts between them (a specific contact resistance ``r_c``, a thermal contact conductance ``h_c``): give a
:class:`materials.Bodies` in place of the resistivity / the material:

>>> from materials import COPPER, Bodies, Contact
>>> bodies = Bodies({"copper": COPPER, "steel": STEEL_304L}, {("copper", "steel"): Contact(1e-8, 1e5)})
>>> res = solve_conduction(path, bodies, {"top": ("top", 1.0), "bottom": ("bottom", 0.0)}, order=2)
>>> res.jump_V("copper", "steel"), res.contact_power_W, solve_heat(res, bodies).jump_K("copper", "steel")

Modules: ``mesh`` (MSH -> skfem, probes, regions), ``bodies`` (regions, the split along imperfect joints),
``conduction``, ``heat`` (transient and steady, held and convective
surfaces), ``coupled`` (temperature-dependent properties, Picard iterations), ``assembly`` (the coupled solve's
repeated assembly on a fixed pattern; the P1 coarse space of a P2 basis for the AMG), ``refinement`` (observed
order, Richardson extrapolation).
"""

from .bodies import LINE_MESSAGE, BodyLayout, BodyMesh, assign_regions, load_field, split_bodies
from .conduction import ConductionResult, solve_conduction
from .coupled import CoupledResult, solve_coupled
from .heat import HeatResult, solve_heat
from .mesh import (
                   FemMesh,
                   face_mean,
                   field_values,
                   line_points,
                   load_mesh,
                   point_values,
                   quadrature,
                   region_mean,
                   write_vtu,
)
from .refinement import Refinement, fit_order, refinement_study

__all__ = ["LINE_MESSAGE", "BodyLayout", "BodyMesh", "ConductionResult", "CoupledResult", "FemMesh",
           "HeatResult", "Refinement", "assign_regions", "face_mean", "field_values", "fit_order", "line_points",
           "load_field", "load_mesh", "point_values", "quadrature", "refinement_study", "region_mean",
           "solve_conduction", "solve_coupled", "solve_heat", "split_bodies", "write_vtu"]
