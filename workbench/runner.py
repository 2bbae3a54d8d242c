"""The sweep runner: (model x N x seed) points of a case, in parallel, into tidy results.

A sweep is the case's reference points (``references``) and its DEM points, each computed once
(:mod:`workbench.point`) and written at once, atomically, to ``<out>/cache`` with its provenance
(:mod:`workbench.provenance`); a re-run reuses every cached point and computes only the missing ones, so a sweep
killed at any moment resumes where it stopped.  ``<out>/results.csv`` is assembled from the cache at the end
(:mod:`workbench.results`), under the folder's lock (:mod:`workbench.output`).  The points share what they
would compute alike through ``<out>/cache/kept`` (:mod:`common.kept`): two models at the same size and seed
pack once (:mod:`dem.packing.cache`; and the torsion case's mechanics is computed once for both), and each
point's wall time still counts what it read (``force`` clears them too).  Two points of a case at the same size
and seed are not started together while other points can be: the second then reads what the first kept.

Points run here (``jobs=1``), in local worker processes (``jobs``, :mod:`workbench.local_workers`) or on a
Dask cluster (``scheduler``, :mod:`workbench.dask_workers`): the same numbers whichever.  SIGINT, SIGTERM and
SIGHUP stop a run (:mod:`workbench.stopping`): the points running are killed, the finished ones kept.
"""

from __future__ import annotations

import contextlib
import json
import numbers
import os
import shutil
from concurrent.futures import ThreadPoolExecutor
from dataclasses import dataclass
from pathlib import Path

import pandas as pd

from common.files import atomic_path, atomic_write_text
from common.kept import ENV

from .dask_workers import SCHEDULER_TIMEOUT_S, run_on_scheduler
from .kinds import is_fem
from .loader import load_case
from .local_workers import run_in_pool, worker_payload
from .output import locked, remove_stale_temporaries, write_csv
from .point import Point, compute
from .provenance import point_record, points_table, read_points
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
    if not (isinstance(jobs, int) and jobs >= 1):
        raise ValueError(f"jobs must be a positive integer, got {jobs!r}")
    sweep = _planned(spec, sizes, seeds, models, out)
    with locked(sweep.out):
        sweep.start(force)
        workers = _Workers(jobs, scheduler, SCHEDULER_TIMEOUT_S if scheduler_timeout is None else scheduler_timeout)
        early = ThreadPoolExecutor(max_workers=1, thread_name_prefix="assemble")
        try:  # (points computed here, jobs 1: nothing to do beside them)
            ahead = _Early(early, sweep.case, sweep.out, sweep.todo) if jobs > 1 or scheduler else None
            computed = _compute_points(sweep.case, sweep.spec, sweep.points, sweep.todo, sweep.out, workers,
                                       progress, ahead)
        except BaseException:
            early.shutdown(wait=True, cancel_futures=True)
            raise
        early.shutdown(wait=True)
        return sweep.finish(computed)


class _Early:
    """Each DEM point's share of its case's assembly (:meth:`workbench.case.Case.assemble_point`: a scene's
    field comparison) started in a thread of the runner as the point is stored, once every reference point of
    the sweep is (the points stored before wait for that), so that little is left for the end of the sweep
    while the workers are idle."""

    def __init__(self, executor, case, out: Path, todo):
        self.executor, self.case, self.out = executor, case, out
        self.references_left = sum(1 for p in todo if p.h)
        self.waiting: list = []

    def stored(self, p: Point) -> None:
        if p.h:
            self.references_left -= 1
            if not self.references_left:
                for q in self.waiting:
                    self._start(q)
                self.waiting = []
        elif self.references_left:
            self.waiting.append(p)
        else:
            self._start(p)

    def _start(self, p: Point) -> None:
        self.executor.submit(_assemble_point, self.case, self.out, p.key)


def _assemble_point(case, out: Path, key: str) -> None:
    with contextlib.suppress(Exception):  # only an early start: the case's assemble does what this could not
        case.assemble_point(out, key)


