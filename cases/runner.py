"""The sweep runner: (model x N x seed) points of a case, in parallel, into tidy results.

Each finished point is written at once, atomically, to ``<out>/cache/<model>_n<N>_s<seed>.csv``; a re-run
reuses every cached point and computes only the missing ones, so a sweep killed at any moment resumes where it
stopped.  ``<out>/results.csv`` is assembled from the cache at the end, atomically.  A lock file
(``<out>/.lock``, ``fcntl.flock``) refuses a second run into the same folder while one is running.

Points run in local worker processes (``jobs``), each with one BLAS/numba thread so that ``jobs`` processes
use ``jobs`` cores.  The result of a point depends only on (case, model, N, seed): the same numbers whatever
``jobs`` is.

With ``scheduler`` (``python -m cases run ... --scheduler tcp://HOST:8786``) the same points go to a running
Dask scheduler (``distributed.Client``) instead, and run on its workers.  The client keeps the lock, the
progress bar and the cache: each finished point is written into ``<out>/cache`` on the client as its future
completes, so a killed client resumes from the finished points.  Workers need the project installed (the
same commit: each task checks a fingerprint of the project's sources (every package of it) and of the
numerical dependencies against the client's and refuses to run on a mismatch); a user's case file is sent
as source text with each task, so its path need not exist on the workers.  Each task runs with one
BLAS/OpenMP/numba thread (``threadpoolctl``), as the local workers do; field files (``artifacts``) are
written on the worker into a temporary folder and sent back to ``<out>/fields`` on the client.
"""

from __future__ import annotations

import contextlib
import fcntl
import functools
import hashlib
import importlib
import importlib.util
import io
import os
import sys
import tempfile
import threading
from concurrent.futures import ProcessPoolExecutor, as_completed
from dataclasses import dataclass
from pathlib import Path

import pandas as pd

from dem.io import atomic_path, atomic_write_text

from .case import COLUMNS

#: built-in cases: name -> module defining CASE
BUILTIN = {"rod": "cases.rod", "plate": "cases.plate", "joule-rod": "cases.joule_rod", "notch": "cases.notch",
           "torsion": "cases.torsion", "stability": "cases.stability", "bus-bar": "cases.bus_bar", "ring": "cases.ring",
           "joule-rod-coupled": "cases.joule_rod_coupled", "fin": "cases.fin", "notch-coupled": "cases.notch_coupled",
           "contact": "cases.contact", "two-metal-plate": "cases.two_metal_plate"}
REPORTS = Path(__file__).resolve().parent.parent / "reports"


def load_case(spec):
    """A built-in case by name, a scene file (``.toml``), a user's ``.py`` file defining ``CASE``, or a case
    object itself (a :class:`cases.scene.Scene` made in Python)."""
    if not isinstance(spec, (str, Path)):
        if not hasattr(spec, "run_point"):
            raise ValueError(f"expected a case name, a .toml or .py file, or a case object; got {type(spec).__name__}")
        return spec
    spec = str(spec)
    if spec in BUILTIN:
        return importlib.import_module(BUILTIN[spec]).CASE
    path = Path(spec)
    if path.suffix == ".toml":
        from .scene_file import read

        return read(path)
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
    raise ValueError(f"unknown case {spec!r}; built-in cases: {', '.join(BUILTIN)}; or give a scene file (.toml) or a "
                     "case file (.py)")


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


def run_point(point: Point, artifacts: str | None = None, case=None) -> pd.DataFrame:
    """Compute one sweep point; return its rows as a DataFrame in the output-contract columns.

    ``case``: the case object, or the bytes of one (``cloudpickle``: a case made in Python, sent to a worker
    process); default: ``load_case(point.case)``."""
    if isinstance(case, bytes):
        case = _case_from_bytes(case)
    case = load_case(point.case) if case is None else case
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


# --- Dask workers (run_sweep(..., scheduler=ADDRESS)) ---------------------------------------------------------

#: seconds to wait for the scheduler at ``--scheduler ADDRESS`` before giving up
SCHEDULER_TIMEOUT_S = 10.0
#: what must be the same on the client and on every worker for the numbers to be the same
_PACKAGES = ("solvers", "materials", "geometry", "dem", "fem_reference", "cases")
_DEPENDENCIES = ("numpy", "scipy", "pandas", "numba", "pyamg", "scikit-fem", "gmsh")
_WORKER_LOCK = threading.Lock()  # one point at a time per worker process (gmsh and BLAS limits are global)
_SOURCE_CASES: dict = {}  # sha256 of a shipped case source -> its CASE, per worker process


