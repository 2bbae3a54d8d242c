"""Joule heating with a resistivity that rises with temperature: the paper's rod, voltage- and current-driven.

The rod of section 3.1 (r = 1 mm, l = 5 mm), AISI 304L with ``rho_e(T) = rho_0 (1 + a (T - T0))``,
``rho_0 = 0.73e-6 ohm m``, ``a = 0.4 / 480 = 8.33e-4 /K`` (+40 % between 20 and 500 C; ``materials.
STEEL_304L_RHO_T``), adiabatic, heated for 0.01 s from T0 = 293.15 K, with conduction (a uniform field stays
uniform, so conduction only evens out the elements' scatter), Crank-Nicolson, 20 steps, the network re-solved
as the rod heats (``dem.thermal.simulate_coupled``).

Closed forms (uniform field, adiabatic):

- voltage drive V: ``rho_c c dtheta/dt = V^2 / (l^2 rho(theta))``, so ``theta + a theta^2 / 2 =
  V^2 t / (l^2 rho_0 rho_c c)`` (row ``temperature_rise_K@mean_weighted``, V = 1 V);
- current drive I: ``rho_c c dtheta/dt = J^2 rho(theta)``, so ``theta = (exp(a J^2 rho_0 t / (rho_c c)) - 1) / a``,
  J = I / (pi r^2) (rows ``...[current]``; I = 1 V / R_0 = 860.7 A, the voltage drive's initial current), and
  the potential found ``V(t) = I R_0 (1 + a theta)`` (``potential_V@top[current]``).  A positive feedback:
  the power ``I^2 R(T)`` grows with the temperature.

Each DEM point also runs the constant-property model (``rho_0`` throughout) on the same packing
(``...[constant]``, against the coupled closed form): the error ignoring the coupling would make.  The
DEM temperature compared is the heat-capacity-weighted mean rise (``reports/joule-rod``: the one DEM temperature
the energy balance speaks of).  No FEM: the references are exact.
"""

from __future__ import annotations

import math

import numpy as np
from scipy.optimize import brentq

import dem
from common.thermal import ROOM_TEMPERATURE_K, Coupling, Drive, Stepping
from dem import thermal as th
from materials import STEEL_304L_RHO_T
from workbench import quantities
from workbench.case import refer, row
from workbench.kinds import dem_rows
from workbench.scene import BuiltinSolid, Electrode, FemPlan, Joule, Scene, Sweep

T0 = ROOM_TEMPERATURE_K
TIME_STEPS = (5, 10, 20, 40)  # steps of the time-order runs
TIME_FINE = 160  # the steps of their yardstick


def volts_spec(scene, graph, domain, box) -> dict:
    """The scene's voltage electrodes, each model's own way."""
    return dem.electrodes(graph, domain, box, {k: (e.face, e.value) for k, e in scene.electrodes.items()})


