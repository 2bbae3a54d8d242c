"""Our network solve side by side with OpenPNM's OhmicConduction on the same resistor network.

    .venv/bin/python -m benchmarks.openpnm_compare [--sizes 5000,200000] [--repeats 5] [--profile]

For each N: a rod r = 1 mm, l = 5 mm packed with ``dem.pack(Cylinder(...), n=N, seed=1)`` (cached in
``reports/bench/cache/rod_n<N>_s1.npz``, shared with ``benchmarks.run``; the 200000 packing takes minutes), contacts
``dem.contacts.detect_contacts``, the dem-paper graph ``dem.build``, rho_e = 0.73e-6 ohm m, the
elements touching the top face at 1 V and the bottom face at 0 V.  The network is exported
(``reports/bench/cache/openpnm_rod<N>.npz``: pairs, conductances shape_m / rho_e [S], coordinates, electrode
indices, voltages) *without its floating clusters* (clusters touching no electrode: dem.network excludes them
from the solve, OpenPNM refuses a clustered network); the unfiltered network is exported beside it to record
what OpenPNM says about it, and our R is checked unchanged by the filtering.

Two fresh processes per N, imports excluded from every time:

- ours (``.venv``): ``dem.network.solve_network`` (reduction + AMG-CG setup + solve, rtol 1e-10) first call and
  warm calls (median); ``solvers.LinearSolver`` setup and solve separately at rtol 1e-10 and 1e-6, with
  the resistance from the dissipated power (R = dV^2 / P, quadratic in the solution error) and from the
  electrode current (R = dV / I; see the report for why the two agree);
- OpenPNM (``.venv-bench``, created here on first use from ``benchmarks/openpnm-requirements.txt``:
  OpenPNM + pypardiso, so that its default solver is PardisoSpsolve; the worker records that it is):
  ``benchmarks/openpnm_worker.py`` times the first ``run()``, re-solves on fresh algorithm objects with the
  factorization dropped (the warm column), and ``run()`` again on the same object (pypardiso then reuses the
  factorization of the identical matrix), with the time split between assembly and PARDISO.

Writes ``reports/bench/openpnm.md`` and ``openpnm.csv`` (atomically) and exits 1 if R differs from OpenPNM's
by more than 1e-8 relative.  Progress goes to stderr.  Timings are wall times on a shared machine: compare
the two columns of one run, not runs of different days.
"""

from __future__ import annotations

import argparse
import datetime as _dt
import hashlib
import importlib.util
import json
import os
import platform
import subprocess
import sys
import time
from pathlib import Path

import numpy as np

from materials import STEEL_304L

ROOT = Path(__file__).resolve().parent.parent
BENCH_VENV = ROOT / ".venv-bench"
REQUIREMENTS = ROOT / "benchmarks" / "openpnm-requirements.txt"
WORKER = ROOT / "benchmarks" / "openpnm_worker.py"
CACHE = ROOT / "reports" / "bench" / "cache"
RHO_E = STEEL_304L.rho_e  # [ohm m]
V_TOP, V_BOTTOM = 1.0, 0.0
R_TOL = 1e-8  # required agreement of R with OpenPNM's, relative


def log(msg: str) -> None:
    print(msg, file=sys.stderr, flush=True)


def _atomic_write(path: Path, write) -> None:
    """``write(tmp)`` then rename onto ``path`` (dem.io.atomic_path), creating the folder first."""
    from common.files import atomic_path

    path.parent.mkdir(parents=True, exist_ok=True)
    with atomic_path(path) as tmp:
        write(tmp)


# -- the side environment -------------------------------------------------------------------------------------
def bench_python() -> Path:
    """``.venv-bench/bin/python``, creating the venv and installing the requirements when missing or stale."""
    py = BENCH_VENV / "bin" / "python"
    stamp = BENCH_VENV / ".installed"
    want = hashlib.sha256(REQUIREMENTS.read_bytes()).hexdigest()
    if py.exists() and stamp.exists() and stamp.read_text().strip() == want:
        return py
    base = getattr(sys, "_base_executable", None) or sys.executable
    if not py.exists():
        log(f"creating {BENCH_VENV} with {base}")
        subprocess.run([base, "-m", "venv", str(BENCH_VENV)], check=True)
    log(f"installing {REQUIREMENTS.relative_to(ROOT)} into {BENCH_VENV.name} (once)")
    subprocess.run([str(py), "-m", "pip", "install", "--quiet", "--upgrade", "pip"], check=True)
    subprocess.run([str(py), "-m", "pip", "install", "--quiet", "-r", str(REQUIREMENTS)], check=True)
    stamp.write_text(want + "\n")
    return py