@dataclass
class _Sweep:
    """One case's sweep: its points, those to compute, its output folder."""

    case: object
    spec: str
    points: list
    out: Path
    todo: list | None = None

    def start(self, force: bool) -> None:
        """Under the folder's lock: the stale temporaries gone, the points to compute found."""
        remove_stale_temporaries(self.out)
        if force:
            shutil.rmtree(self.out / "cache" / KEPT, ignore_errors=True)
        self.todo = [p for p in self.points if force or not _cached(self.case, p, self.out / "cache")]

    def finish(self, computed: set) -> pd.DataFrame:
        df = assemble(self.case, self.points, self.out)
        write_csv(self.out / "points.csv", points_table(self.points, self.out / "cache", computed))
        write_csv(self.out / "results.csv", df)
        return df


def _planned(spec, sizes=None, seeds=None, models=None, out=None, root=None) -> _Sweep:
    """The sweep of ``spec`` (arguments as :func:`run_sweep`'s), into ``out`` or ``root / <case name>`` (default
    :data:`REPORTS`)."""
    case = load_case(spec)
    spec = str(spec) if isinstance(spec, (str, Path)) else ""
    sizes = _integers(case.sizes if sizes is None else sizes, "sizes", 1)
    seeds = _integers(case.seeds if seeds is None else seeds, "seeds", 0)
    models = tuple(case.models if models is None else models)
    _check_models(models, case.own_models)
    out = _output_folder(Path(out) if out else Path(root or REPORTS) / case.name)
    points = [Point(spec, m, 0, 0, float(h)) for m, h in case.references]
    points += [Point(spec, m, n, s) for m in models for n in sizes for s in seeds]
    return _Sweep(case, spec, points, out)


def run_sweeps(specs, jobs: int = 1, progress: bool = True, force: bool = False, root=None) -> list[pd.DataFrame]:
    """Several cases' own sweeps (each into ``root / <name>``, default :data:`REPORTS`) run as one (``make
    report``): every point to compute, of every case, in one pool of ``jobs`` local processes, the longest first
    (by its compute time in the case's last ``points.csv``; one not timed there first of all), so that no worker
    waits at the end of a case for another's last point and the workers start once; what the points keep in one
    folder for all (``root / cache / kept``: cases of the same solid share their packings too).  A case whose
    points are all done is assembled (its results, its field comparisons) in a thread here while the workers
    compute the others' points.  The same files as :func:`run_sweep` case by case (``jobs`` 1: that), whose
    results it returns in the order of ``specs``."""
    if not (isinstance(jobs, int) and jobs >= 1):
        raise ValueError(f"jobs must be a positive integer, got {jobs!r}")
    root = Path(root) if root is not None else REPORTS
    sweeps = [_planned(spec, root=root) for spec in specs]
    if len({s.out for s in sweeps}) < len(sweeps):
        raise ValueError("run_sweeps: two of the cases have the same name (one output folder)")
    if jobs == 1:
        return [run_sweep(s.case if not s.spec else s.spec, out=s.out, progress=progress, force=force)
                for s in sweeps]
    kept = root / "cache" / KEPT
    with contextlib.ExitStack() as held:
        for s in sweeps:
            held.enter_context(locked(s.out))
            s.start(force)
        remove_stale_temporaries(root)  # (its cache/kept: every case that writes there is locked now)
        if force:
            shutil.rmtree(kept, ignore_errors=True)
        # by the point object (two cases' points may be equal: the same model and mesh of two scenes)
        owner = {id(p): s for s in sweeps for p in s.todo}
        expected = _expected_s(sweeps)
        longest = max(expected.values(), default=0.0)
        todo = sorted((p for s in sweeps for p in s.todo),
                      key=lambda p: expected.get((owner[id(p)].case.name, p.key), 2 * longest + 1), reverse=True)
        computed: dict = {id(s): set() for s in sweeps}
        left = {id(s): len(s.todo) for s in sweeps}
        finishing = held.enter_context(ThreadPoolExecutor(max_workers=1, thread_name_prefix="finish"))
        finished = {id(s): finishing.submit(s.finish, computed[id(s)]) for s in sweeps if not s.todo}
        bar = None
        if progress and todo:
            from tqdm import tqdm

            cached = sum(len(s.points) - len(s.todo) for s in sweeps)
            bar = tqdm(total=len(todo), desc=f"{len(sweeps)} cases: {cached} points cached", unit="point")

        ahead = {id(s): _Early(finishing, s.case, s.out, s.todo) for s in sweeps}  # (before each finish: FIFO)

        def store(p, rows, compute_s):
            s = owner[id(p)]
            _store(s.case, s.out, p, rows, compute_s)
            computed[id(s)].add(p.key)
            ahead[id(s)].stored(p)
            left[id(s)] -= 1
            if not left[id(s)]:  # the case's last point: assembled while the workers go on
                finished[id(s)] = finishing.submit(s.finish, computed[id(s)])
            if bar:
                bar.update()

        payloads = {id(s): worker_payload(s.spec, s.case) for s in sweeps}
        with stop_on_signals(), _kept(kept, True):
            if todo:
                run_in_pool(jobs, todo, lambda p: _artifacts_for(owner[id(p)].case, p, owner[id(p)].out / "fields"),
                            lambda p: payloads[id(owner[id(p)])], store)
        if bar:
            bar.close()
        return [finished[id(s)].result() for s in sweeps]


