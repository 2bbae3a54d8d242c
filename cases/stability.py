"""Numerical soundness at the extremes: time steps at and past the stability limit, tiny domains, extreme
resistivities (issue: DEM Joule heating, "numerical stability at the extremes").

Rod r = 1 mm, l = 5 mm, AISI 304L, both end faces held at 293.15 K, Joule source of 1 V across the ends.

- Explicit (forward Euler, the paper's eq. 16) steps at 0.5, 0.9, 0.99, 1.01, 1.1 and 2 times the network's
  own stability limit ``dt_eigen = 2 / lambda_max(C^-1 G)``, run with the guard off to see what happens, and
  what the guard does with each step (``simulate`` refuses a step above the limit, or sub-steps it on request);
  backward Euler and Crank-Nicolson at 1 ... 1e4 times ``dt_eigen``.  Error: the largest deviation from the
  exact-in-time solution of the same network ODE over the run, relative to the final peak rise (the
  time-discretisation error alone).  The run lasts ``3e4 dt_eigen`` (several diffusion times).
- Tiny domains (50 and 100 elements): the resistance against theory and a finite temperature field.
- Resistivity from 1e-8 to 1e2 ohm m: R scales exactly with it (the network is linear in 1 / rho_e).
"""

from __future__ import annotations

import time

import numpy as np

from cases.case import STEEL_304L, Case, row
from cases.geometry import rod
from dem import build, on_face, pack, solve_network
from dem.thermal import Material, simulate, stability_study

RHOS = (1e-8, 1e-6, 1e-4, 1e-2, 1e2)


class StabilityCase(Case):
    name = "stability"
    title = "Numerical soundness at the extremes: explicit and implicit steps, tiny domains, resistivities"
    description = __doc__
    physics = frozenset({"electrical", "thermal"})
    material = STEEL_304L
    sizes = (1000,)
    seeds = (1,)

    def _rod_network(self, n, seed, rho):
        c = rod().container()
        d = pack(c, n=n, seed=seed).with_contacts()
        g = build(d)
        ends = {"top": (on_face(d, c, "top"), 1.0), "bottom": (on_face(d, c, "bottom"), 0.0)}
        return d, g, ends, solve_network(g, rho, ends, method="direct")

    def run_point(self, model, n, seed, artifacts=None):
        t0 = time.perf_counter()
        m = self.material
        mat = Material(m.rho_c, m.c, m.lam)
        d, g, ends, sol = self._rod_network(n, seed, m.rho_e)
        fixed = {"top": (ends["top"][0], 293.15), "bottom": (ends["bottom"][0], 293.15)}
        rows = []
        for r in stability_study(g, sol, mat, fixed=fixed, max_free=6000):
            tag = f"{r['scheme']}@{r['factor']:g}"
            rows += [row(f"stability:bounded:{tag}", float(r["bounded"])),
                     row(f"stability:monotone:{tag}", float(r["monotone"])),
                     row(f"stability:guard_accepts:{tag}", float(r["guard"] == "accepted")),
                     row(f"stability:time_error:{tag}", r["error"])]
            if r["diverged_at_step"] is not None:
                rows.append(row(f"stability:diverged_at_step:{tag}", float(r["diverged_at_step"])))
        # resistivity: exact proportionality
        for rho in RHOS:
            rows.append(row(f"resistance_ohm@rho={rho:g}", solve_network(g, rho, ends, method="direct").resistance_ohm,
                            sol.resistance_ohm * rho / m.rho_e))
        # tiny domains: resistance vs theory, temperatures finite after 0.01 s of heating with conduction
        for tiny in (50, 100):
            dt_, gt, et, st = self._rod_network(tiny, seed, m.rho_e)
            r_th = m.rho_e * (5e-3 - 2 * dt_.rbar) / (np.pi * 1e-6)
            res = simulate(gt, st, mat, t_end=0.01, scheme="backward-euler", dt=1e-3)
            rows += [row(f"resistance_ohm@n={tiny}", st.resistance_ohm, r_th),
                     row(f"temperature_finite@n={tiny}", float(np.all(np.isfinite(res.T_final)))),
                     row(f"energy_error@n={tiny}", float(res.energy_error))]
        wall = time.perf_counter() - t0
        for r in rows:
            r.update(n_elements=d.n, wall_s=wall)
        return rows

    def report_sections(self, df, outdir) -> str:
        d = df[df.quantity.str.startswith("stability:")]
        out = []
        for (n, seed), g in d.groupby(["n_target", "seed"]):
            def val(kind, tag, g=g):
                s = g[g.quantity == f"stability:{kind}:{tag}"].value
                return float(s.iloc[0]) if len(s) else float("nan")

            tags = sorted({q.split(":", 2)[2] for q in g.quantity}, key=lambda t: (t.split("@")[0] != "explicit",
                                                                                    t.split("@")[0],
                                                                                    float(t.split("@")[1])))
            lines = ["| scheme | dt / dt_eigen | bounded | monotone | guard of `simulate` | time error "
                     "| diverged at step |", "|---|---|---|---|---|---|---|"]
            for t in tags:
                div, err = val("diverged_at_step", t), val("time_error", t)
                lines.append(f"| {t.split('@')[0]} | {t.split('@')[1]} | {'yes' if val('bounded', t) == 1 else 'NO'} | "
                             f"{'yes' if val('monotone', t) == 1 else 'no'} | "
                             f"{'accepted' if val('guard_accepts', t) == 1 else 'refused'} | "
                             f"{'-' if np.isnan(err) else f'{err:.2e}'} | {'-' if np.isnan(div) else int(div)} |")
            out += [f"## Time steps against the network's stability limit (N = {n}, seed {seed})", "", *lines, ""]
        r = df[df.quantity.str.startswith("resistance_ohm@rho=")]
        if len(r):
            out += ["## Resistivity from 1e-8 to 1e2 ohm m", "",
                    "| rho_e (ohm m) | R (ohm) | R / (R0 rho_e / rho_0) - 1 |", "|---|---|---|"]
            out += [f"| {q.split('=')[1]} | {v:.6e} | {e:+.1e} |" for q, v, e in zip(r.quantity, r.value, r.rel_error,
                                                                                    strict=True)]
            out.append("")
        t = df[df.quantity.str.contains("@n=")]
        if len(t):
            out += ["## Tiny domains", "", "| quantity | value | reference | error |", "|---|---|---|---|"]
            out += [f"| {q} | {v:.6g} | {'' if np.isnan(ref) else f'{ref:.6g}'} | "
                    f"{'' if np.isnan(e) else f'{e:+.2%}'} |"
                    for q, v, ref, e in zip(t.quantity, t.value, t.reference, t.rel_error, strict=True)]
            out.append("")
        return "\n".join(out)


CASE = StabilityCase()