# -- the network on our side ----------------------------------------------------------------------------------
def rod():
    from dem import Cylinder

    return Cylinder((0, 0, 0), (0, 0, 1), 1e-3, 5e-3)


def cached_domain(n: int):
    """The packed rod of N elements, seed 1: the same cache as ``benchmarks.run`` (packed once, with its time)."""
    from benchmarks.timing import packed_rod

    return packed_rod([], n, CACHE)


def network(n: int):
    """(domain, graph, top, bottom): the benchmark network, contacts detected afresh."""
    from dem import Domain, build, detect_contacts, on_face

    d = cached_domain(n)
    d = Domain(d.x, d.r, detect_contacts(d.x, d.r), d.meta)
    c = rod()
    return d, build(d), on_face(d, c, "top"), on_face(d, c, "bottom")


def export(n: int) -> Path:
    """Write the network without its floating clusters (and the unfiltered one beside) for OpenPNM."""
    from dem.network import reduce_network

    d, g, top, bottom = network(n)
    rs = reduce_network(g, RHO_E, {"top": (top, V_TOP), "bottom": (bottom, V_BOTTOM)})
    keep = ~rs.floating
    new = np.full(d.n, -1, dtype=np.int64)
    new[keep] = np.arange(int(keep.sum()))
    both = keep[g.pairs[:, 0]] & keep[g.pairs[:, 1]]
    if np.any(keep[g.pairs[:, 0]] != keep[g.pairs[:, 1]]):
        raise AssertionError("a pair joins a floating element to a connected one")
    conductance = g.shape_m / RHO_E
    path = CACHE / f"openpnm_rod{n}.npz"

    def write(tmp):
        with open(tmp, "wb") as fh:
            np.savez(fh, pairs=new[g.pairs[both]], conductance_S=conductance[both], shape_m=g.shape_m[both],
                     coords=d.x[keep], volume_m3=g.volume_m3[keep], top=new[top], bottom=new[bottom],
                     v_top=V_TOP, v_bottom=V_BOTTOM, n_full=d.n, n_floating=int(rs.floating.sum()),
                     pairs_full=g.pairs, conductance_full_S=conductance, coords_full=d.x, top_full=top,
                     bottom_full=bottom)

    _atomic_write(path, write)
    log(f"  exported {path.relative_to(ROOT)}: {int(keep.sum())} pores ({int(rs.floating.sum())} floating left "
        f"out), {int(both.sum())} throats, {len(top)} + {len(bottom)} electrode pores")
    return path


def _median_time(fn, repeats):
    times, out = [], None
    for _ in range(repeats):
        t = time.perf_counter()
        out = fn()
        times.append(time.perf_counter() - t)
    return times, out


#: above this 1-minute load average per core the machine is shared: no ratio is written
LOAD_PER_CORE = 0.5
#: how long a size waits for the machine to settle below that load before it starts [s]
SETTLE_S = 240


def _settle(cpus: int) -> float:
    """Wait (up to ``SETTLE_S``) until the 1-minute load average is at most ``LOAD_PER_CORE`` per core, so that
    both sides start on a quiet machine; returns the load average then (the table's; above the limit, no
    ratio is written)."""
    t0 = time.perf_counter()
    while os.getloadavg()[0] > LOAD_PER_CORE * cpus and time.perf_counter() - t0 < SETTLE_S:
        time.sleep(5)
    return os.getloadavg()[0]

