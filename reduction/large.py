r"""Reductions that scale to large sparse finite-element models (issue 9 item 5).

The dense route (:func:`flexred.reduction.shifted.shifted_balanced_truncation` on the ``2 n``-state
first-order model) costs :math:`O(n^3)` time and :math:`O(n^2)` memory per configuration: a real
Schur form and two Lyapunov solves of order ``2 n``. For structural models whose damping the
undamped modes diagonalize (none, Rayleigh :math:`\alpha M + \beta K`, modal ratios), the
controllable and observable part on the line ``Re s = a`` is carried by the lowest modes, so

1. a sparse partial eigendecomposition :math:`K\phi = \omega^2 M\phi` gives the lowest ``k``
   modes (``scipy.sparse.linalg.eigsh`` in shift-invert mode about ``sigma < 0``, one sparse
   ``LDLᵀ``/LU factorization of :math:`K - \sigma M`, which is positive definite even with
   rigid-body modes): :math:`O(n k^2)` time, :math:`O(n k)` memory;
2. the Galerkin projection onto these modes is a modal model with ``M = I``,
   :math:`K = \Omega^2`, :math:`\Delta = \Phi^T D \Phi` (diagonal for Rayleigh / modal damping);
3. its shifted Gramians are known in closed form, mode pair by mode pair
   (:func:`modal_gramians`): with :math:`A_i = [[0, 1], [-\omega_i^2, -d_i]]` and
   :math:`b_i = [0; \beta_i^T]`, block ``(i, j)`` of ``P`` solves the 2 × 2 Sylvester equation
   :math:`(A_i - aI)P_{ij} + P_{ij}(A_j - aI)^T + b_i b_j^T = 0` (a 4 × 4 linear system), and
   the same for ``Q`` with the output rows; :math:`O(k^2)` small solves, vectorized;
4. square-root balanced truncation of the ``2 k``-state modal model (:math:`O(k^3)`), the shift
   added back; or any registered method applied to the small modal model.

The error is that of the balanced truncation of the ``k``-mode model plus the contribution of the
modes not computed; ``k`` is chosen so that the latter is far below the former (the benchmark
``benchmarks/large.py`` measures both against the full sparse model on a dense frequency grid,
:func:`shifted_frequency_error`). For damping that the modes do not diagonalize the modal model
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

from dataclasses import dataclass

import numpy as np
import scipy.linalg as sla
import scipy.sparse as sp
import scipy.sparse.linalg as spla

from flexred.models.errors import FlexredTypeError, FlexredValueError
from flexred.reduction._validation import check_order, check_positive_real
from flexred.reduction.result import ReductionResult
from flexred.reduction.structure_damped import DampedModalForm

__all__ = [
    "ModalTruncation",
    "LargeReduction",
    "lowest_modes",
    "modal_gramians",
    "modal_shifted_balanced_truncation",
    "large_reduction",
    "sparse_frequency_response",
    "shifted_frequency_error",
]

#: ``Φᵀ D Φ`` with off-diagonal part below this fraction (Frobenius) counts as diagonal; the
#: closed-form Gramians then use its diagonal (a relative perturbation of the damping of that size)
DIAGONAL_RTOL = 1e-8

#: below this many coordinates (or for k > n / 4) the modes come from a dense ``eigh``
DENSE_EIGH_BELOW = 400

#: default eigensolver shift ``sigma = -SIGMA_RTOL ||K||_1 / ||M||_1`` (see :func:`lowest_modes`)
SIGMA_RTOL = 1e-8

#: a computed ω² with ``|ω²| <= RIGID_RTOL ||K||_1 / ||M||_1`` counts as a rigid-body mode (exactly 0)
RIGID_RTOL = 1e-9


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

    The fields and their validation are those of
    :class:`~flexred.reduction.structure_damped.DampedModalForm`, here with ``k <= n`` modes.
    """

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
            M=np.eye(k), K=np.diag(self.omega_squared), B=np.array(self.input_matrix), C=np.array(self.position_output),
            damping=np.array(self.damping) if np.any(self.damping) else None,
            C_velocity=np.array(self.velocity_output), C_acceleration=np.array(self.acceleration_output),
            coordinates=tuple(f"eta{i + 1}" for i in range(k)), inputs=self.inputs, outputs=self.outputs,
        )

    def first_order(self):
        """``(A, B, C, D)`` of the modal model, state ``[η (k), η' (k)]``."""
        from flexred.reduction.structure_damped import _first_order

        return _first_order(self.omega_squared, self.damping, self.input_matrix, self.position_output,
                            self.velocity_output, self.acceleration_output)


