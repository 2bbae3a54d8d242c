"""Stage timings of the DEM engine: ``make bench`` -> ``reports/bench/bench.md`` and ``bench.csv``.

For each element count N (a rod r = 1 mm, l = 5 mm, as the paper's table I), in a fresh process so that
peak memory is per size: packing, contact detection, the surface model, assembly of K, and each linear
solver (setup + solve) for the resistance problem.  Times are medians of ``--repeats`` runs (packing: one
run, it is the slow stage); peak memory is the process's resident-set high-water mark (VmHWM), reset
before each stage.  Compare variants by their ratios in the same run: the machine is shared and noisy.
"""

from __future__ import annotations

import argparse
import json
import subprocess
import sys
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parent.parent
PAPER_TABLE_I = {"cg": 0.024, "cholesky": 0.033, "lu": 0.114}  # 5000 elements, one i7-4980HQ core [s]


def _reset_peak():
    try:
        Path("/proc/self/clear_refs").write_text("5")
    except OSError:
        pass


def _peak_mb() -> float:
    try:
        for line in Path("/proc/self/status").read_text().splitlines():
            if line.startswith("VmHWM:"):
                return int(line.split()[1]) / 1024
    except OSError:
        pass
    return float("nan")


def _stage(rows, name, n, fn, repeats=1):
    times = []
    _reset_peak()
    out = None
    for _ in range(repeats):
        t0 = time.perf_counter()
        out = fn()
        times.append(time.perf_counter() - t0)
    rows.append({"n": n, "stage": name, "median_s": float(np.median(times)), "min_s": float(np.min(times)),
                 "repeats": repeats, "peak_rss_mb": _peak_mb()})
    print(f"  n={n:>8d} {name:28s} {np.median(times):9.4f} s  (peak {rows[-1]['peak_rss_mb']:.0f} MB)",
          file=sys.stderr, flush=True)
    return out


def one_size(n: int, repeats: int, direct_max: int) -> list[dict]:
    from dem import Cylinder, build, on_face, pack
    from dem.contacts import detect_contacts
    from dem.domain import Domain
    from dem.network import laplacian, reduce_network
    from dem.solvers import LinearSolver

    rows: list[dict] = []
    rod = Cylinder((0, 0, 0), (0, 0, 1), 1e-3, 5e-3)
    d = _stage(rows, "packing", n, lambda: pack(rod, n=n, seed=1))
    bonds = _stage(rows, "contacts", n, lambda: detect_contacts(d.x, d.r), repeats)
    d = Domain(d.x, d.r, bonds, d.meta)
    g = _stage(rows, "surfaces (dem-paper)", n, lambda: build(d), repeats)
    c = g.shape_m / 0.73e-6
    _stage(rows, "assembly K", n, lambda: laplacian(d.n, g.pairs, c), repeats)
    top, bot = on_face(d, rod, "top"), on_face(d, rod, "bottom")
    rs = _stage(rows, "boundary conditions", n,
                lambda: reduce_network(g, 0.73e-6, {"top": (top, 1.0), "bottom": (bot, 0.0)}), repeats)
    Kff, b = rs.Kff, rs.rhs
    rows.append({"n": n, "stage": "bonds", "median_s": float(len(bonds)), "min_s": float("nan"), "repeats": 0,
                 "peak_rss_mb": float("nan")})
    for method in ("amg-cg", "jacobi-cg", "cg", "direct"):
        if method == "direct" and n > direct_max:
            continue
        solver = _stage(rows, f"{method}: setup", n, lambda m=method: LinearSolver(Kff, method=m, rtol=1e-8),
                        repeats)
        _stage(rows, f"{method}: solve (reused setup)", n, lambda s=solver: s.solve(b), repeats)
    return rows


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(prog="python -m benchmarks.run", description=__doc__,
                                 formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--sizes", default="5000,20000,200000", help="element counts (default 5000,20000,200000)")
    ap.add_argument("--repeats", type=int, default=5, help="repeats per timed stage (default 5)")
    ap.add_argument("--direct-max", type=int, default=50000,
                    help="largest N for the sparse direct solver (default 50000: beyond, SuperLU fill-in takes minutes "
                         "and GBs)")
    ap.add_argument("--out", type=Path, default=ROOT / "reports" / "bench")
    ap.add_argument("--one", type=int, help=argparse.SUPPRESS)
    args = ap.parse_args(argv)
    if args.one:
        print(json.dumps(one_size(args.one, args.repeats, args.direct_max)))
        return 0
    import pandas as pd

    from cases.report import provenance
    from dem.io import atomic_write_text

    rows = []
    for n in (int(s) for s in args.sizes.split(",")):
        print(f"benchmark n = {n}", file=sys.stderr, flush=True)
        out = subprocess.run([sys.executable, "-m", "benchmarks.run", "--one", str(n), "--repeats",
                              str(args.repeats), "--direct-max", str(args.direct_max)], cwd=ROOT,
                             stdout=subprocess.PIPE, check=True, text=True)
        rows += json.loads(out.stdout)
    df = pd.DataFrame(rows)
    args.out.mkdir(parents=True, exist_ok=True)
    buf = df.to_csv(index=False, float_format="%.6g")
    atomic_write_text(args.out / "bench.csv", buf)
    table = df.pivot_table(index="stage", columns="n", values="median_s", sort=False)
    mem = df.pivot_table(index="stage", columns="n", values="peak_rss_mb", sort=False)
    lines = ["# DEM engine stage timings", "", provenance(f"python -m benchmarks.run --sizes {args.sizes}"), "",
             "Median wall time [s] of each stage (rod r = 1 mm, l = 5 mm; solvers at rtol 1e-8; the 'bonds' "
             "row is the number of contacts, not a time):", "",
             "| stage | " + " | ".join(f"N = {n}" for n in table.columns) + " |",
             "|---" * (1 + len(table.columns)) + "|"]
    for stage, r in table.iterrows():
        fmt = "{:.0f}" if stage == "bonds" else "{:.4g}"
        lines.append(f"| {stage} | " + " | ".join(fmt.format(v) if np.isfinite(v) else "-" for v in r) + " |")
    lines += ["", "Peak resident memory [MB] during each stage (process high-water mark):", "",
              "| stage | " + " | ".join(f"N = {n}" for n in mem.columns) + " |",
              "|---" * (1 + len(mem.columns)) + "|"]
    for stage, r in mem.iterrows():
        lines.append(f"| {stage} | " + " | ".join(f"{v:.0f}" if np.isfinite(v) else "-" for v in r) + " |")
    lines += ["", "Paper table I (5000 elements, 16 000 contacts, Eigen on one i7-4980HQ core): CG 24 ms, "
              "Cholesky 33 ms, LU 114 ms.", ""]
    atomic_write_text(args.out / "bench.md", "\n".join(lines))
    print(f"wrote {args.out / 'bench.md'}", file=sys.stderr)
    return 0


if __name__ == "__main__":
    sys.exit(main())
