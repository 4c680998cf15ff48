"""flexred reduction: balanced truncation of (marginally stable) linear models.

This package works on numeric models only; it never imports sympy.

Public API
----------
shifted_balanced_truncation(sys, order, shift, *, return_transform=False) -> ReductionResult
    The report's method for marginally stable systems (section 3).
balanced_truncation(sys, order, *, return_transform=False) -> ReductionResult
    Square-root balanced truncation of an asymptotically stable system.
ReductionResult, BalancingTransform
    The frozen result types.

Array-level versions for inner loops: :func:`flexred.reduction.reductors.balanced.balanced_truncation_arrays`,
:func:`flexred.reduction.reductors.shifted.shifted_balanced_truncation_arrays`. Error measures:
:mod:`flexred.reduction.algorithms.metrics`. Method registry: :mod:`flexred.reduction.reductors.methods`.
"""

from flexred.reduction.result import BalancingTransform, ReductionResult
from flexred.reduction.reductors.shifted import balanced_truncation, shifted_balanced_truncation

__all__ = [
    "BalancingTransform",
    "ReductionResult",
    "balanced_truncation",
    "shifted_balanced_truncation",
]
