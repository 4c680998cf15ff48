r"""Gramians and their square-root factors: every Lyapunov solve of the reductors and the sweep.

For an asymptotically stable realization ``(A, B, C)`` (already shifted: ``A = A_original - a I``)
the controllability and observability Gramians solve

.. math::

    A P + P A^T + B B^T = 0, \qquad A^T Q + Q A + C^T C = 0.

One function per way of computing them, each the only copy in the library:

* :func:`cholesky_gramian_factors` -- the Cholesky factors directly (Hammarling's method, SLICOT
  ``SB03OD``, one real Schur form shared by both equations, stability, margin and residual checks);
  the square-root balanced truncation of arrays (:mod:`flexred.reduction.reductors.balanced`).
* :func:`dense_gramians` -- the Gramians themselves by Bartels--Stewart
  (``scipy.linalg.solve_continuous_lyapunov``), symmetrized; :func:`lyapunov_solution` is its one
  equation (also the closed-loop state covariance of :mod:`flexred.reduction.control.closedloop`).
  Used where the model is small and modal (structure-preserving reductions, coupled damping).
* :func:`modal_gramians` -- closed form, mode pair by mode pair, of a modal model with diagonal
  damping (one 4 × 4 linear system per pair, all pairs at once).
* :func:`undamped_modal_gramians` -- closed form of a *stack* of undamped modal models, rational in
  ``a, ω_i², ω_j²`` (:func:`undamped_block_pair_solutions`); the batched sweep kernel.
* :func:`psd_square_root` (one symmetric positive semidefinite matrix, by ``eigh``) and
  :func:`stacked_psd_factors` (a stack: Cholesky, ``eigh`` where it fails) -- factors ``F Fᵀ = X``
  of computed Gramians.

The Gramians of the certificates (:mod:`flexred.reduction.certificate`) are not here: they come
with rigorous enclosures of the rounding error, a different job.
"""

from __future__ import annotations

import numpy as np
import scipy.linalg
import scipy.linalg.lapack
from slycot._wrapper import sb03od as _slicot_sb03od  # f2py layer, see sb03od_factor

from flexred.errors import StabilityError

__all__ = [
    "DEFAULT_LYAPUNOV_RTOL",
    "DEFAULT_STABILITY_MARGIN_RTOL",
    "cholesky_gramian_factors",
    "dense_gramians",
    "format_poles",
    "lyapunov_residual",
    "lyapunov_solution",
    "modal_gramians",
    "psd_square_root",
    "sb03od_factor",
    "stacked_psd_factors",
    "undamped_block_pair_solutions",
    "undamped_modal_gramians",
    "unstable_message",
]

_dgees = scipy.linalg.lapack.dgees

#: Largest accepted relative Lyapunov residual
#: ``||A P + P A^T + B B^T||_F / (2 ||A||_F ||P||_F + ||B B^T||_F)`` (and the same for ``Q``).
#: A backward-stable solver gives a few ``n * eps``; 1e-9 leaves room for n in the hundreds.
DEFAULT_LYAPUNOV_RTOL = 1e-9

#: ``A`` (already shifted) counts as asymptotically stable only if its stability margin
#: ``-max Re λ(A)`` exceeds ``DEFAULT_STABILITY_MARGIN_RTOL * ||A||_F``. A rounding perturbation
#: of relative size eps moves a defective eigenvalue (a rigid-body mode is a 2 x 2 Jordan block)
#: by about ``sqrt(eps) * ||A||`` (1.5e-8 ||A||), so a smaller margin does not certify
#: stability, and Hankel singular values computed with it lose all accuracy (for
#: ``1/s^2 + 1/(s^2 + 4) + 1/(s^2 + 25)`` shifted by 1e-12 the computed sigma_1 is off by a factor
#: 4e4 although the Lyapunov residuals are at rounding level; shifted by 1e-6 it is correct to
#: 2e-7, checked against a 60-digit mpmath solution).
DEFAULT_STABILITY_MARGIN_RTOL = 1e-8


# ---------------------------------------------------------------------------------------------
# Cholesky factors by Hammarling's method (SLICOT SB03OD)


def _no_sort(wr, wi):  # dgees needs a selection callback even when it does not sort
    return None


