"""The sections a scene adds to its ``report.md``: the FEM reference, the error of every measured quantity per
model and size, the whole-field norms, the lines, the heat history, the field pictures (DEM beside FEM and the
error at the elements) and what was written for ParaView."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pandas as pd

from .. import quantities
from ..drawing import draw
from ..kinds import dem_rows, fem_order, fem_rows
from ..surface_error import geometry_section
from .points import dem_stem, field_reference


def _at(df, h: float):
    """The rows of the mesh of size ``h`` [m] (sizes come back from results.csv rounded to 12 digits)."""
    return np.isclose(df.h_m, h, rtol=1e-9, atol=0) if "h_m" in df else np.zeros(len(df), bool)


def _fmt(v: float) -> str:
    return "" if not np.isfinite(v) else f"{v:.6g}"


def error_by_size(df, quantity: str) -> list[str]:
    """Seed means of the signed error of ``quantity`` per model and size (%), a Markdown table."""
    d = df[(df.quantity == quantity) & dem_rows(df)]
    if d.empty:
        return []
    t = d.groupby(["n_target", "model"]).rel_error.mean().unstack()
    out = [f"Signed error of `{quantity}`, mean over seeds (%):", "",
           "| N | " + " | ".join(t.columns) + " |", "|---" * (len(t.columns) + 1) + "|"]
    for n, r in t.iterrows():
        out.append(f"| {n} | " + " | ".join(f"{100 * v:+.3f}" if np.isfinite(v) else "" for v in r) + " |")
    return out + [""]


#: the sections, in order
PARTS = ("declaration", "packings", "runaway", "fem", "errors", "geometry", "field", "lines", "history", "files")


def sections(scene, df: pd.DataFrame, outdir, parts=PARTS) -> str:
    """The Markdown of the ``parts`` asked for (a built-in case that is a scene keeps its own for the others)."""
    outdir = Path(outdir)
    make = {"declaration": lambda: [_declaration(scene)], "packings": lambda: _packings(scene),
            "runaway": lambda: _runaway(df),
            "fem": lambda: _fem(scene, df) + _manufactured(scene, df),
            "errors": lambda: _errors(scene, df), "field": lambda: _field(scene, df),
            "geometry": lambda: geometry_section(df),
            "lines": lambda: _lines(scene, df, outdir), "history": lambda: _history(scene, df, outdir),
            "files": lambda: _files(scene, outdir)}
    out = [line for part in parts for line in make[part]()]
    return "\n".join(out) + "\n"


def _declaration(scene) -> str:
    e = ", ".join(f"{k} on face {v.face!r} at " + (f"{v.current_A:g} A" if v.driven else f"{v.potential_V:g} V")
                  for k, v in scene.electrodes.items())
    j = scene.joule
    physics = "electrical only (one network solve per point)" if j is None else _joule_text(scene)
    if scene.manufactured is not None:  # no electrodes: the exact fields on every face
        from .manufactured import describe

        e, physics = "none (every face held at the exact field)", describe(scene)
    refs = ", ".join(f"{m} h = {1e3 * h:.3g} mm" for m, h in scene.references)
    return "\n".join(["## The scene", "", f"- material: {_material_text(scene)}", f"- electrodes: {e}",
                      f"- physics: {physics}", f"- models: {', '.join(scene.models)}; sizes {list(scene.sizes)}; "
                      f"seeds {list(scene.seeds)}", f"- FEM reference meshes: {refs}", ""])


def _manufactured(scene, df) -> list[str]:
    """A manufactured scene's FEM against the exact field (:mod:`workbench.scene.manufactured`)."""
    if scene.manufactured is None:
        return []
    from .manufactured import report_lines

    return report_lines(scene, df)


