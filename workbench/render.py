"""Field pictures, rendered off-screen with pyvista: a DEM field beside its reference from one camera on one
colour scale, the error where it lives, and the torsion case's cracks.

:func:`compare` draws three panels: the DEM elements as spheres coloured by their value, the reference (the
FEM field on its mesh, or a scene's exact field on a mesh of the solid) coloured on the same scale, and the
error ``DEM - reference`` at each element on a diverging scale symmetric about zero.  Where the inside of the
solid matters the solid is cut through its centre across its thinnest extent, and the camera looks at the cut
with the solid's longest extent across the picture (:func:`framing`), so that the solid fills each panel.
:func:`cracks` draws the rod with its broken bonds at a few twist angles.

Off-screen rendering needs an OpenGL context without a display: VTK's EGL (Mesa's ``libEGL``, on most Linux
machines) or OSMesa.  :func:`available` says whether one can be made (probed once, in a child process, so that
a failing driver cannot take the caller down) and, if not, why; the reports then say that their pictures were
skipped and how to get them (``apt install libegl1`` or ``libosmesa6``, or a display).
"""

from __future__ import annotations

import os
import subprocess
import sys
import threading
from concurrent.futures import Future
from pathlib import Path

import numpy as np

#: panel size [px]: the longest extent of the solid spans PANEL_W; the panel's height follows the solid's
PANEL_W, PANEL_H_RANGE, BAR_H = 640, (300, 640), 120

_PROBE = """
import ctypes, os, signal, sys
if sys.platform.startswith("linux"):  # it dies with the run that asked (a stopped run leaves no probe behind)
    try:
        ctypes.CDLL(None).prctl(1, signal.SIGKILL)  # PR_SET_PDEATHSIG
    except (OSError, AttributeError):
        pass
os.nice(10)  # (started early, beside the run's own work: it takes only an idle core)
import pyvista as pv
p = pv.Plotter(off_screen=True, window_size=(64, 48))
p.add_mesh(pv.Sphere(), color="red")
img = p.screenshot(return_img=True)
p.close()
assert img.shape == (48, 64, 3) and img.max() > 0
print("ok")
"""


def _environment() -> None:
    """No display: ask VTK for an EGL window (it would try X first and warn)."""
    if not os.environ.get("DISPLAY") and not os.environ.get("WAYLAND_DISPLAY"):
        os.environ.setdefault("VTK_DEFAULT_OPENGL_WINDOW", "vtkEGLRenderWindow")


_probe: Future | None = None
_probe_lock = threading.Lock()


def probe_soon() -> None:
    """Start the probe of :func:`available` now, in the background (a thread waiting on a child process at low
    priority): a run that will draw pictures calls it first thing, so that the answer is ready when its report
    asks instead of costing the report ~1.3 s.  Once per process; :func:`available` waits for it."""
    global _probe
    with _probe_lock:
        if _probe is not None:
            return
        _probe = Future()
    _environment()
    threading.Thread(target=_run_probe, args=(_probe,), name="render-probe", daemon=True).start()


def _run_probe(future: Future) -> None:
    try:
        future.set_result(_probe_now())
    except BaseException as exc:  # (never expected: _probe_now says why in words)
        future.set_result(f"the render probe failed ({type(exc).__name__}: {exc})")


def available() -> str | None:
    """None if an off-screen OpenGL context can be made here, else the reason it cannot (probed once per
    process, :func:`probe_soon`)."""
    probe_soon()
    return _probe.result()


def when_probed(fn) -> None:
    """``fn(reason)`` once the probe has answered (:func:`available`'s answer; at once if it has), in the probe's
    thread or this one."""
    probe_soon()
    _probe.add_done_callback(lambda done: fn(done.result()))


def warm_up() -> None:
    """A first picture, tiny, drawn and thrown away: what a process pays once before its first field picture
    (llvmpipe compiling the shaders of these pictures, ~0.7 s), paid ahead (:mod:`workbench.drawing`).  Only
    where :func:`available` said yes."""
    import tempfile

    import pyvista as pv

    x = np.random.default_rng(0).random((20, 3))
    grid = pv.ImageData(dimensions=(3, 3, 3), spacing=(0.5, 0.5, 0.5)).cast_to_unstructured_grid()
    grid["u"] = np.arange(grid.n_points, dtype=float)
    grid.set_active_scalars("u")
    with tempfile.TemporaryDirectory() as tmp:
        compare(Path(tmp) / "warm.png", x, np.full(20, 0.1), x[:, 0], "u", reference=grid, error=x[:, 1] - 0.5)


