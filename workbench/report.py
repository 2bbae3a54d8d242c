"""Reports: ``report.md`` with the error table laid out like the paper's, and the convergence plot.

Reads the tidy results of a case (``results.csv``), writes ``report.md`` and PNG plots beside it (drawn by
:mod:`workbench.plots`).  Every report states the command, commit, date and machine that produced it, and
what its points were computed with (:mod:`workbench.provenance`).
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pandas as pd

from common.files import atomic_write_text

from . import plots
from .case import as_case
from .drawing import draw, pictures_in
from .kinds import dem_rows, is_dem, is_fem, packed_rows
from .provenance import duration, points_provenance, read_points, run_provenance

#: relative errors below this are round-off: no convergence rate is fitted to them
ROUND_OFF = 1e-9


def error_table(df: pd.DataFrame, quantity: str, paper: dict | None = None) -> str:
    """Markdown table: rows N (with rbar), columns seeds (signed error %), the paper's errors beside."""
    d = df[(df.quantity == quantity) & dem_rows(df) & packed_rows(df)]
    if d.empty:
        return ""
    seeds = sorted(d.seed.unique())
    rbar = df[df.quantity == "rbar_m"].groupby("n_target").value.mean()
    out = []
    for model, dm in d.groupby("model"):
        head = "| N | rbar (um) | " + " | ".join(f"error seed {s} (%)" for s in seeds) + " | mean abs (%) |"
        sep = "|---" * (3 + len(seeds)) + "|"
        if paper:
            head += " paper (%) |"
            sep += "---|"
        out += [f"**{model}**, `{quantity}`", "", head, sep]
        for n, g in dm.groupby("n_target"):
            errs = [g[g.seed == s].rel_error.mean() for s in seeds]
            line = f"| {n} | {1e6 * rbar.get(n, np.nan):.0f} | " + " | ".join(f"{100 * e:+.2f}" for e in errs)
            line += f" | {100 * _mean_abs(errs):.2f} |"
            if paper:
                p = paper.get(n)
                line += (" " + " / ".join(f"{100 * e:.2f}" for e in p) + " |") if p else " |"
            out.append(line)
        means = dm.groupby("n_target").rel_error.apply(_mean_abs)
        means = means[np.isfinite(means) & (means > 0)]
        if len(means) and means.max() < ROUND_OFF:
            out += ["", f"Every mean |error| is below {ROUND_OFF:g}: round-off, no rate to fit."]
        elif len(means) >= 2:
            k = np.polyfit(np.log(means.index.to_numpy(float)), np.log(means.to_numpy()), 1)[0]
            out += ["", f"Observed rate: mean |error| ~ N^{k:.2f} (least squares over N = "
                    f"{', '.join(str(n) for n in means.index)})."]
        out.append("")
    return "\n".join(out) + "\n"


def _cost_points(df: pd.DataFrame, quantity: str) -> pd.DataFrame:
    """Per model and size: mean, min and max |error| over seeds and mean wall time (DEM), or per mesh
    (reference models: one row per mesh, ``n`` its DOFs)."""
    d = df[(df.quantity == quantity) & df.wall_s.notna() & df.rel_error.notna()]
    d = d.assign(abs_err=d.rel_error.abs())
    key = ["model", "n_target"] + (["h_m"] if "h_m" in d else [])
    return d.groupby(key, dropna=False).agg(err=("abs_err", "mean"), err_min=("abs_err", "min"),
                                            err_max=("abs_err", "max"), wall=("wall_s", "mean"),
                                            n=("n_elements", "mean"), seeds=("abs_err", "size")).reset_index()


def cost_plot(df: pd.DataFrame, quantity: str, path, title: str = "", paper: dict | None = None) -> str:
    """The trade plot of ``quantity`` (:func:`workbench.plots.trade_plot`: |error| against wall time and against
    elements / DOFs, every model side by side) and a Markdown table of the cheapest point reaching 5 %, 2 % and
    1 % for each model."""
    pts = _cost_points(df, quantity)
    if pts.empty:
        return ""
    draw(plots.trade_plot, pts, quantity, path, title, paper)
    lines = ["| model | cheapest point <= 5 % | <= 2 % | <= 1 % |", "|---|---|---|---|"]
    for model, g in pts.groupby("model"):
        lines.append(f"| {model} | " + " | ".join(_cheapest(model, g, lv) for lv in (0.05, 0.02, 0.01)) + " |")
    return "\n".join(lines) + "\n"


