"""The sweep runner: (model x N x seed) points of a case, in parallel, into tidy results.

Each finished point is written at once, atomically, to ``<out>/cache/<model>_n<N>_s<seed>.csv``; a re-run
reuses every cached point and computes only the missing ones, so a sweep killed at any moment resumes where it
stopped.  ``<out>/results.csv`` is assembled from the cache at the end, atomically.  A lock file
(``<out>/.lock``, ``fcntl.flock``) refuses a second run into the same folder while one is running.

Points run in local worker processes (``jobs``), each with one BLAS/numba thread so that ``jobs`` processes
use ``jobs`` cores.  The result of a point depends only on (case, model, N, seed): the same numbers whatever
``jobs`` is.
"""

from __future__ import annotations

import contextlib
import fcntl
import importlib
import importlib.util
import io
import os
import sys
from concurrent.futures import ProcessPoolExecutor, as_completed
from dataclasses import dataclass
from pathlib import Path

import pandas as pd

from dem.io import atomic_write_text

from .case import COLUMNS

#: built-in cases: name -> module defining CASE
BUILTIN = {"rod": "cases.rod", "plate": "cases.plate", "joule-rod": "cases.joule_rod", "notch": "cases.notch",
           "torsion": "cases.torsion", "stability": "cases.stability"}
REPORTS = Path(__file__).resolve().parent.parent / "reports"


def load_case(spec: str):
    """A built-in case by name, or a user's ``.py`` file defining ``CASE``."""
    if spec in BUILTIN:
        return importlib.import_module(BUILTIN[spec]).CASE
    path = Path(spec)
    if path.suffix == ".py":
        if not path.is_file():
            raise FileNotFoundError(f"case file {spec!r} does not exist")
        mod_name = f"user_case_{path.stem}"
        module_spec = importlib.util.spec_from_file_location(mod_name, path.resolve())
        module = importlib.util.module_from_spec(module_spec)
        sys.modules[mod_name] = module
        module_spec.loader.exec_module(module)
        if not hasattr(module, "CASE"):
            raise ValueError(f"case file {spec!r} defines no CASE object")
        return module.CASE
    raise ValueError(f"unknown case {spec!r}; built-in cases: {', '.join(BUILTIN)}; or give a path to a .py file")


@dataclass(frozen=True)
class Point:
    case: str  # the spec load_case understands
    model: str
    n: int  # target element count (DEM); 0 for a reference point
    seed: int
    h: float = 0.0  # mesh size of a reference (FEM) point [m]

    @property
    def key(self) -> str:
        if self.h:
            return f"{self.model}_h{1e9 * self.h:.0f}nm"
        return f"{self.model}_n{self.n}_s{self.seed}"


_THREAD_VARS = ("OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS", "NUMBA_NUM_THREADS")


@contextlib.contextmanager
def _single_threaded_children():
    """Workers start with one BLAS / OpenMP / numba thread each: the variables must be in the environment
    when a worker starts, before it imports numpy (an initializer runs too late)."""
    saved = {v: os.environ.get(v) for v in _THREAD_VARS}
    os.environ.update(dict.fromkeys(_THREAD_VARS, "1"))
    try:
        yield
    finally:
        for v, old in saved.items():
            if old is None:
                os.environ.pop(v, None)
            else:
                os.environ[v] = old


def run_point(point: Point, artifacts: str | None = None) -> pd.DataFrame:
    """Compute one sweep point; return its rows as a DataFrame in the output-contract columns."""
    case = load_case(point.case)
    art = Path(artifacts) if artifacts else None
    if point.h:
        rows = case.run_reference(point.model, point.h, artifacts=art)
    else:
        rows = case.run_point(point.model, point.n, point.seed, artifacts=art)
    df = pd.DataFrame(rows)
    df["case"], df["model"], df["n_target"], df["seed"] = case.name, point.model, point.n, point.seed
    if point.h:
        df["h_m"] = point.h
    for col in COLUMNS:
        if col not in df:
            df[col] = float("nan")
    extra = [c for c in df.columns if c not in COLUMNS]
    return df[COLUMNS + extra]


def _write_csv(path: Path, df: pd.DataFrame) -> None:
    buf = io.StringIO()
    df.to_csv(buf, index=False, float_format="%.12g")
    atomic_write_text(path, buf.getvalue())


