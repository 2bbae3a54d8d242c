"""A report's pictures drawn in worker processes (workbench.drawing): the same files as drawn one after the
other, a failure named by its file, no report that links a picture which was not drawn."""

import numpy as np
import pytest

from workbench import drawing, plots


def _curves(k):
    t = np.linspace(0.0, 1e-3, 20)
    return [(f"curve {k}", t, np.sin(1e3 * t) + k, {"color": "C0"})]


def test_pictures_drawn_by_workers_are_the_files_drawn_here(tmp_path):
    """Each PNG drawn in a worker is byte for byte the one drawn in this process, and every one exists when the
    block ends (the workers are still drawing while the caller goes on inside it)."""
    here, there = tmp_path / "here", tmp_path / "there"
    here.mkdir()
    there.mkdir()
    for k in range(3):
        drawing.draw(plots.history_plot, here / f"h{k}.png", _curves(k), "time (ms)", "y", title=f"{k}")
    with drawing.pictures_in(2):
        for k in range(3):
            curves = _curves(k)
            drawing.draw(plots.history_plot, there / f"h{k}.png", curves, "time (ms)", "y", title=f"{k}")
            curves[0][2][:] = 0.0  # changed after the call: the picture is of the values at the call
    for k in range(3):
        assert (there / f"h{k}.png").read_bytes() == (here / f"h{k}.png").read_bytes(), k


def test_a_picture_that_fails_in_a_worker_is_named_and_raised(tmp_path):
    """A picture whose drawing raises ends the block with an error naming its file; the others are drawn."""
    with pytest.raises(RuntimeError, match=r"drawing bad\.png failed"):
        with drawing.pictures_in(2):
            drawing.draw(plots.history_plot, tmp_path / "good.png", _curves(0), "t", "y")
            t = np.linspace(0.0, 1.0, 5)
            drawing.draw(plots.history_plot, tmp_path / "bad.png", [("x", t, t[:3], {})], "t", "y")  # 5 x, 3 y
    assert (tmp_path / "good.png").is_file() and not (tmp_path / "bad.png").exists()


def test_a_block_inside_another_uses_its_processes_and_waits_for_its_own_pictures(tmp_path):
    """The reports of ``make report`` share one set of picture processes: an inner block draws in the outer
    block's pool (no new processes), and its pictures are there, or its failure raised, when it ends."""
    with drawing.pictures_in(2):
        pool = drawing._ACTIVE.get()[0]
        for k in range(2):
            with drawing.pictures_in(2):
                assert drawing._ACTIVE.get()[0] is pool
                drawing.draw(plots.history_plot, tmp_path / f"h{k}.png", _curves(k), "t", "y")
            assert (tmp_path / f"h{k}.png").is_file()
        with pytest.raises(RuntimeError, match=r"drawing bad\.png failed"):
            with drawing.pictures_in(2):
                t = np.linspace(0.0, 1.0, 5)
                drawing.draw(plots.history_plot, tmp_path / "bad.png", [("x", t, t[:3], {})], "t", "y")
        with drawing.pictures_in(1):  # jobs 1 inside a pool: the pool's processes all the same
            drawing.draw(plots.history_plot, tmp_path / "one.png", _curves(3), "t", "y")
        assert (tmp_path / "one.png").is_file()
    assert drawing._ACTIVE.get() is None


def test_jobs_are_checked():
    for bad in (0, -1, 1.5, "2", None):
        with pytest.raises(ValueError, match="jobs must be a positive integer"):
            with drawing.pictures_in(bad):
                pass


