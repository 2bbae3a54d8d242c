"""Files: atomic writes, domain save/load (``.npz``), ParaView export (``.vtp``).

Every file is written to a temporary name in the same folder and renamed into place, so an interrupted run
leaves either the old file or the new one, never half of one.  ``.npz`` files hold plain arrays and a JSON
string, loaded with ``allow_pickle=False``.  ``.vtp`` files are VTK XML PolyData written by VTK itself (through
pyvista), readable by ParaView: elements as vertices with ``radius`` as point data (Glyph -> Sphere, Scale
Array radius, factor 2 draws the spheres: ParaView's Sphere glyph has radius 0.5), bonds as lines with cell
data.
"""

from __future__ import annotations

import contextlib
import errno
import json
import os
import tempfile
import zipfile
from pathlib import Path

import numpy as np

#: errors of a write that say the disk, not the program, failed: re-raised naming the file being written
DISK_ERRNOS = (errno.ENOSPC, errno.EDQUOT, errno.EFBIG, errno.EIO, errno.EROFS)


@contextlib.contextmanager
def atomic_path(path, suffix=".part"):
    """Yield a temporary path next to ``path`` (ending in ``suffix``: a writer that goes by the extension gets
    one it knows); rename it onto ``path`` only if the block succeeds.  On any failure the temporary file is
    removed and ``path`` is left as it was; a full disk (ENOSPC, a quota, EIO) raises an ``OSError`` of the
    same errno that names ``path``."""
    path = Path(path)
    if not path.parent.exists():
        raise FileNotFoundError(f"output folder {str(path.parent)!r} does not exist")
    if not path.parent.is_dir():
        raise NotADirectoryError(f"output folder {str(path.parent)!r} is not a folder")
    try:
        fd, tmp = tempfile.mkstemp(dir=path.parent, prefix=f".{path.name}.", suffix=suffix)
    except OSError as exc:
        kind = PermissionError if exc.errno in (errno.EACCES, errno.EPERM, errno.EROFS) else OSError
        raise kind(exc.errno, f"output folder {str(path.parent)!r} cannot be written: {exc.strerror}") from exc
    os.close(fd)
    try:
        yield Path(tmp)
        os.replace(tmp, path)
    except BaseException as exc:
        with contextlib.suppress(FileNotFoundError):
            os.unlink(tmp)
        if isinstance(exc, OSError) and exc.errno in DISK_ERRNOS:
            raise OSError(exc.errno, f"writing {str(path)!r} failed: {exc.strerror or exc}; the file is left as it "
                                     "was (free some space and run again)") from exc
        raise


def atomic_write_text(path, text: str) -> None:
    with atomic_path(path) as tmp:
        Path(tmp).write_text(text)


def save_arrays(path, meta: dict, **arrays) -> None:
    """Save arrays and a JSON-serialisable ``meta`` dict to ``.npz``, atomically."""
    with atomic_path(path) as tmp, open(tmp, "wb") as fh:
        np.savez_compressed(fh, meta_json=np.array(json.dumps(meta)), **arrays)


def load_arrays(path) -> tuple[dict, dict]:
    """Load what :func:`save_arrays` wrote: ``(meta, arrays)``.  Refuses pickled content."""
    path = Path(path)
    if not path.is_file():
        raise FileNotFoundError(f"domain file {str(path)!r} does not exist"
                                + (" (it is a folder; give the .npz file)" if path.is_dir() else ""))
    try:
        z = np.load(path, allow_pickle=False)
        if not isinstance(z, np.lib.npyio.NpzFile):
            raise ValueError("a single .npy array, not an .npz archive")
        with z:
            arrays = {k: z[k] for k in z.files}
    except (ValueError, OSError, EOFError, zipfile.BadZipFile) as exc:  # corrupt, truncated, not an npz
        raise ValueError(f"{str(path)!r} is not a readable demfem .npz file (an archive of plain arrays "
                         f"and meta_json): {exc}") from exc
    if "meta_json" not in arrays:
        raise ValueError(f"{str(path)!r} has no 'meta_json' entry: not a demfem domain file")
    try:
        meta = json.loads(str(arrays.pop("meta_json")))
    except ValueError as exc:
        raise ValueError(f"{str(path)!r}: meta_json is not valid JSON ({exc})") from exc
    if not isinstance(meta, dict):
        raise ValueError(f"{str(path)!r}: meta_json must hold a JSON object, got {type(meta).__name__}")
    return meta, arrays


def write_vtp(path, points, *, lines=None, point_data=None, cell_data=None) -> None:
    """Write VTK XML PolyData (through pyvista's VTK writer, binary): the points as vertices (``lines is
    None``) or the given ``(m, 2)`` lines; ``point_data`` one value (or row) per point, ``cell_data`` one per
    vertex or line.  Written to a temporary name in the same folder, then renamed into place."""
    import pyvista as pv

    points = np.asarray(points, dtype=float).reshape(-1, 3)
    n = len(points)
    if lines is None:
        poly = pv.PolyData(points, verts=np.c_[np.ones(n, dtype=np.int64), np.arange(n)].ravel())
        ncell = n
    else:
        lines = np.asarray(lines, dtype=np.int64).reshape(-1, 2)
        poly = pv.PolyData(points, lines=np.c_[np.full(len(lines), 2, dtype=np.int64), lines].ravel())
        ncell = len(lines)
    for where, data, size in ((poly.point_data, point_data, n), (poly.cell_data, cell_data, ncell)):
        for name, arr in (data or {}).items():
            arr = np.asarray(arr)
            if len(arr) != size:
                kind = "point" if where is poly.point_data else "cell"
                raise ValueError(f"{kind} data array {name!r} has length {len(arr)}, expected {size}")
            where[name] = arr.astype(np.uint8) if arr.dtype == bool else arr
    with atomic_path(path, suffix=".part.vtp") as tmp:
        poly.save(tmp, binary=True)