def _cheapest(model: str, g: pd.DataFrame, level: float) -> str:
    """The cheapest point (by wall time) of one model whose mean |error| is within ``level``."""
    ok = g[g.err <= level].sort_values("wall")
    unit = "DOFs" if is_fem(model) else "elements"
    return "not reached" if ok.empty else f"{ok.wall.iloc[0]:.3g} s ({ok.n.iloc[0]:.0f} {unit})"


def trade_table(df: pd.DataFrame, quantity: str) -> str:
    """Markdown: every model and size (or mesh) with its cost and its error (mean and range over seeds)."""
    pts = _cost_points(df, quantity)
    if pts.empty:
        return ""
    lines = ["| model | elements / DOFs | h (mm) | wall time (s) | mean abs error (%) | range over seeds (%) |",
             "|---|---|---|---|---|---|"]
    for _, p in pts.sort_values(["model", "n"]).iterrows():
        h = f"{1e3 * p.h_m:.3g}" if "h_m" in p and np.isfinite(p.h_m) else ""
        rng = f"{100 * p.err_min:.2f} - {100 * p.err_max:.2f} ({p.seeds})" if p.seeds > 1 else ""
        lines.append(f"| {p.model} | {p.n:.0f} | {h} | {p.wall:.3g} | {100 * p.err:.3g} | {rng} |")
    return "\n".join(lines) + "\n"


def _mean_abs(errors) -> float:
    """The mean |error| over the finite ones (NaN, without a warning, when none is: no reference)."""
    e = np.abs(np.asarray(errors, dtype=float))
    e = e[np.isfinite(e)]
    return float(e.mean()) if e.size else float("nan")


def write_case_report(case, df: pd.DataFrame, outdir, command: str | None = None, jobs: int = 1) -> Path:
    """``<outdir>/report.md`` of ``case`` from its results ``df``, with its plots beside it; ``command``: the
    command the report says produced it (default: this process's); ``jobs``: processes drawing the pictures
    (:mod:`workbench.drawing`; the same files whichever).  The Markdown is written once every picture is."""
    case, outdir = as_case(case), Path(outdir)
    with pictures_in(jobs):
        parts = _case_parts(case, df, outdir, command)
    path = outdir / "report.md"
    atomic_write_text(path, "\n".join(parts))
    return path


def _case_parts(case, df: pd.DataFrame, outdir: Path, command: str | None) -> list[str]:
    parts = [f"# {case.title or case.name}", "", run_provenance(command) + points_provenance(read_points(outdir)), "",
             (case.description or "").strip(), ""]
    for quantity, paper in (case.paper or {None: None}).items():
        if quantity is None:
            continue
        parts += [f"## Error of `{quantity}` against the reference", "", error_table(df, quantity, paper)]
        if case.paper_note:
            parts += [case.paper_note, ""]
        png = _png_name(quantity, "convergence")
        if plots.has_convergence(df, quantity, paper):
            draw(plots.convergence_plot, df, quantity, outdir / png, paper, title=case.title)
            parts += [f"![convergence]({png})", ""]
        table = cost_plot(df, quantity, outdir / png.replace("convergence_", "cost_"), title=case.title,
                          paper=paper)
        if table:
            parts += [f"### Cost of `{quantity}`: error against wall time and size (DEM seed means; FEM per "
                      "mesh, against the extrapolated reference)", "",
                      f"![cost]({png.replace('convergence_', 'cost_')})", "", table, "",
                      "<details><summary>every point</summary>", "", trade_table(df, quantity), "</details>", ""]
    dem_models = [m for m in dict.fromkeys(df.model) if is_dem(str(m))]
    first = next((m for m in case.models if m in dem_models), dem_models[0] if dem_models else None)
    every_model = case.report_all_models  # a case whose sections compare the models itself
    if len(dem_models) > 1 and not every_model:
        parts += [f"## Details of `{first}`", "", f"The sections below are computed for `{first}`; "
                  f"{', '.join(f'`{m}`' for m in dem_models if m != first)} appear in the tables and plots above.",
                  ""]
    sections = case.report_sections(df if every_model else df[~dem_rows(df) | (df.model == first)], outdir)
    parts.append(sections)
    fields = sorted((outdir / "fields").glob("*.vtp")) if (outdir / "fields").exists() else []
    fields = [f for f in fields if f"`{f.name}`" not in sections]  # those the case's sections list already
    if fields:
        parts += ["## Fields for ParaView", ""] + [f"- `fields/{f.name}` (not committed; regenerate with the "
                                                    "command above)" for f in fields] + [""]
    return parts


