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

Stopping: SIGINT (Ctrl-C), SIGTERM (``kill PID``, a batch scheduler) and SIGHUP (a closed terminal) stop a
run the same way, whether they reach the runner alone or its whole process group: the points still running are
killed at once, the queued ones dropped, the finished ones kept in the cache; :class:`Stopped` (a
``KeyboardInterrupt``) names the signal, and the command line exits with ``128 + signal number``.  Worker
processes ignore these signals (the runner decides) and die with the runner even when it is killed by SIGKILL
(``PR_SET_PDEATHSIG`` on Linux).  A point that fails stops new points from starting; the ones running finish
and are cached, then the error names the point.  A worker that dies (killed, out of memory) ends the run with
an error saying so; a re-run resumes.

Provenance: beside each cached point, ``cache/<point>.json`` records the commit (and whether the code had
uncommitted changes), a hash of the project's sources, the numerical dependencies' versions, the point's
compute time [s] and when it finished; ``<out>/points.csv`` lists every point of the last run with these and
whether it came from the cache.
"""

from __future__ import annotations

import contextlib
import fcntl
import functools
import hashlib
import importlib
import importlib.util
import io
import json
import os
import signal
import sys
import tempfile
import threading
import time
from concurrent.futures import ProcessPoolExecutor, as_completed
from concurrent.futures.process import BrokenProcessPool
from dataclasses import dataclass
from pathlib import Path

import pandas as pd

from common.files import atomic_path, atomic_write_text

from .case import COLUMNS

#: the case library's registry, imported by name: the workbench imports no particular case
LIBRARY = "cases.registry"


def builtin_cases() -> dict[str, str]:
    """The built-in cases, name -> module defining ``CASE``, in the order ``report`` runs them."""
    return {name: module for name, (module, _) in importlib.import_module(LIBRARY).CASES.items()}


REPORTS = Path(__file__).resolve().parent.parent / "reports"


def load_case(spec):
    """A built-in case by name, a scene file (``.toml``), a user's ``.py`` file defining ``CASE``, or a case
    object itself (a :class:`workbench.scene.Scene` made in Python)."""
    if not isinstance(spec, (str, Path)):
        if not hasattr(spec, "run_point"):
            raise ValueError(f"expected a case name, a .toml or .py file, or a case object; got {type(spec).__name__}")
        return spec
    spec = str(spec)
    builtin = builtin_cases()
    if spec in builtin:
        return importlib.import_module(builtin[spec]).CASE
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
    raise ValueError(f"unknown case {spec!r}; built-in cases: {', '.join(builtin)}; or give a scene file (.toml) or a "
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


class Stopped(KeyboardInterrupt):
    """The run was stopped by a signal (SIGTERM, SIGHUP) and handled as Ctrl-C is; ``signum`` names it."""

    def __init__(self, signum: int):
        super().__init__(f"stopped by {signal.Signals(signum).name}")
        self.signum = int(signum)


#: signals that stop a run as Ctrl-C does (SIGINT raises KeyboardInterrupt already)
STOP_SIGNALS = (signal.SIGTERM, signal.SIGHUP)


@contextlib.contextmanager
def stop_on_signals():
    """SIGTERM and SIGHUP raise :class:`Stopped` in the main thread while the sweep runs.  A signal whose
    handler is not the default one (``nohup`` ignores SIGHUP; an application may have its own) is left as
    it is, and so is everything outside the main thread (signal handlers can only be set there)."""
    if threading.current_thread() is not threading.main_thread():
        yield
        return

    def stop(signum, frame):
        raise Stopped(signum)

    old = {}
    for sig in STOP_SIGNALS:
        if signal.getsignal(sig) is signal.SIG_DFL:
            old[sig] = signal.signal(sig, stop)
    try:
        yield
    finally:
        for sig, handler in old.items():
            signal.signal(sig, handler)


def _worker_init(parent: int) -> None:
    """A local worker process: it dies with the runner (even one killed by SIGKILL) and leaves the stop
    signals to the runner, which kills the running points itself."""
    for sig in (signal.SIGINT, *STOP_SIGNALS):
        signal.signal(sig, signal.SIG_IGN)
    if sys.platform.startswith("linux"):
        import ctypes

        try:
            ctypes.CDLL(None, use_errno=True).prctl(1, signal.SIGKILL)  # PR_SET_PDEATHSIG
        except (OSError, AttributeError):
            pass
    if os.getppid() != parent:  # the runner died before the line above
        os._exit(1)


def _start_resource_tracker() -> None:
    """Start multiprocessing's resource tracker (a helper process in our process group) with the stop
    signals ignored, as it ignores SIGINT and SIGTERM itself: a SIGHUP to the group must not kill it (it
    would be relaunched with a warning and tracebacks).  An ignored signal stays ignored across exec."""
    from multiprocessing import resource_tracker

    if threading.current_thread() is not threading.main_thread():
        resource_tracker.ensure_running()
        return
    old = {sig: signal.signal(sig, signal.SIG_IGN) for sig in (signal.SIGINT, *STOP_SIGNALS)}
    try:
        resource_tracker.ensure_running()
    finally:
        for sig, handler in old.items():
            signal.signal(sig, handler)


def _kill_pool(pool: ProcessPoolExecutor) -> None:
    """Stop a pool now: queued points dropped, running ones killed, the processes reaped."""
    procs = list((getattr(pool, "_processes", None) or {}).values())
    pool.shutdown(wait=False, cancel_futures=True)
    for proc in procs:
        with contextlib.suppress(OSError, ValueError):
            proc.kill()
    for proc in procs:
        with contextlib.suppress(OSError, ValueError, AssertionError):
            proc.join(timeout=10)


def _compute(point: "Point", artifacts: str | None, case) -> tuple[pd.DataFrame, float]:
    """One point and its compute time [s] (what a worker runs)."""
    t0 = time.perf_counter()
    try:
        df = run_point(point, artifacts, case=case)
    except Exception as exc:  # say which point failed, keeping the exception's type
        if _reraisable(exc):
            raise type(exc)(f"point {point.key}: {exc.args[0]}") from exc
        raise
    return df, time.perf_counter() - t0


#: elements of the point a process computes, once per case and DEM model, before its first point of them
WARM_N = 300
#: no warm-up for a DEM point of fewer than twice this many elements (a test's toy points)
WARM_MIN = 50
_WARMED: set = set()  # (case name, model) a process has warmed up


def warm_up(case, point: Point) -> bool:
    """Pay what a process pays once before ``point`` is timed: the imports, numba's compiled kernels (loaded
    from its cache or compiled), the solid's CAD container (built once per process), the FEM's first mesh.

    A point's ``wall_s`` is what a user waits for it in a process that has run the case before: without this,
    the first point of each model in each worker carried 0.6-1.5 s of these (a scene's 1000-element points
    took 2.3 s against 0.8 s when run again in the same process), which put the smallest sizes above larger
    ones in the trade plots.  The warm-up is the same model on the same case, smaller (``case.warm_n``
    elements, default :data:`WARM_N`, 0 for none, at most half the point's; a FEM point at twice its mesh
    size), its rows dropped.
    Once per process, case and model; returns whether it ran.  A warm-up that fails is dropped too: the point
    itself then meets (and reports) whatever went wrong."""
    key = (getattr(case, "name", ""), point.model)
    size = int(getattr(case, "warm_n", WARM_N) or 0)
    warm_n = min(size, point.n // 2)
    if key in _WARMED or size <= 0 or (not point.h and warm_n < WARM_MIN):
        return False
    _WARMED.add(key)
    # only the point's own run may fail the run: it raises the same error itself
    with contextlib.suppress(Exception):
        if point.h:
            case.run_reference(point.model, 2 * point.h, artifacts=None)
        else:
            case.run_point(point.model, warm_n, point.seed, artifacts=None)
    return True


def run_point(point: Point, artifacts: str | None = None, case=None, warm: bool = True) -> pd.DataFrame:
    """Compute one sweep point; return its rows as a DataFrame in the output-contract columns.

    ``case``: the case object, the bytes of one (``cloudpickle``: a case made in Python, sent to a worker
    process) or the source text of a user's case file (``("source", text)``: executed once per process);
    default: ``load_case(point.case)``.  ``warm``: first run :func:`warm_up` (once per process, case and
    model), so that the point's wall times hold no one-time cost; the rows are the same either way."""
    if isinstance(case, bytes):
        case = _case_from_bytes(case)
    elif isinstance(case, tuple) and len(case) == 2 and case[0] == "source":
        case = _case_from_source(point.case, case[1])
    case = load_case(point.case) if case is None else case
    if warm:
        warm_up(case, point)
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
_PACKAGES = ("common", "solvers", "materials", "geometry", "dem", "fem_reference", "workbench", "cases")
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


