"""Validation of scalar arguments, shared by :mod:`flexred.models`, :mod:`flexred.codegen` and :mod:`flexred.reduction`.

Each check returns the value converted to a plain Python number, or raises an error of
:mod:`flexred.errors` whose message names the argument, the value it got and what is allowed.

Examples
--------
>>> from flexred.models.checks import check_positive_real
>>> check_positive_real(0.2, "shift")
0.2
"""

from __future__ import annotations

import numbers
from typing import Any

import numpy as np

from flexred.errors import FlexredTypeError, FlexredValueError, NonFiniteError

__all__ = ["describe", "check_real_scalar", "check_positive_real", "check_integer"]


def describe(value: Any) -> str:
    """Short description of ``value`` for error messages (type and, for arrays, shape)."""
    if isinstance(value, np.ndarray):
        return f"array of dtype {value.dtype} and shape {value.shape}"
    text = repr(value)
    if len(text) > 60:
        text = text[:57] + "..."
    return f"{type(value).__name__} {text}"


def check_real_scalar(value: Any, name: str) -> float:
    """Return ``value`` as a finite float; reject booleans, complex numbers and non-numbers.

    Raises
    ------
    FlexredTypeError
        If ``value`` is not a real number.
    NonFiniteError
        If ``value`` is NaN or infinite.
    """
    if isinstance(value, bool) or not isinstance(value, numbers.Real):
        if isinstance(value, np.ndarray) and value.ndim == 0 and value.dtype.kind in "iuf":
            value = value.item()
        else:
            raise FlexredTypeError(f"{name} must be a real number, got {describe(value)}")
    value = float(value)
    if not np.isfinite(value):
        raise NonFiniteError(f"{name} must be finite, got {name}={value!r}")
    return value


def check_positive_real(value: Any, name: str) -> float:
    """Return ``value`` as a finite float after checking ``value > 0``.

    Raises
    ------
    FlexredTypeError, NonFiniteError
        As :func:`check_real_scalar`.
    FlexredValueError
        If ``value <= 0``.
    """
    value = check_real_scalar(value, name)
    if value <= 0.0:
        raise FlexredValueError(f"{name} must be > 0, got {name}={value!r}")
    return value


def check_integer(value: Any, name: str, minimum: int = 1) -> int:
    """Return ``value`` as an int after checking ``value >= minimum``; booleans are rejected.

    Raises
    ------
    FlexredTypeError
        If ``value`` is not an integer.
    FlexredValueError
        If ``value < minimum``.
    """
    if isinstance(value, bool) or not isinstance(value, numbers.Integral):
        raise FlexredTypeError(f"{name} must be an integer >= {minimum}, got {describe(value)}")
    if value < minimum:
        raise FlexredValueError(f"{name} must be an integer >= {minimum}, got {name}={int(value)}")
    return int(value)
