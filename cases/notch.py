"""Joule heating at a constriction: the notched bar (paper section 3.3, figs. 10, 12-14).

Bar 7 x 1 x 1 mm (x, y, z) with two symmetric notches 0.5 mm long (3.25 <= x <= 3.75 mm) and 0.25 mm deep
cut into y = 0 and y = 1 mm: the notch section is 0.5 x 1 mm (``geometry.notch``, 6.75 mm^3; the
paper's ~7).  AISI 304L (rho_e 0.73e-6 ohm m, rho_c 7900 kg/m^3, c 500 J/(kg K), lambda 15 W/(m K)).
0 V on x = 0 ("left"), 1 V on x = 7 mm ("right"), each model's own way (``dem.electrodes``): ``dem-paper``
on the elements touching the faces (the paper's rule), ``dem-laguerre`` on the faces themselves (face
electrodes); eta = 1; every boundary adiabatic; 0.01 s of heating from 293.15 K.

Physics: electrical (solved once: the field does not change) + thermal *with conduction*: at the notch the
Joule source is concentrated and conduction carries heat out of it within 0.01 s (diffusion length
``sqrt(alpha t)`` = 0.19 mm, the notch's half-length is 0.25 mm), so it is on.  Time stepping: explicit
(forward Euler, eq. 16, as the paper) at ``dt = dt_monotone = min_i C_i / G_ii`` of the network, about 0.53 of
the stability limit ``dt_eigen = 2 / lambda_max(C^-1 G)`` (so stable and monotone; the steps per N are in the
table below).  Each point also computes the exact-in-time solution of the same network ODE
(``dem.thermal.exact_rise``, Krylov ``expm_multiply``) and records the explicit scheme's time error at the
notch (``time_error@notch``, first order in dt, dt ~ rbar^2; the table below gives it per N beside the
spatial error).

Compared, against FEM (curved P2, graded towards the 4 re-entrant edges, ``h_min = h / 4`` within 0.25 mm,
h = 0.2 / 0.14 / 0.1 mm, Crank-Nicolson dt = 1 ms; R: Richardson over the three, see
``fem_reference/README.md``; the sphere and slab means: the finest mesh, error estimate = its change from
h = 0.14 mm, because the region's edge cuts cells and the sequence is not smooth):

- ``resistance_ohm``: equivalent resistance between the electrodes (paper: 9.2 % at 5000 -> 6.7 % at 40000);
- ``temperature_rise_K@notch``: the rise after 0.01 s at the notch, DEM = the heat-capacity-weighted mean
  ``sum C_i dT_i / sum C_i`` over the elements whose centres lie within ``NOTCH_RADIUS`` = 0.2 mm of the
  notch centre (3.5, 0.5, 0.5) mm (how many, per N: the table below); FEM = the volume mean over the same
  sphere (quadrature points inside it).  A fixed physical region, so that one FEM value serves every N and
  the comparison is like for like (the FEM point value at the centre, recorded as
  ``temperature_rise_K@notch_point``, is ~2 % above the sphere mean: the rise peaks at the centre).  Also
  ``[arithmetic]``, the plain mean over the same elements.  Paper: 12 % (5000), 5.8 % (10000), ~7 % beyond;
- ``potential_gradient_V_per_m@notch+-0.1mm``: the least-squares slope dV/dx of the element potentials over the
  slab ``|x - 3.5 mm| <= 0.1 mm`` (DEM: element centres in it; FEM: the volume-weighted fit over the
  quadrature points in it).  The paper's window is +-2 rbar at N = 10000 (rbar 47 um): +-0.094 mm, so a
  fixed +-0.1 mm window is the paper's at N ~ 8000 and again serves every N with one FEM value.  Paper:
  DEM 14.5 % higher at N = 10000.  The per-N window ``+-2rbar`` is recorded too (``window_m`` column); its FEM
  value, which depends on the window, is interpolated in the report from the FEM slopes at 14 windows
  (``fem:potential_gradient_V_per_m@notch(window)`` rows), so its ``rel_error`` in results.csv stays empty;
- ``notch_slab_elements``: elements whose centres lie in the slab ``|x - 3.5 mm| <= 2 rbar`` (4 rbar thick;
  paper: 100 at 5000 -> 362 at 40000);
- ``profile:potential_V`` and ``profile:temperature_rise_K`` (rows with ``x_m``): volume-weighted bin means
  over 0.1 mm bins along x (all y, z), DEM elements and FEM quadrature points alike; the FEM line through
  (x, 0.5, 0.5) mm beside them (``[centreline]``), as in figs. 13-14.

Energy: ``heat_stored_J`` against ``V I t`` and the engine's ``energy_error`` (adiabatic: to round-off).
"""

