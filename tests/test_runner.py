"""Case runner: output contract, resume, parallel determinism, locking, atomic writes, user cases, CLI."""

import json
import os
import subprocess
import sys
from pathlib import Path

import numpy as np
import pandas as pd
import pytest

from workbench import point, runner
from workbench.case import COLUMNS, WARM_N, Case, row
from workbench.cli import main as cli
from workbench.loader import load_case

ROOT = Path(__file__).resolve().parent.parent
USER_CASE = str(ROOT / "examples" / "my_case.py")


def numbers(df):
    """Everything but the timing (the wall times, the stage rows), in a fixed order."""
    df = df[~df.quantity.str.startswith("stage_s@")]
    return df.drop(columns=["wall_s"]).sort_values(["model", "n_target", "seed", "quantity"]).reset_index(drop=True)


def test_contract_resume_and_jobs(tmp_path):
    a = runner.run_sweep("rod", sizes=[300, 400], seeds=[1, 2], models=["dem-paper"], out=tmp_path / "a", jobs=1,
                         progress=False)
    assert list(a.columns[:len(COLUMNS)]) == COLUMNS
    r = a[a.quantity == "resistance_ohm"]
    assert len(r) == 4 and np.all(np.isfinite(r.rel_error)) and np.all(r.wall_s > 0)
    np.testing.assert_allclose(r.rel_error, (r.value - r.reference) / r.reference)
    on_disk = pd.read_csv(tmp_path / "a" / "results.csv")
    assert len(on_disk) == len(a)
    # parallel run: the same numbers
    b = runner.run_sweep("rod", sizes=[300, 400], seeds=[1, 2], models=["dem-paper"], out=tmp_path / "b", jobs=2,
                         progress=False)
    pd.testing.assert_frame_equal(numbers(a), numbers(b))
    # resume: only the missing point is computed again, the others are reused untouched
    cache = tmp_path / "a" / "cache"
    kept = cache / "dem-paper_n300_s1.csv"
    stamp = kept.stat().st_mtime_ns
    (cache / "dem-paper_n400_s2.csv").unlink()
    c = runner.run_sweep("rod", sizes=[300, 400], seeds=[1, 2], models=["dem-paper"], out=tmp_path / "a", jobs=1,
                         progress=False)
    assert kept.stat().st_mtime_ns == stamp
    pd.testing.assert_frame_equal(numbers(a), numbers(c))
    assert not list((tmp_path / "a").rglob("*.part"))


def test_a_run_removes_what_a_killed_write_left(tmp_path):
    """A SIGKILL during an atomic write leaves its temporary file: the next run into the folder removes those
    (it holds the folder's lock, so nothing of ours is writing them), and keeps everything else."""
    out = tmp_path / "a"
    for sub in ("cache", "fields"):
        (out / sub).mkdir(parents=True)
    stale = [out / "cache" / ".dem-paper_n300_s1.csv.k2j4.part", out / "fields" / ".rod_n300.vtp.x9.part.vtp",
             out / ".results.csv.77.part"]
    for f in stale:
        f.write_text("half a file")
    (out / "fields" / "mine.txt").write_text("a user's note")
    runner.run_sweep("rod", sizes=[300], seeds=[1], models=["dem-paper"], out=out, jobs=1, progress=False)
    assert not any(f.exists() for f in stale) and not list(out.rglob(".*.part*"))
    assert (out / "fields" / "mine.txt").read_text() == "a user's note"
    assert (out / "cache" / "dem-paper_n300_s1.csv").is_file() and (out / "results.csv").is_file()


def test_second_run_into_same_folder_is_refused(tmp_path):
    import fcntl

    (tmp_path / "cache").mkdir()
    with open(tmp_path / ".lock", "w") as fh:
        fcntl.flock(fh, fcntl.LOCK_EX | fcntl.LOCK_NB)
        with pytest.raises(RuntimeError, match="another run is writing"):
            runner.run_sweep("rod", sizes=[300], seeds=[1], out=tmp_path, progress=False)


