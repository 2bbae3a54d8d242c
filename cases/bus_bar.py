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

from geometry import bus_bar
from materials import STEEL_304L
from workbench import quantities
from workbench.case import refer
from workbench.scene import BuiltinSolid, Electrode, FemPlan, Measure, Scene, Sweep
from workbench.scene.report import error_by_size
from workbench.surface_error import geometry_section


class BusBarCase(Scene):
    """The bus bar as a scene (its STEP part, both models, the graded FEM reference, the field comparison); the
    potential at the base's middle has the symmetry's 0.5 V as its reference."""

    paper = {"resistance_ohm": {}, "potential_V@base": {}}
    paper_note = "Not a case of the paper: the issue's target is dem-laguerre within 0.5 % of the FEM at 5000."
    voltage_V = 1.0

    def diagnostics(self, point, rows):
        return refer(rows, {"potential_V@base": 0.5 * self.voltage_V})

    def fem_diagnostics(self, fp, model, h, rows):
        return refer(rows, {"potential_V@base": 0.5 * self.voltage_V})

    def report_sections(self, df, outdir) -> str:
        from workbench.scene.report import sections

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
        out += ["## Error per size", "", *error_by_size(df, "resistance_ohm"),
                *error_by_size(df, "potential_V@base"), *geometry_section(df)]
        return "\n".join(out) + "\n" + sections(self, df, outdir, parts=("field", "files"))


CASE = BusBarCase(
    name="bus-bar", title="A CAD part from STEP: resistance of a U-shaped bus bar", description=__doc__,
    solid=BuiltinSolid("bus-bar"), material=STEEL_304L,
    electrodes={"a": Electrode("leg_a", potential_V=1.0), "b": Electrode("leg_b", potential_V=0.0)},
    measure=Measure(points={"base": tuple(bus_bar().probes["base"])}),
    sweep=Sweep(sizes=(2000, 5000, 10000), seeds=(1, 2, 3), models=("dem-paper", "dem-laguerre")),
    #: FEM meshes [m]; graded to h / 4 within 1 mm of the re-entrant edges
    fem=FemPlan(h_m={1: tuple(h * 1e-3 for h in (0.35, 0.25, 0.18, 0.13)),
                     2: tuple(h * 1e-3 for h in (0.5, 0.35, 0.25, 0.18))}, grading_m=1e-3))
