"""Your own arm: :class:`ArmModel` from energies, matrices or affine terms, with units and damping.

``flexred.models.arm`` gives the public names of :mod:`flexred.models.arm.model` (``ArmModel``,
``Damping``, ``ArmUnits``, ...), resolved on first use. Modules: ``model`` (:class:`ArmModel`),
``derive`` (M, K, B, C from sympy energies), ``terms`` (affine matrices X = S + Σ f_k X_k),
``spec`` (units, damping, angle and parameter values), ``symbols`` (symbols from names),
``io`` (:meth:`ArmModel.save` / :meth:`ArmModel.load`: one NetCDF-4 file per arm),
``saved_equilibrium`` (a gravity arm's equilibrium in that file) and
``examples`` (example arms of docs/own-arm.md).
"""

from __future__ import annotations

import importlib
import pkgutil


def _submodules() -> frozenset:
    return frozenset(info.name for info in pkgutil.iter_modules(__path__))


def __getattr__(name: str):
    if name.startswith("_") or name in _submodules():
        raise AttributeError(f"module {__name__!r} has no attribute {name!r}")
    model = importlib.import_module(f"{__name__}.model")
    try:
        return getattr(model, name)
    except AttributeError:
        raise AttributeError(f"module {__name__!r} has no attribute {name!r}") from None


def __dir__():
    return sorted(set(globals()) | set(importlib.import_module(f"{__name__}.model").__all__))
