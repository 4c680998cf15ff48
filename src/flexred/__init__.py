"""flexred: configuration-dependent models of flexible manipulators and their reduction.

The three stages install as subpackages of this one namespace:

* :mod:`flexred.models` — energies, symbolic derivations (sympy), numeric model objects;
* :mod:`flexred.codegen` — casadi functions for M(θ), K(θ), compiled and cached;
* :mod:`flexred.reduction` — (shifted) balanced truncation, structure-preserving methods,
  metrics, certificates, the configuration sweep and the ``flexred`` command.

The main API is importable from here; attributes are resolved lazily, so ``import flexred``
itself imports neither sympy nor casadi.

Examples
--------
>>> import flexred
>>> flexred.__version__ != ""
True
>>> "structure_bt" in flexred.METHODS
True
"""

from __future__ import annotations

import importlib
from importlib.metadata import PackageNotFoundError, version as _distribution_version

try:
    __version__: str = _distribution_version("flexred")
except PackageNotFoundError:  # pragma: no cover - running from a source tree without installing
    __version__ = "0+unknown"

#: Public name -> (module, attribute) it is imported from on first use.
_LAZY: dict[str, tuple[str, str]] = {
    # models
    "SecondOrderModel": ("flexred.models.second_order", "SecondOrderModel"),
    "ArmModel": ("flexred.models.arm", "ArmModel"),
    "Damping": ("flexred.models.arm.spec", "Damping"),
    "report_arm": ("flexred.models.manipulator.arms", "report_arm"),
    "ParametricSecondOrder": ("flexred.models.protocol", "ParametricSecondOrder"),
    "resolve_model": ("flexred.models.resolve", "resolve_model"),
    "FlexredError": ("flexred.errors", "FlexredError"),
    "FlexredValueError": ("flexred.errors", "FlexredValueError"),
    "FlexredTypeError": ("flexred.errors", "FlexredTypeError"),
    "DEFAULT_NORMALIZED": ("flexred.models.manipulator.parameters", "DEFAULT_NORMALIZED"),
    "nonlinear_plant": ("flexred.models.nonlinear", "nonlinear_plant"),
    "NonlinearPlant": ("flexred.models.nonlinear", "NonlinearPlant"),
    "IntegrationError": ("flexred.errors", "IntegrationError"),
    # code generation
    "load": ("flexred.codegen", "load"),
    "load_arm": ("flexred.codegen", "load_arm"),
    "GeneratedModel": ("flexred.codegen", "GeneratedModel"),
    "MODEL_NAMES": ("flexred.codegen", "MODEL_NAMES"),
    # reduction
    "balanced_truncation": ("flexred.reduction", "balanced_truncation"),
    "shifted_balanced_truncation": ("flexred.reduction", "shifted_balanced_truncation"),
    "ReductionResult": ("flexred.reduction", "ReductionResult"),
    "BalancingTransform": ("flexred.reduction", "BalancingTransform"),
    "METHODS": ("flexred.reduction.reductors.methods", "METHODS"),
    "get_method": ("flexred.reduction.reductors.methods", "get_method"),
    "horizon_certificate": ("flexred.reduction.certificate", "horizon_certificate"),
    "step_error": ("flexred.reduction.algorithms.metrics", "step_error"),
    "sweep": ("flexred.reduction.sweep", "sweep"),
}

__all__ = ["__version__", *sorted(_LAZY)]


def __getattr__(name: str):
    try:
        module_name, attribute = _LAZY[name]
    except KeyError:
        raise AttributeError(f"module 'flexred' has no attribute {name!r}") from None
    value = getattr(importlib.import_module(module_name), attribute)
    globals()[name] = value  # resolve once
    return value


def __dir__() -> list[str]:
    return sorted(set(globals()) | set(_LAZY))