@contextlib.contextmanager
def _lock(out: Path):
    fh = open(out / ".lock", "w")
    try:
        fcntl.flock(fh, fcntl.LOCK_EX | fcntl.LOCK_NB)
    except BlockingIOError as exc:
        fh.close()
        raise RuntimeError(f"another run is writing into {str(out)!r}; wait for it or choose --out") from exc
    try:
        yield
    finally:
        fcntl.flock(fh, fcntl.LOCK_UN)
        fh.close()


def _check_sweep(sizes, seeds, models):
    for n in sizes:
        if isinstance(n, bool) or not isinstance(n, int) or n <= 0:
            raise ValueError(f"sizes must be positive integers, got {n!r}")
    for s in seeds:
        if isinstance(s, bool) or not isinstance(s, int) or s < 0:
            raise ValueError(f"seeds must be non-negative integers, got {s!r}")
    from dem.surfaces import MODELS

    for m in models:
        if m not in MODELS and not m.startswith("fem-"):
            raise ValueError(f"unknown model {m!r}; valid: {', '.join(MODELS)}")


def run_sweep(spec: str, sizes=None, seeds=None, models=None, out=None, jobs: int = 1, progress: bool = True,
              force: bool = False) -> pd.DataFrame:
    """Run (or resume) a case's sweep; write ``results.csv`` and return it as a DataFrame."""
    case = load_case(spec)
    sizes = tuple(sizes or case.sizes)
    seeds = tuple(case.seeds if seeds is None else seeds)
    models = tuple(models or case.models)
    _check_sweep(sizes, seeds, models)
    if not (isinstance(jobs, int) and jobs >= 1):
        raise ValueError(f"jobs must be a positive integer, got {jobs!r}")
    out = Path(out) if out else REPORTS / case.name
    try:
        (out / "cache").mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        raise OSError(f"cannot create the output folder {str(out)!r}: {exc}") from exc
    if not os.access(out, os.W_OK):
        raise PermissionError(f"output folder {str(out)!r} is not writable")
    (out / "fields").mkdir(exist_ok=True)
    points = [Point(spec, m, 0, 0, float(h)) for m, h in getattr(case, "references", ())]
    points += [Point(spec, m, n, s) for m in models for n in sizes for s in seeds]
    with _lock(out):
        todo = [p for p in points if force or not (out / "cache" / f"{p.key}.csv").exists()]
        field = case.field_point

        def artifacts_for(p):
            return str(out / "fields") if field and (p.model, p.n, p.seed) == tuple(field) else None

        bar = None
        if progress and todo:
            from tqdm import tqdm

            bar = tqdm(total=len(todo), desc=f"{case.name}: {len(points) - len(todo)} cached", unit="point")
        if jobs == 1 or len(todo) <= 1:
            for p in todo:
                _write_csv(out / "cache" / f"{p.key}.csv", run_point(p, artifacts_for(p)))
                if bar:
                    bar.update()
        elif todo:
            import multiprocessing as mp

            with _single_threaded_children(), ProcessPoolExecutor(max_workers=jobs,
                                                                  mp_context=mp.get_context("spawn")) as pool:
                futures = {pool.submit(run_point, p, artifacts_for(p)): p for p in todo}
                for fut in as_completed(futures):
                    _write_csv(out / "cache" / f"{futures[fut].key}.csv", fut.result())
                    if bar:
                        bar.update()
        if bar:
            bar.close()
        frames = [pd.read_csv(out / "cache" / f"{p.key}.csv") for p in points]
        df = _fill_references(case, pd.concat(frames, ignore_index=True))
        _write_csv(out / "results.csv", df)
    return df


def _fill_references(case, df: pd.DataFrame) -> pd.DataFrame:
    """Compare every row without a reference of its own with the case's numerical reference value."""
    if not getattr(case, "references", ()):
        return df
    ref_rows = df[df.model.isin({m for m, _ in case.references})]
    values = case.reference_values(ref_rows)
    for quantity, value in values.items():
        sel = (df.quantity == quantity) & df.reference.isna()
        df.loc[sel, "reference"] = value
        df.loc[sel, "rel_error"] = (df.loc[sel, "value"] - value) / value if value else float("nan")
    extra = [{"case": case.name, "model": "reference", "n_target": 0, "n_elements": 0, "seed": 0,
              "quantity": q, "value": v} for q, v in values.items()]
    return pd.concat([df, pd.DataFrame(extra)], ignore_index=True) if extra else df
