"""flexred models: energies, symbolic derivations and numeric model objects of flexible arms.

Importing :mod:`models` is cheap: the sympy-based derivations live in submodules that are
imported on demand.
"""

from models.errors import (  # noqa: F401  (re-exported)
    FlexredError,
    FlexredTypeError,
    FlexredValueError,
)

__all__ = ["FlexredError", "FlexredTypeError", "FlexredValueError"]
