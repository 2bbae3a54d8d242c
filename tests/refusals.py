"""What the refusal tests share: a refusal is one of our exceptions, raised from a frame of this repository,
and a failed run leaves no results or temporary file."""

import contextlib
import io
import re
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parent.parent
OURS = (ValueError, TypeError, KeyError, FileNotFoundError, PermissionError, NotADirectoryError)


def raises_ours(fn, match):
    """Call ``fn``; assert it raises one of OURS, from a frame of this repository, matching ``match``."""
    with pytest.raises(OURS) as info:
        fn()
    frame = str(info.traceback[-1].path)
    assert frame.startswith(str(ROOT)) and "/.venv/" not in frame, f"raised from {frame}: {info.value!r}"
    msg = str(info.value.args[0]) if isinstance(info.value, KeyError) else str(info.value)
    assert re.search(match, msg), f"{msg!r} does not match {match!r}"
    return info.value


def no_outputs(folder: Path):
    """A failed run left no results file and no temporary file behind."""
    if not folder.exists():
        return
    names = [q.name for q in folder.rglob("*")]
    assert "results.csv" not in names, names
    assert not [n for n in names if n.endswith((".part", ".tmp")) or ".part." in n], names


def run_cli(main, argv):
    """``main(argv)``: (exit code, stderr); argparse's own refusals exit with 2 too."""
    err = io.StringIO()
    with contextlib.redirect_stderr(err), contextlib.redirect_stdout(io.StringIO()):
        try:
            rc = main(argv)
        except SystemExit as exc:
            rc = exc.code
    return rc, err.getvalue()
