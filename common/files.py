"""Atomic file writes, shared by every layer that writes a file (the engines' domains and fields, the
workbench's results, reports and caches, the benchmarks' tables).

Every file is written to a temporary name in the same folder and renamed into place, so an interrupted run
leaves either the old file or the new one, never half of one.
"""

from __future__ import annotations

import contextlib
import errno
import os
import tempfile
from pathlib import Path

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
