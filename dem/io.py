"""Files: domain save/load (``.npz``), ParaView export (``.vtp``).

Every file is written to a temporary name in the same folder and renamed into place, so an interrupted run
leaves either the old file or the new one, never half of one.  ``.npz`` files hold plain arrays and a JSON
string, loaded with ``allow_pickle=False``.  ``.vtp`` files are VTK XML PolyData written by VTK itself (through
pyvista), readable by ParaView: elements as vertices with ``radius`` as point data (Glyph -> Sphere, Scale
Array radius, factor 2 draws the spheres: ParaView's Sphere glyph has radius 0.5), bonds as lines with cell
data.
"""

from __future__ import annotations

import json
import zipfile
from pathlib import Path

import numpy as np

from common.files import atomic_path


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
