"""Packings from other codes' files: ``read_packing(path, unit_m) -> Domain``.

Three kinds, told by the file's name (or ``kind``):

- ``text`` (``.txt``, ``.dat``, ``.xyzr``, ``.csv``): one element a line, ``x y z r`` separated by blanks or
  commas; ``#`` starts a comment; a first line of names (``x, y, z, radius``, in any order, other columns
  allowed) picks the columns, else the first four are ``x y z r``;
- ``liggghts`` (``.dump``, ``.liggghts``; any file starting ``ITEM: TIMESTEP``): a LIGGGHTS / LAMMPS dump
  (``dump custom``) with ``ITEM: ATOMS ... x y z radius``; the last snapshot of the file is read, in the order
  of its ``id`` column where it has one;
- ``vtk`` (``.vtp``, ``.vtk``, ``.vtu``): a VTK point cloud with a radius array (``radius``, ``radii``, ``Radius``
  or ``r``), as YADE's VTK recorder, LIGGGHTS' ``dump custom/vtk``, MercuryDPM, ParaView and
  :meth:`dem.Domain.export_vtp` write them, read through VTK (pyvista).

``unit_m`` is the length of the file's unit in metres (``1e-3`` for a file in millimetres): every length is
multiplied by it.  The domain comes without bonds (``.with_contacts()`` bonds it); before a model runs on it,
:func:`dem.build` checks it against the solid (:mod:`dem.fit`).
"""

from __future__ import annotations

import re
from pathlib import Path

import numpy as np

from common.checks import positive

from .domain import Domain

#: file suffixes of each kind
SUFFIXES = {"text": (".txt", ".dat", ".xyzr", ".csv"), "liggghts": (".dump", ".liggghts"),
            "vtk": (".vtp", ".vtk", ".vtu")}
#: names of a radius array, in the order they are looked for
RADIUS_NAMES = ("radius", "radii", "Radius", "r")


def read_packing(path, unit_m: float = 1.0, kind: str | None = None) -> Domain:
    """The packing in the file ``path`` as a :class:`Domain` [m] (module docstring); ``kind``: ``text``,
    ``liggghts`` or ``vtk`` (default: from the file's name and first line)."""
    path = Path(path)
    unit = positive(unit_m, "unit_m (the length of the file's unit)", "m")
    if not path.is_file():
        raise FileNotFoundError(f"packing file {str(path)!r} does not exist")
    kind = kind or _kind(path)
    readers = {"text": _text, "liggghts": _liggghts, "vtk": _vtk}
    if kind not in readers:
        raise ValueError(f"kind must be one of {', '.join(readers)}, got {kind!r}")
    x, r = readers[kind](path)
    if len(x) == 0:
        raise ValueError(f"packing file {str(path)!r} holds no element")
    try:
        return Domain(x * unit, r * unit, meta={"packing_file": str(path), "unit_m": unit})
    except ValueError as exc:
        raise ValueError(f"packing file {str(path)!r}: {exc}") from None


def _kind(path: Path) -> str:
    for kind, suffixes in SUFFIXES.items():
        if path.suffix.lower() in suffixes:
            return kind
    with open(path, errors="replace") as fh:
        if fh.readline().startswith("ITEM:"):
            return "liggghts"
    raise ValueError(f"packing file {str(path)!r}: unknown kind; give kind='text', 'liggghts' or 'vtk' (or a "
                     f"file ending in one of {', '.join(s for v in SUFFIXES.values() for s in v)})")


def _columns(names: list[str], path: Path, where: str) -> list[int]:
    """The columns of x, y, z and the radius among ``names``."""
    low = [n.strip().lower() for n in names]
    out = []
    for want in ("x", "y", "z", "radius"):
        alts = ("radius", "radii", "r") if want == "radius" else (want,)
        hit = next((low.index(a) for a in alts if a in low), None)
        if hit is None:
            raise ValueError(f"packing file {str(path)!r}: {where} has no {want!r} column (columns: "
                             f"{', '.join(names)})")
        out.append(hit)
    return out


def _numbers(rows: list[str], sep, path: Path, first_line: int) -> np.ndarray:
    try:
        a = np.array([[float(v) for v in (line.split(sep) if sep else line.split())] for line in rows])
    except ValueError as exc:
        raise ValueError(f"packing file {str(path)!r}: a line after line {first_line} is not numbers ({exc})") \
            from None
    if a.ndim != 2:
        raise ValueError(f"packing file {str(path)!r}: the lines do not all hold the same number of columns")
    return a


def _text(path: Path):
    lines = [(k + 1, s.split("#", 1)[0].strip()) for k, s in enumerate(path.read_text().splitlines())]
    lines = [(k, s) for k, s in lines if s]
    if not lines:
        return np.zeros((0, 3)), np.zeros(0)
    sep = "," if "," in lines[0][1] else None
    head = lines[0][1].split(sep) if sep else lines[0][1].split()
    if re.search(r"[A-Za-z_]", lines[0][1]) and not _all_numbers(head):
        cols, body, first = _columns(head, path, "its first line"), lines[1:], lines[0][0]
    else:
        cols, body, first = [0, 1, 2, 3], lines, 0
    a = _numbers([s for _, s in body], sep, path, first)
    if a.size and a.shape[1] <= max(cols):
        raise ValueError(f"packing file {str(path)!r}: expected at least {max(cols) + 1} columns (x y z r), got "
                         f"{a.shape[1]}")
    return (a[:, cols[:3]], a[:, cols[3]]) if a.size else (np.zeros((0, 3)), np.zeros(0))


def _all_numbers(words) -> bool:
    try:
        [float(w) for w in words]
    except ValueError:
        return False
    return True


def _liggghts(path: Path):
    lines = path.read_text().splitlines()
    starts = [k for k, s in enumerate(lines) if s.startswith("ITEM: ATOMS")]
    if not starts:
        raise ValueError(f"packing file {str(path)!r}: no 'ITEM: ATOMS' section (a LIGGGHTS dump custom file)")
    k = starts[-1]
    names = lines[k].split()[2:]
    if "x" not in names and "xs" in names:
        raise ValueError(f"packing file {str(path)!r}: the dump holds scaled coordinates (xs ys zs); dump x y z")
    cols = _columns(names, path, "its 'ITEM: ATOMS' line")
    count = None
    for j in range(k - 1, -1, -1):
        if lines[j].startswith("ITEM: NUMBER OF ATOMS"):
            count = int(lines[j + 1])
            break
    body = [s for s in lines[k + 1:k + 1 + count] if s.strip()] if count else \
        [s for s in lines[k + 1:] if s.strip() and not s.startswith("ITEM:")]
    a = _numbers(body, None, path, k + 1)
    if "id" in names:
        a = a[np.argsort(a[:, names.index("id")], kind="stable")]
    return a[:, cols[:3]], a[:, cols[3]]


def _vtk(path: Path):
    import pyvista

    mesh = pyvista.read(path)
    name = next((n for n in RADIUS_NAMES if n in mesh.point_data), None)
    if name is None:
        raise ValueError(f"packing file {str(path)!r}: no radius array among its point data (looked for "
                         f"{', '.join(RADIUS_NAMES)}; it has {', '.join(mesh.point_data) or 'none'})")
    return np.asarray(mesh.points, dtype=float), np.asarray(mesh.point_data[name], dtype=float).ravel()
