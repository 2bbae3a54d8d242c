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

import numpy as np

from geometry import ring, ring_resistance
from materials import STEEL_304L
from workbench import quantities
from workbench.case import refer
from workbench.scene import BuiltinSolid, Electrode, FemPlan, Measure, Scene, Sweep
from workbench.scene.report import error_by_size
from workbench.surface_error import geometry_section


class RingCase(Scene):
    """The ring as a scene; every row, DEM and FEM, carries the closed form as its reference, and the whole
    field is compared with the exact ``V0 (1 - phi / (pi / 2))``."""

    paper = {"resistance_ohm": {}, "potential_V@middle": {}}
    paper_note = "Not a case of the paper: the reference is the closed form (module docstring)."
    voltage_V = 1.0

    def exact_resistance(self) -> float:
        return ring_resistance(self.material.rho_e)

    def exact_fields(self, x):
        phi = np.arctan2(np.asarray(x)[:, 1], np.asarray(x)[:, 0])  # 0 on end_a (y = 0), pi / 2 on end_b (x = 0)
        return {"potential_V": self.voltage_V * (1.0 - phi / (np.pi / 2))}

    def _exact(self, rows):
        return refer(rows, {"resistance_ohm": self.exact_resistance(), "potential_V@middle": 0.5 * self.voltage_V})

    def diagnostics(self, point, rows):
        return self._exact(rows)

    def fem_diagnostics(self, fp, model, h, rows):
        return self._exact(rows)

    def reference_values(self, ref_df) -> dict:
        return {}  # every row carries the closed form

    def report_sections(self, df, outdir) -> str:
        from workbench.scene.report import sections

        fem = quantities.scalar(df[df.model == "fem-p2"])
        out = [f"Closed form: R = {self.exact_resistance():.8e} ohm; V(middle) = {0.5 * self.voltage_V:g} V.", "",
               "## The FEM (curved P2) against the closed form", "",
               "| h (mm) | DOFs | R error | V(middle) error | wall (s) |", "|---|---|---|---|---|"]
        for h, g in fem.groupby("h_m", sort=False):
            q = g.set_index("quantity").rel_error
            out.append(f"| {1e3 * h:.2f} | {int(g.n_elements.iloc[0])} | {q['resistance_ohm']:+.2e} | "
                       f"{q['potential_V@middle']:+.2e} | {g.wall_s.iloc[0]:.2f} |")
        out += ["", "## Error per size", "", *error_by_size(df, "resistance_ohm"),
                *error_by_size(df, "potential_V@middle"), *geometry_section(df)]
        return "\n".join(out) + "\n" + sections(self, df, outdir, parts=("field", "files"))


CASE = RingCase(
    name="ring", title="A curved CAD solid: resistance of a quarter torus against its closed form",
    description=__doc__, solid=BuiltinSolid("ring"), material=STEEL_304L,
    surface_h_m=0.05e-3,  # the DEM's triangulation of the torus (made once per process)
    electrodes={"a": Electrode("end_a", potential_V=1.0), "b": Electrode("end_b", potential_V=0.0)},
    measure=Measure(points={"middle": tuple(ring().probes["middle"])}),
    sweep=Sweep(sizes=(2000, 5000, 10000), seeds=(1, 2, 3), models=("dem-paper", "dem-laguerre")),
    fem=FemPlan(orders=(2,), h_m={2: tuple(h * 1e-3 for h in (0.5, 0.35, 0.25))}))
