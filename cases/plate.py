"""Non-uniform field: potential in a thick plate (paper section 3.2, figs. 8-9).

Plate 22 x 22 x 5 mm (x, y, z) with a 6 mm through-thickness hole at (11, 11) mm (``geometry.plate``,
2278.6 mm^3; the paper's ~2260), AISI 304L (rho_e 0.73e-6 ohm m).  1 V on the hole ("source"), 0 V on the
edge face y = 0 ("ground"), each model's own way (see "Electrodes" below); the other faces insulated.  Electrical
only.

Compared (each against the FEM reference, curved P2 on uniform meshes h = 1.6 / 1.13 / 0.8 / 0.57 mm,
Richardson over the finest three, see ``fem_reference/README.md``):

- ``potential_V@P1``, P1 = (11, 4, 2.5) mm, halfway between ground and source;
- ``potential_V@P2``, P2 = (0, 22, 2.5) mm, the top-left corner: a point *on* the boundary (on the vertical
  edge x = 0, y = 22 mm);
- ``resistance_ohm`` between the electrodes.

The DEM potential at a point (:func:`workbench.fields.point_value`): the least-squares linear fit
``u ~ a + g . (x - P)`` over the elements whose centres lie within ``2.5 rbar`` of P (at least the 10
nearest), evaluated at P (``a``).  Inside (P1) it is a local average that is exact for a linear field; at the
corner P2 every element lies on one side of the point (the nearest centre is ~1.4 rbar away) and the fit
extrapolates the last ~rbar to the edge.  Also recorded: ``[nearest]`` (the nearest element's potential)
and ``[idw]`` (inverse-distance mean of the same elements), each against the same FEM value.

Electrodes: each model's own (``dem.electrodes``, rule "auto").  ``dem-paper``: the paper's rule, the
potentials imposed on the elements touching the faces, i.e. on element *centres* ~rbar inside the electrode
faces (``electrode_gap_rbar@ground`` / ``@source``), so that model solves a plate whose electrodes sit ~rbar
nearer each other than the FEM's (R lower, the potential pulled towards the nearer electrode).
``dem-laguerre``: the faces themselves (face electrodes, exact face areas per cell, the hole's cylinder
included), the FEM's boundary condition.
"""

from __future__ import annotations

import numpy as np

from dem import on_face
from geometry import MM, plate
from materials import STEEL_304L
from workbench import pipeline, quantities
from workbench.case import row
from workbench.fields import binned, point_value
from workbench.scene import BuiltinSolid, Electrode, FemPlan, Measure, Scene, Sweep

FIT_RADIUS = 2.5  # rbar: elements used for the DEM value at a point
PROFILE_EDGES = np.linspace(0.0, 8.0e-3, 33)  # y bins [m] of the ground -> source profile through P1
PROFILE_BAND = 1.0e-3  # |x - 11 mm| <= this for the profile's elements [m]


