"""Argument checks shared by the whole package, with one exception policy.

A value of the wrong type raises :class:`TypeError`; a value of the right type outside its allowed range raises
:class:`ValueError`. Either message names the argument, what it allows and what it got. Booleans are not
accepted where a number is asked for (``True`` is an ``int`` to Python, never to a user).
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from typing import Any

import numpy as np


def check_int(name: str, value: Any, low: int = 1) -> int:
    """Check that ``value`` is an integer >= ``low``.

    :param name: the argument's name, for the message
    :param value: the value to check
    :param low: the smallest allowed value
    :return: ``value`` as a Python ``int``
    :raises TypeError: not an integer (a bool, a float, a string...)
    :raises ValueError: smaller than ``low``
    """
    if isinstance(value, bool) or not isinstance(value, int | np.integer):
        raise TypeError(f"{name} must be an integer >= {low}, got {type(value).__name__} ({value!r})")
    if value < low:
        raise ValueError(f"{name} must be an integer >= {low}, got {value!r}")
    return int(value)


def check_number(
    name: str, value: Any, low: float = -math.inf, high: float = math.inf, *, low_open: bool = False, high_open: bool = True
) -> float:
    """Check that ``value`` is a finite real number in the interval from ``low`` to ``high``.

    :param name: the argument's name, for the message
    :param value: the value to check
    :param low: lower bound
    :param high: upper bound
    :param low_open: exclude ``low`` itself
    :param high_open: exclude ``high`` itself
    :return: ``value`` as a Python ``float``
    :raises TypeError: not a real number
    :raises ValueError: NaN, infinite or outside the interval
    """
    if isinstance(value, bool) or not isinstance(value, int | float | np.integer | np.floating):
        raise TypeError(f"{name} must be a number, got {type(value).__name__} ({value!r})")
    low_ok = value > low if low_open else value >= low
    high_ok = value < high if high_open else value <= high
    if not (math.isfinite(value) and low_ok and high_ok):
        interval = f"{'(' if low_open else '['}{low}, {high}{')' if high_open else ']'}"
        raise ValueError(f"{name} must be in {interval}, got {value!r}")
    return float(value)


def check_range(
    name: str, value: object, low: float, high: float, *, low_open: bool = True, high_open: bool = False
) -> tuple[float, float]:
    """Check a ``(low, high)`` pair of numbers inside the interval from ``low`` to ``high``, with low <= high.

    :param name: the argument's name, for the message
    :param value: the pair to check
    :param low: lower bound of both numbers
    :param high: upper bound of both numbers
    :param low_open: exclude ``low`` itself
    :param high_open: exclude ``high`` itself
    :return: the pair as Python floats
    :raises TypeError: not a sequence, or an element is not a number
    :raises ValueError: not two elements, a number out of the interval, or low > high
    """
    if isinstance(value, str) or not isinstance(value, Sequence | np.ndarray):
        raise TypeError(f"{name} must be a (low, high) pair of numbers, got {type(value).__name__} ({value!r})")
    if len(value) != 2:
        raise ValueError(f"{name} must be a (low, high) pair of numbers, got {value!r}")
    pair_low = check_number(f"{name} low", value[0], low, high, low_open=low_open, high_open=high_open)
    pair_high = check_number(f"{name} high", value[1], low, high, low_open=low_open, high_open=high_open)
    if pair_low > pair_high:
        raise ValueError(f"{name} must have low <= high, got {value!r}")
    return pair_low, pair_high


def check_choice(name: str, value: Any, choices: tuple[Any, ...] | list[Any]) -> Any:
    """Check that ``value`` is one of ``choices``.

    :param name: the argument's name, for the message
    :param value: the value to check
    :param choices: the allowed values
    :return: ``value``
    :raises ValueError: not one of them
    """
    if value not in choices:
        raise ValueError(f"{name} must be one of {list(choices)}, got {value!r}")
    return value