def lowest_modes(model, n_modes: int, *, sigma: float | None = None) -> ModalTruncation:
    r"""The lowest ``n_modes`` undamped modes of a sparse model by shift-invert Lanczos.

    Parameters
    ----------
    model : SparseSecondOrderModel
    n_modes : int
        ``1 <= k < n``.
    sigma : float, optional
        Negative shift (1/s²) of the factorization :math:`K - \sigma M`; default
        ``-SIGMA_RTOL ||K||_1 / ||M||_1`` (``||K||/||M||`` is about the largest ω²). Shift-invert
        Lanczos separates the modes by :math:`1/(\omega^2 - \sigma)`, so ``|sigma|`` should not
        exceed the lowest flexible ω² by much (else the wanted eigenvalues cluster and lose
        accuracy), and must be well above the rounding level of the rigid ω² (``eps ||K||/||M||``).

    Returns
    -------
    ModalTruncation

    Raises
    ------
    FlexredValueError
        ``n_modes`` out of range, ``sigma >= 0``, or an ``ω²`` below ``-RIGID_RTOL max ω²``
        (indefinite ``K``).
    """
    model = _check_sparse_model(model)
    n = model.n
    k = check_order(n_modes, n + 1, "n_modes")  # 1 .. n (all modes only by the dense path)
    M = model.M.tocsc()
    K = model.K.tocsc()
    scale = float(spla.norm(K, 1) / spla.norm(M, 1))  # about the largest ω²
    if sigma is None:
        sigma = -SIGMA_RTOL * scale
    if not sigma < 0:
        raise FlexredValueError(f"sigma must be < 0 (K - sigma M positive definite), got sigma={sigma!r}")
    if n < DENSE_EIGH_BELOW or 4 * k > n:
        values, vectors = sla.eigh(K.toarray(), M.toarray(), subset_by_index=(0, k - 1))
    else:
        lu = spla.splu((K - sigma * M).tocsc())
        OPinv = spla.LinearOperator((n, n), matvec=lu.solve, dtype=float)
        values, vectors = spla.eigsh(K, k=k, M=M, sigma=sigma, which="LM", OPinv=OPinv,
                                     v0=np.ones(n) / np.sqrt(n))
    order = np.argsort(values)
    values, Phi = values[order], vectors[:, order]
    # M-orthonormalize (Lanczos gives it to rounding; make it exact to working precision)
    G = Phi.T @ (M @ Phi)
    Lg = np.linalg.cholesky((G + G.T) / 2)
    Phi = sla.solve_triangular(Lg, Phi.T, lower=True).T
    # rounding puts the rigid ω² at about eps ||K|| / ||M||; the threshold is relative to that scale
    # (not to the largest computed ω², which grows with k)
    if values[0] < -RIGID_RTOL * scale:
        raise FlexredValueError(
            f"model.K: not positive semidefinite (lowest ω² = {values[0]:.6g} < -{RIGID_RTOL:g} ||K||_1/||M||_1)"
        )
    rigid = np.abs(values) <= RIGID_RTOL * scale
    values = np.where(rigid, 0.0, values)
    D = Phi.T @ (model.damping @ Phi) if model.is_damped else np.zeros((k, k))
    return ModalTruncation(
        omega_squared=values, damping=(D + D.T) / 2, input_matrix=Phi.T @ model.B, position_output=model.C @ Phi,
        velocity_output=model.C_velocity @ Phi, acceleration_output=model.C_acceleration @ Phi, basis=Phi,
        n_rigid=int(rigid.sum()), inputs=model.inputs, outputs=model.outputs,
    )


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


@dataclass(frozen=True, eq=False)
class LargeReduction:
    """Result of the scalable reductions: the reduction and the modal truncation it was built on.

    Attributes
    ----------
    result : ReductionResult
        The reduced model (``hankel_singular_values`` of the shifted ``k``-mode model).
    modes : ModalTruncation
        The lowest ``k`` modes that were computed.
    """

    result: ReductionResult
    modes: ModalTruncation

    @property
    def n_modes(self) -> int:
        """Number of modes computed ``k``."""
        return self.modes.n_modes


def _psd_factor(S: np.ndarray) -> np.ndarray:
    w, U = np.linalg.eigh((S + S.T) / 2)
    keep = w > 1e-14 * max(w.max(initial=0.0), 1e-300)
    return U[:, keep] * np.sqrt(w[keep])


def _default_modes(order: int, n: int) -> int:
    return int(min(n - 1, max(3 * order, 40)))


