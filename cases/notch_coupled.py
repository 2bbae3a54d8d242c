"""The paper's notch with 304L's resistivity rising with temperature, against the coupled FEM.

The notched bar of section 3.3 (``cases.notch``: 7 x 1 x 1 mm, notch section 0.5 x 1 mm), 0 V on "left",
1 V on "right", adiabatic, 0.01 s of heating from T0 = 293.15 K, with ``rho_e(T) = rho_0 (1 + a (T - T0))``,
``a = 8.33e-4 /K`` (``materials.STEEL_304L_RHO_T``: +40 % between 20 and 500 C).  The notch reaches ~500 K,
so its resistivity rises by ~17 % while the bar's ends stay near T0: the current (voltage drive) falls and
the heating concentrates less than the constant-property model says.

DEM: the network re-solved as the bar heats (``dem.thermal.simulate_coupled``, Crank-Nicolson, 20 steps,
properties at each step's midpoint).  FEM: ``fem_reference.solve_coupled`` (curved P2 graded towards the
re-entrant edges as in ``cases.notch``, Crank-Nicolson, 20 steps, Picard per step).

Compared: ``temperature_rise_K@notch``, the heat-capacity-weighted mean rise over the elements whose centres
lie within 0.2 mm of the notch centre (FEM: the volume mean over the same sphere), as in ``cases.notch``
(the issue's target: dem-laguerre within 1 % at 10000 elements); the resistance at 0.01 s; the weighted
mean rise of the bar.

The error of ignoring the coupling: each DEM point also runs the constant-property model (rho_0 throughout)
on the same packing, and each FEM mesh the constant-property FEM (``...[constant]``).  The report sets the
constant-property FEM against the coupled FEM: the error the constant-property model makes in the continuum,
beside the DEM's own error, so it says when the coupling matters.
"""

from __future__ import annotations

import numpy as np

from common.thermal import ROOM_TEMPERATURE_K
from dem import thermal as th
from geometry import MM
from materials import STEEL_304L_RHO_T
from workbench.case import row
from workbench.kinds import dem_rows
from workbench.scene import BuiltinSolid, Electrode, FemPlan, Joule, Measure, Region, Scene, Sweep

T0 = ROOM_TEMPERATURE_K
NOTCH = Region(centre_m=(3.5 * MM, 0.5 * MM, 0.5 * MM), radius_m=0.2 * MM)


class NotchCoupledCase(Scene):
    """The coupled notch against the coupled FEM, and the constant-property models of both beside them."""

    paper = {"temperature_rise_K@notch": {}, "resistance_ohm": {}}
    paper_note = ("Not a case of the paper (its properties are constant): the issue's target is dem-laguerre "
                  "within 1 % of the coupled FEM's notch temperature at 10000 elements.")

    def diagnostics(self, point, rows):
        """The constant-property DEM on the same packing."""
        p, j = point.p, self.joule
        res = th.simulate(p.graph, p.initial_solution, self.material.at(j.T0_K), t_end_s=j.t_end_s,
                          dt_s=j.dt_s or j.t_end_s / 20, scheme=j.scheme, T0_K=j.T0_K, method="direct")
        rise = res.temperature_K - j.T0_K
        inside = NOTCH.inside(p.domain.x)
        w = np.asarray(p.graph.volume_m3, float)
        notch = float(np.sum(w[inside] * rise[inside]) / np.sum(w[inside]))
        rows += [row("temperature_rise_K@notch[constant]", notch),
                 row("resistance_ohm[constant]", float(p.initial_solution.resistance_ohm)),
                 row("temperature_rise_K@mean_weighted[constant]", float(res.mean_weighted_K[-1] - j.T0_K))]
        return rows

    def fem_diagnostics(self, fp, model, h, rows):
        """The constant-property FEM on the same mesh."""
        from fem_reference import region_mean, solve_conduction, solve_heat

        j = self.joule
        frozen = self.material.at(j.T0_K)
        pot = {k: (e.face, e.value) for k, e in self.electrodes.items()}
        cond = solve_conduction(fp.path, frozen.rho_e, pot, order=int(model[-1]))
        heat = solve_heat(cond, frozen, t_end_s=j.t_end_s, dt_s=j.t_end_s / j.fem_steps, eta=j.eta,
                          scheme=j.fem_scheme, T0_K=j.T0_K)
        extra = [row("temperature_rise_K@notch[constant]", region_mean(cond.basis, heat.rise_K, NOTCH.inside)[0]),
                 row("resistance_ohm[constant]", cond.resistance_ohm),
                 row("temperature_rise_K@mean_weighted[constant]", float(heat.mean_rise_K[-1]))]
        for r in extra:
            r.update(n_elements=cond.ndofs, wall_s=fp.wall_s)
        return rows + extra

    def report_sections(self, df, outdir) -> str:
        from workbench.scene.report import sections

        ref = df[df.model == "reference"].set_index("quantity").value
        out = ["## When the coupling matters", ""]
        pairs = (("temperature_rise_K@notch", "notch rise (K)"), ("resistance_ohm", "resistance at 0.01 s (ohm)"),
                 ("temperature_rise_K@mean_weighted", "mean rise (K)"))
        if all(q in ref and f"{q}[constant]" in ref for q, _ in pairs):
            out += ["| quantity | coupled FEM | constant-property FEM | error of ignoring the coupling (%) |",
                    "|---|---|---|---|"]
            for q, label in pairs:
                c, k = ref[q], ref[f"{q}[constant]"]
                out.append(f"| {label} | {c:.6g} | {k:.6g} | {100 * (k / c - 1):+.2f} |")
        d = df[dem_rows(df)]
        out += ["", "DEM, signed error against the coupled FEM, seed means (%): the coupled model and the "
                "constant-property one on the same packings (the latter against the coupled FEM too, so its "
                "column adds the error of ignoring the coupling to the DEM's own).", "",
                "| model | N | notch, coupled | notch, constant vs coupled FEM | resistance, coupled | "
                "network solves |", "|---|---|---|---|---|---|"]
        for (model, n), g in d.groupby(["model", "n_target"]):
            e = g.groupby("quantity").rel_error.mean()
            v = g.groupby("quantity").value.mean()
            notch = ref.get("temperature_rise_K@notch", np.nan)
            const = v.get("temperature_rise_K@notch[constant]", np.nan) / notch - 1
            out.append(f"| {model} | {n} | {100 * e.get('temperature_rise_K@notch', np.nan):+.2f} | "
                       f"{100 * const:+.2f} | {100 * e.get('resistance_ohm', np.nan):+.2f} | "
                       f"{v.get('network_solves', np.nan):.0f} |")
        return "\n".join(out) + "\n\n" + sections(self, df, outdir, parts=("fem", "field", "files"))


CASE = NotchCoupledCase(
    name="notch-coupled", title="The notch with rho_e(T): coupled DEM against the coupled FEM",
    description=__doc__, solid=BuiltinSolid("notch"), material=STEEL_304L_RHO_T,
    electrodes={"left": Electrode("left", potential_V=0.0), "right": Electrode("right", potential_V=1.0)},
    joule=Joule(t_end_s=0.01, T0_K=T0, scheme="crank-nicolson", dt_s=5e-4, fem_steps=20),
    measure=Measure(regions={"notch": NOTCH}),
    sweep=Sweep(sizes=(5000, 10000), seeds=(1, 2, 3), models=("dem-paper", "dem-laguerre")),
    fem=FemPlan(orders=(2,), h_m={2: (0.2e-3, 0.14e-3, 0.1e-3)}, grading_m=0.25e-3))
