r"""Square-root balanced truncation of asymptotically stable systems (array level).

The functions here work on plain arrays and are the inner loop of the configuration sweep, so
they avoid building ``control.StateSpace`` objects. :func:`flexred.reduction.balanced_truncation` and
:func:`flexred.reduction.shifted_balanced_truncation` wrap them for system objects.

Method
------
For an asymptotically stable realization ``(A, B, C, D)`` the Gramians solve

.. math::

    A P + P A^T + B B^T = 0, \qquad A^T Q + Q A + C^T C = 0.

With Cholesky factors :math:`P = L_c L_c^T`, :math:`Q = L_o L_o^T` and the singular value
decomposition :math:`L_o^T L_c = U \Sigma V^T`, the balancing transformation and its inverse are

.. math::

    T = L_c V \Sigma^{-1/2}, \qquad T^{-1} = \Sigma^{-1/2} U^T L_o^T,

and truncation keeps the first ``r`` columns of ``T`` and rows of ``T^{-1}``. The Hankel singular
values are the diagonal of :math:`\Sigma`; the reduced model satisfies
:math:`\|G - G_r\|_{\mathcal H_\infty} \le 2 \sum_{i > r} \sigma_i`.

Choice of the Lyapunov solver
-----------------------------
The Cholesky factors come directly from Hammarling's method, SLICOT ``SB03OD`` (through
slycot's f2py layer, see :func:`flexred.reduction.algorithms.gramians.sb03od_factor`), never from the Gramians themselves (nor from
the product ``P Q``):

* the factor of a numerically semidefinite Gramian (fast-decaying Hankel singular values, few
  inputs or outputs -- the normal case for flexible structures) is computed accurately, whereas
  ``cholesky(solve_continuous_lyapunov(...))`` fails as soon as rounding makes the computed
  Gramian indefinite (it does for a random 40-state, 2-input system) and squares the condition
  number of the problem;
* the small Hankel singular values are obtained as singular values of a product of factors, to
  an absolute accuracy of about ``eps * sigma_1``, instead of square roots of eigenvalues of
  ``P Q`` (accuracy about ``sqrt(eps) * sigma_1`` for the small ones);
* one real Schur factorization of ``A`` (LAPACK ``dgees``) is shared by both equations
  (``fact='F'``), which makes the whole computation cheaper than two independent ``SB03OD``
  calls, and it gives the real parts of the poles for the stability check.

Checks, each raising :class:`flexred.errors.StabilityError` instead of returning a junk Gramian:
the stability margin ``-max Re λ(A)`` must exceed :data:`~flexred.reduction.algorithms.gramians.DEFAULT_STABILITY_MARGIN_RTOL` times
``||A||_F`` (the rounding resolution of defective poles), SB03OD must report no (near)
singularity, and both factors must pass the relative Lyapunov residual test
(:data:`~flexred.reduction.algorithms.gramians.DEFAULT_LYAPUNOV_RTOL`). The factors are computed by
:func:`flexred.reduction.algorithms.gramians.cholesky_gramian_factors`; this module balances and truncates.

Speed (``benchmarks/balanced.py``, one BLAS thread): for random systems with 8 and 40 states
:func:`balanced_truncation_arrays` with all its checks takes about 1.5x and 0.8x the time of the
bare work "two SB03OD solves + one SVD".
"""

from __future__ import annotations

import functools
import numbers
from dataclasses import dataclass

import numpy as np
import scipy.linalg
import scipy.linalg.lapack

from flexred.errors import FlexredTypeError, FlexredValueError, MinimalityError, StabilityError
from flexred.reduction.algorithms.gramians import (
    DEFAULT_LYAPUNOV_RTOL,
    cholesky_gramian_factors,
)
from flexred.reduction._validation import check_order, check_real_scalar, check_state_space_arrays
from flexred.reduction.result import read_only

__all__ = [
    "DEFAULT_MINIMALITY_RTOL",
    "BalancedTruncationArrays",
    "GramianFactors",
    "balanced_truncation_arrays",
    "gramian_factors",
    "hankel_singular_values",
]

_dgesdd = scipy.linalg.lapack.dgesdd


@functools.lru_cache(maxsize=256)
def _dgesdd_lwork(n: int) -> int:
    """Optimal dgesdd workspace for an n x n SVD (the minimal default is 4x slower at n = 40)."""
    return int(scipy.linalg.lapack.dgesdd_lwork(n, n, compute_uv=1, full_matrices=1)[0])


#: A Hankel singular value ``sigma_i < DEFAULT_MINIMALITY_RTOL * sigma_1`` counts as numerically
#: zero. The square-root method computes sigma_i to an absolute accuracy of roughly
#: ``n * eps * sigma_1`` (about 1e-14 sigma_1 here), so values below 1e-10 sigma_1 carry few or no
#: correct digits and the state directions belonging to them are not determined.
DEFAULT_MINIMALITY_RTOL = 1e-10


