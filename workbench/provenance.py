"""What a result was computed with: the commit of the code, whether it had uncommitted changes, the
numerical dependencies' versions.  Shared by the runner (per point) and the reports (per run)."""

from __future__ import annotations

import functools
import subprocess
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent


@functools.lru_cache(maxsize=1)
def commit() -> tuple[str, bool | None]:
    """``(short commit, uncommitted changes)`` of the checkout this code runs from; ``("unknown", None)``
    outside a git checkout.  Changes under ``reports/`` do not count: the reports being written are not
    the code that writes them."""
    try:
        head = subprocess.run(["git", "rev-parse", "--short", "HEAD"], cwd=ROOT, capture_output=True, text=True,
                              check=True, timeout=30).stdout.strip()
        dirty = subprocess.run(["git", "status", "--porcelain", "--untracked-files=no", "--", ".", ":!reports"],
                               cwd=ROOT, capture_output=True, text=True, check=True, timeout=30).stdout.strip()
    except (OSError, subprocess.SubprocessError):
        return "unknown", None
    return head or "unknown", bool(dirty)


def commit_text() -> str:
    head, dirty = commit()
    return head + (" (with uncommitted changes)" if dirty else "")
