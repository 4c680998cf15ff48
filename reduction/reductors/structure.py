r"""Reductions that keep the structure of an undamped flexible model (issue 4).

The report's shifted balanced truncation (:mod:`flexred.reduction.reductors.shifted`) returns reduced models
whose poles need not lie in the closed left half plane and which lose the rigid-body
(double) poles at ``s = 0``; python-control's ``balred`` keeps every ``jω``-axis pole and
reduces nothing else. The methods here work on ``M q'' + K q = B u``, ``y = C q`` with
``M`` symmetric positive definite and ``K`` symmetric positive semidefinite, in the
``M``-orthonormal modal coordinates of :mod:`flexred.reduction.reductors.structure_modal`, where the rigid part
is split off exactly (``K φ = 0``, exact 2×2 Jordan blocks at 0) and the flexible part is

.. math::

    \eta_f'' + \Omega_f^2 \eta_f = B_f u, \qquad y_f = C_f \eta_f, \qquad
    G(s) = \frac{R_0}{s^2} + \sum_i \frac{R_i}{s^2 + \omega_i^2},\quad R_i = c_i b_i^T .

``rigid_modal`` (:func:`rigid_modal_truncation`)
    rigid part exact; keep the flexible modes with the largest step-response amplitude
    :math:`\max_{jk} |R_{i,jk}| / \omega_i^2`; with ``dc_correction=True`` the truncated modes' DC
    gain :math:`\sum_{\text{truncated}} R_i/\omega_i^2` becomes the feedthrough ``D`` (then the DC
    gain of the flexible part is exact and the step error is
    :math:`-\sum_{\text{trunc}} R_i \cos(\omega_i t)/\omega_i^2`). Every reduced pole is a pole of
    the full model (exactly on the axis).
``rigid_shifted_bt`` (:func:`rigid_shifted_balanced_truncation`)
    rigid part exact; the report's shifted balanced truncation of the flexible part only;
    DC correction on request. Rigid poles exact, but flexible poles may leave the axis (both ways).
``structure_bt`` / ``structure_bt_free`` (:func:`structure_preserving_reduction`)
    shifted second-order (position–position) balanced truncation with a one-sided
    (Galerkin) projection in the canonical modal coordinates, :math:`M_r = V^T V`,
    :math:`K_r = V^T \Omega^2 V`, so :math:`M_r \succ 0`, :math:`K_r \succeq 0` and every reduced
    pole is :math:`\pm j\sqrt{\lambda(K_r, M_r)}`, on the axis by construction; ``structure_bt``
    keeps the rigid modes exactly (DC correction on request), ``structure_bt_free`` projects the
    whole model (allowed orders 2, 4, ... even below the rigid dimension, rigid modes not guaranteed).

Every function has the registry signature ``(sys, order, shift, **options) ->
ReductionResult``; ``sys`` is a :class:`flexred.models.second_order.SecondOrderModel` (or any object
with ``M, K, B, C``) or a state-space / transfer-function model of an undamped structure
(converted by :func:`flexred.reduction.reductors.structure_modal.modal_form_from_statespace`). Both go
through the canonical modal form (:func:`flexred.reduction.reductors.structure_modal.canonical_modal_form`, a
function of the transfer function only), so a second-order model and its ``to_statespace()`` give
the same reduced model.

Common to every method here:

* ``dc_correction`` is False by default: the correction adds a feedthrough ``D != 0`` to a strictly
  proper plant, and an LQG loop designed on such a model was unstable on the full plant;
* the reduced model keeps the full model's input and output names; its states are
  ``q_r[i]``, ``v_r[i]`` (amplitude and rate of reduced mode ``i``: rigid modes first, then by
  ascending frequency) and, for ``rigid_shifted_bt``, ``xb[j]`` (balanced states of the flexible part);
* ``result.projection`` (:class:`flexred.reduction.result.Projection`) holds ``V``, ``W`` in the full
  model's states (``x = [q; q']`` of a second-order model, a state-space input's own states).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import scipy.linalg as sla

from flexred.errors import FlexredTypeError, FlexredValueError
from flexred.reduction._validation import check_order, check_positive_real, transfer_function_to_statespace
from flexred.reduction.algorithms.gramians import dense_gramians, psd_square_root
from flexred.reduction.algorithms.projection import project_second_order
from flexred.reduction.result import Projection, ReductionResult, read_only
from flexred.reduction.reductors.structure_damped import (  # issue 9: damped models, velocity/acceleration outputs
    damped_rigid_modal_truncation,
    damped_rigid_shifted_balanced_truncation,
    damped_structure_preserving_second_order,
    needs_damped_form,
)
from flexred.reduction.reductors.structure_modal import (
    ModalForm,
    canonical_modal_form,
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


def _as_statespace(sys):
    """``sys`` as a control.StateSpace, or None if it is a second-order model object."""
    import control

    if all(hasattr(sys, name) for name in ("M", "K", "B", "C")):
        return None
    if isinstance(sys, ReductionResult):
        sys = sys.reduced
    if isinstance(sys, control.TransferFunction):
        return transfer_function_to_statespace(sys, "sys")
    if isinstance(sys, tuple) and len(sys) == 4:
        return control.ss(*sys)
    if isinstance(sys, control.StateSpace):
        return sys
    raise FlexredTypeError(
        f"sys: expected a SecondOrderModel, control.StateSpace, control.TransferFunction or (A, B, C, D), "
        f"got {type(sys).__name__}"
    )


def as_modal_form(sys) -> ModalForm:
    """Canonical modal form of ``sys`` (second-order model object, StateSpace, TransferFunction or tuple).

    A function of the transfer function only
    (:func:`flexred.reduction.reductors.structure_modal.canonical_modal_form`), so that a second-order model and
    its ``to_statespace()`` have the same form (up to rounding).

    Raises
    ------
    FlexredTypeError
        If ``sys`` is of none of these types.
    FlexredValueError
        If ``sys`` is not an undamped structure (see
        :func:`flexred.reduction.reductors.structure_modal.modal_form_from_statespace`), or an improper
        transfer function.
    """
    return _prepare(sys).form


@dataclass(frozen=True, eq=False)
class _Prepared:
    """The canonical modal form of a full model and how its states map to the modal states."""

    form: ModalForm
    Sigma: np.ndarray | None  # (n_x, 2k): x ≈ Sigma ξ (ξ: modal state [η_1, η_1', ...])
    Pi: np.ndarray | None  # (2k, n_x): ξ = Pi x
    full_states: tuple[str, ...]
    labels: dict
    second_order: object | None  # the (M, K, B, C) model, if given as one

    @property
    def n_states(self) -> int:
        """State count of the full model as given (``2 n_q``, or the state-space order)."""
        return len(self.full_states)


def _signal_labels(sys, ss) -> dict:
    inputs = getattr(sys, "inputs", None) if ss is None else getattr(ss, "input_labels", None)
    outputs = getattr(sys, "outputs", None) if ss is None else getattr(ss, "output_labels", None)
    if inputs is None or outputs is None:
        return {}
    return {"inputs": [str(x) for x in inputs], "outputs": [str(x) for x in outputs]}


def _prepare(sys, modal_scaling: str = "balanced") -> _Prepared:
    if modal_scaling not in ("balanced", "mass"):
        raise FlexredValueError(f"modal_scaling must be 'balanced' or 'mass', got modal_scaling={modal_scaling!r}")
    ss = _as_statespace(sys)
    if ss is None:
        M, K, B, C = second_order_arrays(sys)
        form = modal_form(M, K, B, C)
        if modal_scaling == "balanced":
            form = canonical_modal_form(form)
        n_q, k = M.shape[0], form.n_modes
        Sigma = np.zeros((2 * n_q, 2 * k))
        Pi = np.zeros((2 * k, 2 * n_q))
        ML = M @ form.left_basis
        Sigma[:n_q, 0::2] = form.basis
        Sigma[n_q:, 1::2] = form.basis
        Pi[0::2, :n_q] = ML.T
        Pi[1::2, n_q:] = ML.T
        coordinates = getattr(sys, "coordinates", None) or [f"q[{i}]" for i in range(n_q)]
        states = tuple(coordinates) + tuple(f"d{name}/dt" for name in coordinates)
        return _Prepared(form, Sigma, Pi, states, _signal_labels(sys, None), sys)
    if modal_scaling != "balanced":
        raise FlexredValueError(
            "modal_scaling='mass' needs a second-order model with M, K, B, C (a state-space model has no mass "
            f"matrix), got {type(sys).__name__}"
        )
    form = modal_form_from_statespace(ss)
    Sigma, Pi = _statespace_maps(ss, form)
    return _Prepared(form, Sigma, Pi, tuple(str(x) for x in ss.state_labels), _signal_labels(sys, ss), None)


def _statespace_maps(ss, form: ModalForm):
    """``Sigma``, ``Pi`` with ``Pi A = A_m Pi``, ``Pi B = B_m``, ``A Sigma = Sigma A_m``, ``C Sigma = C_m``,
    ``Pi Sigma = I`` between the states of ``ss`` and the modal states ``ξ``; (None, None) if no such
    maps exist (a realization whose modal coordinates are not a function of its state).

    From resolvents at points ``s_j`` near every pole (two per frequency): ``Pi (s_j - A)⁻¹ B =
    (s_j - A_m)⁻¹ B_m`` and ``C (s_j - A)⁻¹ Sigma = C_m (s_j - A_m)⁻¹`` (real and imaginary parts,
    least squares); each point excites its own mode, so the systems are as well conditioned as the
    modes are separated (cross Gramians were not: their inverse amplified round-off by ~1e9 on
    Example 1-like spectra). The residuals of all five relations are checked.
    """
    A, B, C = (np.asarray(x, dtype=float) for x in (ss.A, ss.B, ss.C))
    modal = _first_order(form)
    Am, Bm, Cm = (np.asarray(x, dtype=float) for x in (modal.A, modal.B, modal.C))
    n, k2 = A.shape[0], Am.shape[0]
    if k2 == 0:
        return np.zeros((n, 0)), np.zeros((0, n))
    omegas = np.unique(np.sqrt(np.asarray(form.omega_squared)))
    top = max(1.0, float(omegas.max(initial=0.0)))
    points = []
    for w in omegas:
        d = 0.05 * max(w, 0.05 * top)
        points += [1j * w + d, 1j * w + 2 * d]
    right, right_m, left, left_m = [], [], [], []
    I_n, I_k = np.eye(n), np.eye(k2)
    for z in points:
        R = np.linalg.solve(z * I_n - A, np.hstack([B, I_n]))
        Rm = np.linalg.solve(z * I_k - Am, np.hstack([Bm, I_k]))
        m = B.shape[1]
        right += [R[:, :m].real, R[:, :m].imag]
        right_m += [Rm[:, :m].real, Rm[:, :m].imag]
        left += [(C @ R[:, m:]).real, (C @ R[:, m:]).imag]
        left_m += [(Cm @ Rm[:, m:]).real, (Cm @ Rm[:, m:]).imag]
    K, Km = np.hstack(right), np.hstack(right_m)
    L, Lm = np.vstack(left), np.vstack(left_m)
    Pi = np.linalg.lstsq(K.T, Km.T, rcond=None)[0].T
    Sigma = np.linalg.lstsq(L, Lm, rcond=None)[0]
    size = max(np.abs(Sigma).max(), 1.0) * max(np.abs(Pi).max(), 1.0)
    scale = max(np.abs(A).max(), np.abs(Am).max(), 1.0) * size
    tol = 1e-9
    ok = (
        np.abs(Pi @ Sigma - I_k).max() <= tol * size
        and np.abs(A @ Sigma - Sigma @ Am).max() <= tol * scale
        and np.abs(Pi @ A - Am @ Pi).max() <= tol * scale
        and np.abs(Pi @ B - Bm).max() <= tol * max(np.abs(Bm).max(), np.abs(B).max()) * size
        and np.abs(C @ Sigma - Cm).max() <= tol * max(np.abs(Cm).max(), np.abs(C).max()) * size
    )
    return (Sigma, Pi) if ok else (None, None)


def _first_order(form: ModalForm):
    return modal_statespace(form.omega_squared, form.input_matrix, form.output_matrix)


def _shifted_hsv(form: ModalForm, shift: float) -> np.ndarray:
    from flexred.reduction.reductors.balanced import hankel_singular_values

    sys = _first_order(form)
    return hankel_singular_values(sys.A, sys.B, sys.C, shift=shift)


def _allowed(orders) -> str:
    orders = list(orders)
    if not orders:
        return "none"
    if len(orders) <= 6:
        return ", ".join(str(o) for o in orders)
    return f"{orders[0]}, {orders[1]}, ..., {orders[-1]}"


def _check_order_range(order, form: ModalForm, n_states: int, allowed) -> int:
    """``order`` in ``1 .. n_states - 1`` (the model as given) and at most the minimal order ``2 n_modes``."""
    order = check_order(order, n_states)
    minimal = 2 * form.n_modes
    if order > minimal:
        raise FlexredValueError(
            f"order={order} exceeds the minimal order {minimal} of the model: only {form.n_modes} of its modes "
            f"have an input-output effect (allowed: {_allowed(allowed)})"
        )
    return order


def _check_order_split(order, form: ModalForm, even: bool, n_states: int) -> tuple[int, int]:
    """Return ``(order, flexible order)``; the rigid part takes ``2 n_rigid`` states.

    Orders up to the minimal order ``2 n_modes`` of the canonical form are allowed, as long as they
    are below the state count ``n_states`` of the model as given (the minimal order itself when the
    given realization has states without input-output effect: the reduced model is then exact).
    """
    rigid_order = 2 * form.n_rigid
    top = min(2 * form.n_modes, n_states - 1)
    allowed = [o for o in range(rigid_order, top + 1, 2 if even else 1) if o >= 1]
    order = _check_order_range(order, form, n_states, allowed)
    if order < rigid_order:
        raise FlexredValueError(
            f"order must be >= {rigid_order} (2 x {form.n_rigid} rigid modes kept exactly), got order={order} "
            f"(allowed: {_allowed(allowed)})"
        )
    flexible_order = order - rigid_order
    if even and flexible_order % 2:
        raise FlexredValueError(
            f"order must be even for a second-order (modal) reduction, got order={order} (allowed: {_allowed(allowed)})"
        )
    return order, flexible_order


def _check_even_order(order, form: ModalForm, n_states: int) -> int:
    allowed = list(range(2, min(2 * form.n_modes, n_states - 1) + 1, 2))
    order = _check_order_range(order, form, n_states, allowed)
    if order % 2:
        raise FlexredValueError(
            f"order must be even for a second-order reduction, got order={order} (allowed: {_allowed(allowed)})"
        )
    return order


def _check_flag(value, name: str) -> bool:
    if not isinstance(value, (bool, np.bool_)):
        raise FlexredTypeError(f"{name} must be True or False, got {type(value).__name__} {value!r}")
    return bool(value)


def _mode_states(k: int) -> list[str]:
    names = []
    for i in range(k):
        names += [f"q_r[{i}]", f"v_r[{i}]"]
    return names


def _mode_projection(trial: np.ndarray, test: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """First-order ``(V_m, W_m)`` in the modal state ``ξ`` from position maps ``η ≈ trial ζ``, ``ζ = testᵀ η``."""
    k, r = trial.shape
    V = np.zeros((2 * k, 2 * r))
    W = np.zeros((2 * k, 2 * r))
    V[0::2, 0::2] = trial
    V[1::2, 1::2] = trial
    W[0::2, 0::2] = test
    W[1::2, 1::2] = test
    return V, W


def _result(
    prepared: _Prepared, reduced_arrays, states, V_m, W_m, hsv, shift, order, method, error_bound=None
) -> ReductionResult:
    import control

    # the states without input-output effect (dropped by the canonical form) have Hankel singular
    # value 0: pad, so that there is one value per state of the model as given
    hsv = np.concatenate([np.asarray(hsv, dtype=float), np.zeros(max(prepared.n_states - np.size(hsv), 0))])

    A, B, C, D = reduced_arrays
    reduced = control.ss(A, B, C, np.asarray(D, dtype=float), states=list(states), **prepared.labels)
    if reduced.nstates != order:  # internal consistency, not user input
        raise RuntimeError(f"{method}: built {reduced.nstates} states instead of {order}")
    projection = None
    if prepared.Sigma is not None:
        projection = Projection(
            V=prepared.Sigma @ V_m,
            W=prepared.Pi.T @ W_m,
            full_states=prepared.full_states,
            reduced_states=tuple(states),
        )
    return ReductionResult(
        reduced=reduced,
        hankel_singular_values=hsv,
        shift=float(shift),
        order=int(order),
        error_bound=error_bound,
        method=method,
        transform=None,
        projection=projection,
    )


def _modal_arrays(omega_squared, input_matrix, output_matrix, feedthrough):
    ss = modal_statespace(omega_squared, input_matrix, output_matrix, feedthrough)
    return ss.A, ss.B, ss.C, ss.D


# ---------------------------------------------------------------------------------------------
# rigid part exact + modal truncation of the flexible part


def rigid_modal_truncation(
    sys, order: int, shift: float, *, dc_correction: bool = False, ranking: str = "step"
) -> ReductionResult:
    r"""Keep the rigid modes exactly and the dominant flexible modes; optionally DC-correct the rest.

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
        ``D``. Then :math:`G_r(0) = G(0)` for the flexible part and the step error is
        :math:`-\sum_{trunc} R_i\cos(\omega_i t)/\omega_i^2`, half the peak error without it,
        but a strictly proper plant gets a feedthrough ``D != 0`` (a controller designed on such a
        model may destabilize the real plant). Default False.
    ranking : {"step", "hsv"}
        ``"step"``: by :math:`\max |R_i| / \omega_i^2` (the step amplitude a mode leaves);
        ``"hsv"``: by the mode's Hankel singular value after the shift.

    Returns
    -------
    ReductionResult
        ``method="rigid_modal"``; poles: the kept ones of the full model, exactly on the ``jω``
        axis (double zeros for the rigid modes). State ``x_r = [q_r[0], v_r[0], q_r[1], ...]``:
        ``q_r[i]`` is the amplitude of the ``i``-th kept mode of the canonical modal form
        (:func:`as_modal_form`; rigid modes first, then ascending frequency), ``v_r[i]`` its rate.

    Raises
    ------
    FlexredValueError
        Odd order, order below ``2 n_rigid``, ``shift <= 0``, unknown ``ranking``.

    Examples
    --------
    >>> import numpy as np, types
    >>> model = types.SimpleNamespace(M=np.eye(3), K=np.diag([0.0, 4.0, 100.0]),
    ...                               B=np.ones((3, 1)), C=np.ones((1, 3)))
    >>> result = rigid_modal_truncation(model, 4, 0.1, dc_correction=True)
    >>> np.round(np.sort(np.abs(result.reduced.poles())), 6).tolist(), float(result.reduced.D[0, 0])
    ([0.0, 0.0, 2.0, 2.0], 0.01)
    """
    if needs_damped_form(sys):
        return damped_rigid_modal_truncation(sys, order, shift, dc_correction=dc_correction, ranking=ranking)
    shift = check_positive_real(shift, "shift")
    dc_correction = _check_flag(dc_correction, "dc_correction")
    prepared = _prepare(sys)
    form = prepared.form
    order, flexible_order = _check_order_split(order, form, even=True, n_states=prepared.n_states)
    if ranking not in ("step", "hsv"):
        raise FlexredValueError(f"ranking must be 'step' or 'hsv', got ranking={ranking!r}")
    rigid = np.arange(form.n_rigid)
    flexible = np.arange(form.n_rigid, form.n_modes)
    w2 = form.omega_squared[flexible]
    residues = form.residues()[flexible]
    if ranking == "step":
        score = np.abs(residues).reshape(len(flexible), -1).max(axis=1) / w2
    else:
        score = np.array(
            [_shifted_hsv(sub_form(form, [i]), shift)[0] if np.any(form.input_matrix[i]) else 0.0 for i in flexible]
        )
    kept_flexible = flexible[np.argsort(-score, kind="stable")[: flexible_order // 2]]
    truncated = np.setdiff1d(flexible, kept_flexible)
    kept = np.concatenate([rigid, np.sort(kept_flexible)])
    p, m = form.output_matrix.shape[0], form.input_matrix.shape[1]
    D = np.zeros((p, m))
    if dc_correction and truncated.size:
        D = np.einsum("ipm,i->pm", form.residues()[truncated], 1.0 / form.omega_squared[truncated])
    D = D + form.feedthrough
    arrays = _modal_arrays(form.omega_squared[kept], form.input_matrix[kept], form.output_matrix[:, kept], D)
    selection = np.eye(form.n_modes)[:, kept]
    V_m, W_m = _mode_projection(selection, selection)
    return _result(
        prepared, arrays, _mode_states(kept.size), V_m, W_m, _shifted_hsv(form, shift), shift, order, "rigid_modal"
    )


def sub_form(form: ModalForm, modes) -> ModalForm:
    """The modal form restricted to the modes with indices ``modes``."""
    modes = np.asarray(modes, dtype=int)
    return ModalForm(
        omega_squared=read_only(form.omega_squared[modes]),
        input_matrix=read_only(form.input_matrix[modes]),
        output_matrix=read_only(form.output_matrix[:, modes]),
        basis=read_only(form.basis[:, modes]),
        n_rigid=int(np.count_nonzero(form.omega_squared[modes] == 0.0)),
        feedthrough=np.zeros_like(form.feedthrough),
        left_basis=read_only(form.left_basis[:, modes]),
    )


# ---------------------------------------------------------------------------------------------
# rigid part exact + the report's shifted BT of the flexible part


def rigid_shifted_balanced_truncation(sys, order: int, shift: float, *, dc_correction: bool = False) -> ReductionResult:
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
        Default False (a strictly proper plant stays strictly proper; see
        :func:`rigid_modal_truncation`).

    Returns
    -------
    ReductionResult
        ``method="rigid_shifted_bt"``, ``error_bound`` = the shifted-BT bound of the flexible part
        without DC correction (on ``Re s = a``), None with it. State
        ``x_r = [q_r[0], v_r[0], ..., xb[0], xb[1], ...]``: the rigid modes of the canonical modal
        form (:func:`as_modal_form`) and their rates, then the balanced states of the shifted flexible part.

    Raises
    ------
    FlexredValueError
        Order below ``2 n_rigid``, ``shift <= 0``; MinimalityError / StabilityError from the
        balanced truncation of the flexible part; singular reduced flexible ``A`` with
        ``dc_correction``.
    """
    from flexred.reduction.reductors.balanced import balanced_truncation_arrays

    if needs_damped_form(sys):
        return damped_rigid_shifted_balanced_truncation(sys, order, shift, dc_correction=dc_correction)
    shift = check_positive_real(shift, "shift")
    dc_correction = _check_flag(dc_correction, "dc_correction")
    prepared = _prepare(sys)
    form = prepared.form
    order, flexible_order = _check_order_split(order, form, even=False, n_states=prepared.n_states)
    rigid_form = sub_form(form, np.arange(form.n_rigid))
    flexible_form = sub_form(form, np.arange(form.n_rigid, form.n_modes))
    rigid_ss = _first_order(rigid_form)
    flexible_ss = _first_order(flexible_form)
    p, m = form.output_matrix.shape[0], form.input_matrix.shape[1]
    n_rigid_states, n_flexible_states = 2 * form.n_rigid, 2 * flexible_form.n_modes
    dc_full = np.einsum("ipm,i->pm", flexible_form.residues(), 1.0 / flexible_form.omega_squared)
    bound = None
    dc_reduced = np.zeros((p, m))
    if flexible_order == 0:
        A_f, B_f, C_f = np.zeros((0, 0)), np.zeros((0, m)), np.zeros((p, 0))
        T_r, T_inv_r = np.zeros((n_flexible_states, 0)), np.zeros((n_flexible_states, 0))
    elif flexible_order == n_flexible_states:  # the minimal order: nothing to truncate (exact)
        A_f, B_f, C_f = (np.asarray(x, dtype=float) for x in (flexible_ss.A, flexible_ss.B, flexible_ss.C))
        T_r = T_inv_r = np.eye(n_flexible_states)
        bound = 0.0
        if dc_correction:
            dc_reduced = dc_full
    else:
        out = balanced_truncation_arrays(
            flexible_ss.A, flexible_ss.B, flexible_ss.C, np.zeros((p, m)), flexible_order, shift=shift
        )
        A_f, B_f, C_f = out.A, out.B, out.C
        T_r, T_inv_r = out.V, out.W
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
    arrays = (sla.block_diag(rigid_ss.A, A_f), np.vstack([rigid_ss.B, B_f]), np.hstack([rigid_ss.C, C_f]), D)
    V_m = sla.block_diag(np.eye(n_rigid_states), T_r)
    W_m = sla.block_diag(np.eye(n_rigid_states), T_inv_r)
    if flexible_order and flexible_order == n_flexible_states:  # exact: the flexible states are modal too
        states = _mode_states(form.n_modes)
    else:
        states = _mode_states(form.n_rigid) + [f"xb[{i}]" for i in range(flexible_order)]
    return _result(
        prepared,
        arrays,
        states,
        V_m,
        W_m,
        _shifted_hsv(form, shift),
        shift,
        order,
        "rigid_shifted_bt",
        error_bound=None if dc_correction else bound,
    )