class JouleRodCoupledCase(Scene):
    """The coupled rod against its closed forms, both drives, and the constant-property model beside it."""

    paper = {"temperature_rise_K@mean_weighted": {}, "temperature_rise_K@mean_weighted[current]": {}}
    paper_note = ("Not a case of the paper (its properties are constant): the issue's target is dem-laguerre "
                  "within 0.1 % of the closed forms at 5000 elements, for both drives.")
    field_point = ("dem-laguerre", 5000, 1)
    radius_m, length_m, voltage_V = 1e-3, 5e-3, 1.0
    time_order = True  # measure the coupled scheme's time order
    #: the seeds whose points measure it: a property of the scheme on the network, the seeds' errors agree to
    #: 1-20 % of the error itself (the same order), and it is most of a point's time
    time_order_seeds = (1,)

    @property
    def alpha_per_K(self) -> float:
        return self.material.rho_e.alpha_per_K

    @property
    def rho0(self) -> float:
        return float(self.material.value("rho_e", T0))

    @property
    def current_A(self) -> float:
        """The current drive: the voltage drive's initial current ``V / R_0`` [A]."""
        return self.voltage_V * math.pi * self.radius_m**2 / (self.rho0 * self.length_m)

    def voltage_rise(self, t) -> float:
        """Root of ``theta + a theta^2 / 2 = V^2 t / (l^2 rho_0 rho_c c)`` [K]."""
        m, a = self.material, self.alpha_per_K
        k = self.joule.eta * self.voltage_V**2 * t / (self.length_m**2 * self.rho0 * m.rho_c * m.c)
        return brentq(lambda x: x + a * x * x / 2 - k, 0.0, max(k, 1e-300)) if k > 0 else 0.0

    def current_rise(self, t) -> float:
        """``(exp(a J^2 rho_0 t / (rho_c c)) - 1) / a`` [K]."""
        m, a = self.material, self.alpha_per_K
        J = self.current_A / (math.pi * self.radius_m**2)
        return math.expm1(a * self.joule.eta * J * J * self.rho0 * t / (m.rho_c * m.c)) / a

    def exact_fields(self, x):
        x = np.asarray(x)
        return {"potential_V": self.voltage_V * x[:, 2] / self.length_m,
                "temperature_rise_K": np.full(len(x), self.voltage_rise(self.joule.t_end_s))}

    def exact_scales(self) -> dict:
        return {"temperature_rise_K": self.voltage_rise(self.joule.t_end_s)}

    def diagnostics(self, point, rows):
        j, t_end = self.joule, self.joule.t_end_s
        p = point.p
        graph, domain, box = p.graph, p.domain, p.container
        theta_v, theta_i = self.voltage_rise(t_end), self.current_rise(t_end)
        r0 = self.rho0 * self.length_m / (math.pi * self.radius_m**2)
        refer(rows, {"temperature_rise_K@mean_weighted": theta_v, "resistance_ohm": r0 * (1 + self.alpha_per_K
                                                                                          * theta_v)})
        hist = quantities.history("temperature_rise_K", at="mean_weighted")
        for r in rows:
            if r["quantity"] == hist and r["t_s"] > 0:
                refer([r], {hist: self.voltage_rise(r["t_s"])})
        spec = dem.electrodes(graph, domain, box, {"top": ("top", self.current_A), "bottom": ("bottom", 0.0)})
        solvers = th.CoupledSolvers(network_method=self.solver)
        kw = {"stepping": Stepping(t_end_s=t_end, dt_s=j.dt_s or t_end / 20, scheme=j.scheme), "eta": j.eta,
              "T0_K": T0, "solvers": solvers, "coupling": Coupling(coupling_rtol=j.coupling_rtol)}
        cur = th.simulate_coupled(graph, self.material, Drive({"bottom": spec["bottom"]}, {"top": spec["top"]}), **kw)
        v_top = cur.network.electrode_potential_V["top"]
        rows += [row("temperature_rise_K@mean_weighted[current]", float(cur.mean_weighted_K[-1] - T0), theta_i),
                 row("potential_V@top[current]", float(v_top), self.current_A * r0 * (1 + self.alpha_per_K * theta_i)),
                 row("network_solves[current]", cur.coupling["network_solves"]),
                 row("energy_error[current]", cur.energy_error)]
        rows += [row(quantities.history("temperature_rise_K", at="mean_weighted[current]"), float(v - T0),
                     self.current_rise(t) if t > 0 else None, t_s=float(t))
                 for t, v in zip(cur.times_s, cur.mean_weighted_K, strict=True)]
        # the time order: the voltage drive at 5, 10, 20 and 40 steps against 160 (the same network), both
        # implicit schemes, the properties at T* converged (coupling_rtol 1e-12)
        if self.time_order and domain.meta.get("seed") in self.time_order_seeds:
            for scheme in ("crank-nicolson", "backward-euler"):
                runs = {k: th.simulate_coupled(graph, self.material, Drive(volts_spec(self, graph, domain, box)),
                                               stepping=Stepping(t_end_s=t_end, dt_s=t_end / k, scheme=scheme),
                                               coupling=Coupling(coupling_rtol=1e-12), solvers=solvers,
                                               T0_K=T0).mean_weighted_K[-1]
                        for k in (*TIME_STEPS, TIME_FINE)}
                fine = runs[TIME_FINE] - T0
                rows += [row(quantities.name("time_error", at=f"steps={k}", variant=scheme),
                             (runs[k] - T0 - fine) / fine) for k in TIME_STEPS]  # signed
        # the constant-property model on the same packing, against the coupled closed forms
        frozen = self.material.at(T0)
        volts = volts_spec(self, graph, domain, box)
        for drive, exact, pot, drv in (("constant", theta_v, volts, None),
                                       ("current,constant", theta_i, {"bottom": spec["bottom"]}, {"top": spec["top"]})):
            const = th.simulate_coupled(graph, frozen, Drive(pot, drv), **kw)
            rows.append(row(f"temperature_rise_K@mean_weighted[{drive}]", float(const.mean_weighted_K[-1] - T0),
                            exact))
        return rows

    def report_sections(self, df, outdir) -> str:
        from workbench.scene.report import sections

        d = df[dem_rows(df)]
        t_end = self.joule.t_end_s
        out = ["## Coupled against constant properties", "",
               f"Closed forms at t = {t_end:g} s: voltage drive {self.voltage_rise(t_end):.3f} K, "
               f"current drive ({self.current_A:.1f} A) {self.current_rise(t_end):.3f} K; constant "
               f"properties would give {self._constant_rise():.3f} K for both.  Mean signed "
               "error over the seeds (%):", "",
               "| model | N | voltage, coupled | current, coupled | voltage, constant properties "
               "| current, constant properties | network solves a run |", "|---|---|---|---|---|---|---|"]
        for (model, n), g in d.groupby(["model", "n_target"]):
            e = g.groupby("quantity").rel_error.mean()
            v = g.groupby("quantity").value.mean()
            out.append(f"| {model} | {n} | {100 * e['temperature_rise_K@mean_weighted']:+.3f} | "
                       f"{100 * e['temperature_rise_K@mean_weighted[current]']:+.3f} | "
                       f"{100 * e['temperature_rise_K@mean_weighted[constant]']:+.2f} | "
                       f"{100 * e['temperature_rise_K@mean_weighted[current,constant]']:+.2f} | "
                       f"{v.get('network_solves', float('nan')):.0f} |")
        out += ["", "The constant-property columns are the error of ignoring the coupling (the same packing, "
                "rho_0 throughout); the coupled columns, the DEM's own.", ""]
        out += self._time_order(d)
        return "\n".join(out) + "\n" + sections(self, df, outdir, parts=("field", "history", "files"))

    def _time_order(self, d) -> list[str]:
        """The measured time order of the coupled scheme: error against 160 steps, seed means."""
        p = quantities.parsed(d.quantity)
        keep = (p.figure == "time_error").to_numpy()
        if not keep.any():
            return []
        t = d[keep].assign(scheme=p.variant[keep].to_numpy(),
                           steps=p["at"][keep].str.removeprefix("steps=").astype(float).to_numpy())
        out = ["## Time order of the coupled scheme", "",
               f"The voltage drive at {', '.join(map(str, TIME_STEPS))} steps against {TIME_FINE} steps on the same "
               "network (properties and source at T*, converged): signed relative error of the weighted mean rise "
               f"(seeds {', '.join(map(str, self.time_order_seeds))}), and the observed order from successive "
               "differences, log2((e_k - e_2k) / (e_2k - e_4k)), which the yardstick's own error does not bias.", "",
               "| model | N | scheme | " + " | ".join(f"{k} steps" for k in TIME_STEPS) + " | observed order |",
               "|---|---|---|" + "---|" * (len(TIME_STEPS) + 1)]
        for (model, n, scheme), g in t.groupby(["model", "n_target", "scheme"]):
            e = g.groupby("steps").value.mean().reindex([float(k) for k in TIME_STEPS]).to_numpy()
            de = np.diff(e)
            orders = np.log2(de[:-1] / de[1:])
            out.append(f"| {model} | {n} | {scheme} | " + " | ".join(f"{v:+.2e}" for v in e) + " | "
                       + ", ".join(f"{o:.2f}" for o in orders) + " |")
        return out + [""]

    def _constant_rise(self) -> float:
        m = self.material
        return self.joule.eta * self.voltage_V**2 * self.joule.t_end_s / (self.length_m**2 * self.rho0 * m.rho_c * m.c)


CASE = JouleRodCoupledCase(
    name="joule-rod-coupled", title="Joule heating with rho_e(T): the rod, voltage- and current-driven",
    description=__doc__, solid=BuiltinSolid("rod"), material=STEEL_304L_RHO_T,
    electrodes={"top": Electrode("top", potential_V=1.0), "bottom": Electrode("bottom", potential_V=0.0)},
    joule=Joule(t_end_s=0.01, T0_K=T0, scheme="crank-nicolson", dt_s=5e-4),
    sweep=Sweep(sizes=(2000, 5000), seeds=(1, 2, 3), models=("dem-paper", "dem-laguerre")),
    fem=FemPlan(orders=()))
