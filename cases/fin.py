"""A Joule-heated fin: the paper's rod held at T0 at both ends, cooled by convection on its side.

The rod of section 3.1 (r = 1 mm, l = 5 mm, AISI 304L), 0.05 V across its end faces, both ends held at
T0 = 293.15 K, the side cooled by ``-lam dT/dn = h (T - T_inf)``, h = 1000 W/(m^2 K), T_inf = T0.  The steady
state is solved once (``dem.thermal.simulate_coupled(t_end_s=None)``; the FEM's ``solve_heat(t_end_s=None)``)
and the transient from T0 over 0.3 s (Crank-Nicolson, 30 steps: about half the slowest time constant, so
the rise is still far from steady).

Each model's boundaries (``dem.thermal.system``): ``dem-laguerre`` holds the end faces themselves and cools
the side through the exact area of the side in each clipped cell, ``g_i = a_i / (d_i / lam + 1 / h)``;
``dem-paper`` holds the elements touching the ends (the paper's rule) and shares the side's area between the
elements touching it in proportion to ``r_i^2``, ``g_i = h a_i``.

Reference: the 3-D FEM (curved P2, Robin on the side, Dirichlet on the ends; Richardson over three meshes).
The 1-D fin with a uniform source, ``-lam T'' + (2 h / r) (T - T_inf) = q``, ``q = V^2 / (rho_e l^2)``, gives
``theta(l/2) = q / (lam m^2) (1 - 1 / cosh(m l / 2))``, ``m^2 = 2 h / (lam r)``; it neglects the radial
profile, so it agrees with the 3-D solution only to O(Bi), ``Bi = h r / lam`` (0.067 here): both are in the
report (``fin_1d_rise_K@centre``, ``biot_number``).

Compared: the steady rise at the centre (``temperature_rise_K@centre``, the maximum by symmetry; the issue's
target: dem-laguerre within 0.5 % of the FEM at 5000 elements), the hottest element / node
(``temperature_rise_K@max``), the mean, the heat leaving (``heat_out_W``, equal to the Joule power at steady
state), and the transient's centre and mean rise at 0.3 s (``...[transient]``, with its history); the FEM's
steady centre rise with the side insulated (``...[insulated]``: what ignoring the convection would give).
"""

from __future__ import annotations

import math

import numpy as np

import dem
from common.thermal import ROOM_TEMPERATURE_K, Boundary, Drive, Stepping
from dem import thermal as th
from materials import STEEL_304L
from workbench import quantities
from workbench.case import row
from workbench.fields import point_value
from workbench.kinds import dem_rows
from workbench.scene import BuiltinSolid, Convection, Electrode, FemPlan, Joule, Measure, Scene, Sweep
from workbench.scene.points import FIT_RADIUS

T0 = ROOM_TEMPERATURE_K
CENTRE = (0.0, 0.0, 2.5e-3)