def _point_record(point: Point, compute_s: float) -> dict:
    """The provenance of a point just computed (``cache/<point>.json``)."""
    import datetime as dt

    from .provenance import commit

    head, dirty = commit()
    fp = _environment_fingerprint()
    return {"point": point.key, "model": point.model, "n_target": point.n, "seed": point.seed, "h_m": point.h,
            "compute_s": round(float(compute_s), 3), "commit": head, "uncommitted_changes": dirty,
            "sources": fp["project sources"], "dependencies": {k: v for k, v in fp.items() if k != "project sources"},
            "finished_utc": dt.datetime.now(dt.timezone.utc).strftime("%Y-%m-%dT%H:%M:%SZ")}


def _points_table(points, cache: Path, computed: set) -> pd.DataFrame:
    """One row per point of the run: its provenance record (empty where a cached point predates them) and
    whether it came from the cache."""
    rows = []
    for p in points:
        try:
            rec = json.loads((cache / f"{p.key}.json").read_text())
        except (OSError, ValueError):
            rec = {"point": p.key, "model": p.model, "n_target": p.n, "seed": p.seed, "h_m": p.h}
        deps = rec.pop("dependencies", None)
        rec["dependencies"] = "; ".join(f"{k} {v}" for k, v in deps.items()) if isinstance(deps, dict) else ""
        rec["from_cache"] = p.key not in computed
        rows.append(rec)
    cols = ["point", "model", "n_target", "seed", "h_m", "from_cache", "compute_s", "commit", "uncommitted_changes",
            "sources", "dependencies", "finished_utc"]
    df = pd.DataFrame(rows)
    for c in cols:
        if c not in df:
            df[c] = None
    return df[cols]


