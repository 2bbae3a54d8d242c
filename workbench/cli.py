"""Command line: ``demfem {list,run,report,pack,compare} ...``, also ``python -m cases ...`` (``--help`` on
each)."""

from __future__ import annotations

import argparse
import os
import sys
import time
import warnings
from pathlib import Path

from . import render
from .cli_export import add_export_parser, export_command
from .cli_pack import add_pack_parser, pack_command
from .compare import compare
from .drawing import pictures_in
from .loader import builtin_cases, load_case
from .report import write_case_report, write_index
from .runner import REPORTS, run_sweep, run_sweeps
from .score.cli import add_score_parser, score_command
from .stopping import Stopped, stop_on_signals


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


def no_huge_page_advice() -> bool:
    """Switch numpy's transparent-huge-page advice off for this command and the workers it spawns, unless
    the caller set ``NUMPY_MADVISE_HUGEPAGE`` (README, "Performance": where the kernel's THP defrag policy is
    ``madvise`` and no huge page is free, every first touch of a numpy array of 4 MB or more stalls in a
    compaction). Returns whether it switched it."""
    if "NUMPY_MADVISE_HUGEPAGE" in os.environ:
        return False
    os.environ["NUMPY_MADVISE_HUGEPAGE"] = "0"  # the workers read it when they import numpy
    try:
        from numpy._core.multiarray import _set_madvise_hugepage
    except ImportError:  # numpy < 2
        from numpy.core.multiarray import _set_madvise_hugepage
    _set_madvise_hugepage(False)  # this process: numpy's runtime switch for the same flag
    return True


def _prog() -> str:
    """How the command was called: ``demfem`` (the console script) or ``python -m cases``."""
    return "demfem" if Path(sys.argv[0]).name == "demfem" else "python -m cases"


def _parser() -> argparse.ArgumentParser:
    prog = _prog()
    ap = argparse.ArgumentParser(prog=prog, description=(
        "Validation cases of the DEM electrical/thermal model against theory and FEM. Results go to "
        "reports/<case>/ (results.csv, report.md, plots, fields/ for ParaView). The same command line runs as "
        "'demfem' (the installed console script) and as 'python -m cases'."),
        epilog=f"Each command has its own options: '{prog} COMMAND --help'.")
    sub = ap.add_subparsers(dest="command", required=True, metavar="COMMAND")
    sub.add_parser("list", help="list the built-in cases and their default sweeps", description=(
        "List the built-in cases (the names 'run' takes) with their title and default sweep: element counts, "
        "packing seeds, conductance models and physics."))
    run = sub.add_parser("run", help="run (or resume) a case's sweep and write its report", description=(
        "Run a case: a built-in name (see 'list'), a scene file (.toml: a solid, its electrodes, physics and "
        "measurements; both DEM models and the FEM reference run on it, see workbench/scene/file.py) or your own "
        ".py file defining CASE. Writes results.csv, points.csv and report.md into the output folder. Finished "
        "sweep points are cached in <out>/cache and reused; --force recomputes them."))
    run.add_argument("case", help="built-in case name, a scene file (.toml) or a .py file defining CASE")
    run.add_argument("--sizes", type=_ints, help="element counts, e.g. 1000,2000,5000 (default: the case's)")
    run.add_argument("--seeds", type=_ints, help="packing seeds, e.g. 1,2,3 (default: the case's)")
    run.add_argument("--models", type=_names, help="conductance models, e.g. dem-paper (default: the case's)")
    run.add_argument("--out", type=Path, metavar="FOLDER", help="output folder (default reports/<case>)")
    run.add_argument("--jobs", type=int, default=1, help="worker processes for the points and then for the "
                     "report's pictures (default 1)")
    run.add_argument("--force", action="store_true", help="recompute cached points")
    run.add_argument("--quiet", action="store_true", help="no progress bar")
    run.add_argument("--scheduler", metavar="ADDRESS", help=_SCHEDULER_HELP)
    run.add_argument("--check", action="store_true", help=(
        "a dry run: every check made before any work, then what the scene became (material, faces and their "
        "areas, electrodes, physics, sweep, FEM plan) and its warnings; exit 0 when it would run, 2 when refused"))
    rep = sub.add_parser("report", help="run every built-in case at its default sweep and write reports/",
                         description=(
        "Run every built-in case at its default sweep (resuming from each one's cache), write each "
        "reports/<case>/report.md and the index reports/README.md."))
    rep.add_argument("--jobs", type=int, default=1, help="worker processes for the points and then for the "
                     "reports' pictures (default 1)")
    rep.add_argument("--scheduler", metavar="ADDRESS", help=_SCHEDULER_HELP)
    add_pack_parser(sub)
    add_score_parser(sub)
    add_export_parser(sub, _ints)
    cmp_ = sub.add_parser("compare", help="compare the results.csv of two report folders (wall times aside)",
                          description=(
        "Compare OLD/<case>/results.csv with NEW/<case>/results.csv for every case in either: rows only one "
        "side has, and the largest difference of value, reference and rel_error (relative; absolute for "
        "fractions and residuals). Exit status 1 when a difference exceeds --rtol or a row is missing."))
    cmp_.add_argument("old", type=Path, metavar="OLD",
                      help="the report folder to compare against (e.g. a copy of reports/)")
    cmp_.add_argument("new", type=Path, metavar="NEW", help="the report folder to check")
    cmp_.add_argument("--rtol", type=float, default=1e-9, help="largest difference allowed (default 1e-9)")
    cmp_.add_argument("--allow-new", action="store_true",
                      help="rows and cases only NEW has are listed but allowed (a change that adds quantities)")
    return ap


