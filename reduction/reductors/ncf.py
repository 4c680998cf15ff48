r"""Normalized coprime factors of a plant and their balanced truncation (method ``"ncf_bt"``).

For a continuous-time plant :math:`G = (A, B, C, D)` with :math:`(A, B)` stabilizable and
:math:`(C, A)` detectable -- stable, marginally stable (rigid-body poles at 0, undamped modes on
the :math:`j\omega` axis) or unstable, no shift needed -- let :math:`S = I + D^T D`,
:math:`R = I + D D^T` and let :math:`X \succeq 0`, :math:`Z \succeq 0` be the stabilizing
solutions of the control and filter Riccati equations

.. math::

    A^T X + X A - (X B + C^T D) S^{-1} (B^T X + D^T C) + C^T C = 0, \\
    A Z + Z A^T - (Z C^T + B D^T) R^{-1} (C Z + D B^T) + B B^T = 0 .

With :math:`F = -S^{-1}(B^T X + D^T C)` and :math:`H = -(Z C^T + B D^T) R^{-1}` the normalized
right and left coprime factorizations :math:`G = N M^{-1} = \tilde M^{-1} \tilde N` are
(McFarlane and Glover 1990; Zhou, Doyle and Glover 1996, ch. 13)

.. math::

    \begin{bmatrix} N \\ M \end{bmatrix} =
    \left[\begin{array}{c|c} A + BF & B S^{-1/2} \\ \hline C + DF & D S^{-1/2} \\ F & S^{-1/2}
    \end{array}\right], \qquad
    \begin{bmatrix} \tilde N & \tilde M \end{bmatrix} =
    \left[\begin{array}{c|cc} A + HC & B + HD & H \\ \hline R^{-1/2} C & R^{-1/2} D & R^{-1/2}
    \end{array}\right],

stable, with :math:`N^\sim N + M^\sim M = I` and :math:`\tilde N \tilde N^\sim + \tilde M
\tilde M^\sim = I`. The Hankel singular values of :math:`[\tilde N\ \tilde M]` are
:math:`\sigma_i = \sqrt{\lambda_i(XZ) / (1 + \lambda_i(XZ))} < 1`, and
:math:`b_{\mathrm{opt}}(G) = \sqrt{1 - \sigma_1^2}` is the largest stability margin any
controller achieves (Glover and McFarlane 1989).

Balanced truncation of the stable factor :math:`[\tilde N\ \tilde M]` (Meyer 1990) gives
:math:`[\tilde N_r\ \tilde M_r]`, a left coprime factorization of
:math:`G_r = \tilde M_r^{-1} \tilde N_r`. With the truncated balancing projection
:math:`V, W` (:math:`W^T V = I`) the reduced plant is simply :math:`G_r = (W^T A V, W^T B, C V, D)`
(the output injection :math:`HC` cancels). The bound implemented here
(:attr:`NCFReductionResult.gap_bound`):

.. math::

    \delta_\nu(G, G_r) \le \delta_g(G, G_r)
    \le \bigl\| [\tilde N - \tilde N_r\ \ \tilde M - \tilde M_r] \bigr\|_\infty
    \le 2 \sum_{i > r} \sigma_i ,

capped at 1 (both gaps are at most 1). The last inequality is the balanced-truncation bound of the
stable factor (Enns 1984, Glover 1984); the middle one is Georgiou's formula for the gap
(the directed gap from :math:`G` to :math:`G_r` is :math:`\inf_Q \|[\tilde N\ \tilde M] -
Q [\tilde N_r\ \tilde M_r]\|_\infty` over :math:`Q \in H_\infty` for any coprime factors of
:math:`G_r`, and the two directed gaps agree when one is below 1; Georgiou 1988, Meyer 1990,
Vinnicombe 2001, chs. 2-3); the first is Vinnicombe's (1993) :math:`\delta_\nu \le \delta_g`.

References: D. C. McFarlane, K. Glover, *Robust Controller Design Using Normalized Coprime Factor
Plant Descriptions*, LNCIS 138, Springer 1990; D. G. Meyer, "Fractional balanced reduction: model
reduction via fractional representation", IEEE TAC 35(12), 1990; G. Vinnicombe, "Frequency domain
uncertainty and the graph topology", IEEE TAC 38(9), 1993, and *Uncertainty and Feedback*,
Imperial College Press 2001.
"""

