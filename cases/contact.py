"""Two bars of different metals pressed end to end: a contact resistance and a thermal contact conductance.

The bars of ``geometry.contact_bars``: radius 2.5 mm, copper for 0 <= z <= 10 mm, AISI 304L for 10 < z <=
20 mm, the joint at z = 10 mm with a specific contact resistance ``r_c = 1e-8 ohm m^2`` (a clean bolted
metal contact) and a thermal contact conductance ``h_c = 2e4 W/(m^2 K)``.  100 A enter through the top face
(a current-driven equipotential), the bottom face is grounded, both ends are held at T0 = 293.15 K, the side
is insulated; the steady state is solved once (``dem.thermal.simulate_coupled(t_end_s=None)``, the FEM's
``solve_heat(t_end_s=None)``).

Closed forms (the field is one-dimensional: the reference of every row, DEM and FEM):

- ``R = rho_1 l_1 / A + r_c / A + rho_2 l_2 / A``, the potential linear in each bar with the jump ``J r_c``
  at the joint (``J = I / A``);
- the temperature: ``-lam_k T'' = J^2 rho_k`` in each bar, ``T = T0`` at both ends; at the joint the contact
  heat ``J^2 r_c`` (per area) is released half on each side of the film, which carries the heat ``Q =
  h_c (T_1 - T_2)`` across (:func:`bars_temperature`): the temperature jump ``Q / h_c``.

Each model's bodies (:mod:`dem.bodies`): an element belongs to the bar its centre lies in; a branch across
the joint is its two parts in series with ``r_c / a_ij`` and ``1 / (h_c a_ij)``, ``a_ij`` its share of the
joint.  For ``dem-laguerre`` the shares add up to the joint's area exactly and R is exact (the patch test of
two bodies); its temperatures carry the error of the heat's placement at element centres.  The FEM (curved
P2) duplicates the nodes of the joint and couples its two sides by ``(1 / r_c) [V][v]`` and
``h_c [T][v]``; its fields are quadratic at most, so P2 is exact but for its faceting of the bars' round
side (isoparametric P2 triangles: a few 1e-4 of the section's area on these meshes).

Extremes, on every point (rows ``resistance_ohm@r_c=<value>`` and ``resistance_ohm@contrast=1e6``, each
against its closed form): the contact resistance from 1e-12 (a bonded joint) to 1e-3 ohm m^2 (a nearly open
one), and the steel bar 1e6 times as resistive as the copper one; ``energy_error`` at the nominal contact.
"""

from __future__ import annotations

import dataclasses
import math

import numpy as np

import dem
from common.thermal import ROOM_TEMPERATURE_K
from materials import COPPER, STEEL_304L, Bodies, Contact
from workbench.case import refer, row
from workbench.kinds import is_fem
from workbench.scene import BuiltinSolid, Electrode, FemPlan, Joule, Measure, Scene, Sweep

T0 = ROOM_TEMPERATURE_K
R_C, H_C, CURRENT = 1e-8, 2e4, 100.0
#: the contact resistances of the extreme study [ohm m^2]
R_C_SWEEP = (1e-12, 1e-10, 1e-8, 1e-6, 1e-4, 1e-3)
#: the resistivity contrast of the extreme study (the second bar's over the first's)
CONTRAST = 1e6
#: the electrodes of the extreme study (a resistance: any drive gives the same)
VOLTAGES = {"top": ("top", 1.0), "bottom": ("bottom", 0.0)}


def bars_resistance(rho_1: float, rho_2: float, r_c: float, l_1: float, l_2: float, area: float) -> float:
    """``rho_1 l_1 / A + r_c / A + rho_2 l_2 / A`` [ohm]."""
    return (rho_1 * l_1 + r_c + rho_2 * l_2) / area


