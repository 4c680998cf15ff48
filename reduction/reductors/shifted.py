r"""Shifted balanced truncation of marginally stable systems (section 3 of CMU-RI-TR-92-08).

The report's algorithm: shift the poles into the open left half plane, :math:`A \to A - aI`
(that is, :math:`\hat H(s) = H(s + a)`), balance and truncate the shifted system, and shift the
reduced model back, :math:`A_r = \hat A_{r} + aI` (that is, :math:`H_r(s) = \hat H_r(s - a)`).
"""

from __future__ import annotations

from typing import Any

import numpy as np

from flexred.errors import FlexredTypeError
from flexred.reduction._validation import check_positive_real, system_arrays
from flexred.reduction.algorithms.gramians import DEFAULT_LYAPUNOV_RTOL
from flexred.reduction.reductors.balanced import (
    DEFAULT_MINIMALITY_RTOL,
    BalancedTruncationArrays,
    balanced_truncation_arrays,
)
from flexred.reduction.result import BalancingTransform, Projection, ReductionResult

__all__ = [
    "balanced_truncation",
    "shifted_balanced_truncation",
    "shifted_balanced_truncation_arrays",
]


def shifted_balanced_truncation_arrays(
    A,
    B,
    C,
    D,
    order: int,
    shift: float,
    *,
    return_transform: bool = False,
    minimality_rtol: float = DEFAULT_MINIMALITY_RTOL,
    lyapunov_rtol: float = DEFAULT_LYAPUNOV_RTOL,
) -> BalancedTruncationArrays:
    """Array-level :func:`shifted_balanced_truncation` (no system objects; for inner loops).

    Parameters
    ----------
    A, B, C, D : array_like, shapes (n, n), (n, m), (p, n), (p, m)
        Continuous-time realization; ``A`` in 1/s.
    order : int
        Number of states kept, ``1 <= order <= n - 1``.
    shift : float
        The shift ``a > 0`` (1/s); must exceed the largest real part of the poles.
    return_transform, minimality_rtol, lyapunov_rtol
        See :func:`flexred.reduction.reductors.balanced.balanced_truncation_arrays`.

    Returns
    -------
    reduction.reductors.balanced.BalancedTruncationArrays
        Reduced ``A`` with the shift added back.

    Raises
    ------
    FlexredTypeError, FlexredValueError, DimensionError, NonFiniteError, StabilityError, MinimalityError
        As :func:`shifted_balanced_truncation`.
    """
    shift = check_positive_real(shift, "shift")
    return balanced_truncation_arrays(
        A,
        B,
        C,
        D,
        order,
        shift=shift,
        return_transform=return_transform,
        minimality_rtol=minimality_rtol,
        lyapunov_rtol=lyapunov_rtol,
    )


def signal_labels(sys: Any) -> dict:
    """Input and output names of ``sys`` (StateSpace, TransferFunction or SecondOrderModel)."""
    from flexred.models.second_order import SecondOrderModel

    if isinstance(sys, SecondOrderModel):  # names, with their units when the model carries them
        _, inputs, outputs = sys.labels()
        return {"inputs": inputs, "outputs": outputs}
    inputs, outputs = getattr(sys, "input_labels", None), getattr(sys, "output_labels", None)
    if inputs is None or outputs is None:
        return {}
    return {"inputs": list(inputs), "outputs": list(outputs)}


def full_state_labels(sys: Any, n: int) -> tuple[str, ...]:
    """State names of the full model's realization (``x = [q; q']`` of a SecondOrderModel)."""
    from flexred.models.second_order import SecondOrderModel

    if isinstance(sys, SecondOrderModel):
        return tuple(sys.coordinates) + tuple(f"d{name}/dt" for name in sys.coordinates)
    if isinstance(sys, ReductionResult):
        sys = sys.reduced
    labels = getattr(sys, "state_labels", None)
    if labels is not None and len(labels) == n:
        return tuple(str(x) for x in labels)
    return tuple(f"x[{i}]" for i in range(n))


def _to_result(arrays: BalancedTruncationArrays, method: str, sys: Any) -> ReductionResult:
    """Wrap array-level output in a ReductionResult; the reduced model keeps the signal names.

    The reduced states are the leading balanced coordinates ``xb[0], xb[1], ...`` (in order of
    decreasing Hankel singular value of the shifted system).
    """
    import control

    labels = signal_labels(sys)
    states = [f"xb[{i}]" for i in range(arrays.order)]
    reduced = control.ss(arrays.A, arrays.B, arrays.C, arrays.D, states=states, **labels)
    transform = None
    if arrays.T is not None:
        transform = BalancingTransform(T=arrays.T, T_inv=arrays.T_inv)
    projection = Projection(
        V=arrays.V, W=arrays.W, full_states=full_state_labels(sys, arrays.V.shape[0]), reduced_states=tuple(states)
    )
    return ReductionResult(
        reduced=reduced,
        hankel_singular_values=arrays.hankel_singular_values,
        shift=arrays.shift,
        order=arrays.order,
        error_bound=arrays.error_bound,
        method=method,
        transform=transform,
        projection=projection,
    )