from __future__ import annotations

import numbers
from dataclasses import dataclass
from typing import Any

import numpy as np
import scipy.linalg as sla

from flexred.errors import FlexredTypeError, FlexredValueError, StabilityError
from flexred.reduction._validation import system_arrays
from flexred.reduction.algorithms.gramians import DEFAULT_LYAPUNOV_RTOL
from flexred.reduction.reductors.balanced import (
    DEFAULT_MINIMALITY_RTOL,
    balanced_truncation_arrays,
)
from flexred.reduction.result import Projection, ReductionResult, read_only

__all__ = [
    "NCFReductionResult",
    "NormalizedCoprimeFactors",
    "ncf_balanced_truncation",
    "normalized_coprime_factors",
    "optimal_stability_margin",
]

#: a Riccati solution counts as stabilizing when max Re λ(A + BF) < -STABILIZING_RTOL * scale
STABILIZING_RTOL = 1e-9
#: PBH test: a mode is uncontrollable (unobservable) when σ_min([A - λI, B]) < PBH_RTOL * ||[A, B]||
PBH_RTOL = 1e-8


def _inv_sqrt(S: np.ndarray) -> np.ndarray:
    """``S^{-1/2}`` of a symmetric positive definite matrix (eigendecomposition)."""
    w, U = np.linalg.eigh(S)
    return (U / np.sqrt(w)) @ U.T


@dataclass(frozen=True, eq=False)
class NormalizedCoprimeFactors:
    r"""The normalized right and left coprime factors of a plant ``G = (A, B, C, D)``.

    Attributes
    ----------
    A, B, C, D : numpy.ndarray, shapes (n, n), (n, m), (p, n), (p, m)
        The plant's realization.
    X, Z : numpy.ndarray, shape (n, n)
        Stabilizing solutions of the control and filter Riccati equations (module docstring).
    F : numpy.ndarray, shape (m, n)
        ``-S^{-1}(BᵀX + DᵀC)``: ``A + BF`` is stable.
    H : numpy.ndarray, shape (n, p)
        ``-(ZCᵀ + BDᵀ)R^{-1}``: ``A + HC`` is stable.
    """

    A: np.ndarray
    B: np.ndarray
    C: np.ndarray
    D: np.ndarray
    X: np.ndarray
    Z: np.ndarray
    F: np.ndarray
    H: np.ndarray

    def __post_init__(self) -> None:
        for name in ("A", "B", "C", "D", "X", "Z", "F", "H"):
            object.__setattr__(self, name, read_only(getattr(self, name)))

    def right_graph_symbol(self) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
        r"""Realization of :math:`[N; M]` (outputs: the ``p`` plant outputs, then the ``m`` inputs).

        Returns
        -------
        tuple of numpy.ndarray
            ``(A + BF, B S^{-1/2}, [C + DF; F], [D; I] S^{-1/2})``, shapes (n, n), (n, m),
            (p + m, n), (p + m, m); inner: :math:`N^\sim N + M^\sim M = I`.
        """
        m = self.B.shape[1]
        s_half = _inv_sqrt(np.eye(m) + self.D.T @ self.D)
        return (
            self.A + self.B @ self.F,
            self.B @ s_half,
            np.vstack([self.C + self.D @ self.F, self.F]),
            np.vstack([self.D, np.eye(m)]) @ s_half,
        )

    def left_graph_symbol(self) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
        r"""Realization of :math:`[\tilde N\ \ \tilde M]` (inputs: the ``m`` plant inputs, then the ``p`` outputs).

        Returns
        -------
        tuple of numpy.ndarray
            ``(A + HC, [B + HD, H], R^{-1/2} C, R^{-1/2} [D, I])``, shapes (n, n), (n, m + p),
            (p, n), (p, m + p); co-inner: :math:`\tilde N \tilde N^\sim + \tilde M \tilde M^\sim = I`.
        """
        p = self.C.shape[0]
        r_half = _inv_sqrt(np.eye(p) + self.D @ self.D.T)
        return (
            self.A + self.H @ self.C,
            np.hstack([self.B + self.H @ self.D, self.H]),
            r_half @ self.C,
            r_half @ np.hstack([self.D, np.eye(p)]),
        )

    def hankel_singular_values(self) -> np.ndarray:
        r""":math:`\sqrt{\lambda_i(XZ)/(1 + \lambda_i(XZ))}`, descending, shape (n,) (closed form)."""
        lam = np.sort(np.clip(np.linalg.eigvals(self.X @ self.Z).real, 0.0, None))[::-1]
        return np.sqrt(lam / (1.0 + lam))


