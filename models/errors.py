"""The exception hierarchy shared by :mod:`flexred.models`, :mod:`flexred.codegen` and :mod:`flexred.reduction`.

Every exception subclasses a builtin (``ValueError`` or ``TypeError``) so that callers who
do not know flexred can still catch it, and every message names the offending argument,
the value it got and what is allowed.

Examples
--------
>>> from flexred.models.errors import FlexredValueError
>>> issubclass(FlexredValueError, ValueError)
True
"""

from __future__ import annotations

__all__ = [
    "FlexredError",
    "FlexredValueError",
    "FlexredTypeError",
    "DimensionError",
    "NonFiniteError",
    "StabilityError",
    "MinimalityError",
    "ParameterError",
    "CacheError",
    "SweepMismatchError",
    "IntegrationError",
]


class FlexredError(Exception):
    """Base class of every error raised on purpose by flexred."""


class FlexredValueError(FlexredError, ValueError):
    """An argument has the right type but a value that is not allowed."""


class FlexredTypeError(FlexredError, TypeError):
    """An argument has a type that is not allowed."""


class DimensionError(FlexredValueError):
    """Arrays whose shapes do not fit together (e.g. ``B`` with a wrong number of rows)."""


class NonFiniteError(FlexredValueError):
    """An array or scalar argument contains NaN or infinity."""


class StabilityError(FlexredValueError):
    """A system is not (or is not made) asymptotically stable where that is required."""


class MinimalityError(FlexredValueError):
    """A (shifted) system is not minimal: some Hankel singular values vanish."""


class ParameterError(FlexredValueError):
    """A physical parameter set is incomplete, has unknown names or invalid values."""


class CacheError(FlexredError, RuntimeError):
    """A generated-code cache entry could not be written or rebuilt."""


class SweepMismatchError(FlexredValueError):
    """An existing sweep output file belongs to a different sweep and is not mixed with."""


class IntegrationError(FlexredError, RuntimeError):
    """A time integration failed; ``time``, ``state`` and ``input`` say where (never a NaN trajectory)."""

    def __init__(self, message: str, *, time: float | None = None, state=None, input=None):
        super().__init__(message)
        self.time = time
        self.state = state
        self.input = input
