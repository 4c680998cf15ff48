r"""Reductions that scale to large sparse finite-element models (issue 9 item 5).

The dense route (:func:`flexred.reduction.reductors.shifted.shifted_balanced_truncation` on the ``2 n``-state
first-order model) costs :math:`O(n^3)` time and :math:`O(n^2)` memory per configuration: a real
Schur form and two Lyapunov solves of order ``2 n``. For structural models whose damping the
undamped modes diagonalize (none, Rayleigh :math:`\alpha M + \beta K`, modal ratios), the
controllable and observable part on the line ``Re s = a`` is carried by the lowest modes, so

1. a sparse partial eigendecomposition :math:`K\phi = \omega^2 M\phi` gives the lowest ``k``
   modes, certified (:mod:`flexred.reduction.reductors.large_modes`: block shift-invert Krylov about
   ``sigma < 0``, one sparse LU of :math:`K - \sigma M`, positive definite even with rigid-body
   modes; every pair residual-checked; the count below a cutoff confirmed by the inertia of
   :math:`K - \tau M`): :math:`O(n k^2)` time, :math:`O(n k)` memory, plus the count's
   factorization (dense Bunch–Kaufman up to 4,000 coordinates);
2. the Galerkin projection onto these modes is a modal model with ``M = I``,
   :math:`K = \Omega^2`, :math:`\Delta = \Phi^T D \Phi` (diagonal for Rayleigh / modal damping);
3. its shifted Gramians are known in closed form, mode pair by mode pair
   (:func:`flexred.reduction.algorithms.gramians.modal_gramians`): with :math:`A_i = [[0, 1], [-\omega_i^2, -d_i]]` and
   :math:`b_i = [0; \beta_i^T]`, block ``(i, j)`` of ``P`` solves the 2 × 2 Sylvester equation
   :math:`(A_i - aI)P_{ij} + P_{ij}(A_j - aI)^T + b_i b_j^T = 0` (a 4 × 4 linear system), and
   the same for ``Q`` with the output rows; :math:`O(k^2)` small solves, vectorized;
4. square-root balanced truncation of the ``2 k``-state modal model (:math:`O(k^3)`), the shift
   added back; or any registered method applied to the small modal model.

The error is that of the balanced truncation of the ``k``-mode model plus the contribution of the
modes not computed; both are estimated on the result (:class:`ErrorEstimate`: a bound for
undamped and Rayleigh-damped models, :func:`dropped_modes_bound`), and ``benchmarks/large.py``
measures the error against the full sparse model on a dense frequency grid
(:func:`shifted_frequency_error`). For damping that the modes do not diagonalize the modal model
has a full ``Δ``; its Gramians are then solved densely at size ``2 k`` (still no :math:`O(n^3)`
step).

Examples
--------
>>> from flexred.models.examples.fe_arm import fe_arm
>>> model = fe_arm(20).sparse_model([0.0, 1.0])
>>> out = modal_shifted_balanced_truncation(model, 10, 2.0, n_modes=30)
>>> out.result.reduced.nstates, out.n_modes
(10, 30)
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
import scipy.sparse as sp
import scipy.sparse.linalg as spla

from flexred.errors import FlexredTypeError, FlexredValueError
from flexred.models.checks import check_real_scalar
from flexred.reduction._validation import check_order, check_positive_real
from flexred.reduction.reductors.large_modes import (
    RESIDUAL_RTOL,
    ModeCertificate,
    ModesNotCertifiedError,
    certified_lowest_modes,
)
from flexred.reduction.result import ReductionResult
from flexred.reduction.reductors import structure_damped as sd
from flexred.reduction.reductors.methods import get_method
from flexred.reduction.algorithms.gramians import dense_gramians, modal_gramians, psd_square_root
from flexred.reduction.algorithms.modal import modal_first_order
from flexred.reduction.reductors.structure_damped import DampedModalForm

__all__ = [
    "ModalTruncation",
    "ErrorEstimate",
    "LargeReduction",
    "ModesNotCertifiedError",
    "lowest_modes",
    "dropped_modes_bound",
    "modal_shifted_balanced_truncation",
    "large_reduction",
    "sparse_frequency_response",
    "shifted_frequency_error",
]

#: ``Φᵀ D Φ`` with off-diagonal part below this fraction (Frobenius) counts as diagonal; the
#: closed-form Gramians then use its diagonal (a relative perturbation of the damping of that size)
DIAGONAL_RTOL = 1e-8

#: below this many coordinates (or for k > n / DENSE_MODES_FRACTION) the modes come from a dense
#: ``eigh``: the block Krylov space (about 4 k columns) would then be a large part of the space
DENSE_EIGH_BELOW = 400
DENSE_MODES_FRACTION = 8

#: default eigensolver shift ``sigma = -SIGMA_RTOL ||K||_1 / ||M||_1`` (see :func:`lowest_modes`)
SIGMA_RTOL = 1e-8

#: a computed ω² with ``|ω²| <= RIGID_RTOL ||K||_1 / ||M||_1`` counts as a rigid-body mode (exactly 0)
RIGID_RTOL = 1e-9

#: the first flexible ω² must exceed the rigid threshold by this factor, else the split is refused
RIGID_GAP_MIN = 10.0


def _check_sparse_model(model):
    from flexred.models.sparse_second_order import SparseSecondOrderModel

    if not isinstance(model, SparseSecondOrderModel):
        raise FlexredTypeError(f"model must be a SparseSecondOrderModel, got {type(model).__name__}")
    return model


@dataclass(frozen=True, eq=False)
class ModalTruncation(DampedModalForm):
    r"""The lowest ``k`` undamped modes of a sparse model and the modal (Galerkin) model on them.

    Attributes
    ----------
    omega_squared : ndarray, shape (k,)
        Ascending; rigid modes exactly 0.
    damping : ndarray, shape (k, k)
        :math:`\Phi^T D \Phi` (zeros when undamped).
    input_matrix : ndarray, shape (k, m)
    position_output, velocity_output, acceleration_output : ndarray, shapes (p, k), (p_v, k), (p_a, k)
    basis : ndarray, shape (n, k)
        ``M``-orthonormal mode shapes.
    n_rigid : int
    inputs, outputs : tuple of str

    certificate : ModeCertificate or None
        How the modes were checked (residuals, inertia count below a cutoff; see
        :mod:`flexred.reduction.reductors.large_modes`).
    rigid_threshold : float
        ``RIGID_RTOL ||K||_1 / ||M||_1`` (1/s²): computed ``|ω²|`` at or below it are rigid modes.
    rigid_rounding : float
        Largest ``|ω²|`` that was set to 0 (the rounding level of the rigid modes; 0 without them).

    The fields and their validation are those of
    :class:`~flexred.reduction.reductors.structure_damped.DampedModalForm`, here with ``k <= n`` modes.
    """

    certificate: ModeCertificate | None = field(default=None)
    rigid_threshold: float = field(default=0.0)
    rigid_rounding: float = field(default=0.0)

    @property
    def rigid_flexible_gap(self) -> float:
        """First flexible ``ω²`` over the rigid threshold (``inf`` without flexible modes): the split's margin."""
        flexible = self.omega_squared[self.n_rigid :]
        if flexible.size == 0:
            return float("inf")
        return float(flexible[0] / max(self.rigid_threshold, np.finfo(float).tiny))

    @property
    def diagonal_damping(self) -> bool:
        """True when ``Φᵀ D Φ`` is diagonal to :data:`DIAGONAL_RTOL` (Frobenius, relative): Rayleigh, modal or none.

        (Rounding leaves off-diagonal entries of about ``eps ||D||``, far above ``eps`` times the
        diagonal of the lowest modes, so an exact test would never pass.)
        """
        off = self.damping - np.diag(np.diag(self.damping))
        return bool(np.linalg.norm(off) <= DIAGONAL_RTOL * max(np.linalg.norm(self.damping), 1e-300))

    def second_order_model(self):
        """The modal model as a dense :class:`~flexred.models.second_order.SecondOrderModel` (``M = I``)."""
        from flexred.models.second_order import SecondOrderModel

        k = self.n_modes
        return SecondOrderModel(
            M=np.eye(k),
            K=np.diag(self.omega_squared),
            B=np.array(self.input_matrix),
            C=np.array(self.position_output),
            damping=np.array(self.damping) if np.any(self.damping) else None,
            C_velocity=np.array(self.velocity_output),
            C_acceleration=np.array(self.acceleration_output),
            coordinates=tuple(f"eta{i + 1}" for i in range(k)),
            inputs=self.inputs,
            outputs=self.outputs,
        )

    def first_order(self):
        """``(A, B, C, D)`` of the modal model, state ``[η (k), η' (k)]``."""
        return modal_first_order(
            self.omega_squared,
            self.damping,
            self.input_matrix,
            self.position_output,
            self.velocity_output,
            self.acceleration_output,
        )


