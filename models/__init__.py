"""flexred models: energies, symbolic derivations and numeric model objects of flexible arms.

Importing :mod:`flexred.models` is cheap: the sympy-based derivations live in submodules that are
imported on demand.
"""

from flexred.models.errors import (  # noqa: F401  (re-exported)
    FlexredError,
    FlexredTypeError,
    FlexredValueError,
)

__all__ = ["FlexredError", "FlexredTypeError", "FlexredValueError"]