class PlateCase(Scene):
    """The plate as a scene (the two probes, the resistance, the FEM reference, the field comparison) plus the
    diagnostics of the module docstring."""

    paper = {"potential_V@P1": {}, "potential_V@P2": {}, "resistance_ohm": {}}
    paper_note = ("Paper fig. 9 gives its errors only graphically: all <= 4.2 %, mostly about 2 %, at both "
                  "control points for N = 5000 / 10000 / 20000 (rbar 408 / 323 / 257 um); no resistance.")
    field_point = ("dem-paper", 10000, 1)  # the field picture
    voltage_V = 1.0
    methods = ("nearest", "idw")

    def diagnostics(self, point, rows):
        p = point.p
        solid, container, domain, graph, sol = plate(), p.container, p.domain, p.graph, p.solution
        ground, source = on_face(domain, container, "ground"), on_face(domain, container, "source")
        rbar = domain.rbar
        for probe in ("P1", "P2"):
            pv = point_value(domain.x, sol.potential_V, solid.probes[probe], FIT_RADIUS * rbar)
            rows += [row(quantities.name("potential_V", at=probe, variant=m), pv[m]) for m in self.methods]
            rows += [row(quantities.name("fit_elements", at=probe), pv["elements"]),
                     row(quantities.name("nearest_distance_rbar", at=probe), pv["distance_m"] / rbar)]
        gap_g = float(np.mean(container.face_distance("ground", domain.x[ground])))
        gap_s = float(np.mean(container.face_distance("source", domain.x[source])))
        rows += [row("electrode_gap_rbar@ground", gap_g / rbar), row("electrode_gap_rbar@source", gap_s / rbar),
                 row("electrode_elements", len(ground) + len(source))]
        band = np.abs(domain.x[:, 0] - solid.probes["P1"][0]) <= PROFILE_BAND
        rows += pipeline.binned_rows("potential_V", "y_m", *binned(domain.x[band, 1], sol.potential_V[band],
                                                                   PROFILE_EDGES, graph.volume_m3[band]))
        return rows

    def fem_diagnostics(self, fp, model, h, rows):
        if (model, h) == self.finest_reference():  # the reference model's own finest mesh
            x0 = plate().probes["P1"].copy()
            ys, vs = fp.cond.line(x0 * [1, 0, 1], x0 * [1, 0, 1] + [0, PROFILE_EDGES[-1], 0], 161)
            rows += [row(quantities.profile("potential_V"), float(vv), y_m=float(yy), n_elements=fp.cond.ndofs,
                         wall_s=fp.wall_s) for yy, vv in zip(ys, vs, strict=True)]
        return rows

    def reference_values(self, ref_df) -> dict:
        values = super().reference_values(ref_df)
        for probe in ("P1", "P2"):
            q = quantities.name("potential_V", at=probe)
            if q in values:
                values.update({quantities.name("potential_V", at=probe, variant=m): values[q] for m in self.methods})
        return values

    def report_sections(self, df, outdir) -> str:
        from workbench.scene.report import sections

        return self._own_sections(df, outdir) + sections(self, df, outdir, parts=("field", "files"))

    def _own_sections(self, df, outdir) -> str:
        from workbench.plots import profile_plot

        d = df[df.model == "dem-paper"]
        fem = df[df.model == "fem-p2"]
        out = ["## The FEM reference", "", "| h (mm) | DOFs | V(P1) (V) | V(P2) (V) | R (ohm) | wall (s) |",
               "|---|---|---|---|---|---|"]
        for h, g in quantities.scalar(fem).groupby("h_m", sort=False):
            q = g.set_index("quantity").value
            out.append(f"| {1e3 * h:.2f} | {int(g.n_elements.iloc[0])} | {q['potential_V@P1']:.6f} | "
                       f"{q['potential_V@P2']:.6f} | {q['resistance_ohm']:.6e} | {g.wall_s.iloc[0]:.1f} |")
        ref = df[df.model == "reference"].set_index("quantity").value
        out += ["", "Reference values (Richardson over the finest three): " + ", ".join(
            f"{q} = {ref[q]:.7g} ({quantities.estimate_text(ref, q, 1)})"
            for q in ("potential_V@P1", "potential_V@P2", "resistance_ohm") if q in ref), ""]
        out += ["## How the DEM value at a point is taken, and what else explains dem-paper's error", "",
                "Mean over seeds of the signed error (%); electrode gaps in rbar.", "",
                "| N | P1 fit | P1 nearest | P1 idw | P2 fit | P2 nearest | P2 idw | elements in fit P1 / P2 "
                "| nearest centre P2 (rbar) | R | gap ground | gap source |", "|---" * 12 + "|"]
        for n, g in d.groupby("n_target"):
            def m(q, col="rel_error", g=g):
                return g[g.quantity == q][col].mean()
            cells = [f"{100 * m(f'potential_V@{p}{s}'):+.2f}" for p in ("P1", "P2")
                     for s in ("", "[nearest]", "[idw]")]
            out.append(f"| {n} | " + " | ".join(cells) + f" | {m('fit_elements@P1', 'value'):.0f} / "
                       f"{m('fit_elements@P2', 'value'):.0f} | {m('nearest_distance_rbar@P2', 'value'):.2f} | "
                       f"{100 * m('resistance_ohm'):+.2f} | {m('electrode_gap_rbar@ground', 'value'):.2f} | "
                       f"{m('electrode_gap_rbar@source', 'value'):.2f} |")
        prof = d[d.quantity == quantities.profile("potential_V")]
        fp = fem[fem.quantity == quantities.profile("potential_V")].sort_values("y_m")
        if not prof.empty:
            dem = []
            for k, (n, g) in enumerate(prof.groupby("n_target")):
                mean = g.groupby("y_m").value.mean()
                dem.append((f"DEM N={n} (bins, mean of seeds)", mean.index, mean.values, {"color": f"C{k}"}))
            fem_curves = [("FEM P2 (line x = 11, z = 2.5 mm)", fp.y_m, fp.value, {})] if not fp.empty else []
            profile_plot(outdir / "profile_potential.png", dem, fem_curves, "y (mm)", "potential (V)",
                         title="ground (y = 0) -> source (y = 8 mm) through P1 (grey); "
                               f"DEM: |x - 11 mm| <= {1e3 * PROFILE_BAND:g} mm",
                         shade=(3.9e-3, 4.1e-3))
            out += ["", "## Potential from ground to source through P1", "",
                    "![profile](profile_potential.png)", ""]
        c = quantities.stages(d).groupby(["n_target", "stage"]).value.mean().unstack()
        out += ["## Cost", "", "Mean wall time per point (s):", "", "| N | pack | network | point |",
                "|---|---|---|---|"]
        for n, r in c.iterrows():
            w = d[(d.n_target == n) & (d.quantity == "resistance_ohm")].wall_s.mean()
            out.append(f"| {n} | {r.get('pack', np.nan):.1f} | {r.get('network', np.nan):.2f} | {w:.1f} |")
        return "\n".join(out) + "\n"


CASE = PlateCase(
    name="plate", title="Non-uniform field: potential at two control points of a plate (paper 3.2, fig. 9)",
    description=__doc__, solid=BuiltinSolid("plate"), material=STEEL_304L,
    electrodes={"source": Electrode("source", potential_V=1.0), "ground": Electrode("ground", potential_V=0.0)},
    measure=Measure(points={"P1": tuple(plate().probes["P1"]), "P2": tuple(plate().probes["P2"])}),
    sweep=Sweep(sizes=(5000, 10000, 20000), seeds=(1, 2, 3), models=("dem-paper", "dem-laguerre")),
    # P1 and P2 mesh sweeps (the trade plot sets both beside the DEM); the reference value is P2's
    fem=FemPlan(h_m={1: tuple(h * MM for h in (1.6, 1.13, 0.8, 0.57, 0.4)),
                     2: tuple(h * MM for h in (1.6, 1.13, 0.8, 0.57))}))
