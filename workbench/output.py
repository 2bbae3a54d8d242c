"""A sweep's output folder: its lock, what interrupted writes left in it, and how its tables are written.

Each finished point is written at once, atomically, to ``<out>/cache/<point key>.csv``; ``<out>/results.csv``
and ``<out>/points.csv`` are assembled at the end, atomically.  A lock file (``<out>/.lock``,
``fcntl.flock``) refuses a second run into the same folder while one is running.
"""

from __future__ import annotations

import contextlib
import fcntl
import io
from pathlib import Path

import pandas as pd

from common.files import atomic_write_text


def write_csv(path: Path, df: pd.DataFrame) -> None:
    """``df`` as CSV at ``path``, atomically, floats with 12 significant digits."""
    buf = io.StringIO()
    df.to_csv(buf, index=False, float_format="%.12g")
    atomic_write_text(path, buf.getvalue())


@contextlib.contextmanager
def locked(out: Path):
    """Hold ``<out>/.lock``; a RuntimeError at once when another run holds it."""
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


def remove_stale_temporaries(out: Path) -> int:
    """Delete what an interrupted write left behind (``.<name>.<random>.part...``: the temporary files of
    ``common.files.atomic_path`` and the FEM and picture writers) in ``out``, its ``cache/`` (and what the
    points keep, ``cache/kept/*/``: :mod:`common.kept`) and its ``fields/``.  Called under the folder's lock,
    so no run of ours is writing them now; returns how many went."""
    gone = 0
    kept = sorted(p for p in (out / "cache" / "kept").glob("*") if p.is_dir())
    for folder in (out, out / "cache", *kept, out / "fields"):
        for f in folder.glob(".*.part*") if folder.is_dir() else ():
            if f.is_file():
                f.unlink(missing_ok=True)
                gone += 1
    return gone