def lowest_modes(model, n_modes: int, *, sigma: float | None = None) -> ModalTruncation:
    r"""The lowest ``n_modes`` undamped modes of a sparse model, residual-checked and counted complete.

    :func:`flexred.reduction.reductors.large_modes.certified_lowest_modes`: block shift-invert Krylov (dense
    ``eigh`` for ``n <`` :data:`DENSE_EIGH_BELOW` or ``8 k > n``), every pair's relative residual
    checked, and the number of eigenvalues below a cutoff in the first gap after the ``k``-th
    counted by the inertia of :math:`K - \tau M` (symmetric indefinite factorization). The
    rigid/flexible split is relative to ``||K||_1 / ||M||_1`` (about the largest ω²):
    :data:`RIGID_RTOL` times it is the rigid threshold, and the first flexible ω² must exceed it
    :data:`RIGID_GAP_MIN` times (the margin is :attr:`ModalTruncation.rigid_flexible_gap`).

    Parameters
    ----------
    model : SparseSecondOrderModel
    n_modes : int
        ``1 <= k <= n``.
    sigma : float, optional
        Negative shift (1/s²) of the factorization :math:`K - \sigma M`; default
        ``-SIGMA_RTOL ||K||_1 / ||M||_1``. It must be below every eigenvalue (``K - σM`` positive
        definite) and well above the rounding level of the rigid ω² (``eps ||K||/||M||``).

    Returns
    -------
    ModalTruncation
        With its :class:`~flexred.reduction.reductors.large_modes.ModeCertificate`.

    Raises
    ------
    FlexredValueError
        ``n_modes`` out of range, ``sigma >= 0``, an ``ω²`` below ``-RIGID_RTOL ||K||_1/||M||_1``
        (indefinite ``K``), a flexible ω² within :data:`RIGID_GAP_MIN` of the rigid threshold.
    ModesNotCertifiedError
        The modes fail their residual test or the inertia count disagrees with them.
    """
    model = _check_sparse_model(model)
    n = model.n
    k = check_order(n_modes, n + 1, "n_modes")  # 1 .. n
    M = model.M.tocsc()
    K = model.K.tocsc()
    scale = float(spla.norm(K, 1) / spla.norm(M, 1))  # about the largest ω²
    if sigma is None:
        sigma = -SIGMA_RTOL * scale
    sigma = check_real_scalar(sigma, "sigma")
    if not sigma < 0:
        raise FlexredValueError(f"sigma must be < 0 (K - sigma M positive definite), got sigma={sigma!r}")
    threshold = RIGID_RTOL * scale
    values, Phi, certificate = certified_lowest_modes(
        K, M, k, sigma, dense=bool(n < DENSE_EIGH_BELOW or DENSE_MODES_FRACTION * k > n), zero_below=threshold
    )
    # rounding puts the rigid ω² at about eps ||K|| / ||M||; the threshold is relative to that scale
    # (not to the largest computed ω², which grows with k)
    if values[0] < -threshold:
        raise FlexredValueError(
            f"model.K: not positive semidefinite (lowest ω² = {values[0]:.6g} < -{RIGID_RTOL:g} ||K||_1/||M||_1)"
        )
    rigid = np.abs(values) <= threshold
    flexible = values[~rigid]
    if flexible.size and flexible[0] <= RIGID_GAP_MIN * threshold:
        raise FlexredValueError(
            f"model.K: ω² = {flexible[0]:.6g} is within {RIGID_GAP_MIN:g}x of the rigid threshold {threshold:.3g} "
            f"(= {RIGID_RTOL:g} ||K||_1/||M||_1): neither clearly rigid nor flexible"
        )
    rounding = float(np.abs(values[rigid]).max(initial=0.0))
    values = np.where(rigid, 0.0, values)
    D = Phi.T @ (model.damping @ Phi) if model.is_damped else np.zeros((k, k))
    return ModalTruncation(
        omega_squared=values,
        damping=(D + D.T) / 2,
        input_matrix=Phi.T @ model.B,
        position_output=model.C @ Phi,
        velocity_output=model.C_velocity @ Phi,
        acceleration_output=model.C_acceleration @ Phi,
        basis=Phi,
        n_rigid=int(rigid.sum()),
        inputs=model.inputs,
        outputs=model.outputs,
        certificate=certificate,
        rigid_threshold=threshold,
        rigid_rounding=rounding,
    )


