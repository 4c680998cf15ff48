"""Version and naming of generated code (no sympy import, so loading cached code stays light)."""

from __future__ import annotations

from flexred.errors import FlexredValueError

__all__ = ["GENERATOR_VERSION", "function_name"]

#: Version of the code generator; part of every cache key (bump it when the generated code changes).
GENERATOR_VERSION = "1"


def function_name(model_name: str) -> str:
    """Name of the generated casadi Function (and C symbol) of the model ``model_name``.

    Raises
    ------
    FlexredValueError
        ``model_name`` is not a Python identifier.
    """
    if not isinstance(model_name, str) or not model_name.isidentifier():
        raise FlexredValueError(f"model name {model_name!r} is not a valid identifier; use letters, digits and '_'")
    return f"{model_name}_MK"
