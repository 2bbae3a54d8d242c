"""Sweeps on a Dask cluster (``run_sweep(..., scheduler=ADDRESS)``, ``--scheduler``): a real LocalCluster of two
single-threaded worker processes gives exactly the numbers of the local ``jobs=1`` route, writes the same cache,
fields and results, resumes, runs each task single-threaded, ships a user's case as source; a scheduler that is
not there is a clear error."""

import logging
import sys
import time
from pathlib import Path

import pandas as pd
import pytest

from workbench import runner
from workbench.cli import main as cli
from workbench.dask_workers import run_point_on_worker
from workbench.point import Point
from workbench.provenance import environment_fingerprint

distributed = pytest.importorskip("distributed")

TINY_CASE = '''
import logging
import time

import dem
from workbench.case import Case, row
from materials import STEEL_304L


class TinyBar(Case):
    name = "tiny-bar"
    title = "Tiny square bar (dask test)"
    material = STEEL_304L
    sizes = (200, 300)
    seeds = (1, 2)
    field_point = ("dem-paper", 200, 1)

    def run_point(self, model, n, seed, artifacts=None):
        t0 = time.perf_counter()
        bar = dem.Box((0, 0, 0), (1e-3, 1e-3, 2e-3))
        d = dem.pack(bar, n=n, seed=seed).with_contacts()
        ends = {"top": (dem.on_face(d, bar, "zmax"), 1.0), "bottom": (dem.on_face(d, bar, "zmin"), 0.0)}
        sol = dem.solve_network(dem.build(d, model), self.material.rho_e, ends)
        if artifacts is not None:
            d.export_vtp(artifacts / f"tiny_n{n}_s{seed}.vtp", point_data={"potential_V": sol.potential_V})
        r_th = self.material.rho_e * (2e-3 - 2 * d.rbar) / 1e-6
        return [row("resistance_ohm", sol.resistance_ohm, r_th, n_elements=d.n, wall_s=time.perf_counter() - t0),
                row("rbar_m", d.rbar, n_elements=d.n)]


CASE = TinyBar()
'''

PROBE_CASE = '''
import os

import numba
from threadpoolctl import threadpool_info

from workbench.case import Case, row


class Probe(Case):
    name = "probe"

    def run_point(self, model, n, seed, artifacts=None):
        blas = max((p["num_threads"] for p in threadpool_info() if p["user_api"] == "blas"), default=1)
        return [row("blas_threads", blas), row("numba_threads", numba.get_num_threads()),
                row("omp_env", float(os.environ["OMP_NUM_THREADS"]))]


CASE = Probe()
'''


def values(df):
    """Everything but the timing (the wall times, the stage rows), in a fixed order."""
    df = df[~df.quantity.str.startswith("stage_s@")]
    key = ["model", "n_target", "seed", "quantity"] + [c for c in ("h_m", "s_m", "t_s") if c in df]
    return df.drop(columns=["wall_s"]).sort_values(key).reset_index(drop=True)


#: a model package of one's own (examples/mymodels), importable on the workers as a user's package would be
MYMODELS = Path(__file__).resolve().parent.parent / "examples" / "mymodels"


@pytest.fixture(scope="module")
def cluster():
    # the workers are spawned processes, which take this process's sys.path: there they find the package
    sys.path.insert(0, str(MYMODELS))
    try:
        with distributed.LocalCluster(n_workers=2, threads_per_worker=1, processes=True, dashboard_address=":0",
                                      scheduler_port=0, silence_logs=logging.ERROR) as c:
            yield c
    finally:
        sys.path.remove(str(MYMODELS))


@pytest.fixture
def tiny(tmp_path):
    path = tmp_path / "tiny_case.py"
    path.write_text(TINY_CASE)
    return str(path)


def test_sweep_on_cluster_equals_local(cluster, tiny, tmp_path):
    t0 = time.perf_counter()
    local = runner.run_sweep(tiny, out=tmp_path / "local", jobs=1, progress=False)
    t_local = time.perf_counter() - t0
    t0 = time.perf_counter()
    remote = runner.run_sweep(tiny, out=tmp_path / "dask", progress=False, scheduler=cluster.scheduler_address)
    t_dask = time.perf_counter() - t0
    print(f"tiny sweep, 4 points: local jobs=1 {t_local:.1f} s, dask 2 workers {t_dask:.1f} s")
    assert len(remote) == len(local) == 8
    pd.testing.assert_frame_equal(values(local), values(remote), check_exact=True)
    on_disk = pd.read_csv(tmp_path / "dask" / "results.csv")
    pd.testing.assert_frame_equal(values(pd.read_csv(tmp_path / "local" / "results.csv")), values(on_disk),
                                  check_exact=True)
    cache = tmp_path / "dask" / "cache"
    points = [f.name for f in (tmp_path / "local" / "cache").iterdir() if f.name != "kept"]  # the packings kept here
    assert sorted(f.name for f in cache.iterdir()) == sorted(points)
    # the field point's file was written on a worker and sent back, byte for byte
    field = Path("fields") / "tiny_n200_s1.vtp"
    assert (tmp_path / "dask" / field).read_bytes() == (tmp_path / "local" / field).read_bytes()
    assert not list((tmp_path / "dask").rglob("*.part"))
    # resume: only the missing point goes to the cluster, the finished ones stay untouched
    kept = cache / "dem-paper_n200_s1.csv"
    stamp = kept.stat().st_mtime_ns
    (cache / "dem-paper_n300_s2.csv").unlink()
    again = runner.run_sweep(tiny, out=tmp_path / "dask", progress=False, scheduler=cluster.scheduler_address)
    assert kept.stat().st_mtime_ns == stamp
    pd.testing.assert_frame_equal(values(local), values(again), check_exact=True)