from __future__ import annotations

import time
from pathlib import Path

import numpy as np

from common.thermal import ROOM_TEMPERATURE_K
from dem import thermal as th
from geometry import MM, notch
from materials import STEEL_304L
from workbench import pipeline, quantities
from workbench.case import Case, row
from workbench.fields import binned, slope
from workbench.kinds import dem_rows

T0 = ROOM_TEMPERATURE_K  # initial temperature [K]
NOTCH_X = 3.5 * MM
NOTCH_RADIUS = 0.2 * MM  # sphere of the notch temperature [m]
GRADIENT_HALF_WIDTH = 0.1 * MM  # the fixed slab of the notch gradient [m]
PROFILE_EDGES = np.linspace(0.0, 7.0 * MM, 71)  # 0.1 mm bins along x [m]
REGION_MEANS = ("temperature_rise_K@notch", "potential_gradient_V_per_m@notch+-0.1mm")  # finest mesh, not Richardson
FEM_WINDOWS = np.arange(20e-6, 150.1e-6, 10e-6)  # half-widths of the FEM gradients [m]
#: the FEM's gradient at the notch over each of FEM_WINDOWS (column window_m)
FEM_WINDOW_GRADIENT = quantities.name("potential_gradient_V_per_m", at="notch(window)", family="fem")


def _centreline(cond, heat, p0, p1, n: int):
    """FEM potential and temperature rise at ``n`` points from ``p0`` to ``p1``: ``(x [m], V, T)``.

    ``fem_reference.mesh._locate`` searches the 24 cells with the nearest centroids, which on the graded
    notch meshes misses the containing cell of a few interior points ("points outside the mesh"); those
    points are given NaN (and dropped from plots and fits) instead of failing the reference.
    """
    from fem_reference import line_points

    pts = line_points(p0, p1, n)
    try:
        return pts[:, 0], cond.probe(pts), heat.probe(pts)
    except ValueError:
        v, t = np.full(n, np.nan), np.full(n, np.nan)
        for k, p in enumerate(pts):
            try:
                v[k], t[k] = cond.probe(p[None])[0], heat.probe(p[None])[0]
            except ValueError:
                pass
        return pts[:, 0], v, t


def weighted_mean(values, weights, mask) -> float:
    return float(np.sum(weights[mask] * values[mask]) / np.sum(weights[mask]))


