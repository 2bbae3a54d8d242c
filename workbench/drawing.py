"""A report's pictures drawn in worker processes while the report is written (``--jobs``).

A report spends most of its time in matplotlib and VTK (about a second a log-log plot or a field picture on
this 2-core machine), one picture after another on one core.  Within :func:`pictures_in` ``(jobs)``, each
:func:`draw` call hands its picture to one of ``jobs`` processes and returns at once; leaving the block waits
for every picture and raises the first failure, naming its file.  So a report's Markdown, written after the
block, never links a picture that is not there; each PNG is written atomically by its drawing function.

Outside such a block (or with ``jobs`` 1) :func:`draw` draws here and now: the same files either way.  The
arguments are pickled when :func:`draw` is called, so the caller may change them afterwards.

The picture processes run at low priority (``nice`` 10): started at once with ``warm`` (``demfem run``: before
its sweep), they import matplotlib and VTK, and draw a throw-away field picture where one can be drawn (its
shaders compiled), on whatever core the run leaves idle, and wait for the report.
"""

from __future__ import annotations

import contextlib
import contextvars
import multiprocessing as mp
import os
import pickle
import threading
from concurrent.futures import ProcessPoolExecutor
from concurrent.futures.process import BrokenProcessPool

from . import render
from .processes import kill_pool, start_resource_tracker, worker_init

_ACTIVE: contextvars.ContextVar = contextvars.ContextVar("pictures", default=None)


@contextlib.contextmanager
def pictures_in(jobs: int, warm: bool = False):
    """Within the block, :func:`draw` hands each picture to one of ``jobs`` worker processes (``jobs`` 1:
    each is drawn at its call); on leaving, every picture is finished, or the first failure raised.  A block
    inside another uses the outer one's processes (started once for many reports) and waits for its own
    pictures.  ``warm``: start the processes now, import the drawing libraries in them and, where the render
    probe says a field picture can be drawn, draw a throw-away one (a block around a sweep and its report: that
    work is done while the sweep leaves a core idle, not when the report waits)."""
    if not (isinstance(jobs, int) and jobs >= 1):
        raise ValueError(f"jobs must be a positive integer, got {jobs!r}")
    outer = _ACTIVE.get()
    if jobs == 1 and outer is None:
        yield
        return
    if outer is not None:  # an inner block: the outer one's processes, this block's pictures waited for here
        token = _ACTIVE.set((outer[0], [], outer[2]))
        try:
            yield
            _wait(_ACTIVE.get()[1])
        finally:
            _ACTIVE.reset(token)
        return
    start_resource_tracker()
    pool = ProcessPoolExecutor(max_workers=jobs, mp_context=mp.get_context("spawn"), initializer=_picture_worker,
                               initargs=(os.getpid(),))
    drawing = threading.Event()  # set at the block's first picture: no warm-up queued after that
    if warm:
        _submit_quietly(pool, jobs, _import_drawing)  # (together: each finds no idle process, so starts one)
        render.when_probed(lambda why: why is None and not drawing.is_set()
                           and _submit_quietly(pool, jobs, render.warm_up))
    token = _ACTIVE.set((pool, [], drawing))
    try:
        yield
        _wait(_ACTIVE.get()[1])
    except BaseException:
        kill_pool(pool)
        raise
    finally:
        _ACTIVE.reset(token)
    pool.shutdown(wait=True)


def _picture_worker(parent: int) -> None:
    worker_init(parent)
    with contextlib.suppress(OSError):
        os.nice(10)


def _submit_quietly(pool, jobs: int, fn) -> None:
    """``fn`` once per process of ``pool``, unless the pool has been shut down meanwhile."""
    with contextlib.suppress(RuntimeError):
        for _ in range(jobs):
            pool.submit(_quiet, fn)


def _quiet(fn) -> None:
    """``fn()``, a warm-up: a failure is left to the pictures that meet it."""
    with contextlib.suppress(Exception):
        fn()


def _import_drawing() -> None:
    """What every picture needs first: matplotlib and pyvista imported."""
    from . import plots

    plots._plt()
    render._environment()
    import pyvista  # noqa: F401


def _wait(pending) -> None:
    """Every picture of ``pending`` drawn, or the first failure raised, naming its file."""
    for name, fut in pending:
        try:
            fut.result()
        except BrokenProcessPool as exc:
            raise RuntimeError(f"a picture's worker process died while drawing {name} (killed by a signal, or "
                               "out of memory)") from exc
        except Exception as exc:
            raise RuntimeError(f"drawing {name} failed: {exc}") from exc


def draw(fn, *args, **kwargs) -> None:
    """``fn(*args, **kwargs)``, a function that writes one picture (module-level, so that a worker can import
    it; its result is dropped): in a worker of the enclosing :func:`pictures_in`, else here and now."""
    active = _ACTIVE.get()
    if active is None:
        fn(*args, **kwargs)
        return
    pool, pending, drawing = active
    drawing.set()
    name = os.path.basename(str(kwargs.get("path", next((a for a in args if isinstance(a, os.PathLike)), fn.__name__))))
    pending.append((name, pool.submit(_call, pickle.dumps((fn, args, kwargs), protocol=pickle.HIGHEST_PROTOCOL))))


def _call(payload: bytes) -> None:
    fn, args, kwargs = pickle.loads(payload)
    fn(*args, **kwargs)
