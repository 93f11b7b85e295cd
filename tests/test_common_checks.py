import math

import numpy as np
import pytest

from sb3_skilltree.common.checks import check_choice, check_int, check_number


def test_check_int_accepts_and_converts():
    assert check_int("n", 3) == 3
    assert type(check_int("n", np.int64(4))) is int
    assert check_int("n", 0, low=0) == 0


@pytest.mark.parametrize("value", [True, 1.0, "3", None])
def test_check_int_wrong_type_is_type_error(value):
    with pytest.raises(TypeError, match=r"n must be an integer >= 1"):
        check_int("n", value)


def test_check_int_out_of_range_is_value_error():
    with pytest.raises(ValueError, match=r"steps must be an integer >= 1, got 0"):
        check_int("steps", 0)
    with pytest.raises(ValueError, match=r"seed must be an integer >= 0, got -1"):
        check_int("seed", -1, low=0)


def test_check_number():
    assert check_number("x", 1, 0, 2) == 1.0
    assert check_number("x", 2, 0, 2, high_open=False) == 2.0
    with pytest.raises(ValueError, match=r"x must be in \[0, 2\), got 2"):
        check_number("x", 2, 0, 2)
    with pytest.raises(ValueError, match=r"x must be in \(0, 2\)"):
        check_number("x", 0, 0, 2, low_open=True)
    with pytest.raises(ValueError, match="x must be in"):
        check_number("x", math.nan)
    with pytest.raises(TypeError, match="x must be a number, got bool"):
        check_number("x", True)
    with pytest.raises(TypeError, match="x must be a number, got str"):
        check_number("x", "1")


def test_check_choice():
    assert check_choice("mode", "a", ("a", "b")) == "a"
    with pytest.raises(ValueError, match=r"mode must be one of \['a', 'b'\], got 'c'"):
        check_choice("mode", "c", ("a", "b"))