def test_builtin_case_through_cli_on_cluster(cluster, tmp_path):
    args = ["run", "rod", "--sizes", "300", "--seeds", "1", "--quiet"]
    assert cli(args + ["--out", str(tmp_path / "local")]) == 0
    assert cli(args + ["--out", str(tmp_path / "dask"), "--scheduler", cluster.scheduler_address]) == 0
    local, remote = (pd.read_csv(tmp_path / d / "results.csv") for d in ("local", "dask"))
    pd.testing.assert_frame_equal(values(local), values(remote), check_exact=True)
    assert (tmp_path / "dask" / "report.md").exists()


def test_a_model_by_import_path_on_the_cluster_gives_the_model_it_wraps(cluster, tiny, tmp_path, monkeypatch):
    """``mymodels.bonds:paper`` (dem-paper through a package of one's own) on two Dask workers: dem-paper's
    numbers, to the last digit, beside dem-paper itself computed locally."""
    monkeypatch.syspath_prepend(str(MYMODELS))
    remote = runner.run_sweep(tiny, models=["mymodels.bonds:paper"], out=tmp_path / "dask", progress=False,
                              scheduler=cluster.scheduler_address)
    local = runner.run_sweep(tiny, models=["dem-paper"], out=tmp_path / "local", jobs=1, progress=False)
    assert set(remote.model) == {"mymodels.bonds:paper"}
    pd.testing.assert_frame_equal(values(local).drop(columns=["model"]), values(remote).drop(columns=["model"]),
                                  check_exact=True)


def test_task_is_single_threaded_and_needs_no_case_file(cluster):
    """The user's case travels as source: the path given does not exist anywhere."""
    point = Point("/nowhere/probe_case.py", "dem-paper", 1, 1)
    with distributed.Client(cluster.scheduler_address, set_as_default=False) as client:
        fut = client.submit(run_point_on_worker, point, False, PROBE_CASE, environment_fingerprint())
        rows, files, _ = fut.result(timeout=60)
    got = dict(zip(rows.quantity, rows.value, strict=True))
    assert got == {"blas_threads": 1, "numba_threads": 1, "omp_env": 1} and files == {}
    assert set(rows.case) == {"probe"}


def test_failing_point_on_cluster_keeps_finished_ones(cluster, tmp_path):
    case = tmp_path / "bad_case.py"
    done = tmp_path / "out" / "cache" / "dem-paper_n10_s1.csv"
    case.write_text(  # the failing point waits (up to 60 s) until the good one is cached: no race under load
        "import time\n"
        "from pathlib import Path\n"
        "from workbench.case import Case, row\n"
        "class Bad(Case):\n"
        "    name = 'bad'; sizes = (10, 20); seeds = (1,)\n"
        "    def run_point(self, model, n, seed, artifacts=None):\n"
        "        if n == 20:\n"
        "            t0 = time.time()\n"
        f"            while not Path({str(done)!r}).exists() and time.time() - t0 < 60:\n"
        "                time.sleep(0.05)\n"
        "            raise RuntimeError('boom')\n"
        "        return [row('x_m', 1.0, 1.0, n_elements=n)]\n"
        "CASE = Bad()\n")
    with pytest.raises(RuntimeError, match="boom"):
        runner.run_sweep(str(case), out=tmp_path / "out", progress=False, scheduler=cluster.scheduler_address)
    assert not (tmp_path / "out" / "results.csv").exists()
    assert (tmp_path / "out" / "cache" / "dem-paper_n10_s1.csv").exists()
    assert not list((tmp_path / "out").rglob("*.part"))


def test_worker_with_other_code_refuses():
    point = Point("rod", "dem-paper", 300, 1)
    expected = dict(environment_fingerprint(), numpy="0.0-other")
    with pytest.raises(RuntimeError, match="numpy: client 0.0-other.*same commit"):
        run_point_on_worker(point, False, None, expected)


def test_unreachable_scheduler_is_a_clear_error(tiny, tmp_path, capsys, monkeypatch):
    address = "tcp://127.0.0.1:9"  # discard port: nothing listens there
    monkeypatch.setattr(runner, "SCHEDULER_TIMEOUT_S", 2.0)
    t0 = time.perf_counter()
    assert cli(["run", tiny, "--out", str(tmp_path), "--quiet", "--scheduler", address]) == 2
    assert time.perf_counter() - t0 < 10
    err = capsys.readouterr().err
    assert "--scheduler" in err and address in err and "dask scheduler" in err
    assert not (tmp_path / "results.csv").exists() and not list((tmp_path / "cache").iterdir())
    with pytest.raises(ValueError, match="--scheduler"):
        runner.run_sweep(tiny, out=tmp_path, progress=False, scheduler="tcp://[::1")


def test_help_names_scheduler(capsys):
    for command in ("run", "report"):
        with pytest.raises(SystemExit):
            cli([command, "--help"])
        assert "--scheduler ADDRESS" in capsys.readouterr().out
