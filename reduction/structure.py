r"""Reductions that keep the structure of an undamped flexible model (issue 4).

The report's shifted balanced truncation (:mod:`flexred.reduction.shifted`) returns reduced models
whose poles need not lie in the closed left half plane and which lose the rigid-body
(double) poles at ``s = 0``; python-control's ``balred`` keeps every ``jω``-axis pole and
reduces nothing else. The methods here work on ``M q'' + K q = B u``, ``y = C q`` with
``M`` symmetric positive definite and ``K`` symmetric positive semidefinite, in the
``M``-orthonormal modal coordinates of :mod:`flexred.reduction.structure_modal`, where the rigid part
is split off exactly (``K φ = 0``, exact 2×2 Jordan blocks at 0) and the flexible part is

.. math::

    \eta_f'' + \Omega_f^2 \eta_f = B_f u, \qquad y_f = C_f \eta_f, \qquad
    G(s) = \frac{R_0}{s^2} + \sum_i \frac{R_i}{s^2 + \omega_i^2},\quad R_i = c_i b_i^T .

``rigid_modal`` (:func:`rigid_modal_truncation`)
    rigid part exact; keep the flexible modes with the largest step-response amplitude
    :math:`\max_{jk} |R_{i,jk}| / \omega_i^2`; the truncated modes' DC gain
    :math:`\sum_{\text{truncated}} R_i/\omega_i^2` becomes the feedthrough ``D``. Every
    reduced pole is a pole of the full model (exactly on the axis), the DC gain of the
    flexible part is exact, and the step error is :math:`-\sum_{\text{trunc}} R_i \cos(\omega_i t)/\omega_i^2`.
``rigid_shifted_bt`` (:func:`rigid_shifted_balanced_truncation`)
    rigid part exact; the report's shifted balanced truncation of the flexible part only;
    DC correction. Rigid poles exact, but flexible poles may leave the axis (both ways).
``structure_bt`` / ``structure_bt_free`` (:func:`structure_preserving_reduction`)
    shifted second-order (position–position) balanced truncation with a one-sided
    (Galerkin) projection :math:`M_r = V^T M V`, :math:`K_r = V^T K V`, so :math:`M_r \succ 0`,
    :math:`K_r \succeq 0` and every reduced pole is :math:`\pm j\sqrt{\lambda(K_r, M_r)}`,
    on the axis by construction; ``structure_bt`` keeps the rigid modes exactly and adds the
    DC correction, ``structure_bt_free`` projects the whole model (allowed orders 2, 4, ...
    even below the rigid dimension, rigid modes not guaranteed).

Every function has the registry signature ``(sys, order, shift, **options) ->
ReductionResult``; ``sys`` is a :class:`flexred.models.second_order.SecondOrderModel` (or any object
with ``M, K, B, C``) or a state-space / transfer-function model of an undamped structure
(converted by :func:`flexred.reduction.structure_modal.modal_form_from_statespace`).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import scipy.linalg as sla

from flexred.models.errors import FlexredTypeError, FlexredValueError
from flexred.reduction._validation import check_order, check_positive_real
from flexred.reduction.result import ReductionResult, read_only
from flexred.reduction.structure_damped import (  # issue 9: damped models, velocity/acceleration outputs
    damped_rigid_modal_truncation,
    damped_rigid_shifted_balanced_truncation,
    damped_structure_preserving_second_order,
    needs_damped_form,
)
from flexred.reduction.structure_modal import (
    ModalForm,
    modal_form,
    modal_form_from_statespace,
    modal_statespace,
    second_order_arrays,
)

__all__ = [
    "StructuredReduction",
    "as_modal_form",
    "rigid_modal_truncation",
    "rigid_shifted_balanced_truncation",
    "structure_preserving_reduction",
    "structure_preserving_second_order",
    "structure_bt",
    "structure_bt_free",
]


def as_modal_form(sys) -> ModalForm:
    """Modal form of ``sys`` (second-order model object, StateSpace, TransferFunction or tuple).

    Raises
    ------
    FlexredTypeError
        If ``sys`` is of none of these types.
    FlexredValueError
        If ``sys`` is not an undamped structure (see
        :func:`flexred.reduction.structure_modal.modal_form_from_statespace`).
    """
    import control

    if all(hasattr(sys, name) for name in ("M", "K", "B", "C")):
        return modal_form(*second_order_arrays(sys))
    if isinstance(sys, ReductionResult):
        sys = sys.reduced
    if isinstance(sys, control.TransferFunction):
        sys = control.ss(sys)
    if isinstance(sys, tuple) and len(sys) == 4:
        sys = control.ss(*sys)
    if isinstance(sys, control.StateSpace):
        return modal_form_from_statespace(sys)
    raise FlexredTypeError(
        f"sys: expected a SecondOrderModel, control.StateSpace, control.TransferFunction or (A, B, C, D), "
        f"got {type(sys).__name__}"
    )


def _first_order(form: ModalForm):
    return modal_statespace(form.omega_squared, form.input_matrix, form.output_matrix)


def _shifted_hsv(form: ModalForm, shift: float) -> np.ndarray:
    from flexred.reduction.balanced import hankel_singular_values

    sys = _first_order(form)
    return hankel_singular_values(sys.A, sys.B, sys.C, shift=shift)


def _check_order_split(order, form: ModalForm, even: bool) -> tuple[int, int]:
    """Return ``(order, flexible order)``; the rigid part takes ``2 n_rigid`` states."""
    order = check_order(order, 2 * form.n_modes)
    rigid_order = 2 * form.n_rigid
    if order < rigid_order:
        raise FlexredValueError(
            f"order must be >= {rigid_order} (2 x {form.n_rigid} rigid modes kept exactly), got order={order}"
        )
    flexible_order = order - rigid_order
    if even and flexible_order % 2:
        raise FlexredValueError(
            f"order must be even for a second-order (modal) reduction, got order={order} "
            f"(allowed: {rigid_order}, {rigid_order + 2}, ..., {2 * form.n_modes - 2})"
        )
    return order, flexible_order


def _result(reduced, hsv, shift, order, method, error_bound=None) -> ReductionResult:
    if reduced.nstates != order:  # internal consistency, not user input
        raise RuntimeError(f"{method}: built {reduced.nstates} states instead of {order}")
    return ReductionResult(
        reduced=reduced, hankel_singular_values=hsv, shift=float(shift), order=int(order),
        error_bound=error_bound, method=method, transform=None,
    )


def _block_diag_ss(first, second, feedthrough):
    import control

    A = sla.block_diag(first.A, second.A)
    B = np.vstack([first.B, second.B])
    C = np.hstack([first.C, second.C])
    return control.ss(A, B, C, np.asarray(feedthrough, dtype=float))


# ---------------------------------------------------------------------------------------------
# rigid part exact + modal truncation of the flexible part


def rigid_modal_truncation(sys, order: int, shift: float, *, dc_correction: bool = True,
                           ranking: str = "step") -> ReductionResult:
    r"""Keep the rigid modes exactly and the dominant flexible modes; DC-correct the rest.

    Parameters
    ----------
    sys : SecondOrderModel or control.StateSpace
        Undamped model ``M q'' + K q = B u``, ``y = C q`` (see :func:`as_modal_form`).
    order : int
        Number of states ``2 n_rigid + 2 k`` (even, at least the rigid dimension).
    shift : float
        Shift ``a > 0`` (1/s) used for the recorded Hankel singular values of ``(A - aI, B, C)``
        and, with ``ranking="hsv"``, to rank the modes.
    dc_correction : bool, optional
        Add the truncated modes' DC gain :math:`\sum_{trunc} R_i/\omega_i^2` as feedthrough
        ``D`` (default). Then :math:`G_r(0) = G(0)` for the flexible part and the step error is
        :math:`-\sum_{trunc} R_i\cos(\omega_i t)/\omega_i^2`, half the peak error without it.
    ranking : {"step", "hsv"}
        ``"step"``: by :math:`\max |R_i| / \omega_i^2` (the step amplitude a mode leaves);
        ``"hsv"``: by the mode's Hankel singular value after the shift.

    Returns
    -------
    ReductionResult
        ``method="rigid_modal"``; poles: the kept ones of the full model, exactly on the ``jω``
        axis (double zeros for the rigid modes).

    Raises
    ------
    FlexredValueError
        Odd order, order below ``2 n_rigid``, ``shift <= 0``, unknown ``ranking``.

    Examples
    --------
    >>> import numpy as np, types
    >>> model = types.SimpleNamespace(M=np.eye(3), K=np.diag([0.0, 4.0, 100.0]),
    ...                               B=np.ones((3, 1)), C=np.ones((1, 3)))
    >>> result = rigid_modal_truncation(model, 4, 0.1)
    >>> np.round(np.sort(np.abs(result.reduced.poles())), 6).tolist(), float(result.reduced.D[0, 0])
    ([0.0, 0.0, 2.0, 2.0], 0.01)
    """
    if needs_damped_form(sys):
        return damped_rigid_modal_truncation(sys, order, shift, dc_correction=dc_correction, ranking=ranking)
    shift = check_positive_real(shift, "shift")
    form = as_modal_form(sys)
    order, flexible_order = _check_order_split(order, form, even=True)
    if ranking not in ("step", "hsv"):
        raise FlexredValueError(f"ranking must be 'step' or 'hsv', got ranking={ranking!r}")
    rigid = np.arange(form.n_rigid)
    flexible = np.arange(form.n_rigid, form.n_modes)
    w2 = form.omega_squared[flexible]
    residues = form.residues()[flexible]
    if ranking == "step":
        score = np.abs(residues).reshape(len(flexible), -1).max(axis=1) / w2
    else:
        score = np.array([
            _shifted_hsv(_sub_form(form, [i]), shift)[0] if np.any(form.input_matrix[i]) else 0.0
            for i in flexible
        ])
    kept_flexible = flexible[np.argsort(-score, kind="stable")[: flexible_order // 2]]
    truncated = np.setdiff1d(flexible, kept_flexible)
    kept = np.concatenate([rigid, np.sort(kept_flexible)])
    p, m = form.output_matrix.shape[0], form.input_matrix.shape[1]
    D = np.zeros((p, m))
    if dc_correction and truncated.size:
        D = np.einsum("ipm,i->pm", form.residues()[truncated], 1.0 / form.omega_squared[truncated])
    D = D + form.feedthrough
    reduced = modal_statespace(form.omega_squared[kept], form.input_matrix[kept], form.output_matrix[:, kept], D)
    return _result(reduced, _shifted_hsv(form, shift), shift, order, "rigid_modal")


def _sub_form(form: ModalForm, modes) -> ModalForm:
    modes = np.asarray(modes, dtype=int)
    return ModalForm(
        omega_squared=read_only(form.omega_squared[modes]),
        input_matrix=read_only(form.input_matrix[modes]),
        output_matrix=read_only(form.output_matrix[:, modes]),
        basis=read_only(form.basis[:, modes]),
        n_rigid=int(np.count_nonzero(form.omega_squared[modes] == 0.0)),
        feedthrough=np.zeros_like(form.feedthrough),
    )


# ---------------------------------------------------------------------------------------------
# rigid part exact + the report's shifted BT of the flexible part


def rigid_shifted_balanced_truncation(sys, order: int, shift: float, *, dc_correction: bool = True) -> ReductionResult:
    r"""Keep the rigid modes exactly; shifted balanced truncation of the flexible part only.

    The flexible part :math:`G_f(s) = \sum_i R_i/(s^2+\omega_i^2)` is reduced by the report's
    algorithm (balanced truncation of :math:`G_f(s+a)`, shifted back), and with
    ``dc_correction`` the feedthrough :math:`D = G_f(0) - G_{f,r}(0)` restores its DC gain.
    The rigid poles are exact; the flexible reduced poles are those of shifted BT (they may
    lie off the axis, in either half plane).

    Parameters
    ----------
    sys : SecondOrderModel or control.StateSpace
    order : int
        ``2 n_rigid + k`` states, ``k >= 0`` (any parity).
    shift : float
        ``a > 0`` (1/s).
    dc_correction : bool, optional

    Returns
    -------
    ReductionResult
        ``method="rigid_shifted_bt"``, ``error_bound`` = the shifted-BT bound of the flexible part
        without DC correction (on ``Re s = a``), None with it.

    Raises
    ------
    FlexredValueError
        Order below ``2 n_rigid``, ``shift <= 0``; MinimalityError / StabilityError from the
        balanced truncation of the flexible part; singular reduced flexible ``A`` with
        ``dc_correction``.
    """
    from flexred.reduction.balanced import balanced_truncation_arrays

    if needs_damped_form(sys):
        return damped_rigid_shifted_balanced_truncation(sys, order, shift, dc_correction=dc_correction)
    shift = check_positive_real(shift, "shift")
    form = as_modal_form(sys)
    order, flexible_order = _check_order_split(order, form, even=False)
    rigid_form = _sub_form(form, np.arange(form.n_rigid))
    flexible_form = _sub_form(form, np.arange(form.n_rigid, form.n_modes))
    rigid_ss = _first_order(rigid_form)
    flexible_ss = _first_order(flexible_form)
    p, m = form.output_matrix.shape[0], form.input_matrix.shape[1]
    dc_full = np.einsum("ipm,i->pm", flexible_form.residues(), 1.0 / flexible_form.omega_squared)
    import control

    bound = None
    if flexible_order == 0:
        reduced_flexible = control.ss(np.zeros((0, 0)), np.zeros((0, m)), np.zeros((p, 0)), np.zeros((p, m)))
        dc_reduced = np.zeros((p, m))
    else:
        out = balanced_truncation_arrays(flexible_ss.A, flexible_ss.B, flexible_ss.C, np.zeros((p, m)),
                                         flexible_order, shift=shift)
        reduced_flexible = control.ss(out.A, out.B, out.C, np.zeros((p, m)))
        bound = float(out.error_bound)
        if dc_correction:
            lu = sla.lu_factor(out.A)
            if np.abs(np.diag(lu[0])).min() <= 1e-13 * np.abs(out.A).max():
                raise FlexredValueError(
                    f"order={order}: the reduced flexible part has a pole at 0, no DC correction possible "
                    "(use dc_correction=False)"
                )
            dc_reduced = -out.C @ sla.lu_solve(lu, out.B)
    D = (dc_full - dc_reduced if dc_correction else np.zeros((p, m))) + form.feedthrough
    reduced = _block_diag_ss(rigid_ss, reduced_flexible, D)
    return _result(reduced, _shifted_hsv(form, shift), shift, order, "rigid_shifted_bt",
                   error_bound=None if dc_correction else bound)


# ---------------------------------------------------------------------------------------------
# shifted second-order balanced truncation with a Galerkin projection


@dataclass(frozen=True, eq=False)
class StructuredReduction:
    r"""A structure-preserving reduction: the reduced second-order model and its projection.

    The reduced model is :math:`M_r \xi'' + K_r \xi = B_r u`, :math:`y = C_r \xi + D u` with
    :math:`M_r = W^T M W`, :math:`K_r = W^T K W`, :math:`B_r = W^T B`, :math:`C_r = C W`.

    Attributes
    ----------
    M, K : ndarray, shape (k, k)
        Reduced mass (symmetric positive definite) and stiffness (symmetric positive
        semidefinite; its first ``n_rigid`` rows and columns exactly 0 when the rigid modes are kept).
    B : ndarray, shape (k, m)
    C : ndarray, shape (p, k)
    D : ndarray, shape (p, m)
        DC correction (zero without it).
    projection : ndarray, shape (n, k)
        ``W`` in the coordinates ``q`` of the full model.
    n_rigid : int
        Rigid modes kept exactly (0 for ``keep_rigid=False``).
    result : ReductionResult
        The first-order reduced model (order ``2 k``) and bookkeeping.
    """

    M: np.ndarray
    K: np.ndarray
    B: np.ndarray
    C: np.ndarray
    D: np.ndarray
    projection: np.ndarray
    n_rigid: int
    result: ReductionResult

    def __post_init__(self) -> None:
        for name in ("M", "K", "B", "C", "D", "projection"):
            object.__setattr__(self, name, read_only(getattr(self, name)))


def _psd_sqrt_factor(S: np.ndarray) -> np.ndarray:
    """``R`` with ``R Rᵀ = S`` for a symmetric positive semidefinite ``S`` (negative round-off clipped)."""
    w, U = np.linalg.eigh((S + S.T) / 2)
    return U * np.sqrt(np.clip(w, 0.0, None))


def _position_balanced_basis(form: ModalForm, k: int, shift: float) -> tuple[np.ndarray, np.ndarray]:
    """Orthonormal ``V (n, k)`` from the shifted position Gramians, and the position HSVs."""
    n = form.n_modes
    ss = modal_statespace(form.omega_squared, form.input_matrix, form.output_matrix)
    A = ss.A - shift * np.eye(2 * n)
    P = sla.solve_continuous_lyapunov(A, -ss.B @ ss.B.T)
    Q = sla.solve_continuous_lyapunov(A.T, -ss.C.T @ ss.C)
    positions = np.arange(0, 2 * n, 2)  # state order [η_1, η_1', η_2, η_2', ...]
    R = _psd_sqrt_factor(P[np.ix_(positions, positions)])
    L = _psd_sqrt_factor(Q[np.ix_(positions, positions)])
    _, sigma, Zt = np.linalg.svd(L.T @ R)
    V = R @ Zt[:k].T
    if k and sigma[k - 1] <= 1e-13 * sigma[0]:
        raise FlexredValueError(
            f"order: only {int(np.count_nonzero(sigma > 1e-13 * sigma[0]))} flexible position Hankel singular "
            f"values are nonzero at shift={shift}, {k} modes asked for"
        )
    V, _ = np.linalg.qr(V)
    return V, sigma


def structure_preserving_second_order(sys, order: int, shift: float, *, keep_rigid: bool = True,
                                      dc_correction: bool | None = None, gramians: str = "position"):
    r"""Shifted second-order balanced truncation with a one-sided (Galerkin) projection.

    In modal coordinates (``M = I``), the shifted first-order system
    :math:`(A - aI, B, C)` with :math:`A = [[0, I], [-\Omega^2, 0]]` has Gramians
    :math:`P, Q`; the position Gramians are their position blocks :math:`P_p, Q_p`.
    With :math:`P_p = R R^T`, :math:`Q_p = L L^T` and :math:`L^T R = U \Sigma Z^T`, the
    dominant right balancing directions are :math:`R Z_{:k}`; ``V`` is an orthonormal basis of
    them and the reduced model is the Galerkin projection

    .. math::

        M_r = V^T M V \succ 0, \qquad K_r = V^T K V \succeq 0, \qquad
        B_r = V^T B, \qquad C_r = C V,

    so :math:`\lambda(K_r, M_r) \ge 0` and every pole :math:`\pm j\sqrt{\lambda}` lies on the
    ``jω`` axis. With ``keep_rigid`` the rigid modes are kept exactly (``W = [Φ_r, Φ_f V]``,
    ``V`` from the flexible part only), and with ``dc_correction`` the feedthrough
    :math:`D = C_f \Omega_f^{-2} B_f - C_r' K_r'^{-1} B_r'` (flexible parts) restores the DC
    gain of the flexible part.

    Parameters
    ----------
    sys : SecondOrderModel or control.StateSpace
    order : int
        First-order state count ``2 k`` (even; ``>= 2 n_rigid`` with ``keep_rigid``).
    shift : float
        ``a > 0`` (1/s).
    keep_rigid : bool, optional
        Keep the rigid modes exactly (default True).
    dc_correction : bool or None, optional
        Default: ``keep_rigid``. Not available without ``keep_rigid`` (infinite DC gain).
    gramians : {"position", "velocity", "position-velocity"}, optional
        The second-order Gramian pair; other than ``"position"``, and for damped models or
        velocity / acceleration outputs, the work is done by
        :func:`flexred.reduction.structure_damped.damped_structure_preserving_second_order`.

    Returns
    -------
    StructuredReduction or flexred.reduction.structure_damped.DampedStructuredReduction

    Raises
    ------
    FlexredValueError
        Odd order, order below ``2 n_rigid`` (with ``keep_rigid``), ``shift <= 0``,
        ``dc_correction`` without ``keep_rigid``, or too few nonzero position Hankel singular values.
    """
    if needs_damped_form(sys) or gramians != "position":
        return damped_structure_preserving_second_order(sys, order, shift, keep_rigid=keep_rigid,
                                                        dc_correction=dc_correction, gramians=gramians)
    shift = check_positive_real(shift, "shift")
    if dc_correction is None:
        dc_correction = keep_rigid
    if dc_correction and not keep_rigid:
        raise FlexredValueError("dc_correction=True needs keep_rigid=True (the rigid part has infinite DC gain)")
    form = as_modal_form(sys)
    M, K, B, C = _physical_arrays(sys, form)
    if keep_rigid:
        order, flexible_order = _check_order_split(order, form, even=True)
        rigid = np.arange(form.n_rigid)
        flex_form = _sub_form(form, np.arange(form.n_rigid, form.n_modes))
    else:
        order = check_order(order, 2 * form.n_modes)
        if order % 2:
            raise FlexredValueError(f"order must be even for a second-order reduction, got order={order}")
        flexible_order = order
        rigid = np.arange(0)
        flex_form = form
    k = flexible_order // 2
    V, _ = _position_balanced_basis(flex_form, k, shift) if k else (np.zeros((flex_form.n_modes, 0)), None)
    W = np.hstack([form.basis[:, rigid], flex_form.basis @ V])
    M_r = W.T @ M @ W
    K_r = W.T @ K @ W
    M_r = (M_r + M_r.T) / 2
    K_r = (K_r + K_r.T) / 2
    n_rigid = rigid.size
    if n_rigid:
        # K φ_r = 0 exactly in exact arithmetic; the computed products are O(ε ‖K‖)
        K_r[:n_rigid, :] = 0.0
        K_r[:, :n_rigid] = 0.0
    B_r = W.T @ B
    C_r = C @ W
    p, m = C.shape[0], B.shape[1]
    D = np.zeros((p, m))
    if dc_correction:
        dc_full = np.einsum("ipm,i->pm", flex_form.residues(), 1.0 / flex_form.omega_squared) if flex_form.n_modes else 0.0
        f = slice(n_rigid, None)
        dc_reduced = C_r[:, f] @ np.linalg.solve(K_r[f, f], B_r[f]) if k else 0.0
        D = dc_full - dc_reduced
    D = D + form.feedthrough
    # first-order realization in the reduced modal coordinates (poles exactly on the axis):
    # rigid modes as they are, the flexible block diagonalized by eigh(K_r', M_r') (all >= 0)
    f = slice(n_rigid, None)
    w2_r, Psi = sla.eigh(K_r[f, f], M_r[f, f]) if k else (np.zeros(0), np.zeros((0, 0)))
    if w2_r.size and w2_r.min() < -1e-10 * max(w2_r.max(), 1.0):
        raise RuntimeError(f"structure_bt: reduced stiffness indefinite ({w2_r.min():.3g})")
    w2_r = np.clip(w2_r, 0.0, None)
    reduced = modal_statespace(
        np.concatenate([np.zeros(n_rigid), w2_r]),
        np.vstack([form.input_matrix[rigid], Psi.T @ B_r[f]]),
        np.hstack([form.output_matrix[:, rigid], C_r[:, f] @ Psi]),
        D,
    )
    method = "structure_bt" if keep_rigid else "structure_bt_free"
    result = _result(reduced, _shifted_hsv(form, shift), shift, order, method)
    return StructuredReduction(M=M_r, K=K_r, B=B_r, C=C_r, D=D, projection=W, n_rigid=n_rigid, result=result)


def _physical_arrays(sys, form: ModalForm):
    """``(M, K, B, C)`` in the coordinates ``form.basis`` refers to."""
    if all(hasattr(sys, name) for name in ("M", "K", "B", "C")):
        return second_order_arrays(sys)
    n = form.n_modes
    return np.eye(n), np.diag(form.omega_squared), np.array(form.input_matrix), np.array(form.output_matrix)


def structure_preserving_reduction(sys, order: int, shift: float, *, keep_rigid: bool = True,
                                   dc_correction: bool | None = None, gramians: str = "position") -> ReductionResult:
    """:func:`structure_preserving_second_order`, returning only its ReductionResult.

    Examples
    --------
    >>> import numpy as np, types
    >>> model = types.SimpleNamespace(M=np.eye(3), K=np.diag([0.0, 4.0, 100.0]),
    ...                               B=np.ones((3, 1)), C=np.ones((1, 3)))
    >>> result = structure_preserving_reduction(model, 4, 0.1)
    >>> result.method, bool(np.abs(result.reduced.poles().real).max() == 0.0)
    ('structure_bt', True)
    """
    return structure_preserving_second_order(sys, order, shift, keep_rigid=keep_rigid,
                                             dc_correction=dc_correction, gramians=gramians).result


def structure_bt(sys, order: int, shift: float, **options) -> ReductionResult:
    """Registry entry ``"structure_bt"``: rigid modes exact, Galerkin SO-BT, DC correction."""
    return structure_preserving_reduction(sys, order, shift, keep_rigid=True, **options)


def structure_bt_free(sys, order: int, shift: float, **options) -> ReductionResult:
    """Registry entry ``"structure_bt_free"``: Galerkin SO-BT of the whole model (no rigid guarantee)."""
    return structure_preserving_reduction(sys, order, shift, keep_rigid=False, dc_correction=False, **options)