class NotchCase(Case):
    name = "notch"
    title = "Joule heating at a constriction: the notched bar (paper 3.3, figs. 12-14)"
    description = __doc__
    physics = frozenset({"electrical", "thermal"})
    conduction = True
    scheme = "explicit"
    material = STEEL_304L
    sizes = (5000, 10000, 20000, 40000)
    seeds = (1, 2, 3)
    models = ("dem-paper", "dem-laguerre")
    paper = {"resistance_ohm": {5000: [0.092], 40000: [0.067]},
             "temperature_rise_K@notch": {5000: [0.12], 10000: [0.058], 20000: [0.07], 40000: [0.07]},
             "potential_gradient_V_per_m@notch+-0.1mm": {10000: [0.145]}}
    paper_note = ("Paper fig. 12 and text: R error 9.2 % (5000) -> 6.7 % (40000); notch temperature 12 % "
                  "(5000), 5.8 % (10000), 'about 7 %' beyond (20000, 40000: read as 7 %); potential gradient "
                  "within +-2 rbar of the notch 14.5 % high (10000).  One domain per N; signs not given.")
    paper_slab = {5000: 100, 40000: 362}
    field_point = ("dem-paper", 10000, 1)
    # P1 and P2 mesh sweeps (the trade plot sets both beside the DEM); the reference value is P2's
    references = (tuple(("fem-p1", h * MM) for h in (0.2, 0.14, 0.1, 0.07))
                  + tuple(("fem-p2", h * MM) for h in (0.2, 0.14, 0.1)))
    voltage_V, t_end_s, eta, fem_dt_s = 1.0, 0.01, 1.0, 1e-3

    @property
    def electrodes(self) -> dict:
        """``{name: (face, volts)}``, for both engines."""
        return {"right": ("right", self.voltage_V), "left": ("left", 0.0)}

    # -- DEM ---------------------------------------------------------------------------------------------
    def run_point(self, model, n, seed, artifacts=None):
        solid = notch()
        p = pipeline.electrical(solid, model, n, seed, self.material.rho_e, self.electrodes)
        domain, graph, sol = p.domain, p.graph, p.solution
        t2 = time.perf_counter()
        mat = self.material
        system = th.thermal_system(graph, mat, th.joule_sources(graph, sol, self.eta), conduction=self.conduction)
        bounds = th.step_bounds(system, l_min=float(domain.bond_length().min()), material=mat)
        res = th.integrate(system, t_end_s=self.t_end_s, scheme=self.scheme, T0_K=T0, bounds=bounds,
                           record_every=10**9)
        t3 = time.perf_counter()
        exact = th.exact_rise(system, T0, [self.t_end_s])[0]
        p.stages_s.update(thermal=t3 - t2, exact_check=time.perf_counter() - t3)
        wall = p.elapsed_s()

        x, w, rbar = domain.x, graph.volume_m3, domain.rbar
        rise = res.temperature_K - T0
        sphere = np.linalg.norm(x - solid.probes["notch"], axis=1) <= NOTCH_RADIUS
        slab = np.abs(x[:, 0] - NOTCH_X) <= 2 * rbar
        t_notch = weighted_mean(rise, w, sphere)
        g_fixed, n_fixed = slope(x[:, 0], sol.potential_V, NOTCH_X, GRADIENT_HALF_WIDTH)
        g_rbar, _ = slope(x[:, 0], sol.potential_V, NOTCH_X, 2 * rbar)
        power = self.eta * self.voltage_V * sol.electrode_current_A["right"]
        rows = [row("resistance_ohm", sol.resistance_ohm),
                row("temperature_rise_K@notch", t_notch),
                row("temperature_rise_K@notch[arithmetic]", float(rise[sphere].mean())),
                row("notch_sphere_elements", int(sphere.sum())),
                row("temperature_rise_K@notch_slab", weighted_mean(rise, w, slab)),
                row("temperature_rise_K@max", float(rise.max())),
                row("time_error@notch", t_notch / weighted_mean(exact, w, sphere) - 1.0),
                row("potential_gradient_V_per_m@notch+-0.1mm", g_fixed),
                row("gradient_elements@notch+-0.1mm", n_fixed),
                row("potential_gradient_V_per_m@notch+-2rbar", g_rbar, window_m=2 * rbar),
                row("notch_slab_elements", int(slab.sum()), self.paper_slab.get(n)),
                row("heat_stored_J", float(res.stored_J[-1]), power * self.t_end_s),
                row("energy_error", res.energy_error),
                row("dt_s", res.dt_s), row("steps", res.n_steps), row("dt_eigen_s", bounds.dt_eigen_s),
                row("dt_gershgorin_s", bounds.dt_gershgorin_s), row("dt_monotone_s", bounds.dt_monotone_s),
                row("dt_paper_s", bounds.dt_paper_s),
                row("floating_elements", sol.n_floating), row("kcl_residual", sol.kcl_residual),
                row("rbar_m", rbar), *p.stage_rows()]
        for q, v in (("potential_V", sol.potential_V), ("temperature_rise_K", rise)):
            rows += pipeline.binned_rows(q, "x_m", *binned(x[:, 0], v, PROFILE_EDGES, w))
        if artifacts is not None:
            pipeline.write_fields(artifacts, f"notch_{model}_n{n}_s{seed}", domain,
                                  {"potential_V": sol.potential_V, "temperature_K": res.temperature_K,
                                   "heat_source_W": system.q},
                                  arrays={"potential_V": sol.potential_V, "temperature_K": res.temperature_K})
        return pipeline.finish(rows, domain.n, wall, headline=("resistance_ohm", "temperature_rise_K@notch"))

    # -- FEM ---------------------------------------------------------------------------------------------
    def run_reference(self, model, h, artifacts=None):
        from fem_reference import quadrature, solve_conduction, solve_heat

        if model not in ("fem-p1", "fem-p2"):
            raise ValueError(f"notch: unknown reference model {model!r} (fem-p1, fem-p2)")
        order = int(model[-1])
        t0 = time.perf_counter()
        solid = notch()
        path = solid.mesh(h, order=order, grading={"h_min": h / 4, "dist_max": 0.25 * MM})
        m = self.material
        cond = solve_conduction(path, m.rho_e, self.electrodes, order=order)
        heat = solve_heat(cond, m, t_end_s=self.t_end_s, dt_s=self.fem_dt_s, eta=self.eta, scheme="crank-nicolson",
                          T0_K=T0, probes=solid.probes)
        wall = time.perf_counter() - t0
        basis = cond.basis
        xq, wq = quadrature(basis)  # quadrature points [m] and their weights [m^3]
        vq = np.asarray(basis.interpolate(cond.potential_V)).ravel()
        tq = np.asarray(basis.interpolate(heat.rise_K)).ravel()
        sphere = np.linalg.norm(xq - solid.probes["notch"], axis=1) <= NOTCH_RADIUS
        g_fixed, _ = slope(xq[:, 0], vq, NOTCH_X, GRADIENT_HALF_WIDTH, wq)
        p0 = solid.probes["notch"] * [0, 1, 1]
        xs, vline, tline = _centreline(cond, heat, p0, p0 + [7 * MM, 0, 0], 281)
        centre = (np.abs(xs - NOTCH_X) <= GRADIENT_HALF_WIDTH) & np.isfinite(vline)
        rows = [row("resistance_ohm", cond.resistance_ohm),
                row("temperature_rise_K@notch", weighted_mean(tq, wq, sphere)),
                row("temperature_rise_K@notch_point", float(heat.probe_rise_K["notch"][-1])),
                row("potential_gradient_V_per_m@notch+-0.1mm", g_fixed),
                row("potential_gradient_V_per_m@notch+-0.1mm[centreline]",
                    float(np.polyfit(xs[centre], vline[centre], 1)[0])),
                row("sphere_volume_ratio", float(wq[sphere].sum() / (4 / 3 * np.pi * NOTCH_RADIUS**3))),
                row("energy_imbalance", float(heat.energy_imbalance))]
        rows += [row(FEM_WINDOW_GRADIENT, slope(xq[:, 0], vq, NOTCH_X, hw, wq)[0], window_m=float(hw))
                 for hw in FEM_WINDOWS]
        if (model, h) == self.finest_reference():  # the reference model's own finest mesh
            for q, vals in (("potential_V", vq), ("temperature_rise_K", tq)):
                rows += pipeline.binned_rows(q, "x_m", *binned(xq[:, 0], vals, PROFILE_EDGES, wq))
            ok = np.isfinite(vline)
            for q, vals in (("potential_V", vline), ("temperature_rise_K", tline)):
                rows += [row(quantities.profile(q, variant="centreline"), float(v), x_m=float(c))
                         for c, v in zip(xs[ok], vals[ok], strict=True)]
            rows.append(row("centreline_points_dropped", int(np.sum(~ok))))
        if artifacts is not None and (model, h) == self.field_reference:  # the FEM field for ParaView
            from fem_reference import write_vtu

            write_vtu(cond.basis, Path(artifacts) / f"notch_{model}_h{1e9 * h:.0f}nm.vtu",
                      {"potential_V": cond.potential_V, "temperature_K": np.asarray(heat.rise_K) + T0})
        for r in rows:
            r.update(n_elements=cond.ndofs, wall_s=wall)
        return rows

    @property
    def field_reference(self) -> tuple:
        """The FEM point whose field is drawn beside the DEM's and written for ParaView: the finest P2."""
        return self.references[-1][0], min(h for m, h in self.references if m == self.references[-1][0])

    def reference_values(self, ref_df) -> dict:
        if ref_df is None or ref_df.empty:
            return {}
        values = super().reference_values(ref_df)
        scalar = quantities.scalar(ref_df)
        # averages over a sphere / slab that the mesh does not follow converge irregularly (the region's edge
        # cuts cells): take the finest mesh, with its change from the previous mesh as the error estimate
        model = self.references[-1][0]
        for q in REGION_MEANS:
            g = scalar[(scalar.model == model) & (scalar.quantity == q)].sort_values("h_m")
            if len(g):
                values[q] = float(g.value.iloc[0])
                values[quantities.reference_error(q)] = float(abs(g.value.iloc[0]
                                                                  - g.value.iloc[min(1, len(g) - 1)]))
                values.pop(quantities.reference_gci(q), None)  # the finest mesh, not an extrapolation
        if "temperature_rise_K@notch" in values:
            values["temperature_rise_K@notch[arithmetic]"] = values["temperature_rise_K@notch"]
        return values

    # -- report ------------------------------------------------------------------------------------------
    def _pictures(self, outdir) -> list[str]:
        """The DEM field point beside the FEM field reference, and the error at the elements."""
        import pyvista as pv

        from dem.io import load_arrays
        from workbench import render

        folder = outdir / "fields"
        model, n, seed = self.field_point
        f = folder / f"notch_{model}_n{n}_s{seed}.npz"
        fem = folder / "notch_{}_h{:.0f}nm.vtu".format(self.field_reference[0], 1e9 * self.field_reference[1])
        if not f.is_file():
            return []
        why = render.available()
        if why is not None:
            return ["## Fields", "", f"The field pictures were skipped: {why}.", ""]
        _, a = load_arrays(f)
        ref = pv.read(fem) if fem.is_file() else None
        name = f"FEM P2, h = {1e3 * self.field_reference[1]:.3g} mm"
        lo, hi = notch().container().bounds
        out = ["## Fields", "", f"The DEM elements (N {n}, seed {seed}, {model}), the FEM field ({name}) on the same "
               "colour scale from the same camera, and DEM minus FEM at each element (FEM interpolated at the element "
               "centres); cut through the bar's centre.  The temperature is at 0.01 s.", ""]
        for key, label in (("potential_V", "potential (V)"), ("temperature_K", "temperature (K)")):
            e = None
            if ref is not None:
                ref.set_active_scalars(key)
                e = render.error_at(a["x"], a[key], ref, key)
            png = f"field_{key}.png"
            render.compare(outdir / png, a["x"], a["r"], a[key], label, reference=ref, error=e,
                           title=f"{model}, N {n}, seed {seed}", names=("DEM", name), lo=lo, hi=hi)
            out += [f"![{key}]({png})", ""]
        return out

    def report_sections(self, df, outdir) -> str:
        d = df[dem_rows(df)]
        fem = df[df.model == "fem-p2"]
        ref = df[df.model == "reference"].set_index("quantity").value
        out = self._fem_table(fem, ref) + self._paper_table(d, fem) + self._profiles(d, fem, outdir)
        out += self._pictures(outdir)
        out += self._cost(d)
        return "\n".join(out) + "\n"

    @staticmethod
    def _fem_table(fem, ref) -> list[str]:
        """The FEM reference per mesh, and the reference values."""
        out = ["## The FEM reference", "",
               "| h (mm) | DOFs | R (ohm) | T sphere mean (K) | T at the centre (K) | dV/dx ±0.1 mm slab (V/m) "
               "| dV/dx ±0.1 mm centreline (V/m) | energy imbalance | wall (s) |", "|---" * 9 + "|"]
        for h, g in quantities.scalar(fem).groupby("h_m", sort=False):
            q = g.set_index("quantity").value
            out.append(f"| {1e3 * h:.2f} | {int(g.n_elements.iloc[0])} | {q['resistance_ohm']:.7f} | "
                       f"{q['temperature_rise_K@notch']:.3f} | {q['temperature_rise_K@notch_point']:.3f} | "
                       f"{q['potential_gradient_V_per_m@notch+-0.1mm']:.2f} | "
                       f"{q['potential_gradient_V_per_m@notch+-0.1mm[centreline]']:.2f} | "
                       f"{q['energy_imbalance']:.1e} | {g.wall_s.iloc[0]:.1f} |")
        out += ["", "Reference values (R: Richardson over the three meshes; sphere and slab means: finest "
                "mesh): " + ", ".join(
            f"`{q}` = {ref[q]:.6g} ({quantities.estimate_text(ref, q, 1)})"
            for q in ("resistance_ohm", "temperature_rise_K@notch", "potential_gradient_V_per_m@notch+-0.1mm")
            if q in ref) + ".", ""]
        return out

    def _paper_table(self, d, fem) -> list[str]:
        """The DEM beside the paper per N (signed errors, means over seeds), and the energy balance."""
        # per-N gradient over the paper's +-2 rbar window, FEM interpolated at the same window (finest mesh)
        fw = fem[fem.quantity == FEM_WINDOW_GRADIENT]
        fw = fw[fw.h_m == fw.h_m.min()].sort_values("window_m")
        g2 = d[d.quantity == "potential_gradient_V_per_m@notch+-2rbar"].copy()
        if not fw.empty and not g2.empty:
            g2["fem"] = np.interp(g2.window_m, fw.window_m, fw.value)
            g2["err"] = g2.value / g2.fem - 1
        out = ["## Beside the paper, mean over seeds (signed errors, %)", "",
               "| N | rbar (um) | R | T notch (weighted) | T notch (arithmetic) | elements in the sphere "
               "| dV/dx ±0.1 mm | dV/dx ±2 rbar | elements in the 4 rbar slab (paper) | time error of T | "
               "dt / dt_eigen | dt_paper / dt_eigen | steps |", "|---" * 13 + "|"]
        for n, g in d.groupby("n_target"):
            def m(q, col="rel_error", g=g):
                return g[g.quantity == q][col].mean()
            e2 = g2[g2.n_target == n].err.mean() if "err" in g2 else np.nan
            ps = self.paper_slab.get(n)
            out.append(f"| {n} | {1e6 * m('rbar_m', 'value'):.1f} | {100 * m('resistance_ohm'):+.2f} | "
                       f"{100 * m('temperature_rise_K@notch'):+.2f} | "
                       f"{100 * m('temperature_rise_K@notch[arithmetic]'):+.2f} | "
                       f"{m('notch_sphere_elements', 'value'):.0f} | "
                       f"{100 * m('potential_gradient_V_per_m@notch+-0.1mm'):+.2f} | {100 * e2:+.2f} | "
                       f"{m('notch_slab_elements', 'value'):.0f} ({ps if ps else '-'}) | "
                       f"{m('time_error@notch', 'value'):+.1e} | "
                       f"{m('dt_s', 'value') / m('dt_eigen_s', 'value'):.2f} | "
                       f"{m('dt_paper_s', 'value') / m('dt_eigen_s', 'value'):.2f} | {m('steps', 'value'):.0f} |")
        es, eh = d[d.quantity == "energy_error"].value, d[d.quantity == "heat_stored_J"].rel_error
        out += ["", f"Energy: max |stored - V I t| / (V I t) = {np.nanmax(np.abs(eh)):.1e}, engine balance "
                f"{np.nanmax(es):.1e} (adiabatic).  Time error: explicit at dt_monotone against the exact-in-time "
                "solution of the same network ODE, at the notch sphere.", ""]
        return out

    def _profiles(self, d, fem, outdir) -> list[str]:
        """The potential and temperature profiles along the bar (the paper's figs. 13-14) and the
        potential near the notch, as plots."""
        from workbench.plots import profile_plot

        n_f = self.field_point[1]
        out = []
        shade = None
        rb = d[(d.n_target == n_f) & (d.quantity == "rbar_m")].value.mean()
        if np.isfinite(rb):
            shade = (NOTCH_X - 2 * rb, NOTCH_X + 2 * rb)
        for q, unit, label in (("potential_V", "potential (V)", "potential"),
                               ("temperature_rise_K", "temperature rise (K)", "temperature")):
            dem = []
            pd_ = d[(d.quantity == quantities.profile(q))]
            for n, g in pd_.groupby("n_target"):
                if n != n_f:
                    continue
                for j, (s, gs) in enumerate(g.groupby("seed")):
                    gs = gs.sort_values("x_m")
                    dem.append((f"DEM N={n} seed {s} (0.1 mm bins)", gs.x_m, gs.value, {"color": f"C{j}"}))
            curves = []
            fb = fem[fem.quantity == quantities.profile(q)].sort_values("x_m")
            fc = fem[fem.quantity == quantities.profile(q, variant="centreline")].sort_values("x_m")
            if not fb.empty:
                curves.append(("FEM P2 (same bins, section mean)", fb.x_m, fb.value, {}))
            if not fc.empty:
                curves.append(("FEM P2 line (x, 0.5, 0.5) mm", fc.x_m, fc.value, {"ls": "--", "color": "0.4"}))
            if dem or curves:
                profile_plot(outdir / f"profile_{label}.png", dem, curves, "x (mm)", unit,
                             title=f"{label} along the bar at 0.01 s (grey: +-2 rbar at the notch, N={n_f})",
                             shade=shade)
                out += [f"![{label} profile](profile_{label}.png)", ""]
        pz = d[(d.quantity == quantities.profile("potential_V")) & (d.n_target == n_f)]
        if not pz.empty:
            near = (pz.x_m > 2.9e-3) & (pz.x_m < 4.1e-3)
            dem = [(f"DEM N={n_f} seed {s}", g.sort_values("x_m").x_m, g.sort_values("x_m").value,
                    {"color": f"C{j}"}) for j, (s, g) in enumerate(pz[near].groupby("seed"))]
            fb = fem[fem.quantity == quantities.profile("potential_V")].sort_values("x_m")
            fb = fb[(fb.x_m > 2.9e-3) & (fb.x_m < 4.1e-3)]
            fc = fem[fem.quantity == quantities.profile("potential_V", variant="centreline")].sort_values("x_m")
            fc = fc[(fc.x_m > 2.9e-3) & (fc.x_m < 4.1e-3)]
            profile_plot(outdir / "profile_potential_notch.png", dem,
                         [("FEM P2 (same bins)", fb.x_m, fb.value, {}),
                          ("FEM P2 line", fc.x_m, fc.value, {"ls": "--", "color": "0.4"})],
                         "x (mm)", "potential (V)", title="potential near the notch (3.25 ... 3.75 mm)",
                         shade=shade)
            out += ["![potential near the notch](profile_potential_notch.png)", ""]
        return out

    @staticmethod
    def _cost(d) -> list[str]:
        """Mean wall time per point and stage."""
        c = quantities.stages(d).groupby(["n_target", "stage"]).value.mean().unstack()
        out = ["## Cost", "", "Mean wall time per point (s; 'point' = everything from packing to the exact-in-time "
               "check):", "",
               "| N | pack | network | thermal | point | exact check |", "|---|---|---|---|---|---|"]
        for n, r in c.iterrows():
            w = d[(d.n_target == n) & (d.quantity == "resistance_ohm")].wall_s.mean()
            out.append(f"| {n} | {r.get('pack', np.nan):.1f} | {r.get('network', np.nan):.2f} | "
                       f"{r.get('thermal', np.nan):.2f} | {w:.1f} | {r.get('exact_check', np.nan):.2f} |")
        return out


CASE = NotchCase()
