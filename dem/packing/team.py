"""The packing's threads: compiled kernels run over shares of the elements, the same bits on any number."""

from __future__ import annotations

import time

import numba
import numpy as np


class Team:
    """Kernels that release the GIL, run over index ranges ("shares") split between ``k`` threads: the calling
    thread takes share 0, a pool the others.

    Every kernel it runs writes each output once, from one thread, in a fixed order: the results are the same
    to the last bit whatever ``k`` is (numba's thread count, 1 in the runner's workers) and wherever the shares
    are cut.  So the cut can follow the load: :meth:`start` hands shares 1..k-1 to the pool, the caller does
    other work (the walls' distance queries) and then its own share in :meth:`finish`, and :meth:`rebalance`
    moves the cut so that both end together.  Below :data:`TEAM_MIN_ELEMENTS` elements per thread the threads'
    start costs more than they save.
    """

    def __init__(self, n: int):
        self.n = n
        self.k = max(1, min(threads(), n // TEAM_MIN_ELEMENTS))
        self._pool = None
        self.n0 = n // self.k  # the caller's share of the balanced cut
        # since the last rebalance, over the balanced runs: their count, the caller's other work before its
        # share [s], the pool's busiest share [s]
        self._runs, self._other_s, self._pool_s = 0, 0.0, 0.0
        if self.k > 1:
            from concurrent.futures import ThreadPoolExecutor

            self._pool = ThreadPoolExecutor(self.k - 1)

    def edges(self, n, balanced=False):
        """The shares' bounds over ``[0, n)`` (k + 1,): equal, or share 0 of :attr:`n0` (``balanced``)."""
        if not balanced or self.k == 1:
            return np.linspace(0, n, self.k + 1).astype(np.int64)
        return np.concatenate([[0], np.linspace(self.n0, n, self.k).astype(np.int64)])

    def start(self, kernel, n, *args, per_share=None, balanced=False):
        """Start ``kernel(*head, lo, hi, *tail)`` on shares 1..k-1 of ``[0, n)`` (``args`` holds ``...`` where
        ``lo, hi`` go; ``per_share[t]``, if given, follows ``hi`` for share ``t``); the caller's share runs in
        :meth:`finish`, which waits for the others."""
        cut = next(k for k, a in enumerate(args) if a is Ellipsis)
        head, tail = args[:cut], args[cut + 1:]
        edges = self.edges(n, balanced)
        calls = [(*head, int(edges[t]), int(edges[t + 1]), *(() if per_share is None else (per_share[t],)), *tail)
                 for t in range(self.k)]

        def timed(call):
            t0 = time.perf_counter()
            kernel(*call)
            return time.perf_counter() - t0

        jobs = [self._pool.submit(timed, call) for call in calls[1:]] if self._pool is not None else []
        return kernel, calls[0], jobs, time.perf_counter(), balanced

    def finish(self, handle):
        """Run the caller's share of :meth:`start`'s ``handle``, wait for the others; for a balanced run, note
        how long the caller worked before its share and how long the busiest pool share took."""
        kernel, call, jobs, t_start, balanced = handle
        t_own = time.perf_counter()
        kernel(*call)
        pool_s = max((job.result() for job in jobs), default=0.0)
        if balanced:
            self._runs += 1
            self._other_s += t_own - t_start
            self._pool_s += pool_s

    def run(self, kernel, n, *args, per_share=None):
        """:meth:`start` on equal shares, then :meth:`finish` (nothing else to do meanwhile)."""
        self.finish(self.start(kernel, n, *args, per_share=per_share))

    def rebalance(self):
        """Move the balanced cut so that the caller's other work plus its share takes as long as a pool
        thread's share, from the balanced runs since the last call."""
        if self.k > 1 and self._runs and self._pool_s > 0:
            per = self._pool_s / self._runs / max((self.n - self.n0) / (self.k - 1), 1)  # pool [s] per element
            # other + n0 per = (n - n0) per / (k - 1)
            n0 = (self.n * per - (self.k - 1) * self._other_s / self._runs) / (self.k * per)
            self.n0 = int(np.clip(n0, 0, self.n // self.k))
        self._runs, self._other_s, self._pool_s = 0, 0.0, 0.0

    def close(self):
        if self._pool is not None:
            self._pool.shutdown()


#: elements per thread below which the packing's kernels run on one thread
TEAM_MIN_ELEMENTS = 10_000


def threads() -> int:
    """The packing's threads: numba's thread count (``NUMBA_NUM_THREADS``, ``numba.set_num_threads``)."""
    return max(1, int(numba.get_num_threads()))
