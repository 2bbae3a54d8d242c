"""Checks of the inputs the public functions of every layer take: each names the parameter and what is valid."""

from __future__ import annotations

import numpy as np

_NUMBER = (int, float, np.integer, np.floating)


def positive(name: str, value, unit: str) -> float:
    """``value`` as a float; a ValueError unless it is a finite number > 0."""
    if isinstance(value, bool) or not isinstance(value, _NUMBER) or not np.isfinite(value) or value <= 0:
        raise ValueError(f"{name} must be a finite number > 0 [{unit}], got {value!r}")
    return float(value)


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


def efficiency(eta) -> float:
    """The share ``eta`` of the electrical power released as heat, in [0, 1]."""
    if isinstance(eta, bool) or not isinstance(eta, _NUMBER) or not (0.0 <= eta <= 1.0):
        raise ValueError(f"eta (share of electrical power released as heat) must be in [0, 1], got {eta!r}")
    return float(eta)