@dataclass(frozen=True)
class ErrorEstimate:
    r"""Error of a large reduction on the line ``Re s = shift``: the dropped modes plus the truncation.

    Attributes
    ----------
    shift : float
        ``a`` (1/s) of the line.
    band : float
        ``ω_b = sqrt(λ_cut) / 2`` (rad/s), half the lowest dropped natural frequency (certified lower
        bound ``λ_cut`` of the dropped ω² from the inertia count).
    dropped : float
        Contribution of the modes not computed for ``|Im s| <= band``: with damping that the modes
        diagonalize (none or Rayleigh :math:`\alpha M + \beta K`), a bound of
        :math:`\sup\|G(s) - G_k(s)\|_2` there (:func:`dropped_modes_bound`); otherwise the exact
        DC value :math:`\|G(0) - G_k(0)\|_2` of the dropped modes, a lower estimate.
    dropped_whole_line : float
        A bound over the whole line (``inf`` where none is available); it can be far above the
        in-band one when the inputs excite the stiff mesh modes (finite-element torque inputs).
    truncation : float
        ``2 Σ_{i > r} σ_i`` of the ``k``-mode model on the line: a bound of its balanced
        truncation (``method="modal_shifted_bt"``), an estimate for the second-order methods.
    is_bound : bool
        True when ``total`` bounds :math:`\|G(s) - G_r(s)\|_2` on the line for ``|Im s| <= band``.
    note : str
        Which case applies.
    """

    shift: float
    band: float
    dropped: float
    dropped_whole_line: float
    truncation: float
    is_bound: bool
    note: str

    @property
    def total(self) -> float:
        """``dropped + truncation`` (for ``|Im s| <= band``)."""
        return float(self.dropped + self.truncation)


