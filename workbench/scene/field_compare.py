"""The whole field, DEM against FEM: what a scene adds to ``results.csv`` once every point is done.

For each DEM point, the element values (potential, temperature rise) are compared with the FEM's field
reference (the finest mesh of the highest order, ``workbench.scene.points.field_reference``) evaluated at the
element centres, or with the exact field where a scene knows it (``Scene.exact_fields``: the built-in rods):

- ``<field>@field_L2``: ``sqrt(sum_i w_i e_i^2 / sum_i w_i) / scale``, ``w_i`` the element volumes of the model
  (``graph.volume_m3``), ``e_i = u_i - u_FEM(x_i)``;
- ``<field>@field_max``: ``max_i |e_i| / scale``;

with ``scale`` the FEM's potential range (the applied voltage) for the potential, and the FEM's maximum rise for
the temperature rise.  Both are errors themselves: ``value`` and ``rel_error`` are the norm, ``reference``
is empty.  ``<field>@field_L2:reference_error`` (model ``reference``) is the same norm between the two finest
FEM meshes at the same centres: the reference's own error, an upper estimate.  Element centres the FEM mesh
does not hold (beyond a faceted surface) are left out and counted (``field_points_outside``).  At the
scene's field points ``fields/<point>_error.vtp`` holds the DEM values, the FEM values and their difference
for ParaView.

Series get their references here too: ``profile:`` rows from the FEM along the line (interpolated at the
bin centres), ``history:`` rows from the FEM's history (at the same times), where a row has none of its own.
"""

from __future__ import annotations

import functools
import hashlib
from pathlib import Path

import numpy as np
import pandas as pd

from common.files import atomic_write_text
from dem.io import load_arrays, write_vtp

from .. import quantities
from ..case import COLUMNS
from ..kinds import dem_rows
from .points import dem_stem, fem_stem, field_reference

NORMS = ("field_L2", "field_max")


def _fem_field(scene, folder: Path, model: str, h: float):
    """``(basis, {field: dofs})`` of a FEM point that wrote its field, or None; ``basis()`` loads its mesh and
    basis when first called (a report whose comparisons are all cached loads no mesh)."""
    from fem_reference import load_field

    stem = fem_stem(scene, model, h)
    mesh, arrays = folder / f"{stem}.msh", folder / f"{stem}_fem.npz"
    if not (mesh.is_file() and arrays.is_file()):
        return None
    meta, dofs = load_arrays(arrays)
    order, bodies = int(meta["order"]), scene.bodies if scene.regions is None else None

    @functools.cache
    def basis():
        return load_field(mesh, order, bodies)[1]

    return basis, dofs


def norms(u: np.ndarray, ref: np.ndarray, w: np.ndarray, scale: float) -> tuple[float, float, int]:
    """``(L2, max, points left out)`` of ``u - ref`` over the finite pairs, weights ``w``, relative to ``scale``."""
    ok = np.isfinite(u) & np.isfinite(ref)
    if not ok.any():
        return float("nan"), float("nan"), int(len(u))
    e = u[ok] - ref[ok]
    return (float(np.sqrt(np.sum(w[ok] * e * e) / np.sum(w[ok])) / scale), float(np.max(np.abs(e)) / scale),
            int(np.sum(~ok)))


def _reference_field(scene, folder: Path):
    """What the DEM fields are compared with: ``(evaluate, check, scale, stamp)``, ``evaluate(x) -> {field: values
    at x}``, ``check`` the same for the second finest mesh (or None), ``scale`` per field, ``stamp`` the time the
    reference was written (a cached comparison older than it is redone); None when there is none yet."""
    from fem_reference import field_values

    if scene.knows_exact_field:
        applied = [e.potential_V for e in scene.electrodes.values() if not e.driven]
        scale = {"potential_V": float(np.ptp(applied))} if applied else {}  # (a manufactured scene: its range)
        scale.update({f: float(abs(v)) for f, v in scene.exact_scales().items()})
        return scene.exact_fields, None, scale, 0.0
    ref = field_reference(scene)
    if ref is None:
        return None
    field = _fem_field(scene, folder, *ref)
    if field is None:
        return None
    basis, dofs = field
    same = sorted(h for m, h in scene.references if m == ref[0])
    check = _fem_field(scene, folder, ref[0], same[1]) if len(same) > 1 else None

    seen = {}  # the models of a size and seed share their packing: its centres are located in a mesh once

    def evaluate(x, basis=basis, dofs=dofs):
        key = (id(basis), hashlib.sha1(np.ascontiguousarray(x, dtype=float).tobytes()).hexdigest())
        if key not in seen:
            seen[key] = field_values(basis(), dofs, x, outside="nan")
        return seen[key]

    scale = {"potential_V": float(np.nanmax(dofs["potential_V"]) - np.nanmin(dofs["potential_V"]))}
    if "temperature_rise_K" in dofs:
        scale["temperature_rise_K"] = float(np.nanmax(np.abs(dofs["temperature_rise_K"])))
    return (evaluate, None if check is None else (lambda x, c=check: evaluate(x, *c)), scale,
            (folder / f"{fem_stem(scene, *ref)}_fem.npz").stat().st_mtime)