def _pbh_failures(A: np.ndarray, M: np.ndarray, *, columns: bool) -> list[complex]:
    """Eigenvalues of ``A`` in the closed right half plane at which ``[A - λI, M]`` (or its dual) loses rank."""
    n = A.shape[0]
    scale = max(np.linalg.norm(A, 2), np.linalg.norm(M, 2), 1e-300)
    bad = []
    for lam in np.linalg.eigvals(A):
        if lam.real < -np.sqrt(np.finfo(float).eps) * scale:
            continue
        block = np.hstack([A - lam * np.eye(n), M]) if columns else np.vstack([A - lam * np.eye(n), M])
        if np.linalg.svd(block, compute_uv=False)[-1] < PBH_RTOL * scale:
            bad.append(complex(lam))
    return bad


def _format(values: list[complex], limit: int = 6) -> str:
    shown = ", ".join(f"{v.real:.4g}{v.imag:+.4g}j" for v in values[:limit])
    return "[" + shown + (f", ... ({len(values) - limit} more)" if len(values) > limit else "") + "]"


def _diagnose(A: np.ndarray, B: np.ndarray, C: np.ndarray, name: str) -> str:
    """Why no stabilizing Riccati solution exists: the modes that fail the PBH test."""
    parts = []
    uncontrollable = _pbh_failures(A, B, columns=True)
    if uncontrollable:
        parts.append(
            f"(A, B) is not stabilizable: modes {_format(uncontrollable)} in the closed right half plane "
            "(rigid-body or undamped modes included) are not excited by any input"
        )
    unobservable = _pbh_failures(A, C, columns=False)
    if unobservable:
        parts.append(
            f"(C, A) is not detectable: modes {_format(unobservable)} in the closed right half plane "
            "are not seen by any output"
        )
    if not parts:
        parts.append(
            "the Riccati solver failed although (A, B) and (C, A) pass the PBH test at the poles with "
            "Re >= 0 (badly scaled realization?)"
        )
    return (
        f"{name}: no normalized coprime factorization: "
        + "; ".join(parts)
        + ". Remove those modes (control.minreal) or add the missing actuator/sensor"
    )


def _stabilizing_solution(a, b, q, r, s, closed_loop, name: str, diagnose) -> np.ndarray:
    try:
        X = sla.solve_continuous_are(a, b, q, r, s=s)
    except (np.linalg.LinAlgError, ValueError) as exc:
        raise StabilityError(diagnose() + f" (scipy: {exc})") from exc
    X = (X + X.T) / 2
    if not np.isfinite(X).all():
        raise StabilityError(diagnose())
    poles = np.linalg.eigvals(closed_loop(X))
    scale = max(1.0, np.linalg.norm(a, 1))
    if poles.real.max() >= -STABILIZING_RTOL * scale:
        raise StabilityError(diagnose() + f" ({name}: closed loop max Re pole {poles.real.max():.3g})")
    return X