@dataclass(frozen=True, eq=False)
class LargeReduction:
    """Result of the scalable reductions: the reduction and the modal truncation it was built on.

    Attributes
    ----------
    result : ReductionResult
        The reduced model (``hankel_singular_values`` of the shifted ``k``-mode model).
    modes : ModalTruncation
        The lowest ``k`` modes that were computed (with their certificate).
    error_estimate : ErrorEstimate or None
        Dropped modes plus truncation (see :class:`ErrorEstimate`).
    """

    result: ReductionResult
    modes: ModalTruncation
    error_estimate: ErrorEstimate | None = None

    @property
    def n_modes(self) -> int:
        """Number of modes computed ``k``."""
        return self.modes.n_modes


def _is_rayleigh(model, seed: int = 0) -> bool:
    """True when ``D = α M + β K`` (or no damping), tested on two random vectors (relative 1e-10)."""
    if not model.is_damped:
        return True
    rng = np.random.default_rng(seed)
    X = rng.standard_normal((model.n, 2))
    A = np.column_stack([model.M @ X[:, 0], model.K @ X[:, 0]])
    coef, *_ = np.linalg.lstsq(A, model.damping @ X[:, 0], rcond=None)
    DX = model.damping @ X
    fit = coef[0] * (model.M @ X) + coef[1] * (model.K @ X)
    return bool(np.linalg.norm(DX - fit) <= 1e-10 * np.linalg.norm(DX))


def _tail_gram_norms(
    model, modes: ModalTruncation, X: np.ndarray, kept_rows: np.ndarray, sigma: float, lower: float, lu_M, lu_S
) -> tuple[float, float]:
    r"""``(||Φ_⊥ᵀ X||, ||Ω_⊥⁻¹ Φ_⊥ᵀ X||)`` of the dropped modes from one solve each (upper bounds).

    :math:`\Phi_\perp\Phi_\perp^T = M^{-1} - \Phi\Phi^T` and
    :math:`\Phi_\perp\Omega_\perp^{-2}\Phi_\perp^T \preceq (1 + |\sigma|/\lambda_{cut})
    [(K - \sigma M)^{-1} - \Phi(\Omega^2 - \sigma I)^{-1}\Phi^T]` (every dropped
    :math:`\omega^2 \ge \lambda_{cut}`); the rounding of the differences is added.
    """
    if X.shape[1] == 0:
        return 0.0, 0.0
    eps = np.finfo(float).eps
    full0 = X.T @ lu_M.solve(X)
    full1 = X.T @ lu_S.solve(X)
    kept0 = kept_rows.T @ kept_rows
    kept1 = kept_rows.T @ (kept_rows / (modes.omega_squared - sigma)[:, None])
    out = []
    for full, kept, factor in ((full0, kept0, 1.0), (full1, kept1, 1.0 + abs(sigma) / lower)):
        diff = (full - kept + (full - kept).T) / 2
        slack = 16 * eps * (modes.n_modes + X.shape[0] ** 0.5) * np.abs(full).max(initial=0.0) * X.shape[1]
        top = float(np.linalg.eigvalsh(diff).max(initial=0.0)) if diff.size else 0.0
        out.append(np.sqrt(factor * max(top + slack, 0.0)))
    return out[0], out[1]


