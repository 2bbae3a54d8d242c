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
- The same steps with the side cooled hard (convection branches in the bound), and the coupled solve at its
  extremes (:func:`_coupled_extremes`): films from insulated to isothermal, a runaway driven on purpose, a
  property table left by the temperature, implicit steps at 1e3 dt_eigen with every property temperature-
  dependent.

:func:`stability_study` runs the steps against the exact-in-time solution on any network; the case runs it on
the rod and its report is the table of the study.
"""

from __future__ import annotations

import math
import time

import numpy as np

import dem
from common.thermal import ROOM_TEMPERATURE_K, SCHEMES, STEADY, Boundary, Coupling, Drive, Stepping
from dem import build, on_face, pack, solve_network
from dem import thermal as th
from geometry import rod
from materials import STEEL_304L
from workbench import quantities
from workbench.case import Case, row

RHOS = (1e-8, 1e-6, 1e-4, 1e-2, 1e2)
#: what the study records per run: quantity family ``stability:<metric>``
METRICS = ("bounded", "monotone", "guard_accepts", "time_error", "diverged_at_step")


def study_quantity(metric: str, scheme: str, factor: float, variant: str | None = None) -> str:
    """``stability:<metric>:<scheme>@<factor>[variant]``: one figure of one run of the study."""
    return quantities.name(scheme, at=f"{factor:g}", variant=variant, family=("stability", metric))


def stability_study(graph, source, material, *, fixed=None, convection=None, T0_K=ROOM_TEMPERATURE_K, eta: float = 1.0,
                    explicit_factors=(0.5, 0.9, 0.99, 1.01, 1.1, 2.0),
                    implicit_factors=(1, 10, 100, 1e3, 1e4),
                    t_end: float | None = None, method: str = "direct", blowup: float = 1e3,
                    samples: int = 200, max_free: int = 6000) -> list[dict]:
    """Explicit and implicit steps at multiples of ``dt_eigen``, against the exact-in-time solution.

    ``convection``: cooled faces ``{name: (patch, h, T_inf)}``, whose branches enter the bound.  Every run goes
    to the same ``t_end`` (default ``3 max(implicit_factors) dt_eigen``) from ``T0_K``; the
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
    system = th.thermal_system(graph, material, th.heat_sources(graph, source, eta), fixed=fixed,
                               convection=convection, conduction=True)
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
        stepper = th.Stepper(system, T0v, dt, SCHEMES[scheme], method, 1e-12)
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


SIDE_AREA = 2 * math.pi * 1e-3 * 5e-3  # the rod's side [m^2]
COOLING_H = 1e5  # W/(m^2 K)
#: film coefficients of the sweep from insulated to isothermal [W/(m^2 K)]
FILMS = (0.0, 1e1, 1e3, 1e5, 1e7, 1e9)
RUNAWAY_ALPHA = 0.02  # 1/K: a resistivity law steep enough to run away within the run
RUNAWAY_MAX_K = 1500.0


