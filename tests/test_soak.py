"""A small soak of the sweep runner (``make soak`` runs the full one: 200 points, 16 kills): a sweep killed by
SIGKILL, the runner or a worker, while points are being computed, resumed until done, gives the bytes of
an uninterrupted run; on a two-worker Dask cluster a worker killed mid-point has its point run again
elsewhere, with the same bytes.  See ``benchmarks/soak.py``."""

import pytest

from benchmarks.soak import dask_soak, soak


def test_local_soak(tmp_path):
    # 0.3 s a point: a run of the 40 points outlasts the kill's delay (up to 1.5 s after its first point) by
    # seconds, so that the kills land while points are computed (at 0.15 s a run resumed late in the sweep
    # could finish first, once in a CI run: one kill landed, not two)
    r = soak(tmp_path, points=40, parent_kills=2, worker_kills=2, seed=1, sleep=0.3, say=lambda *_: None)
    assert r["identical"] and r["part_files"] == [] and r["unreadable_cache_files"] == 0, r
    assert r["runner_kills"] + r["worker_kills"] >= 2 and r["runs"] >= 3, r
    assert 2 in r["exit_codes"] or r["worker_kills"] == 0, r  # a killed worker ends its run with an error
    assert r["points_computed"] > r["points"], r  # the kills landed mid-point: some points were computed twice


def test_dask_worker_killed_mid_point(tmp_path):
    pytest.importorskip("distributed")
    r = dask_soak(tmp_path, points=10, say=lambda *_: None)
    assert r["worker_killed"] and r["rerun_elsewhere"], r
    assert r["identical"] and r["part_files"] == [], r
