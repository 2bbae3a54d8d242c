"""CAD solids against primitives (``make bench``): packing and tessellation of the same rod given both ways.

    python -m benchmarks.cad --sizes 5000,20000   -> reports/bench/cad.md

The paper's rod (r = 1 mm, l = 5 mm) as the exact ``dem.Cylinder`` and as a CAD part: built in OpenCASCADE,
written to STEP, read back and triangulated (``geometry.from_step``, default surface size).  Per size, the
seeds asked (1-3), one thread: the packing time (the triangulated solid with its wall lists; and, for the
record, the same solid asking its exact distance every iteration instead), the dem-laguerre tessellation (exact
cylinder clipping against clipping by the triangulated surface), the resistance each gives, and libigl's distance
query rate.  The two packings are not the same packing (the faceted rod is a little smaller), so the ratio is
of wall times for the same request.
"""

from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parent.parent


def _rod_step(folder: Path):
    import gmsh

    from geometry import from_step, write_step

    def builder():
        gmsh.model.occ.addCylinder(0, 0, 0, 0, 0, 5e-3, 1e-3)

    path = write_step(builder, folder / "rod.step", "rod")
    return from_step(path, faces={"top": lambda p: abs(p[2] - 5e-3) < 1e-9, "bottom": lambda p: abs(p[2]) < 1e-9})


class _Plain:
    """A container's distance without its wall list: the per-iteration query the wall list replaces."""

    def __init__(self, c):
        self.c, self.bounds, self.volume = c, c.bounds, c.volume

    def sdf(self, x):
        return self.c.sdf(x)

    def sdf_gradient(self, x):
        return self.c.sdf_gradient(x)

    def scaled(self, factor, grid=0.0):  # the packing's frame, as the surface's own: the same packing
        return _Plain(self.c.scaled(factor, grid))


def _timed(fn):
    t0 = time.perf_counter()
    out = fn()
    return out, time.perf_counter() - t0


def measure(n: int, folder: Path, seeds=(1,), repeats: int = 2) -> list[dict]:
    """Per solid: the packings of ``seeds`` (their total time and iterations: a quench's iteration count
    varies from seed to seed by up to 1.7x, so one seed says little), the tessellation and R of the first.
    The two solids' packings of a seed are timed in turn, ``repeats`` times, and each keeps its fastest: on a
    shared machine the speed drifts by tens of per cent within minutes, and a ratio of two runs minutes apart
    measured the drift."""
    import dem
    from materials import STEEL_304L

    cyl = dem.Cylinder((0, 0, 0), (0, 0, 1), 1e-3, 5e-3)
    mesh = _rod_step(folder).container()
    solids = (("Cylinder", cyl), ("STEP, triangulated", mesh))
    for _, c in solids:  # compiled (or loaded from numba's cache) before the clock starts: a packing and a
        dem.build(dem.pack(c, n=300, seed=2).with_contacts(), "dem-laguerre", c)  # tessellation of 300
    t_pack = {label: 0.0 for label, _ in solids}
    iterations = {label: 0 for label, _ in solids}
    first = {}  # the first seed's packing of each solid: its tessellation and R
    for seed in seeds:
        best, its = {}, {}
        for _ in range(repeats):
            for label, c in solids:
                ds, t = _timed(lambda c=c, seed=seed: dem.pack(c, n=n, seed=seed))
                best[label] = min(best.get(label, np.inf), t)
                first.setdefault(label, ds)
                its[label] = ds.meta["packing"]["iterations"]  # the same packing each time
        for label, _ in solids:
            t_pack[label] += best[label]
            iterations[label] += its[label]
    rows = []
    ends = {"top": ("top", 1.0), "bottom": ("bottom", 0.0)}
    for label, c in solids:
        d = first[label].with_contacts()
        g, t_tess = _timed(lambda d=d, c=c: dem.build(d, "dem-laguerre", c))
        sol = dem.solve_network(g, STEEL_304L.rho_e, dem.electrodes(g, d, c, ends))
        r_exact = STEEL_304L.rho_e * 5e-3 / c.volume * 5e-3
        rows.append({"n": n, "solid": label, "triangles": len(getattr(c, "t", ())), "pack_s": t_pack[label],
                     "iterations": iterations[label], "tessellation_s": t_tess,
                     "R_over_rho_l2_by_V": sol.resistance_ohm / r_exact - 1})
    _, t_plain = _timed(lambda: dem.pack(_Plain(mesh), n=n, seed=1))
    rows[-1]["pack_plain_s"] = t_plain
    x = np.random.default_rng(0).uniform(-1e-3, 1e-3, (100_000, 3)) + [0, 0, 2.5e-3]
    mesh.sdf(x[:10])
    _, t_q = _timed(lambda: mesh.sdf(x))
    rows[-1]["query_us"] = 1e6 * t_q / len(x)
    return rows


_FIXED = """
import sys, time
from pathlib import Path
t0 = time.perf_counter()
import dem
from benchmarks.cad import _rod_step
t1 = time.perf_counter()
solid = _rod_step(Path(sys.argv[1]))
t2 = time.perf_counter()
mesh = solid.container()
t3 = time.perf_counter()
dem.pack(mesh, n=1000, seed=1)
t4 = time.perf_counter()
dem.pack(mesh, n=1000, seed=1)
t5 = time.perf_counter()
cyl = dem.Cylinder((0, 0, 0), (0, 0, 1), 1e-3, 5e-3)
dem.pack(cyl, n=1000, seed=1)
t6 = time.perf_counter()
dem.pack(cyl, n=1000, seed=1)
t7 = time.perf_counter()
print(t1 - t0, t2 - t1, t3 - t2, t4 - t3, t5 - t4, t6 - t5, t7 - t6)
"""