# ---------------------------------------------------------------------------------------------
# shifted second-order balanced truncation with a Galerkin projection


@dataclass(frozen=True, eq=False)
class StructuredReduction:
    r"""A structure-preserving reduction: the reduced second-order model and its projection.

    The reduced model is :math:`M_r \xi'' + K_r \xi = B_r u`, :math:`y = C_r \xi + D u` with
    :math:`M_r = W^T M V`, :math:`K_r = W^T K V`, :math:`B_r = W^T B`, :math:`C_r = C V`
    (:math:`q \approx V \xi`; ``V``, ``W`` span the same subspace in the full model's modal
    coordinates, where the projection is a one-sided Galerkin one).

    Attributes
    ----------
    M, K : ndarray, shape (k, k)
        Reduced mass (symmetric positive definite) and stiffness (symmetric positive
        semidefinite; its first ``n_rigid`` rows and columns exactly 0 when the rigid modes are kept).
    B : ndarray, shape (k, m)
    C : ndarray, shape (p, k)
    D : ndarray, shape (p, m)
        DC correction (zero without it).
    V, W : ndarray, shape (n_q, k)
        Trial and test bases in the coordinates ``q`` of the full model (a second-order model) or
        in its canonical modal coordinates (a state-space input, which has no ``q``).
    n_rigid : int
        Rigid modes kept exactly (0 for ``keep_rigid=False``).
    result : ReductionResult
        The first-order reduced model (order ``2 k``, in its own modal coordinates) and bookkeeping.
    """

    M: np.ndarray
    K: np.ndarray
    B: np.ndarray
    C: np.ndarray
    D: np.ndarray
    V: np.ndarray
    W: np.ndarray
    n_rigid: int
    result: ReductionResult

    def __post_init__(self) -> None:
        for name in ("M", "K", "B", "C", "D", "V", "W"):
            object.__setattr__(self, name, read_only(getattr(self, name)))


