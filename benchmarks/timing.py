"""Timing one benchmark stage: medians of repeats, the process's peak memory during it, the load; and the
bench's rod packing (r = 1 mm, l = 5 mm, seed 1), cached in ``reports/bench/cache/`` with the time it took.
Shared by :mod:`benchmarks.run`, :mod:`benchmarks.hugepages` and :mod:`benchmarks.openpnm_compare`.
"""

from __future__ import annotations

import json
import os
import sys
import time
from pathlib import Path

import numpy as np

from common.files import atomic_write_text


def reset_peak() -> None:
    """Reset the process's resident-set high-water mark (VmHWM) to its current size (Linux)."""
    try:
        Path("/proc/self/clear_refs").write_text("5")
    except OSError:
        pass


def peak_mb() -> float:
    """The process's resident-set high-water mark [MB] since the last :func:`reset_peak` (NaN off Linux)."""
    try:
        for line in Path("/proc/self/status").read_text().splitlines():
            if line.startswith("VmHWM:"):
                return int(line.split()[1]) / 1024
    except OSError:
        pass
    return float("nan")


def stage_row(n, stage, times, note="") -> dict:
    """A row of the table: the median and minimum of ``times`` [s], the peak memory now and the load."""
    return {"n": n, "stage": stage, "median_s": float(np.median(times)), "min_s": float(np.min(times)),
            "repeats": len(times), "peak_rss_mb": peak_mb(), "note": note, "load_1min": os.getloadavg()[0]}


def timed_stage(rows, name, n, fn, repeats=1):
    """Run ``fn`` ``repeats`` times, append its row (``name``, size ``n``) to ``rows``, return its last result."""
    times = []
    reset_peak()
    out = None
    for _ in range(repeats):
        t0 = time.perf_counter()
        out = fn()
        times.append(time.perf_counter() - t0)
    rows.append(stage_row(n, name, times))
    print(f"  n={n:>8d} {name:52s} {np.median(times):9.4f} s  (peak {rows[-1]['peak_rss_mb']:.0f} MB)",
          file=sys.stderr, flush=True)
    return out


def packed_rod(rows, n, cache: Path):
    """The rod packing of N elements, seed 1: from the cache, or packed (and cached) now."""
    from dem import Cylinder, pack
    from dem.domain import Domain

    path, meta = cache / f"rod_n{n}_s1.npz", cache / f"rod_n{n}_s1.json"
    if path.is_file() and meta.is_file():
        d = Domain.load(path)
        info = json.loads(meta.read_text())
        rows.append({"n": n, "stage": "packing", "median_s": info["packing_s"], "min_s": info["packing_s"],
                     "repeats": 1, "peak_rss_mb": info["peak_rss_mb"], "note": f"cached, measured {info['date']}"})
        return d
    rod = Cylinder((0, 0, 0), (0, 0, 1), 1e-3, 5e-3)
    d = timed_stage(rows, "packing", n, lambda: pack(rod, n=n, seed=1))
    cache.mkdir(parents=True, exist_ok=True)
    d.save(path)
    atomic_write_text(meta, json.dumps({"packing_s": rows[-1]["median_s"], "peak_rss_mb": rows[-1]["peak_rss_mb"],
                                        "date": time.strftime("%Y-%m-%d %H:%M UTC", time.gmtime())}))
    return d
