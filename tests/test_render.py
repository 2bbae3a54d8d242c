"""Field pictures (pyvista, off-screen) and the files ParaView opens."""

import xml.etree.ElementTree as ET

import numpy as np
import pytest

from dem import Box, pack
from workbench import render

WHY = render.available()
needs_gl = pytest.mark.skipif(WHY is not None, reason=f"{WHY}")
BOX = Box((0, 0, 0), (4e-3, 1e-3, 1e-3))


@pytest.fixture(scope="module")
def bar():
    d = pack(BOX, n=600, seed=1)
    return d, d.x[:, 0] / 4e-3  # a linear potential along x [V]


def _image(path):
    from PIL import Image

    return np.asarray(Image.open(path).convert("RGB")).astype(int)


@needs_gl
def test_compare_draws_three_panels_of_the_expected_size(tmp_path, bar):
    """DEM | reference | error: the picture has the framing's size, is mostly drawn (not a blank canvas), has
    many colours, and its error panel shows both signs of the diverging scale."""
    import pyvista as pv

    d, u = bar
    grid = pv.ImageData(dimensions=(21, 6, 6), spacing=(0.2e-3, 0.2e-3, 0.2e-3)).cast_to_unstructured_grid()
    grid["potential_V"] = grid.points[:, 0] / 4e-3
    err = np.where(d.x[:, 1] > 0.5e-3, 1e-3, -1e-3)
    path = render.compare(tmp_path / "f.png", d.x, d.r, u, "potential (V)", reference=grid, error=err,
                          title="test", lo=BOX.lo, hi=BOX.hi)
    img = _image(path)
    w, h = render.framing(BOX.lo, BOX.hi)["size"]
    assert img.shape == (h, 3 * w, 3)
    assert len(np.unique(img.reshape(-1, 3), axis=0)) > 200
    for k in range(3):
        panel = img[:, k * w:(k + 1) * w]
        assert np.mean(np.any(panel < 235, axis=2)) > 0.1, k  # more than a tenth of each panel is drawn
    e = img[:, 2 * w:]
    red = (e[..., 0] > 150) & (e[..., 2] < 100)
    blue = (e[..., 2] > 150) & (e[..., 0] < 100)
    assert red.sum() > 100 and blue.sum() > 100
    assert not list(tmp_path.glob("*.part*"))


@needs_gl
def test_cracks_are_drawn_in_red(tmp_path, bar):
    d, _ = bar
    b = d.with_contacts().bonds
    broken = [np.arange(len(b)) % 50 == 0, np.arange(len(b)) % 5 == 0]
    img = _image(render.cracks(tmp_path / "c.png", d.x, d.r, b, broken, ["a", "b"], lo=BOX.lo, hi=BOX.hi))
    half = img.shape[1] // 2
    red = (img[..., 0] > 180) & (img[..., 1] < 80) & (img[..., 2] < 80)
    assert red[:, half:].sum() > red[:, :half].sum() > 0  # ten times the broken bonds: more red


def test_framing_looks_across_the_thinnest_extent():
    f = render.framing((0, 0, 0), (22e-3, 22e-3, 5e-3))
    assert f["thin"] == 2 and f["size"][1] == render.PANEL_W + render.BAR_H
    f = render.framing((0, 0, 0), (2e-3, 2e-3, 10e-3))
    assert f["long"] == 2 and f["size"][1] == render.PANEL_H_RANGE[0] + render.BAR_H


def test_p2_field_file_holds_the_second_order_cells(tmp_path):
    """The FEM's ParaView file carries a P2 field on 10-node tetrahedra: every degree of freedom at its own
    node, so a quadratic field is held exactly (checked at the nodes)."""
    import pyvista as pv
    from skfem import Basis, ElementTetP2, MeshTet

    from fem_reference import write_vtu

    mesh = MeshTet.init_tensor(*(np.linspace(0, 1e-3, 4),) * 3)
    basis = Basis(mesh, ElementTetP2())
    u = basis.project(lambda x: x[0] ** 2 + x[1] * x[2])
    write_vtu(basis, tmp_path / "f.vtu", {"u": u})
    m = pv.read(tmp_path / "f.vtu")
    assert set(m.celltypes) == {pv.CellType.QUADRATIC_TETRA} and m.n_cells == mesh.t.shape[1]
    p = m.points
    np.testing.assert_allclose(m["u"], p[:, 0] ** 2 + p[:, 1] * p[:, 2], atol=1e-18)


