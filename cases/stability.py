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

:func:`stability_study` runs the steps against the exact-in-time solution on any network; the case runs it on
the rod and its report is the table of the study.
"""

from __future__ import annotations

import math
import time

import numpy as np

from dem import build, on_face, pack, solve_network
from dem import thermal as th
from geometry import rod
from materials import STEEL_304L

from . import quantities
from .case import Case, row

RHOS = (1e-8, 1e-6, 1e-4, 1e-2, 1e2)
#: what the study records per run: quantity family ``stability:<metric>``
METRICS = ("bounded", "monotone", "guard_accepts", "time_error", "diverged_at_step")


def study_quantity(metric: str, scheme: str, factor: float) -> str:
    """``stability:<metric>:<scheme>@<factor>``: one figure of one run of the study."""
    return quantities.name(scheme, at=f"{factor:g}", family=("stability", metric))


def stability_study(graph, source, material, *, fixed=None, T0_K=293.15, eta: float = 1.0,
                    explicit_factors=(0.5, 0.9, 0.99, 1.01, 1.1, 2.0),
                    implicit_factors=(1, 10, 100, 1e3, 1e4),
                    t_end: float | None = None, method: str = "direct", blowup: float = 1e3,
                    samples: int = 200, max_free: int = 6000) -> list[dict]:
    """Explicit and implicit steps at multiples of ``dt_eigen``, against the exact-in-time solution.

    Every run goes to the same ``t_end`` (default ``3 max(implicit_factors) dt_eigen``) from ``T0_K``; the
    explicit ones run with the guard off.  One row per run: ``scheme, factor`` (dt / dt_eigen), ``dt_s``,
    ``steps``, ``bounded`` (finite and ``max |T - T0|`` never above ``blowup`` times the exact final rise;
    a run is stopped there), ``monotone`` (no element's temperature ever fell by more than 1e-9 of the rise:
    the exact solution rises monotonically when ``q >= 0`` and ``T0`` equals the fixed temperatures),
    ``guard`` ("accepted"/"refused": what :func:`simulate` does with that step), ``error`` (the largest
    ``max_i |T_i - T_exact,i| / max rise at t_end`` over ~``samples`` step times of the run, NaN if
    diverged), ``diverged_at_step``, ``wall_s``.  The reference is the modal exact-in-time solution of the
    same network ODE (dense: up to ``max_free`` free elements), so ``error`` is the time-discretisation
    error alone.
    """
    system = th.thermal_system(graph, material, th.heat_sources(graph, source, eta), fixed=fixed, conduction=True)
    bounds = th.step_bounds(system)
    t_end = float(t_end if t_end is not None else 3 * max(implicit_factors) * bounds.dt_eigen_s)
    T0v = th.initial_temperature(system, T0_K)
    rise = th.modal_rise(system, T0v, max_free)
    scale = float(np.max(np.abs(rise(t_end))))
    rows = []
    runs = [("explicit", f) for f in explicit_factors] + \
           [(s, f) for s in ("backward-euler", "crank-nicolson") for f in implicit_factors]
    for scheme, factor in runs:
        wall0 = time.perf_counter()
        n_steps = max(1, round(t_end / (factor * bounds.dt_eigen_s)))
        dt = t_end / n_steps
        stepper = th.Stepper(system, T0v, dt, th.SCHEMES[scheme], method, 1e-12)
        D = np.zeros(system.n)
        monotone, diverged, error = True, None, 0.0
        stride = max(1, n_steps // samples)
        for k in range(1, n_steps + 1):
            D_new, _ = stepper.step(D)
            if not np.all(np.isfinite(D_new)) or np.max(np.abs(D_new)) > blowup * scale:
                diverged = k
                break
            if np.min(D_new - D) < -1e-9 * scale:
                monotone = False
            D = D_new
            if k % stride == 0 or k == n_steps:
                error = max(error, float(np.max(np.abs(D - rise(k * dt)))) / scale)
        accepted = scheme != "explicit" or dt <= bounds.dt_eigen_s
        rows.append({"scheme": scheme, "factor": float(factor), "dt_s": dt, "steps": n_steps,
                     "bounded": diverged is None, "monotone": monotone and diverged is None,
                     "guard": "accepted" if accepted else "refused",
                     "error": error if diverged is None else math.nan,
                     "diverged_at_step": diverged, "wall_s": time.perf_counter() - wall0})
    return rows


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
        m = mat = self.material
        d, g, ends, sol = self._rod_network(n, seed, m.rho_e)
        fixed = {"top": (ends["top"][0], 293.15), "bottom": (ends["bottom"][0], 293.15)}
        rows = []
        for r in stability_study(g, sol, mat, fixed=fixed, max_free=6000):
            def q(metric, r=r):
                return study_quantity(metric, r["scheme"], r["factor"])
            rows += [row(q("bounded"), float(r["bounded"])), row(q("monotone"), float(r["monotone"])),
                     row(q("guard_accepts"), float(r["guard"] == "accepted")), row(q("time_error"), r["error"])]
            if r["diverged_at_step"] is not None:
                rows.append(row(q("diverged_at_step"), float(r["diverged_at_step"])))
        # resistivity: exact proportionality
        for rho in RHOS:
            rows.append(row(quantities.name("resistance_ohm", at=f"rho={rho:g}"),
                            solve_network(g, rho, ends, method="direct").resistance_ohm,
                            sol.resistance_ohm * rho / m.rho_e))
        # tiny domains: resistance vs theory, temperatures finite after 0.01 s of heating with conduction
        for tiny in (50, 100):
            dt_, gt, et, st = self._rod_network(tiny, seed, m.rho_e)
            r_th = m.rho_e * (5e-3 - 2 * dt_.rbar) / (np.pi * 1e-6)
            res = th.simulate(gt, st, mat, t_end_s=0.01, scheme="backward-euler", dt_s=1e-3)
            at = f"n={tiny}"
            rows += [row(quantities.name("resistance_ohm", at=at), st.resistance_ohm, r_th),
                     row(quantities.name("temperature_finite", at=at), float(np.all(np.isfinite(res.temperature_K)))),
                     row(quantities.name("energy_error", at=at), float(res.energy_error))]
        wall = time.perf_counter() - t0
        for r in rows:
            r.update(n_elements=d.n, wall_s=wall)
        return rows

    def report_sections(self, df, outdir) -> str:
        p = quantities.parsed(df.quantity)
        study = p.family.map(lambda f: f[:1] == ("stability",))
        d = df[study].assign(metric=p.family[study].map(lambda f: f[1]), scheme=p.figure[study],
                             factor=p["at"][study].astype(float))
        out = []
        for (n, seed), g in d.groupby(["n_target", "seed"]):
            v = g.pivot_table(index=["scheme", "factor"], columns="metric", values="value", aggfunc="first")
            v = v.reindex(columns=list(METRICS))
            order = sorted(v.index, key=lambda k: (k[0] != "explicit", k[0], k[1]))
            lines = ["| scheme | dt / dt_eigen | bounded | monotone | guard of `simulate` | time error "
                     "| diverged at step |", "|---|---|---|---|---|---|---|"]
            for scheme, factor in order:
                r = v.loc[(scheme, factor)]
                div, err = r["diverged_at_step"], r["time_error"]
                lines.append(f"| {scheme} | {factor:g} | {'yes' if r['bounded'] == 1 else 'NO'} | "
                             f"{'yes' if r['monotone'] == 1 else 'no'} | "
                             f"{'accepted' if r['guard_accepts'] == 1 else 'refused'} | "
                             f"{'-' if np.isnan(err) else f'{err:.2e}'} | {'-' if np.isnan(div) else int(div)} |")
            out += [f"## Time steps against the network's stability limit (N = {n}, seed {seed})", "", *lines, ""]
        at = p["at"].fillna("")
        r = df[(p.figure == "resistance_ohm") & at.str.startswith("rho=")]
        if len(r):
            out += ["## Resistivity from 1e-8 to 1e2 ohm m", "",
                    "| rho_e (ohm m) | R (ohm) | R / (R0 rho_e / rho_0) - 1 |", "|---|---|---|"]
            out += [f"| {a.removeprefix('rho=')} | {v:.6e} | {e:+.1e} |"
                    for a, v, e in zip(at[r.index], r.value, r.rel_error, strict=True)]
            out.append("")
        t = df[at.str.startswith("n=")]
        if len(t):
            out += ["## Tiny domains", "", "| quantity | value | reference | error |", "|---|---|---|---|"]
            out += [f"| {q} | {v:.6g} | {'' if np.isnan(ref) else f'{ref:.6g}'} | "
                    f"{'' if np.isnan(e) else f'{e:+.2%}'} |"
                    for q, v, ref, e in zip(t.quantity, t.value, t.reference, t.rel_error, strict=True)]
            out.append("")
        return "\n".join(out)


CASE = StabilityCase()
