r"""Per-configuration pieces: full and local reduced models, local balanced bases, error measures.

Error measures (documented in docs/lpv.md):

relative shifted H∞ error
    :math:`\|G - G_r\|_{\infty, a} / \|G\|_{\infty, a}` with
    :math:`\|G\|_{\infty,a} = \sup_\omega \sigma_{\max} G(a + j\omega)` (SLICOT ``AB13DD``
    through :func:`flexred.reduction.metrics.shifted_hinf_error`), on the line ``Re s = a``
    right of the rigid-body poles at 0.
relative step error
    :math:`\max_{t \le T, i, j} |y_{ij}(t) - y_{r,ij}(t)| / \max_{t \le T, i, j} |y_{ij}(t)|`
    of the unit step responses on the horizon ``[0, T]`` (exact zero-order-hold samples,
    :func:`flexred.reduction.metrics.step_error`).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from flexred.codegen.affine import AffineModel
from flexred.models.errors import FlexredValueError
from flexred.reduction.parametric.rom import state_matrices_batch

__all__ = ["LocalBasis", "local_basis", "full_state_matrices", "galerkin_state_matrices",
           "relative_hinf_error", "relative_step_error", "rigid_subspace"]


@dataclass(frozen=True, eq=False)
class LocalBasis:
    """The local structure-preserving balanced basis at one configuration.

    Attributes
    ----------
    theta : ndarray (n_a,)
    W : ndarray (n, k)
        ``[Φ_r, Φ_f V]``: rigid modes (M-orthonormal) then the shifted position-balanced
        flexible directions (:func:`flexred.reduction.structure.structure_preserving_second_order`).
    sigma : ndarray (k - n_rigid,)
        The position Hankel singular values of the kept flexible directions.
    n_rigid : int
    """

    theta: np.ndarray
    W: np.ndarray
    sigma: np.ndarray
    n_rigid: int


def local_basis(model: AffineModel, theta: np.ndarray, k: int, shift: float) -> LocalBasis:
    """Local second-order balanced basis of ``k`` columns at ``theta`` (rigid modes included).

    Raises
    ------
    FlexredValueError
        ``k`` below the number of rigid modes or above ``n``.
    """
    from flexred.reduction.structure import _position_balanced_basis, _sub_form
    from flexred.reduction.structure_modal import modal_form

    M, K, _ = (x[0] for x in model.evaluate(np.asarray(theta, dtype=float)[None]))
    form = modal_form(M, K, model.B, model.C)
    nr = form.n_rigid
    if not nr <= k <= form.n_modes:
        raise FlexredValueError(f"k = {k} reduced coordinates: allowed {nr} (rigid modes) to {form.n_modes}")
    flex = _sub_form(form, np.arange(nr, form.n_modes))
    if k > nr:
        V, sigma = _position_balanced_basis(flex, k - nr, shift)
        sigma = sigma[: k - nr]
    else:
        V, sigma = np.zeros((flex.n_modes, 0)), np.zeros(0)
    W = np.hstack([form.basis[:, :nr], flex.basis @ V])
    return LocalBasis(theta=np.array(theta, dtype=float), W=W, sigma=np.array(sigma), n_rigid=nr)


def rigid_subspace(model: AffineModel, rtol: float = 1e-10) -> np.ndarray:
    """Orthonormal basis (n, n_r) of ``∩_k null(K_k)``: null vectors of ``K(θ)`` at every θ.

    The ``f_k`` of one :class:`~flexred.codegen.affine.TrigBasis` are linearly independent, so
    a vector ``x`` with ``K(θ) x = 0`` for all θ has ``K_k x = 0`` for every ``k``.
    """
    stacked = model.K.reshape(-1, model.n)
    if not np.any(stacked):
        return np.eye(model.n)
    _, s, Vt = np.linalg.svd(stacked)
    rank = int(np.count_nonzero(s > rtol * s[0]))
    return Vt[rank:].T


def full_state_matrices(model: AffineModel, theta: np.ndarray):
    """First-order matrices of the full model at N configurations (batched)."""
    M, K, D = model.evaluate(theta)
    N = M.shape[0]
    B = np.broadcast_to(model.B, (N,) + model.B.shape)
    C = np.broadcast_to(model.C, (N,) + model.C.shape)
    return state_matrices_batch(M, K, D, B, C)


def galerkin_state_matrices(model: AffineModel, theta: np.ndarray, W: np.ndarray):
    """First-order matrices of the Galerkin projection with ``W`` (n, k) at one configuration."""
    M, K, D = (x[0] for x in model.evaluate(np.asarray(theta, dtype=float)[None]))
    sym = lambda X: (X + X.T) / 2  # noqa: E731
    Mr, Kr, Dr = sym(W.T @ M @ W), sym(W.T @ K @ W), sym(W.T @ D @ W)
    A, B, C, Dd = state_matrices_batch(Mr[None], Kr[None], Dr[None], (W.T @ model.B)[None], (model.C @ W)[None])
    return A[0], B[0], C[0], Dd[0]


def _zero(p: int, m: int):
    return (np.zeros((1, 1)), np.zeros((1, m)), np.zeros((p, 1)), np.zeros((p, m)))


def relative_hinf_error(full, reduced, shift: float, full_norm: float | None = None) -> float:
    """``||G - G_r||_{∞,a} / ||G||_{∞,a}`` of two ``(A, B, C, D)`` tuples (see module docstring)."""
    from flexred.reduction.metrics import shifted_hinf_error

    if full_norm is None:
        p, m = full[3].shape
        full_norm = shifted_hinf_error(full, _zero(p, m), shift)
    return float(shifted_hinf_error(full, reduced, shift) / full_norm)


def relative_step_error(full, reduced, horizon: float, n_samples: int = 401) -> float:
    """Relative step-response error on ``[0, horizon]`` (see module docstring)."""
    from flexred.reduction.metrics import step_error

    return float(step_error(full, reduced, horizon, n_samples=n_samples).relative_error)