def _packings(scene) -> list[str]:
    """Where the packings and the outside results come from, and the files' packings beside the packer's."""
    out = []
    pk = scene.sweep.packings
    if pk is not None:
        from .outside import packing_table

        files = pk.files if not isinstance(pk.files, dict) else ", ".join(str(f) for v in pk.files.values()
                                                                           for f in v)
        out += ["## Packings from files", "", f"Every DEM point reads its packing from a file ({files}; unit "
                f"{pk.unit_m:g} m), checked against the solid before any work (`dem.fit.check_fills`). Its quality "
                "figures (`dem.quality`; packing fraction from 50 000 random points) beside the packer's at the "
                "same size and first seed:", "", packing_table(scene), ""]
    for name, res in scene.sweep.results.items():
        out += [f"Model `{name}`: another code's per-element values, read from `{res.fields}`"
                + (f" and its electrode currents from `{res.currents}`" if res.currents else
                   " (no electrode currents: no resistance)")
                + ", scored with the norms of the built-in models (`workbench.scene.outside`).", ""]
    return out


def _material_text(scene) -> str:
    """One material, or the bodies with theirs and the contacts between them."""
    b = scene.bodies
    if b is None:
        return scene.material.name
    how = "by position (regions)" if scene.regions else "the solid's own bodies"
    bodies = "; ".join(f"{k}: {m.name}" for k, m in b.materials.items())
    contacts = "; ".join(f"{a}|{c}: r_c {x.r_c_ohm_m2:g} ohm m^2, h_c {x.h_c_W_m2K:g} W/(m^2 K)"
                         for (a, c), x in b.contacts.items())
    return f"bodies ({how}) {bodies}" + (f"; contacts {contacts}" if contacts else "; perfect joints")


def _joule_text(scene) -> str:
    """The scene's Joule heating in words: when, how, which faces are held or cooled, what is coupled."""
    j = scene.joule
    when = (f"the steady state from {j.T0_K:g} K" if j.steady
            else f"{j.t_end_s:g} s from {j.T0_K:g} K, DEM scheme {j.scheme}, FEM {j.fem_scheme} in {j.fem_steps} steps")
    held = ", ".join(f"{k} at {v:g} K" for k, v in j.fixed_K.items())
    cooled = ", ".join(f"{k} (h {c.h_W_m2K:g} W/(m^2 K), T_inf {c.T_inf_K:g} K)" for k, c in j.convection.items())
    faces = "; ".join(x for x in (held and f"held faces {held}", cooled and f"cooled faces {cooled}") if x)
    laws = ", ".join(scene.material.laws if scene.bodies is None else
                     sorted({k for m in scene.bodies.materials.values() for k in m.laws}))
    return (f"Joule heating (eta {j.eta:g}), {when}, conduction {'on' if j.conduction else 'off'}; "
            + (faces or "every face insulated")
            + (f"; {laws} depending on temperature (the network re-solved as the body heats, runaway past "
               f"{j.max_K:g} K)" if laws else ""))


def _runaway(df) -> list[str]:
    """Where a run's temperature ran away (past max_K, or out of a law's range): when and how hot, per point;
    ``inf``: a steady state that does not exist."""
    r = df[df.quantity.isin(("runaway_t_s", "runaway_T_K"))]
    if r.empty:
        return []
    out = ["## The temperature ran away", "",
           "Each run stopped where its hottest element or node passed max_K (or a property law left its range): "
           "the time of the state that tripped it (inf: the steady state does not exist) and its temperature.", "",
           "| model | N / DOFs | seed | t (ms) | T (K) |", "|---|---|---|---|---|"]
    for (model, n, seed), g in r.groupby(["model", "n_elements", "seed"], sort=False):
        v = g.set_index("quantity").value
        t = v.get("runaway_t_s", np.nan)
        out.append(f"| {model} | {n} | {seed} | {'inf' if np.isinf(t) else f'{1e3 * t:.3f}'} | "
                   f"{v.get('runaway_T_K', np.nan):.1f} |")
    return out + [""]


