r"""Local bases aligned to a reference, reduced matrices interpolated on their manifolds.

The second way to consistent coordinates (Amsallem & Farhat 2008, 2011; Degroote, Vierendeels &
Willcox 2010): at every grid point ``θ_j`` the local structure-preserving basis ``W_j`` gives
reduced matrices in its own coordinates; an orthogonal ``Q_j`` (orthogonal Procrustes,
:math:`Q_j = \arg\min_{Q^TQ = I} \|W_j Q - W_0\|_F = U Z^T` for :math:`W_j^T W_0 = U\Sigma Z^T`,
rigid and flexible blocks separately) brings them to the coordinates of the reference ``W_0``
(the grid point nearest the centre of the box). Between grid points the aligned matrices are
interpolated multilinearly on the tensor grid, ``M_r`` and the flexible block of ``K_r`` on the
manifold of symmetric positive definite matrices (in the tangent space at the reference,
:math:`\Gamma_j = \log(M_0^{-1/2} M_j M_0^{-1/2})`, mapped back by
:math:`M_0^{1/2} \exp(\sum_j w_j \Gamma_j) M_0^{1/2}`), so ``M_r(θ) ≻ 0`` and ``K_r(θ) ⪰ 0``
everywhere; ``B_r``, ``C_r`` element-wise. Exact at the grid points; the matrices are smooth
between them only as far as the alignment makes the coordinates continuous, and the result is a
lookup table (not closed form), so :mod:`~flexred.reduction.parametric.export` does not take it.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from flexred.codegen.affine import AffineModel
from flexred.reduction.algorithms.projection import project_matrix, project_second_order
from flexred.reduction.parametric.box import AngleBox
from flexred.reduction.parametric.local import local_basis
from flexred.reduction.parametric.rom import ReducedMatrices, state_matrices_batch

__all__ = ["InterpolatedROM", "build_interpolated", "multilinear_weights"]


def multilinear_weights(axes: list[np.ndarray], theta: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Flat grid indices (N, 2^n_a) and weights (N, 2^n_a) of multilinear interpolation.

    The grid is the C-order tensor grid of ``axes`` (as :meth:`AngleBox.grid`); θ outside is
    clamped to the nearest cell (linear extrapolation).
    """
    N, na = theta.shape
    shape = [len(a) for a in axes]
    lo_idx, frac = [], []
    for a, ax in enumerate(axes):
        if len(ax) == 1:
            lo_idx.append(np.zeros(N, dtype=int))
            frac.append(np.zeros(N))
            continue
        i = np.clip(np.searchsorted(ax, theta[:, a], side="right") - 1, 0, len(ax) - 2)
        lo_idx.append(i)
        frac.append((theta[:, a] - ax[i]) / (ax[i + 1] - ax[i]))
    corners = np.array(np.meshgrid(*[[0, 1]] * na, indexing="ij")).reshape(na, -1).T  # (2^na, na)
    idx = np.zeros((N, len(corners)), dtype=int)
    w = np.ones((N, len(corners)))
    for c, corner in enumerate(corners):
        flat = np.zeros(N, dtype=int)
        for a in range(na):
            ia = np.minimum(lo_idx[a] + corner[a], shape[a] - 1)
            flat = flat * shape[a] + ia
            w[:, c] *= frac[a] if corner[a] else (1.0 - frac[a])
        idx[:, c] = flat
    return idx, w


def _sym_fun(S: np.ndarray, fun) -> np.ndarray:
    w, U = np.linalg.eigh((S + np.swapaxes(S, -1, -2)) / 2)
    return (U * fun(w)[..., None, :]) @ np.swapaxes(U, -1, -2)


def _polar(X: np.ndarray) -> np.ndarray:
    U, _, Zt = np.linalg.svd(X)
    return U @ Zt


