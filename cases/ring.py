"""A curved CAD solid with a closed-form answer: a quarter of a torus (issue: CAD solids first-class).

The ring of ``geometry.ring``: circular section a = 1 mm about a centre line of radius R0 = 3 mm, a quarter
turn about z (14.80 mm^3), AISI 304L; 1 V on the end face y = 0 ("end_a"), 0 V on x = 0 ("end_b"), each model's
own electrodes; electrical only.  The field is exactly ``V0 phi / (pi/2)``, so

    R = rho_e (pi/2) / (2 pi (R0 - sqrt(R0^2 - a^2)))          (``geometry.ring_resistance``)

and the potential at the section's centre at phi = pi / 4 is exactly V0 / 2.  The DEM packs a triangulation
of the CAD surface (size ``surface_h_m``, 0.05 mm: the torus is faceted, its volume and end areas come out a few
1e-4 short, rows ``geometric_error@...``) and dem-laguerre clips by it; the FEM (curved P2) follows the CAD
surface itself.

Compared: ``resistance_ohm`` and ``potential_V@middle`` against the closed forms, for the DEM models and the
FEM alike; the issue's targets: dem-laguerre within 0.3 % at 5000 elements, the error falling with N, the FEM
P2 within 1e-4.
"""

from __future__ import annotations

import functools
import time

from geometry import ring, ring_resistance
from materials import STEEL_304L

from . import cad, pipeline, quantities
from .case import Case, row
from .fields import point_value

FIT_RADIUS = 2.5  # rbar


@functools.lru_cache(maxsize=4)
def _container(h: float):
    """The ring's triangulated surface at size ``h`` [m], made once per process (gmsh: ~1 s at 0.05 mm)."""
    return ring().container(h)


class RingCase(Case):
    name = "ring"
    title = "A curved CAD solid: resistance of a quarter torus against its closed form"
    description = __doc__
    physics = frozenset({"electrical"})
    material = STEEL_304L
    sizes = (2000, 5000, 10000)
    seeds = (1, 2, 3)
    models = ("dem-paper", "dem-laguerre")
    report_all_models = True  # the sections below set the two models side by side
    paper = {"resistance_ohm": {}, "potential_V@middle": {}}
    paper_note = "Not a case of the paper: the reference is the closed form (module docstring)."
    voltage_V = 1.0
    surface_h_m = 0.05e-3
    references = tuple(("fem-p2", h * 1e-3) for h in (0.5, 0.35, 0.25))

    @property
    def electrodes(self) -> dict:
        return {"a": ("end_a", self.voltage_V), "b": ("end_b", 0.0)}

    def exact_resistance(self) -> float:
        return ring_resistance(self.material.rho_e)

    def run_point(self, model, n, seed, artifacts=None):
        solid = ring()
        p = pipeline.electrical(solid, model, n, seed, self.material.rho_e, self.electrodes,
                                container=_container(self.surface_h_m))
        d, sol = p.domain, p.solution
        v = point_value(d.x, sol.potential_V, solid.probes["middle"], FIT_RADIUS * d.rbar)
        wall = p.elapsed_s()
        rows = [row("resistance_ohm", sol.resistance_ohm, self.exact_resistance()),
                row("potential_V@middle", v["fit"], 0.5 * self.voltage_V),
                row("floating_elements", sol.n_floating), row("kcl_residual", sol.kcl_residual),
                row("rbar_m", d.rbar), *cad.geometry_rows(p.container), *p.stage_rows()]
        if artifacts is not None:
            pipeline.write_fields(artifacts, f"ring_{model}_n{n}_s{seed}", d, {"potential_V": sol.potential_V})
        return pipeline.finish(rows, d.n, wall, headline=("resistance_ohm", "potential_V@middle"))

    def run_reference(self, model, h, artifacts=None):
        from fem_reference import solve_conduction

        if model != "fem-p2":
            raise ValueError(f"ring: unknown reference model {model!r} (fem-p2)")
        t0 = time.perf_counter()
        solid = ring()
        cond = solve_conduction(solid.mesh(h, order=2), self.material.rho_e, self.electrodes, order=2)
        v = float(cond.probe([solid.probes["middle"]])[0])
        wall = time.perf_counter() - t0
        rows = [row("resistance_ohm", cond.resistance_ohm, self.exact_resistance()),
                row("potential_V@middle", v, 0.5 * self.voltage_V)]
        for r in rows:
            r.update(n_elements=cond.ndofs, wall_s=wall)
        return rows

    def reference_values(self, ref_df) -> dict:
        return {}  # every row carries the closed form

    def report_sections(self, df, outdir) -> str:
        fem = quantities.scalar(df[df.model == "fem-p2"])
        out = [f"Closed form: R = {self.exact_resistance():.8e} ohm; V(middle) = {0.5 * self.voltage_V:g} V.", "",
               "## The FEM (curved P2) against the closed form", "",
               "| h (mm) | DOFs | R error | V(middle) error | wall (s) |", "|---|---|---|---|---|"]
        for h, g in fem.groupby("h_m", sort=False):
            q = g.set_index("quantity").rel_error
            out.append(f"| {1e3 * h:.2f} | {int(g.n_elements.iloc[0])} | {q['resistance_ohm']:+.2e} | "
                       f"{q['potential_V@middle']:+.2e} | {g.wall_s.iloc[0]:.2f} |")
        out += ["", "## Error per size", "", *cad.error_by_size(df, "resistance_ohm"),
                *cad.error_by_size(df, "potential_V@middle"), *cad.geometry_section(df)]
        return "\n".join(out) + "\n"


CASE = RingCase()
