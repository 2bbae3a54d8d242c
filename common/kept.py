"""Results a sweep keeps on disk for its other points: what two points would compute alike is computed once.

While the runner computes a sweep it names a folder (``<out>/cache/kept``) in the environment variable
:data:`ENV`, for its own process and the local workers it starts.  A stage that more than one point needs
(a packing: :mod:`dem.packing.cache`; the torsion case's mechanics, the same for both conductance models) keeps
its result in a sub-folder of it (:func:`folder`), under a key made of everything the result depends on, the
code that computes it included (:func:`code_hash`); a later point asking for the same key reads it back.
Without the variable nothing is read or written.  Files are written atomically (:mod:`common.files`): a reader
sees a whole file or none; an unreadable one is computed again.
"""

from __future__ import annotations

import functools
import hashlib
import json
import os
from importlib import metadata
from pathlib import Path

from .files import atomic_path

#: the environment variable naming the folder of a sweep's kept results (set by the sweep runner)
ENV = "DEMFEM_KEPT"
ROOT = Path(__file__).resolve().parents[1]


def folder(kind: str) -> Path | None:
    """The folder results of ``kind`` (``"packings"``, ``"torsion"``...) are kept in, or None (no sweep asked
    for one)."""
    value = os.environ.get(ENV, "")
    return Path(value) / kind if value else None


@functools.cache
def code_hash(*parts: str) -> str:
    """The sources of the project's packages or modules ``parts`` (paths from the repository's root:
    ``"dem"``, ``"cases/torsion.py"``) and the numpy and numba versions, hashed (hex): a kept result computed
    by other code is not read back."""
    versions = "; ".join(f"{name} {metadata.version(name)}" for name in ("numpy", "numba"))
    h = hashlib.sha256(versions.encode())
    for part in parts:
        base = ROOT / part
        for path in sorted(base.rglob("*.py")) if base.is_dir() else [base]:
            h.update(str(path.relative_to(ROOT)).encode())
            h.update(path.read_bytes())
    return h.hexdigest()


def read(where: Path, name: str) -> tuple[dict, dict] | None:
    """The arrays and the JSON meta kept under ``name`` in ``where``, or None (none, or unreadable)."""
    import numpy as np

    try:
        with np.load(where / f"{name}.npz", allow_pickle=False) as z:
            arrays = {k: z[k] for k in z.files if k != "meta_json"}
            meta = json.loads(str(z["meta_json"]))
    except (OSError, ValueError, KeyError, EOFError):
        return None
    return arrays, meta


def write(where: Path, name: str, arrays: dict, meta: dict) -> None:
    """Keep ``arrays`` (numpy arrays by name) and ``meta`` (JSON) under ``name`` in ``where``, atomically; a
    failure to write is not an error (the result is computed again when asked for)."""
    import numpy as np

    try:
        where.mkdir(parents=True, exist_ok=True)
        with atomic_path(where / f"{name}.npz") as tmp, open(tmp, "wb") as fh:
            np.savez(fh, **arrays, meta_json=np.array(json.dumps(meta)))
    except OSError:
        pass
