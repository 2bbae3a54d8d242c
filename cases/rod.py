"""Uniform field in a rod (paper section 3.1, table III, fig. 7).

Cylinder r = 1 mm, l = 5 mm, AISI 304L (rho_e = 0.73e-6 ohm m), 1 V across the ends.  Electrical only: no
thermal work is done.  The electrodes are each model's own (``dem.electrodes(..., rule="auto")``):

- ``dem-paper``: the paper's rule, potentials imposed on the elements touching the end faces; the reference
  is the resistance of the rod between the planes through those elements' centres, taken as the paper
  does: ``R_th = rho_e (l - 2 rbar) / (pi r^2)``;
- ``dem-laguerre``: the end faces themselves (face electrodes: each cell joined to its face's potential by
  ``A_face / (rho_e h_i)``); the reference is the whole rod's ``rho_e l / (pi r^2)``.  The model is then
  exact for this field (a linear potential solves the two-point-flux scheme), so what is left is round-off.
  ``resistance_ohm[touching]`` is the same model with the paper's rule, against ``R_th``.

Besides the resistance, each point records what explains its error:

- ``electrode_gap_m``: the mean distance of the electrode elements' centres from their end face; the paper's
  reference assumes ``rbar``;  ``resistance_ohm@offset`` compares R with ``rho_e l_eff / (pi r^2)``, where
  ``l_eff`` is measured between the mean electrode planes (what is left is the network's own error), both with
  the paper's rule;
- ``resistance_ohm@gap=0.01`` / ``@gap=0.02``: R (paper's rule) on the same packing bonded with looser contact
  rules;
- ``coordination_mean``, ``fraction``, ``fraction_core``: packing quality (walls are less dense);
- ``current_share@wall``: the share of the current crossing the mid-plane ``z = l/2`` through the outer ring
  ``rho > r - 2 rbar``, against that ring's share of the area (the reference): below 1 means the wall layer
  conducts less than its area, one reason the network reads too high;
- ``current_density_A_m2@core``: the mean current density through the mid-plane inside that ring, against
  the uniform theory ``V / (rho_e (l - 2 rbar))``: the core's own error.
"""

from __future__ import annotations

import numpy as np

from dem import build, electrodes, on_face, quality, solve_network
from materials import STEEL_304L
from workbench import quantities
from workbench.case import refer, row
from workbench.scene import BuiltinSolid, Electrode, FemPlan, Scene, Sweep


