"""A user's part from CAD: a U-shaped bus bar, written to STEP and read back (issue: CAD solids first-class).

The bus bar of ``geometry.bus_bar`` (square section 2 x 2 mm, 10 mm base, two 8 mm legs 6 mm apart,
88 mm^3) goes the way a user's part does: built in OpenCASCADE, written to a STEP file, read back by
``geometry.from_step``; the DEM packs its triangulated surface (planar faces: the triangulation is exact) and
dem-laguerre clips its cells by that surface (``dem.laguerre.mesh``: the solid is not convex).  AISI 304L,
1 V on the end of one leg ("leg_a"), 0 V on the other ("leg_b"), each model's own electrodes (face electrodes
for dem-laguerre, the touching elements for dem-paper); electrical only.

Compared:

- ``resistance_ohm`` against the FEM reference (P2, graded towards the two re-entrant inner edges, where the
  field is singular as r^(-1/3); Richardson over the finest three meshes); the issue's target: dem-laguerre
  within 0.5 % at 5000 elements;
- ``potential_V@base``: the potential at the middle of the base, 0.5 V exactly by the part's mirror symmetry
  (DEM: the linear fit over the elements within 2.5 rbar, as in the plate case);
- ``geometric_error@...``: the triangulated surface against the CAD (volume, each electrode's area).
"""

from __future__ import annotations

import time

from geometry import bus_bar
from materials import STEEL_304L

from . import cad, pipeline, quantities
from .case import Case, row
from .fields import point_value

FIT_RADIUS = 2.5  # rbar


class BusBarCase(Case):
    name = "bus-bar"
    title = "A CAD part from STEP: resistance of a U-shaped bus bar"
    description = __doc__
    physics = frozenset({"electrical"})
    material = STEEL_304L
    sizes = (2000, 5000, 10000)
    seeds = (1, 2, 3)
    models = ("dem-paper", "dem-laguerre")
    report_all_models = True  # the sections below set the two models side by side
    paper = {"resistance_ohm": {}, "potential_V@base": {}}
    paper_note = "Not a case of the paper: the issue's target is dem-laguerre within 0.5 % of the FEM at 5000."
    voltage_V = 1.0
    #: FEM meshes [m]; graded to h / 4 within GRADING_M of the re-entrant edges
    references = (tuple(("fem-p1", h * 1e-3) for h in (0.35, 0.25, 0.18, 0.13))
                  + tuple(("fem-p2", h * 1e-3) for h in (0.5, 0.35, 0.25, 0.18)))
    grading_m = 1e-3

    @property
    def electrodes(self) -> dict:
        return {"a": ("leg_a", self.voltage_V), "b": ("leg_b", 0.0)}

    def run_point(self, model, n, seed, artifacts=None):
        solid = bus_bar()
        p = pipeline.electrical(solid, model, n, seed, self.material.rho_e, self.electrodes)
        d, sol = p.domain, p.solution
        v = point_value(d.x, sol.potential_V, solid.probes["base"], FIT_RADIUS * d.rbar)
        wall = p.elapsed_s()
        rows = [row("resistance_ohm", sol.resistance_ohm), row("potential_V@base", v["fit"], 0.5 * self.voltage_V),
                row("floating_elements", sol.n_floating), row("kcl_residual", sol.kcl_residual),
                row("rbar_m", d.rbar), *cad.geometry_rows(p.container), *p.stage_rows()]
        if artifacts is not None:
            pipeline.write_fields(artifacts, f"bus-bar_{model}_n{n}_s{seed}", d, {"potential_V": sol.potential_V})
        return pipeline.finish(rows, d.n, wall, headline=("resistance_ohm", "potential_V@base"))

    def run_reference(self, model, h, artifacts=None):
        from fem_reference import solve_conduction

        if model not in ("fem-p1", "fem-p2"):
            raise ValueError(f"bus-bar: unknown reference model {model!r} (fem-p1, fem-p2)")
        order = int(model[-1])
        t0 = time.perf_counter()
        solid = bus_bar()
        path = solid.mesh(h, order=order, grading={"h_min": h / 4, "dist_max": self.grading_m})
        cond = solve_conduction(path, self.material.rho_e, self.electrodes, order=order)
        v = float(cond.probe([solid.probes["base"]])[0])
        wall = time.perf_counter() - t0
        rows = [row("resistance_ohm", cond.resistance_ohm), row("potential_V@base", v, 0.5 * self.voltage_V)]
        for r in rows:
            r.update(n_elements=cond.ndofs, wall_s=wall)
        return rows

    def report_sections(self, df, outdir) -> str:
        fem = quantities.scalar(df[df.model == "fem-p2"])
        out = ["## The FEM reference", "", "| h (mm) | DOFs | R (ohm) | V(base) (V) | wall (s) |",
               "|---|---|---|---|---|"]
        for h, g in fem.groupby("h_m", sort=False):
            q = g.set_index("quantity").value
            out.append(f"| {1e3 * h:.2f} | {int(g.n_elements.iloc[0])} | {q['resistance_ohm']:.7e} | "
                       f"{q['potential_V@base']:.6f} | {g.wall_s.iloc[0]:.1f} |")
        ref = df[df.model == "reference"].set_index("quantity").value
        if "resistance_ohm" in ref:
            out += ["", f"Reference R (Richardson over the finest three): {ref['resistance_ohm']:.7e} ohm (estimated "
                    f"error {ref.get(quantities.reference_error('resistance_ohm'), float('nan')):.1g} ohm).", ""]
        out += ["## Error per size", "", *cad.error_by_size(df, "resistance_ohm"),
                *cad.error_by_size(df, "potential_V@base"), *cad.geometry_section(df)]
        return "\n".join(out) + "\n"


CASE = BusBarCase()