def _probe_now() -> str | None:
    try:
        out = subprocess.run([sys.executable, "-c", _PROBE], capture_output=True, text=True, timeout=120,
                             env=dict(os.environ))
    except (OSError, subprocess.TimeoutExpired) as exc:
        return f"the render probe did not finish ({exc})"
    if out.returncode == 0 and out.stdout.strip().endswith("ok"):
        return None
    tail = (out.stderr or out.stdout).strip().splitlines()[-1:] or ["no output"]
    return (f"no off-screen OpenGL context could be made ({tail[0]}); install Mesa's EGL or OSMesa "
            "(apt install libegl1 or libosmesa6) or run with a display")


def framing(lo, hi) -> dict:
    """How to look at a solid of bounding box lo..hi [m]: the thinnest axis (cut across it and looked along),
    the longest (across the picture), the panel's size [px]."""
    lo, hi = np.asarray(lo, float), np.asarray(hi, float)
    ext = hi - lo
    order = np.argsort(ext, kind="stable")
    thin, mid, long = int(order[0]), int(order[1]), int(order[2])
    height = int(np.clip(PANEL_W * ext[mid] / ext[long], *PANEL_H_RANGE)) + BAR_H
    return {"thin": thin, "mid": mid, "long": long, "centre": 0.5 * (lo + hi), "extent": ext,
            "size": (PANEL_W, height)}


def _camera(plotter, frame, lo, hi, zoom=1.25):
    """Look along -thin from outside, the mid axis up, tilted a little so that the solid reads as 3-D."""
    thin, mid = frame["thin"], frame["mid"]
    c = frame["centre"]
    d = np.zeros(3)
    d[thin] = 1.0
    up = np.zeros(3)
    up[mid] = 1.0
    side = np.cross(up, d)
    view = d + 0.35 * side + 0.25 * up
    view /= np.linalg.norm(view)
    dist = 4.0 * float(np.linalg.norm(hi - lo))
    plotter.camera_position = [tuple(c + dist * view), tuple(c), tuple(up)]
    plotter.reset_camera(bounds=(lo[0], hi[0], lo[1], hi[1], lo[2], hi[2]))
    plotter.camera.zoom(zoom)


def _spheres(x, r, values, name):
    """Sphere glyphs of radii ``r`` [m] at ``x`` carrying ``values`` as ``name`` (the torsion pictures' faint
    body)."""
    import pyvista as pv

    cloud = pv.PolyData(np.asarray(x, float))
    cloud["radius"] = np.asarray(r, float)
    cloud[name] = np.asarray(values, float)
    res = 8 if len(x) <= 4000 else 5
    return cloud.glyph(geom=pv.Sphere(radius=1.0, theta_resolution=res, phi_resolution=res), scale="radius",
                       orient=False)


#: the impostors' ambient share of their lighting: their rims, lit at grazing angles, otherwise go dark and
#: darken the colours of small elements
AMBIENT = 0.35


def _add_elements(plotter, x, r, values, name, **kwargs):
    """The elements into the plotter's current panel as spheres of their radii ``r`` [m], coloured by
    ``values``: sphere impostors (VTK's point Gaussian mapper, one quad a sphere, its radius from the
    ``radius`` array: measured the same size in pixels as a glyph), a third of the software-rendering time of
    sphere glyphs (~100 triangles a sphere: 0.31 against 0.87 s a panel of 2500 elements)."""
    import pyvista as pv

    cloud = pv.PolyData(np.asarray(x, float))
    cloud["radius"] = np.asarray(r, float)
    cloud[name] = np.asarray(values, float)
    actor = plotter.add_mesh(cloud, scalars=name, style="points_gaussian", emissive=False,
                             render_points_as_spheres=True, **kwargs)
    actor.mapper.scale_array = "radius"
    actor.mapper.SetSplatShaderCode(_SPHERE_SHADING)
    return actor