def _fem(scene, df) -> list[str]:
    fem = quantities.scalar(df[fem_rows(df)])
    if fem.empty:
        return []
    qs = [q for q in scene.headline if "@field_" not in q and q in set(fem.quantity)]
    out = ["## The FEM reference", "",
           "| model | h (mm) | DOFs | " + " | ".join(f"`{q}`" for q in qs) + " | wall (s) |",
           "|---" * (4 + len(qs)) + "|"]
    for (model, h), g in fem.groupby(["model", "h_m"], sort=False):
        v = g.set_index("quantity").value
        out.append(f"| {model} | {1e3 * h:.3g} | {int(g.n_elements.iloc[0])} | "
                   + " | ".join(_fmt(v.get(q, np.nan)) for q in qs) + f" | {g.wall_s.iloc[0]:.2f} |")
    ref = df[df.model == "reference"].set_index("quantity").value
    if len(ref):
        out += ["", "Reference values (Richardson over the three finest meshes of the highest order; the finest value "
                "itself where the last differences do not shrink or vanish) and their estimated errors:", ""]
        out += [f"- `{q}` = {ref[q]:.8g} ({quantities.estimate_text(ref, q, 2)})"
                for q in qs if q in ref]
    return out + [""]


def _errors(scene, df) -> list[str]:
    d = df[dem_rows(df) & df.quantity.isin(scene.headline)]
    d = d[~d.quantity.str.contains("@field_")]
    if d.empty:
        return []
    t = d.groupby(["quantity", "model", "n_target"]).rel_error.mean().unstack("n_target")
    sizes = list(t.columns)
    out = ["## Error of every measured quantity against the reference", "",
           "Signed relative error, mean over seeds (%):", "",
           "| quantity | model | " + " | ".join(f"N = {n}" for n in sizes) + " |", "|---" * (2 + len(sizes)) + "|"]
    for (q, m), r in t.iterrows():
        out.append(f"| `{q}` | {m} | " + " | ".join(f"{100 * v:+.3f}" if np.isfinite(v) else "" for v in r) + " |")
    return out + [""]


def _field(scene, df) -> list[str]:
    d = df[df.quantity.str.contains("@field_", regex=False) & dem_rows(df)]
    if d.empty:
        return []
    ref = None if scene.knows_exact_field else field_reference(scene)
    what = f"the FEM ({ref[0]}, h = {1e3 * ref[1]:.3g} mm)" if ref else "the exact field"
    est = df[df.model == "reference"].set_index("quantity").value
    t = d.groupby(["model", "n_target", "quantity"]).value.mean().unstack("quantity")
    out = [f"## The whole field against {'the FEM' if ref else 'the exact field'}", "",
           f"DEM element values against {what} at the element centres, mean over seeds, in % of the applied "
           "voltage (potential) or of the reference's maximum rise (temperature): the volume-weighted L2 norm and "
           "the largest difference.", "",
           "| model | N | " + " | ".join(f"`{c}`" for c in t.columns) + " |", "|---" * (2 + len(t.columns)) + "|"]
    for (m, n), r in t.iterrows():
        out.append(f"| {m} | {n} | " + " | ".join(f"{100 * v:.3g}" for v in r) + " |")
    notes = [f"`{q}` {100 * est[quantities.reference_error(q)]:.2g} %" for q in t.columns
             if quantities.reference_error(q) in est]
    if notes:
        out += ["", "The FEM's own field error (the same L2 norm between its two finest meshes, at the same centres): "
                + ", ".join(notes) + "."]
    outside = df[df.quantity == "field_points_outside"].value
    if len(outside) and outside.max() > 0:
        out += ["", f"Element centres outside the FEM mesh (left out): up to {int(outside.max())} per point."]
    return out + [""]


