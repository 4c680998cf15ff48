"""Batched shifted balanced truncation of second-order models, for the configuration sweep.

A sweep reduces hundreds to hundreds of thousands of small models that differ only in their
configuration. Calling a per-model routine (python-control's ``balred``, scipy's Lyapunov
solver) costs 100-200 µs per model in call overhead and Schur decompositions alone. This module
does the same mathematics for a whole stack of models with numpy's stacked linear algebra
(``cholesky``, ``eigh``, ``svd``, ``solve``, ``matmul`` over a leading axis) and the structure of
an undamped second-order model:

1. *Modal form.* With ``M = L Lᵀ`` and ``L⁻¹ K L⁻ᵀ = V Ω² Vᵀ``, the mass-normalized modes
   ``Φ = L⁻ᵀ V`` decouple ``M q'' + K q = B u`` into ``η_i'' + ω_i² η_i = β_i u`` with
   ``β = Φᵀ B`` and ``y = γ η``, ``γ = C Φ``. In the state ``x = [η_1, η_1', η_2, η_2', ...]``
   the shifted matrix ``A - aI`` is block diagonal with blocks
   ``A_i = [[-a, 1], [-ω_i², -a]]`` (a Jordan block at ``-a`` for a rigid-body mode).
2. *Gramians in closed form per block pair.* The (i, j) 2×2 blocks of the controllability and
   observability Gramians of the shifted system are

   .. math::

      P_{ij} = (β_i·β_j)\\, G_{ij},\\quad A_i G_{ij} + G_{ij} A_j^T = -e_2 e_2^T, \\qquad
      Q_{ij} = (γ_i·γ_j)\\, H_{ij},\\quad A_i^T H_{ij} + H_{ij} A_j = -e_1 e_1^T,

   whose solutions are rational in ``a, ω_i², ω_j²``
   (:func:`flexred.reduction.algorithms.gramians.undamped_block_pair_solutions`); they exist because every eigenvalue of ``A - aI`` has real part ``-a < 0``.
3. *Square-root balancing.* ``P = Lp Lpᵀ``, ``Q = Lq Lqᵀ`` (Cholesky factors; symmetric
   square roots from ``eigh`` for a model with a nearly uncontrollable or unobservable mode), ``Lqᵀ Lp = U Σ Vᵀ``, and the order-``r``
   truncation ``T = Lp V_r Σ_r^{-1/2}``, ``T⁻¹ = Σ_r^{-1/2} U_rᵀ Lqᵀ``; the reduced model is
   ``(T⁻¹ (A - aI) T + aI, T⁻¹ B, C T, 0)`` and its H∞ error on ``Re s = a`` is at most
   ``2 Σ_{k>r} σ_k``.

The Hankel singular values and the reduced transfer function do not depend on the state
coordinates of the full model, so they equal those of the report's algorithm applied to
``A = [[0, I], [-M⁻¹K, 0]]``; ``tests/test_sweep.py`` checks this against scipy's Lyapunov
solver and python-control.

The registry method ``structure_bt`` (second-order balanced truncation with a Galerkin projection,
poles on the jω axis) is here too, :func:`structure_bt`, with the closed-form step responses of its
modal reduced models, :func:`modal_step_response_errors` (``tests/test_sweep_fast_steps.py``).
Each model of a stack is processed independently of the others
(no reductions across the stack), so the numbers of one model do not depend on which other
models share its batch.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from flexred.models.errors import FlexredValueError
from flexred.reduction.algorithms.gramians import stacked_psd_factors, undamped_modal_gramians

__all__ = [
    "ModalForm",
    "BatchedReduction",
    "modal_form",
    "balance_and_truncate",
    "orders_for_tolerance",
    "full_step_responses",
    "reduced_step_responses",
    "step_response_errors",
    "batched_expm",
    "count_rhp",
    "BatchedModalReduction",
    "shifted_hsv",
    "structure_bt",
    "modal_step_response_errors",
]

#: size [bytes] of the response arrays of one batch of :func:`step_response_errors` (cache-sized)
STEP_BATCH_BYTES = 1 << 20

#: relative size below which an eigenvalue of L⁻¹KL⁻ᵀ is taken as a rigid-body mode (exactly 0)
RIGID_TOLERANCE = 1e-10


def _readonly(*arrays: np.ndarray) -> None:
    for a in arrays:
        a.flags.writeable = False


@dataclass(frozen=True)
class ModalForm:
    """Mass-normalized modal form of a stack of undamped second-order models.

    Attributes
    ----------
    omega2 : ndarray, shape (N, n)
        Squared natural frequencies ω_i² [rad²/time²], ascending; rigid-body modes are exactly 0.
    Phi : ndarray, shape (N, n, n)
        Mass-normalized mode shapes (columns): ``Φᵀ M Φ = I``, ``Φᵀ K Φ = diag(ω²)``.
    beta : ndarray, shape (N, n, m)
        Modal input matrix ``Φᵀ B``.
    gamma : ndarray, shape (N, p, n)
        Modal output matrix ``C Φ``.
    """

    omega2: np.ndarray
    Phi: np.ndarray
    beta: np.ndarray
    gamma: np.ndarray

    @property
    def n_rigid(self) -> np.ndarray:
        """Number of rigid-body modes (ω = 0) per model, shape (N,)."""
        return np.count_nonzero(self.omega2 == 0.0, axis=-1)

    @property
    def frequencies(self) -> np.ndarray:
        """Natural frequencies ω_i [rad/time], shape (N, n), ascending."""
        return np.sqrt(self.omega2)

    def state_space(self, shift: float = 0.0) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Return the modal first-order realization ``(A - shift·I, B, C)`` of every model.

        The state is ``x = [η_1, η_1', ..., η_n, η_n']``; shapes (N, 2n, 2n), (N, 2n, m), (N, p, 2n).
        """
        N, n = self.omega2.shape
        A = np.zeros((N, 2 * n, 2 * n))
        idx = np.arange(n)
        A[:, 2 * idx, 2 * idx] = -shift
        A[:, 2 * idx + 1, 2 * idx + 1] = -shift
        A[:, 2 * idx, 2 * idx + 1] = 1.0
        A[:, 2 * idx + 1, 2 * idx] = -self.omega2
        B = np.zeros((N, 2 * n, self.beta.shape[-1]))
        B[:, 2 * idx + 1, :] = self.beta
        C = np.zeros((N, self.gamma.shape[1], 2 * n))
        C[:, :, 2 * idx] = self.gamma
        return A, B, C