def position_balanced_basis(form: ModalForm, k: int, shift: float) -> tuple[np.ndarray, np.ndarray]:
    """Orthonormal ``V (n, k)`` from the shifted position Gramians, and the position HSVs."""
    n = form.n_modes
    ss = modal_statespace(form.omega_squared, form.input_matrix, form.output_matrix)
    P, Q = dense_gramians(ss.A - shift * np.eye(2 * n), ss.B, ss.C)
    positions = np.arange(0, 2 * n, 2)  # state order [η_1, η_1', η_2, η_2', ...]
    R = psd_square_root(P[np.ix_(positions, positions)])
    L = psd_square_root(Q[np.ix_(positions, positions)])
    _, sigma, Zt = np.linalg.svd(L.T @ R)
    V = R @ Zt[:k].T
    if k and sigma[k - 1] <= 1e-13 * sigma[0]:
        raise FlexredValueError(
            f"order: only {int(np.count_nonzero(sigma > 1e-13 * sigma[0]))} flexible position Hankel singular "
            f"values are nonzero at shift={shift}, {k} modes asked for"
        )
    V, _ = np.linalg.qr(V)
    return V, sigma


def _canonical_signs(outputs: np.ndarray, inputs: np.ndarray) -> np.ndarray:
    """``±1`` per mode making the first significant entry of each output column (else input row) positive."""
    signs = np.ones(outputs.shape[1])
    for i in range(outputs.shape[1]):
        vector = outputs[:, i] if np.any(outputs[:, i]) else inputs[i]
        magnitude = np.abs(vector)
        if magnitude.max(initial=0.0) > 0:
            first = int(np.flatnonzero(magnitude > 1e-6 * magnitude.max())[0])
            signs[i] = -1.0 if vector[first] < 0 else 1.0
    return signs


