"""Compare two runs of the reports: the same rows, the same numbers (wall times aside).

``python -m cases compare OLD NEW`` reads ``OLD/<case>/results.csv`` and ``NEW/<case>/results.csv`` for every
case present in either and reports, per case, the rows only one side has and the largest difference of
``value``, ``reference`` and ``rel_error`` over the rows both have: relative for values and references,
absolute for ``rel_error`` (already a fraction) and for the quantities that are residuals of a solve.
Timings (the ``wall_s`` column and the quantities that are wall times) are not compared.  Exit status 1 when a
difference exceeds ``--rtol`` or a row is missing, so that a refactoring can be checked against the numbers it
must not change.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pandas as pd

#: quantities that are wall times [s]: they differ from run to run
TIMING_PREFIXES = ("stage_s@", "run_s", "mechanics_solve_s_per_", "electrical_solve_s_per_")
#: the columns compared
COMPARED = ("value", "reference", "rel_error")
#: columns that are neither compared nor part of a row's identity
IGNORED = ("wall_s", "n_elements")
#: quantities that are themselves relative residuals or errors (fractions): compared with an absolute
#: tolerance, as ``rel_error`` is; the residuals of a solve (round-off) by their value only
RESIDUALS = ("kcl_residual", "energy_error", "energy_imbalance")
FRACTIONS = RESIDUALS + ("time_error", "stability:time_error")
#: significant digits of the numeric identity columns (a coordinate such as the twist at which a rod is cut
#: comes out of a solve and carries its tolerance)
KEY_DIGITS = 6


def _rows(path: Path) -> pd.DataFrame:
    df = pd.read_csv(path)
    df = df[~df.quantity.astype(str).str.startswith(TIMING_PREFIXES)]
    key = [c for c in df.columns if c not in COMPARED + IGNORED]
    for c in key:
        if pd.api.types.is_float_dtype(df[c]):
            df[c] = df[c].map(lambda v: float(f"{v:.{KEY_DIGITS}g}"))
    df = df.assign(_k=df.groupby(key, dropna=False).cumcount())  # repeated keys: matched in order
    return df.set_index(key + ["_k"])


def _scale(df: pd.DataFrame, col: str) -> pd.Series:
    """The size a difference in ``col`` is measured against, per row: the largest ``|col|`` of that quantity
    in that point (a value that passes through zero, such as a rise at t = 0 or the stress once a rod is cut,
    is held to the precision of the rest of its history), or, for a ``<q>:reference_error`` estimate, the
    reference value of ``<q>`` itself."""
    point = ["case", "model", "n_target", "seed", "quantity"]
    v = df[col].abs().where(np.isfinite(df[col]))
    scale = v.groupby([df.index.get_level_values(k) for k in point], dropna=False).transform("max")
    q = pd.Series(df.index.get_level_values("quantity"), index=df.index)
    est = q.str.endswith(":reference_error")
    if est.any():
        ref = df[df.index.get_level_values("model") == "reference"]
        base = dict(zip(ref.index.get_level_values("quantity"), ref["value"].abs(), strict=True))
        scale[est] = q[est].str.removesuffix(":reference_error").map(base).to_numpy(float)
    return scale


def _diff(a: pd.Series, b: pd.Series, scale: np.ndarray) -> np.ndarray:
    """``|a - b| / scale``; 0 for equal values, two NaNs or the same infinity; inf where only one side is
    NaN."""
    a, b = a.to_numpy(float), b.to_numpy(float)
    both_nan = np.isnan(a) & np.isnan(b)
    same_inf = np.isinf(a) & np.isinf(b) & (np.sign(a) == np.sign(b))
    with np.errstate(invalid="ignore", divide="ignore"):
        d = np.abs(a - b) / np.maximum(scale, np.maximum(np.abs(a), np.abs(b)))
    d = np.where(a == b, 0.0, d)
    d = np.where(both_nan | same_inf, 0.0, d)
    return np.where(np.isnan(d), np.inf, d)


def compare_case(old: Path, new: Path) -> dict:
    """``{"only_old", "only_new", "common", "max_rel", "worst"}`` for two ``results.csv`` files."""
    a, b = _rows(old), _rows(new)
    common = a.index.intersection(b.index)
    worst, max_rel = None, 0.0
    quantity = common.get_level_values("quantity")
    residual, fraction = quantity.str.startswith(RESIDUALS), quantity.str.startswith(FRACTIONS)
    for col in COMPARED:
        if col not in a or col not in b:
            continue
        keep = ~residual if col != "value" else np.ones(len(common), dtype=bool)
        # rel_error is already a fraction, and residuals are relative by definition: absolute differences
        scale = np.where(fraction | (col == "rel_error"), 1.0, _scale(a, col).loc[common].to_numpy(float))
        d = _diff(a.loc[common, col], b.loc[common, col], np.nan_to_num(scale, nan=0.0)) * keep
        if len(d) and d.max() > max_rel:
            k = int(np.argmax(d))
            max_rel = float(d[k])
            worst = (col, common[k], float(a.loc[common[k], col]), float(b.loc[common[k], col]))
    return {"only_old": len(a.index.difference(b.index)), "only_new": len(b.index.difference(a.index)),
            "common": len(common), "max_rel": max_rel, "worst": worst}


def compare(old_dir, new_dir, rtol: float = 1e-9, allow_new: bool = False) -> tuple[bool, str]:
    """Compare every ``<case>/results.csv`` under two report folders; ``(all within rtol, text table)``.

    ``allow_new``: rows (and cases) only the new side has are listed but do not count against it (a change that
    adds quantities and must keep the old ones)."""
    old_dir, new_dir = Path(old_dir), Path(new_dir)
    names = sorted({p.parent.name for d in (old_dir, new_dir) for p in d.glob("*/results.csv")})
    if not names:
        raise FileNotFoundError(f"no <case>/results.csv under {str(old_dir)!r} or {str(new_dir)!r}")
    lines = ["| case | rows compared | only in old | only in new | max relative difference | worst |",
             "|---|---|---|---|---|---|"]
    ok = True
    for name in names:
        o, n = old_dir / name / "results.csv", new_dir / name / "results.csv"
        if not (o.is_file() and n.is_file()):
            lines.append(f"| {name} | - | {'missing' if not o.is_file() else ''} | "
                         f"{'missing' if not n.is_file() else ''} | - | |")
            ok &= allow_new and not o.is_file()  # a case only the new side has
            continue
        r = compare_case(o, n)
        worst = "" if r["worst"] is None or r["max_rel"] == 0 else \
            f"{r['worst'][0]} of {r['worst'][1][:-1]}: {r['worst'][2]:.12g} vs {r['worst'][3]:.12g}"
        lines.append(f"| {name} | {r['common']} | {r['only_old']} | {r['only_new']} | {r['max_rel']:.1e} | "
                     f"{worst} |")
        ok &= r["only_old"] == 0 and (allow_new or r["only_new"] == 0) and r["max_rel"] <= rtol
    return ok, "\n".join(lines)
