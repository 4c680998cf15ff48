"""The one check of joint angles: numbers, and finite (every entry point of every stage calls it).

Angles reach flexred through the Python API (``theta_rad=``, ``theta_deg=``, ``angles``, grids of
the sweep, boxes of the parametric models, slews, the nonlinear plant) and through the command
line (``--angle``, ``--fix``, ``--fixed``, ``--slew``, ``--theta1``...). Each of them converts its
input with :func:`finite_angles`, so NaN and infinity are refused everywhere with the same
error, naming the argument (as the caller spells it: ``theta_deg`` in Python, ``--fix theta2`` on
the command line), the value and the unit.

Examples
--------
>>> finite_angles([0.0, 60.0], "theta_deg", "deg").tolist()
[0.0, 60.0]
>>> finite_angles([0.0, float("nan")], "theta_deg", "deg")
Traceback (most recent call last):
    ...
flexred.errors.NonFiniteError: theta_deg[1] = nan; all angles must be finite numbers (no NaN or infinity) [deg]
"""

from __future__ import annotations

import numpy as np

from flexred.errors import FlexredTypeError, NonFiniteError

__all__ = ["finite_angles", "finite_angle"]


def finite_angles(values, label: str, unit: str = "rad") -> np.ndarray:
    """``values`` as a float array, refusing NaN and infinity.

    Parameters
    ----------
    values : array_like
        Angles of any shape.
    label : str
        How the caller names the argument (``"theta_deg"``, ``"--fix theta2"``, ...).
    unit : {"rad", "deg"}
        Their unit (for the message).

    Returns
    -------
    numpy.ndarray
        A new float array of the same shape.

    Raises
    ------
    FlexredTypeError
        Not numbers.
    NonFiniteError
        An entry is NaN or infinite (the message names the first one).
    """
    if isinstance(values, (str, bytes)):
        raise FlexredTypeError(f"{label} = {values!r} is text; angles must be numbers [{unit}]")
    try:
        array = np.array(values, dtype=float)
    except (TypeError, ValueError):
        raise FlexredTypeError(f"{label} = {values!r} is not numbers; angles must be numbers [{unit}]") from None
    bad = ~np.isfinite(array)
    if bad.any():
        if array.ndim == 0:
            raise NonFiniteError(
                f"{label} = {float(array)}; all angles must be finite numbers (no NaN or infinity) [{unit}]"
            )
        where = tuple(int(i) for i in np.argwhere(bad)[0])
        index = "[" + ", ".join(str(i) for i in where) + "]"
        raise NonFiniteError(
            f"{label}{index} = {array[where]}; all angles must be finite numbers (no NaN or infinity) [{unit}]"
        )
    return array


def finite_angle(value, label: str, unit: str = "rad") -> float:
    """One angle as a float (see :func:`finite_angles`)."""
    array = finite_angles(value, label, unit)
    if array.size != 1:
        raise FlexredTypeError(f"{label} = {value!r} must be one angle [{unit}], got {array.size} values")
    return float(array.reshape(-1)[0])
