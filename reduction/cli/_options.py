"""Checks of command-line option values, before any work, in the command line's own terms.

The Python API names its arguments (``theta_deg=``, ``dt=``, radians); a shell user gave options
(``--fix theta2=...``, ``--dt``, degrees). Every ``flexred`` subcommand checks the values of its
options with these functions first, so that bad input is refused at once (exit status 2), with a
message that names the option as it was typed, the value and what is allowed; the API's own
checks then never see bad input from the command line. Angles go through the one angle check,
:func:`flexred.models.angles.finite_angles`.
"""

from __future__ import annotations

import math

from flexred.errors import FlexredValueError, NonFiniteError

__all__ = [
    "finite_number",
    "positive_number",
    "nonnegative_number",
    "integer_at_least",
    "angle_degrees",
    "angle_list",
    "one_option",
]


def finite_number(value, option: str) -> float:
    """``value`` (a number or its text) as a finite float, or FlexredValueError naming ``option``."""
    try:
        number = float(value)
    except (TypeError, ValueError):
        raise FlexredValueError(f"{option} {value!r} is not a number") from None
    if not math.isfinite(number):
        raise FlexredValueError(f"{option} {value!r} is not finite; a finite number is required")
    return number


def positive_number(value, option: str, what: str = "a number") -> float:
    """A finite number > 0 (``what`` says what it is, e.g. ``"a sample time [s]"``)."""
    number = finite_number(value, option)
    if number <= 0:
        raise FlexredValueError(f"{option} {value!r} is not allowed; {what} > 0 is required")
    return number


def nonnegative_number(value, option: str, what: str = "a number") -> float:
    """A finite number >= 0."""
    number = finite_number(value, option)
    if number < 0:
        raise FlexredValueError(f"{option} {value!r} is not allowed; {what} >= 0 is required")
    return number


def integer_at_least(value, option: str, minimum: int, what: str = "an integer") -> int:
    """An integer >= ``minimum``."""
    if isinstance(value, bool) or not isinstance(value, int):
        try:
            value = int(str(value))
        except ValueError:
            raise FlexredValueError(f"{option} {value!r} is not an integer") from None
    if value < minimum:
        raise FlexredValueError(f"{option} {value} is not allowed; {what} >= {minimum} is required")
    return int(value)


def angle_degrees(text, option: str) -> float:
    """One angle [deg] given as text (``--fix theta2=30``: ``text="30"``, ``option="--fix theta2"``)."""
    from flexred.models.angles import finite_angle

    try:
        value = float(text)
    except (TypeError, ValueError):
        raise FlexredValueError(f"{option}={text!r} is not an angle; give a number of degrees") from None
    try:
        return finite_angle(value, option, "deg")
    except NonFiniteError:
        raise NonFiniteError(f"{option}={text!r} is not finite; angles must be finite numbers of degrees") from None


def angle_list(text: str, option: str, count: int, names=None) -> list[float]:
    """``count`` comma-separated angles [deg] (``--fixed 0,60,60``), each finite."""
    parts = [p.strip() for p in str(text).split(",")]
    if len(parts) != count:
        what = ",".join(names) if names else f"{count} angles"
        raise FlexredValueError(f"{option} must be {count} comma-separated angles {what} [deg], got {text!r}")
    labels = names or [f"[{i}]" for i in range(count)]
    return [angle_degrees(p, f"{option} {label}") for p, label in zip(parts, labels)]


def one_option(values, option: str, default=None):
    """The value of an option given at most once (``action="append"``): a repeated option is
    refused instead of silently keeping the last."""
    if not values:
        return default
    if len(values) > 1:
        raise FlexredValueError(f"{option} is given {len(values)} times ({', '.join(map(repr, values))}); give it once")
    return values[0]