def format_poles(poles: np.ndarray, limit: int = 8) -> str:
    """``"[re+imj, ...]"`` of the first ``limit`` poles (for error messages)."""
    poles = np.asarray(poles)
    shown = ", ".join(f"{complex(z).real:.6g}{complex(z).imag:+.6g}j" for z in poles[:limit])
    if poles.size > limit:
        shown += f", ... ({poles.size - limit} more)"
    return "[" + shown + "]"


def unstable_message(A_shifted: np.ndarray, shift: float) -> str:
    """Explain why ``A - shift I`` is not asymptotically stable, listing the offending poles."""
    poles = np.linalg.eigvals(A_shifted) + shift
    max_real = float(np.max(poles.real))
    offending = poles[poles.real >= shift - 1e-12 * max(1.0, abs(shift))]
    offending = offending[np.argsort(-offending.real)]
    if shift == 0.0:
        return (
            "A must be asymptotically stable (all poles with Re < 0) for balanced truncation; "
            f"poles with Re >= 0 (to rounding): {format_poles(offending)}. For a marginally stable or unstable "
            f"system use shifted_balanced_truncation with shift > max Re(pole) = {max_real:.6g}"
        )
    return (
        f"shift={shift!r} does not make A - shift*I asymptotically stable: poles of A with "
        f"Re >= shift (to rounding): {format_poles(offending)}. The shift must be > max Re(pole of A) = "
        f"{max_real:.6g} (strictly, with some margin: the Gramians grow like 1/(shift - max Re))"
    )


def _small_margin_message(A_shifted: np.ndarray, shift: float, max_real: float, required: float) -> str:
    what = "A - shift*I" if shift else "A"
    return (
        f"{what} is not stable with a margin that rounding errors cannot destroy: "
        f"-max Re(pole) = {-max_real:.3g} <= {DEFAULT_STABILITY_MARGIN_RTOL:g} * ||{what}||_F = "
        f"{required:.3g} (defective poles such as rigid-body modes are only determined to about "
        "sqrt(eps) * ||A||); "
        + (
            f"use shift > {shift - max_real + required:.3g}"
            if shift
            else "use shifted_balanced_truncation with a shift of at least that size"
        )
    )


def _nearly_singular_message(A_shifted: np.ndarray, shift: float) -> str:
    poles = np.linalg.eigvals(A_shifted)
    closest = poles[np.argsort(-poles.real)][:4] + shift
    what = "A - shift*I" if shift else "A"
    return (
        f"{what} is only just stable: its Lyapunov equations are numerically singular "
        f"(poles of A closest to Re s = {shift:.6g}: {format_poles(closest)}); "
        + ("increase the shift" if shift else "the system is too close to marginal stability")
    )


def lyapunov_residual(A: np.ndarray, L: np.ndarray, F: np.ndarray, norm_A: float, transpose: bool) -> float:
    """Relative residual of the Lyapunov equation solved by the factor ``L`` (``X = L Lᵀ``).

    ``||A X + X A^T + F F^T||_F / (2 ||A||_F ||X||_F + ||F F^T||_F)`` (``A^T`` in place of ``A``
    with ``transpose``), the normwise backward error of the computed solution (about ``n * eps``
    for a backward-stable solver).

    Parameters
    ----------
    A : ndarray, shape (n, n)
    L : ndarray, shape (n, n)
    F : ndarray, shape (n, k)
    norm_A : float
        ``||A||_F``.
    transpose : bool
    """
    X = L @ L.T
    AX = (A.T @ X) if transpose else (A @ X)
    rhs = F @ F.T
    residual = AX + AX.T
    residual += rhs
    denom = 2.0 * norm_A * np.linalg.norm(X) + np.linalg.norm(rhs)
    if denom == 0.0:
        return 0.0
    return float(np.linalg.norm(residual) / denom)