#: the impostors' shading: a disc of the element's radius, lit as a sphere seen from its light: brightness
#: ``AMBIENT + (1 - AMBIENT) n.v`` with ``n.v = sqrt(1 - rho^2)`` at ``rho`` radii from the centre
_SPHERE_SHADING = (
    "//VTK::Color::Impl\n"
    "float dist = dot(offsetVCVSOutput.xy, offsetVCVSOutput.xy);\n"
    "if (dist > 1.0) {\n"
    "  discard;\n"
    "} else {\n"
    f"  float shade = {AMBIENT} + {1 - AMBIENT} * sqrt(1.0 - dist);\n"
    "  ambientColor *= shade;\n"
    "  diffuseColor *= shade;\n"
    "}\n")


def _bar(title, height_px):
    """A horizontal colour bar along the panel's foot, BAR_H px tall whatever the panel's height; untitled
    (the panel's heading names the quantity: VTK draws a horizontal bar's title among its labels), each with
    a title of its own (pyvista keys its bars by title)."""
    return {"title": title or " ", "vertical": False, "position_x": 0.15, "position_y": 8.0 / height_px, "width": 0.7,
            "height": (BAR_H - 16) / height_px, "title_font_size": 15, "label_font_size": 12, "n_labels": 5,
            "fmt": "%.3g", "color": "black"}


def _save(plotter, path) -> Path:
    path = Path(path)
    tmp = path.with_name(f".{path.stem}.{os.getpid()}.part.png")
    try:
        plotter.screenshot(str(tmp))
        os.replace(tmp, path)
    finally:
        plotter.close()
        if tmp.exists():
            tmp.unlink()
    return path


def error_at(x, values, reference, name):
    """``values - reference[name]`` at the points ``x`` (n, 3) [m], the reference interpolated on its cells;
    NaN where a point lies outside them."""
    import pyvista as pv

    probe = pv.PolyData(np.asarray(x, float)).sample(reference)
    return np.where(probe["vtkValidPointMask"] > 0, np.asarray(values, float) - probe[name], np.nan)


def compare(path, x, r, values, label, reference=None, error=None, title="", cut=True, lo=None, hi=None,
            names=("DEM", "reference")) -> Path:
    """DEM | reference | error, one camera, one colour scale for the first two (see the module).

    x (n, 3), r (n,) [m]: the elements; values (n,): their field, ``label`` its name with its unit;
    reference: a pyvista dataset with the reference field as its active point scalars (or None); error (n,):
    DEM - reference at the elements (or None); cut: cut the solid across its thinnest extent; lo, hi: its
    bounding box [m] (default: the elements'); names: the panels' titles."""
    import pyvista as pv

    _environment()
    x = np.asarray(x, float)
    values = np.asarray(values, float)
    lo = x.min(axis=0) if lo is None else np.asarray(lo, float)
    hi = x.max(axis=0) if hi is None else np.asarray(hi, float)
    frame = framing(lo, hi)
    keep = np.isfinite(values)
    if cut:
        keep &= x[:, frame["thin"]] <= frame["centre"][frame["thin"]]
    panels = 1 + (reference is not None) + (error is not None)
    w, h = frame["size"]
    p = pv.Plotter(off_screen=True, shape=(1, panels), window_size=(w * panels, h), border=False)
    p.set_background("white")
    finite = values[keep]
    span = [float(finite.min()), float(finite.max())] if len(finite) else [0.0, 1.0]
    ref = None
    if reference is not None:
        ref = reference
        if cut:
            normal = np.zeros(3)
            normal[frame["thin"]] = 1.0
            ref = reference.clip(normal=normal, origin=frame["centre"], invert=True)
        rv = np.asarray(ref.active_scalars, float)
        rv = rv[np.isfinite(rv)]
        if len(rv):
            span = [min(span[0], float(rv.min())), max(span[1], float(rv.max()))]
    if span[1] <= span[0]:
        span = [span[0] - 0.5 * abs(span[0]) - 1e-30, span[1] + 0.5 * abs(span[1]) + 1e-30]
    col = 0
    p.subplot(0, col)
    _add_elements(p, x[keep], np.asarray(r)[keep], values[keep], label, cmap="viridis", clim=span,
                  scalar_bar_args=_bar("", h))
    p.add_text(f"{names[0]}{': ' + title if title else ''}\n{label}", position="upper_edge", font_size=9,
               color="black")
    if ref is not None:
        col += 1
        p.subplot(0, col)
        p.add_mesh(ref, cmap="viridis", clim=span, scalar_bar_args=_bar("  ", h), show_edges=False)
        p.add_text(f"{names[1]}\n{label}", position="upper_edge", font_size=9, color="black")
    if error is not None:
        col += 1
        p.subplot(0, col)
        e = np.asarray(error, float)
        ok = keep & np.isfinite(e)
        big = float(np.max(np.abs(e[ok]))) if ok.any() else 1.0
        big = big if big > 0 else 1.0
        _add_elements(p, x[ok], np.asarray(r)[ok], e[ok], "error", cmap="RdBu_r", clim=[-big, big],
                      scalar_bar_args=_bar("   ", h))
        p.add_text(f"{names[0]} - {names[1]} at the elements\n{label}, largest {big:.3g}", position="upper_edge",
                   font_size=9, color="black")
    p.link_views()
    p.subplot(0, 0)
    _camera(p, frame, lo, hi)
    return _save(p, path)