def modal_shifted_balanced_truncation(model, order: int, shift: float, *, n_modes: int | None = None,
                                      sigma: float | None = None) -> LargeReduction:
    r"""The report's shifted balanced truncation, scaled: lowest modes, closed-form Gramians, square-root BT.

    Parameters
    ----------
    model : SparseSecondOrderModel
        Sparse ``M``, ``K`` (and ``D``), any output kinds.
    order : int
        States kept (any, ``1 <= order < 2 k``).
    shift : float
        ``a > 0`` (1/s).
    n_modes : int, optional
        Modes computed ``k`` (default ``max(3 order, 40)``, at most ``n - 1``).
    sigma : float, optional
        Shift of the eigensolver (see :func:`lowest_modes`).

    Returns
    -------
    LargeReduction
        ``result.method = "modal_shifted_bt"``; ``result.error_bound`` is the shifted-BT bound
        ``2 Σ_{i>r} σ_i`` of the ``k``-mode model (the modes not computed add to the true error;
        measure it with :func:`shifted_frequency_error`).

    Raises
    ------
    FlexredValueError
        ``shift <= 0``, ``order`` out of range, ``n_modes`` out of range.
    """
    import control

    shift = check_positive_real(shift, "shift")
    model = _check_sparse_model(model)
    k = _default_modes(order, model.n) if n_modes is None else n_modes
    modes = lowest_modes(model, k, sigma=sigma)
    k = modes.n_modes
    order = check_order(order, 2 * k)
    A, B, C, D = modes.first_order()  # state [η; η']
    perm = np.empty(2 * k, dtype=int)  # to interleaved [η_1, η_1', ...]
    perm[0::2] = np.arange(k)
    perm[1::2] = k + np.arange(k)
    Ai, Bi, Ci = A[np.ix_(perm, perm)], B[perm], C[:, perm]
    if modes.diagonal_damping:  # none, Rayleigh, modal damping: closed form
        P, Q = modal_gramians(modes.omega_squared, np.diag(modes.damping), modes.input_matrix, Ci, shift)
    else:
        As = Ai - shift * np.eye(2 * k)
        P = sla.solve_continuous_lyapunov(As, -Bi @ Bi.T)
        Q = sla.solve_continuous_lyapunov(As.T, -Ci.T @ Ci)
    R = _psd_factor(P)
    L = _psd_factor(Q)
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
    reduced = control.ss(A_r, Ti @ Bi, Ci @ T, D, inputs=list(model.inputs), outputs=list(model.outputs),
                         states=[f"xb{i + 1}" for i in range(order)])
    hsv_all = np.zeros(2 * k)
    hsv_all[: hsv.size] = hsv
    result = ReductionResult(reduced=reduced, hankel_singular_values=hsv_all, shift=shift, order=order,
                             error_bound=float(2.0 * hsv[order:].sum()), method="modal_shifted_bt", transform=None)
    return LargeReduction(result=result, modes=modes)


def large_reduction(model, order: int, shift: float, *, method: str = "modal_shifted_bt",
                    n_modes: int | None = None, sigma: float | None = None, **options) -> LargeReduction:
    """Reduce a sparse model through its lowest modes with any method.

    ``method="modal_shifted_bt"`` is :func:`modal_shifted_balanced_truncation`; the second-order
    methods (``"structure_bt"``, ``"structure_bt_free"``, ``"rigid_modal"``, ``"rigid_shifted_bt"``)
    are applied, in their :mod:`flexred.reduction.structure_damped` form, to the ``k``-mode modal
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
    from flexred.reduction.methods import get_method

    from flexred.reduction import structure_damped as sd

    get_method(method)  # unknown names: the registry's error
    second_order = {
        "rigid_modal": sd.damped_rigid_modal_truncation,
        "rigid_shifted_bt": sd.damped_rigid_shifted_balanced_truncation,
        "structure_bt": lambda *a, **o: sd.damped_structure_preserving_second_order(*a, **o).result,
        "structure_bt_free": lambda *a, **o: sd.damped_structure_preserving_second_order(
            *a, keep_rigid=False, dc_correction=False, **o).result,
    }
    if method not in second_order:
        raise FlexredValueError(
            f"method {method!r} has no scalable form; use 'modal_shifted_bt' or one of {sorted(second_order)}"
        )
    model = _check_sparse_model(model)
    k = _default_modes(order, model.n) if n_modes is None else n_modes
    modes = lowest_modes(model, k, sigma=sigma)
    result = second_order[method](modes.second_order_model(), order, shift, **options)
    return LargeReduction(result=result, modes=modes)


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
