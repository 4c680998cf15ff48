"""flexred models: energies, symbolic derivations and numeric model objects of flexible arms.

Importing :mod:`flexred.models` is cheap: the sympy-based derivations live in submodules that are
imported on demand.
"""

from flexred.errors import (  # noqa: F401  (re-exported)
    FlexredError,
    FlexredTypeError,
    FlexredValueError,
)

__all__ = [
    "ArmModel",
    "Damping",
    "FlexredError",
    "FlexredTypeError",
    "FlexredValueError",
    "nonlinear_plant",
    "NonlinearPlant",
    "nonlinear_plant_from_energies",
    "nonlinear_plant_from_arm_energies",
    "slew_validity",
    "ParametricSecondOrder",
    "resolve_model",
]

#: Public names resolved on first use (they import casadi or sympy).
_LAZY = {
    "nonlinear_plant": ("flexred.models.nonlinear", "nonlinear_plant"),
    "NonlinearPlant": ("flexred.models.nonlinear", "NonlinearPlant"),
    "nonlinear_plant_from_energies": ("flexred.models.nonlinear", "nonlinear_plant_from_energies"),
    "nonlinear_plant_from_arm_energies": ("flexred.models.nonlinear", "nonlinear_plant_from_arm_energies"),
    "slew_validity": ("flexred.models.nonlinear_slews", "slew_validity"),
    "ArmModel": ("flexred.models.arm.model", "ArmModel"),
    "Damping": ("flexred.models.arm.spec", "Damping"),
    "ParametricSecondOrder": ("flexred.models.protocol", "ParametricSecondOrder"),
    "resolve_model": ("flexred.models.resolve", "resolve_model"),
}


def __getattr__(name: str):
    if name not in _LAZY:
        raise AttributeError(f"module 'flexred.models' has no attribute {name!r}")
    import importlib

    module_name, attribute = _LAZY[name]
    return getattr(importlib.import_module(module_name), attribute)