class FinCase(Scene):
    """The fin's steady state against the 3-D FEM and the 1-D closed form, and its transient."""

    paper = {"temperature_rise_K@centre": {}, "temperature_rise_K@centre[transient]": {}}
    paper_note = ("Not a case of the paper (its faces are insulated): the issue's target is dem-laguerre within "
                  "0.5 % of the FEM's steady maximum rise at 5000 elements.")
    radius_m, length_m = 1e-3, 5e-3
    transient_s, transient_steps = 0.3, 30

    @property
    def h(self) -> float:
        return self.joule.convection["side"].h_W_m2K

    @property
    def m_per_m(self) -> float:
        """The fin parameter ``m = sqrt(2 h / (lam r))`` [1/m]."""
        return math.sqrt(2 * self.h / (self.material.lam * self.radius_m))

    @property
    def biot(self) -> float:
        return self.h * self.radius_m / self.material.lam

    def fin_1d(self) -> float:
        """The 1-D fin's rise at mid-length [K]."""
        m, lam = self.material, self.material.lam
        v = self.electrodes["top"].potential_V - self.electrodes["bottom"].potential_V
        q = self.joule.eta * v * v / (m.rho_e * self.length_m**2)
        mm = self.m_per_m
        return q / (lam * mm * mm) * (1 - 1 / math.cosh(mm * self.length_m / 2))

    def _transient_rows(self, mean_rise, centre_rise, times, history) -> list[dict]:
        rows = [row("temperature_rise_K@mean_weighted[transient]", float(mean_rise)),
                row("temperature_rise_K@centre[transient]", float(centre_rise))]
        rows += [row(quantities.history("temperature_rise_K", at="mean_weighted[transient]"), float(v), t_s=float(t))
                 for t, v in zip(times, history, strict=True)]
        return rows

    def diagnostics(self, point, rows):
        p, j = point.p, self.joule
        graph, domain, box = p.graph, p.domain, p.container
        laguerre = bool(graph.faces)
        held = {f: (dem.face_electrode(graph, f) if laguerre else dem.on_face(domain, box, f), T)
                for f, T in j.fixed_K.items()}
        side = (dem.face_electrode(graph, "side") if laguerre
                else dem.face_patch(domain, box, "side", 2 * math.pi * self.radius_m * self.length_m))
        spec = {k: (e.face, e.value) for k, e in self.electrodes.items()}
        cooled = {"side": (side, self.h, j.convection["side"].T_inf_K)}
        res = th.simulate_coupled(graph, self.material, Drive(dem.electrodes(graph, domain, box, spec)),
                                  stepping=Stepping(t_end_s=self.transient_s,
                                                    dt_s=self.transient_s / self.transient_steps),
                                  boundary=Boundary(fixed=held, convection=cooled), T0_K=j.T0_K,
                                  recording=th.Recording(record_every=3),
                                  solvers=th.CoupledSolvers(network_method=self.solver))
        rise = res.temperature_K - j.T0_K
        centre = point_value(domain.x, rise, np.asarray(CENTRE), FIT_RADIUS * domain.rbar)["fit"]
        rows += self._transient_rows(res.mean_weighted_K[-1] - j.T0_K, centre, res.times_s,
                                     res.mean_weighted_K - j.T0_K)
        rows += [row("fin_1d_rise_K@centre", self.fin_1d()), row("biot_number", self.biot)]
        return rows

    def fem_diagnostics(self, fp, model, h, rows):
        from fem_reference import point_values, solve_heat

        j = self.joule
        heat = solve_heat(fp.cond, self.material, t_end_s=self.transient_s,
                          dt_s=self.transient_s / self.transient_steps, eta=j.eta, scheme="crank-nicolson",
                          T0_K=j.T0_K, fixed={k: (k, T) for k, T in j.fixed_K.items()},
                          convection={k: (k, c.h_W_m2K, c.T_inf_K) for k, c in j.convection.items()})
        centre = float(point_values(fp.cond.basis, heat.rise_K, np.array([CENTRE]))[0])
        extra = self._transient_rows(heat.mean_rise_K[-1], centre, heat.times_s, heat.mean_rise_K)
        # what ignoring the convection would give: the steady state with the side insulated
        insulated = solve_heat(fp.cond, self.material, eta=j.eta, T0_K=j.T0_K,
                               fixed={k: (k, T) for k, T in j.fixed_K.items()})
        extra.append(row("temperature_rise_K@centre[insulated]",
                         float(point_values(fp.cond.basis, insulated.rise_K, np.array([CENTRE]))[0])))
        for r in extra:
            r.update(n_elements=fp.cond.ndofs, wall_s=fp.wall_s)
        return rows + extra

    def report_sections(self, df, outdir) -> str:
        from workbench.scene.report import sections

        ref = df[df.model == "reference"].set_index("quantity").value
        out = ["## The fin against the 1-D closed form", "",
               f"Bi = h r / lam = {self.biot:.3f}; m l = {self.m_per_m * self.length_m:.2f}.  "
               f"Steady rise at the centre: 1-D fin {self.fin_1d():.4f} K"]
        if "temperature_rise_K@centre" in ref:
            out[-1] += (f", 3-D FEM {ref['temperature_rise_K@centre']:.4f} K: the 1-D form is "
                        f"{100 * (self.fin_1d() / ref['temperature_rise_K@centre'] - 1):+.2f} % off, of the order "
                        "of Bi (it takes the section isothermal).")
        if "temperature_rise_K@centre[insulated]" in ref and "temperature_rise_K@centre" in ref:
            k = ref["temperature_rise_K@centre[insulated]"]
            out[-1] += (f"  Ignoring the convection (the side insulated) the FEM gives {k:.4f} K, "
                        f"{100 * (k / ref['temperature_rise_K@centre'] - 1):+.1f} %.")
        d = df[dem_rows(df)]
        out += ["", "| model | N | centre, steady (%) | max, steady (%) | mean, steady (%) | heat out (%) "
                "| centre, 0.3 s (%) | mean, 0.3 s (%) |", "|---|---|---|---|---|---|---|---|"]
        cols = ("temperature_rise_K@centre", "temperature_rise_K@max", "temperature_rise_K@mean_weighted",
                "heat_out_W", "temperature_rise_K@centre[transient]", "temperature_rise_K@mean_weighted[transient]")
        for (model, n), g in d.groupby(["model", "n_target"]):
            e = g.groupby("quantity").rel_error.mean()
            out.append(f"| {model} | {n} | " + " | ".join(f"{100 * e.get(c, float('nan')):+.3f}" for c in cols) + " |")
        out += ["", "Signed errors against the FEM (Richardson), means over the seeds.", ""]
        return "\n".join(out) + "\n" + sections(self, df, outdir, parts=("fem", "field", "files"))


CASE = FinCase(
    name="fin", title="A Joule-heated fin: the rod held at both ends, cooled on its side",
    description=__doc__, solid=BuiltinSolid("rod"), material=STEEL_304L,
    electrodes={"top": Electrode("top", potential_V=0.05), "bottom": Electrode("bottom", potential_V=0.0)},
    joule=Joule(t_end_s=None, steady=True, T0_K=T0, fixed_K={"top": T0, "bottom": T0},
                convection={"side": Convection(1000.0, T0)}),
    measure=Measure(points={"centre": CENTRE}),
    sweep=Sweep(sizes=(2000, 5000), seeds=(1, 2, 3), models=("dem-paper", "dem-laguerre")),
    fem=FemPlan(orders=(2,), h_m={2: (0.5e-3, 0.35e-3, 0.25e-3)}))
