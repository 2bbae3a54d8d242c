"""Cost of the torsion case (``make bench``): the whole run and its parts, per element count.

``python -m benchmarks.torsion --sizes 5000,20000`` -> ``reports/bench/torsion.md``.  One run per size
(seed 1, one thread): the run is long and its parts are averaged over its increments already.
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
KEYS = ("bonds", "solves", "broken_bonds", "mechanics_solve_s_per_solve", "mechanics_solve_s_per_increment",
        "electrical_solve_s_per_increment", "run_s")


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(prog="python -m benchmarks.torsion", description=__doc__,
                                 formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--sizes", default="5000", help="element counts (default 5000; 20000 takes ~25 min)")
    ap.add_argument("--out", type=Path, default=ROOT / "reports" / "bench")
    args = ap.parse_args(argv)
    from cases.torsion import CASE
    from common.files import atomic_write_text
    from workbench.provenance import run_provenance

    lines = ["# Torsion case: cost of a run", "", run_provenance(f"python -m benchmarks.torsion --sizes {args.sizes}"),
             "", "Seed 1; quasi-static loading to the cut or 0.08 rad; mechanics: block-Jacobi CG (6 x 6 blocks) "
             "from the previous state; electrical re-solve only after increments with breaks.", "",
             "| N | " + " | ".join(KEYS) + " |", "|---" * (len(KEYS) + 1) + "|"]
    for n in (int(s) for s in args.sizes.split(",")):
        print(f"torsion n = {n}", file=sys.stderr, flush=True)
        rows = {r["quantity"]: r["value"] for r in CASE.run_point("dem-paper", n, 1) if "theta_rad" not in r}
        lines.append(f"| {n} | " + " | ".join(f"{rows[k]:.4g}" for k in KEYS) + " |")
        print(lines[-1], file=sys.stderr, flush=True)
    args.out.mkdir(parents=True, exist_ok=True)
    atomic_write_text(args.out / "torsion.md", "\n".join(lines) + "\n")
    return 0


if __name__ == "__main__":
    sys.exit(main())
