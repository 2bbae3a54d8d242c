"""FEM reference solver (scikit-fem on gmsh meshes): steady conduction and transient Joule heating.

>>> from cases.geometry import rod
>>> from fem_reference import solve_conduction, solve_heat
>>> res = solve_conduction(rod().mesh(0.5e-3, order=2), sigma=1 / 0.73e-6,
...                        potentials={"top": 1.0, "bottom": 0.0}, order=2)
>>> heat = solve_heat(res, rho_c=7900, c=500, lam=15, t_end=0.01, dt=1e-3)

Modules: ``mesh`` (MSH -> skfem, probes), ``linsolve`` (direct / AMG-CG), ``conduction``, ``heat``,
``refinement`` (observed order, Richardson extrapolation).
"""

from .conduction import ConductionResult, solve_conduction
from .heat import HeatResult, solve_heat
from .linsolve import LinearSolver, SolveInfo
from .mesh import FemMesh, line_points, load_mesh, point_values
from .refinement import Refinement, refinement_study

__all__ = ["ConductionResult", "FemMesh", "HeatResult", "LinearSolver", "Refinement", "SolveInfo",
           "line_points", "load_mesh", "point_values", "refinement_study", "solve_conduction", "solve_heat"]
