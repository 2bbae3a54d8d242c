"""Stopping a run: SIGINT (Ctrl-C), SIGTERM (``kill PID``, a batch scheduler) and SIGHUP (a closed terminal)
stop it the same way, whether they reach the runner alone or its whole process group.

Inside :func:`stop_on_signals`, SIGTERM and SIGHUP raise :class:`Stopped` (a ``KeyboardInterrupt``) naming the
signal, as SIGINT raises ``KeyboardInterrupt``; the runner then kills the points still running, drops the
queued ones and keeps the finished ones in the cache, and the command line exits with ``128 + signal number``.
"""

from __future__ import annotations

import contextlib
import signal
import threading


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
