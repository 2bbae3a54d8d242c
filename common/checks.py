"""Checks of the inputs the public functions of every layer take: each names the parameter and what is valid.

:func:`number` is the one check of a scalar: a real number (``bool`` and strings refused), NaN always
refused, an infinity only where a closed bound at infinity admits it, within optional bounds.  The others
(:func:`positive`, :func:`efficiency`) are written on it.
"""

from __future__ import annotations

import math
import numbers

import numpy as np


def _bound(v: float) -> str:
    return f"{v:g}"


def _valid(lo, hi, open_lo: bool, open_hi: bool, integer: bool, finite: bool) -> str:
    """What a valid value is, in words: ``'a finite number > 0'``, ``'an integer in [1, 10]'``, ..."""
    bounded = lo is not None and hi is not None and math.isfinite(lo) and math.isfinite(hi)
    kind = "an integer" if integer else ("a finite number" if finite and not bounded else "a number")
    if lo is not None and hi is not None:
        return f"{kind} in {'(' if open_lo else '['}{_bound(lo)}, {_bound(hi)}{')' if open_hi else ']'}"
    if lo is not None:
        return f"{kind} {'>' if open_lo else '>='} {_bound(lo)}"
    if hi is not None:
        return f"{kind} {'<' if open_hi else '<='} {_bound(hi)}"
    return kind


def number(value, name: str, unit: str, *, lo: float | None = None, hi: float | None = None,
           open_lo: bool = False, open_hi: bool = False, integer: bool = False) -> float | int:
    """``value`` as a float (an int where ``integer``), once it is a real number within the bounds.

    Parameters
    ----------
    value
        The value to check: an ``int``, ``float`` or NumPy scalar (any ``numbers.Real``); ``bool``, strings,
        arrays and ``None`` are refused.
    name : str
        The parameter's name (and meaning) as the error should show it, e.g. ``"dt_s (time step)"``.
    unit : str
        The unit of ``value``, e.g. ``"m"``, ``"W/(m K)"``; ``"-"`` for a dimensionless value.
    lo, hi : float, optional
        Lower and upper bounds (None: none).  A closed bound at ``-inf`` / ``inf`` admits that infinity; NaN
        is always refused and an infinity otherwise.
    open_lo, open_hi : bool
        Whether the bound itself is excluded (``lo < value``, ``value < hi``).
    integer : bool
        Whether ``value`` must be an integer (``numbers.Integral``: a float such as ``3.0`` is refused).

    Returns
    -------
    float or int
        ``float(value)``, or ``int(value)`` where ``integer``.

    Raises
    ------
    ValueError
        Naming the parameter, the valid range, the unit and the value given, e.g.
        ``"dt_s (time step) must be a finite number > 0 [s], got 0.0"``.
    """
    admits_inf = hi == math.inf and not open_hi  # +inf where a closed bound at inf admits it
    admits_minus_inf = lo == -math.inf and not open_lo
    kind = numbers.Integral if integer else numbers.Real
    ok = isinstance(value, kind) and not isinstance(value, (bool, np.bool_))
    if ok:
        v = float(value) if not integer or abs(value) < 2**53 else math.copysign(math.inf, value)
        ok = not math.isnan(v) and (math.isfinite(v) or (admits_inf if v > 0 else admits_minus_inf)) \
            and (lo is None or (v > lo if open_lo else v >= lo)) \
            and (hi is None or (v < hi if open_hi else v <= hi))
    if not ok:
        valid = _valid(lo, hi, open_lo, open_hi, integer, finite=not (admits_inf or admits_minus_inf))
        raise ValueError(f"{name} must be {valid} [{unit}], got {value!r}")
    return int(value) if integer else v


def positive(value, name: str, unit: str) -> float:
    """``value`` as a float; a ValueError unless it is a finite number > 0 (in ``unit``)."""
    return number(value, name, unit, lo=0.0, open_lo=True)


def efficiency(eta) -> float:
    """The share ``eta`` of the electrical power released as heat, a number in [0, 1]."""
    return number(eta, "eta (share of electrical power released as heat)", "-", lo=0.0, hi=1.0)


def float_array(value, name: str) -> np.ndarray:
    """``value`` as a float array; a ValueError naming ``name`` if it is not numeric."""
    try:
        return np.asarray(value, dtype=float)
    except (TypeError, ValueError):
        raise ValueError(f"{name} must be numeric, got {type(value).__name__} {value!r:.60}") from None


def flag(value, name: str) -> bool:
    """``value`` as a bool; a ValueError unless it is True or False."""
    if not isinstance(value, (bool, np.bool_)):
        raise ValueError(f"{name} must be True or False, got {value!r}")
    return bool(value)
