"""Several cases' sweeps as one (``make report``): one pool, the longest points first, the packings shared;
the same results as each case's own sweep."""

from pathlib import Path

import numpy as np
import pytest

from dem.io import load_arrays
from workbench import runner
from workbench.scene import read

SWEEP = """\
[sweep]
sizes = [200, 400]
seeds = [1, 2]
[fem]
orders = [1]
h_m = [6e-4, 4.5e-4, 3.5e-4]
"""


def _scenes(bar_scene):
    return [read(bar_scene(name, SWEEP, length)) for name, length in (("bar-a", "4e-3"), ("bar-b", "3e-3"),
                                                                       ("bar-c", "4e-3"))]


def _values(df):
    d = df[~df.quantity.str.startswith("stage_s")]
    keys = [k for k in ("model", "n_target", "seed", "quantity", "h_m", "s_m", "t_s") if k in d]
    return d.sort_values(keys, kind="stable").value.to_numpy()


def test_sweeps_run_as_one_give_each_case_its_own_results(tmp_path, bar_scene):
    """Three scenes (two of the same solid) through one pool of two workers: each case's results are those of
    its own sweep, its points cached in its own folder; a packing of the solid two cases share is made once."""
    scenes = _scenes(bar_scene)
    together = runner.run_sweeps(scenes, jobs=2, progress=False, root=tmp_path / "together")
    for scene, df in zip(scenes, together, strict=True):
        alone = runner.run_sweep(scene, out=tmp_path / "alone" / scene.name, progress=False)
        # (to the 12 digits of the cache: a field norm is full precision at the assembly that computes it and
        # read back from its 12-digit cache csv at later ones, workbench.scene.field_compare)
        np.testing.assert_allclose(_values(df), _values(alone), rtol=1e-11, atol=0)
        assert (tmp_path / "together" / scene.name / "points.csv").is_file()
        assert (tmp_path / "together" / scene.name / "results.csv").is_file()
    folder = tmp_path / "together" / "cache" / "kept" / "packings"
    kept = [load_arrays(p)[0]["packing"]["n_elements"] for p in folder.glob("*.npz")]
    # two solids (bar-a and bar-c are one), 2 sizes x 2 seeds each (and the workers' warm-ups, smaller)
    assert sorted(n for n in kept if n >= 200) == [200] * 4 + [400] * 4
    stale = folder / ".left.by.a.killed.write.part"  # what an interrupted write leaves: gone at the next run
    stale.write_bytes(b"")
    again = runner.run_sweeps(scenes, jobs=2, progress=False, root=tmp_path / "together")  # all cached now
    assert not stale.exists()
    for a, b in zip(together, again, strict=True):
        np.testing.assert_allclose(_values(a), _values(b), rtol=1e-11, atol=0)


def test_sweeps_are_checked(tmp_path, bar_scene):
    scenes = _scenes(bar_scene)
    with pytest.raises(ValueError, match="jobs must be a positive integer"):
        runner.run_sweeps(scenes, jobs=0, root=tmp_path)
    with pytest.raises(ValueError, match="same name"):
        runner.run_sweeps([scenes[0], scenes[0]], jobs=2, progress=False, root=tmp_path)


def test_a_rerun_with_every_field_comparison_cached_loads_no_reference_mesh(tmp_path, bar_scene, monkeypatch):
    """The field norms of a cached point are read back; the FEM reference's mesh is loaded only when a point
    needs comparing (it is most of a cached report's assembly)."""
    import fem_reference

    scene = read(bar_scene("bar-a", SWEEP, "4e-3"))
    first = runner.run_sweep(scene, out=tmp_path / "bar", progress=False)
    assert (first.quantity == "potential_V@field_L2").sum() == 8  # 2 models x 2 sizes x 2 seeds

    def refused(*args, **kwargs):
        raise AssertionError("the reference mesh was loaded")

    monkeypatch.setattr(fem_reference, "load_field", refused)
    again = runner.run_sweep(scene, out=tmp_path / "bar", progress=False)
    np.testing.assert_allclose(_values(again), _values(first), rtol=1e-11, atol=0)  # (the cache's 12 digits)
    for stale in (tmp_path / "bar" / "cache").glob("field_*_n200_s1.csv"):
        stale.unlink()  # those points compared again: the mesh is needed
    with pytest.raises(AssertionError, match="reference mesh was loaded"):
        runner.run_sweep(scene, out=tmp_path / "bar", progress=False)


def test_a_point_compared_as_it_is_stored_gives_the_rows_compared_at_the_end(tmp_path, bar_scene):
    """A scene's field comparison made point by point (``assemble_point``: what the runner starts as each point is
    stored, while its workers compute the others) is the one the sweep's end makes: the same results.csv, the
    comparisons read from the files it cached."""
    scene = _scenes(bar_scene)[0]
    out = tmp_path / "s"
    runner.run_sweep(scene, out=out, progress=False)  # one job: every comparison made at the end
    at_end = (out / "results.csv").read_text()
    made = sorted((out / "cache").glob("field_*.csv"))
    assert made
    for f in made:
        f.unlink()
    for p in runner._planned(scene, out=out).points:
        scene.assemble_point(out, p.key)  # a FEM point has no comparison: nothing happens
    assert sorted((out / "cache").glob("field_*.csv")) == made
    runner.run_sweep(scene, out=out, progress=False)  # every point cached, every comparison too
    assert (out / "results.csv").read_text() == at_end


def test_points_stored_before_the_references_are_compared_once_they_are():
    """The runner starts a DEM point's assembly only once every reference point to compute is stored: one
    stored before waits for the last reference, one after starts at once; a FEM point starts none."""
    from concurrent.futures import Future

    from workbench.point import Point

    started = []

    class Now:
        def submit(self, fn, *args):
            fn(*args)
            return Future()

    class Case:
        def assemble_point(self, out, key):
            started.append(key)

    fem = [Point("", "fem-p2", 0, 0, h) for h in (2e-4, 1e-4)]
    dem_points = [Point("", "dem-paper", n, 1) for n in (100, 200, 300)]
    early = runner._Early(Now(), Case(), Path("."), fem + dem_points)
    early.stored(dem_points[0])
    early.stored(fem[0])
    early.stored(dem_points[1])
    assert started == []
    early.stored(fem[1])
    assert started == [dem_points[0].key, dem_points[1].key]
    early.stored(dem_points[2])
    assert started == [p.key for p in dem_points]