def sb03od_factor(
    S: np.ndarray, Z: np.ndarray, rhs_factor: np.ndarray, trans: str, shift: float, A: np.ndarray
) -> np.ndarray:
    """Upper triangular Cholesky factor from SLICOT SB03OD for a Schur-factored stable ``A = Z S Zᵀ``.

    ``trans='T'``: ``A X + X A^T = -F F^T`` with ``rhs_factor = F`` (n, k), ``X = U U^T``.
    ``trans='N'``: ``A^T X + X A = -F^T F`` with ``rhs_factor = F`` (k, n), ``X = U^T U``.

    SB03OD is called through slycot's f2py layer ``slycot._wrapper.sb03od``, which returns
    SLICOT's ``INFO`` directly. slycot's public ``sb03od`` reports ``INFO = 1`` ("nearly
    singular, perturbed values used") only as a warning, returns the eigenvalues in single
    precision and costs twice as much per call; here ``INFO != 0`` always raises. The result is
    identical (``tests/test_balanced.py`` compares both). SB03OD returns zeros below the
    diagonal; the Lyapunov residual check of the caller would catch anything else.

    Returns
    -------
    ndarray, shape (n, n)

    Raises
    ------
    StabilityError
        SB03OD reports ``INFO != 0`` (a (nearly) singular equation, an unstable or invalid Schur factor).
    """
    n = S.shape[0]
    if trans == "T":
        k = rhs_factor.shape[1]
        if k > n:  # SB03OD takes at most n right-hand-side columns: compress F F^T = R^T R
            rhs_factor = scipy.linalg.qr(rhs_factor.T, mode="r", check_finite=False)[0][:n].T
            k = n
        padded = np.zeros((n, n), order="F")
        padded[:, :k] = rhs_factor
    else:
        k = rhs_factor.shape[0]
        if k > n:
            rhs_factor = scipy.linalg.qr(rhs_factor, mode="r", check_finite=False)[0][:n]
            k = n
        padded = np.zeros((n, n), order="F")
        padded[:k, :] = rhs_factor
    factor, scale, _, _, info = _slicot_sb03od("C", n, k, S, Z, padded, fact="F", trans=trans, ldwork=max(1, 4 * n))
    if info != 0:
        detail = {
            1: "the Lyapunov equation is (nearly) singular",
            3: "the Schur factor is not stable",
            4: "invalid Schur factor (block larger than 2 x 2)",
            5: "invalid Schur factor (2 x 2 block with real eigenvalues)",
        }.get(info, "see the SLICOT documentation")
        raise StabilityError(_nearly_singular_message(A, shift) + f" (SLICOT SB03OD INFO={info}: {detail})")
    if scale != 1.0:
        factor = factor / scale
    return factor


def cholesky_gramian_factors(
    A: np.ndarray, B: np.ndarray, C: np.ndarray, shift: float = 0.0, lyapunov_rtol: float = DEFAULT_LYAPUNOV_RTOL
) -> tuple[np.ndarray, np.ndarray]:
    """Cholesky factors ``P = Lc Lcᵀ``, ``Q = Lo Loᵀ`` of the Gramians of a stable ``(A, B, C)``.

    One real Schur form ``A = Z S Zᵀ`` (LAPACK ``dgees`` directly: scipy.linalg.schur adds ~10 µs
    of Python overhead per call, as much as the factorization itself for n = 8; a generous workspace
    lets dgees use blocked Householder updates, 2x faster at n = 40) serves both SB03OD solves.
    No validation beyond stability: callers pass checked arrays (hot path of the sweep).

    Parameters
    ----------
    A : ndarray, shape (n, n)
        State matrix, already shifted (``A_original - shift * I``); must be asymptotically stable.
    B : ndarray, shape (n, m)
    C : ndarray, shape (p, n)
    shift : float, optional
        Only used in error messages (to report the poles of the unshifted system).
    lyapunov_rtol : float, optional
        Largest accepted relative Lyapunov residual (:func:`lyapunov_residual`).

    Returns
    -------
    Lc : ndarray, shape (n, n)
        Upper triangular.
    Lo : ndarray, shape (n, n)
        Lower triangular.

    Raises
    ------
    StabilityError
        ``A`` not asymptotically stable, its margin ``-max Re λ(A)`` not above
        :data:`DEFAULT_STABILITY_MARGIN_RTOL` ``* ||A||_F``, SB03OD reports a (nearly) singular
        equation, or a factor fails the residual check.
    """
    S, _, real_parts, _, Z, _, info = _dgees(
        _no_sort, A, compute_v=1, sort_t=0, overwrite_a=0, lwork=max(64, 64 * A.shape[0])
    )
    if info != 0:
        raise StabilityError(f"the real Schur factorization of A failed (LAPACK dgees info={info})")
    max_real = float(real_parts.max())
    if max_real >= 0.0:
        raise StabilityError(unstable_message(A, shift))
    required_margin = DEFAULT_STABILITY_MARGIN_RTOL * float(np.linalg.norm(A))
    if -max_real <= required_margin:
        raise StabilityError(_small_margin_message(A, shift, max_real, required_margin))
    Lc = sb03od_factor(S, Z, B, "T", shift, A)  # P = Lc Lc^T, Lc upper triangular
    Uo = sb03od_factor(S, Z, C, "N", shift, A)  # Q = Uo^T Uo = Lo Lo^T
    Lo = Uo.T
    norm_A = float(np.linalg.norm(A))
    res_c = lyapunov_residual(A, Lc, B, norm_A, transpose=False)
    res_o = lyapunov_residual(A, Lo, C.T, norm_A, transpose=True)
    if not (res_c <= lyapunov_rtol and res_o <= lyapunov_rtol):
        raise StabilityError(
            "the Gramian factors computed by SLICOT SB03OD fail the residual check: relative "
            f"Lyapunov residuals {res_c:.3g} (controllability) and {res_o:.3g} (observability), "
            f"allowed {lyapunov_rtol:.3g}. " + _nearly_singular_message(A, shift)
        )
    return Lc, Lo