@dataclass(frozen=True, eq=False)
class InterpolatedROM:
    """Aligned local reduced models on a grid, interpolated on their manifolds (see module docstring).

    Attributes
    ----------
    box : AngleBox
        The grid (``box.grid()``) the local models were built at.
    M_ref_sqrt, K_ref_sqrt : ndarray (r, r), (r_f, r_f)
        Square roots of the reference's ``M_r`` and flexible ``K_r`` block.
    log_M, log_K : ndarray (G, r, r), (G, r_f, r_f)
        Tangent vectors at the reference.
    B : ndarray (G, r, m)
    C : ndarray (G, p, r)
    n_rigid : int
    """

    box: AngleBox
    M_ref_sqrt: np.ndarray
    K_ref_sqrt: np.ndarray
    log_M: np.ndarray
    log_K: np.ndarray
    B: np.ndarray
    C: np.ndarray
    n_rigid: int
    shift: float
    method: str = "aligned"

    @property
    def r(self) -> int:
        return self.B.shape[1]

    @property
    def order(self) -> int:
        return 2 * self.r

    def matrices(self, theta, *, extrapolate: bool = False) -> ReducedMatrices:
        """Interpolated reduced matrices at N configurations (as :meth:`ParametricROM.matrices`)."""
        theta = np.atleast_2d(np.asarray(theta, dtype=float))
        self.box.check(theta, extrapolate)
        idx, w = multilinear_weights(self.box.axes(), theta)
        LM = np.einsum("nc,ncij->nij", w, self.log_M[idx])
        LK = np.einsum("nc,ncij->nij", w, self.log_K[idx])
        M = self.M_ref_sqrt @ _sym_fun(LM, np.exp) @ self.M_ref_sqrt
        N, r, nr = theta.shape[0], self.r, self.n_rigid
        K = np.zeros((N, r, r))
        K[:, nr:, nr:] = self.K_ref_sqrt @ _sym_fun(LK, np.exp) @ self.K_ref_sqrt
        B = np.einsum("nc,ncij->nij", w, self.B[idx])
        C = np.einsum("nc,ncij->nij", w, self.C[idx])
        return ReducedMatrices(
            theta=theta,
            M=(M + np.swapaxes(M, 1, 2)) / 2,
            K=(K + np.swapaxes(K, 1, 2)) / 2,
            D=np.zeros_like(M),
            B=B,
            C=C,
        )

    def state_matrices(self, theta, *, extrapolate: bool = False):
        m = self.matrices(theta, extrapolate=extrapolate)
        return state_matrices_batch(m.M, m.K, m.D, m.B, m.C)


def build_interpolated(model: AffineModel, box: AngleBox, k: int, shift: float) -> InterpolatedROM:
    """Aligned local models at every grid point of ``box`` (``k`` reduced coordinates each).

    Undamped models only (the manifold interpolation covers ``M_r`` and ``K_r``).
    """
    grid = box.grid()
    bases = [local_basis(model, t, k, shift) for t in grid]  # n_rigid from the common null space
    nr = bases[0].n_rigid
    ref = int(np.argmin(np.linalg.norm(grid - box.center(), axis=1)))
    W0 = bases[ref].W
    Ms, Ks, Bs, Cs = [], [], [], []
    for t, b in zip(grid, bases):
        W = b.W
        Q = np.zeros((k, k))
        Q[:nr, :nr] = _polar(W[:, :nr].T @ W0[:, :nr]) if nr else Q[:nr, :nr]
        Q[nr:, nr:] = _polar(W[:, nr:].T @ W0[:, nr:])
        Wa = W @ Q
        M, K, _ = (x[0] for x in model.evaluate(t[None]))
        red = project_second_order(Wa, M=M, B=model.B, C=model.C_at(t[None])[0])
        Ms.append(red.M)
        Ks.append(project_matrix(K, Wa[:, nr:]))
        Bs.append(red.B)
        Cs.append(red.C)
    Ms, Ks = np.array(Ms), np.array(Ks)
    M0h = _sym_fun(Ms[ref], np.sqrt)
    M0ih = _sym_fun(Ms[ref], lambda w: 1 / np.sqrt(w))
    K0h = _sym_fun(Ks[ref], np.sqrt)
    K0ih = _sym_fun(Ks[ref], lambda w: 1 / np.sqrt(w))
    log_M = _sym_fun(M0ih @ Ms @ M0ih, np.log)
    log_K = _sym_fun(K0ih @ Ks @ K0ih, np.log)
    return InterpolatedROM(
        box=box,
        M_ref_sqrt=M0h,
        K_ref_sqrt=K0h,
        log_M=log_M,
        log_K=log_K,
        B=np.array(Bs),
        C=np.array(Cs),
        n_rigid=nr,
        shift=shift,
    )