def normalized_coprime_factors(sys: Any, name: str = "sys") -> NormalizedCoprimeFactors:
    """The normalized coprime factors of ``sys`` from its control and filter Riccati equations.

    Parameters
    ----------
    sys : control.StateSpace, control.TransferFunction, SecondOrderModel, ReductionResult or tuple (A, B, C, D)
        Continuous-time plant; any pole location, ``(A, B)`` stabilizable and ``(C, A)`` detectable.
    name : str
        Argument name for error messages.

    Returns
    -------
    NormalizedCoprimeFactors

    Raises
    ------
    StabilityError
        No stabilizing Riccati solution: the message names the modes in the closed right half
        plane that no input excites or no output sees (PBH test).
    FlexredTypeError, FlexredValueError, DimensionError, NonFiniteError
        As :func:`flexred.reduction._validation.system_arrays`.

    Examples
    --------
    >>> import control
    >>> from flexred.reduction.reductors.ncf import normalized_coprime_factors
    >>> ncf = normalized_coprime_factors(control.tf([1.0], [1.0, 0.0]))   # 1/s: X = Z = 1
    >>> round(float(ncf.X[0, 0]), 12), round(float(ncf.hankel_singular_values()[0] ** 2), 12)
    (1.0, 0.5)
    """
    A, B, C, D = (np.array(x, dtype=float) for x in system_arrays(sys, name))
    n, m = B.shape
    p = C.shape[0]
    S = np.eye(m) + D.T @ D
    R = np.eye(p) + D @ D.T

    def diagnose() -> str:
        return _diagnose(A, B, C, name)

    X = _stabilizing_solution(
        A, B, C.T @ C, S, C.T @ D, lambda X: A - B @ np.linalg.solve(S, B.T @ X + D.T @ C), "control Riccati", diagnose
    )
    Z = _stabilizing_solution(
        A.T,
        C.T,
        B @ B.T,
        R,
        B @ D.T,
        lambda Z: A.T - C.T @ np.linalg.solve(R, C @ Z + D @ B.T),
        "filter Riccati",
        diagnose,
    )
    F = -np.linalg.solve(S, B.T @ X + D.T @ C)
    H = -np.linalg.solve(R, C @ Z + D @ B.T).T
    return NormalizedCoprimeFactors(A=A, B=B, C=C, D=D, X=X, Z=Z, F=F, H=H)


def optimal_stability_margin(sys: Any) -> float:
    r"""The largest stability margin of any controller, :math:`b_{\mathrm{opt}}(G) = \sqrt{1 - \|[\tilde N\ \tilde M]\|_H^2}`.

    Equal to :math:`1/\sqrt{1 + \lambda_{\max}(XZ)}` (Glover and McFarlane 1989), dimensionless in
    (0, 1]; achieved (in the limit) by the central H∞ loop-shaping controller.
    """
    ncf = normalized_coprime_factors(sys)
    lam = max(float(np.linalg.eigvals(ncf.X @ ncf.Z).real.max()), 0.0)
    return float(1.0 / np.sqrt(1.0 + lam))


@dataclass(frozen=True, eq=False)
class NCFReductionResult(ReductionResult):
    r"""A :class:`ReductionResult` of ``ncf_bt`` with its a-priori gap bound.

    ``hankel_singular_values`` are those of the normalized left coprime factor
    :math:`[\tilde N\ \tilde M]` (dimensionless, < 1), ``shift`` is 0 (no shift is used) and
    ``error_bound`` is None: the H∞ error of ``G - G_r`` itself is not bounded (it is infinite
    when a rigid-body pole moves).

    Attributes
    ----------
    factor_error_bound : float
        :math:`2 \sum_{i > r} \sigma_i \ge \|[\tilde N - \tilde N_r\ \ \tilde M - \tilde M_r]\|_\infty`.
    gap_bound : float
        ``min(1, factor_error_bound)`` :math:`\ge \delta_g(G, G_r) \ge \delta_\nu(G, G_r)`.
    """

    factor_error_bound: float = 1.0
    gap_bound: float = 1.0

    def __reduce__(self):
        base_function, base_args = super().__reduce__()
        return (_rebuild_ncf_result, (base_args, self.factor_error_bound, self.gap_bound))


def _rebuild_ncf_result(base_args, factor_error_bound, gap_bound):
    from flexred.reduction.result import rebuild_result

    base = rebuild_result(*base_args)
    return NCFReductionResult(
        reduced=base.reduced,
        hankel_singular_values=base.hankel_singular_values,
        shift=base.shift,
        order=base.order,
        error_bound=base.error_bound,
        method=base.method,
        transform=base.transform,
        projection=base.projection,
        factor_error_bound=factor_error_bound,
        gap_bound=gap_bound,
    )


