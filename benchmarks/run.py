"""Stage timings of the DEM engine: ``make bench`` -> ``reports/bench/bench.md`` and ``bench.csv``.

For each element count N (a rod r = 1 mm, l = 5 mm, as the paper's table I), in a fresh process so that
peak memory is per size, the stages a user waits for:

- packing, contact detection, the surface model (dem-paper), assembly of K, boundary conditions;
- each linear solver for the resistance problem, setup and solve (reused setup), at rtol 1e-10; AMG-CG also
  at rtol 1e-6 (the resistance, from the dissipated power, is quadratic in the solver's error: the table
  gives the measured difference in R);
- the whole network solve as a user calls it (``solve_network``: boundary conditions, setup, solve, currents),
  fresh, and re-solved after 0.05 % of the bonds break with the previous solution reused
  (``solve_network(..., reuse=previous)``: the torsion increments' pattern);
- one explicit heat step, and one implicit (backward Euler) heat step at 10x the explicit step bound: the
  first (with setup) and the next ones (setup reused, the last two increments extrapolated as the initial
  guess); and the step's tolerance chosen from its accuracy: 20 steps at rtol 1e-10, 1e-6, 1e-5 and 1e-4, the
  solver's error beside the scheme's own time error (the loosest tolerance whose error stays below 1 % of
  the time error is the one a user should ask for);
- a Crank-Nicolson step with ``rho_e(T)`` (the network re-solved each step, ``dem.thermal.simulate_coupled``)
  beside one with constant properties (the network solved once), both marginal costs per step.

Times are medians of ``--repeats`` runs (packing: one run); peak memory is the process's resident-set
high-water mark (VmHWM), reset before each stage; the solvers and solutions a stage leaves behind are dropped
before the next (a stage's peak is its own, on top of the domain, graph and boundary conditions it runs on).
Packings are cached in ``reports/bench/cache/`` with the time they took: a re-run reports the packing time
measured when the cache was made (flagged).  The report
fits ``t ~ N^k`` per stage and checks the targets of the issue tracker.  Compare variants by their ratios in
the same run: the machine is shared and noisy.
"""

from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
import time
from dataclasses import replace
from pathlib import Path

import numpy as np

from materials import STEEL_304L

from .timing import packed_rod, reset_peak, stage_row, timed_stage

ROOT = Path(__file__).resolve().parent.parent
PAPER_TABLE_I = {"cg": 0.024, "cholesky": 0.033, "lu": 0.114}  # 5000 elements, one i7-4980HQ core [s]
RHO_E = STEEL_304L.rho_e  # [ohm m]


def one_size(n: int, repeats: int, direct_max: int, cache: Path, krylov_max: int = 200000) -> list[dict]:
    """Every stage at ``n`` elements, in the table's order: ``repeats`` timings each; the direct solver only up
    to ``direct_max`` elements, the unpreconditioned Krylov solvers and the studies up to ``krylov_max``."""
    from dem import Cylinder, Domain, build, detect_contacts, on_face

    rows: list[dict] = []
    rod = Cylinder((0, 0, 0), (0, 0, 1), 1e-3, 5e-3)
    d = packed_rod(rows, n, cache)
    bonds = timed_stage(rows, "contacts", n, lambda: detect_contacts(d.x, d.r), repeats)
    d = Domain(d.x, d.r, bonds, d.meta)
    g = timed_stage(rows, "surfaces (dem-paper)", n, lambda: build(d), repeats)
    if n <= krylov_max:  # the tessellation model: the power cells, exact clipping, volumes, face areas
        _laguerre_stages(rows, n, d, rod, repeats)
    el = {"top": (on_face(d, rod, "top"), 1.0), "bottom": (on_face(d, rod, "bottom"), 0.0)}
    _linear_solver_stages(rows, n, d, g, el, len(bonds), direct_max, krylov_max, repeats)
    ref = _network_stages(rows, n, g, el, repeats)
    _heat_stages(rows, n, d, g, el, ref, direct_max, krylov_max, repeats)
    return rows


