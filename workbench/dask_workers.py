"""Sweep points on a Dask cluster (``run_sweep(..., scheduler="tcp://HOST:8786")``,
``demfem run ... --scheduler ADDRESS``).

The points go to a running Dask scheduler (``distributed.Client``) and run on its workers.  The client keeps
the lock, the progress bar and the cache: each finished point is written into ``<out>/cache`` on the client as
its future completes, so a killed client resumes from the finished points.  Workers need the project installed
(the same commit: each task checks :func:`workbench.provenance.environment_fingerprint` against the client's
and refuses to run on a mismatch); a user's case file is sent as source text with each task, so its path need
not exist on the workers.  Each task runs with one BLAS/OpenMP/numba thread (``threadpoolctl``), as the local
workers do; field files are written on the worker into a temporary folder and sent back to the client.
"""

from __future__ import annotations

import contextlib
import socket
import sys
import tempfile
import threading
import uuid
import warnings
from pathlib import Path

from .loader import case_from_source, load_case, user_case_source
from .local_workers import single_threaded_children
from .point import Point, compute
from .provenance import environment_fingerprint

#: seconds to wait for the scheduler at ``--scheduler ADDRESS`` before giving up
SCHEDULER_TIMEOUT_S = 10.0
_WORKER_LOCK = threading.Lock()  # one point at a time per worker process (gmsh and BLAS limits are global)


@contextlib.contextmanager
def _numba_threads(n: int):
    import numba

    old = numba.get_num_threads()
    numba.set_num_threads(n)
    try:
        yield
    finally:
        numba.set_num_threads(old)


def run_point_on_worker(point: Point, want_fields: bool, source: str | None, expected: dict, obj=None):
    """The task a Dask worker runs: one point, single-threaded, in this worker's copy of the project.

    ``source``: a user's case file's text (None otherwise); ``expected``: the client's environment
    fingerprint; ``obj``: the case object itself (a scene).  Returns ``(rows, files, compute_s)``: the point's
    DataFrame, when ``want_fields`` the field files it wrote (``{relative path: bytes}``, for the client to
    store under ``<out>/fields``), and its compute time [s]."""
    import numba  # noqa: F401  (load numba's and scipy's thread pools now, so that the limits below reach them)
    import scipy.linalg  # noqa: F401
    from threadpoolctl import threadpool_limits

    mine = environment_fingerprint()
    if mine != expected:
        diff = ", ".join(f"{k}: client {expected.get(k)}, worker {mine.get(k)}"
                         for k in sorted(set(mine) | set(expected)) if mine.get(k) != expected.get(k))
        raise RuntimeError(f"this Dask worker runs another version of demfem or its dependencies than the client "
                           f"({diff}); install the same commit (pip install -e .) and the same packages on every "
                           "worker and restart it")
    if obj is not None:
        case = obj
    else:
        case = case_from_source(point.case, source) if source is not None else load_case(point.case)
    with _WORKER_LOCK, single_threaded_children(), threadpool_limits(limits=1), _numba_threads(1):
        if not want_fields:
            df, compute_s = compute(point, None, case)
            return df, {}, compute_s
        with tempfile.TemporaryDirectory(prefix="demfem-fields-") as tmp:
            df, compute_s = compute(point, tmp, case)
            files = {f.relative_to(tmp).as_posix(): f.read_bytes() for f in sorted(Path(tmp).rglob("*")) if f.is_file()}
    return df, files, compute_s


def _connect(address: str, timeout: float):
    """A ``distributed.Client`` on the scheduler at ``address``; a clear error when there is none."""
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


def run_on_scheduler(address: str, timeout: float, spec, case, todo, want_fields, done) -> None:
    """Run ``todo`` on the Dask scheduler at ``address`` (``timeout`` [s] to reach it); ``want_fields(point)``
    says whether a point's field files come back; ``done(point, rows, files, compute_s)`` as each one
    finishes."""
    from distributed import as_completed as completed

    case_name = case.name
    source = user_case_source(spec)
    obj = case if (not isinstance(spec, str) or spec.endswith(".toml")) else None
    expected = environment_fingerprint()
    with _connect(address, timeout) as client:
        workers = client.scheduler_info().get("workers", {})
        if not workers:
            print(f"--scheduler {address}: no workers yet; the points wait until workers join", file=sys.stderr)
        if any(w.get("nthreads", 1) > 1 for w in workers.values()):
            warnings.warn(f"workers of {address} have several threads: each worker process runs one point at a "
                          "time; start them with --nthreads 1 and --nworkers N instead", stacklevel=3)
        run = uuid.uuid4().hex[:8]
        futures = {client.submit(run_point_on_worker, p, want_fields(p), source, expected, obj, pure=False,
                                 key=f"demfem-{case_name}-{p.key}-{run}"): p for p in todo}
        try:
            for fut in completed(list(futures), loop=client.loop):
                done(futures[fut], *fut.result())
                fut.release()
        finally:
            client.cancel([f for f in futures if not f.done()])