def _own_error(frame: pd.DataFrame, estimate: dict) -> pd.DataFrame:
    """``frame`` without its reference-error rows, whose values go into ``estimate`` (the largest per field): the
    FEM field's own error is reported once, as the reference's row, however many points came from the cache."""
    p = quantities.parsed(frame.quantity)
    own = p.estimate.to_numpy(dtype=bool)
    for f, v in zip(p.figure[own], frame.value[own], strict=True):
        estimate[f] = max(estimate.get(f, 0.0), float(v))
    return frame[~own]


def _source(scene, folder: Path):
    """:func:`_reference_field` of ``folder``, made once while its reference stays the same file: the comparisons
    of one sweep made as its points are stored (:func:`compare_point`) and at its end (:func:`assemble`) share
    its mesh and its located centres."""
    source = _reference_field(scene, folder)
    if source is None:
        _SOURCES.pop(str(folder), None)
        return None
    kept = _SOURCES.get(str(folder))
    if kept is not None and kept[0] == (scene.name, source[3]):
        return kept[1]
    _SOURCES[str(folder)] = ((scene.name, source[3]), source)
    return source


_SOURCES: dict = {}


def _cached_frame(out: Path, stem: str, arrays: Path, ref_mtime: float) -> Path | None:
    """The cached comparison of point ``stem``, if it is newer than the point's arrays and the reference."""
    cached = out / "cache" / f"field_{stem}.csv"
    if cached.is_file() and (not arrays.is_file() or cached.stat().st_mtime >= max(arrays.stat().st_mtime,
                                                                                   ref_mtime)):
        return cached
    return None


def _compare(scene, out: Path, p, wall: float, source) -> pd.DataFrame | None:
    """The comparison rows of DEM point ``p`` (model, n_target, seed, n_elements), cached in
    ``cache/field_<stem>.csv`` (and, at a field point, its ``fields/<stem>_error.vtp``); None when the point
    kept no arrays to compare."""
    folder = out / "fields"
    evaluate, check, scale, _ = source
    fields = [f for f in scene.fields if scale.get(f, 0) > 0]
    stem = dem_stem(scene, p.model, p.n_target, p.seed)
    arrays = folder / f"{stem}.npz"
    if not arrays.is_file():
        return None  # a point cached before its arrays were kept: rerun it with --force for its field norms
    _, a = load_arrays(arrays)
    if not {"x", "r", "volume_m3"} <= set(a):
        return None  # written by another version of the point: rerun it with --force for its field norms
    recs, err_fields, outside = [], {}, 0
    values = evaluate(a["x"])
    checks = check(a["x"]) if check is not None else {}
    for f in fields:
        if f not in a:
            continue
        v = values[f]
        l2, mx, _ = norms(a[f], v, a["volume_m3"], scale[f])  # (floating elements, NaN, are left out too)
        outside = max(outside, int(np.sum(~np.isfinite(v))))
        recs += [{"quantity": quantities.name(f, at="field_L2"), "value": l2, "rel_error": l2},
                 {"quantity": quantities.name(f, at="field_max"), "value": mx, "rel_error": mx}]
        err_fields[f] = v
        if f in checks:  # the reference's own error at these centres, kept with the point (and its cache)
            recs.append({"quantity": quantities.reference_error(quantities.name(f, at="field_L2")),
                         "value": norms(checks[f], v, a["volume_m3"], scale[f])[0]})
    recs.append({"quantity": "field_points_outside", "value": float(outside)})
    frame = pd.DataFrame(recs).assign(case=scene.name, model=p.model, n_target=p.n_target, seed=p.seed,
                                      n_elements=p.n_elements, reference=np.nan)
    frame["wall_s"] = np.where(frame.quantity.str.contains("@field_"), wall, np.nan)
    frame = frame.reindex(columns=COLUMNS)
    atomic_write_text(out / "cache" / f"field_{stem}.csv", frame.to_csv(index=False, float_format="%.12g"))
    if (p.model, p.n_target, p.seed) in scene.field_points():
        data = {"radius": a["r"]}
        for f, v in err_fields.items():
            data.update({f: a[f], f"{f}_fem": v, f"{f}_error": a[f] - v})
        write_vtp(folder / f"{stem}_error.vtp", a["x"], point_data=data)
    return frame


