"""A user's own validation case, run by the built-in runner and report without editing the package.

    .venv/bin/python -m cases run examples/my_case.py --sizes 1000,2000 --seeds 1,2 --jobs 2

A square bar 1 x 1 x 4 mm (built from the engine's own primitives, no CAD needed), 1 V across its ends:
the reference is the paper's ``rho_e (l - 2 rbar) / A``.  ``run_point`` returns tidy rows; the runner caches
them, runs them in parallel, writes results.csv and report.md under reports/square-bar/.
"""

import time

import dem
from materials import STEEL_304L
from workbench.case import Case, row


class SquareBar(Case):
    name = "square-bar"
    title = "Square bar, uniform field (user case)"
    description = __doc__
    physics = frozenset({"electrical"})
    material = STEEL_304L
    sizes = (1000, 2000)
    seeds = (1, 2)
    paper = {"resistance_ohm": {}}  # no published figures: the report shows ours only

    def run_point(self, model, n, seed, artifacts=None):
        t0 = time.perf_counter()
        bar = dem.Box((0, 0, 0), (1e-3, 1e-3, 4e-3))
        d = dem.pack(bar, n=n, seed=seed).with_contacts()
        ends = {"top": (dem.on_face(d, bar, "zmax"), 1.0), "bottom": (dem.on_face(d, bar, "zmin"), 0.0)}
        sol = dem.solve_network(dem.build(d, model), self.material.rho_e, ends)
        r_th = self.material.rho_e * (4e-3 - 2 * d.rbar) / 1e-6
        return [row("resistance_ohm", sol.resistance_ohm, r_th, n_elements=d.n, wall_s=time.perf_counter() - t0),
                row("rbar_m", d.rbar, n_elements=d.n)]


CASE = SquareBar()
