"""flexred models: energies, symbolic derivations and numeric model objects of flexible arms.

Importing :mod:`flexred.models` is cheap: the sympy-based derivations live in submodules that are
imported on demand.
"""

from flexred.models.errors import (  # noqa: F401  (re-exported)
    FlexredError,
    FlexredTypeError,
    FlexredValueError,
)

__all__ = ["ArmModel", "Damping", "FlexredError", "FlexredTypeError", "FlexredValueError"]

#: public names imported on first use (they import sympy)
_LAZY = {"ArmModel": "flexred.models.arm", "Damping": "flexred.models.arm_spec"}


def __getattr__(name: str):
    if name in _LAZY:
        import importlib

        value = getattr(importlib.import_module(_LAZY[name]), name)
        globals()[name] = value
        return value
    raise AttributeError(f"module 'flexred.models' has no attribute {name!r}")