def test_a_report_drawn_by_two_workers_is_the_report_drawn_by_one(tmp_path, bar_scene):
    """``write_case_report(jobs=2)`` writes the same Markdown and the same pictures, byte for byte, as
    ``jobs=1``; and a report whose picture fails is not written (no Markdown linking a missing picture)."""
    import shutil

    import pandas as pd

    from workbench import runner
    from workbench.report import write_case_report
    from workbench.scene import read

    scene = read(bar_scene("bar", """\
[measure]
points = {mid = [2e-3, 0.5e-3, 0.5e-3]}
[sweep]
sizes = [300, 600]
seeds = [1]
[fem]
orders = [1]
h_m = [6e-4, 4e-4, 3e-4]
"""))
    df = runner.run_sweep(scene, out=tmp_path / "one", progress=False)
    shutil.copytree(tmp_path / "one", tmp_path / "two")
    texts = {}
    for jobs, folder in ((1, "one"), (2, "two")):
        texts[jobs] = write_case_report(scene, df, tmp_path / folder, command="same", jobs=jobs).read_text()
    strip = [ln for ln in texts[1].splitlines() if not ln.startswith("- date")]
    assert strip == [ln for ln in texts[2].splitlines() if not ln.startswith("- date")]
    pngs = sorted(p.name for p in (tmp_path / "one").glob("*.png"))
    assert len(pngs) >= 4 and pngs == sorted(p.name for p in (tmp_path / "two").glob("*.png"))
    for name in pngs:  # matplotlib's, byte for byte; VTK's (an OpenGL rasteriser's threads) pixel for pixel
        one, two = (tmp_path / "one" / name).read_bytes(), (tmp_path / "two" / name).read_bytes()
        if name.startswith("field_"):
            from matplotlib.image import imread

            a, b = imread(tmp_path / "one" / name), imread(tmp_path / "two" / name)
            assert a.shape == b.shape and np.mean(np.any(a != b, axis=-1)) < 1e-3, name
        else:
            assert one == two, name

    (tmp_path / "two" / "report.md").unlink()
    bad = df.copy()
    bad["n_elements"] = bad["n_elements"].astype(object)
    bad.loc[bad.index[0], "n_elements"] = "not a number"  # the cost table (in this process) fails
    with pytest.raises(TypeError):
        write_case_report(scene, pd.DataFrame(bad), tmp_path / "two", command="same", jobs=2)
    assert not (tmp_path / "two" / "report.md").exists()


def test_a_warm_block_draws_the_same_files_and_starts_its_processes_at_once(tmp_path):
    """``warm``: the processes are started (and import the drawing libraries, and draw a throw-away field
    picture where one can be drawn) before any picture is asked for; the pictures are the files drawn here, and
    the warm-up leaves nothing behind in the caller's folders."""
    here, there = tmp_path / "here", tmp_path / "there"
    here.mkdir()
    there.mkdir()
    drawing.draw(plots.history_plot, here / "h.png", _curves(1), "time (ms)", "y", title="w")
    with drawing.pictures_in(2, warm=True):
        pool = drawing._ACTIVE.get()[0]
        assert len(pool._processes) == 2  # started by the warm-up, not by a picture
        drawing.draw(plots.history_plot, there / "h.png", _curves(1), "time (ms)", "y", title="w")
    assert (there / "h.png").read_bytes() == (here / "h.png").read_bytes()
    assert sorted(p.name for p in there.iterdir()) == ["h.png"]


def test_log_axes_are_labelled_plainly_and_a_short_axis_keeps_its_labels(tmp_path):
    """The error plots' log axes: no mathtext in any label, every decade labelled on a long axis, and an axis
    spanning less than a decade still carries at least two labels (its minor ticks)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, (a, b) = plt.subplots(1, 2)
    a.plot([2.1, 4.5], [2.1, 4.5])
    b.plot([1e-4, 10.0], [1e-4, 10.0])
    for ax in (a, b):
        ax.set_xscale("log")
        ax.set_yscale("log")
    plots._save(fig, tmp_path / "log.png")

    def labels(axis):
        return [t.get_text() for t in axis.get_ticklabels(which="both") if t.get_text()]

    assert not any("$" in s for ax in (a, b) for axis in (ax.xaxis, ax.yaxis) for s in labels(axis))
    assert len(labels(a.yaxis)) >= 2 and len(labels(a.xaxis)) >= 2
    assert {"0.001", "0.1", "10"} <= set(labels(b.yaxis))
    assert all(float(s) > 0 for s in labels(b.yaxis))
