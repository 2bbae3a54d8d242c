"""Refinement studies and timings of the FEM references the cases use (numbers in README.md).

    python -m fem_reference.studies notch    # R and notch temperature, P2, graded meshes
    python -m fem_reference.studies plate    # potential at P1 and P2, P2
    python -m fem_reference.studies bench [1|2]   # DOFs vs meshing / assembly / solve time, peak RSS

Material: AISI 304L (paper table II): rho_e 0.73e-6 ohm m, density 7900 kg/m^3, c 500 J/(kg K),
lambda 15 W/(m K); eta = 1; 1 V; adiabatic; t = 0.01 s.
"""

from __future__ import annotations

import json
import resource
import subprocess
import sys
import time

from cases.geometry import MM, notch, plate

from .conduction import solve_conduction
from .heat import solve_heat
from .mesh import load_mesh
from .refinement import refinement_study

RHO_E, RHO_C, C, LAM = 0.73e-6, 7900.0, 500.0, 15.0


def notch_point(h: float, dt: float = 1e-3) -> dict:
    """R [ohm] and the temperature rise [K] at the notch centre after 0.01 s, on a P2 graded mesh."""
    s = notch()
    t0 = time.perf_counter()
    path = s.mesh(h, order=2, grading={"h_min": h / 4, "dist_max": 0.25 * MM})
    t1 = time.perf_counter()
    cond = solve_conduction(path, 1 / RHO_E, {"right": 1.0, "left": 0.0}, order=2)
    heat = solve_heat(cond, RHO_C, C, LAM, t_end=0.01, dt=dt, scheme="cn", probes=s.probes)
    t2 = time.perf_counter()
    return {"h": h, "ndofs": int(cond.ndofs), "R": cond.resistance_ohm,
            "T": float(heat.probe_history_K["notch"][-1]), "V": float(cond.probe([s.probes["notch"]])[0]),
            "imbalance": heat.energy_balance["imbalance"],
            "mesh_s": t1 - t0, "solve_s": t2 - t1}


def plate_point(h: float) -> dict:
    """Potential [V] at P1 and P2 of the plate, 1 V on the hole, 0 V on the edge y = 0, P2 curved."""
    s = plate()
    t0 = time.perf_counter()
    path = s.mesh(h, order=2)
    t1 = time.perf_counter()
    cond = solve_conduction(path, 1 / RHO_E, {"source": 1.0, "ground": 0.0}, order=2)
    t2 = time.perf_counter()
    v = cond.probe([s.probes["P1"], s.probes["P2"]])
    return {"h": h, "ndofs": int(cond.ndofs), "P1": float(v[0]), "P2": float(v[1]), "R": cond.resistance_ohm,
            "mesh_s": t1 - t0, "solve_s": t2 - t1}


def _study(points: list[dict], key: str):
    return refinement_study([p["h"] for p in points], [p[key] for p in points],
                            ndofs=[p["ndofs"] for p in points],
                            wall_s=[p["mesh_s"] + p["solve_s"] for p in points])


def bench_one(order: int, h: float) -> dict:
    """One timing point on the plate (meshing, loading, assembly, solve, peak RSS); own process."""
    t0 = time.perf_counter()
    path = plate().mesh(h, order=order)
    t1 = time.perf_counter()
    fem = load_mesh(path)
    t2 = time.perf_counter()
    cond = solve_conduction(fem, 1 / RHO_E, {"source": 1.0, "ground": 0.0}, order=order, method="amg")
    rss = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024  # MiB (Linux: KiB)
    return {"order": order, "h_mm": h / MM, "ndofs": int(cond.ndofs), "mesh_s": t1 - t0, "load_s": t2 - t1,
            "assemble_s": cond.timings_s["assemble"], "solve_s": cond.timings_s["solve"],
            "cg_iterations": cond.info.iterations, "peak_rss_MiB": rss}


def main(argv: list[str]) -> None:
    what = argv[0] if argv else "notch"
    if what == "notch":
        pts = [notch_point(h * MM) for h in (0.2, 0.14, 0.1, 0.07)]
        for p in pts:
            print(json.dumps(p), flush=True)
        print("### notch resistance [ohm]\n" + _study(pts, "R").table("R [ohm]"))
        print("### notch temperature rise at (3.5, 0.5, 0.5) mm after 0.01 s [K]\n"
              + _study(pts, "T").table("T [K]"))
        fine = notch_point(0.1 * MM, dt=2.5e-4)
        print(f"time step check at h = 0.1 mm: T(dt=1e-3) vs T(dt=2.5e-4): "
              f"{(pts[2]['T'] - fine['T']) / fine['T']:+.2e}")
    elif what == "plate":
        pts = [plate_point(h * MM) for h in (1.6, 1.13, 0.8, 0.57)]
        for p in pts:
            print(json.dumps(p), flush=True)
        for k in ("P1", "P2", "R"):
            print(f"### plate {k}\n" + _study(pts, k).table(k))
    elif what == "bench":
        sizes = {1: (1.0, 0.5, 0.3, 0.2), 2: (1.6, 0.8, 0.57, 0.4)}
        if len(argv) > 1:  # e.g. "bench 2": one order only
            sizes = {int(argv[1]): sizes[int(argv[1])]}
        print("| order | h [mm] | DOFs | mesh s | load s | assemble s | solve s | CG its | peak RSS MiB |")
        print("|---|---|---|---|---|---|---|---|---|")
        for order, hs in sizes.items():
            for h in hs:
                out = subprocess.run([sys.executable, "-m", "fem_reference.studies", "bench-one", str(order),
                                      str(h * MM)], capture_output=True, text=True, check=True).stdout
                r = json.loads(out.strip().splitlines()[-1])
                print(f"| {order} | {r['h_mm']:g} | {r['ndofs']} | {r['mesh_s']:.2f} | {r['load_s']:.2f} | "
                      f"{r['assemble_s']:.2f} | {r['solve_s']:.2f} | {r['cg_iterations']} | "
                      f"{r['peak_rss_MiB']:.0f} |", flush=True)
    elif what == "bench-one":
        print(json.dumps(bench_one(int(argv[1]), float(argv[2]))))
    else:
        raise SystemExit(f"unknown study {what!r}: notch, plate, bench")


if __name__ == "__main__":
    main(sys.argv[1:])