def _user_case_source(spec) -> str | None:
    """The source text of a user's case file (sent with each task), None for a built-in case or an object."""
    if not isinstance(spec, str) or spec in builtin_cases() or spec.endswith(".toml"):
        return None
    return Path(spec).read_text()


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

    Returns ``(rows, files, compute_s)``: the point's DataFrame, when ``want_fields`` the field files it wrote
    (``{relative path: bytes}``, for the client to store under ``<out>/fields``), and its compute time [s]."""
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
            df, compute_s = _compute(point, None, case)
            return df, {}, compute_s
        with tempfile.TemporaryDirectory(prefix="demfem-fields-") as tmp:
            df, compute_s = _compute(point, tmp, case)
            files = {f.relative_to(tmp).as_posix(): f.read_bytes() for f in sorted(Path(tmp).rglob("*")) if f.is_file()}
    return df, files, compute_s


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
    """Run ``todo`` on the Dask scheduler at ``address``; ``done(point, rows, files, compute_s)`` as each one
    finishes."""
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
                done(futures[fut], *fut.result())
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
        computed = set()

        def store(p, rows, compute_s):  # the record first: a cached point (its .csv) has its provenance
            atomic_write_text(out / "cache" / f"{p.key}.json", json.dumps(_point_record(p, compute_s), indent=1))
            _write_csv(out / "cache" / f"{p.key}.csv", rows)
            computed.add(p.key)
            if bar:
                bar.update()

        with stop_on_signals():
            if scheduler is not None and todo:
                def done(p, rows, files, compute_s):
                    for rel, data in files.items():  # the fields first: a cached point has its fields
                        (out / "fields" / rel).parent.mkdir(parents=True, exist_ok=True)
                        with atomic_path(out / "fields" / rel) as tmp:
                            tmp.write_bytes(data)
                    store(p, rows, compute_s)

                _run_on_scheduler(scheduler, SCHEDULER_TIMEOUT_S if scheduler_timeout is None else scheduler_timeout,
                                  spec or case, case, todo, lambda p: artifacts_for(p) is not None, done)
            elif jobs == 1 or len(todo) <= 1:
                for p in todo:
                    store(p, *_compute(p, artifacts_for(p), case))
            elif todo:
                _run_in_pool(jobs, todo, artifacts_for, _payload(spec, case), store)
        if bar:
            bar.close()
        frames = [pd.read_csv(out / "cache" / f"{p.key}.csv") for p in points]
        df = _fill_references(case, pd.concat(frames, ignore_index=True))
        if hasattr(case, "assemble"):  # what needs every point at once (a scene's field comparison)
            df = case.assemble(df, out)
        _write_csv(out / "points.csv", _points_table(points, out / "cache", computed))
        _write_csv(out / "results.csv", df)
    return df


def _payload(spec: str, case):
    """What a local worker needs to make the case: nothing for a built-in name (imported once per process),
    a user's case file's source text (executed once per process), or the case object pickled (a scene)."""
    if spec and not spec.endswith(".toml"):
        source = _user_case_source(spec)
        return None if source is None else ("source", source)
    return _case_bytes(case)


def _run_in_pool(jobs: int, todo, artifacts_for, payload, store) -> None:
    """The points in ``jobs`` local worker processes; ``store(point, rows, compute_s)`` as each finishes.

    A failing point stops the queued ones from starting; those running finish and are stored; then its error
    is raised, naming the point.  A stop (Ctrl-C, :class:`Stopped`) kills the running points at once."""
    import multiprocessing as mp

    _start_resource_tracker()
    with _single_threaded_children():  # held while submitting: the workers start at the first submits
        _pool_points(jobs, mp.get_context("spawn"), todo, artifacts_for, payload, store)


def _pool_points(jobs, context, todo, artifacts_for, payload, store) -> None:
    pool = ProcessPoolExecutor(max_workers=jobs, mp_context=context, initializer=_worker_init,
                               initargs=(os.getpid(),))
    failed = None
    try:
        futures = {pool.submit(_compute, p, artifacts_for(p), payload): p for p in todo}
        for fut in as_completed(futures):
            p = futures[fut]
            if fut.cancelled():
                continue
            exc = fut.exception()
            if exc is None:
                store(p, *fut.result())
                continue
            if isinstance(exc, BrokenProcessPool):
                raise RuntimeError("a worker process died while computing points (killed by a signal, or out of "
                                   "memory); the finished points are cached: run the same command again to "
                                   "resume") from exc
            if failed is None:
                failed = (p, exc)  # exc names the point (_compute)
                for other in futures:
                    other.cancel()  # the queued points do not start; the running ones finish
    except BaseException:
        _kill_pool(pool)
        raise
    pool.shutdown(wait=True)
    if failed is not None:
        raise failed[1]


def _reraisable(exc: BaseException) -> bool:
    """Whether ``type(exc)(message)`` rebuilds ``exc`` (plain exceptions with one message)."""
    try:
        return type(exc)("x").args == ("x",) and len(exc.args) == 1 and isinstance(exc.args[0], str)
    except Exception:
        return False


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
