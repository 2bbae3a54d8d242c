"""Joule heating in a uniform field: the rod heated at 1 V (paper section 3.3, fig. 11).

The rod of section 3.1 (r = 1 mm, l = 5 mm, AISI 304L: rho_e 0.73e-6 ohm m, rho_c 7900 kg/m^3,
c 500 J/(kg K)), 1 V across the end faces, eta = 1, adiabatic, heated for t = 0.01 s from 293.15 K.  The
electrodes are each model's own (``dem.electrodes``, rule "auto"): ``dem-paper`` imposes the potentials on
the elements touching the end faces (the paper's rule: the heated length is then ``l - 2 rbar`` short of
the theory's ``l``); ``dem-laguerre`` on the end faces themselves (the Joule power of a face branch heats
its cell).

Physics: electrical + thermal, *conduction off*.  The field is uniform, so conduction carries no net heat
across any section and cannot change the heat content; the paper solves the electrical network once and
heats each element by eq. 13 (``dT_i = q_i f_vi t / (rho_c c V_i)``), as done here: ``dem.thermal.simulate(
conduction=False)`` integrates ``C dT/dt = q`` exactly in closed form, no stepping.  (Conduction would only
even out the element-to-element scatter of the rise, see below.)

Reference (the paper's theory, eq. 13 with ``f_v = 1`` for the whole rod):
``dT_th(t) = (V^2 / R_th) t / (rho_c c Vol)``, ``R_th = rho_e l / (pi r^2)``, ``Vol = pi r^2 l``, i.e.
``dT_th = t V^2 / (rho_e rho_c c l^2)`` = 138.72 K at 0.01 s.  (The full length l, not ``l - 2 rbar``:
the heat theory is that of the whole bar; ``R_th Vol = rho_e l^2``.)

Compared quantity (``temperature_rise_K@mean_weighted``, the headline): the heat-capacity-weighted mean
rise of the elements, ``sum_i C_i dT_i / sum_i C_i`` with ``C_i = rho_c c V_i / f_vi`` (eq. 13).  Why this
mean: it is the DEM's heat content divided by its heat capacity, the one DEM temperature the energy-balance
theory speaks of; it is exactly ``V I t / sum_i C_i``, so its error factors into

    (1 + err) = (R_th / R_DEM) x (rho_c c Vol / sum_i C_i)

(the network's resistance error, and the volume-fraction error of ``sum V_i / f_vi`` against the rod's
volume), both listed per point.  Also reported:

- ``temperature_rise_K@mean_arithmetic``: the plain mean of the element rises; it is higher because the rise
  ``q_i / C_i`` scatters by ~40 % between elements (``temperature_rise_spread`` = std / mean) and correlates
  with small ``C_i`` (wall elements with ``f = 2`` have half the volume and heat faster);
- ``temperature_rise_K@mean_weighted_vs_dem_power``: the weighted mean against eq. 13 with ``f_v = 1`` and
  the DEM's own power ``V I`` (``V I t / (rho_c c Vol)``): only the volume-fraction factor is left;
- ``temperature_K@mean_arithmetic_absolute``: the arithmetic mean in kelvin (T0 = 293.15 K) against
  ``T0 + dT_th``: a relative error of an absolute temperature, which is how a "1.4 %" on fig. 11 could also
  have been read;
- ``heat_stored_J`` against ``V I t`` (energy conservation, to round-off), ``energy_error`` (the engine's
  own balance), ``history:*`` rows (t = 0 ... 0.01 s every 1 ms, with the theory as reference) for the plot.
"""

from __future__ import annotations

import numpy as np

from common.thermal import ROOM_TEMPERATURE_K
from dem import thermal as th
from materials import STEEL_304L
from workbench import quantities
from workbench.case import refer, row
from workbench.scene import BuiltinSolid, Electrode, FemPlan, Joule, Scene, Sweep

T0 = ROOM_TEMPERATURE_K  # initial temperature [K]