def bars_temperature(z, l_1: float, length: float, lam_1: float, lam_2: float, q_1: float, q_2: float,
                     q_c: float, h_c: float, T0_K: float):
    """The steady temperature of two bars held at ``T0_K`` at z = 0 and z = length, joined at z = l_1.

    ``q_k`` [W/m^3] the uniform Joule source of bar k, ``q_c`` [W/m^2] the contact's, half released on each
    side of the film; ``h_c`` [W/(m^2 K)] (inf: continuous).  In bar 1 ``T = T0 + a_1 z - q_1 z^2 / (2 lam_1)``,
    in bar 2 ``T = T0 + a_2 y - q_2 y^2 / (2 lam_2)``, ``y = length - z``; the fluxes at the joint
    ``-lam_1 T_1' + q_c / 2 = Q = -lam_2 T_2' - q_c / 2`` (towards +z) and the film ``Q = h_c (T_1 - T_2)``.

    Returns ``(T [K] at z, the jump T_1 - T_2 at the joint [K], the flux Q across it [W/m^2], the maximum [K])``.
    """
    l_2 = length - l_1
    inv_h = 0.0 if math.isinf(h_c) else 1.0 / h_c
    a = np.array([[-lam_1, 0.0, -1.0], [0.0, lam_2, -1.0], [l_1, -l_2, -inv_h]])
    b = np.array([-q_1 * l_1 - q_c / 2, q_2 * l_2 + q_c / 2, q_1 * l_1**2 / (2 * lam_1) - q_2 * l_2**2 / (2 * lam_2)])
    a_1, a_2, flux = np.linalg.solve(a, b)

    def t1(s):
        return T0_K + a_1 * s - q_1 * s * s / (2 * lam_1)

    def t2(y):
        return T0_K + a_2 * y - q_2 * y * y / (2 * lam_2)

    z = np.asarray(z, dtype=float)
    T = np.where(z <= l_1, t1(z), t2(length - z))
    # the maximum: a quadratic's vertex where it lies inside its bar, else the ends of the bar
    cand = [t1(0.0), t1(l_1), t2(0.0), t2(l_2)]
    if q_1 > 0 and 0 < a_1 * lam_1 / q_1 < l_1:
        cand.append(t1(a_1 * lam_1 / q_1))
    if q_2 > 0 and 0 < a_2 * lam_2 / q_2 < l_2:
        cand.append(t2(a_2 * lam_2 / q_2))
    return T, float(flux * inv_h), float(flux), float(max(cand))


