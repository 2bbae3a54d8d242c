"""common.checks: the one scalar check (number) and the checks written on it, each refusal and each acceptance."""

import math
from fractions import Fraction

import numpy as np
import pytest

from common.checks import efficiency, flag, float_array, number, positive


@pytest.mark.parametrize("value", [1, 2.5, np.int32(3), np.float32(0.5), np.float64(1e-3), Fraction(1, 4), -7.0])
def test_number_accepts_real_numbers(value):
    out = number(value, "x", "m")
    assert type(out) is float and out == float(value)


@pytest.mark.parametrize("value", [True, False, np.bool_(True), "1e-3", None, [1.0], np.array([1.0]), 1j, object()])
def test_number_refuses_what_is_not_a_real_number(value):
    with pytest.raises(ValueError, match=r"^x \(a length\) must be a finite number \[m\], got "):
        number(value, "x (a length)", "m")


@pytest.mark.parametrize("value", [math.nan, math.inf, -math.inf, np.float64("nan")])
def test_number_refuses_nan_and_inf_without_bounds(value):
    with pytest.raises(ValueError, match=r"x must be a finite number \[-\]"):
        number(value, "x", "-")


@pytest.mark.parametrize("kw, good, bad, valid", [
    ({"lo": 0.0}, [0.0, 1.0], [-1e-300], r"a finite number >= 0"),
    ({"lo": 0.0, "open_lo": True}, [1e-300], [0.0, -1.0], r"a finite number > 0"),
    ({"hi": 1.0}, [1.0, -5.0], [1.5], r"a finite number <= 1"),
    ({"hi": 1.0, "open_hi": True}, [0.999], [1.0], r"a finite number < 1"),
    ({"lo": 0.0, "hi": 1.0}, [0.0, 1.0], [-0.1, 1.1, math.nan], r"a number in \[0, 1\]"),
    ({"lo": 0.0, "hi": 1.0, "open_hi": True}, [0.0], [1.0], r"a number in \[0, 1\)"),
    ({"lo": -1.0, "hi": 0.5, "open_lo": True, "open_hi": True}, [0.3], [-1.0, 0.5], r"a number in \(-1, 0.5\)"),
    ({"lo": 0.0, "hi": math.inf}, [0.0, math.inf], [-1.0, math.nan, -math.inf], r"a number in \[0, inf\]"),
    ({"lo": 0.0, "hi": math.inf, "open_hi": True}, [5.0], [math.inf], r"a finite number in \[0, inf\)"),
    ({"lo": -math.inf}, [-math.inf, 3.0], [math.nan, math.inf], r"a number >= -inf"),
])
def test_number_bounds(kw, good, bad, valid):
    for v in good:
        assert number(v, "y", "K", **kw) == v
    for v in bad:
        with pytest.raises(ValueError, match=rf"^y must be {valid} \[K\], got "):
            number(v, "y", "K", **kw)


def test_number_integer():
    out = number(np.int64(4), "n", "-", lo=1, integer=True)
    assert type(out) is int and out == 4
    assert number(0, "seed", "-", lo=0, integer=True) == 0
    for bad in (3.0, 1.5, True, "3", math.nan, 0):
        with pytest.raises(ValueError, match=r"^n must be an integer >= 1 \[-\], got "):
            number(bad, "n", "-", lo=1, integer=True)


def test_number_error_shows_the_value_given():
    with pytest.raises(ValueError, match=r"got '1e-3'$"):
        number("1e-3", "h", "m", lo=0.0, open_lo=True)


def test_positive():
    assert positive(np.float32(2.0), "dt_s (time step)", "s") == 2.0
    for bad in (0.0, -1.0, math.inf, math.nan, "1e-3", True, None):
        with pytest.raises(ValueError, match=r"^dt_s \(time step\) must be a finite number > 0 \[s\], got "):
            positive(bad, "dt_s (time step)", "s")


def test_efficiency():
    assert efficiency(0) == 0.0 and efficiency(1) == 1.0 and efficiency(np.float64(0.3)) == 0.3
    for bad in (-0.1, 1.5, math.nan, True, "0.5"):
        with pytest.raises(ValueError, match=r"^eta \(share of electrical power released as heat\) must be a number "
                                             r"in \[0, 1\] \[-\], got "):
            efficiency(bad)


def test_flag_and_float_array():
    assert flag(np.bool_(False), "conduction") is False
    with pytest.raises(ValueError, match="conduction must be True or False, got 'no'"):
        flag("no", "conduction")
    assert float_array([1, 2], "x").dtype == float
    with pytest.raises(ValueError, match="x must be numeric, got list"):
        float_array(["a"], "x")