#: the folder, in ``<out>/cache``, of what a sweep's points share (:mod:`common.kept`)
KEPT = "kept"


def _expected_s(sweeps) -> dict:
    """``{(case name, point key): seconds}``: each point's compute time in its case's last ``points.csv``."""
    known = {}
    for s in sweeps:
        table = read_points(s.out)
        if table is not None:
            for key, t in zip(table.point, table.compute_s, strict=True):
                if pd.notna(t):
                    known[(s.case.name, str(key))] = float(t)
    return known


def run_scene(scene, sizes=None, seeds=None, models=None, out=None, jobs: int = 1, progress: bool = True,
              force: bool = False) -> pd.DataFrame:
    """Run (or resume) the sweep of ``scene`` (a :class:`workbench.scene.Scene`, or any case object) and write
    its ``report.md`` beside ``results.csv``, as ``demfem run`` does; return the results.  Arguments as
    :func:`run_sweep`'s; ``out`` defaults to ``REPORTS / <scene name>``."""
    df = run_sweep(scene, sizes, seeds, models, out, jobs, progress=progress, force=force)
    write_case_report(scene, df, Path(out) if out else REPORTS / scene.name, jobs=jobs)
    return df


def _compute_points(case, spec: str, points, todo, out: Path, workers: _Workers, progress: bool,
                    ahead: _Early | None = None) -> set:
    """Compute ``todo`` (of the sweep's ``points``) into ``<out>/cache``, each with its record (and handed to
    ``ahead`` as it is stored); returns the keys of the points computed."""
    bar = None
    if progress and todo:
        from tqdm import tqdm

        bar = tqdm(total=len(todo), desc=f"{case.name}: {len(points) - len(todo)} cached", unit="point")
    computed = set()

    def store(p, rows, compute_s):
        _store(case, out, p, rows, compute_s)
        computed.add(p.key)
        if ahead is not None:
            ahead.stored(p)
        if bar:
            bar.update()

    def artifacts_for(p):
        return _artifacts_for(case, p, out / "fields")

    with stop_on_signals(), _kept(out / "cache" / KEPT, workers.scheduler is None):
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


@contextlib.contextmanager
def _kept(folder: Path, here: bool):
    """Within: this process and the local workers it starts keep what their points share in ``folder`` and
    reuse it (:mod:`common.kept`: the sweep's models share a size's and seed's packing); ``here`` False (a Dask
    cluster's workers, on other machines): nothing set."""

    old = os.environ.get(ENV)
    if here:
        os.environ[ENV] = str(folder)
    try:
        yield
    finally:
        if here:
            if old is None:
                os.environ.pop(ENV, None)
            else:
                os.environ[ENV] = old


def _store(case, out: Path, p: Point, rows, compute_s: float) -> None:
    """A computed point into ``<out>/cache``: the record first, so that a cached point (its .csv) has its
    provenance."""
    record = point_record(p, compute_s)
    inputs = "" if p.h else case.point_inputs(p.model, p.n, p.seed)
    if inputs:
        record["inputs"] = inputs
    atomic_write_text(out / "cache" / f"{p.key}.json", json.dumps(record, indent=1))
    write_csv(out / "cache" / f"{p.key}.csv", rows)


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