def structure_preserving_second_order(
    sys,
    order: int,
    shift: float,
    *,
    keep_rigid: bool = True,
    dc_correction: bool = False,
    modal_scaling: str = "balanced",
    gramians: str = "position",
) -> StructuredReduction:
    r"""Shifted second-order balanced truncation with a one-sided (Galerkin) projection.

    In the canonical modal coordinates of :func:`as_modal_form` (``M = I``, a function of the
    transfer function only), the shifted first-order system
    :math:`(A - aI, B, C)` with :math:`A = [[0, I], [-\Omega^2, 0]]` has Gramians
    :math:`P, Q`; the position Gramians are their position blocks :math:`P_p, Q_p`.
    With :math:`P_p = R R^T`, :math:`Q_p = L L^T` and :math:`L^T R = U \Sigma Z^T`, the
    dominant right balancing directions are :math:`R Z_{:k}`; ``V`` is an orthonormal basis of
    them and the reduced model is the Galerkin projection

    .. math::

        M_r = V^T V = I, \qquad K_r = V^T \Omega^2 V \succeq 0, \qquad
        B_r = V^T B_m, \qquad C_r = C_m V,

    so :math:`\lambda(K_r, M_r) \ge 0` and every pole :math:`\pm j\sqrt{\lambda}` lies on the
    ``jω`` axis. With ``keep_rigid`` the rigid modes are kept exactly (``V = [I_r, V_f]``,
    ``V_f`` from the flexible part only), and with ``dc_correction`` the feedthrough
    :math:`D = C_f \Omega_f^{-2} B_f - C_r' K_r'^{-1} B_r'` (flexible parts) restores the DC
    gain of the flexible part. For a second-order model the modal coordinates are ``M``-orthonormal
    modes rescaled per mode (input and output vectors of equal norm), so in its coordinates ``q``
    the projection is a Petrov–Galerkin one, ``Wᵀ(M q'' + K q - B u) = 0``, ``q = V ξ``, with
    ``Wᵀ M V = I``.

    The reduced first-order model is given in its own modal coordinates: state
    ``[q_r[0], v_r[0], q_r[1], v_r[1], ...]``, ``q_r[i]`` the amplitude of the ``i``-th reduced mode
    (rigid modes first, as in the full model, then the eigenvectors of ``K_r`` by ascending
    frequency, signs canonical), ``v_r[i]`` its rate.

    Parameters
    ----------
    sys : SecondOrderModel or control.StateSpace
    order : int
        First-order state count ``2 k`` (even; ``>= 2 n_rigid`` with ``keep_rigid``).
    shift : float
        ``a > 0`` (1/s).
    keep_rigid : bool, optional
        Keep the rigid modes exactly (default True).
    dc_correction : bool, optional
        Add the feedthrough above (default False: it makes a strictly proper plant biproper, and an
        LQG controller designed on such a model was unstable on the full plant). Needs ``keep_rigid``
        (infinite DC gain otherwise).
    gramians : {"position", "velocity", "position-velocity"}, optional
        The second-order Gramian pair; other than ``"position"``, and for damped models or
        velocity / acceleration outputs, the work is done by
        :func:`flexred.reduction.reductors.structure_damped.damped_structure_preserving_second_order`.
    modal_scaling : {"balanced", "mass"}, optional
        The modal coordinates the one-sided projection is done in. ``"balanced"`` (default): the
        canonical form (each mode's input and output vectors of equal norm), a function of the
        transfer function only, so that a second-order model and its ``to_statespace()`` give the
        same reduced model. ``"mass"``: the ``M``-orthonormal modes of a second-order model (a
        Galerkin projection in its own coordinates, ``M_r = VᵀMV``, the energy inner product; what the
        damped code does); it depends on ``M`` beyond the transfer function and is refused for
        state-space input.

    Returns
    -------
    StructuredReduction or flexred.reduction.reductors.structure_damped.DampedStructuredReduction

    Raises
    ------
    FlexredValueError
        Odd order, order below ``2 n_rigid`` (with ``keep_rigid``), ``shift <= 0``,
        ``dc_correction`` without ``keep_rigid``, or too few nonzero position Hankel singular values.
    """
    if needs_damped_form(sys) or gramians != "position":
        return damped_structure_preserving_second_order(
            sys, order, shift, keep_rigid=keep_rigid, dc_correction=dc_correction, gramians=gramians
        )
    shift = check_positive_real(shift, "shift")
    keep_rigid = _check_flag(keep_rigid, "keep_rigid")
    dc_correction = _check_flag(dc_correction, "dc_correction")
    if dc_correction and not keep_rigid:
        raise FlexredValueError("dc_correction=True needs keep_rigid=True (the rigid part has infinite DC gain)")
    prepared = _prepare(sys, modal_scaling)
    form = prepared.form
    if keep_rigid:
        order, flexible_order = _check_order_split(order, form, even=True, n_states=prepared.n_states)
        n_rigid = form.n_rigid
    else:
        order = _check_even_order(order, form, prepared.n_states)
        flexible_order, n_rigid = order, 0
    flexible = np.arange(n_rigid, form.n_modes)
    flex_form = sub_form(form, flexible)
    k = flexible_order // 2
    V_f, _ = position_balanced_basis(flex_form, k, shift) if k else (np.zeros((flex_form.n_modes, 0)), None)
    n = form.n_modes
    V = np.zeros((n, n_rigid + k))  # in the canonical modal coordinates
    V[:n_rigid, :n_rigid] = np.eye(n_rigid)
    V[n_rigid:, n_rigid:] = V_f
    w2 = np.asarray(form.omega_squared)
    red = project_second_order(V, identity_mass=True, K=w2, B=form.input_matrix, C=form.output_matrix)
    M_r, K_r, B_r, C_r = red.M, red.K, red.B, red.C
    p, m = C_r.shape[0], B_r.shape[1]
    f = slice(n_rigid, None)
    D = np.zeros((p, m))
    if dc_correction:
        dc_full = (
            np.einsum("ipm,i->pm", flex_form.residues(), 1.0 / flex_form.omega_squared) if flex_form.n_modes else 0.0
        )
        dc_reduced = C_r[:, f] @ np.linalg.solve(K_r[f, f], B_r[f]) if k else 0.0
        D = dc_full - dc_reduced
    D = D + form.feedthrough
    # first-order realization in the reduced modal coordinates (poles exactly on the axis):
    # rigid modes as they are, the flexible block diagonalized by eigh(K_r', M_r') (all >= 0)
    w2_r, Psi = sla.eigh(K_r[f, f], M_r[f, f]) if k else (np.zeros(0), np.zeros((0, 0)))
    if w2_r.size and w2_r.min() < -1e-10 * max(w2_r.max(), 1.0):
        raise RuntimeError(f"structure_bt: reduced stiffness indefinite ({w2_r.min():.3g})")
    w2_r = np.clip(w2_r, 0.0, None)
    if k:
        Psi = Psi * _canonical_signs(C_r[:, f] @ Psi, Psi.T @ B_r[f])
    modes = sla.block_diag(np.eye(n_rigid), Psi)  # ξ = modes ζ (reduced modal amplitudes ζ)
    arrays = _modal_arrays(np.concatenate([np.zeros(n_rigid), w2_r]), modes.T @ B_r, C_r @ modes, D)
    trial = V @ modes  # η ≈ trial ζ
    test = trial @ np.linalg.inv(modes.T @ M_r @ modes) if k else trial  # ζ = testᵀ η (M = I in η)
    V_m, W_m = _mode_projection(trial, test)
    method = "structure_bt" if keep_rigid else "structure_bt_free"
    result = _result(
        prepared, arrays, _mode_states(n_rigid + k), V_m, W_m, _shifted_hsv(form, shift), shift, order, method
    )
    if n_rigid:
        # K φ_r = 0 exactly; the rigid rows of K_r are exact zeros already (Ω² = 0 there)
        K_r[:n_rigid, :] = 0.0
        K_r[:, :n_rigid] = 0.0
    return StructuredReduction(
        M=M_r, K=K_r, B=B_r, C=C_r, D=D, V=form.basis @ V, W=form.left_basis @ V, n_rigid=n_rigid, result=result
    )


