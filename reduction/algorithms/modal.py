r"""First-order forms and closed-form Gramians of modal models ``ξ'' + Δ ξ' + Ω² ξ = B_m u``.

The shared piece of :mod:`flexred.reduction.reductors.structure_damped` (damped structure-preserving methods)
and :mod:`flexred.reduction.reductors.large` (reductions of large sparse models): both build the state space of a
modal model and its shifted Gramians, so neither imports the other for it.
"""

from __future__ import annotations

import numpy as np

__all__ = ["modal_first_order", "modal_gramians"]


def modal_first_order(
    w2: np.ndarray,
    Delta: np.ndarray,
    Bm: np.ndarray,
    Cp: np.ndarray,
    Cv: np.ndarray,
    Ca: np.ndarray,
    position_feedthrough: np.ndarray | None = None,
):
    """Arrays ``(A, B, C, D)`` of ``ξ'' + Δ ξ' + diag/sym(w2) ξ = Bm u`` with stacked outputs.

    ``w2`` is either the vector of ``ω²`` (diagonal stiffness) or a symmetric stiffness matrix.

    Parameters
    ----------
    w2 : ndarray, shape (k,) or (k, k)
        ``ω²`` (1/s²) of each mode, or the stiffness matrix.
    Delta : ndarray, shape (k, k)
        Modal damping matrix (1/s).
    Bm : ndarray, shape (k, m)
        Modal input matrix.
    Cp, Cv, Ca : ndarray, shapes (p, k), (p_v, k), (p_a, k)
        Position, velocity and acceleration output rows.
    position_feedthrough : ndarray, shape (p, m), optional
        Added to the position rows of ``D``.

    Returns
    -------
    A (2k, 2k), B (2k, m), C (p + p_v + p_a, 2k), D (p + p_v + p_a, m) : ndarray
        State ``[ξ; ξ']``.
    """
    k, m = Bm.shape
    Kr = np.diag(w2) if np.ndim(w2) == 1 else np.asarray(w2)
    A = np.zeros((2 * k, 2 * k))
    A[:k, k:] = np.eye(k)
    A[k:, :k] = -Kr
    A[k:, k:] = -Delta
    B = np.zeros((2 * k, m))
    B[k:] = Bm
    p, p_v, p_a = Cp.shape[0], Cv.shape[0], Ca.shape[0]
    C = np.zeros((p + p_v + p_a, 2 * k))
    C[:p, :k] = Cp
    C[p : p + p_v, k:] = Cv
    C[p + p_v :] = Ca @ A[k:]
    D = np.zeros((p + p_v + p_a, m))
    D[p + p_v :] = Ca @ Bm
    if position_feedthrough is not None:
        D[:p] += position_feedthrough
    return A, B, C, D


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
