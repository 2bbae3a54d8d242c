"""Files: atomic writes, domain save/load (``.npz``), ParaView export (``.vtp``).

Every file is written to a temporary name in the same folder and renamed into place, so an interrupted run
leaves either the old file or the new one, never half of one.  ``.npz`` files hold plain arrays and a JSON
string, loaded with ``allow_pickle=False``.  ``.vtp`` files are VTK XML PolyData (base64 binary), readable by
ParaView: elements as vertices with ``radius`` as point data (Glyph -> Sphere, Scale Array radius, factor 1
draws the spheres), bonds as lines with cell data.
"""

from __future__ import annotations

import base64
import contextlib
import json
import os
import tempfile
import zipfile
from pathlib import Path

import numpy as np


@contextlib.contextmanager
def atomic_path(path):
    """Yield a temporary path next to ``path``; rename it onto ``path`` only if the block succeeds."""
    path = Path(path)
    if not path.parent.exists():
        raise FileNotFoundError(f"output folder {str(path.parent)!r} does not exist")
    if not path.parent.is_dir():
        raise NotADirectoryError(f"output folder {str(path.parent)!r} is not a folder")
    try:
        fd, tmp = tempfile.mkstemp(dir=path.parent, prefix=f".{path.name}.", suffix=".part")
    except OSError as exc:
        raise PermissionError(f"output folder {str(path.parent)!r} cannot be written: {exc.strerror}") from exc
    os.close(fd)
    try:
        yield Path(tmp)
        os.replace(tmp, path)
    except BaseException:
        with contextlib.suppress(FileNotFoundError):
            os.unlink(tmp)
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


_VTK_TYPES = {np.dtype("float64"): "Float64", np.dtype("float32"): "Float32", np.dtype("int64"): "Int64",
              np.dtype("int32"): "Int32", np.dtype("uint8"): "UInt8"}


def _data_array(a, name=None) -> str:
    a = np.ascontiguousarray(a)
    if a.dtype == bool:
        a = a.astype(np.uint8)
    if a.dtype not in _VTK_TYPES:
        a = a.astype(np.float64)
    ncomp = 1 if a.ndim == 1 else a.shape[1]
    raw = a.tobytes()
    payload = base64.b64encode(np.uint64(len(raw)).tobytes() + raw).decode("ascii")
    nm = f' Name="{name}"' if name else ""
    return (f'<DataArray type="{_VTK_TYPES[a.dtype]}"{nm} NumberOfComponents="{ncomp}" format="binary">'
            f"{payload}</DataArray>\n")


def write_vtp(path, points, *, lines=None, point_data=None, cell_data=None) -> None:
    """Write VTK XML PolyData: points as vertices (``lines is None``) or the given ``(m, 2)`` lines."""
    points = np.asarray(points, dtype=float)
    n = len(points)
    if lines is None:
        kind, conn, ncell = "Verts", np.arange(n, dtype=np.int64), n
        offsets = np.arange(1, n + 1, dtype=np.int64)
    else:
        lines = np.asarray(lines, dtype=np.int64).reshape(-1, 2)
        kind, conn, ncell = "Lines", lines.reshape(-1), len(lines)
        offsets = 2 * np.arange(1, ncell + 1, dtype=np.int64)
    counts = {"Verts": 0, "Lines": 0}
    counts[kind] = ncell
    parts = ['<?xml version="1.0"?>\n<VTKFile type="PolyData" version="1.0" byte_order="LittleEndian" '
             'header_type="UInt64">\n<PolyData>\n'
             f'<Piece NumberOfPoints="{n}" NumberOfVerts="{counts["Verts"]}" NumberOfLines="{counts["Lines"]}" '
             'NumberOfStrips="0" NumberOfPolys="0">\n']
    for tag, data, size in (("PointData", point_data, n), ("CellData", cell_data, ncell)):
        parts.append(f"<{tag}>\n")
        for name, arr in (data or {}).items():
            arr = np.asarray(arr)
            if len(arr) != size:
                raise ValueError(f"{tag} array {name!r} has length {len(arr)}, expected {size}")
            parts.append(_data_array(arr, name))
        parts.append(f"</{tag}>\n")
    parts.append("<Points>\n" + _data_array(points) + "</Points>\n")
    parts.append(f"<{kind}>\n" + _data_array(conn, "connectivity") + _data_array(offsets, "offsets")
                 + f"</{kind}>\n")
    parts.append("</Piece>\n</PolyData>\n</VTKFile>\n")
    atomic_write_text(path, "".join(parts))