def cracks(path, x, r, bonds, broken_sets, titles, lo=None, hi=None) -> Path:
    """The rod's elements, faint, and its broken bonds (red) at a few states: ``broken_sets`` a list of (nb,)
    flags over ``bonds`` (nb, 2), one panel each, titled ``titles``."""
    import pyvista as pv

    _environment()
    x = np.asarray(x, float)
    lo = x.min(axis=0) if lo is None else np.asarray(lo, float)
    hi = x.max(axis=0) if hi is None else np.asarray(hi, float)
    frame = framing(lo, hi)
    k = len(broken_sets)
    w, h = frame["size"]
    w, h = int(0.75 * w), h - BAR_H + 60  # no colour bar; a smaller panel, the solid filling it as in compare
    p = pv.Plotter(off_screen=True, shape=(1, k), window_size=(w * k, h), border=False)
    p.set_background("white")
    body = _spheres(x, 0.35 * np.asarray(r), np.zeros(len(x)), "z")
    for j, (flags, title) in enumerate(zip(broken_sets, titles, strict=True)):
        p.subplot(0, j)
        p.add_mesh(body, color="lightgrey", opacity=0.15)
        b = np.asarray(bonds)[np.asarray(flags, bool)]
        if len(b):
            lines = pv.PolyData(x, lines=np.c_[np.full(len(b), 2), b].ravel())
            p.add_mesh(lines, color="red", line_width=3)
        p.add_text(f"{title}\nbroken bonds: {len(b)}", position="upper_edge", font_size=9, color="black")
    p.link_views()
    p.subplot(0, 0)
    _camera(p, frame, lo, hi, zoom=1.0)
    return _save(p, path)


def torsion_fields(folder, outdir) -> list[str]:
    """The torsion case's pictures, one set per ``torsion_*_fields.npz`` in ``folder``: the potential intact and
    at the last state before the cut, and the broken bonds at up to four twist angles (the first and the last
    at which bonds broke, and two spread between); returns the PNG names."""
    from dem.io import load_arrays

    names = []
    if available() is not None:
        return names
    for f in sorted(Path(folder).glob("torsion_*_fields.npz")) if Path(folder).exists() else []:
        meta, a = load_arrays(f)
        if "r" not in a or "theta_break" not in a:
            continue  # written by another version of the case: rerun it with --force for its pictures
        base = f.name.replace("_fields.npz", "")
        for key, title in (("potential_before", "intact"),
                           ("potential_after", f"theta = {meta['theta_after']:.4f} rad (last state before the cut)")):
            compare(Path(outdir) / f"{base}_{key}.png", a["x"], a["r"], a[key], "potential (V)", title=title,
                    cut=True)
            names.append(f"{base}_{key}.png")
        tb = np.asarray(a["theta_break"], float)
        steps = np.unique(tb[np.isfinite(tb)])  # the twist angles at which bonds broke
        if len(steps):
            angles = steps[np.unique(np.round(np.linspace(0, len(steps) - 1, min(4, len(steps)))).astype(int))]
            png = f"{base}_cracks.png"
            cracks(Path(outdir) / png, a["x"], a["r"], a["bonds"], [np.isfinite(tb) & (tb <= t) for t in angles],
                   [f"theta = {t:.4f} rad" for t in angles])
            names.append(png)
    return names
