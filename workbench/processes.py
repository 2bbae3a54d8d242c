"""The pool processes of the workbench (the sweep's local workers, the report's picture workers): they die with
the process that started them, even one killed by SIGKILL, and leave the stop signals to it."""

from __future__ import annotations

import contextlib
import ctypes
import os
import signal
import sys
import threading
from concurrent.futures import ProcessPoolExecutor
from multiprocessing import resource_tracker

from .stopping import STOP_SIGNALS


def worker_init(parent: int) -> None:
    """A local worker process: it dies with the runner (even one killed by SIGKILL) and leaves the stop
    signals to the runner, which kills the running points itself."""
    for sig in (signal.SIGINT, *STOP_SIGNALS):
        signal.signal(sig, signal.SIG_IGN)
    if sys.platform.startswith("linux"):
        try:
            ctypes.CDLL(None, use_errno=True).prctl(1, signal.SIGKILL)  # PR_SET_PDEATHSIG
        except (OSError, AttributeError):
            pass
    if os.getppid() != parent:  # the runner died before the line above
        os._exit(1)


def start_resource_tracker() -> None:
    """Start multiprocessing's resource tracker (a helper process in our process group) with the stop
    signals ignored, as it ignores SIGINT and SIGTERM itself: a SIGHUP to the group must not kill it (it
    would be relaunched with a warning and tracebacks).  An ignored signal stays ignored across exec."""
    if threading.current_thread() is not threading.main_thread():
        resource_tracker.ensure_running()
        return
    old = {sig: signal.signal(sig, signal.SIG_IGN) for sig in (signal.SIGINT, *STOP_SIGNALS)}
    try:
        resource_tracker.ensure_running()
    finally:
        for sig, handler in old.items():
            signal.signal(sig, handler)


def kill_pool(pool: ProcessPoolExecutor) -> None:
    """Stop a pool now: queued points dropped, running ones killed, the processes reaped."""
    procs = list((getattr(pool, "_processes", None) or {}).values())
    pool.shutdown(wait=False, cancel_futures=True)
    for proc in procs:
        with contextlib.suppress(OSError, ValueError):
            proc.kill()
    for proc in procs:
        with contextlib.suppress(OSError, ValueError, AssertionError):
            proc.join(timeout=10)