@functools.lru_cache(maxsize=1)
def _environment_fingerprint() -> dict:
    """A hash of the project's sources (every package of :data:`_PACKAGES`) and the versions of the numerical
    dependencies: equal on the client and a worker when both run the same commit and the same stack."""
    from importlib.metadata import PackageNotFoundError, version

    h = hashlib.sha256()
    for pkg in _PACKAGES:
        spec = importlib.util.find_spec(pkg)
        for root in (spec.submodule_search_locations or ()) if spec else ():
            for f in sorted(Path(root).rglob("*.py")):
                h.update(f"{pkg}/{f.relative_to(root).as_posix()}\0".encode())
                h.update(f.read_bytes())
    fp = {"project sources": h.hexdigest()[:16]}
    for dist in _DEPENDENCIES:
        try:
            fp[dist] = version(dist)
        except PackageNotFoundError:
            fp[dist] = "not installed"
    return fp


def _user_case_source(spec) -> str | None:
    """The source text of a user's case file (sent with each task), None for a built-in case or an object."""
    return None if not isinstance(spec, str) or spec in BUILTIN or spec.endswith(".toml") else Path(spec).read_text()


_PICKLED_CASES: dict = {}  # sha256 of a case object's bytes -> the case, per worker process


def _case_bytes(case) -> bytes:
    """A case object as bytes for a worker process (cloudpickle: a scene's face predicates may be lambdas)."""
    import cloudpickle

    try:
        return cloudpickle.dumps(case)
    except Exception as exc:
        raise ValueError(f"case {getattr(case, 'name', '?')!r} cannot be sent to worker processes ({exc}): run it "
                         "with jobs=1, or declare it in a scene file") from exc


def _case_from_bytes(data: bytes):
    import cloudpickle

    digest = hashlib.sha256(data).hexdigest()
    if digest not in _PICKLED_CASES:
        _PICKLED_CASES[digest] = cloudpickle.loads(data)
    return _PICKLED_CASES[digest]


def _case_from_source(spec: str, source: str):
    """A user's CASE from its source text, as :func:`load_case` makes it from the file (cached per process)."""
    digest = hashlib.sha256(source.encode()).hexdigest()
    if digest not in _SOURCE_CASES:
        path = Path(spec)
        mod_name = f"user_case_{path.stem}"
        module = type(sys)(mod_name)
        module.__file__ = str(path)  # the client's path: may not exist here
        sys.modules[mod_name] = module
        exec(compile(source, str(path), "exec"), module.__dict__)
        if not hasattr(module, "CASE"):
            raise ValueError(f"case file {spec!r} defines no CASE object")
        _SOURCE_CASES[digest] = module.CASE
    return _SOURCE_CASES[digest]


@contextlib.contextmanager
def _numba_threads(n: int):
    import numba

    old = numba.get_num_threads()
    numba.set_num_threads(n)
    try:
        yield
    finally:
        numba.set_num_threads(old)


def _run_point_on_worker(point: Point, want_fields: bool, source: str | None, expected: dict, obj=None):
    """The task a Dask worker runs: one point, single-threaded, in this worker's copy of the project.

    Returns ``(rows, files)``: the point's DataFrame and, when ``want_fields``, the field files it wrote
    (``{relative path: bytes}``), for the client to store under ``<out>/fields``."""
    import numba  # noqa: F401  (load numba's and scipy's thread pools now, so that the limits below reach them)
    import scipy.linalg  # noqa: F401
    from threadpoolctl import threadpool_limits

    mine = _environment_fingerprint()
    if mine != expected:
        diff = ", ".join(f"{k}: client {expected.get(k)}, worker {mine.get(k)}"
                         for k in sorted(set(mine) | set(expected)) if mine.get(k) != expected.get(k))
        raise RuntimeError(f"this Dask worker runs another version of demfem or its dependencies than the client "
                           f"({diff}); install the same commit (pip install -e .) and the same packages on every "
                           "worker and restart it")
    if obj is not None:
        case = obj
    else:
        case = _case_from_source(point.case, source) if source is not None else load_case(point.case)
    with _WORKER_LOCK, _single_threaded_children(), threadpool_limits(limits=1), _numba_threads(1):
        if not want_fields:
            return run_point(point, None, case=case), {}
        with tempfile.TemporaryDirectory(prefix="demfem-fields-") as tmp:
            df = run_point(point, tmp, case=case)
            files = {f.relative_to(tmp).as_posix(): f.read_bytes() for f in sorted(Path(tmp).rglob("*")) if f.is_file()}
    return df, files


