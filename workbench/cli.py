"""Command line: ``python -m cases {list,run,report,pack,compare} ...`` (``--help`` on each)."""

from __future__ import annotations

import argparse
import json
import os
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
    return "python -m cases" if Path(sys.argv[0]).name == "__main__.py" else Path(sys.argv[0]).name or "demfem"


def main(argv=None) -> int:
    no_huge_page_advice()
    ap = argparse.ArgumentParser(prog=_prog(), description=(
        "Validation cases of the DEM electrical/thermal model against theory and FEM. Results go to "
        "reports/<case>/ (results.csv, report.md, plots, fields/ for ParaView)."))
    sub = ap.add_subparsers(dest="command", required=True)
    sub.add_parser("list", help="list the built-in cases and their default sweeps")
    run = sub.add_parser("run", help="run (or resume) a case's sweep and write its report", description=(
        "Run a case: a built-in name (see 'list'), a scene file (.toml: a solid, its electrodes, physics and "
        "measurements; both DEM models and the FEM reference run on it, see workbench/scene_file.py) or your own .py "
        "file defining CASE. Finished sweep points are cached in <out>/cache and reused; --force recomputes them."))
    run.add_argument("case", help="built-in case name, a scene file (.toml) or a .py file defining CASE")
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
    _pack_parser(sub)
    cmp_ = sub.add_parser("compare", help="compare the results.csv of two report folders (wall times aside)",
                          description=(
        "Compare OLD/<case>/results.csv with NEW/<case>/results.csv for every case in either: rows only one "
        "side has, and the largest difference of value, reference and rel_error (relative; absolute for "
        "fractions and residuals). Exit status 1 when a difference exceeds --rtol or a row is missing."))
    cmp_.add_argument("old", type=Path)
    cmp_.add_argument("new", type=Path)
    cmp_.add_argument("--rtol", type=float, default=1e-9, help="largest difference allowed (default 1e-9)")
    cmp_.add_argument("--allow-new", action="store_true",
                      help="rows and cases only NEW has are listed but allowed (a change that adds quantities)")
    args = ap.parse_args(argv)

    if args.command == "pack":
        return _pack(args)
    if args.command == "compare":
        from .compare import compare

        try:
            ok, table = compare(args.old, args.new, args.rtol, allow_new=args.allow_new)
        except FileNotFoundError as exc:
            print(f"error: {exc}", file=sys.stderr)
            return 2
        print(table)
        print("same numbers" if ok else f"differences above {args.rtol:g} or missing rows")
        return 0 if ok else 1
    if args.command == "list":
        for name in runner.builtin_cases():
            c = runner.load_case(name)
            print(f"{name:10s} {c.title}\n{'':10s} sizes {list(c.sizes)}, seeds {list(c.seeds)}, "
                  f"models {list(c.models)}, physics {sorted(c.physics)}")
        return 0
    try:
        with runner.stop_on_signals():  # SIGTERM and SIGHUP stop a command as Ctrl-C does
            return _run_or_report(args)
    except (ValueError, FileNotFoundError, PermissionError, RuntimeError, OSError) as exc:
        print(f"error: {exc}", file=sys.stderr)
        return 2
    except KeyboardInterrupt as exc:  # Ctrl-C, SIGTERM, SIGHUP: every finished point is already cached
        how = str(exc) if isinstance(exc, runner.Stopped) else "interrupted"
        print(f"{how}: the finished points are cached; run the same command again to resume", file=sys.stderr)
        return 128 + (exc.signum if isinstance(exc, runner.Stopped) else 2)


def _run_or_report(args) -> int:
    """``python -m cases run`` and ``python -m cases report``."""
    if args.command == "run":
        try:
            case = runner.load_case(args.case)
        except (ValueError, FileNotFoundError):
            raise
        except Exception as exc:  # the user's file failed to import: say so, without its traceback
            raise ValueError(f"case file {args.case!r} could not be loaded: {type(exc).__name__}: {exc}") \
                from exc
        if hasattr(case, "check"):  # a scene: what needs the CAD kernel, checked before any work
            try:
                case.check()
            except ValueError as exc:
                if args.case.endswith(".toml") and getattr(exc, "key", None) is not None:
                    from .scene_file import SceneFileError, locate

                    raise SceneFileError(args.case, locate(Path(args.case).read_text(), exc.key), exc.key,
                                         exc.message) from None
                raise
        df = runner.run_sweep(case if args.case.endswith(".toml") else args.case, args.sizes, args.seeds,
                              args.models, args.out, args.jobs, progress=not args.quiet, force=args.force,
                              scheduler=args.scheduler)
        out = args.out or runner.REPORTS / case.name
        print(f"wrote {write_case_report(case, df, out)} and {out / 'results.csv'} ({len(df)} rows)")
    elif args.command == "report":
        import time

        t0 = time.perf_counter()
        done = []
        for name in runner.builtin_cases():
            case = runner.load_case(name)
            df = runner.run_sweep(name, jobs=args.jobs, scheduler=args.scheduler)
            print(f"wrote {write_case_report(case, df, runner.REPORTS / name, 'make report')}")
            done.append((case, df))
        index = write_index(done, runner.REPORTS / "README.md", wall_s=time.perf_counter() - t0)
        print(f"wrote {index}")
    return 0