def test_failing_point_leaves_no_results_file(tmp_path):
    case = tmp_path / "bad_case.py"
    case.write_text(
        "from workbench.case import Case, row\n"
        "class Bad(Case):\n"
        "    name = 'bad'; sizes = (10, 20); seeds = (1,)\n"
        "    def run_point(self, model, n, seed, artifacts=None):\n"
        "        if n == 20:\n"
        "            raise RuntimeError('boom')\n"
        "        return [row('x_m', 1.0, 1.0, n_elements=n)]\n"
        "CASE = Bad()\n")
    with pytest.raises(RuntimeError, match="boom"):
        runner.run_sweep(str(case), out=tmp_path / "out", progress=False)
    assert not (tmp_path / "out" / "results.csv").exists()
    assert (tmp_path / "out" / "cache" / "dem-paper_n10_s1.csv").exists()  # finished point kept
    assert not list((tmp_path / "out").rglob("*.part"))


def test_user_case_through_runner_and_report(tmp_path):
    assert cli(["run", USER_CASE, "--sizes", "300", "--seeds", "1", "--out", str(tmp_path), "--quiet"]) == 0
    df = pd.read_csv(tmp_path / "results.csv")
    r = df[df.quantity == "resistance_ohm"].iloc[0]
    assert r.case == "square-bar" and 0 < r.rel_error < 0.2
    text = (tmp_path / "report.md").read_text()
    assert "Square bar" in text and "commit:" in text and (tmp_path / "convergence_resistance_ohm.png").exists()


@pytest.mark.parametrize("args, match", [
    (["run", "no-such-case"], "unknown case"),
    (["run", "missing.py"], "does not exist"),
    (["run", "rod", "--sizes", "0"], "sizes must be positive"),
    (["run", "rod", "--models", "dem-magic"], "unknown model"),
    (["run", "rod", "--jobs", "0"], "jobs must be a positive"),
    (["run", "rod", "--out", "/proc/forbidden"], "cannot create the output folder"),
])
def test_cli_bad_input(args, match, capsys, tmp_path):
    if "--out" not in args:
        args = args + ["--out", str(tmp_path)]
    assert cli(args) == 2
    assert match in capsys.readouterr().err


def test_cli_help_and_list():
    env = dict(os.environ)
    out = subprocess.run([sys.executable, "-m", "cases", "run", "--help"], capture_output=True, text=True, env=env)
    assert out.returncode == 0 and "--sizes" in out.stdout and "--jobs" in out.stdout
    out = subprocess.run([sys.executable, "-m", "cases", "list"], capture_output=True, text=True, env=env)
    assert out.returncode == 0 and "rod" in out.stdout
    out = subprocess.run([sys.executable, "-m", "cases", "pack", "--help"], capture_output=True, text=True, env=env)
    assert out.returncode == 0 and "--gap" in out.stdout


def test_pack_cli(tmp_path):
    from dem import Domain

    out = tmp_path / "rod.npz"
    assert cli(["pack", "--shape", "rod", "--n", "300", "--seed", "2", "-o", str(out), "--vtp",
                    str(tmp_path / "rod.vtp"), "--quiet"]) == 0
    d = Domain.load(out)
    assert d.n == 300 and d.bonds is not None and d.meta["seed"] == 2
    assert (tmp_path / "rod_quality.json").exists() and (tmp_path / "rod_quality.png").exists()
    assert cli(["pack", "--shape", "sphere", "--n", "10", "-o", str(out)]) == 2
    assert cli(["pack", "--shape", "rod", "--n", "10", "-o", str(tmp_path / "x.txt")]) == 2


def _results(folder, rows):
    (folder / "c").mkdir(parents=True)
    pd.DataFrame(rows).to_csv(folder / "c" / "results.csv", index=False, float_format="%.12g")