def _connect(address: str, timeout: float):
    """A ``distributed.Client`` on the scheduler at ``address``; a clear error when there is none."""
    import socket

    from distributed import Client
    from distributed.comm.addressing import parse_address, parse_host_port

    hint = (f"--scheduler {address}: no Dask scheduler could be reached there within {timeout:g} s; start one "
            f"('dask scheduler') and workers ('dask worker {address} --nthreads 1'), or leave out --scheduler to "
            "run locally")
    if not isinstance(address, str) or not address.strip():
        raise ValueError(f"--scheduler expects an address like tcp://HOST:8786, got {address!r}")
    try:
        scheme, loc = parse_address(address)
        if scheme in ("tcp", "tls"):  # fail fast (and quietly) when nothing listens there
            host, port = parse_host_port(loc, default_port=8786)
            socket.create_connection((host, port), timeout=timeout).close()
    except ValueError as exc:
        raise ValueError(f"--scheduler {address!r} is not a valid address (e.g. tcp://HOST:8786): {exc}") from exc
    except OSError as exc:
        raise RuntimeError(f"{hint} ({type(exc).__name__}: {exc})") from exc
    try:
        return Client(address, timeout=timeout, set_as_default=False)
    except Exception as exc:  # OSError: timed out; anything else: not a scheduler there
        raise RuntimeError(f"{hint} ({type(exc).__name__}: {exc})") from exc


def _run_on_scheduler(address: str, timeout: float, spec, case, todo, want_fields, done) -> None:
    """Run ``todo`` on the Dask scheduler at ``address``; ``done(point, rows, files)`` as each one finishes."""
    import uuid
    import warnings

    from distributed import as_completed as completed

    case_name = case.name
    source = _user_case_source(spec)
    obj = case if (not isinstance(spec, str) or spec.endswith(".toml")) else None
    expected = _environment_fingerprint()
    with _connect(address, timeout) as client:
        workers = client.scheduler_info().get("workers", {})
        if not workers:
            print(f"--scheduler {address}: no workers yet; the points wait until workers join", file=sys.stderr)
        if any(w.get("nthreads", 1) > 1 for w in workers.values()):
            warnings.warn(f"workers of {address} have several threads: each worker process runs one point at a "
                          "time; start them with --nthreads 1 and --nworkers N instead", stacklevel=3)
        run = uuid.uuid4().hex[:8]
        futures = {client.submit(_run_point_on_worker, p, want_fields(p), source, expected, obj, pure=False,
                                 key=f"demfem-{case_name}-{p.key}-{run}"): p for p in todo}
        try:
            for fut in completed(list(futures), loop=client.loop):
                rows, files = fut.result()
                done(futures[fut], rows, files)
                fut.release()
        finally:
            client.cancel([f for f in futures if not f.done()])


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


def _remove_stale_temporaries(out: Path) -> int:
    """Delete what an interrupted write left behind (``.<name>.<random>.part...``: the temporary files of
    ``dem.io.atomic_path`` and the FEM and picture writers) in ``out``, its ``cache/`` and its ``fields/``.
    Called under the folder's lock, so no run of ours is writing them now; returns how many went."""
    gone = 0
    for folder in (out, out / "cache", out / "fields"):
        for f in folder.glob(".*.part*") if folder.is_dir() else ():
            if f.is_file():
                f.unlink(missing_ok=True)
                gone += 1
    return gone


def _integers(values, name: str, low: int) -> tuple:
    """``values`` as a tuple of Python ints >= ``low`` (numpy integers accepted), or a clear error."""
    import numbers

    out = []
    for v in values:
        if isinstance(v, bool) or not isinstance(v, numbers.Integral) or v < low:
            kind = "positive" if low > 0 else "non-negative"
            raise ValueError(f"{name} must be {kind} integers, got {v!r}")
        out.append(int(v))
    if not out:
        raise ValueError(f"{name} must hold at least one value (leave it out for the case's default sweep)")
    return tuple(out)