@dataclass(frozen=True, eq=False)
class GramianFactors:
    """Cholesky factors of the Gramians of a stable system, and its Hankel singular values.

    Attributes
    ----------
    Lc : numpy.ndarray, shape (n, n)
        Upper triangular factor of the controllability Gramian, ``P = Lc @ Lc.T``.
    Lo : numpy.ndarray, shape (n, n)
        Lower triangular factor of the observability Gramian, ``Q = Lo @ Lo.T``.
    U, hankel_singular_values, Vt : numpy.ndarray
        The SVD ``Lo.T @ Lc = U @ diag(hankel_singular_values) @ Vt``, shapes (n, n), (n,),
        (n, n); singular values descending.
    """

    Lc: np.ndarray
    Lo: np.ndarray
    U: np.ndarray
    hankel_singular_values: np.ndarray
    Vt: np.ndarray

    def __post_init__(self) -> None:
        for name in ("Lc", "Lo", "U", "hankel_singular_values", "Vt"):
            object.__setattr__(self, name, read_only(getattr(self, name)))


@dataclass(frozen=True, eq=False)
class BalancedTruncationArrays:
    """Result of :func:`balanced_truncation_arrays` (plain arrays, no system objects).

    Attributes
    ----------
    A, B, C, D : numpy.ndarray
        Reduced realization, shapes (r, r), (r, m), (p, r), (p, m). For a shifted reduction
        ``A`` already has the shift added back.
    hankel_singular_values : numpy.ndarray, shape (n,)
        Of the (shifted) full system, descending.
    error_bound : float
        ``2 * sum(hankel_singular_values[r:])``.
    shift : float
        The shift ``a`` that was applied (0 for plain balanced truncation).
    T, T_inv : numpy.ndarray or None
        Full balancing transformation, shapes (n, n), when asked for (see
        :class:`flexred.reduction.BalancingTransform`).
    V, W : numpy.ndarray or None
        The truncated projection, shapes (n, r): ``V = T[:, :r]``, ``Wᵀ = T_inv[:r]``, so
        ``A = Wᵀ A_full V`` (shift included), ``B = Wᵀ B_full``, ``C = C_full V``; always set
        by :func:`balanced_truncation_arrays`.
    """

    A: np.ndarray
    B: np.ndarray
    C: np.ndarray
    D: np.ndarray
    hankel_singular_values: np.ndarray
    error_bound: float
    shift: float = 0.0
    T: np.ndarray | None = None
    T_inv: np.ndarray | None = None
    V: np.ndarray | None = None
    W: np.ndarray | None = None

    def __post_init__(self) -> None:
        for name in ("A", "B", "C", "D", "hankel_singular_values", "T", "T_inv", "V", "W"):
            value = getattr(self, name)
            if value is not None:
                object.__setattr__(self, name, read_only(value))

    @property
    def order(self) -> int:
        """Number of states of the reduced model."""
        return self.A.shape[0]


def _factors_and_svd(A: np.ndarray, B: np.ndarray, C: np.ndarray, shift: float, lyapunov_rtol: float):
    """The work of :func:`gramian_factors`, returning plain arrays (hot path, no dataclass)."""
    Lc, Lo = cholesky_gramian_factors(A, B, C, shift, lyapunov_rtol)
    Uo = Lo.T
    U, hsv, Vt, info = _dgesdd(Uo @ Lc, compute_uv=1, full_matrices=1, lwork=_dgesdd_lwork(A.shape[0]))
    if info != 0:
        raise StabilityError(f"the SVD of the Gramian factors failed (LAPACK dgesdd info={info})")
    return Lc, Lo, U, hsv, Vt


def gramian_factors(
    A: np.ndarray,
    B: np.ndarray,
    C: np.ndarray,
    *,
    shift: float = 0.0,
    lyapunov_rtol: float = DEFAULT_LYAPUNOV_RTOL,
) -> GramianFactors:
    """Cholesky factors of the Gramians of ``(A, B, C)`` and the Hankel singular values.

    No input validation beyond stability: callers pass arrays checked by
    :func:`flexred.reduction._validation.check_state_space_arrays`.

    Parameters
    ----------
    A : numpy.ndarray, shape (n, n)
        State matrix, already shifted (``A_original - shift * I``); must be asymptotically stable.
    B : numpy.ndarray, shape (n, m)
    C : numpy.ndarray, shape (p, n)
    shift : float, optional
        Only used in error messages (to report poles of the unshifted system).
    lyapunov_rtol : float, optional
        Largest accepted relative Lyapunov residual (see :data:`DEFAULT_LYAPUNOV_RTOL`).

    Returns
    -------
    GramianFactors

    Raises
    ------
    StabilityError
        If ``A`` is not asymptotically stable, its stability margin ``-max Re λ(A)`` is not
        larger than ``DEFAULT_STABILITY_MARGIN_RTOL * ||A||_F``, SB03OD reports a (nearly)
        singular Lyapunov equation, or a computed factor fails the residual check.
    """
    Lc, Lo, U, hsv, Vt = _factors_and_svd(A, B, C, shift, lyapunov_rtol)
    return GramianFactors(Lc=Lc, Lo=Lo, U=U, hankel_singular_values=hsv, Vt=Vt)