def _pack_parser(sub) -> None:
    from dem import DEFAULT_GAP

    p = sub.add_parser("pack", help="fill a solid with bonded spherical elements", description=(
        "Pack a solid with N elements (radii uniform in rbar [1 - d/2, 1 + d/2], rbar from eq. 1 of the "
        "paper) or with a given mean radius, bond the contacts, write the domain (.npz) and its quality "
        "report (JSON and PNG: coordination and eccentricity histograms)."))
    p.add_argument("--shape", required=True, help="rod, plate, notch, coax, or a STEP file")
    size = p.add_mutually_exclusive_group(required=True)
    size.add_argument("--n", type=int, help="target number of elements")
    size.add_argument("--rbar", type=float, help="mean radius [m]")
    p.add_argument("--seed", type=int, default=0, help="packing seed (default 0)")
    p.add_argument("--dispersion", type=float, default=0.25, help="radius dispersion in [0, 1) (default 0.25)")
    p.add_argument("--gap", type=float, default=DEFAULT_GAP,
                   help=f"contact tolerance: bonded if |xi - xj| <= (1 + gap)(ri + rj) (default {DEFAULT_GAP})")
    p.add_argument("-o", "--output", type=Path, required=True, help="domain file to write (.npz)")
    p.add_argument("--vtp", type=Path, help="also write the elements for ParaView (.vtp, radius as point data)")
    p.add_argument("--quiet", action="store_true", help="no progress bar")


def _container(shape: str):
    import geometry

    if shape in geometry.SOLIDS:
        return geometry.SOLIDS[shape]().container()
    path = Path(shape)
    if path.suffix.lower() in (".step", ".stp"):
        return geometry.from_step(path, faces={}).container()
    raise ValueError(f"unknown shape {shape!r}; valid: {', '.join(geometry.SOLIDS)} or a .step/.stp file")


def _pack(args) -> int:
    """``python -m cases pack``: a packed, bonded domain and its quality report."""
    from common.files import atomic_write_text
    from dem import pack, quality

    from .plots import plot_quality

    try:
        if args.output.suffix != ".npz":
            raise ValueError(f"--output must end in .npz, got {str(args.output)!r}")
        for flag, path in (("--output", args.output), ("--vtp", args.vtp)):
            # before any work: a bad folder must not leave the other files written
            if path is not None and not path.parent.is_dir():
                raise FileNotFoundError(f"{flag}: output folder {str(path.parent)!r} does not exist or is not "
                                        "a folder")
            if path is not None and not os.access(path.parent, os.W_OK):
                raise PermissionError(f"{flag}: output folder {str(path.parent)!r} is not writable")
        if args.vtp is not None and args.vtp.suffix != ".vtp":
            raise ValueError(f"--vtp must end in .vtp, got {str(args.vtp)!r}")
        container = _container(args.shape)
        domain = pack(container, n=args.n, rbar=args.rbar, dispersion=args.dispersion, seed=args.seed,
                      progress=not args.quiet).with_contacts(args.gap)
        domain.meta["shape"] = args.shape
        q = quality(domain, container)
        domain.meta["quality"] = {k: v for k, v in q.items() if not k.endswith("hist")}
        domain.save(args.output)
        stem = args.output.with_suffix("")
        atomic_write_text(stem.with_name(stem.name + "_quality.json"), json.dumps(q, indent=1))
        plot_quality(q, stem.with_name(stem.name + "_quality.png"), title=f"{args.shape}, seed {args.seed}")
        if args.vtp:
            domain.export_vtp(args.vtp)
    except (ValueError, TypeError, KeyError, RuntimeError, OSError) as exc:
        print(f"error: {exc}", file=sys.stderr)
        return 2
    print(f"{domain.n} elements, {len(domain.bonds)} bonds, rbar {1e6 * domain.rbar:.1f} um, packing fraction "
          f"{q['fraction']:.3f} (core {q['fraction_core']:.3f}), coordination {q['coordination_mean']:.2f} "
          f"[{q['coordination_min']}-{q['coordination_max']}], mean overlap {q['overlap_mean_rbar']:.3f} rbar, "
          f"{q['isolated_elements']} isolated, {q['components']} component(s); packed in "
          f"{domain.meta['packing']['wall_s']:.1f} s -> {args.output}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