def modal_form(M: np.ndarray, K: np.ndarray, B: np.ndarray, C: np.ndarray) -> ModalForm:
    """Modal decomposition of ``M q'' + K q = B u``, ``y = C q`` for a stack of models.

    Parameters
    ----------
    M, K : ndarray, shape (N, n, n)
        Symmetric positive definite mass and symmetric positive semidefinite stiffness
        matrices (validated by the caller, see :func:`flexred.reduction.sweep.check_mass_stiffness`).
    B : ndarray, shape (n, m)
        Input matrix.
    C : ndarray, shape (p, n)
        Position output matrix.

    Returns
    -------
    ModalForm
    """
    L = np.linalg.cholesky(M)
    L_inv = np.linalg.inv(L)
    K_tilde = L_inv @ K @ np.swapaxes(L_inv, -1, -2)
    K_tilde = 0.5 * (K_tilde + np.swapaxes(K_tilde, -1, -2))
    omega2, V = np.linalg.eigh(K_tilde)
    scale = np.maximum(np.abs(omega2).max(axis=-1, keepdims=True), np.finfo(float).tiny)
    omega2 = np.where(omega2 <= RIGID_TOLERANCE * scale, 0.0, omega2)
    Phi = np.swapaxes(L_inv, -1, -2) @ V
    beta = np.swapaxes(Phi, -1, -2) @ B
    gamma = C @ Phi
    _readonly(omega2, Phi, beta, gamma)
    return ModalForm(omega2=omega2, Phi=Phi, beta=beta, gamma=gamma)


@dataclass(frozen=True)
class BatchedReduction:
    """Shifted balanced truncation of a stack of models (NaN-padded to a common maximum order).

    Attributes
    ----------
    hsv : ndarray, shape (N, 2n)
        Hankel singular values of the shifted systems, descending.
    order : ndarray of int, shape (N,)
        Order of each reduced model.
    A, B, C, D : ndarray, shapes (N, r_max, r_max), (N, r_max, m), (N, p, r_max), (N, p, m)
        Reduced models (shifted back), entries beyond ``order`` are NaN.
    bound : ndarray, shape (N,)
        ``2 Σ_{k > order} σ_k``: H∞ bound of the error on ``Re s = shift``.
    valid : ndarray of bool, shape (N,)
        False where ``σ_order`` vanishes relative to ``σ_1`` (the truncation is not defined);
        such models are NaN.
    """

    hsv: np.ndarray
    order: np.ndarray
    A: np.ndarray
    B: np.ndarray
    C: np.ndarray
    D: np.ndarray
    bound: np.ndarray
    valid: np.ndarray


def orders_for_tolerance(hsv: np.ndarray, tol: float) -> np.ndarray:
    """Smallest order ``r ≥ 1`` with ``2 Σ_{k>r} σ_k ≤ tol``, per model; shape (N,) of int.

    The full order ``2n`` (bound 0) is returned where no smaller order meets ``tol``.
    """
    tails = 2.0 * np.cumsum(hsv[:, ::-1], axis=-1)[:, ::-1]  # tails[:, k] = 2 Σ_{i≥k} σ_i (0-based)
    tails = np.concatenate([tails[:, 1:], np.zeros((hsv.shape[0], 1))], axis=-1)  # bound at order k+1
    meets = tails <= tol
    return np.argmax(meets, axis=-1) + 1


def balance_and_truncate(
    modal: ModalForm,
    shift: float,
    orders: np.ndarray | None,
    r_max: int,
    *,
    tol: float | None = None,
    singular_tolerance: float = 1e-10,
) -> BatchedReduction:
    """Shifted square-root balanced truncation of every model of ``modal``.

    Parameters
    ----------
    modal : ModalForm
        Stack of N models with n modes (2n states).
    shift : float
        Shift ``a > 0`` [1/time].
    orders : ndarray of int, shape (N,), or None
        Order of each reduced model, ``1 ≤ orders ≤ 2n``; None: chosen by ``tol``
        (:func:`orders_for_tolerance`).
    r_max : int
        Size the reduced matrices are padded to (``≥ orders.max()``).
    tol : float, optional
        Bound tolerance, used when ``orders`` is None.
    singular_tolerance : float
        Models whose ``σ_order / σ_1`` is below this are marked invalid (NaN); the default is
        ``flexred.reduction.reductors.balanced.DEFAULT_MINIMALITY_RTOL``, where the per-model
        ``shifted_balanced_truncation`` raises ``MinimalityError``.

    Returns
    -------
    BatchedReduction
    """
    A_hat, B_m, C_m = modal.state_space(shift)
    P, Q = undamped_modal_gramians(modal.omega2, modal.beta, modal.gamma, shift)
    Lp = stacked_psd_factors(P)
    Lq = stacked_psd_factors(Q)
    U, s, Vh = np.linalg.svd(np.swapaxes(Lq, -1, -2) @ Lp)
    N = s.shape[0]
    m, p = B_m.shape[-1], C_m.shape[-2]
    orders = orders_for_tolerance(s, tol) if orders is None else np.asarray(orders, dtype=int)
    A_r = np.full((N, r_max, r_max), np.nan)
    B_r = np.full((N, r_max, m), np.nan)
    C_r = np.full((N, p, r_max), np.nan)
    D_r = np.zeros((N, p, m))
    sigma_r = s[np.arange(N), orders - 1]
    valid = sigma_r > singular_tolerance * s[:, 0]
    for r in np.unique(orders):
        sel = np.flatnonzero((orders == r) & valid)
        if sel.size == 0:
            continue
        inv_sqrt = 1.0 / np.sqrt(s[sel, :r])
        T = Lp[sel] @ np.swapaxes(Vh[sel, :r, :], -1, -2) * inv_sqrt[:, None, :]
        T_inv = inv_sqrt[:, :, None] * (np.swapaxes(U[sel, :, :r], -1, -2) @ np.swapaxes(Lq[sel], -1, -2))
        Br = T_inv @ B_m[sel]
        Cr = C_m[sel] @ T
        # fix the sign of each balanced state (largest |entry| of its B row positive): the
        # balanced realization is then unique for distinct σ, whatever the full model's coordinates
        pick = np.argmax(np.abs(Br), axis=-1)
        signs = np.sign(np.take_along_axis(Br, pick[..., None], axis=-1))[..., 0]
        signs[signs == 0] = 1.0
        T = T * signs[:, None, :]
        T_inv = T_inv * signs[:, :, None]
        Ar = T_inv @ A_hat[sel] @ T + shift * np.eye(r)
        A_r[sel, :r, :r] = Ar
        B_r[sel, :r, :] = Br * signs[:, :, None]
        C_r[sel, :, :r] = Cr * signs[:, None, :]
    tails = np.concatenate([2.0 * np.cumsum(s[:, ::-1], axis=-1)[:, ::-1][:, 1:], np.zeros((N, 1))], axis=-1)
    bound = tails[np.arange(N), orders - 1]
    D_r[~valid] = np.nan
    bound = np.where(valid, bound, np.nan)
    for a in (s, orders, A_r, B_r, C_r, D_r, bound, valid):
        a.flags.writeable = False
    return BatchedReduction(hsv=s, order=orders, A=A_r, B=B_r, C=C_r, D=D_r, bound=bound, valid=valid)


