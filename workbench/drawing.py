"""A report's pictures drawn in worker processes while the report is written (``--jobs``).

A report spends most of its time in matplotlib and VTK (about a second a log-log plot or a field picture on
this 2-core machine), one picture after another on one core.  Within :func:`pictures_in` ``(jobs)``, each
:func:`draw` call hands its picture to one of ``jobs`` processes and returns at once; leaving the block waits
for every picture and raises the first failure, naming its file.  So a report's Markdown, written after the
block, never links a picture that is not there; each PNG is written atomically by its drawing function.

Outside such a block (or with ``jobs`` 1) :func:`draw` draws here and now: the same files either way.  The
arguments are pickled when :func:`draw` is called, so the caller may change them afterwards.
"""

from __future__ import annotations

import contextlib
import contextvars
import multiprocessing as mp
import os
import pickle
from concurrent.futures import ProcessPoolExecutor
from concurrent.futures.process import BrokenProcessPool

from .processes import kill_pool, start_resource_tracker, worker_init

_ACTIVE: contextvars.ContextVar = contextvars.ContextVar("pictures", default=None)


@contextlib.contextmanager
def pictures_in(jobs: int):
    """Within the block, :func:`draw` hands each picture to one of ``jobs`` worker processes (``jobs`` 1:
    each is drawn at its call); on leaving, every picture is finished, or the first failure raised.  A block
    inside another uses the outer one's processes (started once for many reports) and waits for its own
    pictures."""
    if not (isinstance(jobs, int) and jobs >= 1):
        raise ValueError(f"jobs must be a positive integer, got {jobs!r}")
    outer = _ACTIVE.get()
    if jobs == 1 and outer is None:
        yield
        return
    if outer is not None:  # an inner block: the outer one's processes, this block's pictures waited for here
        token = _ACTIVE.set((outer[0], []))
        try:
            yield
            _wait(_ACTIVE.get()[1])
        finally:
            _ACTIVE.reset(token)
        return
    start_resource_tracker()
    pool = ProcessPoolExecutor(max_workers=jobs, mp_context=mp.get_context("spawn"), initializer=worker_init,
                               initargs=(os.getpid(),))
    token = _ACTIVE.set((pool, []))
    try:
        yield
        _wait(_ACTIVE.get()[1])
    except BaseException:
        kill_pool(pool)
        raise
    finally:
        _ACTIVE.reset(token)
    pool.shutdown(wait=True)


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
    pool, pending = active
    name = os.path.basename(str(kwargs.get("path", next((a for a in args if isinstance(a, os.PathLike)), fn.__name__))))
    pending.append((name, pool.submit(_call, pickle.dumps((fn, args, kwargs), protocol=pickle.HIGHEST_PROTOCOL))))


def _call(payload: bytes) -> None:
    fn, args, kwargs = pickle.loads(payload)
    fn(*args, **kwargs)
