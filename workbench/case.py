"""What a validation case declares, and the rows it returns: the contract between a case and the workbench.

:class:`Case` declares, with a default and a docstring each, every attribute and method the runner, the
report and the command line read: what a case is (``name``, ``title``, ``description``, ``physics``,
``material``), its default sweep (``sizes``, ``seeds``, ``models``), one sweep point (:meth:`Case.run_point`),
its numerical reference (``references``, :meth:`Case.run_reference`, :meth:`Case.reference_values`), what
needs every point at once (:meth:`Case.assemble`), its report (``paper``, ``paper_note``,
:meth:`Case.report_sections`, ``report_all_models``), the points whose fields are written (``field_point``,
``field_reference``, ``every_point_fields``), the warm-up size (``warm_n``) and a check before any work
(:meth:`Case.check`).

A row is a measured quantity ``{"quantity", "value", "reference", "n_elements", ...}`` (:func:`row`); the
runner adds the sweep columns and fills ``reference`` and ``rel_error`` from the case's numerical reference
when it assembles ``results.csv`` (DEM points never wait for the FEM).

Built-in cases and scenes subclass :class:`Case`.  A user's own case is any ``.py`` file defining ``CASE``,
run by ``python -m cases run path/to/file.py`` through the same runner and report: a subclass, or any object
with ``name`` and ``run_point`` (:func:`as_case` answers every attribute it lacks with the default).
"""

from __future__ import annotations

import math

import numpy as np

from materials import Material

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


#: elements of the warm-up run before a process's first point of a model is timed (:attr:`Case.warm_n`)
WARM_N = 300