def hankel_singular_values(A, B, C, *, shift: float = 0.0) -> np.ndarray:
    """Hankel singular values of ``(A - shift I, B, C)``, descending (square-root method).

    Parameters
    ----------
    A : array_like, shape (n, n)
    B : array_like, shape (n, m)
    C : array_like, shape (p, n)
    shift : float, optional
        The shift ``a`` >= 0 (1/s); ``A - a I`` must be asymptotically stable.

    Returns
    -------
    numpy.ndarray, shape (n,)
        Read-only; units of the transfer function (output unit / input unit).

    Raises
    ------
    FlexredTypeError
        Non-numeric or complex matrices, ``shift`` not a real number.
    FlexredValueError
        ``shift < 0``.
    DimensionError, NonFiniteError
        Shapes that do not fit together; NaN or infinite entries or shift.
    StabilityError
        ``A - shift I`` not asymptotically stable (the message lists the offending poles).

    Examples
    --------
    >>> import numpy as np
    >>> from flexred.reduction.reductors.balanced import hankel_singular_values
    >>> # 1/(s + 1): one state, sigma_1 = 1/2
    >>> hankel_singular_values(np.array([[-1.0]]), np.array([[1.0]]), np.array([[1.0]])).round(12)
    array([0.5])
    """
    A, B, C, _ = check_state_space_arrays(A, B, C, np.zeros((np.shape(C)[0], np.shape(B)[1])))
    shift = _check_shift(shift)
    return gramian_factors(_shifted(A, shift), B, C, shift=shift).hankel_singular_values


def _check_shift(shift) -> float:
    shift = check_real_scalar(shift, "shift")
    if shift < 0.0:
        raise FlexredValueError(f"shift must be >= 0, got shift={shift!r}")
    return shift


def _shifted(A: np.ndarray, shift: float) -> np.ndarray:
    if shift == 0.0:
        return A
    A_shifted = A.copy()
    A_shifted.flat[:: A.shape[0] + 1] -= shift
    return A_shifted


def _check_rtol(value: float, name: str) -> float:
    if not isinstance(value, numbers.Real) or isinstance(value, (bool, np.bool_)):
        raise FlexredTypeError(f"{name} must be a real number in [0, 1), got {type(value).__name__} {value!r}")
    if not 0.0 <= value < 1.0:
        raise FlexredValueError(f"{name} must be a number in [0, 1), got {name}={value!r}")
    return float(value)