def test_compare_tells_the_same_numbers_from_changed_ones(tmp_path, capsys):
    """``python -m cases compare``: wall times and round-off residuals aside, a change in the 10th digit of a
    value is found, and so is a row one side lacks."""
    row = {"case": "c", "model": "dem-paper", "n_target": 100, "n_elements": 100, "seed": 1}
    old = [dict(row, quantity="resistance_ohm", value=1.234567890123e-3, reference=1.2e-3, rel_error=0.0288,
                wall_s=1.0),
           dict(row, quantity="kcl_residual", value=1e-12, reference=float("nan"), rel_error=float("nan"),
                wall_s=float("nan")),
           dict(row, quantity="stage_s@pack", value=0.5, reference=float("nan"), rel_error=float("nan"),
                wall_s=float("nan"))]
    same = [dict(r) for r in old]
    same[0]["wall_s"], same[1]["value"], same[2]["value"] = 9.0, 3e-12, 7.0  # timings and round-off
    changed = [dict(r) for r in old]
    changed[0]["value"] = 1.234567891123e-3  # +8e-10 relative
    _results(tmp_path / "old", old)
    _results(tmp_path / "same", same)
    _results(tmp_path / "changed", changed)
    _results(tmp_path / "fewer", old[:1])
    assert cli(["compare", str(tmp_path / "old"), str(tmp_path / "same")]) == 0
    assert "same numbers" in capsys.readouterr().out
    assert cli(["compare", str(tmp_path / "old"), str(tmp_path / "changed"), "--rtol", "1e-10"]) == 1
    assert "8.1e-10" in capsys.readouterr().out
    assert cli(["compare", str(tmp_path / "old"), str(tmp_path / "changed")]) == 0
    assert cli(["compare", str(tmp_path / "old"), str(tmp_path / "fewer")]) == 1
    # rows only the new side has: refused, or allowed with --allow-new (a change that adds quantities); rows
    # the new side lost stay refused
    assert cli(["compare", str(tmp_path / "fewer"), str(tmp_path / "old")]) == 1
    assert cli(["compare", str(tmp_path / "fewer"), str(tmp_path / "old"), "--allow-new"]) == 0
    assert cli(["compare", str(tmp_path / "old"), str(tmp_path / "fewer"), "--allow-new"]) == 1
    assert cli(["compare", str(tmp_path / "nowhere"), str(tmp_path / "nothing")]) == 2


def test_every_point_records_what_computed_it(tmp_path):
    """Per point: the commit, the dependencies and the compute time it was computed with; a resumed run says
    how many points came from the cache and keeps their own records (not this run's)."""
    from workbench.provenance import commit, points_provenance, read_points

    kw = dict(sizes=[300, 400], seeds=[1], models=["dem-paper"], out=tmp_path / "a", progress=False)
    runner.run_sweep("rod", **kw)
    first = read_points(tmp_path / "a")
    assert len(first) == 2 and not first.from_cache.any() and (first.compute_s > 0).all()
    assert set(first.commit) == {commit()[0]} and first.dependencies.str.contains("numpy ").all()
    assert "2 computed by this run and 0 from the cache" in points_provenance(first)
    (tmp_path / "a" / "cache" / "dem-paper_n400_s1.csv").unlink()
    runner.run_sweep("rod", **kw)
    again = read_points(tmp_path / "a").set_index("point")
    assert again.from_cache.to_dict() == {"dem-paper_n300_s1": True, "dem-paper_n400_s1": False}
    assert again.loc["dem-paper_n300_s1", "finished_utc"] == first.set_index("point").loc["dem-paper_n300_s1",
                                                                                         "finished_utc"]
    text = points_provenance(again.reset_index())
    assert "1 computed by this run and 1 from the cache" in text and f"commit {commit()[0]} (2 points" in text
    # a cached point without its record (made before the records existed) is said to be so, not counted
    (tmp_path / "a" / "cache" / "dem-paper_n300_s1.json").unlink()
    runner.run_sweep("rod", **kw)
    assert "1 cached points predate the per-point records" in points_provenance(read_points(tmp_path / "a"))
    report = (tmp_path / "a").joinpath("report.md")
    assert not report.exists()  # run_sweep writes results and points; the report is the CLI's or the caller's


