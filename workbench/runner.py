"""The sweep runner: (model x N x seed) points of a case, in parallel, into tidy results.

A sweep is the case's reference points (``references``) and its DEM points, each computed once
(:mod:`workbench.point`) and written at once, atomically, to ``<out>/cache`` with its provenance
(:mod:`workbench.provenance`); a re-run reuses every cached point and computes only the missing ones, so a sweep
killed at any moment resumes where it stopped.  ``<out>/results.csv`` is assembled from the cache at the end
(:mod:`workbench.results`), under the folder's lock (:mod:`workbench.output`).

Points run here (``jobs=1``), in local worker processes (``jobs``, :mod:`workbench.local_workers`) or on a
Dask cluster (``scheduler``, :mod:`workbench.dask_workers`): the same numbers whichever.  SIGINT, SIGTERM and
SIGHUP stop a run (:mod:`workbench.stopping`): the points running are killed, the finished ones kept.
"""

from __future__ import annotations

import json
import numbers
import os
from dataclasses import dataclass
from pathlib import Path

import pandas as pd

from common.files import atomic_path, atomic_write_text

from .dask_workers import SCHEDULER_TIMEOUT_S, run_on_scheduler
from .kinds import is_fem
from .loader import load_case
from .local_workers import run_in_pool, worker_payload
from .output import locked, remove_stale_temporaries, write_csv
from .point import Point, compute
from .provenance import point_record, points_table
from .report import write_case_report
from .results import assemble
from .stopping import stop_on_signals

#: where a case's results go by default: ``REPORTS / <case name>``
REPORTS = Path(__file__).resolve().parent.parent / "reports"


@dataclass(frozen=True)
class _Workers:
    """Where a sweep's points run: here (``jobs`` 1), in ``jobs`` local processes, or on the Dask scheduler
    at ``scheduler`` (reached within ``timeout_s`` [s])."""

    jobs: int = 1
    scheduler: str | None = None
    timeout_s: float = SCHEDULER_TIMEOUT_S


def run_sweep(spec, sizes=None, seeds=None, models=None, out=None, jobs: int = 1, progress: bool = True,
              force: bool = False, scheduler: str | None = None, scheduler_timeout: float | None = None
              ) -> pd.DataFrame:
    """Run (or resume) a case's sweep; write ``results.csv`` and return it as a DataFrame.

    ``spec``: what :func:`workbench.loader.load_case` takes (a name, a ``.toml`` or ``.py`` file, or a case
    object).  ``sizes``, ``seeds``, ``models``: the sweep (default: the case's own).  ``out``: the output
    folder (default ``REPORTS / <case name>``).  ``force``: recompute cached points.  ``scheduler``: the
    address of a running Dask scheduler (``tcp://HOST:8786``); the points run on its workers (``jobs`` is then
    ignored; ``scheduler_timeout`` [s] to reach it, default
    :data:`workbench.dask_workers.SCHEDULER_TIMEOUT_S`) and the client writes the cache and results as here.
    Same numbers."""
    case = load_case(spec)
    spec = str(spec) if isinstance(spec, (str, Path)) else ""
    sizes = _integers(case.sizes if sizes is None else sizes, "sizes", 1)
    seeds = _integers(case.seeds if seeds is None else seeds, "seeds", 0)
    models = tuple(case.models if models is None else models)
    _check_models(models, case.own_models)
    if not (isinstance(jobs, int) and jobs >= 1):
        raise ValueError(f"jobs must be a positive integer, got {jobs!r}")
    out = _output_folder(Path(out) if out else REPORTS / case.name)
    points = [Point(spec, m, 0, 0, float(h)) for m, h in case.references]
    points += [Point(spec, m, n, s) for m in models for n in sizes for s in seeds]
    with locked(out):
        remove_stale_temporaries(out)
        todo = [p for p in points if force or not _cached(case, p, out / "cache")]
        workers = _Workers(jobs, scheduler, SCHEDULER_TIMEOUT_S if scheduler_timeout is None else scheduler_timeout)
        computed = _compute_points(case, spec, points, todo, out, workers, progress)
        df = assemble(case, points, out)
        write_csv(out / "points.csv", points_table(points, out / "cache", computed))
        write_csv(out / "results.csv", df)
    return df


def run_scene(scene, sizes=None, seeds=None, models=None, out=None, jobs: int = 1, progress: bool = True,
              force: bool = False) -> pd.DataFrame:
    """Run (or resume) the sweep of ``scene`` (a :class:`workbench.scene.Scene`, or any case object) and write
    its ``report.md`` beside ``results.csv``, as ``demfem run`` does; return the results.  Arguments as
    :func:`run_sweep`'s; ``out`` defaults to ``REPORTS / <scene name>``."""
    df = run_sweep(scene, sizes, seeds, models, out, jobs, progress=progress, force=force)
    write_case_report(scene, df, Path(out) if out else REPORTS / scene.name, jobs=jobs)
    return df


