r"""First-order form of modal models ``ξ'' + Δ ξ' + Ω² ξ = B_m u``.

The shared piece of :mod:`flexred.reduction.reductors.structure_damped` (damped structure-preserving methods)
and :mod:`flexred.reduction.reductors.large` (reductions of large sparse models): both build the state space of a
modal model, so neither imports the other for it (their closed-form Gramians are
:func:`flexred.reduction.algorithms.gramians.modal_gramians`).
"""

from __future__ import annotations

import numpy as np

__all__ = ["modal_first_order"]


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