def _dem_points(df: pd.DataFrame) -> pd.DataFrame:
    return df[dem_rows(df)][["model", "n_target", "seed", "n_elements"]].drop_duplicates(["model", "n_target", "seed"])


def _wall(df: pd.DataFrame, p) -> float:
    return df[(df.model == p.model) & (df.n_target == p.n_target) & (df.seed == p.seed)].wall_s.max()


def compare_point(scene, out, key: str) -> None:
    """What :func:`assemble` computes for the DEM point cached as ``<out>/cache/<key>.csv``, computed now and
    cached (the runner calls it as the point is stored, once the sweep's reference points are: a thread here
    while the workers compute the others); nothing if there is no reference yet or it is cached already.  The
    same rows as :func:`assemble` makes at the end."""
    out = Path(out)
    source = _source(scene, out / "fields")
    if source is None:
        return
    df = pd.read_csv(out / "cache" / f"{key}.csv")
    for p in _dem_points(df).itertuples():
        stem = dem_stem(scene, p.model, p.n_target, p.seed)
        if _cached_frame(out, stem, out / "fields" / f"{stem}.npz", source[3]) is None:
            _compare(scene, out, p, _wall(df, p), source)


def assemble(scene, df: pd.DataFrame, out) -> pd.DataFrame:
    out = Path(out)
    folder = out / "fields"
    df = _series_references(scene, df)
    source = _source(scene, folder)
    _SOURCES.pop(str(folder), None)  # (the sweep's last use: its mesh and located centres let go after this)
    if source is None:
        return df
    rows, estimate = [], {}
    for p in _dem_points(df).itertuples():
        stem = dem_stem(scene, p.model, p.n_target, p.seed)
        cached = _cached_frame(out, stem, folder / f"{stem}.npz", source[3])
        frame = pd.read_csv(cached) if cached is not None else _compare(scene, out, p, _wall(df, p), source)
        if frame is not None:
            rows.append(_own_error(frame, estimate))
    extra = [pd.DataFrame([{"case": scene.name, "model": "reference", "n_target": 0, "n_elements": 0, "seed": 0,
                            "quantity": quantities.reference_error(quantities.name(f, at="field_L2")), "value": e}
                           for f, e in estimate.items()])] if estimate else []
    if rows or extra:
        df = pd.concat([df, *rows, *extra], ignore_index=True)
    return df


def _series_references(scene, df: pd.DataFrame) -> pd.DataFrame:
    """Reference values of ``profile:`` rows (the FEM along the line) and ``history:`` rows (the FEM's history
    of the same quantity), where a row has none of its own."""
    ref = field_reference(scene) if scene.references else None
    if not scene.references:
        return df
    model = scene.references[-1][0]
    h = ref[1] if ref else min(hh for m, hh in scene.references if m == model)
    fem = df[(df.model == model) & np.isclose(df.get("h_m", pd.Series(np.nan, index=df.index)), h, rtol=1e-9, atol=0)]
    df = df.copy()
    for coord, family in (("s_m", "profile"), ("t_s", "history")):
        if coord not in df:
            continue
        fam = quantities.parsed(df.quantity).family == (family,)
        for q in df[fam].quantity.unique():
            f = fem[fem.quantity == q].dropna(subset=[coord, "value"]).sort_values(coord)
            if len(f) < 2:
                continue
            sel = fam & (df.quantity == q) & dem_rows(df) & df.reference.isna()
            r = np.interp(df.loc[sel, coord].to_numpy(float), f[coord].to_numpy(float), f.value.to_numpy(float),
                          left=np.nan, right=np.nan)
            df.loc[sel, "reference"] = r
            with np.errstate(divide="ignore", invalid="ignore"):
                df.loc[sel, "rel_error"] = np.where(r != 0, (df.loc[sel, "value"].to_numpy(float) - r) / r, np.nan)
    return df