class ContactCase(Scene):
    """The two bars: every row against the closed forms (module docstring)."""

    paper = {"resistance_ohm": {}, "potential_jump_V@copper|steel": {}, "temperature_jump_K@copper|steel": {},
             "temperature_rise_K@max": {}}
    paper_note = ("Not a case of the paper (its motivation): the issue's target is dem-laguerre within 0.3 % on R "
                  "at 5000 elements; the reference is the closed form.")

    # -- the closed forms --------------------------------------------------------------------------------------
    @property
    def geometry(self) -> tuple[float, float, float]:
        """``(l_1, length, area)`` [m, m, m^2]."""
        s = self.solid_object()
        bar, first = s.base, s.bodies["copper"]  # the first bar: the solid inside a cylinder that ends at l_1
        return float(first.base[2] + first.length - bar.base[2]), float(bar.length), math.pi * bar.radius**2

    def _pair(self, bodies: Bodies | None = None):
        b = bodies or self.bodies
        m1, m2 = b.materials["copper"], b.materials["steel"]
        return m1, m2, b.contact("copper", "steel")

    def exact_resistance(self, bodies: Bodies | None = None) -> float:
        m1, m2, c = self._pair(bodies)
        l_1, length, area = self.geometry
        return bars_resistance(m1.rho_e, m2.rho_e, c.r_c_ohm_m2, l_1, length - l_1, area)

    def exact_temperature(self, z):
        m1, m2, c = self._pair()
        l_1, length, area = self.geometry
        j = CURRENT / area
        return bars_temperature(z, l_1, length, m1.lam, m2.lam, j * j * m1.rho_e, j * j * m2.rho_e,
                                j * j * c.r_c_ohm_m2, c.h_c_W_m2K, self.joule.T0_K)

    def exact_potential(self, z):
        m1, m2, c = self._pair()
        l_1, _, area = self.geometry
        j = CURRENT / area
        z = np.asarray(z, dtype=float)
        return np.where(z <= l_1, j * m1.rho_e * z, j * (m1.rho_e * l_1 + c.r_c_ohm_m2 + m2.rho_e * (z - l_1)))

    def exact_fields(self, x):
        z = np.asarray(x)[:, 2]
        return {"potential_V": self.exact_potential(z), "temperature_rise_K": self.exact_temperature(z)[0] - T0}

    def exact_scales(self) -> dict:
        return {"temperature_rise_K": self.exact_temperature(0.0)[3] - T0}

    def _references(self) -> dict:
        _, m2, c = self._pair()
        l_1, length, area = self.geometry
        _, jump, _, t_max = self.exact_temperature(0.0)
        ref = {"resistance_ohm": self.exact_resistance(), "potential_V@top": CURRENT * self.exact_resistance(),
               "potential_jump_V@copper|steel": -CURRENT * c.r_c_ohm_m2 / area,  # V_copper - V_steel < 0
               "temperature_jump_K@copper|steel": jump, "temperature_rise_K@max": t_max - T0,
               "interface_area_m2@copper|steel": area,
               "contact_power_W@copper|steel": CURRENT**2 * c.r_c_ohm_m2 / area}
        for k in self.measure.points:
            z = float(self.measure.points[k][2])
            ref[f"potential_V@{k}"] = float(self.exact_potential(z))
            ref[f"temperature_rise_K@{k}"] = float(self.exact_temperature(z)[0]) - T0
        for r_c in R_C_SWEEP:
            ref[f"resistance_ohm@r_c={r_c:g}"] = self.exact_resistance(self._with(r_c=r_c))
        ref[f"resistance_ohm@contrast={CONTRAST:g}"] = self.exact_resistance(self._with(contrast=CONTRAST))
        return ref

    def _with(self, r_c: float | None = None, contrast: float | None = None) -> Bodies:
        """The bodies with another contact resistance, or the steel bar ``contrast`` times the copper's
        resistivity."""
        m1, m2, c = self._pair()
        if contrast is not None:
            m2 = dataclasses.replace(m2, name=f"{m1.name} x {contrast:g}", rho_e=m1.rho_e * contrast)
        if r_c is not None:
            c = dataclasses.replace(c, r_c_ohm_m2=r_c)
        return Bodies({"copper": m1, "steel": m2}, {("copper", "steel"): c})

    # -- the points --------------------------------------------------------------------------------------------
    def diagnostics(self, point, rows):
        p = point.p
        graph, domain, box = p.graph, p.domain, p.container
        pot = dem.electrodes(graph, domain, box, VOLTAGES)
        for key, bodies in self._variants():
            g, mat = dem.join(graph, domain, bodies, self.body_regions())
            sol = dem.solve_network(g, mat.constant("rho_e"), pot, method=self.solver)
            rows.append(row(f"resistance_ohm@{key}", sol.resistance_ohm))
        return refer(rows, self._references())

    def _variants(self):
        for r_c in R_C_SWEEP:
            yield f"r_c={r_c:g}", self._with(r_c=r_c)
        yield f"contrast={CONTRAST:g}", self._with(contrast=CONTRAST)

    def fem_diagnostics(self, fp, model, h, rows):
        from fem_reference import solve_conduction

        order = int(model[-1])
        extra = []
        for key, bodies in self._variants():
            cond = solve_conduction(fp.path, bodies, VOLTAGES, order=order)
            extra.append(row(f"resistance_ohm@{key}", cond.resistance_ohm, n_elements=fp.cond.ndofs, wall_s=fp.wall_s))
        return refer(rows + extra, self._references())

    def reference_values(self, ref_df) -> dict:
        return {}  # every row carries the closed form

    @staticmethod
    def _points(df):
        """``((model, label), rows)``: each DEM model per size (the seeds together), the FEM per mesh."""
        for model, g in df[df.model != "reference"].groupby("model", sort=True):
            fem = is_fem(model)
            for key, gg in g.groupby("h_m" if fem else "n_target", sort=True):
                yield (model, f"h {1e3 * key:.2g} mm" if fem else str(key)), gg

    def report_sections(self, df, outdir) -> str:
        from workbench.scene.report import sections

        l_1, length, area = self.geometry
        _, jump, flux, t_max = self.exact_temperature(0.0)
        out = [f"Closed forms: R = {self.exact_resistance():.6e} ohm (of which r_c / A = "
               f"{R_C / area:.4e} ohm); at {CURRENT:g} A the potential jump at the joint {CURRENT * R_C / area:.4e} V, "
               f"the contact heat {CURRENT**2 * R_C / area:.4g} W, the heat flux across the film {flux:.4g} W/m^2, "
               f"the temperature jump {jump:.4f} K, the maximum rise {t_max - T0:.4f} K.", "",
               "## Against the closed forms", "",
               "| model | N or h | R (%) | V jump (%) | T jump (%) | max rise (%) | joint area (%) | energy error |",
               "|---|---|---|---|---|---|---|---|"]
        cols = ("resistance_ohm", "potential_jump_V@copper|steel", "temperature_jump_K@copper|steel",
                "temperature_rise_K@max", "interface_area_m2@copper|steel")
        for (model, label), g in self._points(df):
            e = g.groupby("quantity").rel_error.mean()
            v = g.groupby("quantity").value.max()
            out.append(f"| {model} | {label} | " + " | ".join(f"{100 * e.get(c, math.nan):+.4f}" for c in cols)
                       + f" | {v.get('energy_error', math.nan):.1e} |")
        out += ["", "Signed errors, means over the seeds (FEM: per mesh size); energy error: the largest.", "",
                "## Extremes: the contact resistance from a bonded joint to a nearly open one, a contrast of 1e6", "",
                "| model | N or h | " + " | ".join(f"r_c {r:g}" for r in R_C_SWEEP) + f" | contrast {CONTRAST:g} |",
                "|---" * (3 + len(R_C_SWEEP)) + "|"]
        keys = [f"resistance_ohm@r_c={r:g}" for r in R_C_SWEEP] + [f"resistance_ohm@contrast={CONTRAST:g}"]
        for (model, label), g in self._points(df):
            e = g.groupby("quantity").rel_error.agg(lambda s: s.abs().max())
            out.append(f"| {model} | {label} | " + " | ".join(f"{100 * e.get(k, math.nan):.2e}" for k in keys) + " |")
        out += ["", "Largest |error| of R over the seeds against the closed form (%); every solve converged (a "
                "resistance of NaN or inf would show here).", ""]
        return "\n".join(out) + "\n" + sections(self, df, outdir, parts=("declaration", "field", "files"))


CASE = ContactCase(
    name="contact", title="Two metals pressed end to end: contact resistance and thermal contact conductance",
    description=__doc__, solid=BuiltinSolid("contact-bars"),
    material=Bodies({"copper": COPPER, "steel": STEEL_304L}, {("copper", "steel"): Contact(R_C, H_C)}),
    electrodes={"top": Electrode("top", current_A=CURRENT), "bottom": Electrode("bottom", potential_V=0.0)},
    joule=Joule(t_end_s=None, steady=True, T0_K=T0, fixed_K={"top": T0, "bottom": T0}),
    measure=Measure(points={"first": (0.0, 0.0, 5e-3), "second": (0.0, 0.0, 15e-3)}),
    sweep=Sweep(sizes=(2000, 5000), seeds=(1, 2, 3), models=("dem-paper", "dem-laguerre")),
    fem=FemPlan(orders=(2,), h_m={2: (2e-3, 1.4e-3, 1e-3)}))