def _check_flag(value: Any, name: str) -> bool:
    if not isinstance(value, (bool, np.bool_)):
        raise FlexredTypeError(f"{name} must be True or False, got {type(value).__name__} {value!r}")
    return bool(value)


def shifted_balanced_truncation(
    sys: Any,
    order: int,
    shift: float,
    *,
    return_transform: bool = False,
    minimality_rtol: float = DEFAULT_MINIMALITY_RTOL,
    lyapunov_rtol: float = DEFAULT_LYAPUNOV_RTOL,
) -> ReductionResult:
    r"""Reduce a marginally stable (or unstable) system by shifted balanced truncation.

    Steps (section 3 of the report, with its step 6 corrected, see ``docs/errata.md``):

    1. shift: :math:`\hat A = A - aI`, i.e. :math:`\hat H(s) = H(s + a)`, asymptotically
       stable when :math:`a > \max \operatorname{Re} \lambda(A)`;
    2. balance :math:`(\hat A, B, C)` by the square-root method
       (:func:`flexred.reduction.reductors.balanced.balanced_truncation_arrays`):
       :math:`A_b = T^{-1} \hat A T`, :math:`B_b = T^{-1} B`, :math:`C_b = C T`;
    3. truncate to the leading ``order`` states: :math:`\hat A_r = A_{b,11}`,
       :math:`B_r = B_{b,1}`, :math:`C_r = C_{b,1}`, :math:`D_r = D`;
    4. shift back: :math:`A_r = A_{b,11} + aI`, i.e. :math:`H_r(s) = \hat H_r(s - a)`.

    Balanced truncation's bound holds for the *shifted* error, that is on the vertical line
    :math:`\operatorname{Re} s = a`, not on the imaginary axis of the original system:

    .. math::

        \sup_{\omega \in \mathbb R}
        \bigl\| H(a + j\omega) - H_r(a + j\omega) \bigr\|_2
        = \bigl\| \hat H - \hat H_r \bigr\|_{\mathcal H_\infty}
        \le 2 \sum_{i > r} \hat\sigma_i ,

    where :math:`\hat\sigma_i` are the Hankel singular values of :math:`\hat H(s) = H(s + a)`.
    On the imaginary axis (:math:`\operatorname{Re} s = 0`) the error of the original system is
    not bounded by it; in the time domain the error :math:`y(t) - y_r(t)` may grow like
    :math:`e^{at}` times the shifted error. The reduced model need not keep the poles on the
    imaginary axis (the report's remark 3 claims it does; its own Example 1 does not).

    Parameters
    ----------
    sys : control.StateSpace, control.TransferFunction, SecondOrderModel or tuple (A, B, C, D)
        Continuous-time full model with ``n`` states, ``m`` inputs, ``p`` outputs. A transfer
        function is first realized with :func:`control.ss`.
    order : int
        Number of states kept, ``1 <= order <= n - 1``.
    shift : float
        The shift ``a > 0`` (1/s). It must exceed the largest real part of the poles of ``sys``
        (for a marginally stable system any ``a > 0``); the smaller ``a``, the closer the
        bound's line ``Re s = a`` is to the imaginary axis, but the larger and worse conditioned
        the Gramians.
    return_transform : bool, optional
        If True, ``result.transform`` is the :class:`BalancingTransform` (``T``, ``T_inv``) with
        :math:`A_b = T^{-1}(A - aI)T`, :math:`B_b = T^{-1}B`, :math:`C_b = CT`. Needs a minimal
        shifted system.
    minimality_rtol : float, optional
        Hankel singular values below ``minimality_rtol * sigma_1`` count as zero; default
        :data:`flexred.reduction.reductors.balanced.DEFAULT_MINIMALITY_RTOL` (1e-10).
    lyapunov_rtol : float, optional
        Largest accepted relative Lyapunov residual; default
        :data:`flexred.reduction.algorithms.gramians.DEFAULT_LYAPUNOV_RTOL` (1e-9).

    Returns
    -------
    ReductionResult
        ``reduced`` (control.StateSpace, ``order`` states), ``hankel_singular_values`` of the
        shifted system (n,), ``shift``, ``order``, ``error_bound`` (the bound above, valid on
        ``Re s = shift``), ``method="shifted_bt"``, ``transform``, ``projection`` (``V = T[:, :r]``,
        ``Wᵀ = T⁻¹[:r]``, always). Reduced states ``xb[0], xb[1], ...``: the leading balanced
        coordinates of the shifted system; input and output names those of ``sys``.

    Raises
    ------
    FlexredTypeError
        ``sys`` of an unsupported type, non-numeric or complex matrices, ``order`` not an
        integer, ``shift`` not a real number.
    FlexredValueError
        ``order`` outside ``1 .. n - 1``, ``shift <= 0``, discrete-time ``sys``,
        ``minimality_rtol`` or ``lyapunov_rtol`` not a number in ``[0, 1)``.
    DimensionError
        Non-square ``A`` or shapes that do not fit together.
    NonFiniteError
        NaN or infinite entries or shift.
    StabilityError
        ``A - shift I`` not asymptotically stable; the message lists the offending poles and
        the bound the shift must exceed.
    MinimalityError
        The requested order keeps Hankel singular values below ``minimality_rtol * sigma_1``
        (the shifted system is not minimal): use a lower order or :func:`control.minreal`.

    Examples
    --------
    A rigid-body mode (double pole at 0) and a lightly damped flexible mode, reduced to 2
    states; the error on the line Re s = 0.5 stays below the bound:

    >>> import control
    >>> from flexred.reduction import shifted_balanced_truncation
    >>> from flexred.reduction.algorithms.metrics import shifted_hinf_error
    >>> G = control.tf([1.0], [1.0, 0.0, 0.0]) + control.tf([0.1], [1.0, 0.02, 100.0])
    >>> result = shifted_balanced_truncation(G, order=2, shift=0.5)
    >>> result.reduced.nstates, result.method
    (2, 'shifted_bt')
    >>> bool(shifted_hinf_error(G, result.reduced, 0.5) <= result.error_bound)
    True
    """
    A, B, C, D = system_arrays(sys)
    return_transform = _check_flag(return_transform, "return_transform")
    arrays = shifted_balanced_truncation_arrays(
        A,
        B,
        C,
        D,
        order,
        shift,
        return_transform=return_transform,
        minimality_rtol=minimality_rtol,
        lyapunov_rtol=lyapunov_rtol,
    )
    return _to_result(arrays, "shifted_bt", sys)


