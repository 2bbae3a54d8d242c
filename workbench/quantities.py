"""Quantity names of ``results.csv``, composed and parsed here and nowhere else.

A name reads ``[family:]figure[@at][[variant]]``, and ``<name>:reference_error`` is the estimated error of the
reference value of ``<name>``:

- ``figure``: the measured figure with its unit, ``resistance_ohm``, ``potential_V``, ``temperature_rise_K``;
- ``at``: where, or under which condition: a probe (``potential_V@P1``), a region (``@notch+-0.1mm``), a
  parameter (``resistance_ohm@gap=0.01``, ``@rho=1e-08``), a stage (``stage_s@pack``);
- ``variant``: another way of taking the same figure, compared with the same reference
  (``potential_V@P1[nearest]``, ``resistance_ohm[touching]``, ``profile:potential_V[centreline]``);
- ``family``: rows that form a series rather than one figure: ``profile:`` (along a coordinate, column
  ``x_m`` or ``y_m``), ``history:`` (in time, ``t_s``), ``fem:`` (a FEM-only series), and the stability
  case's ``stability:<metric>:`` rows (``stability:bounded:explicit@0.5``: figure ``explicit``, the scheme; at
  ``0.5``, the step over the stability limit).

Scalar figures (no family) are what the references and the error tables speak of.
"""

from __future__ import annotations

from dataclasses import dataclass, replace
from functools import lru_cache

import pandas as pd

ESTIMATE = "reference_error"  #: the suffix of a reference's estimated error
STAGE = "stage_s"  #: the figure of a stage's wall time [s]


@dataclass(frozen=True)
class Quantity:
    """One quantity name, taken apart (see the module docstring)."""

    figure: str
    at: str | None = None
    variant: str | None = None
    family: tuple[str, ...] = ()
    estimate: bool = False

    def __str__(self) -> str:
        name = self.figure + (f"@{self.at}" if self.at is not None else "") \
            + (f"[{self.variant}]" if self.variant is not None else "")
        name = ":".join((*self.family, name))
        return f"{name}:{ESTIMATE}" if self.estimate else name

    @property
    def scalar(self) -> bool:
        """A figure of its own, not a member of a series."""
        return not self.family

    @classmethod
    def parse(cls, name: str) -> Quantity:
        return _parse(str(name))


@lru_cache(maxsize=4096)
def _parse(name: str) -> Quantity:
    estimate = name.endswith(f":{ESTIMATE}")
    if estimate:
        name = name[: -len(ESTIMATE) - 1]
    *family, body = name.split(":")
    variant = None
    if body.endswith("]") and "[" in body:
        body, variant = body[:-1].split("[", 1)
    figure, _, at = body.partition("@")
    return Quantity(figure, at if _ else None, variant, tuple(family), estimate)


def name(figure: str, at=None, variant=None, family=()) -> str:
    """The quantity name of ``figure`` (at, variant and family as in the module docstring)."""
    family = (family,) if isinstance(family, str) else tuple(family)
    return str(Quantity(figure, None if at is None else str(at), variant, family))


def profile(figure: str, variant=None) -> str:
    """``profile:<figure>[variant]``: a figure along a coordinate."""
    return name(figure, variant=variant, family="profile")


def history(figure: str, at=None) -> str:
    """``history:<figure>@<at>``: a figure in time."""
    return name(figure, at=at, family="history")


def stage(what: str) -> str:
    """``stage_s@<what>``: the wall time of one stage of a point [s]."""
    return name(STAGE, at=what)


def reference_error(quantity: str) -> str:
    """``<quantity>:reference_error``: the estimated error of the reference value of ``quantity``."""
    return str(replace(Quantity.parse(quantity), estimate=True))


def parsed(quantities: pd.Series) -> pd.DataFrame:
    """The names of a ``quantity`` column taken apart: columns ``figure, at, variant, family, estimate,
    scalar``, on the same index."""
    q = [Quantity.parse(v) for v in quantities]
    return pd.DataFrame({"figure": [x.figure for x in q], "at": [x.at for x in q],
                         "variant": [x.variant for x in q], "family": [x.family for x in q],
                         "estimate": [x.estimate for x in q], "scalar": [x.scalar and not x.estimate for x in q]},
                        index=quantities.index)


def scalar(df: pd.DataFrame) -> pd.DataFrame:
    """The rows of scalar figures (no series, no estimates)."""
    return df[parsed(df.quantity).scalar] if len(df) else df


def stages(df: pd.DataFrame) -> pd.DataFrame:
    """The stage timing rows, with a ``stage`` column (what the stage is)."""
    p = parsed(df.quantity)
    return df[p.figure == STAGE].assign(stage=p["at"][p.figure == STAGE])
