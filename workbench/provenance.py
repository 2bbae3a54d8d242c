"""What a result was computed with, recorded and read back in one place.

- Per point: beside each cached point, ``cache/<point>.json`` (:func:`point_record`) records the commit (and
  whether the code had uncommitted changes), a hash of the project's sources, the numerical dependencies'
  versions, the point's compute time [s] and when it finished; ``<out>/points.csv`` (:func:`points_table`)
  lists every point of the last run with these and whether it came from the cache.
- Per run: the lines every report opens with (:func:`run_provenance`: command, commit, date, machine) and the
  summary of its points' records (:func:`points_provenance`).
- Between machines: :func:`environment_fingerprint`, equal on a Dask client and its workers when both run the
  same commit and the same numerical stack.
"""

from __future__ import annotations

import datetime as dt
import functools
import hashlib
import importlib.util
import json
import os
import platform
import subprocess
import sys
from importlib.metadata import PackageNotFoundError, version
from pathlib import Path

import pandas as pd

ROOT = Path(__file__).resolve().parent.parent
#: what must be the same on the client and on every worker for the numbers to be the same
PACKAGES = ("common", "solvers", "materials", "geometry", "dem", "fem_reference", "workbench", "cases")
DEPENDENCIES = ("numpy", "scipy", "pandas", "numba", "pyamg", "scikit-fem", "gmsh")
#: the columns of ``points.csv``
POINT_COLUMNS = ["point", "model", "n_target", "seed", "h_m", "from_cache", "compute_s", "commit",
                 "uncommitted_changes", "sources", "dependencies", "finished_utc"]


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
    """The commit as a report states it: ``abc1234``, or ``abc1234 (with uncommitted changes)``."""
    head, dirty = commit()
    return head + (" (with uncommitted changes)" if dirty else "")


@functools.lru_cache(maxsize=1)
def environment_fingerprint() -> dict:
    """A hash of the project's sources (every package of :data:`PACKAGES`) and the versions of the numerical
    dependencies (:data:`DEPENDENCIES`): equal on the client and a worker when both run the same commit and
    the same stack."""
    h = hashlib.sha256()
    for pkg in PACKAGES:
        spec = importlib.util.find_spec(pkg)
        for root in (spec.submodule_search_locations or ()) if spec else ():
            for f in sorted(Path(root).rglob("*.py")):
                h.update(f"{pkg}/{f.relative_to(root).as_posix()}\0".encode())
                h.update(f.read_bytes())
    fp = {"project sources": h.hexdigest()[:16]}
    for dist in DEPENDENCIES:
        try:
            fp[dist] = version(dist)
        except PackageNotFoundError:
            fp[dist] = "not installed"
    return fp


def point_record(point, compute_s: float) -> dict:
    """The provenance of a point just computed (``cache/<point>.json``); ``point`` a
    :class:`workbench.point.Point`, ``compute_s`` its compute time [s]."""
    head, dirty = commit()
    fp = environment_fingerprint()
    return {"point": point.key, "model": point.model, "n_target": point.n, "seed": point.seed, "h_m": point.h,
            "compute_s": round(float(compute_s), 3), "commit": head, "uncommitted_changes": dirty,
            "sources": fp["project sources"], "dependencies": {k: v for k, v in fp.items() if k != "project sources"},
            "finished_utc": dt.datetime.now(dt.timezone.utc).strftime("%Y-%m-%dT%H:%M:%SZ")}


def points_table(points, cache: Path, computed: set) -> pd.DataFrame:
    """``points.csv``: one row per point of the run, its record (empty where a cached point predates them)
    and whether it came from the cache (its key not in ``computed``)."""
    rows = []
    for p in points:
        try:
            rec = json.loads((cache / f"{p.key}.json").read_text())
        except (OSError, ValueError):
            rec = {"point": p.key, "model": p.model, "n_target": p.n, "seed": p.seed, "h_m": p.h}
        deps = rec.pop("dependencies", None)
        rec["dependencies"] = "; ".join(f"{k} {v}" for k, v in deps.items()) if isinstance(deps, dict) else ""
        rec["from_cache"] = p.key not in computed
        rows.append(rec)
    df = pd.DataFrame(rows)
    for c in POINT_COLUMNS:
        if c not in df:
            df[c] = None
    return df[POINT_COLUMNS]


def read_points(outdir) -> pd.DataFrame | None:
    """``<outdir>/points.csv`` (:func:`points_table`, as the runner wrote it), None where there is none."""
    path = Path(outdir) / "points.csv"
    return pd.read_csv(path, dtype={"commit": str, "sources": str}) if path.is_file() else None


def run_provenance(command: str | None = None) -> str:
    """Markdown lines: the command (default: this process's, as ``python -m cases ...``), the commit, the date
    and the machine a report was made with."""
    commit = commit_text()
    cpu = platform.processor() or platform.machine()
    try:
        with open("/proc/cpuinfo") as fh:
            cpu = next((ln.split(":", 1)[1].strip() for ln in fh if ln.startswith("model name")), cpu)
    except OSError:
        pass
    command = command or "python -m cases " + " ".join(sys.argv[1:])
    date = dt.datetime.now(dt.timezone.utc).strftime("%Y-%m-%d %H:%M UTC")
    return (f"- command: `{command}`\n- commit: {commit}\n- date: {date}\n"
            f"- machine: {cpu}, {os.cpu_count()} cores, Python {platform.python_version()}\n")


def points_provenance(points: pd.DataFrame | None) -> str:
    """Markdown lines: how many points, how many from the cache, their compute time and what they were
    computed with (commits and dependency versions, from each point's own record)."""
    if points is None or points.empty:
        return ""
    n, cached = len(points), int(points.from_cache.sum())
    known = points[points.commit.notna()]
    t_all, t_run = known.compute_s.sum(), known[~known.from_cache].compute_s.sum()
    lines = [f"- points: {n}, {n - cached} computed by this run and {cached} from the cache; compute time "
             f"{duration(t_all)} in all, {duration(t_run)} of it in this run"]
    if len(known) < n:
        lines[-1] += f" ({n - len(known)} cached points predate the per-point records: not counted)"
    if len(known):
        dirty = known.uncommitted_changes.astype(str).str.lower() == "true"
        commits = ", ".join(f"{c} ({k} point{'s' if k > 1 else ''}"
                            f"{', with uncommitted changes' if dirty[known.commit == c].any() else ''})"
                            for c, k in known.commit.value_counts().items())
        deps = known.dependencies.dropna().unique()
        lines += [f"- points computed at commit {commits}",
                  f"- dependencies: {deps[0]}" if len(deps) == 1 else
                  f"- dependencies: {len(deps)} different sets (see `points.csv`)"]
    return "\n".join(lines) + "\n"


def duration(seconds: float) -> str:
    """A time [s] as a report writes it: seconds below two minutes, minutes above."""
    return f"{seconds:.1f} s" if seconds < 120 else f"{seconds / 60:.1f} min"