class JouleRodCase(Scene):
    """The heated rod as a scene (electrodes, Joule heating without conduction, the FEM reference, the field
    comparison) plus the readings of the paper's 1.4 % of the module docstring."""

    paper = {"temperature_rise_K@mean_weighted": {5000: [0.014]}}
    paper_note = ("Paper fig. 11: 'about 1.4 %' between DEM and theory, one 5000-element domain; which DEM "
                  "temperature (and whether the error is of the rise or of the absolute temperature) is not "
                  "said: see the table of candidate readings below.")
    field_point = ("dem-paper", 5000, 1)
    radius_m, length_m, voltage_V = 1e-3, 5e-3, 1.0

    @property
    def t_end_s(self) -> float:
        return self.joule.t_end_s

    def theory_rise(self, t):
        """``t V^2 / (rho_e rho_c c l^2)`` [K] (eq. 13, f_v = 1, whole rod)."""
        m = self.material
        return self.joule.eta * np.asarray(t) * self.voltage_V**2 / (m.rho_e * m.rho_c * m.c * self.length_m**2)

    def exact_fields(self, x):
        """The continuum's fields: ``V z / l`` and the uniform rise of eq. 13 (no FEM is needed)."""
        x = np.asarray(x)
        return {"potential_V": self.voltage_V * x[:, 2] / self.length_m,
                "temperature_rise_K": np.full(len(x), float(self.theory_rise(self.t_end_s)))}

    def exact_scales(self) -> dict:
        return {"temperature_rise_K": float(self.theory_rise(self.t_end_s))}

    def diagnostics(self, point, rows):
        p, res = point.p, point.thermal
        graph, sol = p.graph, p.solution
        mat = self.material
        vol = np.pi * self.radius_m**2 * self.length_m
        r_th = self.material.rho_e * self.length_m / (np.pi * self.radius_m**2)
        power = self.joule.eta * self.voltage_V * sol.electrode_current_A["top"]  # V I [W]
        cap = float(np.sum(th.heat_capacity(graph, mat)))
        rise = res.temperature_K - T0
        wmean, amean = res.mean_weighted_K[-1] - T0, res.mean_K[-1] - T0
        d_th = float(self.theory_rise(self.t_end_s))
        d_dem_power = power * self.t_end_s / (mat.rho_c * mat.c * vol)
        refer(rows, {"temperature_rise_K@mean_weighted": d_th, "resistance_ohm": r_th,
                     "heat_stored_J": power * self.t_end_s})
        rows += [row("temperature_rise_K@mean_arithmetic", amean, d_th),
                 row("temperature_rise_K@mean_weighted_vs_dem_power", wmean, d_dem_power),
                 row("temperature_K@mean_arithmetic_absolute", amean + T0, d_th + T0),
                 row("temperature_K@mean_weighted_absolute", wmean + T0, d_th + T0),
                 row("heat_capacity_J_per_K", cap, mat.rho_c * mat.c * vol),
                 row("temperature_rise_spread", float(rise.std() / rise.mean())),
                 row("temperature_rise_K@min", float(rise.min()), d_th)]
        refer(rows, {"temperature_rise_K@max": d_th})  # the scene's own row: the hottest element
        for r in rows:  # the history of the weighted mean: the theory is its reference (t > 0)
            if r["quantity"] == quantities.history("temperature_rise_K", at="mean_weighted") and r["t_s"] > 0:
                refer([r], {r["quantity"]: float(self.theory_rise(r["t_s"]))})
        rows += [row(quantities.history("temperature_rise_K", at="mean_arithmetic"), v - T0,
                     float(self.theory_rise(t)) if t > 0 else None, t_s=float(t))
                 for t, v in zip(res.times_s, res.mean_K, strict=True)]
        return rows

    def report_sections(self, df, outdir) -> str:
        from workbench.scene.report import sections

        return self._own_sections(df, outdir) + sections(self, df, outdir, parts=("field", "files"))

    def _own_sections(self, df, outdir) -> str:
        from workbench.plots import history_plot

        d = df[df.model == "dem-paper"]
        if d.empty:
            return ""

        def val(q, col="value"):
            return d[d.quantity == q].set_index(["n_target", "seed"])[col]

        out = ["## What is compared, per packing", "",
               f"Theory: eq. 13 with f_v = 1 for the whole rod, dT = t V^2 / (rho_e rho_c c l^2) = "
               f"{float(self.theory_rise(self.t_end_s)):.2f} K at {self.t_end_s:g} s.  Signed errors in %.", "",
               "| N | seed | weighted mean rise (K) | error (%) | arithmetic mean rise (K) | error (%) "
               "| R_th / R_DEM - 1 (%) | Vol / sum(V_i/f_vi) - 1 (%) | weighted vs DEM power (%) "
               "| arithmetic, absolute K (%) | element spread (std/mean) | min..max rise (K) |",
               "|---|---|---|---|---|---|---|---|---|---|---|---|"]
        w, a = val("temperature_rise_K@mean_weighted"), val("temperature_rise_K@mean_arithmetic")
        we, ae = (val("temperature_rise_K@mean_weighted", "rel_error"),
                  val("temperature_rise_K@mean_arithmetic", "rel_error"))
        rr, cr = val("resistance_ohm", "rel_error"), val("heat_capacity_J_per_K", "rel_error")
        wd = val("temperature_rise_K@mean_weighted_vs_dem_power", "rel_error")
        aa = val("temperature_K@mean_arithmetic_absolute", "rel_error")
        sp, mn, mx = val("temperature_rise_spread"), val("temperature_rise_K@min"), val("temperature_rise_K@max")
        for key in w.index:
            out.append(f"| {key[0]} | {key[1]} | {w[key]:.2f} | {100 * we[key]:+.2f} | {a[key]:.2f} | "
                       f"{100 * ae[key]:+.2f} | {100 * (1 / (1 + rr[key]) - 1):+.2f} | "
                       f"{100 * (1 / (1 + cr[key]) - 1):+.2f} | {100 * wd[key]:+.2f} | {100 * aa[key]:+.2f} | "
                       f"{sp[key]:.3f} | {mn[key]:.1f}..{mx[key]:.1f} |")
        es, eh = val("energy_error"), val("heat_stored_J", "rel_error")
        out += ["", "The weighted-mean error is the product of the two factors beside it "
                "(resistance and heat capacity): `(1 + err) = (R_th / R_DEM) (rho_c c Vol / sum C_i)`; against "
                "eq. 13 with the DEM's own power `V I` only the heat-capacity factor is left (the two columns "
                "are equal by construction).  Candidate readings of the paper's 1.4 %: that one "
                f"({100 * np.min(np.abs(wd)):.2f} ... {100 * np.max(np.abs(wd)):.2f} % here), or the "
                "arithmetic mean as an absolute temperature "
                f"({100 * np.min(np.abs(aa)):.2f} ... {100 * np.max(np.abs(aa)):.2f} %); the rise itself, "
                f"weighted, is {100 * np.min(np.abs(we)):.2f} ... {100 * np.max(np.abs(we)):.2f} % off.", "",
                f"Energy conservation: max |stored - V I t| / (V I t) = {np.max(np.abs(eh.to_numpy())):.1e}; "
                f"the engine's balance error {np.max(es.to_numpy()):.1e}.", ""]
        h = d[quantities.parsed(d.quantity).family == ("history",)]
        curves = []
        for k, ((_, seed), g) in enumerate(h.groupby(["n_target", "seed"])):
            for q, ls in (("mean_weighted", "-"), ("mean_arithmetic", "--")):
                gq = g[g.quantity == quantities.history("temperature_rise_K", at=q)].sort_values("t_s")
                curves.append((f"DEM {q.replace('mean_', '')} mean, seed {seed}", gq.t_s, gq.value + T0,
                               {"color": f"C{k}", "ls": ls, "marker": "o", "ms": 3}))
        t = np.linspace(0, self.t_end_s, 11)
        curves.append(("theory (eq. 13, f_v = 1)", t, self.theory_rise(t) + T0, {"color": "k", "lw": 2}))
        history_plot(outdir / "temperature_history.png", curves, "time (ms)", "temperature (K)",
                     title=self.title)
        out += ["## Temperature against time (fig. 11)", "", "![temperature history](temperature_history.png)", ""]
        c = quantities.stages(d).groupby("stage").value.mean()
        out += ["## Cost", "", "Mean wall time per point (s): " +
                ", ".join(f"{stage} {v:.2f}" for stage, v in c.items()) +
                f"; whole point {d[d.quantity == 'temperature_rise_K@mean_weighted'].wall_s.mean():.2f}.", ""]
        return "\n".join(out) + "\n"


CASE = JouleRodCase(
    name="joule-rod", title="Joule heating in a uniform field: the rod at 1 V (paper 3.3, fig. 11)",
    description=__doc__, solid=BuiltinSolid("rod"), material=STEEL_304L,
    electrodes={"top": Electrode("top", potential_V=1.0), "bottom": Electrode("bottom", potential_V=0.0)},
    # conduction off: the uniform field needs none (see the docstring)
    joule=Joule(t_end_s=0.01, T0_K=T0, eta=1.0, conduction=False),
    sweep=Sweep(sizes=(5000,), seeds=(1, 2, 3), models=("dem-paper", "dem-laguerre")), solver="direct",
    fem=FemPlan(orders=()))  # the references are the theory's: no FEM
