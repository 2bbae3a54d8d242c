"""What a validation case declares, and the rows it returns.

A case is an object with

- ``name``, ``title``, ``description`` (the physics and the reference, for the report);
- ``physics``: the set of physics it needs, e.g. ``{"electrical"}`` or ``{"electrical", "thermal"}``;
  the runner and the engines compute nothing else;
- ``material``: a :class:`materials.Material` (SI);
- ``sizes``, ``seeds``, ``models``: the default sweep (element counts x packing seeds x conductance models);
- ``run_point(model, n, seed, artifacts=None) -> list[dict]``: one sweep point, pure (no shared state), each
  row a measured quantity ``{"quantity", "value", "reference", "n_elements", ...}``; when ``artifacts`` is a
  folder, the point also writes its field files there (``.vtp``);
- ``paper``: the paper's figures, ``{quantity: {n: [error per packing, as a fraction]}}`` (may be empty);
- optionally ``report_sections(df, outdir) -> str``: case-specific Markdown (plots, diagnostics);
- optionally a numerical reference: ``references``, a tuple of ``(model, h [m])`` FEM points (e.g.
  ``("fem-p2", 0.2e-3)``), computed by ``run_reference(model, h, artifacts=None) -> list[dict]`` (rows with
  ``n_elements`` = degrees of freedom), and ``reference_values(ref_df) -> {quantity: value}``, the value each
  DEM (and FEM) row of that quantity is compared with.  The default takes, per scalar quantity
  (:mod:`workbench.quantities`), the Richardson extrapolation of the finest three meshes of the last model listed
  (its estimated error is recorded as the quantity ``<quantity>:reference_error``); where the last two
  differences do not shrink (not yet asymptotic: a singular edge the meshes do not resolve, a value that
  depends on how a region cuts the cells) or vanish (a value imposed by a boundary condition), the finest value
  itself, its estimated error the largest of those differences;
- optionally ``assemble(df, out) -> df``: what needs every point at once, after the references are filled
  (a scene's whole-field comparison).  DEM points never wait
  for the FEM: the runner fills ``reference`` and ``rel_error`` when it assembles ``results.csv``.

Built-in cases subclass :class:`Case`; a user's own case is any ``.py`` file defining ``CASE`` with these
attributes, run by ``python -m cases run path/to/file.py`` through the same runner and report.
"""

from __future__ import annotations

import math

import numpy as np

from materials import STEEL_304L, Material

from . import quantities

COLUMNS = ["case", "model", "n_target", "n_elements", "seed", "quantity", "value", "reference", "rel_error",
           "wall_s"]


def row(quantity: str, value: float, reference: float | None = None, **extra) -> dict:
    """One tidy row; ``rel_error = (value - reference) / reference`` when a reference is given."""
    ref = float("nan") if reference is None else float(reference)
    rel = (value - ref) / ref if (reference is not None and ref != 0 and math.isfinite(value)) else float("nan")
    return {"quantity": quantity, "value": float(value), "reference": ref, "rel_error": rel, **extra}


def refer(rows: list[dict], references: dict) -> list[dict]:
    """Give the rows of each quantity in ``references`` that reference (and its ``rel_error``)."""
    for r in rows:
        if r["quantity"] in references:
            r.update(row(r["quantity"], r["value"], references[r["quantity"]],
                         **{k: v for k, v in r.items() if k not in ("quantity", "value", "reference", "rel_error")}))
    return rows


#: Richardson only where the last difference is at most this share of the one before: near 1 the observed
#: order tends to 0 and the extrapolation q + d / (r^p - 1) explodes (a quantity quantised by the time step,
#: equal differences to round-off, once extrapolated to -1e11); no reference of the built-in cases lies there
SHRINK = 0.8


class Case:
    """Base class of the built-in cases (attributes documented in the module docstring)."""

    name = ""
    title = ""
    description = ""
    physics: frozenset = frozenset({"electrical"})
    material: Material = STEEL_304L
    sizes: tuple = ()
    seeds: tuple = (1, 2, 3)
    models: tuple = ("dem-paper",)
    paper: dict = {}
    field_point: tuple | None = None  # (model, n, seed) whose fields are written for ParaView

    def run_point(self, model: str, n: int, seed: int, artifacts=None) -> list[dict]:
        raise NotImplementedError

    references: tuple = ()

    def run_reference(self, model: str, h: float, artifacts=None) -> list[dict]:
        raise NotImplementedError(f"case {self.name!r} declares no FEM reference")

    def reference_values(self, ref_df) -> dict:
        """Per quantity: Richardson extrapolation over the finest 3 meshes of the last reference model."""
        from fem_reference import refinement_study

        out = {}
        if ref_df is None or ref_df.empty:
            return out
        model = self.references[-1][0]
        d = quantities.scalar(ref_df[ref_df.model == model])
        for quantity, g in d.groupby("quantity"):
            g = g[np.isfinite(g.value)].sort_values("h_m", ascending=False)
            if g.empty:
                continue
            h, v = g.h_m.to_numpy()[-3:], g.value.to_numpy()[-3:]
            try:
                study = refinement_study(h, v) if len(g) >= 3 else None
            except ValueError:  # two meshes agree exactly (a value the boundary condition imposes): no rate
                study = None
            if study is not None and abs(v[2] - v[1]) > SHRINK * abs(v[1] - v[0]):
                study = None  # the differences do not shrink (enough): not asymptotic, no extrapolation
            if study is not None:
                out[quantity] = float(study.extrapolated)
                out[quantities.reference_error(quantity)] = float(study.error_estimate)
            else:
                out[quantity] = float(v[-1])
                if len(v) >= 2:
                    out[quantities.reference_error(quantity)] = float(np.max(np.abs(np.diff(v))))
        return out

    def report_sections(self, df, outdir) -> str:
        return ""