def _format_warning(message, category, filename, lineno, line=None) -> str:
    """A scene's warnings as the command line's errors read (``warning: <file>, line <n>: <key>: ...``), without
    the source line of the code that raised them."""
    from .scene import SceneWarning

    if issubclass(category, SceneWarning):
        return f"warning: {message}\n"
    return _plain_format(message, category, filename, lineno, line)


_plain_format = warnings.formatwarning


def main(argv=None) -> int:
    no_huge_page_advice()
    warnings.formatwarning = _format_warning
    ap = _parser()
    args = ap.parse_args(argv)

    if args.command == "pack":
        return pack_command(args)
    if args.command == "export":
        return export_command(args)
    if args.command == "compare":
        try:
            ok, table = compare(args.old, args.new, args.rtol, allow_new=args.allow_new)
        except FileNotFoundError as exc:
            print(f"error: {exc}", file=sys.stderr)
            return 2
        print(table)
        print("same numbers" if ok else f"differences above {args.rtol:g} or missing rows")
        return 0 if ok else 1
    if args.command == "list":
        for name in builtin_cases():
            c = load_case(name)
            print(f"{name:10s} {c.title}\n{'':10s} sizes {list(c.sizes)}, seeds {list(c.seeds)}, "
                  f"models {list(c.models)}, physics {sorted(c.physics)}")
        return 0
    try:
        with stop_on_signals():  # SIGTERM and SIGHUP stop a command as Ctrl-C does
            return _run_or_report(args)
    except (ValueError, FileNotFoundError, PermissionError, RuntimeError, OSError) as exc:
        print(f"error: {exc}", file=sys.stderr)
        return 2
    except KeyboardInterrupt as exc:  # Ctrl-C, SIGTERM, SIGHUP: every finished point is already cached
        how = str(exc) if isinstance(exc, Stopped) else "interrupted"
        print(f"{how}: the finished points are cached; run the same command again to resume", file=sys.stderr)
        return 128 + (exc.signum if isinstance(exc, Stopped) else 2)


def _described(case) -> str:
    """What ``run --check`` prints: a scene's listing, or a case's title and sweep."""
    from .scene import Scene

    if isinstance(case, Scene):
        from .scene.describe import describe

        return describe(case) + "\nthe scene would run"
    return (f"case {case.name!r}: {case.title}\nsweep: sizes {list(case.sizes)}, seeds {list(case.seeds)}, models "
            f"{', '.join(case.models)}\nthe case would run")


def _run(args) -> int:
    """``demfem run``: the case loaded and checked, its sweep, its report."""
    try:
        case = load_case(args.case)
    except (ValueError, FileNotFoundError):
        raise
    except Exception as exc:  # the user's file failed to import: say so, without its traceback
        raise ValueError(f"case file {args.case!r} could not be loaded: {type(exc).__name__}: {exc}") \
            from exc
    try:
        case.check()  # a scene: what needs the CAD kernel, checked before any work
    except ValueError as exc:
        if args.case.endswith(".toml") and getattr(exc, "key", None) is not None:
            from .scene.file import SceneFileError, locate

            raise SceneFileError(args.case, locate(Path(args.case).read_text(), exc.key), exc.key,
                                 exc.message) from None
        raise
    if args.check:
        print(_described(case))
        return 0
    df = run_sweep(case if args.case.endswith(".toml") else args.case, args.sizes, args.seeds, args.models,
                   args.out, args.jobs, progress=not args.quiet, force=args.force, scheduler=args.scheduler)
    out = args.out or REPORTS / case.name
    print(f"wrote {write_case_report(case, df, out, jobs=args.jobs)} and {out / 'results.csv'} ({len(df)} rows)")
    return 0


def _run_or_report(args) -> int:
    """``demfem run``, ``demfem report`` and ``demfem score``."""
    if args.command == "score":
        return score_command(args, _prog())
    if args.command == "run":
        if args.check:
            return _run(args)
        render.probe_soon()  # (whether the report's pictures can be drawn: found while the sweep runs)
        with pictures_in(args.jobs, warm=True):  # started now: their imports take the core the loading leaves
            return _run(args)
    if args.command == "report":
        t0 = time.perf_counter()
        done = []
        names = list(builtin_cases())
        render.probe_soon()
        with pictures_in(args.jobs, warm=True):  # one set of picture processes for every report
            if args.scheduler is None:  # every case's points in one pool, the longest first
                frames = run_sweeps(names, jobs=args.jobs)
            else:
                frames = [run_sweep(name, jobs=args.jobs, scheduler=args.scheduler) for name in names]
            for name, df in zip(names, frames, strict=True):
                case = load_case(name)
                print(f"wrote {write_case_report(case, df, REPORTS / name, 'make report', jobs=args.jobs)}")
                done.append((case, df))
        index = write_index(done, REPORTS / "README.md", wall_s=time.perf_counter() - t0)
        print(f"wrote {index}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