def _compute_points(case, spec: str, points, todo, out: Path, workers: _Workers, progress: bool) -> set:
    """Compute ``todo`` (of the sweep's ``points``) into ``<out>/cache``, each with its record; returns the keys
    of the points computed."""
    bar = None
    if progress and todo:
        from tqdm import tqdm

        bar = tqdm(total=len(todo), desc=f"{case.name}: {len(points) - len(todo)} cached", unit="point")
    computed = set()

    def store(p, rows, compute_s):  # the record first: a cached point (its .csv) has its provenance
        record = point_record(p, compute_s)
        inputs = "" if p.h else case.point_inputs(p.model, p.n, p.seed)
        if inputs:
            record["inputs"] = inputs
        atomic_write_text(out / "cache" / f"{p.key}.json", json.dumps(record, indent=1))
        write_csv(out / "cache" / f"{p.key}.csv", rows)
        computed.add(p.key)
        if bar:
            bar.update()

    def artifacts_for(p):
        return _artifacts_for(case, p, out / "fields")

    with stop_on_signals():
        if workers.scheduler is not None and todo:
            def done(p, rows, files, compute_s):
                for rel, data in files.items():  # the fields first: a cached point has its fields
                    (out / "fields" / rel).parent.mkdir(parents=True, exist_ok=True)
                    with atomic_path(out / "fields" / rel) as tmp:
                        tmp.write_bytes(data)
                store(p, rows, compute_s)

            run_on_scheduler(workers.scheduler, workers.timeout_s, spec or case, case, todo,
                             lambda p: artifacts_for(p) is not None, done)
        elif workers.jobs == 1 or len(todo) <= 1:
            for p in todo:
                store(p, *compute(p, artifacts_for(p), case))
        elif todo:
            run_in_pool(workers.jobs, todo, artifacts_for, worker_payload(spec, case), store)
    if bar:
        bar.close()
    return computed


def _artifacts_for(case, p: Point, fields: Path) -> str | None:
    """The folder the field files of point ``p`` go to (``fields``), or None where it writes none."""
    if case.every_point_fields:  # a scene: every point's arrays feed its field comparison
        return str(fields)
    if p.n == 0:  # a reference point: the one whose field the report draws
        ref = case.field_reference
        return str(fields) if ref is not None and (p.model, p.h) == tuple(ref) else None
    field = case.field_point
    return str(fields) if field and (p.model, p.n, p.seed) == tuple(field) else None


def _output_folder(out: Path) -> Path:
    """``out`` with its ``cache/`` and ``fields/`` made; a clear error where it cannot be written."""
    try:
        (out / "cache").mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        raise OSError(f"cannot create the output folder {str(out)!r}: {exc}") from exc
    if not os.access(out, os.W_OK):
        raise PermissionError(f"output folder {str(out)!r} is not writable")
    (out / "fields").mkdir(exist_ok=True)
    return out


def _integers(values, name: str, low: int) -> tuple:
    """``values`` as a tuple of Python ints >= ``low`` (numpy integers accepted), or a clear error."""
    out = []
    for v in values:
        if isinstance(v, bool) or not isinstance(v, numbers.Integral) or v < low:
            kind = "positive" if low > 0 else "non-negative"
            raise ValueError(f"{name} must be {kind} integers, got {v!r}")
        out.append(int(v))
    if not out:
        raise ValueError(f"{name} must hold at least one value (leave it out for the case's default sweep)")
    return tuple(out)


def _cached(case, p: Point, cache: Path) -> bool:
    """Whether ``p`` is in the cache, computed from the same input files (:meth:`Case.point_inputs`)."""
    if not (cache / f"{p.key}.csv").exists():
        return False
    want = "" if p.h else case.point_inputs(p.model, p.n, p.seed)
    if not want:
        return True
    try:
        return json.loads((cache / f"{p.key}.json").read_text()).get("inputs", "") == want
    except (OSError, ValueError):
        return False


def _check_models(models, own=()) -> None:
    """A sweep's models are DEM models (a built-in name, ``package.module:function`` or an installed entry
    point: :func:`dem.models.resolve`), or models the case computes itself (``own``: another code's results);
    a clear error for a FEM reference or a typo, before any work."""
    if not models:
        raise ValueError("models must hold at least one model (leave it out for the case's default sweep)")
    from dem.models import resolve

    for m in models:
        if m in own:
            continue
        if is_fem(m):
            raise ValueError(f"models: {m!r} is a FEM reference, and a sweep's models are its DEM models; the FEM "
                             "references run from the case's own list (its fem section or references), beside "
                             "every sweep")
        resolve(m)
