"""Sympy symbols of an arm from what the user passes: sequences of symbols or names, parameter mappings.

Shared by :mod:`flexred.models.arm` (``ArmModel.from_matrices``) and :mod:`flexred.models.arm.derive`
(``ArmModel.from_energies``), so neither imports the other for it.
"""

from __future__ import annotations

from collections.abc import Mapping
from types import MappingProxyType

import sympy as sp

from flexred.errors import FlexredTypeError, FlexredValueError
from flexred.models.arm.spec import parameter_values

__all__ = ["symbol_list", "parameters_spec"]


def symbol_list(value, label: str, known: Mapping[str, sp.Symbol] | None = None) -> tuple[sp.Symbol, ...]:
    """Sympy symbols from a sequence of symbols or names (a name found in ``known`` maps to that symbol,
    another becomes a real Symbol); ``label`` names the argument in the error messages."""
    out = []
    for item in value:
        if isinstance(item, sp.Symbol):
            out.append(item)
        elif isinstance(item, str) and known is not None and item in known:
            out.append(known[item])
        elif isinstance(item, str):
            out.append(sp.Symbol(item, real=True))
        else:
            raise FlexredTypeError(f"{label}: {item!r} is neither a sympy Symbol nor a name")
    names = [s.name for s in out]
    if len(set(names)) != len(names):
        raise FlexredValueError(f"{label} = {names} has repeated names")
    return tuple(out)


def parameters_spec(parameters, known: Mapping[str, sp.Symbol]):
    """``(symbols, defaults or None)`` from a sequence of symbols/names or a mapping symbol/name -> value."""
    if parameters is None:
        return (), None
    if isinstance(parameters, Mapping):
        symbols = symbol_list(list(parameters), "parameters", known)
        defaults = {s.name: v for s, v in zip(symbols, parameters.values())}
        positive = [s.name for s in symbols if s.is_positive]
        parameter_values(defaults, [s.name for s in symbols], None, positive=positive)  # validates the defaults
        return symbols, MappingProxyType({k: float(v) for k, v in defaults.items()})
    if isinstance(parameters, (str, sp.Basic)):
        raise FlexredTypeError(
            f"parameters = {parameters!r} must be a sequence of symbols or a mapping symbol -> default"
        )
    return symbol_list(parameters, "parameters", known), None
