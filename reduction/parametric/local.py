r"""Per-configuration pieces: full and local reduced models, local balanced bases, error measures.

Error measures (documented in docs/lpv.md):

relative shifted H∞ error
    :math:`\|G - G_r\|_{\infty, a} / \|G\|_{\infty, a}` with
    :math:`\|G\|_{\infty,a} = \sup_\omega \sigma_{\max} G(a + j\omega)` (SLICOT ``AB13DD``
    through :func:`flexred.reduction.algorithms.metrics.shifted_hinf_error`), on the line ``Re s = a``
    right of the rigid-body poles at 0.
relative step error
    :math:`\max_{t \le T, i, j} |y_{ij}(t) - y_{r,ij}(t)| / \max_{t \le T, i, j} |y_{ij}(t)|`
    of the unit step responses on the horizon ``[0, T]`` (exact zero-order-hold samples,
    :func:`flexred.reduction.algorithms.metrics.step_error`).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import TYPE_CHECKING

import numpy as np

from flexred.codegen.affine import AffineModel
from flexred.models.errors import FlexredValueError
from flexred.reduction.algorithms.projection import project_second_order
from flexred.reduction.parametric.rom import state_matrices_batch

if TYPE_CHECKING:
    from flexred.reduction.parametric.large_estimate import PreTruncationEstimate

__all__ = [
    "LocalBasis",
    "local_basis",
    "full_state_matrices",
    "galerkin_state_matrices",
    "relative_hinf_error",
    "relative_step_error",
    "rigid_subspace",
]


@dataclass(frozen=True, eq=False)
class LocalBasis:
    """The local structure-preserving balanced basis at one configuration.

    Attributes
    ----------
    theta : ndarray (n_a,)
    W : ndarray (n, k)
        ``[Φ_r, Φ_f V]``: rigid modes (M-orthonormal) then the shifted position-balanced
        flexible directions (:func:`flexred.reduction.reductors.structure.structure_preserving_second_order`).
    sigma : ndarray (k - n_rigid,)
        The position Hankel singular values of the kept flexible directions.
    n_rigid : int
    error_estimate : PreTruncationEstimate or None
        What the modal pre-truncation of the large route dropped
        (:mod:`flexred.reduction.parametric.large_estimate`); ``None`` on the dense route (no mode dropped).
    """

    theta: np.ndarray
    W: np.ndarray
    sigma: np.ndarray
    n_rigid: int
    error_estimate: PreTruncationEstimate | None = None


def local_basis(model: AffineModel, theta: np.ndarray, k: int, shift: float, n_rigid: int | None = None) -> LocalBasis:
    """Local second-order balanced basis of ``k`` columns at ``theta`` (rigid modes included).

    ``n_rigid`` (default: the dimension of :func:`rigid_subspace`) is the number of zero
    eigenvalues of ``K(θ) φ = ω² M(θ) φ`` (the lowest ones are set to exact zeros; no relative
    threshold, which finite-element spectra spanning 10+ decades would make ambiguous).

    Raises
    ------
    FlexredValueError
        ``k`` below the number of rigid modes or above ``n``.
    """
    import scipy.linalg as sla

    from flexred.reduction.reductors.structure import (
        position_balanced_basis as _position_balanced_basis,
        sub_form as _sub_form,
    )
    from flexred.reduction.reductors.structure_modal import ModalForm

    theta = np.asarray(theta, dtype=float)
    M, K, _ = (x[0] for x in model.evaluate(theta[None]))
    nr = rigid_subspace(model).shape[1] if n_rigid is None else n_rigid
    w2, Phi = sla.eigh((K + K.T) / 2, (M + M.T) / 2)
    w2[:nr] = 0.0
    C = _basis_outputs(model, theta)
    form = ModalForm(omega_squared=w2, input_matrix=Phi.T @ model.B, output_matrix=C @ Phi, basis=Phi, n_rigid=nr)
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


def _basis_outputs(model: AffineModel, theta: np.ndarray) -> np.ndarray:
    """The output rows that choose the local basis: position outputs, then velocity outputs.

    The local basis is the position-balanced basis of the undamped modal form; a velocity sensor
    enters it as a position row of the same coefficients (it observes the same mode shapes). The
    choice of subspace only: the errors are measured on the full model, damping and velocity
    outputs included.
    """
    theta = np.asarray(theta, dtype=float)[None]
    return np.vstack([model.C_at(theta)[0], model.C_velocity_at(theta)[0]])


def rigid_subspace(model: AffineModel, rtol: float | None = None) -> np.ndarray:
    """Orthonormal basis (n, n_r) of ``∩_k null(K_k)``: null vectors of ``K(θ)`` at every θ.

    The ``f_k`` of one :class:`~flexred.codegen.affine.TrigBasis` are linearly independent, so
    a vector ``x`` with ``K(θ) x = 0`` for all θ has ``K_k x = 0`` for every ``k``. Coordinates
    whose columns are exactly zero in every ``K_k`` (the joint angles of the manipulator and of
    the finite-element arm) are taken exactly; the rest by an SVD with the rounding threshold
    ``rtol = n·ε`` (default: a finite-element stiffness spans ten decades and more, so a
    larger threshold would count its softest bending directions as rigid).
    """
    n = model.n
    stacked = model.K.reshape(-1, n)
    if not np.any(stacked):
        return np.eye(n)
    zero = ~np.any(stacked != 0.0, axis=0)
    rest = np.flatnonzero(~zero)
    R = [np.eye(n)[:, np.flatnonzero(zero)]]
    if rest.size and zero.any():
        # the structural zeros are all of the null space if the rest of K is positive definite
        # (Cholesky at θ = 0; a Cholesky succeeds or fails without any relative threshold)
        K0 = model.evaluate(np.zeros((1, len(model.angle_names))))[1][0][np.ix_(rest, rest)]
        try:
            np.linalg.cholesky((K0 + K0.T) / 2)
            return R[0]
        except np.linalg.LinAlgError:
            pass
    if rest.size:
        _, s, Vt = np.linalg.svd(stacked[:, rest], full_matrices=True)
        tol = (n * np.finfo(float).eps if rtol is None else rtol) * s[0]
        rank = int(np.count_nonzero(s > tol))
        null = np.zeros((n, rest.size - rank))
        null[rest] = Vt[rank:].T
        R.append(null)
    return np.hstack(R)


def full_state_matrices(model: AffineModel, theta: np.ndarray):
    """First-order matrices of the full model at N configurations (batched)."""
    M, K, D = model.evaluate(theta)
    N = M.shape[0]
    B = np.broadcast_to(model.B, (N,) + model.B.shape)
    C = model.C_at(theta)
    Cv = model.C_velocity_at(theta) if model.C_velocity.shape[1] else None
    return state_matrices_batch(M, K, D, B, C, Cv)


def galerkin_state_matrices(model: AffineModel, theta: np.ndarray, W: np.ndarray):
    """First-order matrices of the Galerkin projection with ``W`` (n, k) at one configuration."""
    M, K, D = (x[0] for x in model.evaluate(np.asarray(theta, dtype=float)[None]))
    Cq = model.C_at(np.asarray(theta, dtype=float)[None])[0]
    Cv = (model.C_velocity_at(np.asarray(theta, dtype=float)[None])[0] @ W)[None] if model.C_velocity.shape[1] else None
    red = project_second_order(W, M=M, K=K, D=D, B=model.B, C=Cq)
    A, B, C, Dd = state_matrices_batch(red.M[None], red.K[None], red.D[None], red.B[None], red.C[None], Cv)
    return A[0], B[0], C[0], Dd[0]


def zero_feedthrough(p: int, m: int):
    return (np.zeros((1, 1)), np.zeros((1, m)), np.zeros((p, 1)), np.zeros((p, m)))


def relative_hinf_error(full, reduced, shift: float, full_norm: float | None = None) -> float:
    """``||G - G_r||_{∞,a} / ||G||_{∞,a}`` of two ``(A, B, C, D)`` tuples (see module docstring)."""
    from flexred.reduction.algorithms.metrics import shifted_hinf_error

    if full_norm is None:
        p, m = full[3].shape
        full_norm = shifted_hinf_error(full, zero_feedthrough(p, m), shift)
    return float(shifted_hinf_error(full, reduced, shift) / full_norm)


def relative_step_error(full, reduced, horizon: float, n_samples: int = 401) -> float:
    """Relative step-response error on ``[0, horizon]`` (see module docstring)."""
    from flexred.reduction.algorithms.metrics import step_error

    return float(step_error(full, reduced, horizon, n_samples=n_samples).relative_error)


# ---------------------------------------------------------------------------------------------
# large models (finite-element arms, n in the thousands): sparse lowest modes, frequency grid

#: Above this many coordinates, local bases come from the lowest modes (sparse shift-invert
#: Lanczos) and errors from a frequency grid instead of dense Lyapunov equations and AB13DD.
LARGE_N = 100


def _sparse_at(model: AffineModel, theta: np.ndarray):
    import scipy.sparse as sps

    M, K, _ = (x[0] for x in model.evaluate(np.asarray(theta, dtype=float)[None]))
    return sps.csc_matrix(M), sps.csc_matrix(K), M, K


def lowest_modes(model: AffineModel, theta: np.ndarray, count: int, n_rigid: int):
    """The ``count`` lowest modes at ``theta``: ``(ω² (count,), Φ (n, count))``, M-orthonormal.

    Above 500 coordinates :func:`flexred.reduction.reductors.large_modes.certified_lowest_modes` (block
    shift-invert Krylov at a negative shift below the rigid zeros, residual-checked, counted
    complete); the first ``n_rigid`` eigenvalues are set to exact zeros.
    """
    return certified_modes(model, theta, count, n_rigid)[:4]


def certified_modes(model: AffineModel, theta: np.ndarray, count: int, n_rigid: int):
    """:func:`lowest_modes` and the ``ModeCertificate`` of the Krylov path (``None`` for dense ``eigh``)."""
    import scipy.sparse.linalg as spla

    Ms, Ks, M, K = _sparse_at(model, theta)
    if model.n <= 500:  # dense is cheaper (and eigsh needs count < n - 1)
        import scipy.linalg as sla

        w2, Phi = sla.eigh((K + K.T) / 2, (M + M.T) / 2, subset_by_index=[0, count - 1])
        w2[:n_rigid] = 0.0
        return w2, Phi, Ms, Ks, None
    from flexred.reduction.reductors.large_modes import certified_lowest_modes

    scale = float(np.median(np.abs(np.diag(K))[np.diag(K) != 0]) / np.median(np.diag(M))) if np.any(np.diag(K)) else 1.0
    sigma = -1e-4 * scale
    # block Krylov, residual-checked, counted complete by the inertia of K - τM (a single-vector
    # Lanczos run misses nearly repeated eigenpairs silently; issue 16)
    zero_below = 1e-9 * float(spla.norm(Ks, 1) / spla.norm(Ms, 1))
    w2, Phi, certificate = certified_lowest_modes(Ks, Ms, count, sigma, dense=False, zero_below=zero_below)
    w2 = np.array(w2)
    w2[:n_rigid] = 0.0
    return w2, Phi, Ms, Ks, certificate


def local_basis_large(
    model: AffineModel,
    theta: np.ndarray,
    k: int,
    shift: float,
    n_rigid: int,
    n_modes: int | None = None,
    with_estimate: bool = True,
) -> LocalBasis:
    """Local basis of a large model: structure-preserving balanced basis of its lowest modes.

    The flexible part is pre-truncated to its ``n_modes`` lowest modes (default
    ``max(60, 3 (k - n_rigid))``), then reduced as in :func:`local_basis`; the basis carries the
    error estimate of what it dropped (:func:`flexred.reduction.parametric.large_estimate.pre_truncation_estimate`)
    unless ``with_estimate`` is False (the greedy search's and the element-wise baseline's bases, whose
    estimates no report uses: the estimate's measurement costs sparse solves of the full model).
    """
    from flexred.reduction.parametric.large_estimate import pre_truncation_estimate
    from flexred.reduction.reductors.structure import (
        position_balanced_basis as _position_balanced_basis,
        sub_form as _sub_form,
    )
    from flexred.reduction.reductors.structure_modal import ModalForm

    nf = n_modes or max(60, 3 * (k - n_rigid))
    count = min(model.n - 1, n_rigid + nf)
    w2, Phi, _, _, certificate = certified_modes(model, theta, count, n_rigid)
    C = model.C_at(np.asarray(theta, dtype=float)[None])[0]
    form = ModalForm(omega_squared=w2, input_matrix=Phi.T @ model.B, output_matrix=C @ Phi, basis=Phi, n_rigid=n_rigid)
    flex = _sub_form(form, np.arange(n_rigid, form.n_modes))
    if k > n_rigid:
        V, sigma = _position_balanced_basis(flex, k - n_rigid, shift)
    else:
        V, sigma = np.zeros((flex.n_modes, 0)), np.zeros(0)
    W = np.hstack([Phi[:, :n_rigid], flex.basis @ V])
    estimate = None
    if with_estimate:
        # the position Hankel singular values the basis drops (all flexible ones when k = n_rigid)
        tail = sigma[k - n_rigid :] if k > n_rigid else _position_balanced_basis(flex, 1, shift)[1]
        estimate = pre_truncation_estimate(model, theta, w2, Phi, n_rigid, shift, tail, certificate)
    return LocalBasis(
        theta=np.array(theta, dtype=float),
        W=W,
        sigma=np.array(sigma[: k - n_rigid]),
        n_rigid=n_rigid,
        error_estimate=estimate,
    )


@dataclass(frozen=True, eq=False)
class ModalResponse:
    """``G(s) ≈ Σ_{i < count} R_i / (s² + ω_i²) + G_static`` of a large undamped model at one θ.

    The lowest ``count`` modes exactly; all higher modes by their static (DC) contribution
    ``G_static = C [(K + M Φ_r Φ_rᵀ M)⁻¹ − Φ_r Φ_rᵀ] B − Σ_{kept flexible} R_i / ω_i²`` (one
    sparse solve), so the response is exact at ``s = 0`` and off by ``O(|s|² / ω_count²)`` relative
    to the truncated modes' contribution elsewhere.
    """

    omega_squared: np.ndarray
    residues: np.ndarray  # (count, p, m)
    static: np.ndarray  # (p, m)

    def __call__(self, s: np.ndarray) -> np.ndarray:
        """``G(s)`` at the complex points ``s`` (n_s,), shape (n_s, p, m)."""
        den = s[:, None] ** 2 + self.omega_squared[None, :]
        return np.einsum("si,ipm->spm", 1.0 / den, self.residues) + self.static[None]


def modal_response(model: AffineModel, theta: np.ndarray, n_rigid: int, count: int = 80) -> ModalResponse:
    """:class:`ModalResponse` of a large undamped model at ``theta``."""
    import scipy.sparse.linalg as spla

    count = min(model.n - 1, count)
    w2, Phi, Ms, Ks = lowest_modes(model, theta, count, n_rigid)
    C = model.C_at(np.asarray(theta, dtype=float)[None])[0]
    Cp, Bp = C @ Phi, Phi.T @ model.B
    R = np.einsum("pi,im->ipm", Cp, Bp)
    import scipy.sparse as sps

    Pr = Phi[:, :n_rigid]
    U = sps.csc_matrix(Ms @ Pr)
    # (K + U Uᵀ) x = B through the sparse augmented system [[K, U], [Uᵀ, -I]] [x; Uᵀx] = [B; 0]
    # (U Uᵀ itself is dense: forming it would make the sparse LU cubic)
    aug = sps.bmat([[Ks, U], [U.T, -sps.identity(n_rigid)]], format="csc")
    rhs = np.vstack([np.asarray(model.B, dtype=float), np.zeros((n_rigid, model.B.shape[1]))])
    X = spla.splu(aug).solve(rhs)[: model.n]
    total = C @ (X - Pr @ (Pr.T @ model.B))
    static = total - np.einsum("ipm,i->pm", R[n_rigid:], 1.0 / w2[n_rigid:])
    return ModalResponse(omega_squared=w2, residues=R, static=static)


def statespace_response(A, B, C, D, s: np.ndarray) -> np.ndarray:
    """``C (sI - A)⁻¹ B + D`` at the points ``s`` (n_s,), shape (n_s, p, m)."""
    n = A.shape[0]
    lhs = s[:, None, None] * np.eye(n)[None] - A[None]
    return np.einsum("pi,sim->spm", C, np.linalg.solve(lhs, np.broadcast_to(B, (s.size,) + B.shape))) + D[None]


def frequency_grid(response: ModalResponse, extra: np.ndarray, shift: float, points: int = 400) -> np.ndarray:
    """Points ``s = a + jω``: ω = 0, a log grid up to 1.5x the largest ``extra`` frequency (the reduced
    model's) but at most half the highest kept mode, the modal frequencies of ``response`` and
    ``extra`` in that range."""
    w = np.sqrt(response.omega_squared[response.omega_squared > 0])
    extra = np.asarray(extra, dtype=float)
    extra = extra[extra > 0]
    # up to 1.5x the reduced model's highest frequency, and at most half the highest kept mode
    # (beyond that the static correction of the omitted modes is no longer accurate)
    top = 0.5 * w.max() if not extra.size else min(1.5 * extra.max(), 0.5 * w.max())
    grid = np.concatenate([[0.0], np.geomspace(w.min() / 100, top, points), w[w <= top], extra[extra <= top]])
    return shift + 1j * np.unique(grid)


def relative_grid_error(response: ModalResponse, reduced, shift: float) -> float:
    """Relative H∞ error on ``Re s = a`` over :func:`frequency_grid` (a lower estimate of the sup)."""
    A = reduced[0]
    wr = np.abs(np.linalg.eigvals(A).imag)
    s = frequency_grid(response, wr, shift)
    G = response(s)
    Gr = statespace_response(*reduced, s)
    norm = np.linalg.norm(G, ord=2, axis=(1, 2)).max()
    return float(np.linalg.norm(G - Gr, ord=2, axis=(1, 2)).max() / norm)
