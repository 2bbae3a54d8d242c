"""What kind of model a sweep point or a results row belongs to, read in one place.

``results.csv`` keeps the model as a name (``dem-paper``, ``dem-laguerre``, a user's model, ``fem-p1``,
``fem-p2``, ``theory``, ``reference``); the workbench asks these helpers instead of testing the name's prefix
where it needs to know.
"""

from __future__ import annotations

import pandas as pd

#: the FEM references by name, and their polynomial order
FEM_ORDERS = {"fem-p1": 1, "fem-p2": 2}
#: rows no model computed: a reference value the runner derived (``reference``) or a closed form (``theory``)
DERIVED = frozenset({"reference", "theory"})


def is_fem(model) -> bool:
    """A finite-element reference point (``fem-p1``, ``fem-p2``)."""
    return isinstance(model, str) and model.startswith("fem")


def is_dem(model) -> bool:
    """A DEM model's point: any model that is not a FEM reference or a derived row (``theory``, ``reference``),
    so a user's model counts as ours do."""
    return isinstance(model, str) and not is_fem(model) and model not in DERIVED


def fem_order(model: str) -> int:
    """The polynomial order of a FEM reference by name; a ValueError naming the valid ones otherwise."""
    try:
        return FEM_ORDERS[model]
    except KeyError:
        raise ValueError(f"unknown FEM reference {model!r}; expected one of {', '.join(FEM_ORDERS)}") from None


def dem_rows(df: pd.DataFrame) -> pd.Series:
    """A mask of the rows of ``df`` that DEM models computed."""
    m = df.model.astype(str)
    return ~m.str.startswith("fem") & ~m.isin(DERIVED)


def fem_rows(df: pd.DataFrame) -> pd.Series:
    """A mask of the rows of ``df`` that FEM references computed."""
    return df.model.astype(str).str.startswith("fem")


def packed_rows(df: pd.DataFrame) -> pd.Series:
    """A mask of the rows of ``df`` that a packing computed (``seed >= 1``); a reference point's rows and the
    derived rows have seed 0."""
    return df.seed >= 1