def _laguerre_stages(rows, n, d, rod, repeats) -> None:
    """dem-laguerre: its surfaces (the tessellation on numba's threads, then on one), the tessellation from
    Qhull's hull beside, and a network solve with its face electrodes."""
    import numba

    from dem import build, electrodes
    from dem.laguerre import tessellate
    from dem.network import solve_network

    for method in ("cells", "qhull"):  # compiled (or loaded from numba's cache) before the clock starts
        tessellate(d.x[:300], d.r[:300], rod, method=method)
    gl = timed_stage(rows, "surfaces (dem-laguerre, tessellation)", n, lambda: build(d, "dem-laguerre", rod), 1)
    rows[-1]["note"] = f"cells one by one, {numba.get_num_threads()} threads"
    both = numba.get_num_threads()
    numba.set_num_threads(1)
    timed_stage(rows, "dem-laguerre tessellation, cells one by one, one thread", n,
                lambda: tessellate(d.x, d.r, rod, method="cells"), 1)
    numba.set_num_threads(both)
    timed_stage(rows, "dem-laguerre tessellation from Qhull's 4-D hull (the method before)", n,
                lambda: tessellate(d.x, d.r, rod, method="qhull"), 1)
    ends = electrodes(gl, d, rod, {"top": ("top", 1.0), "bottom": ("bottom", 0.0)})
    sol_l = timed_stage(rows, "network solve, dem-laguerre face electrodes, fresh (rtol 1e-6)", n,
                        lambda: solve_network(gl, RHO_E, ends, rtol=1e-6), repeats)
    r_exact = RHO_E * 5e-3 / (np.pi * 1e-6)
    rows[-1]["note"] = (f"{len(gl.pairs)} facets; R / (rho l / A) - 1: "
                        f"{sol_l.resistance_ohm / r_exact - 1:.1e}")


def _linear_solver_stages(rows, n, d, g, el, n_bonds, direct_max, krylov_max, repeats) -> None:
    """Assembly of K, the boundary conditions, the bond count, then each linear solver's setup and solve."""
    from dem.network import laplacian, reduce_network
    from solvers import LinearSolver

    c = g.shape_m / RHO_E
    timed_stage(rows, "assembly K", n, lambda: laplacian(d.n, g.pairs, c), repeats)
    rs = timed_stage(rows, "boundary conditions", n, lambda: reduce_network(g, RHO_E, el), repeats)
    Kff, b = rs.Kff, rs.rhs
    rows.append({"n": n, "stage": "bonds", "median_s": float(n_bonds), "min_s": float("nan"), "repeats": 0,
                 "peak_rss_mb": float("nan"), "note": "a count, not a time", "load_1min": os.getloadavg()[0]})
    for method, rtol in (("ac-cg", 1e-10), ("ac-cg", 1e-6), ("ac-cg", 1e-3), ("amg-cg", 1e-10), ("amg-cg", 1e-6),
                         ("jacobi-cg", 1e-10), ("cg", 1e-10), ("direct", 1e-10)):
        if (method == "direct" and n > direct_max) or (method in ("cg", "jacobi-cg") and n > krylov_max):
            continue
        label = f"{method} (rtol {rtol:g})"
        solver = timed_stage(rows, f"{label}: setup", n, lambda m=method, t=rtol: LinearSolver(
            Kff, method=m, rtol=t, maxiter=None if m.startswith("amg") else 20 * int(np.sqrt(n)) + 1000), repeats)
        timed_stage(rows, f"{label}: solve (reused setup)", n, lambda s=solver: s.solve(b), repeats)
        del solver  # each stage's peak memory counts what it needs, not what an earlier one left behind


