"""One sweep point: what identifies it (:class:`Point`, whose ``key`` names its cache files), the warm-up a
process pays once before timing it, and computing its rows in the output-contract columns.

The result of a point depends only on (case, model, N, seed), or (case, model, h) for a reference point:
the same numbers in whichever process computes it.
"""

from __future__ import annotations

import contextlib
import time
from dataclasses import dataclass
from pathlib import Path

import pandas as pd

from .case import COLUMNS, as_case
from .loader import case_from_bytes, case_from_source, load_case


@dataclass(frozen=True)
class Point:
    """A sweep point: a DEM point ``(model, n, seed)`` or a reference point ``(model, h)``."""

    case: str  # the spec load_case understands
    model: str
    n: int  # target element count (DEM); 0 for a reference point
    seed: int
    h: float = 0.0  # mesh size of a reference (FEM) point [m]

    @property
    def key(self) -> str:
        """The point's name in ``<out>/cache`` (``<key>.csv``, ``<key>.json``)."""
        if self.h:
            return f"{self.model}_h{1e9 * self.h:.0f}nm"
        return f"{self.model}_n{self.n}_s{self.seed}"


#: no warm-up for a DEM point of fewer than twice this many elements (a test's toy points)
WARM_MIN = 50
_WARMED: set = set()  # (case name, model) a process has warmed up


def warm_up(case, point: Point) -> bool:
    """Pay what a process pays once before ``point`` is timed: the imports, numba's compiled kernels (loaded
    from its cache or compiled), the solid's CAD container (built once per process), the FEM's first mesh.

    A point's ``wall_s`` is what a user waits for it in a process that has run the case before: without this,
    the first point of each model in each worker carried 0.6-1.5 s of these (a scene's 1000-element points
    took 2.3 s against 0.8 s when run again in the same process), which put the smallest sizes above larger
    ones in the trade plots.  The warm-up is the same model on the same case, smaller (``case.warm_n``
    elements, default :data:`workbench.case.WARM_N`, 0 for none, at most half the point's; a FEM point at
    twice its mesh size), its rows dropped.
    Once per process, case and model; returns whether it ran.  A warm-up that fails is dropped too: the point
    itself then meets (and reports) whatever went wrong."""
    case = as_case(case)
    key = (case.name, point.model)
    size = int(case.warm_n or 0)
    warm_n = min(size, point.n // 2)
    if key in _WARMED or size <= 0 or (not point.h and warm_n < WARM_MIN):
        return False
    _WARMED.add(key)
    # only the point's own run may fail the run: it raises the same error itself
    with contextlib.suppress(Exception):
        if point.h:
            case.run_reference(point.model, 2 * point.h, artifacts=None)
        else:
            case.run_point(point.model, warm_n, point.seed, artifacts=None)
    return True


def run_point(point: Point, artifacts: str | None = None, case=None, warm: bool = True) -> pd.DataFrame:
    """Compute one sweep point; return its rows as a DataFrame in the output-contract columns.

    ``case``: the case object, the bytes of one (``cloudpickle``: a case made in Python, sent to a worker
    process) or the source text of a user's case file (``("source", text)``: executed once per process);
    default: ``load_case(point.case)``.  ``warm``: first run :func:`warm_up` (once per process, case and
    model), so that the point's wall times hold no one-time cost; the rows are the same either way."""
    if isinstance(case, bytes):
        case = case_from_bytes(case)
    elif isinstance(case, tuple) and len(case) == 2 and case[0] == "source":
        case = case_from_source(point.case, case[1])
    case = load_case(point.case) if case is None else as_case(case)
    if warm:
        warm_up(case, point)
    art = Path(artifacts) if artifacts else None
    if point.h:
        rows = case.run_reference(point.model, point.h, artifacts=art)
    else:
        rows = case.run_point(point.model, point.n, point.seed, artifacts=art)
    df = pd.DataFrame(rows)
    df["case"], df["model"], df["n_target"], df["seed"] = case.name, point.model, point.n, point.seed
    if point.h:
        df["h_m"] = point.h
    for col in COLUMNS:
        if col not in df:
            df[col] = float("nan")
    extra = [c for c in df.columns if c not in COLUMNS]
    return df[COLUMNS + extra]


def compute(point: Point, artifacts: str | None, case) -> tuple[pd.DataFrame, float]:
    """One point and its compute time [s] (what a worker runs); an error names the point."""
    t0 = time.perf_counter()
    try:
        df = run_point(point, artifacts, case=case)
    except Exception as exc:  # say which point failed, keeping the exception's type
        if _reraisable(exc):
            raise type(exc)(f"point {point.key}: {exc.args[0]}") from exc
        raise
    return df, time.perf_counter() - t0


def _reraisable(exc: BaseException) -> bool:
    """Whether ``type(exc)(message)`` rebuilds ``exc`` (plain exceptions with one message)."""
    try:
        return type(exc)("x").args == ("x",) and len(exc.args) == 1 and isinstance(exc.args[0], str)
    except Exception:
        return False