def test_paraview_collection_lists_the_files(tmp_path):
    from workbench.scene.report import _pvd

    for f in ("a.vtp", "a_error.vtp", "ref.vtu"):
        (tmp_path / f).write_text("")
    name = _pvd(tmp_path, "a", ["a.vtp", "a_error.vtp", "ref.vtu"])
    root = ET.parse(tmp_path / name).getroot()
    assert root.get("type") == "Collection"
    files = [e.get("file") for e in root.iter("DataSet")]
    assert files == ["a.vtp", "a_error.vtp", "ref.vtu"] and all((tmp_path / f).is_file() for f in files)


def test_probe_answers_once_and_tells_whoever_waits_for_it():
    """The probe runs once per process (started early by ``probe_soon``); ``when_probed`` hands its answer to a
    callback, at once when it has already answered."""
    render.probe_soon()
    got = []
    render.when_probed(got.append)
    assert render.available() == WHY and got == [WHY]


@needs_gl
def test_the_elements_are_drawn_at_their_radii(tmp_path):
    """The elements (sphere impostors, one quad each) cover the pixels sphere glyphs of the same radii cover:
    two spheres of radii 1 and 0.5 across the middle row of a parallel projection."""
    import pyvista as pv

    x, r = np.array([[0.0, 0.0, 0.0], [3.0, 0.0, 0.0]]), np.array([1.0, 0.5])
    widths = {}
    for kind in ("glyph", "element"):
        p = pv.Plotter(off_screen=True, window_size=(400, 200))
        p.set_background("white")
        if kind == "glyph":
            cloud = pv.PolyData(x)
            cloud["radius"] = r
            p.add_mesh(cloud.glyph(geom=pv.Sphere(radius=1.0, theta_resolution=48, phi_resolution=48),
                                   scale="radius", orient=False), color="red")
        else:
            render._add_elements(p, x, r, np.zeros(2), "v", show_scalar_bar=False)
        p.enable_parallel_projection()
        p.camera_position = [(1.5, 0.0, 10.0), (1.5, 0.0, 0.0), (0.0, 1.0, 0.0)]
        p.camera.parallel_scale = 2.0
        row = (p.screenshot(return_img=True)[100] < 250).any(-1).astype(int)
        p.close()
        edges = np.diff(np.r_[0, row, 0])
        widths[kind] = (np.nonzero(edges == -1)[0] - np.nonzero(edges == 1)[0]).tolist()
    assert widths["element"] == widths["glyph"] and widths["glyph"] == [100, 50]


def test_the_probe_dies_with_the_process_that_started_it(tmp_path):
    """A run stopped while its probe (a child process, ~1 s) is still busy leaves no probe behind: the child
    follows its parent's death at once instead of finishing on its own."""
    import subprocess
    import sys
    import time

    import psutil

    if not sys.platform.startswith("linux"):
        pytest.skip("PR_SET_PDEATHSIG is Linux's")
    code = ("import os, time, psutil\nfrom workbench import render\nrender.probe_soon()\ntime.sleep(0.3)\n"
            "print(' '.join(str(c.pid) for c in psutil.Process().children()), flush=True)\nos._exit(0)\n")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=60, check=True)
    pids = [int(p) for p in out.stdout.split()]
    assert pids, "the probe had not started"
    time.sleep(0.3)
    alive = [p for p in pids if psutil.pid_exists(p) and psutil.Process(p).status() != psutil.STATUS_ZOMBIE]
    assert not alive