def dropped_modes_bound(model, modes: ModalTruncation, shift: float) -> ErrorEstimate:
    r"""The modes not computed: bounds of their contribution on ``Re s = shift`` where they exist.

    With damping that the modes diagonalize (none or Rayleigh), each dropped mode adds
    :math:`c_i b_i^T / (s^2 + d_i s + \omega_i^2)`, ``d_i >= 0``. With :math:`X = C\Phi_\perp`,
    :math:`Y = \Phi_\perp^T B` and every dropped :math:`\omega_i^2 \ge \lambda_{cut}`:

    * for ``|Im s| <= ω_b = sqrt(λ_cut)/2``: :math:`|s^2 + d_i s + \omega_i^2| \ge
      \mathrm{Re}(\cdot) \ge \omega_i^2 - \omega_b^2 \ge \tfrac34\omega_i^2`, so
      :math:`\|G_\perp\| \le \tfrac43 \|X\Omega_\perp^{-1}\|\,\|\Omega_\perp^{-1}Y\|`
      (position outputs; velocity outputs: :math:`\tfrac43 \omega_b` times the same with
      :math:`C_v`), ``dropped``;
    * on the whole line (``a > 0``): :math:`|s^2 + d_i s + \omega_i^2| \ge 2 a\omega_i` gives
      :math:`\min(\|X\Omega_\perp^{-1}\|\|Y\|, \|X\|\|\Omega_\perp^{-1}Y\|)/(2a)`, and
      :math:`|s/(s^2 + d_i s + \omega_i^2)| \le 1/a` gives :math:`\|C_v\Phi_\perp\|\|Y\|/a`,
      ``dropped_whole_line``.

    The norms come from one sparse solve with ``M`` and one with ``K - σM`` per matrix
    (:func:`_tail_gram_norms`). Otherwise (general damping or acceleration outputs) ``dropped`` is
    the exact DC value of the dropped modes, :math:`\|C(K_f^{+} - \Phi_f\Omega_f^{-2}\Phi_f^T)B\|`,
    a lower estimate, and ``dropped_whole_line`` is ``inf``.

    Parameters
    ----------
    model : SparseSecondOrderModel
    modes : ModalTruncation
        Its lowest modes (with a certificate: the count bounds the dropped ω² from below).
    shift : float
        ``a >= 0`` (1/s).

    Returns
    -------
    ErrorEstimate
        ``truncation = 0`` (the caller adds its own).
    """
    model = _check_sparse_model(model)
    n, k = model.n, modes.n_modes
    if k == n:
        return ErrorEstimate(
            shift=shift,
            band=float("inf"),
            dropped=0.0,
            dropped_whole_line=0.0,
            truncation=0.0,
            is_bound=True,
            note="all modes computed",
        )
    scale = float(spla.norm(model.K, 1) / spla.norm(model.M, 1))
    sigma = -SIGMA_RTOL * scale
    cert = modes.certificate
    # every dropped ω² is >= lower: the count certifies that no eigenvalue below the cutoff was
    # missed; computed ones between k and the cutoff are residual-checked (accurate far below 1e-3)
    if cert is not None and cert.found == k:
        lower = float(cert.cutoff)
    else:
        lower = float(modes.omega_squared[-1]) * (1.0 - 1e-3)
    if not lower > modes.rigid_threshold:
        return ErrorEstimate(
            shift=shift,
            band=0.0,
            dropped=float("inf"),
            dropped_whole_line=float("inf"),
            truncation=0.0,
            is_bound=False,
            note="rigid modes were dropped: the modes must include every rigid mode",
        )
    band = 0.5 * np.sqrt(lower)
    lu_M = spla.splu(model.M.tocsc())
    lu_S = spla.splu((model.K - sigma * model.M).tocsc())

    def norms(X, kept):
        return _tail_gram_norms(model, modes, np.asarray(X), np.asarray(kept), sigma, lower, lu_M, lu_S)

    nb0, nb1 = norms(model.B, modes.input_matrix)
    nc0, nc1 = norms(np.asarray(model.C).T, np.asarray(modes.position_output).T)
    ncv0, ncv1 = norms(np.asarray(model.C_velocity).T, np.asarray(modes.velocity_output).T)
    diagonal = _is_rayleigh(model)
    if diagonal and model.C_acceleration.shape[0] == 0:
        in_band = (4.0 / 3.0) * np.hypot(nc1 * nb1, band * ncv1 * nb1)
        if shift > 0:
            whole = np.hypot(min(nc1 * nb0, nc0 * nb1) / (2.0 * shift), ncv0 * nb0 / shift)
        else:
            whole = float("inf")
        return ErrorEstimate(
            shift=shift,
            band=float(band),
            dropped=float(in_band),
            dropped_whole_line=float(whole),
            truncation=0.0,
            is_bound=True,
            note="bound of the dropped modes for |Im s| <= band (damping diagonal in the modes)",
        )
    dc = _dropped_dc(model, modes, lu_S, sigma)
    why = "damping not diagonal in the modes" if not diagonal else "acceleration outputs"
    return ErrorEstimate(
        shift=shift,
        band=float(band),
        dropped=dc,
        dropped_whole_line=float("inf"),
        truncation=0.0,
        is_bound=False,
        note=f"{why}: DC value of the dropped modes (a lower estimate of their peak)",
    )


