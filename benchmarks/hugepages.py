"""numpy's transparent-huge-page advice against none (``make bench`` -> ``reports/bench/hugepages.md``).

On Linux numpy asks the kernel for transparent huge pages on every array of 4 MB or more
(``madvise(MADV_HUGEPAGE)``; ``NUMPY_MADVISE_HUGEPAGE`` switches it, read when numpy is imported).  Where
the kernel's policy is ``defrag = madvise`` and no huge page is free, each first touch of such an array
enters a synchronous compaction instead of taking an ordinary page (numpy issue #31590).  This measures
what that costs a user here: the same stages, each in a fresh process per setting, the settings
alternating, each call after ``IDLE_S`` seconds of idleness (as a user's calls come, so that memory freed
by one call is not simply reused by the next): a fresh 100 MB array, contact detection, a fresh network
solve (rtol 1e-6) and the dem-laguerre model, on the bench's rod of 200 000 elements.  The Makefile sets
``NUMPY_MADVISE_HUGEPAGE=0`` for every target (README, "Performance").
"""

from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parent.parent
#: seconds of idleness before each timed call
IDLE_S = 4.0
#: the numpy setting of each side: numpy's default (advice on) and the Makefile's
SETTINGS = ("1", "0")


def policy() -> str:
    """The kernel's transparent-huge-page policy (the selected word of ``enabled`` and ``defrag``), the huge
    pages in use now, and numpy's setting in this environment."""
    sel = {}
    for name in ("enabled", "defrag"):
        try:
            words = Path(f"/sys/kernel/mm/transparent_hugepage/{name}").read_text().split()
            sel[name] = next((w.strip("[]") for w in words if w.startswith("[")), "?")
        except OSError:
            sel[name] = "n/a"
    anon = "n/a"
    try:
        anon = next(ln.split(":")[1].strip() for ln in Path("/proc/meminfo").read_text().splitlines()
                    if ln.startswith("AnonHugePages"))
    except (OSError, StopIteration):
        pass
    return (f"THP enabled = {sel['enabled']}, defrag = {sel['defrag']}, AnonHugePages {anon}; "
            f"NUMPY_MADVISE_HUGEPAGE = {os.environ.get('NUMPY_MADVISE_HUGEPAGE', 'unset (numpy: advice on)')}")


def _worker(n: int, calls: int, cache: Path) -> dict:
    from dem import Cylinder, build, detect_contacts, on_face
    from dem.domain import Domain
    from dem.laguerre import tessellate
    from dem.network import solve_network
    from materials import STEEL_304L

    from .timing import packed_rod

    d = packed_rod([], n, cache)
    rod = Cylinder((0, 0, 0), (0, 0, 1), 1e-3, 5e-3)
    tessellate(d.x[:300], d.r[:300], rod)  # compiled (or loaded from numba's cache) before the clock starts
    bonds = detect_contacts(d.x, d.r)
    d = Domain(d.x, d.r, bonds, d.meta)
    g = build(d)
    el = {"top": (on_face(d, rod, "top"), 1.0), "bottom": (on_face(d, rod, "bottom"), 0.0)}
    stages = {"a fresh 100 MB array (np.ones)": lambda: np.ones(100 * 2**20 // 8),
              "contacts": lambda: detect_contacts(d.x, d.r),
              "network solve, fresh (rtol 1e-6)": lambda: solve_network(g, STEEL_304L.rho_e, el, rtol=1e-6),
              "surfaces (dem-laguerre, tessellation)": lambda: build(d, "dem-laguerre", rod)}
    out = {}
    for name, fn in stages.items():
        times = []
        for _ in range(calls):
            time.sleep(IDLE_S)
            t0 = time.perf_counter()
            fn()
            times.append(time.perf_counter() - t0)
        out[name] = times
    return {"times": out, "policy": policy(), "load_1min": os.getloadavg()[0]}


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(prog="python -m benchmarks.hugepages", description=__doc__,
                                 formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--n", type=int, default=200000, help="elements of the rod (default 200000; cached packing)")
    ap.add_argument("--rounds", type=int, default=2, help="fresh processes per setting, alternating (default 2)")
    ap.add_argument("--calls", type=int, default=3, help="timed calls per stage and process (default 3)")
    ap.add_argument("--out", type=Path, default=ROOT / "reports" / "bench")
    ap.add_argument("--worker", action="store_true", help=argparse.SUPPRESS)
    args = ap.parse_args(argv)
    for name in ("n", "rounds", "calls"):
        if getattr(args, name) < (10 if name == "n" else 1):
            ap.error(f"--{name} must be >= {10 if name == 'n' else 1}, got {getattr(args, name)}")
    if args.worker:
        print(json.dumps(_worker(args.n, args.calls, args.out / "cache")))
        return 0
    from common.files import atomic_write_text
    from workbench.provenance import run_provenance

    runs = {s: [] for s in SETTINGS}
    for r in range(args.rounds):
        for s in SETTINGS:
            print(f"huge pages: round {r + 1}/{args.rounds}, NUMPY_MADVISE_HUGEPAGE={s}", file=sys.stderr, flush=True)
            env = dict(os.environ, NUMPY_MADVISE_HUGEPAGE=s, OMP_NUM_THREADS="1", OPENBLAS_NUM_THREADS="1")
            res = subprocess.run([sys.executable, "-m", "benchmarks.hugepages", "--worker", "--n", str(args.n),
                                  "--calls", str(args.calls), "--out", str(args.out)],
                                 cwd=ROOT, stdout=subprocess.PIPE, check=True, text=True, env=env)
            runs[s].append(json.loads(res.stdout))
    stages = list(runs[SETTINGS[0]][0]["times"])
    med = {s: {k: float(np.median([t for run in runs[s] for t in run["times"][k]])) for k in stages}
           for s in SETTINGS}
    cmd = "python -m benchmarks.hugepages" + ("" if args.n == 200000 else f" --n {args.n}")
    lines = ["# numpy's huge-page advice against none", "", run_provenance(cmd), "",
             f"Rod of {args.n} elements; each stage called {args.calls} times in each of {args.rounds} fresh "
             f"processes per setting (alternating), each call after {IDLE_S:g} s idle; medians [s].", "",
             "Kernel policy, per process: " + "; ".join(sorted({run["policy"] for s in SETTINGS for run in runs[s]})),
             "", "Load average (1 min) at each process's end: "
             + ", ".join(f"{run['load_1min']:.2f}" for s in SETTINGS for run in runs[s]), "",
             "| stage | advice on (numpy's default) | advice off (the Makefile's) | on / off |", "|---|---|---|---|"]
    for k in stages:
        on, off = med["1"][k], med["0"][k]
        lines.append(f"| {k} | {on:.3f} | {off:.3f} | {on / off:.2f} |")
    lines.append("")
    args.out.mkdir(parents=True, exist_ok=True)
    atomic_write_text(args.out / "hugepages.md", "\n".join(lines))
    atomic_write_text(args.out / "hugepages.json", json.dumps(runs, indent=1))
    print(f"wrote {args.out / 'hugepages.md'}", file=sys.stderr)
    return 0


if __name__ == "__main__":
    sys.exit(main())