@pytest.mark.parametrize("fail_at", [1, 3, 6])
def test_a_full_disk_leaves_the_cache_consistent(tmp_path, monkeypatch, fail_at):
    """ENOSPC injected into the ``fail_at``-th file write of a sweep (half the text written first): the error
    names the file and its errno, no temporary file or results.csv is left, every cached point is whole
    (its record beside it), and the run resumes, once there is room, to the uninterrupted run's numbers."""
    import errno
    import json

    kw = dict(sizes=[300, 400], seeds=[1, 2], models=["dem-paper"], progress=False)
    reference = runner.run_sweep("rod", out=tmp_path / "ref", **kw)
    writes, real = [], Path.write_text

    def full_disk(self, text, *args, **kwargs):
        writes.append(self)
        if len(writes) == fail_at:
            real(self, text[:len(text) // 2], *args, **kwargs)
            raise OSError(errno.ENOSPC, "No space left on device")
        return real(self, text, *args, **kwargs)

    out = tmp_path / "out"
    monkeypatch.setattr(Path, "write_text", full_disk)
    with pytest.raises(OSError) as info:
        runner.run_sweep("rod", out=out, **kw)
    monkeypatch.undo()
    target = writes[fail_at - 1].name.split(".")[1]  # .<name>.<random>.part
    assert info.value.errno == errno.ENOSPC and target in str(info.value) and "failed: No space left" in str(info.value)
    assert not [p for p in out.rglob("*") if ".part" in p.name] and not (out / "results.csv").exists()
    for f in (out / "cache").glob("*.csv"):
        assert len(pd.read_csv(f)) and json.loads(f.with_suffix(".json").read_text())["point"] == f.stem
    resumed = runner.run_sweep("rod", out=out, **kw)
    pd.testing.assert_frame_equal(numbers(resumed), numbers(reference))


def test_local_workers_run_single_threaded(tmp_path):
    """Each of ``jobs`` local workers computes with one BLAS, numba and OpenMP thread (``jobs`` processes on
    ``jobs`` cores); workers started with the machine's default threads oversubscribe the cores."""
    from test_dask import PROBE_CASE

    case = tmp_path / "probe_case.py"
    case.write_text(PROBE_CASE.replace('name = "probe"', 'name = "probe"\n    sizes = (1, 2, 3, 4)\n    seeds = (1,)'))
    df = runner.run_sweep(str(case), out=tmp_path / "out", jobs=2, progress=False)
    assert set(df.quantity) == {"blas_threads", "numba_threads", "omp_env"} and len(df) == 12
    assert (df.value == 1).all(), df[["n_target", "quantity", "value"]]


FAILING_CASE = '''
import os, time
from workbench.case import Case, row

LOG = {log!r}


class Failing(Case):
    name = "failing"
    sizes = tuple(range(10, 18))
    seeds = (1,)

    def run_point(self, model, n, seed, artifacts=None):
        with open(LOG, "a") as fh:
            fh.write(f"{{n}}\\n")
        if n == 10:  # fails once the point beside it has started (up to 60 s: no race under load)
            t0 = time.monotonic()
            while "11" not in open(LOG).read().split() and time.monotonic() - t0 < 60:
                time.sleep(0.01)
            raise ValueError("no room for ten")
        time.sleep(1.5)
        return [row("size", n)]


CASE = Failing()
'''


def test_a_failing_point_stops_new_ones_and_keeps_the_running_one(tmp_path):
    """Two workers, eight points, the first fails: its error names it, the point running beside it finishes
    and is cached, and the queued points do not all run (before, every queued point ran and none was kept)."""
    log = tmp_path / "computed.log"
    case = tmp_path / "failing_case.py"
    case.write_text(FAILING_CASE.format(log=str(log)))
    with pytest.raises(ValueError, match=r"point dem-paper_n10_s1: no room for ten"):
        runner.run_sweep(str(case), out=tmp_path / "out", jobs=2, progress=False)
    cached = sorted(p.stem for p in (tmp_path / "out" / "cache").glob("*.csv"))
    assert "dem-paper_n11_s1" in cached, cached  # it was running when n = 10 failed
    started = log.read_text().split()
    # of 8 points, at most 6 started: the failing one, the one beside it, and the 2 + 1 the pool had already
    # moved into its call queue (those cannot be cancelled); the last ones never start
    assert len(started) <= 6, started
    assert not (tmp_path / "out" / "results.csv").exists()


def test_the_command_switches_numpys_huge_page_advice_off_unless_told(monkeypatch):
    """``python -m cases`` runs without numpy's huge-page advice (README, "Performance"), in its own process
    and in the workers it spawns (through the environment), unless the caller chose a setting."""
    try:
        from numpy._core.multiarray import _set_madvise_hugepage
    except ImportError:  # numpy < 2
        from numpy.core.multiarray import _set_madvise_hugepage

    from workbench.cli import no_huge_page_advice

    was = _set_madvise_hugepage(True)
    try:
        monkeypatch.setenv("NUMPY_MADVISE_HUGEPAGE", "1")
        assert not no_huge_page_advice() and _set_madvise_hugepage(True)  # the caller's choice stands
        monkeypatch.delenv("NUMPY_MADVISE_HUGEPAGE")
        assert no_huge_page_advice()
        assert os.environ["NUMPY_MADVISE_HUGEPAGE"] == "0" and not _set_madvise_hugepage(False)
    finally:
        _set_madvise_hugepage(was)


class Recording(Case):
    """Records each call; ``fail_below``: a DEM point of fewer elements raises (a warm-up that fails)."""

    name = "recording"

    def __init__(self, fail_below=0):
        self.calls, self.fail_below = [], fail_below

    def run_point(self, model, n, seed, artifacts=None):
        self.calls.append((model, n, seed))
        if n < self.fail_below:
            raise ValueError("too few elements")
        return [row("size", float(n), wall_s=1.0)]

    def run_reference(self, model, h, artifacts=None):
        self.calls.append((model, h))
        return [row("h", h, wall_s=1.0)]


def test_a_process_warms_up_each_model_once_before_timing_its_first_point(monkeypatch):
    """The first point of each model in a process is preceded by the same model on the same case, smaller
    (``WARM_N`` elements, at most half the point's; a FEM point at twice its mesh size), whose rows are
    dropped: so a point's wall time holds no import, compilation or container build.  Toy points (under
    twice ``WARM_MIN``) and ``warm=False`` get none; a warm-up that fails leaves the point to run (and fail
    or not) on its own."""
    monkeypatch.setattr(point, "_WARMED", set())
    case = Recording()
    a = point.run_point(point.Point("recording", "dem-paper", 1000, 2), case=case)
    point.run_point(point.Point("recording", "dem-paper", 2000, 1), case=case)
    point.run_point(point.Point("recording", "dem-laguerre", 400, 1), case=case)
    point.run_point(point.Point("recording", "fem-p1", 0, 0, h=1e-4), case=case)
    point.run_point(point.Point("recording", "fem-p1", 0, 0, h=5e-5), case=case)
    assert case.calls == [("dem-paper", WARM_N, 2), ("dem-paper", 1000, 2), ("dem-paper", 2000, 1),
                          ("dem-laguerre", 200, 1), ("dem-laguerre", 400, 1), ("fem-p1", 2e-4), ("fem-p1", 1e-4),
                          ("fem-p1", 5e-5)]
    assert a.value.tolist() == [1000.0] and a.n_target.tolist() == [1000]
    toy, cold = Recording(), Recording()
    toy.name, cold.name = "toy", "cold"
    point.run_point(point.Point("toy", "dem-paper", 2 * point.WARM_MIN - 1, 1), case=toy)
    point.run_point(point.Point("cold", "dem-paper", 1000, 1), case=cold, warm=False)
    assert toy.calls == [("dem-paper", 2 * point.WARM_MIN - 1, 1)] and cold.calls == [("dem-paper", 1000, 1)]
    failing = Recording(fail_below=500)
    failing.name = "failing-warm-up"
    b = point.run_point(point.Point("failing-warm-up", "dem-paper", 1000, 1), case=failing)
    assert failing.calls == [("dem-paper", WARM_N, 1), ("dem-paper", 1000, 1)] and b.value.tolist() == [1000.0]
    with pytest.raises(ValueError, match="too few"):  # the point's own failure is not swallowed
        point.run_point(point.Point("failing-warm-up", "dem-paper", 400, 1), case=failing)


def test_a_warmed_up_point_gives_the_numbers_of_a_cold_one(monkeypatch):
    """The warm-up leaves nothing behind that a point reads: the rod's point (packing, contacts, network)
    after a warm-up is the one computed cold, to the last bit."""
    monkeypatch.setattr(point, "_WARMED", set())
    p = point.Point("rod", "dem-laguerre", 600, 2)
    cold = point.run_point(p, warm=False)
    assert point.warm_up(load_case("rod"), p)
    warm = point.run_point(p)
    pd.testing.assert_frame_equal(numbers(cold), numbers(warm))


SHARING_CASE = '''
import json, time
from workbench.case import Case, row

LOG = {log!r}


def log(*what):
    with open(LOG, "a") as fh:
        fh.write(json.dumps(what) + "\\n")


class Sharing(Case):
    name = "sharing"
    models = ("dem-paper", "dem-laguerre")
    sizes = (10,)
    seeds = (1, 2)

    def run_point(self, model, n, seed, artifacts=None):
        log("start", model, seed)
        if (model, seed) == ("dem-paper", 1):  # the longest: runs until laguerre 1 has started (60 s at most)
            t0 = time.monotonic()
            while '["start", "dem-laguerre", 1]' not in open(LOG).read() and time.monotonic() - t0 < 60:
                time.sleep(0.01)
        else:
            time.sleep(0.2)
        log("end", model, seed)
        return [row("size", n)]


CASE = Sharing()
'''


def test_points_sharing_a_packing_do_not_start_together_while_others_can(tmp_path):
    """Two workers, the points in the order (paper 1, paper 2, laguerre 1, laguerre 2), paper 1 the longest:
    when paper 2 ends, laguerre 2 starts, not laguerre 1 (it shares paper 1's packing); when laguerre 2 ends,
    laguerre 1 is all there is left: it starts (a worker does not wait)."""
    from workbench.local_workers import next_point
    from workbench.point import Point

    log = tmp_path / "log.jsonl"
    case = tmp_path / "sharing_case.py"
    case.write_text(SHARING_CASE.format(log=str(log)))
    runner.run_sweep(str(case), out=tmp_path / "out", jobs=2, progress=False)
    events = [tuple(json.loads(line)) for line in log.read_text().splitlines()]
    starts = [(m, s) for what, m, s in events if what == "start"]
    assert set(starts[:2]) == {("dem-paper", 1), ("dem-paper", 2)}
    assert starts[2:] == [("dem-laguerre", 2), ("dem-laguerre", 1)]
    assert events.index(("end", "dem-paper", 2)) < events.index(("start", "dem-laguerre", 2))
    assert events.index(("start", "dem-laguerre", 1)) < events.index(("end", "dem-paper", 1))
    p = [Point("c", m, n, s) for m, n, s in (("a", 10, 1), ("b", 10, 1), ("b", 20, 1), ("b", 10, 2))]
    fem = Point("c", "fem-p1", 0, 0, 1e-3)
    assert next_point([p[1], p[2]], [p[0]]) == 1  # p[1] shares p[0]'s packing: passed over
    assert next_point([p[1], fem], [p[0]]) == 1  # a FEM point shares nothing
    assert next_point([p[1]], [p[0]]) == 0  # nothing else to start: it starts
    assert next_point([p[2], p[3]], [p[0], fem]) == 0
    assert next_point([p[1], Point("other case", "b", 10, 1)], [p[0]]) == 1