def _dropped_dc(model, modes: ModalTruncation, lu_S, sigma: float) -> float:
    """``||C Φ_⊥ Ω_⊥⁻² Φ_⊥ᵀ B||`` by a few steps of iterative refinement of ``K_f⁻¹ = ((K - σM)⁻¹ ...)``."""
    # K X = B - M Φ_r Φ_rᵀ B on the flexible subspace: solve (K - σM) X = B_f - σ M X by fixed-point
    # iteration (converges fast, |σ| << the lowest flexible ω²), X M-orthogonal to the rigid modes
    Phi = modes.basis
    r = modes.n_rigid
    Pr = Phi[:, :r]
    B = np.asarray(model.B)
    Bf = B - model.M @ (Pr @ (Pr.T @ B))
    X = lu_S.solve(Bf)
    for _ in range(6):
        X = X - Pr @ (Pr.T @ (model.M @ X))
        X = lu_S.solve(Bf - sigma * (model.M @ X))
    X = X - Pr @ (Pr.T @ (model.M @ X))
    flexible = modes.omega_squared[r:]
    kept = modes.position_output[:, r:] @ (modes.input_matrix[r:] / flexible[:, None])
    return float(np.linalg.norm(np.asarray(model.C) @ X - kept, 2))


def _with_estimate(model, result: ReductionResult, modes: ModalTruncation, shift: float) -> LargeReduction:
    """The :class:`LargeReduction` with its :class:`ErrorEstimate` (dropped modes + ``2 Σ_{i>r} σ_i``)."""
    dropped = dropped_modes_bound(model, modes, shift)
    hsv = np.sort(np.asarray(result.hankel_singular_values, dtype=float))[::-1]
    truncation = float(2.0 * hsv[result.order :].sum())
    bt = result.method == "modal_shifted_bt"
    note = dropped.note + (
        "; truncation: balanced-truncation bound of the k-mode model"
        if bt
        else f"; truncation: 2 Σ tail Hankel singular values (an estimate for {result.method})"
    )
    # the bound assumes exact modes: it is claimed only when every pair meets the nominal residual
    # tolerance, not merely its rounding level (stiff FE spectra: the modes are accurate only to
    # ~1e-5 there, and the k-mode model's own error can then exceed the estimate)
    cert = modes.certificate
    exact_enough = cert is not None and bool(np.all(cert.residuals <= RESIDUAL_RTOL))
    if dropped.is_bound and bt and not exact_enough:
        note += (
            f"; not a bound: mode residuals up to {cert.residuals.max():.2g} (rounding level of this "
            f"spectrum) exceed {RESIDUAL_RTOL:g}, and the bound assumes exact modes"
        )
    estimate = ErrorEstimate(
        shift=shift,
        band=dropped.band,
        dropped=dropped.dropped,
        dropped_whole_line=dropped.dropped_whole_line,
        truncation=truncation,
        is_bound=bool(dropped.is_bound and bt and exact_enough),
        note=note,
    )
    return LargeReduction(result=result, modes=modes, error_estimate=estimate)