def _png_name(quantity: str, kind: str) -> str:
    return f"{kind}_" + "".join(ch if ch.isalnum() or ch in "-_@." else "_" for ch in quantity) + ".png"


def write_index(cases_and_results, path, command: str = "make report", wall_s: float | None = None) -> Path:
    """``reports/README.md``: a summary of every case against the paper, then each case's headline errors
    (seed means, DEM models), its trade plot, and a link to its report."""
    cases_and_results = [(as_case(case), df) for case, df in cases_and_results]
    lines = ["# Validation reports", "", run_provenance(command)]
    if wall_s is not None:
        lines += [f"- wall time of this run: {duration(wall_s)}"]
    tables = [read_points(Path(path).parent / case.name) for case, _ in cases_and_results]
    tables = [t for t in tables if t is not None]
    lines += [points_provenance(pd.concat(tables, ignore_index=True)) if tables else "", ""]
    lines += ["## Summary", "",
              "Signed relative error at each case's largest DEM size (mean over packing seeds), the paper's "
              "figure at that size where it gives one, and the cheapest point of each model (DEM or FEM) whose "
              "mean |error| is within 5 %, 2 % and 1 %: its wall time, all stages included, and its size.", "",
              "| case | quantity | model | N | error (%) | paper (%) | <= 5 % | <= 2 % | <= 1 % |",
              "|---|---|---|---|---|---|---|---|---|"]
    for case, df in cases_and_results:
        for quantity, paper in (case.paper or {}).items():
            pts = _cost_points(df, quantity)
            for model, g in pts.groupby("model"):
                d = df[(df.quantity == quantity) & (df.model == model) & packed_rows(df)]
                if is_dem(model) and len(d):
                    n = int(d.n_target.max())
                    err = f"{100 * d[d.n_target == n].rel_error.mean():+.2f}"
                    p = (paper or {}).get(n)
                    ptxt = " / ".join(f"{100 * e:.1f}" for e in p) if p else ""
                else:
                    n, err, ptxt = "", "", ""
                cheap = " | ".join(_cheapest(model, g, lv) for lv in (0.05, 0.02, 0.01))
                lines.append(f"| [{case.name}]({case.name}/report.md) | `{quantity}` | {model} | {n} | {err} | "
                             f"{ptxt} | {cheap} |")
    lines += ["", "## Per case", "",
              "Signed relative error of each DEM model against the case's reference, mean over packing seeds "
              "(in %); the paper's figure beside it where it gives one.", ""]
    for case, df in cases_and_results:
        lines += [f"### [{case.title or case.name}]({case.name}/report.md)", ""]
        for quantity, paper in (case.paper or {}).items():
            d = df[(df.quantity == quantity) & dem_rows(df) & packed_rows(df)]
            if d.empty:
                continue
            lines += [f"`{quantity}`", "", "| model | N | error (%) | seeds | paper (%) |", "|---|---|---|---|---|"]
            for (model, n), g in d.groupby(["model", "n_target"]):
                p = (paper or {}).get(n)
                ptxt = " / ".join(f"{100 * e:.1f}" for e in p) if p else ""
                lines.append(f"| {model} | {n} | {100 * g.rel_error.mean():+.2f} | {len(g)} | {ptxt} |")
            lines.append("")
            png = Path(path).parent / case.name / _png_name(quantity, "cost")
            if png.is_file():
                lines += [f"![trade of {quantity}]({case.name}/{png.name})", ""]
    atomic_write_text(path, "\n".join(lines))
    return Path(path)