def balanced_truncation(
    sys: Any,
    order: int,
    *,
    return_transform: bool = False,
    minimality_rtol: float = DEFAULT_MINIMALITY_RTOL,
    lyapunov_rtol: float = DEFAULT_LYAPUNOV_RTOL,
) -> ReductionResult:
    r"""Square-root balanced truncation of an asymptotically stable system (shift 0).

    .. math::

        \| G - G_r \|_{\mathcal H_\infty} \le 2 \sum_{i > r} \sigma_i .

    Parameters
    ----------
    sys : control.StateSpace, control.TransferFunction, SecondOrderModel or tuple (A, B, C, D)
        Continuous-time, asymptotically stable full model with ``n`` states.
    order : int
        Number of states kept, ``1 <= order <= n - 1``.
    return_transform, minimality_rtol, lyapunov_rtol
        As in :func:`shifted_balanced_truncation`.

    Returns
    -------
    ReductionResult
        With ``shift=0.0`` and ``method="bt"``.

    Raises
    ------
    StabilityError
        If ``sys`` has poles with Re >= 0 (use :func:`shifted_balanced_truncation`).
    FlexredTypeError, FlexredValueError, DimensionError, NonFiniteError, MinimalityError
        As :func:`shifted_balanced_truncation`.

    Examples
    --------
    >>> import control
    >>> from flexred.reduction import balanced_truncation
    >>> G = control.tf([1.0], [1.0, 1.0]) + control.tf([0.01], [1.0, 100.0])
    >>> result = balanced_truncation(G, 1)
    >>> result.reduced.nstates, bool(result.error_bound < 1e-3)
    (1, True)
    """
    A, B, C, D = system_arrays(sys)
    return_transform = _check_flag(return_transform, "return_transform")
    arrays = balanced_truncation_arrays(
        A,
        B,
        C,
        D,
        order,
        shift=0.0,
        return_transform=return_transform,
        minimality_rtol=minimality_rtol,
        lyapunov_rtol=lyapunov_rtol,
    )
    return _to_result(arrays, "bt", sys)