def _check_shift(shift) -> float:
    shift = check_real_scalar(shift, "shift")
    if shift < 0.0:
        raise FlexredValueError(f"shift must be >= 0 (0 only for damped models), got shift={shift!r}")
    return shift


def _default_modes(order: int, n: int) -> int:
    return int(min(n - 1, max(6 * order, 40)))


def modal_shifted_balanced_truncation(
    model, order: int, shift: float, *, n_modes: int | None = None, sigma: float | None = None
) -> LargeReduction:
    r"""The report's shifted balanced truncation, scaled: lowest modes, closed-form Gramians, square-root BT.

    Parameters
    ----------
    model : SparseSecondOrderModel
        Sparse ``M``, ``K`` (and ``D``), any output kinds.
    order : int
        States kept (any, ``1 <= order < 2 k``).
    shift : float
        ``a > 0`` (1/s); ``a = 0`` (plain balanced truncation on the imaginary axis) when every
        mode is damped.
    n_modes : int, optional
        Modes computed ``k`` (default ``max(6 order, 40)``, at most ``n - 1``).
    sigma : float, optional
        Shift of the eigensolver (see :func:`lowest_modes`).

    Returns
    -------
    LargeReduction
        ``result.method = "modal_shifted_bt"``; ``result.error_bound`` is the shifted-BT bound
        ``2 Σ_{i>r} σ_i`` of the ``k``-mode model; ``error_estimate`` adds the modes not computed
        (a bound for undamped and Rayleigh-damped models, :class:`ErrorEstimate`).

    Raises
    ------
    FlexredValueError
        ``shift < 0`` (or 0 with an undamped mode), ``order`` out of range, ``n_modes`` out of range.
    ModesNotCertifiedError
        The lowest modes could not be certified (:func:`lowest_modes`).
    """
    import control

    shift = _check_shift(shift)
    model = _check_sparse_model(model)
    k = _default_modes(order, model.n) if n_modes is None else n_modes
    modes = lowest_modes(model, k, sigma=sigma)
    k = modes.n_modes
    order = check_order(order, 2 * k)
    if shift == 0.0 and (modes.n_rigid or np.linalg.eigvalsh(modes.damping).min() <= 0.0):
        raise FlexredValueError(
            "shift=0 needs every mode damped (Φᵀ D Φ positive definite, no rigid modes); use shift > 0"
        )
    A, B, C, D = modes.first_order()  # state [η; η']
    perm = np.empty(2 * k, dtype=int)  # to interleaved [η_1, η_1', ...]
    perm[0::2] = np.arange(k)
    perm[1::2] = k + np.arange(k)
    Ai, Bi, Ci = A[np.ix_(perm, perm)], B[perm], C[:, perm]
    if modes.diagonal_damping:  # none, Rayleigh, modal damping: closed form
        P, Q = modal_gramians(modes.omega_squared, np.diag(modes.damping), modes.input_matrix, Ci, shift)
    else:
        P, Q = dense_gramians(Ai - shift * np.eye(2 * k), Bi, Ci)
    R = psd_square_root(P, drop_rtol=1e-14)
    L = psd_square_root(Q, drop_rtol=1e-14)
    U, hsv, Vt = np.linalg.svd(L.T @ R, full_matrices=False)
    if order > hsv.size or hsv[order - 1] <= 1e-13 * hsv[0]:
        raise FlexredValueError(
            f"order={order}: only {int(np.count_nonzero(hsv > 1e-13 * hsv[0]))} Hankel singular values of the "
            f"{k}-mode model are numerically nonzero at shift={shift}"
        )
    s = 1.0 / np.sqrt(hsv[:order])
    T = (R @ Vt[:order].T) * s
    Ti = s[:, None] * (U[:, :order].T @ L.T)
    A_r = Ti @ (Ai - shift * np.eye(2 * k)) @ T + shift * np.eye(order)
    reduced = control.ss(
        A_r,
        Ti @ Bi,
        Ci @ T,
        D,
        inputs=list(model.inputs),
        outputs=list(model.outputs),
        states=[f"xb{i + 1}" for i in range(order)],
    )
    hsv_all = np.zeros(2 * k)
    hsv_all[: hsv.size] = hsv
    result = ReductionResult(
        reduced=reduced,
        hankel_singular_values=hsv_all,
        shift=shift,
        order=order,
        error_bound=float(2.0 * hsv[order:].sum()),
        method="modal_shifted_bt",
        transform=None,
    )
    return _with_estimate(model, result, modes, shift)