def _lines(scene, df, outdir) -> list[str]:
    from ..plots import profile_plot

    out = []
    ref = field_reference(scene)
    for name in scene.measure.lines:
        for f in scene.fields:
            q = quantities.name(f, at=name, family="profile")
            d = df[(df.quantity == q) & dem_rows(df)]
            if d.empty:
                continue
            n = d.n_target.max()
            dem = []
            for k, (m, g) in enumerate(d[d.n_target == n].groupby("model")):
                mean = g.groupby("s_m").value.mean()
                dem.append((f"{m}, N = {n} (bins, mean of seeds)", mean.index, mean.values, {"color": f"C{k}"}))
            fem = []
            if ref is not None:
                fp = df[(df.quantity == q) & (df.model == ref[0]) & _at(df, ref[1])].sort_values("s_m")
                fem = [(f"FEM {ref[0]}, h = {1e3 * ref[1]:.3g} mm", fp.s_m, fp.value, {})] if len(fp) else []
            png = f"profile_{name}_{f}.png"
            draw(profile_plot, outdir / png, dem, fem, f"distance along {name} (mm)", f,
                 title=f"{scene.title}: {f} along {name}")
            out += [f"![{f} along {name}]({png})", ""]
    return (["## Along the lines", ""] + out) if out else []


def _history(scene, df, outdir) -> list[str]:
    from ..plots import history_plot

    q = quantities.history("temperature_rise_K", at="mean_weighted")
    d = df[df.quantity == q]
    if d.empty:
        return []
    curves = []
    dem = d[dem_rows(d)]
    n = dem.n_target.max() if len(dem) else 0
    for k, (m, g) in enumerate(dem[dem.n_target == n].groupby("model")):
        mean = g.groupby("t_s").value.mean()
        curves.append((f"{m}, N = {n} (mean of seeds)", mean.index, mean.values, {"color": f"C{k}", "marker": "o",
                                                                                   "ms": 3}))
    if scene.references:
        model = scene.references[-1][0]
        h = min(hh for mm, hh in scene.references if mm == model)
        f = d[(d.model == model) & _at(d, h)].sort_values("t_s")
        curves.append((f"FEM {model}, h = {1e3 * h:.3g} mm", f.t_s, f.value, {"color": "k"}))
    draw(history_plot, outdir / "history_mean_rise.png", curves, "time (ms)", "mean temperature rise (K)",
                 title=f"{scene.title}: heat-capacity-weighted mean rise")
    return ["## The mean temperature rise against time", "", "![mean rise](history_mean_rise.png)", ""]


#: the pictures' colour-bar labels
LABELS = {"potential_V": "potential (V)", "temperature_rise_K": "temperature rise (K)"}


def _reference_dataset(scene, folder: Path):
    """``(pyvista dataset with the reference's fields as point arrays, its name)``: the FEM field reference's
    ``.vtu``, or a scene's exact fields on a mesh of the solid; ``(None, "")`` if neither."""
    import pyvista as pv

    ref = field_reference(scene)
    if ref is not None:
        from .points import fem_stem

        path = folder / f"{fem_stem(scene, *ref)}.vtu"
        if path.is_file():
            return pv.read(path), f"FEM P{fem_order(ref[0])}, h = {1e3 * ref[1]:.3g} mm"
    if scene.knows_exact_field:
        lo, hi = (np.asarray(v, float) for v in scene.container().bounds)
        h = float(np.max(hi - lo)) / 30.0
        grid = pv.read(scene.solid_object().mesh(h)).extract_cells_by_type(pv.CellType.TETRA)
        for f, v in (scene.exact_fields(np.asarray(grid.points)) or {}).items():
            grid[f] = np.asarray(v, float)
        return grid, "exact"
    return None, ""