class RodCase(Scene):
    """The rod as a scene (solid, material, electrodes, sweep, FEM reference, field comparison) plus the
    diagnostics of the module docstring."""

    paper = {"resistance_ohm": {1000: [0.0608, 0.1051, 0.0919], 2000: [0.1228, 0.1257, 0.1556],
                                5000: [0.0411, 0.0580, 0.0404], 10000: [0.0441, 0.0360, 0.0331],
                                20000: [0.0260, 0.0292, 0.0304]}}
    paper_note = "Paper table III: errors against rho_e (l - 2 rbar) / (pi r^2); their sign is not given."
    radius_m, length_m, voltage_V = 1e-3, 5e-3, 1.0

    def exact_fields(self, x):
        """The continuum's field: ``V z / l`` (no FEM is needed for the rod)."""
        return {"potential_V": self.voltage_V * np.asarray(x)[:, 2] / self.length_m}

    def diagnostics(self, point, rows):
        rho = self.material.rho_e
        area = np.pi * self.radius_m**2
        ends = {"top": ("top", self.voltage_V), "bottom": ("bottom", 0.0)}
        p = point.p
        container, domain, graph, sol = p.container, p.domain, p.graph, p.solution
        model = p.model
        rbar = domain.rbar
        r_th = rho * (self.length_m - 2 * rbar) / area
        # the model's own electrodes: the end faces themselves where it knows their areas (reference: the
        # whole rod), the touching elements otherwise (reference: the paper's, between their mean planes)
        faces = bool(graph.faces)
        refer(rows, {"resistance_ohm": rho * self.length_m / area if faces else r_th})
        bot, top = on_face(domain, container, "bottom"), on_face(domain, container, "top")
        touching = solve_network(graph, rho, electrodes(graph, domain, container, ends, "touching")) if faces else sol
        gap_bot = float(np.mean(domain.x[bot, 2]))
        gap_top = float(np.mean(self.length_m - domain.x[top, 2]))
        l_eff = self.length_m - gap_bot - gap_top
        q = quality(domain, container, samples=100_000)
        i, j = graph.pairs.T
        zi, zj = domain.x[i, 2] - self.length_m / 2, domain.x[j, 2] - self.length_m / 2
        cross = zi * zj < 0
        t = zi[cross] / (zi[cross] - zj[cross])  # where the branch meets the mid-plane
        pm = domain.x[i[cross]] + t[:, None] * (domain.x[j[cross]] - domain.x[i[cross]])
        flux = sol.branch_current_A[cross] * np.sign(zi[cross])  # current towards -z (top is at 1 V)
        ring = np.hypot(pm[:, 0], pm[:, 1]) > self.radius_m - 2 * rbar
        share = float(flux[ring].sum() / flux.sum())
        area_share = 1.0 - ((self.radius_m - 2 * rbar) / self.radius_m) ** 2
        j_core = float(flux[~ring].sum()) / (np.pi * (self.radius_m - 2 * rbar) ** 2)
        j_theory = self.voltage_V / (rho * (self.length_m - 2 * rbar))
        rows += [row("resistance_ohm[touching]", touching.resistance_ohm, r_th),
                row("resistance_ohm@offset", touching.resistance_ohm, rho * l_eff / area),
                row("electrode_gap_m", 0.5 * (gap_bot + gap_top), rbar),
                row("electrode_elements", len(bot) + len(top)),
                row("coordination_mean", q["coordination_mean"]),
                row("fraction", q["fraction"]),
                row("fraction_core", q["fraction_core"]),
                row("current_share@wall", share, area_share),
                row("current_density_A_m2@core", j_core, j_theory)]
        for gap in (0.01, 0.02) if not faces else ():  # (dem-laguerre's cells do not depend on the bonds)
            d = domain.with_contacts(gap)
            g = build(d, model, container)
            r_gap = solve_network(g, rho, electrodes(g, d, container, ends, "touching")).resistance_ohm
            rows.append(row(quantities.name("resistance_ohm", at=f"gap={gap:g}"), r_gap, r_th))
        return rows

    def report_sections(self, df, outdir) -> str:
        from workbench.scene.report import sections

        return self._error_parts(df) + sections(self, df, outdir, parts=("field", "files"))

    def _error_parts(self, df) -> str:
        d = df[df.model == "dem-paper"]
        if d.empty:
            return ""
        out = ["## What dem-paper's error is made of", "",
               "Mean over seeds, signed errors in % (value / reference - 1):", "",
               "| N | vs paper's R_th | vs R with measured electrode planes | mean electrode gap / rbar "
               "| R, gap = 0.01 | R, gap = 0.02 | coordination | fraction (core) | wall ring: current / area share "
               "| core current density vs theory |",
               "|---|---|---|---|---|---|---|---|---|---|"]
        for n, g in d.groupby("n_target"):
            def m(q, col="rel_error", g=g):
                return g[g.quantity == q][col].mean()
            out.append(f"| {n} | {100 * m('resistance_ohm[touching]'):+.2f} | "
                       f"{100 * m('resistance_ohm@offset'):+.2f} | "
                       f"{m('electrode_gap_m', 'value') / m('rbar_m', 'value'):.3f} | "
                       f"{100 * m('resistance_ohm@gap=0.01'):+.2f} | {100 * m('resistance_ohm@gap=0.02'):+.2f} | "
                       f"{m('coordination_mean', 'value'):.2f} | {m('fraction', 'value'):.3f} "
                       f"({m('fraction_core', 'value'):.3f}) | "
                       f"{m('current_share@wall', 'value'):.3f} / {m('current_share@wall', 'reference'):.3f} | "
                       f"{100 * m('current_density_A_m2@core'):+.2f} |")
        return "\n".join(out) + "\n"


CASE = RodCase(name="rod", title="Uniform field: equivalent resistance of a rod (paper 3.1, table III)",
               description=__doc__, solid=BuiltinSolid("rod"), material=STEEL_304L,
               electrodes={"top": Electrode("top", potential_V=1.0), "bottom": Electrode("bottom", potential_V=0.0)},
               sweep=Sweep(sizes=(1000, 2000, 5000, 10000, 20000), seeds=(1, 2, 3),
                           models=("dem-paper", "dem-laguerre")),
               fem=FemPlan(orders=()))  # the references are exact: no FEM