# ---------------------------------------------------------------------------------------------
# dense Gramians (Bartels-Stewart)


def lyapunov_solution(A: np.ndarray, F: np.ndarray) -> np.ndarray:
    """``X`` with ``A X + X Aᵀ + F Fᵀ = 0`` by Bartels--Stewart (``scipy.linalg.solve_continuous_lyapunov``).

    Parameters
    ----------
    A : ndarray, shape (n, n)
        Asymptotically stable (not checked: scipy returns a solution of the singular equation's
        neighbour otherwise).
    F : ndarray, shape (n, k)

    Returns
    -------
    ndarray, shape (n, n)
        As computed (symmetric to rounding only).
    """
    return scipy.linalg.solve_continuous_lyapunov(A, -F @ F.T)


def dense_gramians(A: np.ndarray, B: np.ndarray, C: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """The Gramians ``(P, Q)`` of a stable ``(A, B, C)`` by Bartels--Stewart, symmetrized.

    Parameters
    ----------
    A : ndarray, shape (n, n)
        Already shifted (``A_original - a I``), asymptotically stable.
    B : ndarray, shape (n, m)
    C : ndarray, shape (p, n)

    Returns
    -------
    P, Q : ndarray, shape (n, n)
        ``A P + P Aᵀ = -B Bᵀ``, ``Aᵀ Q + Q A = -Cᵀ C``, each replaced by ``(X + Xᵀ) / 2``.
    """
    P = lyapunov_solution(A, B)
    Q = lyapunov_solution(A.T, C.T)
    return (P + P.T) / 2, (Q + Q.T) / 2


# ---------------------------------------------------------------------------------------------
# closed forms of modal models


def modal_gramians(omega_squared, damping_diagonal, input_matrix, output_first_order, shift: float):
    r"""Closed-form shifted Gramians ``(P, Q)`` of a modal model with diagonal damping.

    State order ``[η_1, η_1', η_2, η_2', ...]`` (interleaved). Block ``(i, j)`` of ``P`` solves
    :math:`(A_i - aI)P_{ij} + P_{ij}(A_j - aI)^T + b_i b_j^T = 0` with
    :math:`A_i = [[0, 1], [-\omega_i^2, -d_i]]`, :math:`b_i = [0; \beta_i^T]`; by
    :math:`\mathrm{vec}(AXB^T) = (B\otimes A)\mathrm{vec}X` this is the 4 × 4 system
    :math:`(I\otimes\hat A_i + \hat A_j\otimes I)\,\mathrm{vec}P_{ij} = -\mathrm{vec}(b_ib_j^T)`,
    solved for all pairs at once. ``Q`` likewise with :math:`\hat A^T` and the output columns.

    Parameters
    ----------
    omega_squared, damping_diagonal : array_like, shape (k,)
        :math:`\omega_i^2` (1/s²) and :math:`d_i` (1/s) of each mode.
    input_matrix : array_like, shape (k, m)
        Modal input rows :math:`\beta_i`.
    output_first_order : array_like, shape (p, 2 k)
        Output matrix in the interleaved state order.
    shift : float
        ``a > 0`` (1/s), larger than every ``-Re`` pole margin needed (any ``a > 0`` for ``d_i >= 0``).

    Returns
    -------
    P, Q : ndarray, shape (2 k, 2 k)
    """
    w2 = np.asarray(omega_squared, dtype=float)
    d = np.asarray(damping_diagonal, dtype=float)
    beta = np.asarray(input_matrix, dtype=float)
    Cf = np.asarray(output_first_order, dtype=float)
    k = w2.size
    A = np.zeros((k, 2, 2))
    A[:, 0, 1] = 1.0
    A[:, 1, 0] = -w2
    A[:, 1, 1] = -d
    A[:, 0, 0] -= shift
    A[:, 1, 1] -= shift
    I2 = np.eye(2)

    def solve(Ablocks, rhs_blocks):
        # L[i, j] = I ⊗ A_i + A_j ⊗ I (column-major vec), shape (k, k, 4, 4)
        left = np.einsum("ab,icd->iacbd", I2, Ablocks).reshape(k, 4, 4)  # I ⊗ A_i
        right = np.einsum("jab,cd->jacbd", Ablocks, I2).reshape(k, 4, 4)  # A_j ⊗ I
        L = left[:, None] + right[None, :]
        rhs = -rhs_blocks.transpose(0, 1, 3, 2).reshape(k, k, 4)  # column-major vec of each 2x2 block
        X = np.linalg.solve(L, rhs[..., None])[..., 0]
        X = X.reshape(k, k, 2, 2).transpose(0, 1, 3, 2)
        return X.transpose(0, 2, 1, 3).reshape(2 * k, 2 * k)

    Bf = np.zeros((k, 2, beta.shape[1]))
    Bf[:, 1] = beta
    rhs_P = np.einsum("iam,jbm->ijab", Bf, Bf)
    P = solve(A, rhs_P)
    Cb = Cf.reshape(Cf.shape[0], k, 2).transpose(1, 2, 0)  # (k, 2, p): column blocks of C
    rhs_Q = np.einsum("iap,jbp->ijab", Cb, Cb)
    Q = solve(A.transpose(0, 2, 1), rhs_Q)
    return (P + P.T) / 2, (Q + Q.T) / 2


def undamped_block_pair_solutions(omega2: np.ndarray, shift: float) -> tuple[np.ndarray, np.ndarray]:
    """Solve the 2×2 Sylvester equations of every mode pair of a stack of undamped models in closed form.

    With ``A_i = [[-a, 1], [-w_i, -a]]`` (``w_i = ω_i²``) and
    ``d = 16a⁴ + 8a²(w_i + w_j) + (w_i - w_j)² > 0``, the solutions of
    ``A_i G + G A_jᵀ = -e₂e₂ᵀ`` and ``A_iᵀ H + H A_j = -e₁e₁ᵀ`` are

    .. math::

        G = \\frac{1}{d}\\begin{bmatrix} 4a & 4a^2 + w_i - w_j \\\\
                                     4a^2 - w_i + w_j & 2a(4a^2 + w_i + w_j) \\end{bmatrix},\\quad
        H = \\frac{1}{d}\\begin{bmatrix} 2a(4a^2 + w_i + w_j) & 4a^2 - w_i + w_j \\\\
                                     4a^2 + w_i - w_j & 4a \\end{bmatrix}

    (derived with sympy; ``tests/test_sweep.py`` checks them against scipy's Lyapunov solver).

    Parameters
    ----------
    omega2 : ndarray, shape (N, n)
        ``ω²`` of every mode of every model [1/time²].
    shift : float
        ``a > 0`` [1/time].

    Returns
    -------
    G, H : ndarray, shape (N, n, n, 2, 2)
    """
    a = float(shift)
    wi = omega2[:, :, None]
    wj = omega2[:, None, :]
    a2 = 4.0 * a * a
    d = a2 * a2 + 2.0 * a2 * (wi + wj) + (wi - wj) ** 2
    diff = wi - wj
    diag_big = 2.0 * a * (a2 + wi + wj) / d
    diag_small = np.broadcast_to(4.0 * a / d, diag_big.shape)
    plus = (a2 + diff) / d
    minus = (a2 - diff) / d
    G = np.stack([np.stack([diag_small, plus], -1), np.stack([minus, diag_big], -1)], -2)
    H = np.stack([np.stack([diag_big, minus], -1), np.stack([plus, diag_small], -1)], -2)
    return G, H


def undamped_modal_gramians(
    omega2: np.ndarray, beta: np.ndarray, gamma: np.ndarray, shift: float
) -> tuple[np.ndarray, np.ndarray]:
    """Gramians of a stack of shifted undamped modal realizations ``η_i'' + ω_i² η_i = β_i u``, ``y = γ η``.

    Parameters
    ----------
    omega2 : ndarray, shape (N, n)
        ``ω²`` [1/time²] of the n modes of each of N models.
    beta : ndarray, shape (N, n, m)
        Modal input rows.
    gamma : ndarray, shape (N, p, n)
        Modal position output columns.
    shift : float
        The shift ``a > 0`` [1/time]; the Gramians are those of ``(A - aI, B, C)``.

    Returns
    -------
    P, Q : ndarray, shape (N, 2n, 2n)
        Solutions of ``Â P + P Âᵀ = -B Bᵀ`` and ``Âᵀ Q + Q Â = -Cᵀ C`` with ``Â = A - aI``
        in the interleaved state order ``[η_1, η_1', η_2, η_2', ...]``, symmetrized.
    """
    N, n = omega2.shape
    G, H = undamped_block_pair_solutions(omega2, shift)
    bb = beta @ np.swapaxes(beta, -1, -2)  # (N, n, n): β_i·β_j
    cc = np.swapaxes(gamma, -1, -2) @ gamma  # (N, n, n): γ_i·γ_j
    P = (bb[..., None, None] * G).transpose(0, 1, 3, 2, 4).reshape(N, 2 * n, 2 * n)
    Q = (cc[..., None, None] * H).transpose(0, 1, 3, 2, 4).reshape(N, 2 * n, 2 * n)
    P = 0.5 * (P + np.swapaxes(P, -1, -2))
    Q = 0.5 * (Q + np.swapaxes(Q, -1, -2))
    return P, Q


# ---------------------------------------------------------------------------------------------
# square-root factors of computed Gramians


def psd_square_root(S: np.ndarray, drop_rtol: float | None = None) -> np.ndarray:
    """``R`` with ``R Rᵀ = S`` for a symmetric positive semidefinite ``S`` (by ``eigh`` of ``(S + Sᵀ)/2``).

    Parameters
    ----------
    S : ndarray, shape (n, n)
    drop_rtol : float, optional
        None: negative round-off eigenvalues clipped to 0, ``R`` square. A number: the columns of
        eigenvalues ``<= drop_rtol * max(λ_max, 1e-300)`` are dropped (a low-rank factor).

    Returns
    -------
    ndarray, shape (n, n), or (n, r) with ``drop_rtol``
    """
    w, U = np.linalg.eigh((S + S.T) / 2)
    if drop_rtol is None:
        return U * np.sqrt(np.clip(w, 0.0, None))
    keep = w > drop_rtol * max(w.max(initial=0.0), 1e-300)
    return U[:, keep] * np.sqrt(w[keep])


def stacked_psd_factors(X: np.ndarray) -> np.ndarray:
    """Factors ``F Fᵀ = X`` of a stack of symmetric positive semidefinite matrices.

    Cholesky factors where they exist (fast and accurate); a model whose Gramian is not
    numerically positive definite (a nearly uncontrollable or unobservable mode) gets the
    symmetric square root from ``eigh`` instead. The choice is made per model, so the factor of
    one model does not depend on the others in the stack.

    Parameters
    ----------
    X : ndarray, shape (N, n, n)

    Returns
    -------
    ndarray, shape (N, n, n)
    """
    try:
        return np.linalg.cholesky(X)
    except np.linalg.LinAlgError:
        pass
    out = np.empty_like(X)
    for k in range(X.shape[0]):
        try:
            out[k] = np.linalg.cholesky(X[k])
        except np.linalg.LinAlgError:
            d, W = np.linalg.eigh(X[k])
            out[k] = W * np.sqrt(np.clip(d, 0.0, None))[None, :]
    return out