def _pictures(scene, outdir) -> list[str]:
    """The DEM field beside the reference's and the error at the elements, per field point and field
    (:func:`workbench.render.compare`)."""
    import pyvista as pv

    from dem.io import load_arrays

    from .. import render

    folder = outdir / "fields"
    points = [p for p in sorted(scene.field_points()) if (folder / f"{dem_stem(scene, *p)}.npz").is_file()]
    if not points:
        return []
    why = render.available()
    if why is not None:
        return ["## Fields", "", f"The field pictures were skipped: {why}.", ""]
    reference, refname = _reference_dataset(scene, folder)
    lo, hi = (np.asarray(v, float) for v in scene.container().bounds)
    out = ["## Fields", "",
           f"Each picture: the DEM elements coloured by their value, the reference ({refname or 'none'}) on the "
           "same colour scale from the same camera, and DEM minus reference at each element (a diverging scale "
           "symmetric about zero).  The solid is cut through its centre across its thinnest extent.", ""]
    for m, n, s in points:
        stem = dem_stem(scene, m, n, s)
        _, a = load_arrays(folder / f"{stem}.npz")
        err = pv.read(folder / f"{stem}_error.vtp") if (folder / f"{stem}_error.vtp").is_file() else None
        for f in scene.fields:
            if f not in a:
                continue
            ref, e = None, None
            if reference is not None and f in reference.point_data:
                ref = reference
                ref.set_active_scalars(f)
                if err is not None and f"{f}_error" in err.point_data:
                    e = np.asarray(err[f"{f}_error"], float)
                else:  # the reference sampled at the element centres
                    e = render.error_at(a["x"], a[f], ref, f)
            png = f"field_{f}_{m}.png"
            draw(render.compare, outdir / png, a["x"], a["r"], a[f], LABELS.get(f, f), reference=ref, error=e,
                 title=f"{m}, N {n}, seed {s}", names=("DEM", refname or "reference"), lo=lo, hi=hi)
            out += [f"![{f}, {m}]({png})", ""]
    return out


def _pvd(folder: Path, stem: str, files: list[str]) -> str:
    """A ParaView collection ``<stem>.pvd`` of ``files`` (one part each): open it and every one is loaded."""
    from common.files import atomic_write_text

    parts = "".join(f'    <DataSet part="{k}" file="{f}"/>\n' for k, f in enumerate(files))
    atomic_write_text(folder / f"{stem}.pvd", '<?xml version="1.0"?>\n<VTKFile type="Collection" version="0.1">\n'
                      f"  <Collection>\n{parts}  </Collection>\n</VTKFile>\n")
    return f"{stem}.pvd"


def _files(scene, outdir) -> list[str]:
    """The pictures, then the ParaView files: per field point a ``.pvd`` that loads the DEM elements, their
    bonds, the error at the elements and the FEM field together."""
    out = _pictures(scene, outdir)
    folder = outdir / "fields"
    if not folder.is_dir():
        return out
    from .points import fem_stem

    ref = field_reference(scene)
    fem = f"{fem_stem(scene, *ref)}.vtu" if ref is not None else None
    collections = []
    for m, n, s in sorted(scene.field_points()):
        stem = dem_stem(scene, m, n, s)
        files = [f for f in (f"{stem}.vtp", f"{stem}_bonds.vtp", f"{stem}_error.vtp", fem)
                 if f is not None and (folder / f).is_file()]
        if files:
            collections.append((_pvd(folder, stem, files), files))
    if not collections:
        return out
    return out + ["## Files for ParaView", "",
                  "Not committed; the runner writes them at the case's field points.  Open the `.pvd` of a "
                  "point: it loads the DEM elements (`<point>.vtp`: vertices with `radius`, the fields and the "
                  "current through each element; Glyph -> Sphere, scale by `radius`, factor 2 draws the spheres: "
                  "the glyph has radius 0.5), "
                  "their bonds (`_bonds.vtp`, lines), the error at each element (`_error.vtp`: DEM value, the "
                  "reference's at its centre, their difference) and the FEM field (`.vtu`: a P2 field on "
                  "second-order tetrahedra, a P1 field on linear ones).", ""] \
        + [f"- `fields/{pvd}`: " + ", ".join(f"`{f}`" for f in files) for pvd, files in collections] + [""]