def large_reduction(
    model,
    order: int,
    shift: float,
    *,
    method: str = "modal_shifted_bt",
    n_modes: int | None = None,
    sigma: float | None = None,
    **options,
) -> LargeReduction:
    """Reduce a sparse model through its lowest modes with any method.

    ``method="modal_shifted_bt"`` is :func:`modal_shifted_balanced_truncation`; the second-order
    methods (``"structure_bt"``, ``"structure_bt_free"``, ``"rigid_modal"``, ``"rigid_shifted_bt"``)
    are applied, in their :mod:`flexred.reduction.reductors.structure_damped` form, to the ``k``-mode modal
    model (:meth:`ModalTruncation.second_order_model`, ``O(k^3)``), so the rigid modes stay exact
    and the structure-preserving method keeps ``M_r, D_r, K_r`` definite. (``rigid_shifted_bt``
    runs the report's balanced truncation on the flexible part, whose rounding-margin check may
    refuse finite-element spectra; the others do not need it.)

    Raises
    ------
    FlexredValueError
        Unknown method, and the errors of the method.
    """
    if method == "modal_shifted_bt":
        return modal_shifted_balanced_truncation(model, order, shift, n_modes=n_modes, sigma=sigma, **options)
    get_method(method)  # unknown names: the registry's error
    second_order = {
        "rigid_modal": sd.damped_rigid_modal_truncation,
        "rigid_shifted_bt": sd.damped_rigid_shifted_balanced_truncation,
        "structure_bt": lambda *a, **o: sd.damped_structure_preserving_second_order(*a, **o).result,
        "structure_bt_free": lambda *a, **o: (
            sd.damped_structure_preserving_second_order(*a, keep_rigid=False, dc_correction=False, **o).result
        ),
    }
    if method not in second_order:
        raise FlexredValueError(
            f"method {method!r} has no scalable form; use 'modal_shifted_bt' or one of {sorted(second_order)}"
        )
    model = _check_sparse_model(model)
    k = _default_modes(order, model.n) if n_modes is None else n_modes
    modes = lowest_modes(model, k, sigma=sigma)
    # the modal truncation itself is the methods' modal form: its rigid/flexible split (relative to
    # ||K||/||M||, lowest_modes) is kept, not decided again relative to the largest computed ω²
    result = second_order[method](modes, order, shift, **options)
    return _with_estimate(model, result, modes, shift)


def sparse_frequency_response(model, s_values) -> np.ndarray:
    r"""``G(s)`` of a sparse second-order model at complex points, shape (len(s), p_all, m).

    One sparse LU of :math:`s^2 M + s D + K` per point; position, velocity and acceleration rows
    are :math:`C X`, :math:`s C_v X`, :math:`s^2 C_a X` with :math:`X = (s^2M + sD + K)^{-1}B`.
    """
    model = _check_sparse_model(model)
    M, K = model.M.tocsc(), model.K.tocsc()
    D = model.damping.tocsc() if model.is_damped else None
    out = []
    for s in np.atleast_1d(np.asarray(s_values, dtype=complex)):
        Z = (s * s) * M + K + (s * D if D is not None else 0)
        X = spla.splu(sp.csc_matrix(Z)).solve(model.B.astype(complex))
        out.append(np.vstack([model.C @ X, s * (model.C_velocity @ X), s * s * (model.C_acceleration @ X)]))
    return np.array(out)


def shifted_frequency_error(model, reduced, shift: float, omegas) -> float:
    r"""``max_ω σ_max(G(a + jω) - G_r(a + jω))`` on a frequency grid (a lower bound of the H∞ error on ``Re s = a``).

    Parameters
    ----------
    model : SparseSecondOrderModel
    reduced : control.StateSpace
    shift : float
        ``a`` (1/s).
    omegas : array_like
        Frequencies (rad/s); include 0 and resolve the resonances of the kept band.
    """
    s_values = shift + 1j * np.asarray(omegas, dtype=float)
    G = sparse_frequency_response(model, s_values)
    A, B, C, D = (np.asarray(x) for x in (reduced.A, reduced.B, reduced.C, reduced.D))
    worst = 0.0
    I = np.eye(A.shape[0])
    for s, Gs in zip(s_values, G):
        Gr = C @ np.linalg.solve(s * I - A, B) + D
        worst = max(worst, float(np.linalg.norm(Gs - Gr, 2)))
    return worst