def ncf_balanced_truncation(
    sys: Any,
    order: int,
    shift: float = 0.0,
    *,
    minimality_rtol: float = DEFAULT_MINIMALITY_RTOL,
    lyapunov_rtol: float = DEFAULT_LYAPUNOV_RTOL,
) -> NCFReductionResult:
    r"""Reduce ``sys`` by balanced truncation of its normalized left coprime factors (``"ncf_bt"``).

    No shift and no special case for rigid-body or undamped modes: the Riccati equations of the
    factorization handle any pole location of a stabilizable, detectable plant. The bound
    (module docstring) is :math:`\delta_\nu(G, G_r) \le \delta_g(G, G_r) \le \min(1, 2\sum_{i>r}\sigma_i)`.

    Parameters
    ----------
    sys : control.StateSpace, control.TransferFunction, SecondOrderModel or tuple (A, B, C, D)
        Continuous-time plant with ``n`` states.
    order : int
        States kept, ``1 <= order <= n - 1``.
    shift : float, optional
        Accepted for the registry's signature ``(sys, order, shift)`` and not used (must be a finite
        number >= 0); the result has ``shift = 0``.
    minimality_rtol, lyapunov_rtol : float, optional
        As in :func:`flexred.reduction.reductors.balanced.balanced_truncation_arrays` (applied to the factor).

    Returns
    -------
    NCFReductionResult
        ``reduced = (WᵀAV, WᵀB, CV, D)`` with the signal names of ``sys`` and states ``xb[0], ...``
        (balanced coordinates of the factor), ``projection`` (``V``, ``W``), ``gap_bound``,
        ``factor_error_bound``, ``method="ncf_bt"``.

    Raises
    ------
    StabilityError
        ``sys`` not stabilizable or not detectable (the message names the modes).
    MinimalityError
        ``order`` above the number of numerically nonzero Hankel singular values of the factor.
    FlexredTypeError, FlexredValueError, DimensionError, NonFiniteError
        Bad ``sys``, ``order`` or ``shift``.

    Examples
    --------
    A rigid-body mode and two undamped flexible modes, no shift:

    >>> import control
    >>> from flexred.reduction.reductors.ncf import ncf_balanced_truncation
    >>> G = control.tf([1.0], [1.0, 0.0, 0.0]) + control.tf([0.1], [1.0, 0.0, 4.0]) + control.tf([0.01], [1.0, 0.0, 100.0])
    >>> result = ncf_balanced_truncation(G, 4)
    >>> result.reduced.nstates, bool(result.gap_bound < 0.01)
    (4, True)
    """
    from flexred.reduction.reductors.shifted import full_state_labels, signal_labels

    if isinstance(shift, bool) or not isinstance(shift, numbers.Real) or not np.isfinite(shift) or shift < 0:
        raise FlexredValueError(f"shift must be a finite number >= 0 (not used by ncf_bt), got shift={shift!r}")
    ncf = normalized_coprime_factors(sys)
    if isinstance(order, bool) or not isinstance(order, numbers.Integral):
        raise FlexredTypeError(f"order must be an integer, got {type(order).__name__} {order!r}")
    Af, Bf, Cf, Df = ncf.left_graph_symbol()
    arrays = balanced_truncation_arrays(
        Af, Bf, Cf, Df, order, minimality_rtol=minimality_rtol, lyapunov_rtol=lyapunov_rtol
    )
    V, W = np.asarray(arrays.V), np.asarray(arrays.W)
    import control

    states = [f"xb[{i}]" for i in range(arrays.order)]
    reduced = control.ss(W.T @ ncf.A @ V, W.T @ ncf.B, ncf.C @ V, np.array(ncf.D), states=states, **signal_labels(sys))
    projection = Projection(V=V, W=W, full_states=full_state_labels(sys, V.shape[0]), reduced_states=tuple(states))
    factor_bound = float(arrays.error_bound)
    return NCFReductionResult(
        reduced=reduced,
        hankel_singular_values=arrays.hankel_singular_values,
        shift=0.0,
        order=arrays.order,
        error_bound=None,
        method="ncf_bt",
        transform=None,
        projection=projection,
        factor_error_bound=factor_bound,
        gap_bound=min(1.0, factor_bound),
    )