def _modal_step_shapes(modal: ModalForm, times: np.ndarray) -> np.ndarray:
    """Step response of each mode, ``(1 - cos ω t)/ω²`` (``t²/2`` for ω = 0); shape (N, n, nt)."""
    w2 = modal.omega2[:, :, None]  # (N, n, 1)
    t = times[None, None, :]
    rigid = w2 == 0.0
    safe = np.where(rigid, 1.0, w2)
    shape = 2.0 * np.sin(0.5 * np.sqrt(w2) * t) ** 2 / safe  # = (1 - cos ωt)/ω², without cancellation
    return np.where(rigid, 0.5 * t * t, shape)


def _uniform_step(times: np.ndarray) -> float | None:
    """The step ``Δt`` of a uniform grid ``0, Δt, 2Δt, ...``; None for any other grid."""
    if times.ndim != 1 or times.size < 2 or times[0] != 0.0:
        return None
    dt = float(times[-1]) / (times.size - 1)
    if dt <= 0.0 or not np.allclose(np.diff(times), dt, rtol=1e-9, atol=0.0):
        return None
    return dt


def _time_blocks(nt: int) -> tuple[int, int]:
    """Split ``nt`` samples ``k = jL + l`` into ``J`` blocks of ``L`` (a power of 2, about √nt)."""
    L = 1 << max(1, int(np.ceil(np.log2(max(2.0, np.ceil(np.sqrt(nt)))))))
    return L, -(-nt // L)


def _full_block_outputs(
    modal: ModalForm, dt: float, L: int, J: int, feedthrough: np.ndarray | None = None
) -> np.ndarray:
    """Full step responses at ``t = (jL + l) Δt``, laid out (N, p, L, J, m) (closed form, one matmul).

    Each mode's step response ``c(t) = (1 - cos ωt)/ω²`` with velocity ``s(t) = sin(ωt)/ω`` obeys
    ``c(T + τ) = cos(ωτ) c(T) + s(τ) s(T) + c(τ)`` exactly (``(T + τ)²/2 = T²/2 + τT + τ²/2``
    for a rigid mode), so ``y(T_j + τ_l) = Σ_i γ_i [cos(ω_iτ_l), s_i(τ_l)] [c_i(T_j); s_i(T_j)] β_iᵀ
    + Σ_i γ_i c_i(τ_l) β_iᵀ``: one product of a (p·L × 2n+m) by a (2n+m × J·m) matrix per model,
    with sines and cosines at only L + J instants. A ``feedthrough`` ``D`` (N, p, m) is added to the
    constant part of the product (the response of ``y = γ η + D u``, no extra pass over the samples).
    """
    w2 = modal.omega2
    N, n = w2.shape
    gamma, beta = modal.gamma, modal.beta
    p, m = gamma.shape[1], beta.shape[-1]
    rigid = (w2 == 0.0)[:, :, None]
    w = np.sqrt(w2)[:, :, None]
    safe_w = np.where(rigid, 1.0, w)

    def shapes(t):  # c(t), s(t), each (N, n, len(t))
        phase = w * t
        c = np.where(rigid, 0.5 * t * t, 2.0 * np.sin(0.5 * phase) ** 2 / (safe_w * safe_w))
        s = np.where(rigid, t, np.sin(phase) / safe_w)
        return c, s

    tau = dt * np.arange(L)
    c_tau, s_tau = shapes(tau)
    cos_tau = np.cos(w * tau)  # 1 for a rigid mode
    c_T, s_T = shapes(dt * L * np.arange(J))
    W = np.empty((N, p, L, 2 * n + m))
    W[..., 0 : 2 * n : 2] = gamma[:, :, None, :] * np.swapaxes(cos_tau, -1, -2)[:, None, :, :]
    W[..., 1 : 2 * n : 2] = gamma[:, :, None, :] * np.swapaxes(s_tau, -1, -2)[:, None, :, :]
    W[..., 2 * n :] = (gamma @ (c_tau[:, :, :, None] * beta[:, :, None, :]).reshape(N, n, L * m)).reshape(N, p, L, m)
    if feedthrough is not None:
        W[..., 2 * n :] += feedthrough[:, :, None, :]
    X = np.zeros((N, 2 * n + m, J, m))
    X[:, 0 : 2 * n : 2] = c_T[:, :, :, None] * beta[:, :, None, :]
    X[:, 1 : 2 * n : 2] = s_T[:, :, :, None] * beta[:, :, None, :]
    X[:, 2 * n :] = np.eye(m)[:, None, :]
    return (W.reshape(N, p * L, 2 * n + m) @ X.reshape(N, 2 * n + m, J * m)).reshape(N, p, L, J, m)


def _reduced_block_outputs(A, B, C, D, dt: float, L: int, J: int) -> np.ndarray:
    """Reduced step responses at ``t = (jL + l) Δt``, laid out (N, p, L, J, m); exact zero-order hold.

    With ``Φ = e^{AΔt}`` and ``Γ = ∫_0^{Δt} e^{As} ds B`` (one exponential of ``[[A, B], [0, 0]]Δt``),
    the step response's states obey ``x((k + h)Δt) = Φ^h x(kΔt) + x(hΔt)`` and the outputs
    ``y(T_j + τ_l) = C Φ^l x(T_j) + C x(τ_l) + D``. The rows ``C Φ^l`` (l < L), the states
    ``x(τ_l)`` (l ≤ L) and ``x(T_j)`` (j < J) are built by doubling (``log₂ L + log₂ J`` products
    with the squares ``Φ^{2^s}``), then one (p·L × r+m) by (r+m × J·m) product gives all samples.
    """
    N, r, m = B.shape
    p = C.shape[1]
    aug = np.zeros((N, r + m, r + m))
    aug[:, :r, :r] = A * dt
    aug[:, :r, r:] = B * dt
    E = batched_expm(aug)
    power = np.ascontiguousarray(E[:, :r, :r])  # Φ^h, h = 1, 2, 4, ...
    W = np.empty((N, L, p, r))  # rows C Φ^l
    W[:, 0] = C
    x_tau = np.zeros((N, r, L + 1, m))  # columns x(τ_l), l = 0..L
    x_tau[:, :, 1] = E[:, :r, r:]
    h = 1
    while h < L:  # W[h:2h] = W[:h] Φ^h, x(τ_{h+l}) = Φ^h x(τ_l) + x(τ_h), l = 1..h
        W[:, h : 2 * h] = (W[:, :h].reshape(N, h * p, r) @ power).reshape(N, h, p, r)
        x_tau[:, :, h + 1 : 2 * h + 1] = (power @ x_tau[:, :, 1 : h + 1].reshape(N, r, h * m)).reshape(
            N, r, h, m
        ) + x_tau[:, :, h : h + 1]
        power = power @ power
        h *= 2
    # power = Φ^L now; block starts x(T_j), T_j = jLΔt, by doubling over j
    x_T = np.zeros((N, r, J, m))
    if J > 1:
        x_T[:, :, 1] = x_tau[:, :, L]
    h = 1
    while h < J - 1:
        k = min(h, J - 1 - h)  # x(T_{h+j}) = Φ^{hL} x(T_j) + x(T_h), j = 1..k
        x_T[:, :, h + 1 : h + 1 + k] = (power @ x_T[:, :, 1 : k + 1].reshape(N, r, k * m)).reshape(N, r, k, m) + x_T[
            :, :, h : h + 1
        ]
        power = power @ power
        h *= 2
    Wfull = np.empty((N, p, L, r + m))
    Wfull[..., :r] = np.swapaxes(W, 1, 2)
    Wfull[..., r:] = (C @ x_tau[:, :, :L].reshape(N, r, L * m)).reshape(N, p, L, m) + D[:, :, None, :]
    X = np.empty((N, r + m, J, m))
    X[:, :r] = x_T
    X[:, r:] = np.eye(m)[:, None, :]
    return (Wfull.reshape(N, p * L, r + m) @ X.reshape(N, r + m, J * m)).reshape(N, p, L, J, m)


def _samples(Y: np.ndarray, nt: int) -> np.ndarray:
    """(N, p, L, J, m) block layout -> (N, nt, p, m) in time order."""
    N, p, L, J, m = Y.shape
    return Y.transpose(0, 3, 2, 1, 4).reshape(N, J * L, p, m)[:, :nt]


def _abs_max_of_samples(Y: np.ndarray, nt: int) -> np.ndarray:
    """Largest |entry| over the first ``nt`` samples of a block layout (N, p, L, J, m); shape (N,).

    The samples beyond ``nt`` (the end of the last block) are set to 0 in place, so that the
    reduction runs over contiguous memory.
    """
    N, p, L, J, m = Y.shape
    Y[:, :, nt - (J - 1) * L :, J - 1, :] = 0.0
    flat = Y.reshape(N, -1)
    return np.maximum(flat.max(axis=1), -flat.min(axis=1))


def _abs_max_per_channel(Y: np.ndarray, nt: int) -> np.ndarray:
    """Largest |entry| over the first ``nt`` samples of a block layout (N, p, L, J, m), per output
    and input; shape (N, p, m). Zeroes the samples beyond ``nt`` in place (as :func:`_abs_max_of_samples`).

    The extremes are taken over ``L`` first (rows of ``J·m`` contiguous numbers), then over ``J``:
    a reduction over both axes at once runs an inner loop of length ``m`` and was 20x slower.
    """
    N, p, L, J, m = Y.shape
    Y[:, :, nt - (J - 1) * L :, J - 1, :] = 0.0
    top, bottom = _block_extremes(Y)
    return np.maximum(top.max(axis=2), -bottom.min(axis=2))


def _block_extremes(Y: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Largest and smallest entry of every block of a block layout (N, p, L, J, m) over its ``L`` samples;
    shapes (N, p, J, m)."""
    N, p, L, J, m = Y.shape
    Z = Y.reshape(N, p, L, J * m)
    return Z.max(axis=2).reshape(N, p, J, m), Z.min(axis=2).reshape(N, p, J, m)


def _peaks_with_rigid(y_flex: np.ndarray, R0: np.ndarray, dt: float, nt: int) -> np.ndarray:
    """``max |R_0 t²/2 + y_flex(t)|`` over the first ``nt`` samples, per output and input, (N, p, m).

    The rigid part ``R_0 t²/2`` is monotone in ``t``, so each block of ``L`` samples bounds the
    full response from above and below with its flexible extremes (:func:`_block_extremes`) and the
    rigid part at the block's ends (rounding is monotone, so the bounds hold in floating point);
    the sum is evaluated only in the blocks whose upper bound exceeds the largest lower bound
    (about one block per channel when the rigid part dominates). The result is the largest
    ``|R_0 t²/2 + y_flex(t)|`` over all samples, bit for bit (the lower bounds are values at samples).
    ``y_flex`` (N, p, L, J, m) gets the samples beyond ``nt`` set to its last one, in place.
    """
    N, p, L, J, m = y_flex.shape
    last = nt - 1 - (J - 1) * L  # last sample of the last block
    y_flex[:, :, last + 1 :, J - 1, :] = y_flex[:, :, last : last + 1, J - 1, :]
    k = np.minimum(np.arange(J)[None, :] * L + np.arange(L)[:, None], nt - 1)  # (L, J), past the end: the last sample
    t = dt * k
    half_t2 = 0.5 * t * t  # (L, J), ascending in both axes
    top, bottom = _block_extremes(y_flex)
    q_first = R0[:, :, None, :] * half_t2[0][None, None, :, None]  # (N, p, J, m)
    q_last = R0[:, :, None, :] * half_t2[-1][None, None, :, None]
    q_max, q_min = np.maximum(q_first, q_last), np.minimum(q_first, q_last)
    upper = np.maximum(q_max + top, -(q_min + bottom))
    lower = np.maximum(q_min + top, -(q_max + bottom))
    peak = lower.max(axis=2)
    n_i, p_i, j_i, m_i = np.nonzero(upper > peak[:, :, None, :])
    if n_i.size:
        y = y_flex[n_i, p_i, :, j_i, m_i] + R0[n_i, p_i, m_i][:, None] * half_t2[:, j_i].T  # (K, L)
        np.maximum.at(peak, (n_i, p_i, m_i), np.abs(y).max(axis=1))
    return peak


def full_step_responses(modal: ModalForm, times: np.ndarray) -> np.ndarray:
    """Step responses of the full models, exact (closed form per mode).

    Parameters
    ----------
    modal : ModalForm
        Stack of N models.
    times : ndarray, shape (nt,)
        Time instants ≥ 0. On a uniform grid ``0, Δt, ...`` the responses are evaluated as in
        :func:`step_response_errors` (same numbers); otherwise mode by mode at each instant.

    Returns
    -------
    ndarray, shape (N, nt, p, m)
        ``y[k, t, i, j]``: output i at ``times[t]`` for a unit step on input j (zero initial state).
    """
    times = np.asarray(times, dtype=float)
    dt = _uniform_step(times)
    if dt is not None:
        L, J = _time_blocks(times.size)
        return _samples(_full_block_outputs(modal, dt, L, J), times.size)
    N, p, n = modal.gamma.shape
    m = modal.beta.shape[-1]
    residues = (modal.gamma[:, :, None, :] * np.swapaxes(modal.beta, -1, -2)[:, None, :, :]).reshape(N, p * m, n)
    y = (residues @ _modal_step_shapes(modal, times)).reshape(N, p, m, times.size)
    return y.transpose(0, 3, 1, 2)


#: Taylor coefficients 1/k!, k = 0..18, of :func:`batched_expm`, as a (5, 4) Paterson-Stockmeyer table
_TAYLOR_BLOCKS = np.array([1.0 / math.factorial(k) if k <= 18 else 0.0 for k in range(20)]).reshape(5, 4)


def batched_expm(X: np.ndarray) -> np.ndarray:
    """Matrix exponential of a stack of small matrices (scaling and squaring, Taylor degree 18).

    scipy's ``expm`` accepts stacks but loops over them at ~1 ms per 9×9 matrix; this is
    ~100 times faster for the small, well-scaled arguments of a step-response discretization.
    The truncation error of the Taylor series after scaling to ``‖X/2^s‖₁ ≤ 1/2`` is below
    ``0.5^19 / 19! < 2e-22`` relative. The polynomial is evaluated by the Paterson-Stockmeyer
    scheme (``Y², Y³, Y⁴``, then Horner in ``Y⁴`` over blocks of 4 coefficients: 7 matrix
    products instead of 17); each matrix's squarings depend on its own norm only.
    """
    N, d, _ = X.shape
    norms = np.abs(X).sum(axis=-2).max(axis=-1)
    squarings = np.maximum(0, np.ceil(np.log2(np.maximum(norms, 1e-300) / 0.5))).astype(int)
    Y = X / (2.0**squarings)[:, None, None]
    Y2 = Y @ Y
    Y3 = Y2 @ Y
    Y4 = Y2 @ Y2
    powers = np.stack([Y, Y2, Y3], axis=1).reshape(N, 3, d * d)
    blocks = (_TAYLOR_BLOCKS[:, 1:] @ powers).reshape(N, 5, d, d)  # Σ_{i=1..3} c_{4k+i} Y^i
    diag = np.arange(d)
    blocks[:, :, diag, diag] += _TAYLOR_BLOCKS[:, 0, None]
    E = blocks[:, 4]
    for k in range(3, -1, -1):
        E = blocks[:, k] + Y4 @ E
    for level in range(int(squarings.max(initial=0))):
        sel = squarings > level
        E[sel] = E[sel] @ E[sel]
    return E


def reduced_step_responses(A: np.ndarray, B: np.ndarray, C: np.ndarray, D: np.ndarray, times: np.ndarray) -> np.ndarray:
    """Step responses of a stack of reduced models of one order, on a uniform time grid.

    Exact zero-order hold with the exponential of the augmented matrix ``[[A, B], [0, 0]] Δt``,
    evaluated in blocks of ``L ≈ √nt`` samples (:func:`_reduced_block_outputs`): about ``2√nt``
    small products per model for the states and one matrix product for all samples.

    Parameters
    ----------
    A, B, C, D : ndarray, shapes (N, r, r), (N, r, m), (N, p, r), (N, p, m)
    times : ndarray, shape (nt,)
        Uniform grid starting at 0.

    Returns
    -------
    ndarray, shape (N, nt, p, m)

    Raises
    ------
    FlexredValueError
        ``times`` is not a uniform grid ``0, Δt, 2Δt, ...``.
    """
    times = np.asarray(times, dtype=float)
    dt = _uniform_step(times)
    if dt is None:
        raise FlexredValueError(f"times must be a uniform grid 0, dt, 2 dt, ... with at least 2 samples, got {times!r}")
    L, J = _time_blocks(times.size)
    return _samples(_reduced_block_outputs(A, B, C, D, dt, L, J), times.size)


def step_response_errors(
    modal: ModalForm,
    A: np.ndarray,
    B: np.ndarray,
    C: np.ndarray,
    D: np.ndarray,
    times: np.ndarray,
    *,
    per_channel: bool = False,
) -> tuple[np.ndarray, np.ndarray]:
    """Largest step-response error and largest full response, per model, on ``times``.

    The same numbers as ``max |full_step_responses - reduced_step_responses|`` and
    ``max |full_step_responses|`` over samples, outputs and inputs, computed in the block layout
    of :func:`_full_block_outputs` / :func:`_reduced_block_outputs` (no per-sample trigonometry,
    no reordering).

    Parameters
    ----------
    modal : ModalForm
        The N full models.
    A, B, C, D : ndarray
        Their reduced models, all of one order r.
    times : ndarray, shape (nt,)
        Uniform grid starting at 0.
    per_channel : bool
        Per output and input instead of the largest over all of them.

    Returns
    -------
    error, peak : ndarray, shape (N,), or (N, p, m) with ``per_channel``

    Raises
    ------
    FlexredValueError
        ``times`` is not a uniform grid ``0, Δt, 2Δt, ...``.
    """
    times = np.asarray(times, dtype=float)
    dt = _uniform_step(times)
    if dt is None:
        raise FlexredValueError(f"times must be a uniform grid 0, dt, 2 dt, ... with at least 2 samples, got {times!r}")
    L, J = _time_blocks(times.size)
    N, p, _ = modal.gamma.shape
    m = B.shape[-1]
    reduce = _abs_max_per_channel if per_channel else _abs_max_of_samples
    shape = (N, p, m) if per_channel else (N,)
    error, peak = np.empty(shape), np.empty(shape)
    # batches of about STEP_BATCH_BYTES per response array: the arrays stay in cache, and each
    # model's arithmetic does not depend on the batch it is in
    batch = max(8, STEP_BATCH_BYTES // (8 * p * L * J * m))
    for start in range(0, N, batch):
        sel = slice(start, min(N, start + batch))
        part = (
            modal
            if (start == 0 and batch >= N)
            else ModalForm(omega2=modal.omega2[sel], Phi=modal.Phi[sel], beta=modal.beta[sel], gamma=modal.gamma[sel])
        )
        y_full = _full_block_outputs(part, dt, L, J)
        peak[sel] = reduce(y_full, times.size)
        diff = _reduced_block_outputs(A[sel], B[sel], C[sel], D[sel], dt, L, J)
        np.subtract(y_full, diff, out=diff)
        error[sel] = reduce(diff, times.size)
    return error, peak


def count_rhp(poles: np.ndarray, tolerance: np.ndarray | float) -> np.ndarray:
    """Number of poles with ``Re λ > tolerance`` per model (NaN entries are not counted)."""
    re = np.real(poles)
    with np.errstate(invalid="ignore"):
        return np.count_nonzero(np.nan_to_num(re, nan=-np.inf) > np.asarray(tolerance)[..., None], axis=-1)


# --------------------------------------------------------------------------------------------
# structure-preserving reduction (registry method "structure_bt") for a stack of models


@dataclass(frozen=True)
class BatchedModalReduction:
    """Reduced models in modal form, ``ξ'' + diag(ω_r²) ξ = β_r u``, ``y = γ_r ξ + D u``, for a stack.

    The first-order realization is that of :func:`flexred.reduction.reductors.structure_modal.modal_statespace`
    (state ``[ξ_1, ξ_1', ξ_2, ξ_2', ...]``, blocks ``[[0, 1], [-ω_i², 0]]``): every pole is
    ``±j ω_i``, exactly on the axis, and the rigid modes are exact Jordan blocks at 0.

    Attributes
    ----------
    hsv : ndarray, shape (N, 2n)
        Hankel singular values of the shifted full models, descending.
    order : ndarray of int, shape (N,)
        First-order state count ``2k`` of each reduced model.
    omega2 : ndarray, shape (N, k)
        Reduced squared frequencies [rad²/time²]: the full model's rigid modes (exactly 0), then the
        reduced flexible ones, ascending. NaN where ``valid`` is False.
    beta : ndarray, shape (N, k, m)
    gamma : ndarray, shape (N, p, k)
    D : ndarray, shape (N, p, m)
        Feedthrough (the DC correction, or 0).
    n_rigid : ndarray of int, shape (N,)
        Rigid modes kept exactly (the first ``n_rigid`` of ``omega2``).
    irregular : ndarray of bool, shape (N,)
        Models left to the per-configuration method (not valid here; see :func:`structure_bt`).
    valid : ndarray of bool, shape (N,)
        False where the reduction is not defined at this order (an odd order, an order below the
        rigid dimension, or fewer nonzero position Hankel singular values than flexible modes
        asked for); such models are NaN.
    """

    hsv: np.ndarray
    order: np.ndarray
    omega2: np.ndarray
    beta: np.ndarray
    gamma: np.ndarray
    D: np.ndarray
    n_rigid: np.ndarray
    valid: np.ndarray
    irregular: np.ndarray

    def modal(self) -> ModalForm:
        """The reduced models as a :class:`ModalForm` (``Phi`` is the identity of ``k``)."""
        N, k = self.omega2.shape
        return ModalForm(
            omega2=self.omega2, Phi=np.broadcast_to(np.eye(k), (N, k, k)), beta=self.beta, gamma=self.gamma
        )

    def state_space(self, r_max: int) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """``(A, B, C)`` of the modal first-order realizations, NaN-padded to ``r_max`` states."""
        A, B, C = self.modal().state_space(0.0)
        N, r = A.shape[0], A.shape[1]
        A_r = np.full((N, r_max, r_max), np.nan)
        B_r = np.full((N, r_max, B.shape[2]), np.nan)
        C_r = np.full((N, C.shape[1], r_max), np.nan)
        ok = self.valid
        A_r[ok, :r, :r], B_r[ok, :r], C_r[ok, :, :r] = A[ok], B[ok], C[ok]
        return A_r, B_r, C_r


def shifted_hsv(modal: ModalForm, shift: float) -> np.ndarray:
    """Hankel singular values of the shifted full models ``(A - aI, B, C)``, shape (N, 2n), descending."""
    P, Q = undamped_modal_gramians(modal.omega2, modal.beta, modal.gamma, shift)
    return np.linalg.svd(np.swapaxes(stacked_psd_factors(Q), -1, -2) @ stacked_psd_factors(P), compute_uv=False)


def _sub_modal(modal: ModalForm, rows: np.ndarray, modes: slice | np.ndarray) -> ModalForm:
    return ModalForm(
        omega2=modal.omega2[rows][:, modes], Phi=modal.Phi[rows][:, :, modes],
        beta=modal.beta[rows][:, modes], gamma=modal.gamma[rows][:, :, modes],
    )  # fmt: skip


#: the canonical modal form's tolerances (:mod:`flexred.reduction.reductors.structure_modal`): residues below
#: RANK_TOLERANCE x the largest are dropped, frequencies within CLUSTER_TOLERANCE x max(1, ω_max) grouped
RANK_TOLERANCE = 1e-10
CLUSTER_TOLERANCE = 1e-8


def _first_significant_sign(vectors: np.ndarray, fallback: np.ndarray) -> np.ndarray:
    """``±1`` per column of ``vectors (N, p, k)``: the sign of its first entry above 1e-6 of its largest
    (of the row ``fallback (N, k, m)`` where the column is zero), as ``structure._canonical_signs``."""

    def first_sign(v):  # v: (N, k, d)
        magnitude = np.abs(v)
        top = magnitude.max(axis=-1, keepdims=True)
        first = np.argmax(magnitude > 1e-6 * top, axis=-1)
        value = np.take_along_axis(v, first[..., None], axis=-1)[..., 0]
        return np.where(value < 0, -1.0, 1.0), top[..., 0] > 0

    sign_out, has_out = first_sign(np.swapaxes(vectors, -1, -2))
    sign_in, _ = first_sign(fallback)
    return np.where(has_out, sign_out, sign_in)


def _canonical_rigid(modal: ModalForm, rows: np.ndarray, nr: int):
    """Rigid modes in canonical form (SVD of the rigid residue ``R_0 = U S Vᵀ``: inputs ``√S Vᵀ``,
    outputs ``U √S``, first significant entry of each ``U`` column positive); rank per model."""
    R0 = modal.gamma[rows][:, :, :nr] @ modal.beta[rows][:, :nr, :]
    U, sv, Vt = np.linalg.svd(R0, full_matrices=False)
    U, sv, Vt = U[:, :, :nr], sv[:, :nr], Vt[:, :nr, :]
    column = np.abs(U)
    first = np.argmax(column > 1e-6 * column.max(axis=1, keepdims=True), axis=1)  # (N, nr)
    signs = np.where(np.take_along_axis(U, first[:, None, :], axis=1)[:, 0, :] < 0, -1.0, 1.0)
    root = np.sqrt(sv) * signs  # U and Vᵀ flipped together: U S Vᵀ unchanged
    return U * root[:, None, :], root[:, :, None] * Vt, sv


def _flexible_reduction(flex: ModalForm, k: int, shift: float, dc_correction: bool, singular_tolerance: float):
    """The flexible part of :func:`structure_bt` for a stack in canonical modal coordinates (every mode kept).

    Returns ``ok (R,)``, ``ω_r² (R, k)``, ``β_r (R, k, m)``, ``γ_r (R, p, k)`` and the DC correction
    ``D (R, p, m)`` (zeros without ``dc_correction``).
    """
    R, m, p = flex.omega2.shape[0], flex.beta.shape[-1], flex.gamma.shape[1]
    if k == 0:
        ok = np.ones(R, dtype=bool)
        w2_r = np.zeros((R, 0))
        b_r, g_r = np.zeros((R, 0, m)), np.zeros((R, p, 0))
    else:
        P, Q = undamped_modal_gramians(flex.omega2, flex.beta, flex.gamma, shift)
        Rp = stacked_psd_factors(np.ascontiguousarray(P[:, ::2, ::2]))
        Lq = stacked_psd_factors(np.ascontiguousarray(Q[:, ::2, ::2]))
        _, sigma, Zt = np.linalg.svd(np.swapaxes(Lq, -1, -2) @ Rp)
        ok = sigma[:, k - 1] > singular_tolerance * sigma[:, 0]
        V, _ = np.linalg.qr(Rp @ np.swapaxes(Zt[:, :k, :], -1, -2))
        K_r = np.swapaxes(V, -1, -2) @ (flex.omega2[:, :, None] * V)
        w2_r, Psi = np.linalg.eigh(0.5 * (K_r + np.swapaxes(K_r, -1, -2)))
        w2_r = np.clip(w2_r, 0.0, None)
        VPsi = V @ Psi
        b_r = np.swapaxes(VPsi, -1, -2) @ flex.beta
        g_r = flex.gamma @ VPsi
        signs = _first_significant_sign(g_r, b_r)
        b_r, g_r = b_r * signs[:, :, None], g_r * signs[:, None, :]
    if dc_correction:
        dc_full = (flex.gamma / flex.omega2[:, None, :]) @ flex.beta
        with np.errstate(divide="ignore", invalid="ignore"):
            dc_red = (g_r / w2_r[:, None, :]) @ b_r
        D_g = dc_full - dc_red
    else:
        D_g = np.zeros((R, p, m))
    return ok, w2_r, b_r, g_r, D_g


def structure_bt(modal: ModalForm, shift: float, order: int, *, dc_correction: bool,
                 singular_tolerance: float = 1e-13) -> BatchedModalReduction:  # fmt: skip
    r"""The registry method ``structure_bt`` (:func:`flexred.reduction.reductors.structure.structure_bt`) for a stack.

    Per model, as the per-configuration method, in the canonical modal coordinates of
    :func:`flexred.reduction.reductors.structure_modal.canonical_modal_form` (a function of the transfer function
    only): each flexible mode rescaled so that its input and output vectors have equal norm
    (``β_i ← β_i s_i``, ``γ_i ← γ_i / s_i``, ``s_i = √(|γ_i| / |β_i|)``), the rigid modes replaced by
    the factors of their residue. The rigid modes are kept exactly; on the flexible part, with the
    position blocks ``P_p = R Rᵀ``, ``Q_p = L Lᵀ`` of the shifted Gramians (:func:`~flexred.reduction.algorithms.gramians.undamped_modal_gramians`)
    and ``Lᵀ R = U Σ Zᵀ``, ``V`` is an orthonormal basis of ``R Z_{:, :k}``
    (``k = order/2 - n_rigid``) and the reduced flexible model is the Galerkin projection
    ``K_r = Vᵀ Ω_f² V`` (``M_r = I``), ``B_r = Vᵀ β_f``, ``C_r = γ_f V``, diagonalized by
    ``eigh(K_r)`` (eigenvector signs as the per-configuration method's). With ``dc_correction``,

    .. math:: D = \sum_i γ_{f,i} β_{f,i}^T / ω_{f,i}^2 - \sum_j γ_{r,j} β_{r,j}^T / ω_{r,j}^2 .

    ``span(R Z_{:, :k})`` does not depend on which square roots ``R``, ``L`` are used, so the
    reduced model is the per-configuration method's up to rounding (``tests/test_sweep_fast_steps.py``).
    Flexible modes without input-output effect (a residue ``|γ_i| |β_i|`` at most :data:`RANK_TOLERANCE` x
    the largest, e.g. at θ2 = 90° of the coupled model) are dropped, as the canonical form drops
    them: the models with the same dropped modes are reduced as one stack, their Hankel singular
    values are those of the remaining modes padded with zeros, and an order above the remaining
    modes' minimal order makes the model invalid (with NaN HSVs; the per-configuration method
    raises there). Models where the canonical form is still not one mode per mode (two flexible
    frequencies within :data:`CLUSTER_TOLERANCE`, a rigid residue of lower rank, a flexible ω² near
    the rigid threshold) are marked in ``irregular`` and left to the per-configuration method.

    Parameters
    ----------
    modal : ModalForm
        N full models.
    shift : float
        ``a > 0`` [1/time].
    order : int
        First-order state count ``2 n_rigid + 2k`` of every reduced model; an odd order, or one
        below ``2 n_rigid``, makes the model invalid (the per-configuration method raises there).
    dc_correction : bool
        Add the feedthrough that restores the DC gain of the flexible part.
    singular_tolerance : float
        A model whose ``σ_k / σ_1`` (position HSVs of the flexible part) is at most this is
        invalid (the per-configuration method raises there).

    Returns
    -------
    BatchedModalReduction
    """
    N, n = modal.omega2.shape
    m, p = modal.beta.shape[-1], modal.gamma.shape[1]
    kk = order // 2
    omega2 = np.full((N, kk), np.nan)
    beta = np.full((N, kk, m), np.nan)
    gamma = np.full((N, p, kk), np.nan)
    D = np.full((N, p, m), np.nan)
    valid = np.zeros(N, dtype=bool)
    irregular = np.zeros(N, dtype=bool)
    hsv = shifted_hsv(modal, shift)
    n_rigid = np.asarray(modal.n_rigid)
    for nr in np.unique(n_rigid):
        rows = np.flatnonzero(n_rigid == nr)
        nr = int(nr)
        flex = _sub_modal(modal, rows, slice(nr, None))
        # canonical modal coordinates, and the models where they are not one mode per mode
        b_norm = np.linalg.norm(flex.beta, axis=-1)  # (R, n_f)
        g_norm = np.linalg.norm(flex.gamma, axis=-2)
        residue = b_norm * g_norm
        top = residue.max(axis=-1, initial=0.0)
        if nr:
            g_rigid, b_rigid, sv_rigid = _canonical_rigid(modal, rows, nr)
            top = np.maximum(top, sv_rigid[:, 0])
            odd = sv_rigid[:, -1] <= RANK_TOLERANCE * top
        else:
            odd = np.zeros(rows.size, dtype=bool)
        # modes without input-output effect, which the canonical form drops (e.g. θ2 = 90° of the coupled model)
        dropped = residue <= RANK_TOLERANCE * top[:, None]
        # a flexible ω² near the rigid threshold of structure_modal.modal_form (1e-9, ambiguous to 1e-6)
        odd |= (
            flex.omega2 <= 1e-6 * np.maximum(flex.omega2.max(axis=-1, initial=0.0), np.finfo(float).tiny)[:, None]
        ).any(axis=-1)
        w = np.sqrt(flex.omega2)
        if n - nr > 1:
            odd |= (np.diff(w, axis=-1) <= CLUSTER_TOLERANCE * np.maximum(1.0, w[:, -1:])).any(axis=-1)
        irregular[rows[odd]] = True
        with np.errstate(divide="ignore", invalid="ignore"):
            scale = np.sqrt(g_norm / b_norm)
        scale = np.where(np.isfinite(scale) & (scale > 0), scale, 1.0)
        flex = ModalForm(omega2=flex.omega2, Phi=flex.Phi, beta=flex.beta * scale[:, :, None],
                         gamma=flex.gamma / scale[:, None, :])  # fmt: skip
        k = kk - nr
        if k < 0 or order % 2:
            continue
        patterns, which = np.unique(dropped, axis=0, return_inverse=True)
        for index, pattern in enumerate(patterns):  # one batch per set of dropped modes (usually none)
            part = np.flatnonzero(which.reshape(-1) == index)
            kept = np.flatnonzero(~pattern)
            if pattern.any():  # the canonical form of these models: the modes with an input-output effect
                sub = _sub_modal(flex, part, kept)
                modes = np.concatenate([np.arange(nr), nr + kept])
                hsv_kept = shifted_hsv(_sub_modal(modal, rows[part], modes), shift)
                hsv[rows[part]] = np.concatenate([hsv_kept, np.zeros((part.size, 2 * (n - modes.size)))], axis=1)
            else:
                sub = flex if part.size == rows.size else _sub_modal(flex, part, slice(None))
            if k > kept.size:  # above the minimal order: the per-configuration method raises, no HSVs
                if pattern.any():
                    hsv[rows[part]] = np.nan
                continue
            ok, w2_r, b_r, g_r, D_g = _flexible_reduction(sub, k, shift, dc_correction, singular_tolerance)
            ok &= ~odd[part]
            sel = rows[part[ok]]
            omega2[sel, :nr] = 0.0
            omega2[sel, nr:] = w2_r[ok]
            if nr:
                beta[sel, :nr] = b_rigid[part[ok]]
                gamma[sel, :, :nr] = g_rigid[part[ok]]
            beta[sel, nr:] = b_r[ok]
            gamma[sel, :, nr:] = g_r[ok]
            D[sel] = D_g[ok]
            valid[sel] = True
    orders = np.full(N, order, dtype=np.int64)
    for a in (hsv, orders, omega2, beta, gamma, D, valid, irregular):
        a.flags.writeable = False
    return BatchedModalReduction(hsv=hsv, order=orders, omega2=omega2, beta=beta, gamma=gamma, D=D,
                                 n_rigid=n_rigid, valid=valid, irregular=irregular)  # fmt: skip


def modal_step_response_errors(full: ModalForm, reduced: BatchedModalReduction, times: np.ndarray, *,
                               per_channel: bool = False) -> tuple[np.ndarray, np.ndarray]:  # fmt: skip
    """Largest step-response error and largest full response of modal reduced models, per model.

    Both step responses are closed forms, mode by mode (``(1 - cos ωt)/ω²``, ``t²/2`` for a rigid
    mode), evaluated in the block layout of :func:`_full_block_outputs`. The rigid modes of the
    full and the reduced models are the same (``reduced.n_rigid`` kept exactly), so they cancel
    exactly in the error and only the flexible parts and ``D`` are evaluated for it; the peaks of
    the full responses add the rigid part ``R_0 t²/2`` only in the blocks of samples that can hold
    the peak (:func:`_peaks_with_rigid`, the same numbers as adding it everywhere):

    .. math:: e(t) = \\sum_{flex} γ_i β_i^T c_i(t) - \\Big(\\sum_{flex, r} γ_{r,j} β_{r,j}^T c_j(t) + D\\Big)

    (``D`` in the constant part of the reduced product, :func:`_full_block_outputs`).

    Parameters
    ----------
    full : ModalForm
        The N full models.
    reduced : BatchedModalReduction
        Their reductions (invalid ones give NaN).
    times : ndarray, shape (nt,)
        Uniform grid ``0, Δt, 2Δt, ...``.
    per_channel : bool
        Per output and input instead of the largest over all of them.

    Returns
    -------
    error, peak : ndarray, shape (N,), or (N, p, m) with ``per_channel``
        ``max |y - y_r|`` and ``max |y|`` over samples, outputs and inputs (or samples only).

    Raises
    ------
    FlexredValueError
        ``times`` is not a uniform grid starting at 0.
    """
    times = np.asarray(times, dtype=float)
    dt = _uniform_step(times)
    if dt is None:
        raise FlexredValueError(f"times must be a uniform grid 0, dt, 2 dt, ... with at least 2 samples, got {times!r}")
    L, J = _time_blocks(times.size)
    N, p, _ = full.gamma.shape
    m = full.beta.shape[-1]
    reduce = _abs_max_per_channel if per_channel else _abs_max_of_samples
    shape = (N, p, m) if per_channel else (N,)
    error, peak = np.full(shape, np.nan), np.full(shape, np.nan)
    n_rigid = np.asarray(reduced.n_rigid)
    batch = max(8, STEP_BATCH_BYTES // (8 * p * L * J * m))
    for nr in np.unique(n_rigid[reduced.valid]):
        rows_all = np.flatnonzero(reduced.valid & (n_rigid == nr))
        nr = int(nr)
        for start in range(0, rows_all.size, batch):
            rows = rows_all[start : start + batch]
            y_flex = _full_block_outputs(_sub_modal(full, rows, slice(nr, None)), dt, L, J)
            red = ModalForm(omega2=reduced.omega2[rows, nr:], Phi=full.Phi[rows], beta=reduced.beta[rows, nr:],
                            gamma=reduced.gamma[rows][:, :, nr:])  # fmt: skip
            diff = _full_block_outputs(red, dt, L, J, feedthrough=reduced.D[rows])
            np.subtract(y_flex, diff, out=diff)
            error[rows] = reduce(diff, times.size)
            if nr:  # the peaks of the full responses, the rigid part only where it can decide them
                R0 = full.gamma[rows][:, :, :nr] @ full.beta[rows][:, :nr, :]
                peaks = _peaks_with_rigid(y_flex, R0, dt, times.size)
                peak[rows] = peaks if per_channel else peaks.reshape(rows.size, -1).max(axis=1)
            else:
                peak[rows] = reduce(y_flex, times.size)
    return error, peak
