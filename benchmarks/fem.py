"""The FEM reference's own cost and convergence, beyond what the cases' sweeps run.

    python -m benchmarks.fem bench [--orders 1,2]      # plate: DOFs against meshing / load / assembly / solve time
    python -m benchmarks.fem refine notch 0.2,0.14,0.1,0.07 [--model fem-p2]   # a case's reference on finer meshes
    python -m benchmarks.fem dt notch 0.1e-3 [--dt 2.5e-4]   # the time step's share of the notch reference's error

Each writes a Markdown table to ``reports/bench/fem_<what>.md``.  ``refine`` and ``dt`` run the case's own
``run_reference`` (its geometry, material, electrodes and measured quantities; no second definition of the
reference); ``bench`` runs each mesh in a fresh process so that the peak memory is that mesh's.
"""

from __future__ import annotations

import argparse
import copy
import json
import resource
import subprocess
import sys
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
BENCH_SIZES_MM = {1: (1.0, 0.5, 0.3, 0.2), 2: (1.6, 0.8, 0.57, 0.4)}


def bench_one(order: int, h: float) -> dict:
    """One timing point on the plate (meshing, loading, assembly, solve, peak RSS), in this process."""
    from fem_reference import load_mesh, solve_conduction
    from geometry import plate
    from materials import STEEL_304L

    t0 = time.perf_counter()
    path = plate().mesh(h, order=order)
    t1 = time.perf_counter()
    fem = load_mesh(path)
    t2 = time.perf_counter()
    cond = solve_conduction(fem, STEEL_304L.rho_e, {"source": ("source", 1.0), "ground": ("ground", 0.0)},
                            order=order, method="amg-cg")
    rss = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024  # MiB (Linux: KiB)
    return {"order": order, "h_mm": h * 1e3, "ndofs": int(cond.ndofs), "mesh_s": t1 - t0, "load_s": t2 - t1,
            "assemble_s": cond.timings_s["assemble"], "solve_s": cond.timings_s["solve"],
            "cg_iterations": cond.solve.iterations, "peak_rss_MiB": rss}


def bench(orders) -> list[str]:
    lines = ["| order | h [mm] | DOFs | mesh s | load s | assemble s | solve s | CG its | peak RSS MiB |",
             "|---|---|---|---|---|---|---|---|---|"]
    for order in orders:
        for h in BENCH_SIZES_MM[order]:
            out = subprocess.run([sys.executable, "-m", "benchmarks.fem", "bench-one", str(order), str(h * 1e-3)],
                                 cwd=ROOT, capture_output=True, text=True, check=True).stdout
            r = json.loads(out.strip().splitlines()[-1])
            lines.append(f"| {order} | {r['h_mm']:g} | {r['ndofs']} | {r['mesh_s']:.2f} | {r['load_s']:.2f} | "
                         f"{r['assemble_s']:.2f} | {r['solve_s']:.2f} | {r['cg_iterations']} | "
                         f"{r['peak_rss_MiB']:.0f} |")
            print(lines[-1], file=sys.stderr, flush=True)
    return lines


def refine(case_name: str, sizes_m, model: str) -> list[str]:
    """The case's reference quantities on each mesh, their observed order and Richardson limit."""
    import pandas as pd

    from fem_reference import refinement_study
    from workbench.loader import load_case

    case = load_case(case_name)
    frames = []
    for h in sizes_m:
        print(f"{case_name} {model} h = {h:g} m", file=sys.stderr, flush=True)
        df = pd.DataFrame(case.run_reference(model, h))
        frames.append(df.assign(h_m=h))
    df = pd.concat(frames, ignore_index=True)
    scalar = df[~df.quantity.str.contains(":") & df.value.notna()]
    lines = []
    for quantity, g in scalar.groupby("quantity"):
        g = g.sort_values("h_m", ascending=False)
        if g.value.nunique() < len(g) or len(g) < 3:
            continue
        study = refinement_study(g.h_m.to_numpy(), g.value.to_numpy(), ndofs=g.n_elements.to_numpy(),
                                 wall_s=g.wall_s.to_numpy())
        lines += [f"### `{quantity}`", "", study.table(quantity), ""]
    return lines


def dt_check(case_name: str, h: float, dt: float) -> list[str]:
    """The case's reference at mesh size ``h`` with its own time step and with ``dt``: the time step's share."""
    from workbench.loader import load_case

    case = load_case(case_name)
    if not hasattr(case, "fem_dt_s"):
        raise SystemExit(f"case {case_name!r} has no FEM time step (fem_dt_s)")
    fine = copy.copy(case)
    fine.fem_dt_s = dt
    model = case.references[-1][0]
    a = {r["quantity"]: r["value"] for r in case.run_reference(model, h)}
    b = {r["quantity"]: r["value"] for r in fine.run_reference(model, h)}
    lines = [f"{model}, h = {h:g} m: dt = {case.fem_dt_s:g} s against dt = {dt:g} s", "",
             "| quantity | case's dt | finer dt | relative change |", "|---|---|---|---|"]
    for q in sorted(set(a) & set(b)):
        if ":" in q or not b[q]:
            continue
        lines.append(f"| `{q}` | {a[q]:.8g} | {b[q]:.8g} | {(a[q] - b[q]) / b[q]:+.2e} |")
    return lines


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(prog="python -m benchmarks.fem", description=__doc__,
                                 formatter_class=argparse.RawDescriptionHelpFormatter)
    sub = ap.add_subparsers(dest="what", required=True)
    b = sub.add_parser("bench", help="plate: DOFs against time and memory, one process per mesh")
    b.add_argument("--orders", default="1,2", help="Lagrange orders (default 1,2)")
    one = sub.add_parser("bench-one")
    one.add_argument("order", type=int)
    one.add_argument("h", type=float)
    r = sub.add_parser("refine", help="a case's reference quantities on the given mesh sizes [mm]")
    r.add_argument("case")
    r.add_argument("sizes_mm", help="comma-separated mesh sizes in mm, coarse to fine")
    r.add_argument("--model", default="fem-p2")
    d = sub.add_parser("dt", help="a case's transient reference with a finer time step")
    d.add_argument("case")
    d.add_argument("h", type=float, help="mesh size [m]")
    d.add_argument("--dt", type=float, default=2.5e-4, help="the finer time step [s] (default 2.5e-4)")
    ap.add_argument("--out", type=Path, default=ROOT / "reports" / "bench")
    args = ap.parse_args(argv)
    if args.what == "bench-one":
        print(json.dumps(bench_one(args.order, args.h)))
        return 0
    from common.files import atomic_write_text
    from workbench.provenance import run_provenance

    if args.what == "bench":
        body = bench([int(o) for o in args.orders.split(",")])
        name = "fem_bench.md"
    elif args.what == "refine":
        body = refine(args.case, [float(s) * 1e-3 for s in args.sizes_mm.split(",")], args.model)
        name = f"fem_refine_{args.case}.md"
    else:
        body = dt_check(args.case, args.h, args.dt)
        name = f"fem_dt_{args.case}.md"
    args.out.mkdir(parents=True, exist_ok=True)
    text = "\n".join([f"# FEM reference: {args.what}", "", run_provenance("python -m benchmarks.fem "
                                                                      + " ".join(sys.argv[1:])), "", *body, ""])
    atomic_write_text(args.out / name, text)
    print(f"wrote {args.out / name}", file=sys.stderr)
    return 0


if __name__ == "__main__":
    sys.exit(main())