def fixed_costs(folder: Path) -> dict:
    """The triangulated route's fixed costs at 1000 elements, in a fresh process (numba's kernels loaded
    from its cache, not compiled): reading the STEP file, triangulating it and checking the surface (the
    container), the first packing (kernels loaded, distance structures built) and a second one (the
    packing's own time), beside the Cylinder's first and second."""
    import os
    import subprocess

    env = dict(os.environ, PYTHONPATH=str(ROOT))
    out = subprocess.run([sys.executable, "-c", _FIXED, str(folder)], env=env, check=True, capture_output=True,
                         text=True).stdout.split()
    keys = ("import_s", "step_s", "container_s", "mesh_first_s", "mesh_second_s", "cyl_first_s", "cyl_second_s")
    return dict(zip(keys, map(float, out), strict=True))


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(prog="python -m benchmarks.cad", description=__doc__,
                                 formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--sizes", default="5000,20000", help="element counts (default 5000,20000)")
    ap.add_argument("--seeds", default="1,2,3", help="packing seeds, timed together (default 1,2,3)")
    ap.add_argument("--repeats", type=int, default=2,
                    help="timings of each packing, the two solids in turn; the fastest kept (default 2)")
    ap.add_argument("--out", type=Path, default=ROOT / "reports" / "bench")
    args = ap.parse_args(argv)
    if args.repeats < 1:
        ap.error(f"--repeats must be an integer >= 1 (timings of each packing), got {args.repeats}")
    from common.files import atomic_write_text
    from workbench.provenance import run_provenance

    args.out.mkdir(parents=True, exist_ok=True)
    seeds = tuple(int(s) for s in args.seeds.split(","))
    rows = []
    for n in (int(s) for s in args.sizes.split(",")):
        print(f"cad n = {n}", file=sys.stderr, flush=True)
        rows += measure(n, args.out / "cache", seeds, args.repeats)
    fx = fixed_costs(args.out / "cache")  # numba's cache is warm after the sizes above
    lines = ["# CAD solids against primitives: the rod both ways", "",
             run_provenance(f"python -m benchmarks.cad --sizes {args.sizes} --seeds {args.seeds} "
                            f"--repeats {args.repeats}"), "",
             __doc__.split("\n\n")[2], "",
             f"Packing: the {len(seeds)} seeds {args.seeds} together (time and iterations summed; each seed's two "
             f"packings timed in turn {args.repeats} times, the fastest of each kept); per iteration: "
             "the packing's time over its iterations, beside the Cylinder's.  Tessellation and R: the first seed.",
             "",
             "| N | solid | triangles | packing (s) | iterations | packing / Cylinder's | per iteration / Cylinder's "
             "| tessellation (s) | tessellation / Cylinder's | R / (rho l^2 / V) - 1 |", "|---" * 10 + "|"]
    for n in sorted({r["n"] for r in rows}):
        ref = next(r for r in rows if r["n"] == n and r["solid"] == "Cylinder")
        for r in (r for r in rows if r["n"] == n):
            per_it = (r["pack_s"] / r["iterations"]) / (ref["pack_s"] / ref["iterations"])
            lines.append(f"| {n} | {r['solid']} | {r['triangles'] or '-'} | {r['pack_s']:.2f} | {r['iterations']} | "
                         f"{r['pack_s'] / ref['pack_s']:.2f} | {per_it:.2f} | {r['tessellation_s']:.2f} | "
                         f"{r['tessellation_s'] / ref['tessellation_s']:.2f} | {r['R_over_rho_l2_by_V']:+.1e} |")
    mesh_rows = [r for r in rows if "pack_plain_s" in r]
    lines += ["", "Without its wall lists (the exact distance asked every iteration, libigl's AABB tree) the "
              "triangulated rod packs in " + ", ".join(f"{r['pack_plain_s']:.2f} s (N = {r['n']})" for r in mesh_rows)
              + f"; libigl answers a distance query in {mesh_rows[0]['query_us']:.1f} us a point (1e5 points).", "",
              "## Fixed costs at 1000 elements", "",
              "In a fresh process, numba's kernels loaded from its cache: the triangulated route's own costs "
              "beside the Cylinder's.", "",
              "| step | STEP rod (s) | Cylinder (s) |", "|---|---|---|",
              f"| import dem | {fx['import_s']:.2f} | (the same) |",
              f"| write and read the STEP file (OpenCASCADE) | {fx['step_s']:.2f} | - |",
              f"| triangulate, check the surface (winding, shells), the CAD surface at the vertices | "
              f"{fx['container_s']:.2f} | - |",
              f"| first packing (kernels loaded, distance structures built) | {fx['mesh_first_s']:.2f} | "
              f"{fx['cyl_first_s']:.2f} |",
              f"| second packing | {fx['mesh_second_s']:.2f} | {fx['cyl_second_s']:.2f} |", ""]
    atomic_write_text(args.out / "cad.md", "\n".join(lines))
    print(f"wrote {args.out / 'cad.md'}", file=sys.stderr)
    return 0


if __name__ == "__main__":
    sys.exit(main())