def structure_preserving_reduction(
    sys,
    order: int,
    shift: float,
    *,
    keep_rigid: bool = True,
    dc_correction: bool = False,
    gramians: str = "position",
    modal_scaling: str = "balanced",
) -> ReductionResult:
    """:func:`structure_preserving_second_order`, returning only its ReductionResult.

    Examples
    --------
    >>> import numpy as np, types
    >>> model = types.SimpleNamespace(M=np.eye(3), K=np.diag([0.0, 4.0, 100.0]),
    ...                               B=np.ones((3, 1)), C=np.ones((1, 3)))
    >>> result = structure_preserving_reduction(model, 4, 0.1)
    >>> result.method, bool(np.abs(result.reduced.poles().real).max() == 0.0), float(result.reduced.D[0, 0])
    ('structure_bt', True, 0.0)
    """
    return structure_preserving_second_order(
        sys,
        order,
        shift,
        keep_rigid=keep_rigid,
        dc_correction=dc_correction,
        gramians=gramians,
        modal_scaling=modal_scaling,
    ).result


def structure_bt(
    sys, order: int, shift: float, *, dc_correction: bool = False, modal_scaling: str = "balanced"
) -> ReductionResult:
    """Registry entry ``"structure_bt"``: rigid modes exact, Galerkin SO-BT; DC correction on request.

    See :func:`structure_preserving_second_order` (``keep_rigid=True``) for the method, the state
    coordinates, ``dc_correction`` (default False) and ``modal_scaling``.
    """
    return structure_preserving_reduction(
        sys, order, shift, keep_rigid=True, dc_correction=dc_correction, modal_scaling=modal_scaling
    )


def structure_bt_free(sys, order: int, shift: float, *, modal_scaling: str = "balanced") -> ReductionResult:
    """Registry entry ``"structure_bt_free"``: Galerkin SO-BT of the whole model (no rigid guarantee, no DC correction).

    See :func:`structure_preserving_second_order` (``keep_rigid=False``).
    """
    return structure_preserving_reduction(
        sys, order, shift, keep_rigid=False, dc_correction=False, modal_scaling=modal_scaling
    )