class Case:
    """A validation case: what the runner, the report and the command line read, each with its default.

    Subclass it and set what differs from the defaults; :meth:`run_point` is the one method every case
    writes.  Attributes are read, never set, by the workbench (a class attribute or a property will do).
    """

    #: identifier: the report folder ``reports/<name>``, the cache's key
    name: str = ""
    #: the report's heading
    title: str = ""
    #: the physics and the reference, in Markdown, for the report
    description: str = ""
    #: the physics the case needs, e.g. ``{"electrical"}`` or ``{"electrical", "thermal"}``: nothing else is computed
    physics: frozenset = frozenset({"electrical"})
    #: the material, SI (a :class:`materials.Material`): none is assumed, a case that computes with one sets it
    #: (reading it unset raises, naming the case)
    @property
    def material(self) -> Material:
        raise AttributeError(f"case {self.name!r} declares no material: set its material (a materials.Material, "
                             "e.g. materials.STEEL_304L); none is assumed")
    #: the default sweep: element counts, packing seeds, conductance models
    sizes: tuple = ()
    seeds: tuple = (1, 2, 3)
    models: tuple = ("dem-paper",)
    #: the models among ``models`` the case computes itself (another code's results read from files), not
    #: conductance models of :mod:`dem.models`
    own_models: tuple = ()
    #: the paper's figures, ``{quantity: {n: [error per packing, as a fraction]}}``: each quantity listed gets an
    #: error table, a convergence plot and a trade plot (may be empty)
    paper: dict = {}
    #: one line the report prints under the paper's figures: where they come from, what the target is
    paper_note: str = ""
    #: the FEM points of the numerical reference, ``(model, h [m])``, e.g. ``("fem-p2", 0.2e-3)``; () for none
    references: tuple = ()
    #: ``(model, n, seed)`` of the DEM point whose field files (``.vtp``) are written for ParaView; None: none
    field_point: tuple | None = None
    #: ``(model, h [m])`` of the reference point whose field files are written; None: none
    field_reference: tuple | None = None
    #: whether every point writes its field files (a scene: its arrays feed the whole-field comparison)
    every_point_fields: bool = False
    #: whether :meth:`report_sections` gets every DEM model's rows (it compares them itself) rather than the
    #: first model's only
    report_all_models: bool = False
    #: elements of the warm-up run before the first timed point of each model in a process (0: none; the
    #: runner takes at most half the point's own count)
    warm_n: int = WARM_N

    def run_point(self, model: str, n: int, seed: int, artifacts=None) -> list[dict]:
        """One sweep point, pure (no shared state): ``model`` at ``n`` target elements and packing ``seed``; its
        rows (:func:`row`).  ``artifacts``: a folder for the point's field files, or None (write none)."""
        raise NotImplementedError(f"case {self.name!r} defines no run_point")

    def point_inputs(self, model: str, n: int, seed: int) -> str:
        """A fingerprint of the files the DEM point reads ("" for none): a cached point whose fingerprint differs
        is computed again."""
        return ""

    def finest_reference(self) -> tuple | None:
        """``(model, h [m])``: the finest mesh of the last reference model (the one the reference values come
        from; its profiles are the ones a report draws), or None without references."""
        if not self.references:
            return None
        model = self.references[-1][0]
        return model, min(h for m, h in self.references if m == model)

    def run_reference(self, model: str, h: float, artifacts=None) -> list[dict]:
        """One reference point: ``model`` (``fem-p1``, ``fem-p2``) at mesh size ``h`` [m]; rows with
        ``n_elements`` the degrees of freedom.  Only for a case with :attr:`references`."""
        raise NotImplementedError(f"case {self.name!r} declares no FEM reference")

    def reference_values(self, ref_df) -> dict:
        """The value each row of a quantity is compared with, from the reference points' rows ``ref_df``.

        Per scalar quantity (:mod:`workbench.quantities`), the Richardson extrapolation of the finest three
        meshes of the last model of :attr:`references` (its estimated error recorded as the quantity
        ``<quantity>:reference_error``, and beside it, where the same three meshes converge monotonically, the
        grid convergence index of the finest, relative, as ``<quantity>:reference_gci``:
        :func:`fem_reference.refinement.gci`); where the last two differences do not shrink (by :data:`SHRINK`:
        not yet asymptotic) or vanish (a value imposed by a boundary condition), the finest value itself, its
        estimated error the largest of those differences, and no GCI.
        """
        from fem_reference import refinement_study
        from fem_reference.refinement import gci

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
                try:
                    out[quantities.reference_gci(quantity)] = float(gci(h, v).gci)
                except ValueError:  # oscillating, or no positive observed order: no GCI, said by its absence
                    pass
            else:
                out[quantity] = float(v[-1])
                dofs = g.n_elements.to_numpy()[-3:] if "n_elements" in g else np.arange(len(v))
                if len(v) >= 2 and len(set(dofs.tolist())) < len(dofs):  # the same mesh twice: no estimate at
                    out[quantities.reference_error(quantity)] = float("nan")  # all, rather than a zero
                elif len(v) >= 2:
                    out[quantities.reference_error(quantity)] = float(np.max(np.abs(np.diff(v))))
        return out

    def assemble(self, df, out):
        """After the sweep, the references filled: what needs every point at once (a scene's whole-field
        comparison), given ``results.csv``'s rows ``df`` and the output folder ``out``; the rows to write.
        Default: ``df`` as it is."""
        return df

    def assemble_point(self, out, key: str) -> None:
        """What :meth:`assemble` will do with one DEM point, done as soon as the point is stored (its rows in
        ``<out>/cache/<key>.csv``) and every reference point of the sweep is: the runner calls it in a thread
        while its workers compute the other points, and :meth:`assemble` then finds the work cached in ``out``
        (a scene: the point's field comparison).  Only an early start: whatever it leaves undone or fails at,
        :meth:`assemble` does (and raises).  Default: nothing."""

    def report_sections(self, df, outdir) -> str:
        """The case's own Markdown for its report (plots, diagnostics), written into ``outdir``; default none."""
        return ""

    def check(self) -> None:
        """What the command line checks before any work (a scene: its CAD model); a ValueError if the case
        cannot run.  Default: nothing to check."""


class _Completed(Case):
    """A case object that does not derive from :class:`Case`, seen through the contract: each attribute is
    the object's own where it has it, the default of :class:`Case` otherwise."""

    def __init__(self, case):
        object.__setattr__(self, "_case", case)

    def __getattribute__(self, name: str):
        if name.startswith("__") or name == "_case":
            return object.__getattribute__(self, name)
        case = object.__getattribute__(self, "_case")
        try:
            return getattr(case, name)
        except AttributeError:
            return object.__getattribute__(self, name)

    def __setattr__(self, name: str, value) -> None:
        setattr(self._case, name, value)

    def __reduce__(self):
        return as_case, (self._case,)

    def __repr__(self) -> str:
        return repr(self._case)


def as_case(obj) -> Case:
    """``obj`` as a :class:`Case`: itself when it derives from Case, else a view of it that answers every
    attribute of the contract it lacks with the default (a user's ``CASE`` of any class).

    Raises
    ------
    ValueError
        When ``obj`` has no ``run_point`` method: not a case.
    """
    if isinstance(obj, Case):
        return obj
    if not callable(getattr(obj, "run_point", None)):
        raise ValueError(f"expected a case (an object with run_point), got {type(obj).__name__}")
    return _Completed(obj)