def _check_sweep(sizes, seeds, models):
    if not models:
        raise ValueError("models must hold at least one model (leave it out for the case's default sweep)")
    from dem import MODELS

    for m in models:
        if isinstance(m, str) and m.startswith("fem-"):
            raise ValueError(f"models: {m!r} is a FEM reference, and a sweep's models are its DEM models "
                             f"({', '.join(MODELS)}); the FEM references run from the case's own list "
                             "(its fem section or references), beside every sweep")
        if m not in MODELS:
            raise ValueError(f"unknown model {m!r}; valid: {', '.join(MODELS)}")


def run_sweep(spec, sizes=None, seeds=None, models=None, out=None, jobs: int = 1, progress: bool = True,
              force: bool = False, scheduler: str | None = None, scheduler_timeout: float | None = None
              ) -> pd.DataFrame:
    """Run (or resume) a case's sweep; write ``results.csv`` and return it as a DataFrame.

    ``spec``: what :func:`load_case` takes (a name, a ``.toml`` or ``.py`` file, or a case object).
    ``scheduler``: the address of a running Dask scheduler (``tcp://HOST:8786``); the points run on its
    workers (``jobs`` is then ignored) and the client writes the cache and results as here.  Same numbers."""
    case = load_case(spec)
    spec = str(spec) if isinstance(spec, (str, Path)) else ""
    sizes = _integers(case.sizes if sizes is None else sizes, "sizes", 1)
    seeds = _integers(case.seeds if seeds is None else seeds, "seeds", 0)
    models = tuple(case.models if models is None else models)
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
        _remove_stale_temporaries(out)
        todo = [p for p in points if force or not (out / "cache" / f"{p.key}.csv").exists()]
        field = case.field_point

        def artifacts_for(p):
            if getattr(case, "every_point_fields", False):  # a scene: every point's arrays feed its field comparison
                return str(out / "fields")
            if p.n == 0:  # a reference point: the one whose field the report draws
                ref = getattr(case, "field_reference", None)
                return str(out / "fields") if ref is not None and (p.model, p.h) == tuple(ref) else None
            return str(out / "fields") if field and (p.model, p.n, p.seed) == tuple(field) else None

        bar = None
        if progress and todo:
            from tqdm import tqdm

            bar = tqdm(total=len(todo), desc=f"{case.name}: {len(points) - len(todo)} cached", unit="point")
        if scheduler is not None and todo:
            def done(p, rows, files):
                for rel, data in files.items():  # the fields first: a cached point has its fields
                    (out / "fields" / rel).parent.mkdir(parents=True, exist_ok=True)
                    with atomic_path(out / "fields" / rel) as tmp:
                        tmp.write_bytes(data)
                _write_csv(out / "cache" / f"{p.key}.csv", rows)
                if bar:
                    bar.update()

            _run_on_scheduler(scheduler, SCHEDULER_TIMEOUT_S if scheduler_timeout is None else scheduler_timeout,
                              spec or case, case, todo, lambda p: artifacts_for(p) is not None, done)
        elif jobs == 1 or len(todo) <= 1:
            for p in todo:
                _write_csv(out / "cache" / f"{p.key}.csv", run_point(p, artifacts_for(p), case=case))
                if bar:
                    bar.update()
        elif todo:
            import multiprocessing as mp

            payload = None if spec and not spec.endswith(".toml") else _case_bytes(case)  # scenes travel whole
            with _single_threaded_children(), ProcessPoolExecutor(max_workers=jobs,
                                                                  mp_context=mp.get_context("spawn")) as pool:
                futures = {pool.submit(run_point, p, artifacts_for(p), payload): p for p in todo}
                for fut in as_completed(futures):
                    _write_csv(out / "cache" / f"{futures[fut].key}.csv", fut.result())
                    if bar:
                        bar.update()
        if bar:
            bar.close()
        frames = [pd.read_csv(out / "cache" / f"{p.key}.csv") for p in points]
        df = _fill_references(case, pd.concat(frames, ignore_index=True))
        if hasattr(case, "assemble"):  # what needs every point at once (a scene's field comparison)
            df = case.assemble(df, out)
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