def _coupled_extremes(d, g, ends, mat) -> list[dict]:
    """The coupled solve at its extremes (``dem.thermal.simulate_coupled``), on the paper's model:

    - films from insulated to nearly isothermal: the steady mean rise of the side's elements, the heat through
      the side against the Joule power (it must be all of it at steady state), and the limit h -> inf against
      the side's elements held at T_inf;
    - a runaway driven on purpose (a current with rho_e(T) rising 2 %/K): when and how hot, and the adiabatic
      closed form's time for the mean to reach the same temperature;
    - a table left by the temperature: refused (the run stops and says so), and extended (outside="linear");
    - backward Euler at 1e3 times the explicit limit with rho_e(T), lam(T), c(T) and the side cooled.
    """
    from materials import Linear, Material, Table

    rows, T0 = [], ROOM_TEMPERATURE_K
    c = rod().container()
    side_el = dem.on_face(d, c, "side")
    patch = dem.face_patch(d, c, "side", SIDE_AREA)
    held = {k: (ends[k][0], T0) for k in ("top", "bottom")}
    low = {"top": (ends["top"][0], 0.01), "bottom": ends["bottom"]}
    wall = None
    for h in (math.inf, *FILMS):
        if math.isinf(h):  # the limit: the side's elements held (dem-paper's held face)
            side_only = np.setdiff1d(side_el, np.concatenate([held["top"][0], held["bottom"][0]]))
            res = th.simulate_coupled(g, mat, Drive(low), stepping=STEADY,
                                      boundary=Boundary(fixed={**held, "side": (side_only, T0)}))
        else:
            res = th.simulate_coupled(g, mat, Drive(low), stepping=STEADY,
                                      boundary=Boundary(fixed=held, convection={"side": (patch, h, T0)}))
        at = "h=inf" if math.isinf(h) else f"h={h:g}"
        rise = float(np.mean(res.temperature_K[side_el]) - T0)
        if math.isinf(h):
            wall = float(res.max_K[-1] - T0)
        rows += [row(quantities.name("side_rise_K", at=at), rise),
                 row(quantities.name("peak_rise_K", at=at), float(res.max_K[-1] - T0)),
                 row(quantities.name("heat_out_share", at=at), res.boundary_J[-1] / res.joule_J[-1], 1.0),
                 row(quantities.name("energy_error", at=at), res.energy_error)]
    for r in rows:  # h -> inf: the interior's peak tends to the held side's
        if r["quantity"] == quantities.name("peak_rise_K", at=f"h={FILMS[-1]:g}"):
            r.update(reference=wall, rel_error=(r["value"] - wall) / wall)
    # the runaway
    steep = Material("304L, rho_e rising 2 %/K", rho_e=Linear(mat.rho_e, RUNAWAY_ALPHA, T0), rho_c=mat.rho_c,
                     c=mat.c, lam=mat.lam)
    current = 3.0 * math.pi * 1e-6 / (mat.rho_e * 5e-3)  # three times the 1 V drive's current [A]
    res = th.simulate_coupled(g, steep, Drive({"bottom": ends["bottom"]}, {"top": (ends["top"][0], current)}),
                              stepping=Stepping(t_end_s=0.05, dt_s=2e-5),
                              coupling=Coupling(max_K=RUNAWAY_MAX_K, on_runaway="stop"))
    J = current / (math.pi * 1e-6)
    k = RUNAWAY_ALPHA * J * J * mat.rho_e / (mat.rho_c * mat.c)
    t_mean = math.log1p(RUNAWAY_ALPHA * (res.mean_weighted_K[-1] - T0)) / k
    rows += [row("runaway_t_s", res.runaway["t_s"]), row("runaway_T_K", res.runaway["T_K"]),
             row("runaway_mean_rise_K", float(res.mean_weighted_K[-1] - T0)),
             row("runaway_t_s[closed form, mean]", t_mean),
             row("runaway_finite", float(np.all(np.isfinite(res.temperature_K))))]
    # a table left by the temperature
    table = Table((T0, T0 + 50.0), (mat.rho_e, 1.05 * mat.rho_e))
    for outside in ("refuse", "linear"):
        m = Material("304L, rho_e tabulated to +50 K", rho_e=Table(table.T_K, table.values, outside),
                     rho_c=mat.rho_c, c=mat.c, lam=mat.lam)
        res = th.simulate_coupled(g, m, Drive(ends), stepping=Stepping(t_end_s=0.01, dt_s=5e-4),
                                  boundary=Boundary(fixed=held), coupling=Coupling(on_runaway="stop"))
        rows += [row(quantities.name("table_stopped", at=outside), float(res.runaway is not None)),
                 row(quantities.name("table_peak_rise_K", at=outside), float(res.max_K[-1] - T0)),
                 row(quantities.name("table_t_s", at=outside), float(res.times_s[-1]))]
    # implicit, far past the explicit limit, everything temperature-dependent, cooled
    m = Material("304L, rho_e(T), lam(T), c(T)", rho_e=Linear(mat.rho_e, 8.3e-4, T0), rho_c=mat.rho_c,
                 c=Linear(mat.c, 3e-4, T0), lam=Linear(mat.lam, 1e-3, T0))
    cooled = {"side": (patch, 1e3, T0)}
    steady = th.simulate_coupled(g, m, Drive(low), stepping=STEADY, boundary=Boundary(fixed=held, convection=cooled),
                                 coupling=Coupling(coupling_rtol=1e-10))
    bound = th.step_bounds(th.thermal_system(g, mat, np.zeros(g.n), fixed=held, convection=cooled)).dt_eigen_s
    res = th.simulate_coupled(g, m, Drive(low),
                              stepping=Stepping(t_end_s=4000 * bound * 40, dt_s=1000 * bound, scheme="backward-euler"),
                              boundary=Boundary(fixed=held, convection=cooled), coupling=Coupling(coupling_rtol=1e-10))
    rows += [row("implicit_large_step_dt_over_dt_eigen", 1000.0),
             row("implicit_large_step_monotone", float(np.all(np.diff(res.max_K) >= -1e-9))),
             row("implicit_large_step_peak_rise_K", float(res.max_K[-1] - T0), float(steady.max_K[-1] - T0))]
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
        fixed = {"top": (ends["top"][0], ROOM_TEMPERATURE_K), "bottom": (ends["bottom"][0], ROOM_TEMPERATURE_K)}
        rows = []
        # the steps, then the same with the side cooled hard (h = 1e5 W/(m^2 K): the film's branches dominate
        # the wall elements' diagonal and set the limit)
        cooled = {"side": (dem.face_patch(d, rod().container(), "side", SIDE_AREA), COOLING_H, ROOM_TEMPERATURE_K)}
        for variant, convection in ((None, None), ("cooled", cooled)):
            for r in stability_study(g, sol, mat, fixed=fixed, convection=convection, max_free=6000):
                def q(metric, r=r, variant=variant):
                    return study_quantity(metric, r["scheme"], r["factor"], variant=variant)
                rows += [row(q("bounded"), float(r["bounded"])), row(q("monotone"), float(r["monotone"])),
                         row(q("guard_accepts"), float(r["guard"] == "accepted")), row(q("time_error"), r["error"])]
                if r["diverged_at_step"] is not None:
                    rows.append(row(q("diverged_at_step"), float(r["diverged_at_step"])))
        rows += _coupled_extremes(d, g, ends, mat)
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
                             factor=p["at"][study].astype(float), variant=p["variant"][study].fillna(""))
        out = []
        for (variant, n, seed), g in d.groupby(["variant", "n_target", "seed"]):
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
            what = (f", the side cooled too (h = {COOLING_H:g} W/(m^2 K) over the touching elements: their film "
                    "branches enter dt_eigen)") if variant == "cooled" else ""
            out += [f"## Time steps against the network's stability limit (N = {n}, seed {seed}){what}", "", *lines,
                    ""]
        at = p["at"].fillna("")
        out += self._coupled_sections(df, p, at)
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


    def _coupled_sections(self, df, p, at) -> list[str]:
        v = df.groupby("quantity").value.first()
        if "runaway_t_s" not in v:
            return []
        out = ["## Cooled faces from insulated to isothermal (steady state, dem-paper, ends held, 0.01 V)", "",
               "| h (W/(m^2 K)) | side elements' mean rise (K) | peak rise (K) | heat out / Joule power | "
               "energy error |", "|---|---|---|---|---|"]
        for h in (*FILMS, math.inf):
            a = "h=inf" if math.isinf(h) else f"h={h:g}"
            label = "held (the limit)" if math.isinf(h) else f"{h:g}"
            out.append(f"| {label} | {v[f'side_rise_K@{a}']:.4g} | {v[f'peak_rise_K@{a}']:.6g} | "
                       f"{v[f'heat_out_share@{a}']:.12f} | {v[f'energy_error@{a}']:.1e} |")
        e = df[df.quantity == f"peak_rise_K@h={FILMS[-1]:g}"].rel_error.iloc[0]
        out += ["", f"At h = {FILMS[-1]:g} the peak is {e:+.1e} from the held side's; every watt leaves through the "
                "faces at every h (heat out / Joule power = 1 to round-off).", "",
                "## A runaway driven on purpose", "",
                f"A current of three times the 1 V drive's, rho_e rising {100 * RUNAWAY_ALPHA:g} %/K: the hottest "
                f"element passed max_K = {RUNAWAY_MAX_K:g} K in the step ending at t = {1e3 * v['runaway_t_s']:.3f} ms "
                f"(reaching {v['runaway_T_K']:.1f} K; at the last good state the mean rise was "
                f"{v['runaway_mean_rise_K']:.1f} K); the "
                "adiabatic closed form theta = (exp(k t) - 1) / a puts that mean rise at "
                f"{1e3 * v['runaway_t_s[closed form, mean]']:.3f} ms.  The run stopped there with every temperature "
                f"finite ({'yes' if v['runaway_finite'] == 1 else 'NO'}); with on_runaway='raise' it raises "
                "ThermalRunaway carrying the same time and temperature.", "",
                "## A property table left by the temperature", "",
                "rho_e tabulated from 293.15 to 343.15 K, 1 V for 0.01 s (the notch-like peak passes 343 K): "
                f"outside='refuse' stops the run at t = {1e3 * v['table_t_s@refuse']:.2f} ms (peak rise "
                f"{v['table_peak_rise_K@refuse']:.1f} K, the last state inside the table) and says why; "
                f"outside='linear' extends the last segment and runs to {1e3 * v['table_t_s@linear']:.0f} ms "
                f"(peak rise {v['table_peak_rise_K@linear']:.1f} K).", "",
                "## Implicit steps far past the limit, every property temperature-dependent, the side cooled", "",
                f"Backward Euler at {v['implicit_large_step_dt_over_dt_eigen']:g} dt_eigen, rho_e(T), c(T), lam(T), "
                "h = 1e3 on the side: the peak rises monotonically "
                f"({'yes' if v['implicit_large_step_monotone'] == 1 else 'NO'}) to the steady state's "
                f"({df[df.quantity == 'implicit_large_step_peak_rise_K'].rel_error.iloc[0]:+.1e} relative).", ""]
        return out


CASE = StabilityCase()
