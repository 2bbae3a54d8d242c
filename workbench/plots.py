"""Every picture of the reports, drawn off-screen with matplotlib (imported here only, Agg backend).

Each function writes one PNG atomically: convergence (error against N) and trade plots (error against wall
time and size) of :mod:`workbench.report`, profiles along a line (DEM bins beside FEM curves), histories in time,
3-D scatters of an element field, the packing quality histograms (figs. 2, 4) and the torsion case's fig. 16.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pandas as pd

from common.files import atomic_path

from .kinds import dem_rows


def _plt():
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    return plt


#: the relative error a log-scaled error plot draws an exact result (0) at
ERROR_FLOOR = 1e-9


def _margins(fig, left: float = 0.85, right: float = 0.25, bottom: float = 0.55, top: float = 0.35,
             gap: float = 0.9) -> None:
    """Fixed margins [inch] around the axes grid and ``gap`` [inch] between its axes: the room the labels of
    these pictures take, set without ``tight_layout`` (which draws the figure once more to measure them, a third
    of a log-log plot's time)."""
    w, h = fig.get_size_inches()
    grid = fig.axes[0].get_gridspec()
    rows, cols = grid.get_geometry()
    inner_w, inner_h = w - left - right, h - bottom - top
    fig.subplots_adjust(left=left / w, right=1 - right / w, bottom=bottom / h, top=1 - top / h,
                        wspace=gap / ((inner_w - (cols - 1) * gap) / cols) if cols > 1 else 0.2,
                        hspace=gap / ((inner_h - (rows - 1) * gap) / rows) if rows > 1 else 0.2)


def _save(fig, path, dpi: int = 110) -> None:
    for ax in fig.axes:
        for axis in (ax.xaxis, ax.yaxis):
            if axis.get_scale() == "log":
                _plain_log(axis)
    with atomic_path(path) as tmp:
        fig.savefig(tmp, format="png", dpi=dpi)
    _plt().close(fig)


def _plain_log(axis) -> None:
    """A log axis with plain labels (0.01, 2, 5000) and minor ticks at 2 and 5 where it spans a decade or more
    (2 to 9 below that).  matplotlib's defaults (8 minor ticks a decade, labels typeset as mathtext at ~10 ms
    each) took half of a log-log picture's time and overlapped the minor labels of a short axis."""
    from matplotlib import ticker

    class Minor(ticker.LogLocator):
        def tick_values(self, vmin, vmax):
            narrow = vmin > 0 and vmax > 0 and abs(np.log10(vmax / vmin)) < 1
            self.set_params(subs=np.arange(2.0, 10.0) if narrow else (2.0, 5.0))
            return super().tick_values(vmin, vmax)

    class Labels(ticker.Formatter):
        def __init__(self, minor: bool):
            self.minor = minor

        def __call__(self, x, pos=None):
            if not x > 0:
                return ""
            if self.minor:  # minor labels only where the axis spans less than two decades
                lo, hi = sorted(self.axis.get_view_interval())
                if not (lo > 0 and np.log10(hi / lo) < 2):
                    return ""
            return f"{x:g}"

    axis.set_minor_locator(Minor())
    axis.set_major_formatter(Labels(minor=False))
    axis.set_minor_formatter(Labels(minor=True))


def _error_label(quantity: str) -> str:
    """The y label of an error axis, on two lines where the quantity's name is long (a 4 inch axis holds ~45
    characters of a vertical label)."""
    return f"|relative error| (%)\nof {quantity}" if len(quantity) > 20 else f"|relative error| of {quantity} (%)"


def _save_error_axes(fig, ax, path, xlabel: str, quantity: str, title: str) -> None:
    """Log-log axes of |relative error| (%), written atomically to a PNG."""
    ax.set_xscale("log")
    ax.set_yscale("log")
    ax.set_xlabel(xlabel)
    ax.set_ylabel(_error_label(quantity))
    ax.grid(True, which="both", alpha=0.3)
    ax.legend(fontsize=8)
    ax.set_title(title, fontsize=9)
    _margins(fig, left=1.0)
    _save(fig, path)


def _convergence_rows(df: pd.DataFrame, quantity: str) -> pd.DataFrame:
    return df[(df.quantity == quantity) & dem_rows(df) & np.isfinite(df.rel_error)]


def has_convergence(df: pd.DataFrame, quantity: str, paper: dict | None = None) -> bool:
    """Whether :func:`convergence_plot` draws anything: a DEM row of ``quantity`` with an error, or the paper's
    points."""
    return bool(paper) or not _convergence_rows(df, quantity).empty


def convergence_plot(df: pd.DataFrame, quantity: str, path, paper: dict | None = None, title: str = "") -> bool:
    """|error| against N: each seed as a point, the seed mean as a line, the paper's points overlaid.  False
    (nothing drawn) when no DEM row of ``quantity`` has an error (no reference)."""
    d = _convergence_rows(df, quantity)
    if d.empty and not paper:
        return False
    plt = _plt()
    fig, ax = plt.subplots(figsize=(6, 4))
    for k, (model, dm) in enumerate(d.groupby("model")):
        color = f"C{k}"
        # an exact result (|error| 0) is drawn at the floor ERROR_FLOOR, as in the trade plot: a log axis has no 0
        ax.scatter(dm.n_elements, 100 * dm.rel_error.abs().clip(lower=ERROR_FLOOR), s=14, color=color, alpha=0.6)
        mean = dm.groupby("n_target").agg(n=("n_elements", "mean"), e=("rel_error", lambda e: e.abs().mean()))
        ax.plot(mean.n, 100 * mean.e.clip(lower=ERROR_FLOOR), "-", color=color, label=f"{model} (mean of seeds)")
    if paper:
        ns = [n for n in paper for _ in paper[n]]
        es = [100 * abs(e) for n in paper for e in paper[n]]
        ax.scatter(ns, es, marker="x", color="k", label="paper")
    _save_error_axes(fig, ax, path, "number of elements N", quantity, title)
    return True



def trade_plot(pts, quantity: str, path, title: str = "", paper: dict | None = None) -> None:
    """|error| against wall time (left) and against elements / DOFs (right), one line per model, the seed
    spread as bars, the paper's points on the right; ``pts`` as :func:`workbench.report._cost_points` gives it
    (per model and size: ``err, err_min, err_max, wall, n``)."""
    plt = _plt()
    fig, axes = plt.subplots(1, 2, figsize=(10, 4))
    for k, (model, g) in enumerate(pts.groupby("model")):
        for ax, x in zip(axes, ("wall", "n"), strict=True):
            g = g.sort_values(x)
            y = 100 * g.err.clip(lower=ERROR_FLOOR)
            lo, hi = (100 * g[c].clip(lower=ERROR_FLOOR) for c in ("err_min", "err_max"))
            spread = np.vstack([y - lo, hi - y])
            ax.errorbar(g[x], y, yerr=np.clip(spread, 0, None), fmt="o-", color=f"C{k}", label=model, ms=4,
                        capsize=2, lw=1)
    if paper:
        ns = [n for n in paper for _ in paper[n]]
        es = [100 * abs(e) for n in paper for e in paper[n]]
        axes[1].scatter(ns, es, marker="x", color="k", label="paper", zorder=5)
    for ax in axes:
        for level in (5, 2, 1):
            ax.axhline(level, color="0.6", lw=0.8, ls=":")
    axes[0].set_xscale("log")
    axes[0].set_yscale("log")
    axes[0].set_xlabel("wall time of a point, all stages (s)")
    axes[0].set_ylabel(_error_label(quantity))
    axes[0].grid(True, which="both", alpha=0.3)
    axes[0].set_title(title, fontsize=9)
    _save_error_axes(fig, axes[1], path, "DEM elements / FEM degrees of freedom", quantity,
                     "bars: spread over packing seeds")


def profile_plot(path, dem: list, fem: list, xlabel: str, ylabel: str, title: str = "", shade=None,
                 xscale: float = 1e3) -> None:
    """DEM bin means (``dem``: list of ``(label, x [m], y, style dict)``) beside FEM curves (``fem``: the same).

    ``shade``: ``(x0, x1)`` [m] greyed (e.g. the +-2 rbar window of the notch); x is plotted in mm.
    """
    plt = _plt()
    fig, ax = plt.subplots(figsize=(7, 4))
    if shade is not None:
        ax.axvspan(xscale * shade[0], xscale * shade[1], color="0.85", zorder=0)
    for label, xs, ys, style in fem:
        ax.plot(xscale * np.asarray(xs), ys, label=label, **({"color": "k", "lw": 1.2} | style))
    for label, xs, ys, style in dem:
        ax.plot(xscale * np.asarray(xs), ys, label=label, **({"marker": ".", "ls": "none", "ms": 4} | style))
    _finish(fig, ax, path, xlabel, ylabel, title)


def _finish(fig, ax, path, xlabel: str, ylabel: str, title: str) -> None:
    ax.set_xlabel(xlabel)
    ax.set_ylabel(ylabel)
    ax.grid(True, alpha=0.3)
    ax.legend(fontsize=7)
    ax.set_title(title, fontsize=9)
    _margins(fig)
    _save(fig, path)


def history_plot(path, curves: list, xlabel: str, ylabel: str, title: str = "") -> None:
    """Curves ``(label, t, y, style dict)`` against time (t in ms)."""
    plt = _plt()
    fig, ax = plt.subplots(figsize=(6, 4))
    for label, t, y, style in curves:
        ax.plot(1e3 * np.asarray(t), y, label=label, **style)
    _finish(fig, ax, path, xlabel, ylabel, title)


def plot_quality(report: dict, path, title: str = "") -> None:
    """Coordination (fig. 2) and eccentricity (fig. 4) histograms to a PNG."""
    plt = _plt()
    fig, (a, b) = plt.subplots(1, 2, figsize=(9, 3.4))
    h = report["coordination_hist"]
    a.bar(range(len(h)), h, color="tab:blue")
    a.set_xlabel("number of neighbours")
    a.set_ylabel("elements")
    a.set_title(f"coordination: mean {report['coordination_mean']:.2f}")
    edges = np.asarray(report["eccentricity_hist_edges"])
    b.bar(edges[:-1], report["eccentricity_hist"], width=np.diff(edges), align="edge", color="tab:orange",
          edgecolor="k", lw=0.3)
    b.axvline(0.4, color="k", ls="--", lw=1)
    b.set_xlabel("eccentricity e (eq. 2)")
    b.set_title(f"e < 0.4: {100 * report['eccentricity_below_0.4']:.0f} %")
    fig.suptitle(title or f"{report['n_elements']} elements, packing fraction {report['fraction']:.3f}")
    _margins(fig, top=0.6)
    _save(fig, path)


def fig16(df, path, theta_y: float) -> str:
    """R/R0 (kept and rebuilt surfaces) and tau_max / tau_y against theta, one line per seed."""
    plt = _plt()
    fig, (ax, bx) = plt.subplots(2, 1, figsize=(6.5, 6.5), sharex=True)
    for k, (seed, g) in enumerate(df.groupby("seed")):
        for q, style, label in (("R_over_R0", "-", "kept"), ("R_over_R0_rebuilt", ":", "rebuilt")):
            d = g[g.quantity == q].sort_values("theta_rad")
            y = d.value.to_numpy(dtype=float)
            ax.plot(d.theta_rad, np.where(np.isfinite(y), y, np.nan), style, color=f"C{k}",
                    label=f"seed {seed}, surfaces {label}")
            cut = d.theta_rad[~np.isfinite(y)]
            if len(cut) and label == "kept":
                ax.axvline(cut.iloc[0], color=f"C{k}", lw=0.6, alpha=0.5)
        d = g[g.quantity == "tau_max_over_tau_y"].sort_values("theta_rad")
        bx.plot(d.theta_rad, 100 * d.value, color=f"C{k}", label=f"seed {seed}: 2T / (pi r^3)")
        d = g[g.quantity == "max_stress_over_threshold"].sort_values("theta_rad")
        bx.plot(d.theta_rad, 100 * d.value, "--", color=f"C{k}", lw=0.8, label=f"seed {seed}: max beam / threshold")
    for a in (ax, bx):
        a.axvline(theta_y, color="k", lw=0.8, ls="--")
        a.grid(True, alpha=0.3)
    ax.axhline(2.0, color="grey", lw=0.8, ls="-.")
    ax.set_yscale("log")
    ax.set_ylabel("R / R0 (vertical line: cut, R = inf)")
    ax.legend(fontsize=7)
    bx.set_ylabel("stress / yield (%)")
    bx.set_xlabel("twist theta (rad); dashed: theta_y = tau_y l / (G r)")
    bx.legend(fontsize=7)
    _margins(fig, gap=0.3)
    _save(fig, path)
    return Path(path).name