def ours_worker(n: int, repeats: int) -> dict:
    """Our side, in a fresh process: solve_network first / warm, LinearSolver split at two tolerances."""
    import pyamg  # noqa: F401  - imports excluded from the timings, as on the OpenPNM side
    import scipy.sparse.linalg  # noqa: F401

    from dem.graph import TransportGraph
    from dem.network import reduce_network, solve_network
    from solvers import LinearSolver

    d, g, top, bottom = network(n)
    pots = {"top": (top, V_TOP), "bottom": (bottom, V_BOTTOM)}
    t = time.perf_counter()
    sol = solve_network(g, RHO_E, pots)
    first_s = time.perf_counter() - t
    log(f"  [ours] first solve_network {first_s:.3f} s, R = {sol.resistance_ohm:.12e} ohm "
        f"({sol.solve.iterations} {sol.solve.method} iterations, {sol.n_floating} floating)")
    warm, _ = _median_time(lambda: solve_network(g, RHO_E, pots), repeats)
    log(f"  [ours] warm solve_network: median {np.median(warm):.3f} s")

    # the filtered network that OpenPNM gets: same R?
    e = np.load(CACHE / f"openpnm_rod{n}.npz")
    gf = TransportGraph(e["pairs"], e["shape_m"], e["volume_m3"], "dem-paper (exported)")
    solf = solve_network(gf, RHO_E, {"top": (e["top"], V_TOP), "bottom": (e["bottom"], V_BOTTOM)})
    filt_rel = abs(solf.resistance_ohm - sol.resistance_ohm) / sol.resistance_ohm

    rs = reduce_network(g, RHO_E, pots)
    pairs, c = g.pairs, rs.c
    dv = V_TOP - V_BOTTOM
    top_current = rs.owner == rs.names.index("top")
    split = {}
    for rtol in (1e-10, 1e-6):
        setup, first, reused, res = [], [], [], None
        for _ in range(repeats):  # a fresh solver each time: its first solve includes pyamg's lazy coarse pinv
            t = time.perf_counter()
            solver = LinearSolver(rs.Kff, method=sol.solve.method, rtol=rtol)  # the default's method
            t1 = time.perf_counter()
            res = solver.solve(rs.rhs)
            t2 = time.perf_counter()
            solver.solve(rs.rhs)
            reused.append(time.perf_counter() - t2)
            setup.append(t1 - t)
            first.append(t2 - t1)
        u = rs.u.copy()
        u[rs.free] = res.x
        u[rs.floating] = 0.0
        du = u[pairs[:, 0]] - u[pairs[:, 1]]
        r_power = dv * dv / float(np.sum(c * du * du))
        r_current = dv / float((rs.K @ u)[top_current].sum())
        split[f"{rtol:g}"] = {"setup_s": setup, "solve_s": first, "reused_solve_s": reused,
                              "iterations": res.iterations, "residual": res.residual, "R_power_ohm": r_power,
                              "R_current_ohm": r_current}
        log(f"  [ours] rtol {rtol:g}: setup {np.median(setup):.3f} s, first solve {np.median(first):.3f} s, "
            f"reused solve {np.median(reused):.3f} s ({res.iterations} it, residual {res.residual:.1e}), "
            f"R(P) = {r_power:.12e}, R(I) = {r_current:.12e}")
    return {"n": n, "elements": int(d.n), "bonds": int(len(g.pairs)), "n_floating": int(sol.n_floating),
            "first_s": first_s, "warm_s": warm, "R_ohm": float(sol.resistance_ohm),
            "iterations": int(sol.solve.iterations), "kcl_residual": float(sol.kcl_residual),
            "R_filtered_ohm": float(solf.resistance_ohm), "R_filtered_rel": float(filt_rel), "split": split}


# -- the report -----------------------------------------------------------------------------------------------
def machine() -> dict:
    model = platform.processor() or platform.machine()
    cpus = os.cpu_count()
    try:
        out = subprocess.run(["lscpu"], capture_output=True, text=True, check=True).stdout
        info = {k.strip(): v.strip() for k, _, v in (ln.partition(":") for ln in out.splitlines())}
        model = info.get("Model name", model)
        cpus = int(info.get("CPU(s)", cpus))
    except (OSError, subprocess.CalledProcessError, ValueError):
        pass
    return {"model": model, "cpus": cpus, "python": platform.python_version()}


def _med(x):
    return float(np.median(x))