def _network_stages(rows, n, g, el, repeats):
    """The whole network solve as a user calls it (the default method, ac-cg; amg-cg, the one before, beside
    it), and re-solves after 0.05 % of the bonds break with the previous solution reused.  Returns the
    reference solution (rtol 1e-12) the heat stages heat with."""
    from dem.network import solve_network

    ref = replace(solve_network(g, RHO_E, el, rtol=1e-12), solver=None)  # the reference: its factor not kept
    for rtol in (1e-10, 1e-6, 1e-3):
        sol = timed_stage(rows, f"network solve, fresh (rtol {rtol:g})", n,
                          lambda t=rtol: solve_network(g, RHO_E, el, rtol=t), repeats)
        rows[-1]["note"] = f"R - R(rtol 1e-12): {(sol.resistance_ohm / ref.resistance_ohm - 1):.1e} relative"
        del sol
    sol = timed_stage(rows, "network solve, fresh, amg-cg (rtol 1e-06)", n,
                      lambda: solve_network(g, RHO_E, el, rtol=1e-6, method="amg-cg"), repeats)
    rows[-1]["note"] = f"R - R(rtol 1e-12): {(sol.resistance_ohm / ref.resistance_ohm - 1):.1e} relative"
    del sol
    # re-solves: 0.05 % of the bonds break between solves, the previous solution is reused
    rng = np.random.default_rng(1)
    alive = np.ones(len(g.pairs), dtype=bool)
    prev = solve_network(g, RHO_E, el, rtol=1e-6)
    times, errs = [], []
    reset_peak()
    for _ in range(max(repeats, 3)):
        alive[rng.choice(np.nonzero(alive)[0], max(1, len(alive) // 2000), replace=False)] = False
        gi = g.after_breakage(alive)
        t0 = time.perf_counter()
        prev = solve_network(gi, RHO_E, el, rtol=1e-6, reuse=prev)
        times.append(time.perf_counter() - t0)
        tight = solve_network(gi, RHO_E, el, rtol=1e-12)
        errs.append(abs(prev.resistance_ohm / tight.resistance_ohm - 1))
        del tight
    del prev
    rows.append(stage_row(n, "network re-solve, 0.05 % bonds broken (reuse, rtol 1e-6)", times,
                          f"max |R - R(rtol 1e-12)|: {max(errs):.1e} relative"))
    print(f"  n={n:>8d} {'network re-solve (reuse)':52s} {np.median(times):9.4f} s", file=sys.stderr, flush=True)
    return ref


def _heat_stages(rows, n, d, g, el, ref, direct_max, krylov_max, repeats) -> None:
    """Heat steps with the Joule sources of the solved field ``ref``, both end faces held at 293.15 K: one
    explicit step, implicit steps (setup, then the next ones) with each solver, the tolerance study and the
    coupled steps."""
    from common.thermal import ROOM_TEMPERATURE_K, SCHEMES
    from dem.thermal import Stepper, joule_sources, thermal_system

    q = joule_sources(g, ref)
    fixed = {"top": (el["top"][0], ROOM_TEMPERATURE_K), "bottom": (el["bottom"][0], ROOM_TEMPERATURE_K)}
    system = thermal_system(g, STEEL_304L, q, fixed=fixed)
    T0 = np.full(d.n, ROOM_TEMPERATURE_K)
    T0[system.fixed] = system.fixed_K
    fi = system.free
    gdiag = system.G.diagonal()
    conducting = fi & (gdiag > 0)  # rattlers (no contact) have no conduction and no step bound
    dt_monotone = float(np.min(system.C[conducting] / gdiag[conducting]))
    explicit = Stepper(system, T0, dt_monotone, SCHEMES["explicit"], "direct", 1e-12)
    D = np.zeros(d.n)
    timed_stage(rows, "heat step, explicit", n, lambda: explicit.step(D), repeats)
    for method in ("ac-cg", "amg-cg", "jacobi-cg", "direct"):
        if (method == "direct" and n > direct_max) or (method == "jacobi-cg" and n > krylov_max):
            continue
        dt = 10 * dt_monotone
        st = timed_stage(rows, f"heat step, implicit ({method}, 10 dt_monotone): setup", n,
                         lambda m=method, dt=dt: Stepper(system, T0, dt, SCHEMES["backward-euler"], m, 1e-10), 1)
        state = {"D": np.zeros(d.n)}

        def step(st=st, state=state):
            state["D"], _ = st.step(state["D"])

        step()  # the first step (no initial guess yet)
        timed_stage(rows, f"heat step, implicit ({method}, 10 dt_monotone): next steps", n, step, max(repeats, 3))
        del st, state, step
    if n <= krylov_max:
        _step_tolerance(rows, n, system, T0, 10 * dt_monotone)
    if n <= krylov_max:  # 30 coupled steps a repeat: at 1e6 elements that is half an hour
        _coupled_steps(rows, n, g, el, ref, fixed, direct_max, repeats)


#: the tolerances of the implicit heat step's accuracy study, and its length in steps
STEP_RTOLS, STUDY_STEPS = (1e-10, 1e-6, 1e-5, 1e-4), 20


def _step_tolerance(rows, n, system, T0, dt):
    """The implicit step's solver tolerance chosen from its accuracy: ``STUDY_STEPS`` backward-Euler steps
    (jacobi-cg, 10 dt_monotone) at each of ``STEP_RTOLS``; the algebraic error (against rtol 1e-10) beside the
    scheme's own time error after as many steps (against Crank-Nicolson at dt / 4)."""
    from common.thermal import SCHEMES
    from dem.thermal.stepping import Stepper

    def march(scheme, step_s, rtol, k):
        st = Stepper(system, T0, step_s, SCHEMES[scheme], "jacobi-cg" if scheme == "backward-euler" else "ac-cg",
                     rtol)
        D, _ = st.step(np.zeros(system.n))  # the first step: no initial guess yet
        t0, first = time.perf_counter(), st.iterations
        for _ in range(k - 1):
            D, _ = st.step(D)
        return D, (time.perf_counter() - t0) / (k - 1), (st.iterations - first) / (k - 1)

    cn, _, _ = march("crank-nicolson", dt / 4, 1e-10, 4 * STUDY_STEPS)
    ref = None
    for rtol in STEP_RTOLS:
        reset_peak()
        D, per_step, its = march("backward-euler", dt, rtol, STUDY_STEPS)
        ref = D if ref is None else ref
        scale = np.abs(ref).max()
        note = (f"{its:.1f} PCG iterations a step; after {STUDY_STEPS} steps max|D - D(rtol 1e-10)| / max D = "
                f"{np.abs(D - ref).max() / scale:.1e}, backward Euler's time error (against Crank-Nicolson at "
                f"dt/4) {np.abs(ref - cn).max() / scale:.1e}")
        rows.append(stage_row(n, f"heat step, implicit (jacobi-cg, 10 dt_monotone, rtol {rtol:g}): next steps",
                         [per_step], note))
        rows[-1]["algebraic_error"] = float(np.abs(D - ref).max() / scale)
        rows[-1]["time_error"] = float(np.abs(ref - cn).max() / scale)
        print(f"  n={n:>8d} {'heat step, rtol ' + format(rtol, 'g'):52s} {per_step:9.4f} s  ({note})",
              file=sys.stderr, flush=True)


def _coupled_steps(rows, n, g, el, sol, fixed, direct_max, repeats):
    """A Crank-Nicolson step with rho_e(T) (the network re-solved every step, ``dem.network.Resolver``) against
    one with constant properties (the network solved once), both marginal: ``(t(2k steps) - t(k steps)) / k``,
    so that neither setup counts."""
    from common.thermal import Boundary, Drive, Stepping
    from dem.thermal import CoupledSolvers, simulate, simulate_coupled
    from materials import STEEL_304L, STEEL_304L_RHO_T

    method = "direct" if n <= direct_max else "ac-cg"
    k, t_end = 10, 0.01

    def run(steps, coupled):
        t0 = time.perf_counter()
        step = Stepping(t_end_s=t_end * steps / k, dt_s=t_end / k, scheme="crank-nicolson")
        if coupled:
            res = simulate_coupled(g, STEEL_304L_RHO_T, Drive(el), stepping=step, boundary=Boundary(fixed),
                                   solvers=CoupledSolvers(network_method=method, method=method, rtol=1e-10))
        else:
            res = simulate(g, sol, STEEL_304L, t_end_s=step.t_end_s, dt_s=step.dt_s, scheme=step.scheme, fixed=fixed,
                           method=method, rtol=1e-10)
        return time.perf_counter() - t0, res

    per = {}
    for coupled in (False, True):
        marg = []
        for _ in range(max(1, repeats)):
            (t1, _), (t2, res) = run(k, coupled), run(2 * k, coupled)
            marg.append(max(t2 - t1, 0.0) / k)
        per[coupled] = float(np.median(marg))
        label = "rho_e(T), network re-solved" if coupled else "constant properties, network solved once"
        note = ""
        if coupled:
            c = res.coupling
            note = (f"{c['network_solves'] / res.n_steps:.2f} network solves and {c['iterations'] / res.n_steps:.2f} "
                    f"heat solves a step, {c['network_iterations'] / max(c['network_solves'], 1):.1f} PCG iterations "
                    f"a network solve ({method}); coupled / constant = {per[True] / per[False]:.2f}")
        rows.append(stage_row(n, f"heat step, Crank-Nicolson, {label} (marginal)", marg, note))
        print(f"  n={n:>8d} {'coupled step' if coupled else 'uncoupled step':52s} {per[coupled]:9.4f} s",
              file=sys.stderr, flush=True)


def _exponents(df):
    """Least-squares slope of log t against log N per stage, over N >= 5000 (None with < 2 sizes)."""
    out = {}
    for stage, grp in df[df.n >= 5000].groupby("stage", sort=False):
        grp = grp[np.isfinite(grp.median_s) & (grp.median_s > 0)]
        if len(grp) >= 2 and stage != "bonds":
            out[stage] = float(np.polyfit(np.log(grp.n), np.log(grp.median_s), 1)[0])
    return out


def _targets(df, openpnm_csv: Path) -> list[str]:
    """The issue tracker's targets, checked against this run's numbers."""

    def t(stage, n):
        v = df[(df.stage == stage) & (df.n == n)].median_s
        return float(v.iloc[0]) if len(v) else None

    lines = ["| target | measured | verdict |", "|---|---|---|"]

    def add(name, value, limit, unit="s"):
        if value is None:
            lines.append(f"| {name} | not run (add the size to --sizes) | - |")
            return
        ok = value <= limit
        verdict = "met" if ok else f"missed by {value / limit:.1f}x"
        lines.append(f"| {name} (<= {limit:.3g} {unit}) | {value:.3g} {unit} | {verdict} |")

    warm = cached = None
    if openpnm_csv.is_file():
        import pandas as pd

        pnm = pd.read_csv(openpnm_csv)
        if (pnm.n == 200000).any():  # written by benchmarks.openpnm_compare
            row = pnm[pnm.n == 200000].iloc[0]
            warm = float(row.openpnm_warm_s)
            cached = float(row.openpnm_same_object_s) if "openpnm_same_object_s" in pnm else None
    fresh = t("network solve, fresh (rtol 1e-06)", 200000)
    again = t("network re-solve, 0.05 % bonds broken (reuse, rtol 1e-6)", 200000)
    add("network solve at 200000, fresh, rtol 1e-6", fresh, 0.4)
    amg = t("network solve, fresh, amg-cg (rtol 1e-06)", 200000)
    if fresh and amg:
        lines.append(f"| (the same with amg-cg, the method before, in this run) | {amg:.3g} s | ac-cg "
                     f"{amg / fresh:.2f}x faster |")
    add("network re-solve at 200000 after bond breakage (reuse)", again, 0.1)
    add("network solve at 1 000 000, fresh, rtol 1e-6", t("network solve, fresh (rtol 1e-06)", 1000000), 3.0)
    if warm:
        add(f"network solve at 200000, fresh: 5x faster than OpenPNM warm ({warm:.3g} s, reports/bench/openpnm.md)",
            fresh, warm / 5)
    if cached:
        add(f"network re-solve at 200000: faster than OpenPNM's cached re-run ({cached:.3g} s)", again, cached)
    tess = t("surfaces (dem-laguerre, tessellation)", 200000)
    add("dem-laguerre tessellation at 200000 within one network solve (its own, fresh, rtol 1e-6)",
        tess, t("network solve, dem-laguerre face electrodes, fresh (rtol 1e-6)", 200000))
    qh = t("dem-laguerre tessellation from Qhull's 4-D hull (the method before)", 200000)
    one = t("dem-laguerre tessellation, cells one by one, one thread", 200000)
    if tess and qh and one:
        lines.append(f"| (Qhull's hull, the method before, in this run; the cells on one thread) | {qh:.3g} s; "
                     f"{one:.3g} s | cells {qh / tess:.2f}x faster ({qh / one:.2f}x on one thread) |")
    steps = [v for v in (t(f"heat step, implicit ({m}, 10 dt_monotone): next steps", 200000)
                         for m in ("ac-cg", "amg-cg", "jacobi-cg")) if v is not None]
    add("implicit heat step at 200000 after the first (the fastest method, rtol 1e-10)", min(steps) if steps else None,
        0.05)
    study = df[(df.n == 200000) & df.stage.str.contains("10 dt_monotone, rtol")] if "time_error" in df else df[:0]
    fine = study[study.algebraic_error <= 0.01 * study.time_error]
    if len(fine):  # the loosest tolerance whose algebraic error stays below 1 % of the scheme's time error
        best = fine.loc[fine.median_s.idxmin()]
        add(f"implicit heat step at 200000 after the first, jacobi-cg at {best.stage.split('rtol ')[1].split(')')[0]}"
            f" (solver error {best.algebraic_error:.1e} of max D: <= 1 % of the scheme's time error, "
            f"{best.time_error:.1e})", float(best.median_s), 0.05)
    for n in sorted(df.n.unique()):
        c = t("heat step, Crank-Nicolson, rho_e(T), network re-solved (marginal)", n)
        u = t("heat step, Crank-Nicolson, constant properties, network solved once (marginal)", n)
        if c is not None and u:
            add(f"a coupled heat step at {n} against an uncoupled one (ratio)", c / u, 1.5, "x")
    add("200 000 elements packed", t("packing", 200000), 40)
    add("1 000 000 elements packed", t("packing", 1000000), 240)
    peak = df[df.n == 1000000].peak_rss_mb.max() if (df.n == 1000000).any() else None
    add("1 000 000 elements, peak memory", None if peak is None else float(peak) / 1024, 3, "GB")
    return lines


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(prog="python -m benchmarks.run", description=__doc__,
                                 formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--sizes", default="5000,20000,200000",
                    help="element counts (default 5000,20000,200000; add 1000000 for the million-element "
                         "targets: packing it takes ~20 min here, once, then it is cached)")
    ap.add_argument("--repeats", type=int, default=3, help="repeats per timed stage (default 3)")
    ap.add_argument("--direct-max", type=int, default=50000,
                    help="largest N for the sparse direct solver (default 50000: beyond, SuperLU fill-in takes "
                         "minutes and GBs)")
    ap.add_argument("--krylov-max", type=int, default=200000,
                    help="largest N for the unpreconditioned and Jacobi CG (default 200000: at 1e6 they need "
                         "thousands of iterations, minutes per solve)")
    ap.add_argument("--out", type=Path, default=ROOT / "reports" / "bench")
    ap.add_argument("--one", type=int, help=argparse.SUPPRESS)
    args = ap.parse_args(argv)
    if args.repeats < 1:
        ap.error(f"--repeats must be >= 1, got {args.repeats}")
    try:
        sizes = [int(s) for s in args.sizes.split(",")]
    except ValueError:
        ap.error(f"--sizes must be comma-separated integers, got {args.sizes!r}")
    if any(s < 10 for s in sizes):
        ap.error(f"--sizes: every element count must be >= 10, got {args.sizes!r}")
    cache = args.out / "cache"
    if args.one:
        print(json.dumps(one_size(args.one, args.repeats, args.direct_max, cache, args.krylov_max)))
        return 0
    import pandas as pd

    from common.files import atomic_write_text
    from workbench.provenance import run_provenance

    rows = []
    env = dict(os.environ, OMP_NUM_THREADS="1", OPENBLAS_NUM_THREADS="1", MKL_NUM_THREADS="1")
    for n in sizes:
        print(f"benchmark n = {n}", file=sys.stderr, flush=True)
        out = subprocess.run([sys.executable, "-m", "benchmarks.run", "--one", str(n), "--repeats",
                              str(args.repeats), "--direct-max", str(args.direct_max), "--krylov-max",
                              str(args.krylov_max), "--out", str(args.out)],
                             cwd=ROOT, stdout=subprocess.PIPE, check=True, text=True, env=env)
        rows += json.loads(out.stdout)
    df = pd.DataFrame(rows)
    args.out.mkdir(parents=True, exist_ok=True)
    atomic_write_text(args.out / "bench.csv", df.to_csv(index=False, float_format="%.6g"))
    table = df.pivot_table(index="stage", columns="n", values="median_s", sort=False)
    mem = df.pivot_table(index="stage", columns="n", values="peak_rss_mb", sort=False)
    expo = _exponents(df)
    notes = df[df.note.astype(str) != ""].groupby("stage", sort=False).note.apply(lambda s: "; ".join(
        f"N={n}: {v}" for n, v in zip(df.loc[s.index, "n"], s, strict=True)))
    cmd = "python -m benchmarks.run" + ("" if args.sizes == "5000,20000,200000" else f" --sizes {args.sizes}") \
        + ("" if args.repeats == 3 else f" --repeats {args.repeats}")
    from .hugepages import policy

    lines = ["# DEM engine stage timings", "", run_provenance(cmd), "",
             f"Memory: {policy()} (reports/bench/hugepages.md).", "",
             "Every stage runs with one thread (the CPU is shared) but the packing from 20 000 elements (its "
             "pair forces and Verlet list on numba's threads, the same packing on any number) and the "
             "dem-laguerre tessellation, whose cells are built on numba's threads (both cores; its one-thread "
             "time is its own row); times are medians of "
             f"{args.repeats} repeats [s], rod r = 1 mm, l = 5 mm, seed 1. 'k' is the fitted exponent of "
             "t ~ N^k over the sizes run. The 'bonds' row is the number of contacts, not a time.", "",
             "| stage | " + " | ".join(f"N = {n}" for n in table.columns) + " | k |",
             "|---" * (2 + len(table.columns)) + "|"]
    for stage, r in table.iterrows():
        fmt = "{:.0f}" if stage == "bonds" else "{:.4g}"
        k = f"{expo[stage]:.2f}" if stage in expo else "-"
        lines.append(f"| {stage} | " + " | ".join(fmt.format(v) if np.isfinite(v) else "-" for v in r)
                     + f" | {k} |")
    lines += ["", "Notes per stage:", ""] + [f"- {stage}: {note}" for stage, note in notes.items()]
    lines += ["", "## Targets", ""] + _targets(df, args.out / "openpnm.csv")
    lines += ["", "## Peak resident memory [MB] during each stage (process high-water mark)", "",
              "| stage | " + " | ".join(f"N = {n}" for n in mem.columns) + " |",
              "|---" * (1 + len(mem.columns)) + "|"]
    for stage, r in mem.iterrows():
        lines.append(f"| {stage} | " + " | ".join(f"{v:.0f}" if np.isfinite(v) else "-" for v in r) + " |")
    load = df.pivot_table(index="stage", columns="n", values="load_1min", sort=False)
    lines += ["", "## Load average (1 min) at the end of each stage", "",
              "What else the machine was doing (2 cores: above 1.0 a stage shared a core). Largest per size: "
              + ", ".join(f"N = {n}: {load[n].max():.2f}" for n in load.columns) + ".", "",
              "| stage | " + " | ".join(f"N = {n}" for n in load.columns) + " |",
              "|---" * (1 + len(load.columns)) + "|"]
    for stage, r in load.iterrows():
        lines.append(f"| {stage} | " + " | ".join(f"{v:.2f}" if np.isfinite(v) else "-" for v in r) + " |")
    lines += ["", "Paper table I (5000 elements, 16 000 contacts, Eigen on one i7-4980HQ core): CG 24 ms, "
              "Cholesky 33 ms, LU 114 ms.", ""]
    atomic_write_text(args.out / "bench.md", "\n".join(lines))
    print(f"wrote {args.out / 'bench.md'}", file=sys.stderr)
    return 0


if __name__ == "__main__":
    sys.exit(main())
