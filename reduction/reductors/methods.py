"""Registry of interchangeable reduction methods.

Every registered method has the signature ``method(sys, order, shift, **options) ->
ReductionResult`` and is looked up by name with :func:`get_method`. Other modules add their
methods with :func:`register_method` (once, at import time of the module that defines them).

Examples
--------
>>> from flexred.reduction.reductors.methods import get_method, METHODS
>>> "shifted_bt" in METHODS
True
>>> get_method("shifted_bt").__name__
'shifted_balanced_truncation'
"""

from __future__ import annotations

from typing import Callable

from flexred.errors import FlexredTypeError, FlexredValueError
from flexred.reduction.reductors.ncf import ncf_balanced_truncation  # issue 17: normalized coprime factor BT
from flexred.reduction.reductors.info import METHOD_INFO, MethodInfo
from flexred.reduction.result import ReductionResult
from flexred.reduction.reductors.shifted import shifted_balanced_truncation
from flexred.reduction.reductors.structure import (  # issue 4: structure- and rigid-body-preserving reductions
    rigid_modal_truncation,
    rigid_shifted_balanced_truncation,
    structure_bt,
    structure_bt_free,
)

__all__ = [
    "METHODS",
    "METHOD_INFO",
    "SECOND_ORDER_METHODS",
    "MethodInfo",
    "ReductionMethod",
    "default_order",
    "get_method",
    "method_info",
    "register_method",
]

#: ``(sys, order, shift, **options) -> ReductionResult``
ReductionMethod = Callable[..., ReductionResult]

#: Method name -> function. Read it freely; add entries only through :func:`register_method`.
METHODS: dict[str, ReductionMethod] = {
    "shifted_bt": shifted_balanced_truncation,
    "rigid_modal": rigid_modal_truncation,
    "rigid_shifted_bt": rigid_shifted_balanced_truncation,
    "structure_bt": structure_bt,
    "structure_bt_free": structure_bt_free,
    "ncf_bt": ncf_balanced_truncation,
}


def register_method(name: str, method: ReductionMethod, *, replace: bool = False) -> ReductionMethod:
    """Register ``method`` under ``name`` and return it (usable as ``register_method(name, f)``).

    Parameters
    ----------
    name : str
        Non-empty method name, e.g. ``"modal_rigid"``; stored in ``ReductionResult.method``.
    method : callable
        ``method(sys, order, shift, **options) -> ReductionResult``.
    replace : bool, optional
        Allow replacing an existing entry (default False: registering a name twice is an error).

    Raises
    ------
    FlexredTypeError
        ``name`` not a string or ``method`` not callable.
    FlexredValueError
        Empty ``name``, or ``name`` already registered and ``replace`` is False.
    """
    if not isinstance(name, str):
        raise FlexredTypeError(f"name must be a str, got {type(name).__name__} {name!r}")
    if not name:
        raise FlexredValueError("name must be a non-empty string, got ''")
    if not callable(method):
        raise FlexredTypeError(f"method must be callable, got {type(method).__name__} {method!r}")
    if name in METHODS and not replace and METHODS[name] is not method:
        raise FlexredValueError(
            f"a reduction method named {name!r} is already registered ({METHODS[name].__module__}."
            f"{METHODS[name].__qualname__}); pass replace=True to replace it"
        )
    METHODS[name] = method
    return method


def method_info(name: str) -> MethodInfo:
    """The :class:`MethodInfo` of the method ``name`` (registered, or ``"lqg_bt"``).

    Raises
    ------
    FlexredTypeError
        ``name`` is not a string.
    FlexredValueError
        Unknown name; the message lists the known names.
    """
    _check_name(name, set(METHODS) | set(METHOD_INFO))
    return METHOD_INFO[name] if name in METHOD_INFO else MethodInfo(name)


#: Methods that reduce ``M q'' + K q = B u`` itself: their orders (state counts) are even.
SECOND_ORDER_METHODS: frozenset[str] = frozenset(name for name, info in METHOD_INFO.items() if info.even_orders)


def default_order(method: str, n_states: int) -> int:
    """The largest order below ``n_states`` that ``method`` accepts (the report's 8 -> 7).

    Parameters
    ----------
    method : str
        A registered method name.
    n_states : int
        Number of states of the full first-order model (``2 n`` for ``n`` coordinates).

    Returns
    -------
    int
        ``n_states - 1``, or ``n_states - 2`` for the second-order methods of
        :data:`SECOND_ORDER_METHODS` (which keep the states in position/velocity pairs).
    """
    get_method(method)
    return n_states - 2 if method in SECOND_ORDER_METHODS else n_states - 1


def get_method(name: str) -> ReductionMethod:
    """Return the reduction method registered as ``name``.

    Raises
    ------
    FlexredTypeError
        ``name`` is not a string.
    FlexredValueError
        Unknown name; the message lists the known names.
    """
    _check_name(name, METHODS)
    return METHODS[name]


def _check_name(name, known) -> None:
    """Refuse a ``name`` that is not a string or not in ``known`` (the message lists the known names)."""
    if not isinstance(name, str):
        raise FlexredTypeError(f"method name must be a str, got {type(name).__name__} {name!r}")
    if name not in known:
        listed = ", ".join(repr(key) for key in sorted(known))
        raise FlexredValueError(f"unknown reduction method {name!r}; known methods: {listed}")