def write_reports(rows: list[dict], details: list[dict], out: Path, command: str, mach: dict, pnm: dict) -> None:
    import pandas as pd

    out.mkdir(parents=True, exist_ok=True)
    csv = pd.DataFrame(rows).to_csv(index=False, float_format="%.12g")
    _atomic_write(out / "openpnm.csv", lambda tmp: Path(tmp).write_text(csv))
    k = rows[0]["repeats"] if rows else 0
    date = _dt.datetime.now(_dt.timezone.utc).strftime("%Y-%m-%d %H:%M UTC")
    v = pnm.get("versions", {})
    lines = [
        "# Our network solve against OpenPNM", "",
        f"- command: `{command}`", f"- date: {date}",
        f"- machine: {mach['model']}, {mach['cpus']} cores (`lscpu`), shared with other runs; Python "
        f"{mach['python']}",
        f"- OpenPNM {v.get('openpnm')}, pypardiso {v.get('pypardiso')} (MKL {v.get('mkl')}, "
        f"{pnm.get('mkl_max_threads')} MKL threads), numpy {v.get('numpy')}, scipy {v.get('scipy')}, in "
        "`.venv-bench` (`benchmarks/openpnm-requirements.txt`)",
        f"- OpenPNM's default solver: `{pnm.get('default_solver')}` (`Workspace().settings.default_solver`; "
        f"PARDISO matrix type {pnm.get('pardiso_mtype')}, real non-symmetric); every run below went through it "
        "(counted by wrapping `PardisoSpsolve.solve`)",
        "",
        "Rod r = 1 mm, l = 5 mm, `dem.pack(..., seed=1)`, dem-paper graph, rho_e = 0.73e-6 ohm m, top face 1 V, "
        "bottom 0 V. Same network on both sides (floating clusters left out: OpenPNM refuses them). Wall times "
        f"[s]; warm = median of {k}. OpenPNM first = the first `alg.run()` in a fresh process (imports and object "
        "construction excluded); OpenPNM warm = a new `OhmicConduction` with its BCs and `run()`, pypardiso's "
        "stored factorization dropped before each (a changed network must be factorized again). Ours = "
        "`dem.network.solve_network` (reduction, setup, CG to rtol 1e-10 with its default preconditioner, currents), "
        "first call in a fresh process and warm repeats. Ratio = OpenPNM warm / ours warm (> 1: ours is faster); "
        f"each size waits up to {SETTLE_S} s for the load average to fall to {LOAD_PER_CORE} per core, and no ratio "
        "is written where it did not (a loaded machine slows OpenPNM's two-thread PARDISO more than our one-thread "
        "solve). R relative "
        "difference = |R_ours - R_OpenPNM| / R_OpenPNM, R_OpenPNM = dV / I from `alg.rate` at the top electrode, "
        "R_ours = dV^2 / P.", "",
        "| N | pores | throats | OpenPNM first s | OpenPNM warm s | ours first s | ours warm s | ratio warm/warm "
        "| R relative difference | load average (1 min) before the size |",
        "|---|---|---|---|---|---|---|---|---|---|",
    ]
    for r in rows:
        busy = r["load_avg_1min"] > LOAD_PER_CORE * mach["cpus"]
        ratio = (f"not written: load {r['load_avg_1min']:.2f} > {LOAD_PER_CORE} per core" if busy
                 else f"{r['ratio_warm']:.2f}")
        lines.append(f"| {r['n']} | {r['pores']} | {r['throats']} | {r['openpnm_first_s']:.3f} | "
                     f"{r['openpnm_warm_s']:.3f} | {r['ours_first_s']:.3f} | {r['ours_warm_s']:.3f} | "
                     f"{ratio} | {r['R_rel_diff']:.1e} | {r['load_avg_1min']:.2f} |")
    lines += ["", "## Details", ""]
    lines += ["| N | OpenPNM: run() again on the same object (factorization reused) s | OpenPNM build network + "
              "phase + algorithm s | ours setup / first solve / reused solve, rtol 1e-10 s (iterations) "
              "| ours setup / first solve / reused solve, rtol 1e-6 s (iterations) | R(P) at 1e-6 vs OpenPNM "
              "| R(I) at 1e-6 vs OpenPNM | R filtered vs full network (ours) | floating elements |",
              "|---|---|---|---|---|---|---|---|---|"]
    for r in rows:
        lines.append(f"| {r['n']} | {r['openpnm_same_object_s']:.3f} | {r['openpnm_build_s']:.3f} | "
                     f"{r['ours_setup_1e-10_s']:.3f} / {r['ours_solve_1e-10_s']:.3f} / "
                     f"{r['ours_reused_solve_1e-10_s']:.3f} ({r['ours_iter_1e-10']}) | "
                     f"{r['ours_setup_1e-6_s']:.3f} / {r['ours_solve_1e-6_s']:.3f} / "
                     f"{r['ours_reused_solve_1e-6_s']:.3f} ({r['ours_iter_1e-6']}) | "
                     f"{r['R_power_1e-6_rel']:.1e} | {r['R_current_1e-6_rel']:.1e} | {r['R_filtered_rel']:.1e} | "
                     f"{r['n_floating']} |")
    keys = list(details[0]["split"]) if details else []
    lines += ["", "Where one OpenPNM run goes (the last repeat of each kind; calls in brackets; the PARDISO rows are "
              "inside `PardisoSpsolve.solve`):", "",
              "| N | run | total s | " + " | ".join(keys) + " |", "|---" * (3 + len(keys)) + "|"]
    for dd in details:
        for label, total, split, calls in (("fresh object", dd["total"], dd["split"], dd["calls"]),
                                           ("same object again", dd["same_total"], dd["same_split"],
                                            dd["same_calls"])):
            lines.append(f"| {dd['n']} | {label} | {total:.3f} | " + " | ".join(
                f"{split.get(key, 0.0):.3f} ({calls.get(key, 0)})" for key in keys) + " |")
    lines += [""]
    for dd in details:
        if dd.get("floating"):
            f = dd["floating"]
            lines.append(f"- N = {dd['n']}, the unfiltered network ({dd['n_floating']} floating elements): "
                         + (f"OpenPNM refuses it: `{f['message']}`" if f["refused"] else
                            f"OpenPNM solves it, R = {f['R_ohm']:.10e} ohm"))
    lines += ["", "R(P) = dV^2 / P is quadratic in the solution error at the Dirichlet solution. R(I) = dV / I (the "
              "top electrode's reaction current) would be linear in it for an arbitrary approximate solution, but "
              "for a (preconditioned) CG iterate from x0 = 0 the residual is orthogonal to the iterate "
              "(b^T x = x^T K_ff x), which makes dV I = P exactly: the two columns agree, both quadratic. OpenPNM's "
              "R is dV / I from a direct solve; its own R(P) differs from it by "
              + ", ".join(f"{r['R_openpnm_power_rel']:.0e}" for r in rows) + " relative.", ""]
    text = "\n".join(lines)
    _atomic_write(out / "openpnm.md", lambda tmp: Path(tmp).write_text(text))


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(prog="python -m benchmarks.openpnm_compare", description=__doc__,
                                 formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--sizes", default="5000,200000", help="element counts, comma-separated (default 5000,200000)")
    ap.add_argument("--repeats", type=int, default=5, help="warm repeats per timing, median reported (default 5)")
    ap.add_argument("--profile", action="store_true",
                    help="also write a cProfile listing of one OpenPNM run to "
                    "reports/bench/cache/openpnm_profile_<N>.txt")
    ap.add_argument("--out", type=Path, default=ROOT / "reports" / "bench",
                    help="report folder (default reports/bench)")
    ap.add_argument("--ours-worker", type=int, help=argparse.SUPPRESS)
    args = ap.parse_args(argv)
    if args.repeats < 1:
        ap.error("--repeats must be >= 1")
    if args.ours_worker:
        print(json.dumps(ours_worker(args.ours_worker, args.repeats)))
        return 0
    if importlib.util.find_spec("openpnm") is not None:
        log(f"WARNING: openpnm is importable from {sys.executable}: it belongs in .venv-bench only")
    sizes = [int(s) for s in args.sizes.split(",") if s.strip()]
    py = bench_python()
    mach = machine()
    rows, details, pnm, ok = [], [], {}, True
    for n in sizes:
        load = _settle(mach["cpus"])
        log(f"n = {n} (load average {load:.2f} before it)")
        npz = export(n)
        ours = json.loads(subprocess.run(
            [sys.executable, "-m", "benchmarks.openpnm_compare", "--ours-worker", str(n), "--repeats",
             str(args.repeats)], cwd=ROOT, stdout=subprocess.PIPE, check=True, text=True).stdout)
        cmd = [str(py), str(WORKER), str(npz), "--repeats", str(args.repeats)]
        if args.profile:
            cmd += ["--profile", str(CACHE / f"openpnm_profile_{n}.txt")]
        pnm = json.loads(subprocess.run(cmd, cwd=ROOT, stdout=subprocess.PIPE, check=True, text=True).stdout)
        raw = json.dumps({"ours": ours, "openpnm": pnm}, indent=1)
        _atomic_write(CACHE / f"openpnm_raw_{n}.json", lambda tmp, t=raw: Path(tmp).write_text(t))
        if not pnm["first_calls"].get("PardisoSpsolve.solve (all)"):
            raise RuntimeError(f"OpenPNM did not use PardisoSpsolve (default solver {pnm['default_solver']!r})")
        r_pnm = pnm["R_ohm"]
        rel = abs(ours["R_ohm"] - r_pnm) / r_pnm
        sp6 = ours["split"]["1e-06"]
        s10 = ours["split"]["1e-10"]
        row = {"n": n, "elements": ours["elements"], "pores": pnm["pores"], "throats": pnm["throats"],
               "n_floating": ours["n_floating"], "repeats": args.repeats,
               "openpnm_first_s": pnm["first_run_s"], "openpnm_warm_s": _med(pnm["fresh_s"]),
               "openpnm_same_object_s": _med(pnm["same_object_s"]), "openpnm_build_s": pnm["build_s"],
               "ours_first_s": ours["first_s"], "ours_warm_s": _med(ours["warm_s"]),
               "ratio_warm": _med(pnm["fresh_s"]) / _med(ours["warm_s"]),
               "R_openpnm_ohm": r_pnm, "R_ours_ohm": ours["R_ohm"], "R_rel_diff": rel,
               "R_openpnm_power_rel": abs(pnm["R_power_ohm"] - r_pnm) / r_pnm,
               "ours_setup_1e-10_s": _med(s10["setup_s"]), "ours_solve_1e-10_s": _med(s10["solve_s"]),
               "ours_reused_solve_1e-10_s": _med(s10["reused_solve_s"]), "ours_iter_1e-10": s10["iterations"],
               "ours_setup_1e-6_s": _med(sp6["setup_s"]), "ours_solve_1e-6_s": _med(sp6["solve_s"]),
               "ours_reused_solve_1e-6_s": _med(sp6["reused_solve_s"]), "ours_iter_1e-6": sp6["iterations"],
               "R_power_1e-10_rel": abs(s10["R_power_ohm"] - r_pnm) / r_pnm,
               "R_power_1e-6_rel": abs(sp6["R_power_ohm"] - r_pnm) / r_pnm,
               "R_current_1e-6_rel": abs(sp6["R_current_ohm"] - r_pnm) / r_pnm,
               "R_filtered_rel": ours["R_filtered_rel"], "openpnm_kcl_residual": pnm["kcl_residual"],
               "ours_kcl_residual": ours["kcl_residual"], "load_avg_1min": load}
        rows.append(row)
        details.append({"n": n, "total": pnm["fresh_s"][-1], "split": pnm["fresh_split"],
                        "calls": pnm["fresh_calls"], "floating": pnm["floating_check"],
                        "n_floating": ours["n_floating"], "same_total": pnm["same_object_s"][-1],
                        "same_split": pnm["same_split"], "same_calls": pnm["same_calls"]})
        verdict = "ok" if rel <= R_TOL else f"FAIL (> {R_TOL:g})"
        ok &= rel <= R_TOL
        log(f"  n = {n}: R ours {ours['R_ohm']:.12e}, OpenPNM {r_pnm:.12e}, relative difference {rel:.2e} {verdict}; "
            f"warm OpenPNM {row['openpnm_warm_s']:.3f} s vs ours {row['ours_warm_s']:.3f} s")
    command = "python -m benchmarks.openpnm_compare " + " ".join(argv if argv is not None else sys.argv[1:])
    write_reports(rows, details, args.out, command.strip(), mach, pnm)
    log(f"wrote {args.out / 'openpnm.md'} and openpnm.csv")
    return 0 if ok else 1


if __name__ == "__main__":
    sys.exit(main())
