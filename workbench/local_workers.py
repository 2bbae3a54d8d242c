"""Sweep points in local worker processes (``run_sweep(..., jobs=K)``).

Each worker starts with one BLAS / OpenMP / numba thread, so that ``jobs`` processes use ``jobs`` cores.
Workers ignore the stop signals (the runner decides) and die with the runner even when it is killed by
SIGKILL (``PR_SET_PDEATHSIG`` on Linux).  A point that fails stops new points from starting; the ones running
finish and are stored, then the error names the point.  A worker that dies (killed, out of memory) ends the
run with an error saying so; a re-run resumes.
"""

from __future__ import annotations

import contextlib
import multiprocessing as mp
import os
from concurrent.futures import FIRST_COMPLETED, ProcessPoolExecutor, wait
from concurrent.futures.process import BrokenProcessPool

from .loader import case_bytes, user_case_source
from .point import compute
from .processes import kill_pool, start_resource_tracker, worker_init

_THREAD_VARS = ("OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS", "NUMBA_NUM_THREADS")


@contextlib.contextmanager
def single_threaded_children():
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


def worker_payload(spec: str, case):
    """What a local worker needs to make the case: nothing for a built-in name (imported once per process),
    a user's case file's source text (executed once per process), or the case object pickled (a scene)."""
    if spec and not spec.endswith(".toml"):
        source = user_case_source(spec)
        return None if source is None else ("source", source)
    return case_bytes(case)


def run_in_pool(jobs: int, todo, artifacts_for, payload, store) -> None:
    """The points in ``jobs`` local worker processes; ``store(point, rows, compute_s)`` as each finishes.

    ``artifacts_for(point)``: the folder its field files go to, or None; ``payload``: what :func:`worker_payload`
    made (or ``payload(point)``, one per point: points of several cases).  The points start in the order of
    ``todo``, except that a point is passed over while another of its case at the same size and seed runs
    (:func:`shares`: the second then reads the packing the first kept, :mod:`common.kept`) and a later one can
    start.  A failing point stops the queued ones from starting; those running finish and are stored; then its
    error is raised, naming the point.  A stop (Ctrl-C, :class:`workbench.stopping.Stopped`) kills the running
    points at once."""
    start_resource_tracker()
    with single_threaded_children():  # held while submitting: the workers start at the first submits
        _pool_points(jobs, mp.get_context("spawn"), todo, artifacts_for, payload, store)


def shares(p):
    """What point ``p`` shares with the other points of its sweep, or None: a DEM point its case's packing at
    its size and seed (and what is computed from that packing alike for every model), a FEM point nothing."""
    return None if p.h or not p.n else (p.case, p.n, p.seed)


def next_point(queue: list, running) -> int:
    """The index in ``queue`` of the point to start while ``running`` run: the first that shares nothing with
    them (:func:`shares`), else the first."""
    busy = {shares(p) for p in running} - {None}
    return next((i for i, p in enumerate(queue) if shares(p) not in busy), 0)


def _pool_points(jobs, context, todo, artifacts_for, payload, store) -> None:
    pool = ProcessPoolExecutor(max_workers=jobs, mp_context=context, initializer=worker_init,
                               initargs=(os.getpid(),))
    failed = None
    queue, running = list(todo), {}
    try:
        while queue or running:
            while queue and len(running) < jobs:  # a point starts only when a worker is free: chosen then
                p = queue.pop(next_point(queue, running.values()))
                running[pool.submit(compute, p, artifacts_for(p), payload(p) if callable(payload) else payload)] = p
            finished, _ = wait(running, return_when=FIRST_COMPLETED)
            for fut in finished:
                p = running.pop(fut)
                exc = fut.exception()
                if exc is None:
                    store(p, *fut.result())
                    continue
                if isinstance(exc, BrokenProcessPool):
                    raise RuntimeError("a worker process died while computing points (killed by a signal, or out "
                                       "of memory); the finished points are cached: run the same command again "
                                       "to resume") from exc
                if failed is None:
                    failed = (p, exc)  # exc names the point (compute)
                    queue.clear()  # the queued points do not start; the running ones finish
    except BaseException:
        kill_pool(pool)
        raise
    pool.shutdown(wait=True)
    if failed is not None:
        raise failed[1]
