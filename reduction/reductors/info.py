"""What the code that calls a reduction method needs to know about it: :class:`MethodInfo` per method.

A module of its own (no imports of the methods themselves), so that the sweep's workers and the
closed-loop code can ask for a method's properties without importing every method;
:mod:`flexred.reduction.reductors.methods` re-exports it and answers :func:`~flexred.reduction.reductors.methods.method_info`.
"""

from __future__ import annotations

from dataclasses import dataclass

__all__ = ["METHOD_INFO", "MethodInfo"]


@dataclass(frozen=True)
class MethodInfo:
    """What the code that calls a reduction method needs to know about it (ask this, not the name).

    Attributes
    ----------
    name : str
        The method's name.
    even_orders : bool
        It reduces ``M q'' + K q = B u`` itself: orders (state counts) are even, in position/velocity pairs.
    needs_second_order_model : bool
        It is given the :class:`~flexred.models.second_order.SecondOrderModel` (M, K, B, C), not a
        state-space system.
    dc_correction : bool
        It accepts ``dc_correction=`` (the feedthrough that restores the flexible part's DC gain).
    preserves_rigid_modes : bool
        The reduced model keeps the full model's rigid-body modes exactly.
    damped_galerkin : bool
        Its basis is structure preserving, so a damped model is reduced by the Galerkin projection of
        ``(M, D, K, B, C)`` on the basis of its undamped twin (passive and stable like the full model).
    needs_weights : bool
        It needs LQG weights and its shift is the design's prescribed degree of stability ``alpha``
        (``lqg_bt``; resolved by the closed-loop code, not through :data:`METHODS`).
    gap_bound : bool
        It returns an a-priori bound on the ν-gap of the truncation and needs no shift (``ncf_bt``):
        what H∞ loop shaping reduces the shaped plant with.
    """

    name: str
    even_orders: bool = False
    needs_second_order_model: bool = False
    dc_correction: bool = False
    preserves_rigid_modes: bool = False
    damped_galerkin: bool = False
    needs_weights: bool = False
    gap_bound: bool = False


#: Method name -> its properties (the registered methods and ``lqg_bt``); a method registered
#: without ``info`` is a plain first-order method (:class:`MethodInfo` defaults).
METHOD_INFO: dict[str, MethodInfo] = {
    "shifted_bt": MethodInfo("shifted_bt"),
    "rigid_modal": MethodInfo(
        "rigid_modal", even_orders=True, needs_second_order_model=True, dc_correction=True, preserves_rigid_modes=True
    ),
    "rigid_shifted_bt": MethodInfo(
        "rigid_shifted_bt", needs_second_order_model=True, dc_correction=True, preserves_rigid_modes=True
    ),
    "structure_bt": MethodInfo(
        "structure_bt",
        even_orders=True,
        needs_second_order_model=True,
        dc_correction=True,
        preserves_rigid_modes=True,
        damped_galerkin=True,
    ),
    "structure_bt_free": MethodInfo(
        "structure_bt_free", even_orders=True, needs_second_order_model=True, damped_galerkin=True
    ),
    "ncf_bt": MethodInfo("ncf_bt", gap_bound=True),
    "lqg_bt": MethodInfo("lqg_bt", needs_weights=True),
}