def balanced_truncation_arrays(
    A,
    B,
    C,
    D,
    order: int,
    *,
    shift: float = 0.0,
    return_transform: bool = False,
    minimality_rtol: float = DEFAULT_MINIMALITY_RTOL,
    lyapunov_rtol: float = DEFAULT_LYAPUNOV_RTOL,
) -> BalancedTruncationArrays:
    r"""Square-root balanced truncation of ``(A - shift I, B, C, D)``, shift added back.

    The lean array-level entry point (used by the configuration sweep): inputs are validated
    (cheap checks), but no system objects are built. ``shift = 0`` is plain balanced truncation;
    :func:`flexred.reduction.reductors.shifted.shifted_balanced_truncation_arrays` requires ``shift > 0``.

    Parameters
    ----------
    A : array_like, shape (n, n)
        State matrix (1/s). ``A - shift I`` must be asymptotically stable.
    B : array_like, shape (n, m)
    C : array_like, shape (p, n)
    D : array_like, shape (p, m)
        Feedthrough, copied unchanged into the reduced model.
    order : int
        Number of states kept, ``1 <= order <= n - 1``.
    shift : float, optional
        The shift ``a`` (1/s), default 0. The reduced state matrix is
        :math:`A_r = A_{b,11} + a I` where :math:`A_b = T^{-1}(A - aI)T`.
    return_transform : bool, optional
        Also return the full balancing transformation ``T``, ``T_inv`` (n, n). Needs every
        Hankel singular value to be numerically nonzero.
    minimality_rtol : float, optional
        Hankel singular values below ``minimality_rtol * sigma_1`` count as zero
        (see :data:`DEFAULT_MINIMALITY_RTOL`).
    lyapunov_rtol : float, optional
        Largest accepted relative Lyapunov residual (see :data:`DEFAULT_LYAPUNOV_RTOL`).

    Returns
    -------
    BalancedTruncationArrays

    Raises
    ------
    FlexredTypeError
        Non-numeric or complex matrices, non-integer ``order``, ``shift``, ``minimality_rtol`` or
        ``lyapunov_rtol`` not a real number.
    DimensionError
        Non-square ``A`` or shapes that do not fit together.
    NonFiniteError
        NaN or infinite entries.
    FlexredValueError
        ``order`` outside ``1 .. n - 1``, ``shift < 0``, ``minimality_rtol`` or
        ``lyapunov_rtol`` not a number in ``[0, 1)``.
    StabilityError
        ``A - shift I`` not asymptotically stable (the message lists the offending poles), or
        the Gramian factors fail the residual check.
    MinimalityError
        ``sigma_order < minimality_rtol * sigma_1``: the requested order would keep states
        that are numerically uncontrollable or unobservable.

    Notes
    -----
    With a tie at the truncation point, ``sigma_order == sigma_{order+1}``, the split of the
    balanced states is not unique and the reduced model need not be stable or minimal; the
    bound still holds for the computed model only if it is stable. Check the returned Hankel
    singular values when that matters.

    Examples
    --------
    >>> import numpy as np
    >>> from flexred.reduction.reductors.balanced import balanced_truncation_arrays
    >>> A = np.diag([-1.0, -2.0, -50.0]); B = np.ones((3, 1)); C = np.ones((1, 3))
    >>> out = balanced_truncation_arrays(A, B, C, np.zeros((1, 1)), 2)
    >>> out.A.shape, bool(out.error_bound < 0.02)
    ((2, 2), True)
    """
    A, B, C, D = check_state_space_arrays(A, B, C, D)
    n = A.shape[0]
    order = check_order(order, n)
    shift = _check_shift(shift)
    minimality_rtol = _check_rtol(minimality_rtol, "minimality_rtol")
    lyapunov_rtol = _check_rtol(lyapunov_rtol, "lyapunov_rtol")
    A_shifted = _shifted(A, shift)
    Lc, Lo, U, hsv, Vt = _factors_and_svd(A_shifted, B, C, shift, lyapunov_rtol)
    threshold = minimality_rtol * hsv[0]
    if not hsv[order - 1] > threshold or (return_transform and not hsv[-1] > threshold):
        raise MinimalityError(_minimality_message(hsv, order, minimality_rtol, shift, return_transform))
    scaling = 1.0 / np.sqrt(hsv[:order])
    T_r = (Lc @ Vt[:order].T) * scaling  # (n, r)
    T_inv_r = scaling[:, None] * (U[:, :order].T @ Lo.T)  # (r, n)
    A_r = T_inv_r @ A_shifted @ T_r  # A_b11 of the shifted system
    if shift:
        A_r.flat[:: order + 1] += shift  # shift back: A_r = A_b11 + a I
    B_r = T_inv_r @ B
    C_r = C @ T_r
    T = T_inv = None
    if return_transform:
        scaling_all = 1.0 / np.sqrt(hsv)
        T = (Lc @ Vt.T) * scaling_all
        T_inv = scaling_all[:, None] * (U.T @ Lo.T)
    return BalancedTruncationArrays(
        A=A_r,
        B=B_r,
        C=C_r,
        D=np.array(D, dtype=np.float64),
        hankel_singular_values=hsv,
        error_bound=float(2.0 * np.sum(hsv[order:])),
        shift=float(shift),
        T=T,
        T_inv=T_inv,
        V=T_r,
        W=T_inv_r.T,
    )


def _minimality_message(hsv: np.ndarray, order: int, rtol: float, shift: float, return_transform: bool) -> str:
    n = hsv.size
    n_nonzero = int(np.count_nonzero(hsv > rtol * hsv[0])) if hsv[0] > 0 else 0
    system = "the shifted system (A - shift*I, B, C)" if shift else "the system (A, B, C)"
    head = (
        f"{system} is not minimal: only {n_nonzero} of its {n} Hankel singular values are "
        f"numerically nonzero (sigma_i > {rtol:.1g} * sigma_1; sigma_1 = {hsv[0]:.6g}"
        + (f", sigma_{order} = {hsv[order - 1]:.3g}" if 1 < order <= n else "")
        + "). "
    )
    if n_nonzero == 0:
        return head + "The transfer function is (numerically) zero: B or C vanishes."
    if return_transform and hsv[order - 1] > rtol * hsv[0]:
        return head + (
            "return_transform=True needs a minimal system (the balancing transformation is "
            "singular otherwise); remove the uncontrollable/unobservable part first "
            "(control.minreal) or do not ask for the transform"
        )
    return head + (
        f"order={order} would keep states that are numerically uncontrollable or unobservable; "
        f"use order <= {n_nonzero}, or remove them first with control.minreal"
    )
