"""Command line: ``python -m cases {list,run,report} ...`` (``--help`` on each)."""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

from . import runner
from .report import write_case_report, write_index


def _ints(text: str) -> list[int]:
    try:
        values = [int(t) for t in text.split(",") if t.strip()]
    except ValueError as exc:
        raise argparse.ArgumentTypeError(f"expected comma-separated integers, got {text!r}") from exc
    if not values:  # an empty list would silently fall back to the case's default sweep
        raise argparse.ArgumentTypeError(f"expected at least one integer, got {text!r}")
    return values


def _names(text: str) -> list[str]:
    names = [t.strip() for t in text.split(",") if t.strip()]
    if not names:
        raise argparse.ArgumentTypeError(f"expected at least one name, got {text!r}")
    return names


_SCHEDULER_HELP = ("address of a running Dask scheduler, e.g. tcp://10.0.0.5:8786: run the sweep points on its "
                   "workers instead of local processes (--jobs is then ignored). Start it with 'dask scheduler' "
                   "and workers with 'dask worker ADDRESS --nworkers K --nthreads 1' on machines that have this "
                   "project installed at the same commit; results and cache stay on this machine, and the same "
                   "numbers come out (default: run locally, no server needed)")


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(prog="python -m cases", description=(
        "Validation cases of the DEM electrical/thermal model against theory and FEM. Results go to "
        "reports/<case>/ (results.csv, report.md, plots, fields/ for ParaView)."))
    sub = ap.add_subparsers(dest="command", required=True)
    sub.add_parser("list", help="list the built-in cases and their default sweeps")
    run = sub.add_parser("run", help="run (or resume) a case's sweep and write its report", description=(
        "Run a case: a built-in name (see 'list') or a path to your own .py file defining CASE. Finished "
        "sweep points are cached in <out>/cache and reused; --force recomputes them."))
    run.add_argument("case", help="built-in case name or path to a .py file defining CASE")
    run.add_argument("--sizes", type=_ints, help="element counts, e.g. 1000,2000,5000 (default: the case's)")
    run.add_argument("--seeds", type=_ints, help="packing seeds, e.g. 1,2,3 (default: the case's)")
    run.add_argument("--models", type=_names, help="conductance models, e.g. dem-paper (default: the case's)")
    run.add_argument("--out", type=Path, help="output folder (default reports/<case>)")
    run.add_argument("--jobs", type=int, default=1, help="worker processes (default 1)")
    run.add_argument("--force", action="store_true", help="recompute cached points")
    run.add_argument("--quiet", action="store_true", help="no progress bar")
    run.add_argument("--scheduler", metavar="ADDRESS", help=_SCHEDULER_HELP)
    rep = sub.add_parser("report", help="run every built-in case at its default sweep and write reports/")
    rep.add_argument("--jobs", type=int, default=1, help="worker processes (default 1)")
    rep.add_argument("--scheduler", metavar="ADDRESS", help=_SCHEDULER_HELP)
    args = ap.parse_args(argv)

    if args.command == "list":
        for name in runner.BUILTIN:
            c = runner.load_case(name)
            print(f"{name:10s} {c.title}\n{'':10s} sizes {list(c.sizes)}, seeds {list(c.seeds)}, "
                  f"models {list(c.models)}, physics {sorted(c.physics)}")
        return 0
    try:
        if args.command == "run":
            try:
                runner.load_case(args.case)
            except (ValueError, FileNotFoundError):
                raise
            except Exception as exc:  # the user's file failed to import: say so, without its traceback
                raise ValueError(f"case file {args.case!r} could not be loaded: {type(exc).__name__}: {exc}") \
                    from exc
            df = runner.run_sweep(args.case, args.sizes, args.seeds, args.models, args.out, args.jobs,
                                  progress=not args.quiet, force=args.force, scheduler=args.scheduler)
            case = runner.load_case(args.case)
            out = args.out or runner.REPORTS / case.name
            print(f"wrote {write_case_report(case, df, out)} and {out / 'results.csv'} ({len(df)} rows)")
        elif args.command == "report":
            import time

            t0 = time.perf_counter()
            done = []
            for name in runner.BUILTIN:
                case = runner.load_case(name)
                df = runner.run_sweep(name, jobs=args.jobs, scheduler=args.scheduler)
                print(f"wrote {write_case_report(case, df, runner.REPORTS / name, 'make report')}")
                done.append((case, df))
            index = write_index(done, runner.REPORTS / "README.md", wall_s=time.perf_counter() - t0)
            print(f"wrote {index}")
    except (ValueError, FileNotFoundError, PermissionError, RuntimeError, OSError) as exc:
        print(f"error: {exc}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:  # Ctrl-C: every finished point is already cached (atomically)
        print("interrupted: the finished points are cached; run the same command again to resume",
              file=sys.stderr)
        return 130
    return 0


if __name__ == "__main__":
    sys.exit(main())
