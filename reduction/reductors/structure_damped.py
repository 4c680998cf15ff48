r"""Structure- and rigid-body-preserving reductions of *damped* models with any output kind (issue 9).

The methods of :mod:`flexred.reduction.reductors.structure` for

.. math::

    M \ddot q + D \dot q + K q = B u, \qquad
    y = \begin{bmatrix} C q \\ C_v \dot q \\ C_a \ddot q \end{bmatrix},

with ``D`` symmetric positive semidefinite (:class:`flexred.models.second_order.SecondOrderModel`
with ``damping``, ``C_velocity``, ``C_acceleration``). :mod:`flexred.reduction.reductors.structure` sends
such models here, so the registry names (``rigid_modal``, ``rigid_shifted_bt``,
``structure_bt``, ``structure_bt_free``) take damped models unchanged.

**Modal coordinates.** With the undamped modes (``Φᵀ M Φ = I``, ``Φᵀ K Φ = Ω²``, rigid modes
first) the model reads :math:`\eta'' + \Delta\eta' + \Omega^2\eta = \Phi^T B u` with
:math:`\Delta = \Phi^T D \Phi`. Rayleigh and modal damping make ``Δ`` diagonal; any damping that
acts on the deflections only (``D φ_r = 0``) leaves the rigid block uncoupled,
:math:`\Delta_{rf} = 0`. Then the rigid part (a double integrator, or :math:`1/(s(s+d))` when
``D φ_r ≠ 0`` as with ``α M``) is an exact, separate block and every method below keeps it
exactly. Damping that couples rigid and flexible modes (``Δ_rf ≠ 0``: viscous joint friction
of a flexible arm) is refused by the rigid-preserving methods with a clear error; use
``structure_bt_free`` or ``shifted_bt`` for it.

``rigid_modal``
    rigid block exact; keep the flexible modes with the largest step-response amplitude
    (:math:`\max(|c_i b_i^T|/\omega_i^2, |c_{v,i} b_i^T|/\omega_i, |c_{a,i} b_i^T|)`); a Galerkin
    projection onto the kept undamped modes (exact modal truncation when ``Δ`` is diagonal);
    DC correction of the position outputs by :math:`\sum_{trunc} R_i/\omega_i^2` (the DC gain of
    the flexible part does not depend on the damping).
``rigid_shifted_bt``
    rigid block exact; the report's shifted balanced truncation of the flexible part's
    first-order realization; DC correction :math:`G_f(0) - G_{f,r}(0)`.
``structure_bt`` / ``structure_bt_free``
    shifted *second-order* balanced truncation with a one-sided (Galerkin) projection, see
    :func:`damped_structure_preserving_second_order`.

**Which second-order balancing.** The literature balances different pairs of the position and
velocity blocks of the first-order Gramians :math:`P = [[P_p, \cdot], [\cdot, P_v]]`,
:math:`Q = [[Q_p, \cdot], [\cdot, Q_v]]`: position (:math:`P_p, Q_p`; Meyer & Srinivasan 1996,
Chahlaoui et al. 2006), velocity (:math:`P_v, Q_v`) and position–velocity (:math:`P_p, Q_v`;
Reis & Stykel 2008). All three are implemented (``gramians="position" | "velocity" |
"position-velocity"``), but each only chooses the *subspace* ``V``: the reduced model is always
the one-sided Galerkin projection :math:`M_r = V^T M V \succ 0`, :math:`D_r = V^T D V \succeq 0`,
:math:`K_r = V^T K V \succ 0` (flexible part), so every reduced model is stable (energy
:math:`\tfrac12(\xi'^T M_r\xi' + \xi^T K_r\xi)` does not increase) and passive from force to
collocated velocity, which a controller designed on it relies on. The two-sided (Petrov–Galerkin)
projections of Reis–Stykel keep the second-order form but not the definiteness, hence not
stability. The default is ``"position"``: for ``D = 0`` it is the undamped ``structure_bt``
exactly (tested), and the report's outputs are positions. ``"velocity"`` suits velocity
sensors (tachometers, gyros).

The first-order realizations are in the reduced modal coordinates, state
``[ξ (k), ξ' (k)]`` with :math:`A = [[0, I], [-K_r, -D_r]]` (``M_r = I``), so the rigid
block is exactly ``[[0, 1], [0, -d]]``.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import scipy.linalg as sla

from flexred.errors import FlexredTypeError, FlexredValueError
from flexred.reduction._validation import check_order, check_positive_real
from flexred.reduction.algorithms.gramians import dense_gramians, modal_gramians, psd_square_root
from flexred.reduction.algorithms.modal import modal_first_order
from flexred.reduction.algorithms.projection import project_matrix
from flexred.reduction.result import ReductionResult, read_only

__all__ = [
    "COUPLING_RTOL",
    "GRAMIAN_VARIANTS",
    "DampedModalForm",
    "DampedStructuredReduction",
    "damped_modal_form",
    "damped_rigid_modal_truncation",
    "damped_rigid_shifted_balanced_truncation",
    "damped_structure_preserving_second_order",
    "needs_damped_form",
    "second_order_balanced_basis",
    "shifted_gramians",
]

#: ``||Δ_rf|| <= COUPLING_RTOL * ||Δ||`` counts as uncoupled rigid and flexible modes.
COUPLING_RTOL = 1e-9

#: The second-order Gramian pairs :func:`damped_structure_preserving_second_order` can balance.
GRAMIAN_VARIANTS = ("position", "velocity", "position-velocity")


def needs_damped_form(sys) -> bool:
    """True for a second-order model with a nonzero damping matrix or velocity / acceleration outputs."""
    damping = getattr(sys, "damping", None)
    if damping is not None and np.any(np.asarray(damping)):
        return True
    return any(np.size(getattr(sys, name, np.zeros((0, 0)))) for name in ("C_velocity", "C_acceleration"))


@dataclass(frozen=True, eq=False)
class DampedModalForm:
    r"""A damped second-order model in the undamped modal coordinates (``M = I``).

    Attributes
    ----------
    omega_squared : ndarray, shape (n,)
        :math:`\omega_i^2` (rad²/s²), ascending, the first ``n_rigid`` exactly 0.
    damping : ndarray, shape (n, n)
        :math:`\Delta = \Phi^T D \Phi` (1/s), symmetric positive semidefinite.
    input_matrix : ndarray, shape (n, m)
        :math:`\Phi^T B`.
    position_output, velocity_output, acceleration_output : ndarray, shapes (p, n), (p_v, n), (p_a, n)
        :math:`C\Phi`, :math:`C_v\Phi`, :math:`C_a\Phi`.
    basis : ndarray, shape (n, n)
        :math:`\Phi` (mass-normalized, columns).
    n_rigid : int
    inputs, outputs : tuple of str
        Signal names (outputs stacked position, velocity, acceleration).
    """

    omega_squared: np.ndarray
    damping: np.ndarray
    input_matrix: np.ndarray
    position_output: np.ndarray
    velocity_output: np.ndarray
    acceleration_output: np.ndarray
    basis: np.ndarray
    n_rigid: int
    inputs: tuple
    outputs: tuple

    def __post_init__(self) -> None:
        for name in (
            "omega_squared",
            "damping",
            "input_matrix",
            "position_output",
            "velocity_output",
            "acceleration_output",
            "basis",
        ):
            object.__setattr__(self, name, read_only(np.array(getattr(self, name), dtype=float)))

    @property
    def n_modes(self) -> int:
        """Number of modes ``n``."""
        return int(self.omega_squared.shape[0])

    def rigid_coupling(self) -> float:
        r"""Relative size :math:`\|\Delta_{rf}\|_F / \|\Delta\|_F` of the rigid–flexible damping coupling."""
        r = self.n_rigid
        norm = np.linalg.norm(self.damping)
        return 0.0 if norm == 0.0 or r == 0 else float(np.linalg.norm(self.damping[:r, r:]) / norm)

    def sub(self, modes) -> "DampedModalForm":
        """The Galerkin projection onto a subset of the modes (indices, ascending)."""
        modes = np.asarray(modes, dtype=int)
        return DampedModalForm(
            omega_squared=self.omega_squared[modes],
            damping=self.damping[np.ix_(modes, modes)],
            input_matrix=self.input_matrix[modes],
            position_output=self.position_output[:, modes],
            velocity_output=self.velocity_output[:, modes],
            acceleration_output=self.acceleration_output[:, modes],
            basis=self.basis[:, modes],
            n_rigid=int(np.count_nonzero(self.omega_squared[modes] == 0.0)),
            inputs=self.inputs,
            outputs=self.outputs,
        )


def damped_modal_form(model) -> DampedModalForm:
    """Undamped modal coordinates of a damped :class:`~flexred.models.second_order.SecondOrderModel`.

    A :class:`DampedModalForm` is returned unchanged (its rigid/flexible split was decided already).

    Raises
    ------
    FlexredTypeError
        ``model`` is not a second-order model object (``M, K, B, C``).
    FlexredValueError
        ``M``, ``K`` not a valid pair (see :func:`flexred.reduction.reductors.structure_modal.modal_form`).
    """
    from flexred.reduction.reductors.structure_modal import modal_form, refuse_indefinite_stiffness

    if isinstance(model, DampedModalForm):  # already modal (e.g. the large route's lowest modes): kept as is
        return model
    if not all(hasattr(model, name) for name in ("M", "K", "B", "C")):
        raise FlexredTypeError(
            f"sys: a damped model or velocity/acceleration outputs need a SecondOrderModel, got {type(model).__name__}"
        )
    refuse_indefinite_stiffness(model)
    M, K, B, C = (np.asarray(getattr(model, name), dtype=float) for name in ("M", "K", "B", "C"))
    n = M.shape[0]
    form = modal_form(M, K, B, C if C.shape[0] else np.zeros((1, n)))
    Phi = np.asarray(form.basis)
    D = np.asarray(getattr(model, "damping", None) if getattr(model, "damping", None) is not None else np.zeros((n, n)))
    Delta = Phi.T @ D @ Phi
    C_v = np.asarray(getattr(model, "C_velocity", np.zeros((0, n))), dtype=float).reshape(-1, n)
    C_a = np.asarray(getattr(model, "C_acceleration", np.zeros((0, n))), dtype=float).reshape(-1, n)
    p_all = C.shape[0] + C_v.shape[0] + C_a.shape[0]
    return DampedModalForm(
        omega_squared=form.omega_squared,
        damping=(Delta + Delta.T) / 2,
        input_matrix=form.input_matrix,
        position_output=C @ Phi,
        velocity_output=C_v @ Phi,
        acceleration_output=C_a @ Phi,
        basis=Phi,
        n_rigid=form.n_rigid,
        inputs=tuple(getattr(model, "inputs", None) or (f"u{i + 1}" for i in range(B.shape[1]))),
        outputs=tuple(getattr(model, "outputs", None) or (f"y{i + 1}" for i in range(p_all))),
    )


def _statespace(arrays, form: DampedModalForm):
    import control

    A, B, C, D = arrays
    return control.ss(
        A,
        B,
        C,
        D,
        inputs=list(form.inputs),
        outputs=list(form.outputs),
        states=[f"xi{i + 1}" for i in range(A.shape[0])],
    )


def _form_arrays(form: DampedModalForm, feedthrough=None):
    return modal_first_order(
        form.omega_squared,
        form.damping,
        form.input_matrix,
        form.position_output,
        form.velocity_output,
        form.acceleration_output,
        feedthrough,
    )


def shifted_gramians(form: DampedModalForm, shift: float) -> tuple[np.ndarray, np.ndarray]:
    """Gramians ``(P, Q)`` of the shifted first-order modal system, state ``[η; η']``.

    Closed form (:func:`flexred.reduction.algorithms.gramians.modal_gramians`) when ``Δ`` is diagonal, else
    Bartels–Stewart (:func:`flexred.reduction.algorithms.gramians.dense_gramians`). In modal coordinates the rigid
    blocks are exact (``[[0, 1], [0, -d]]``, no rounding-perturbed defective poles), so the
    rounding-margin check of :mod:`flexred.reduction.reductors.balanced` (which refuses models whose
    ``||A||`` is large against the shift, e.g. finite-element models) is not needed here.
    """
    A, B, C, _ = _form_arrays(form)
    k = form.n_modes
    Delta = form.damping
    if np.linalg.norm(Delta - np.diag(np.diag(Delta))) <= 1e-8 * max(np.linalg.norm(Delta), 1e-300):
        perm = np.empty(2 * k, dtype=int)  # [η; η'] -> interleaved
        perm[0::2] = np.arange(k)
        perm[1::2] = k + np.arange(k)
        Pi, Qi = modal_gramians(form.omega_squared, np.diag(Delta), form.input_matrix, C[:, perm], shift)
        inverse = np.argsort(perm)
        return Pi[np.ix_(inverse, inverse)], Qi[np.ix_(inverse, inverse)]
    return dense_gramians(A - shift * np.eye(2 * k), B, C)


def _shifted_hsv(form: DampedModalForm, shift: float) -> np.ndarray:
    P, Q = shifted_gramians(form, shift)
    R, L = psd_square_root(P), psd_square_root(Q)
    return np.linalg.svd(L.T @ R, compute_uv=False)


def _check_uncoupled(form: DampedModalForm, method: str) -> None:
    coupling = form.rigid_coupling()
    if coupling > COUPLING_RTOL:
        raise FlexredValueError(
            f"sys: the damping couples the rigid-body modes to the flexible ones "
            f"(||Φ_rᵀ D Φ_f|| / ||Φᵀ D Φ|| = {coupling:.3g} > {COUPLING_RTOL:g}), so {method!r} cannot keep the "
            "rigid modes as a separate exact block; use 'structure_bt_free' or 'shifted_bt' (Rayleigh, modal and "
            "deflection-only damping do not couple)"
        )


def _check_order_split(order, form: DampedModalForm, even: bool) -> tuple[int, int]:
    order = check_order(order, 2 * form.n_modes)
    rigid_order = 2 * form.n_rigid
    if order < rigid_order:
        raise FlexredValueError(
            f"order must be >= {rigid_order} (2 x {form.n_rigid} rigid modes kept exactly), got order={order}"
        )
    if even and (order - rigid_order) % 2:
        raise FlexredValueError(
            f"order must be even for a second-order (modal) reduction, got order={order} "
            f"(allowed: {rigid_order}, {rigid_order + 2}, ..., {2 * form.n_modes - 2})"
        )
    return order, order - rigid_order


def _result(reduced, hsv, shift, order, method, error_bound=None) -> ReductionResult:
    if reduced.nstates != order:  # internal consistency, not user input
        raise RuntimeError(f"{method}: built {reduced.nstates} states instead of {order}")
    return ReductionResult(
        reduced=reduced,
        hankel_singular_values=hsv,
        shift=float(shift),
        order=int(order),
        error_bound=error_bound,
        method=method,
        transform=None,
    )


def _flexible_dc_position(form: DampedModalForm) -> np.ndarray:
    """DC gain :math:`C_f \\Omega_f^{-2} B_f` of the flexible part's position outputs."""
    f = slice(form.n_rigid, None)
    return (form.position_output[:, f] / form.omega_squared[f]) @ form.input_matrix[f]


def _join(rigid: DampedModalForm, flexible_arrays, form: DampedModalForm, position_feedthrough: np.ndarray):
    """Block-diagonal first-order model: the exact rigid block and a reduced flexible part."""
    Ar, Br, Cr, Dr = _form_arrays(rigid)
    Af, Bf, Cf, Df = flexible_arrays
    p = form.position_output.shape[0]
    D = Dr + Df
    D[:p] += position_feedthrough
    return _statespace((sla.block_diag(Ar, Af), np.vstack([Br, Bf]), np.hstack([Cr, Cf]), D), form)


def damped_rigid_modal_truncation(
    sys, order: int, shift: float, *, dc_correction: bool = False, ranking: str = "step"
) -> ReductionResult:
    r"""Damped ``rigid_modal``: rigid block exact, dominant flexible modes, DC correction.

    Parameters
    ----------
    sys : SecondOrderModel
        With damping and/or velocity / acceleration outputs.
    order : int
        ``2 n_rigid + 2 k`` states.
    shift : float
        ``a > 0`` (1/s) for the recorded Hankel singular values (and ``ranking="hsv"``).
    dc_correction : bool, optional
        Add :math:`\sum_{trunc} R_i/\omega_i^2` to the position outputs' feedthrough (default).
    ranking : {"step", "hsv"}
        Mode ranking: step-response amplitude per output kind, or each mode's shifted HSV.

    Returns
    -------
    ReductionResult
        ``method="rigid_modal"``; for diagonal ``Δ`` (Rayleigh, modal damping) every reduced pole is
        a pole of the full model.

    Raises
    ------
    FlexredValueError
        Odd order, order below ``2 n_rigid``, ``shift <= 0``, unknown ``ranking``, damping that
        couples rigid and flexible modes.
    """
    shift = check_positive_real(shift, "shift")
    form = damped_modal_form(sys)
    order, flexible_order = _check_order_split(order, form, even=True)
    if ranking not in ("step", "hsv"):
        raise FlexredValueError(f"ranking must be 'step' or 'hsv', got ranking={ranking!r}")
    _check_uncoupled(form, "rigid_modal")
    r = form.n_rigid
    flexible = np.arange(r, form.n_modes)
    w = np.sqrt(form.omega_squared[flexible])
    b = np.abs(form.input_matrix[flexible]).max(axis=1)
    if ranking == "step":
        score = np.zeros(flexible.size)
        for C, power in ((form.position_output, 2), (form.velocity_output, 1), (form.acceleration_output, 0)):
            if C.shape[0]:
                score = np.maximum(score, np.abs(C[:, flexible]).max(axis=0) * b / w**power)
    else:
        score = np.array(
            [_shifted_hsv(form.sub([i]), shift)[0] if np.any(form.input_matrix[i]) else 0.0 for i in flexible]
        )
    kept_flexible = np.sort(flexible[np.argsort(-score, kind="stable")[: flexible_order // 2]])
    truncated = np.setdiff1d(flexible, kept_flexible)
    p, m = form.position_output.shape[0], form.input_matrix.shape[1]
    correction = np.zeros((p, m))
    if dc_correction and truncated.size:
        correction = (form.position_output[:, truncated] / form.omega_squared[truncated]) @ form.input_matrix[truncated]
    flexible_arrays = _form_arrays(form.sub(kept_flexible))
    reduced = _join(form.sub(np.arange(r)), flexible_arrays, form, correction)
    return _result(reduced, _shifted_hsv(form, shift), shift, order, "rigid_modal")


def damped_rigid_shifted_balanced_truncation(
    sys, order: int, shift: float, *, dc_correction: bool = False
) -> ReductionResult:
    r"""Damped ``rigid_shifted_bt``: rigid block exact, shifted BT of the flexible part, DC correction.

    The flexible part's first-order realization (position, velocity and acceleration outputs,
    feedthrough :math:`C_{a,f} B_f`) is reduced by
    :func:`flexred.reduction.reductors.balanced.balanced_truncation_arrays` with the shift; with
    ``dc_correction`` the feedthrough gets :math:`G_f(0) - G_{f,r}(0)`.

    Returns
    -------
    ReductionResult
        ``method="rigid_shifted_bt"``; ``error_bound`` the flexible part's shifted-BT bound
        without DC correction, None with it.

    Raises
    ------
    FlexredValueError
        Order below ``2 n_rigid``, ``shift <= 0``, coupled damping, a reduced flexible pole at 0
        with ``dc_correction``; MinimalityError / StabilityError from the balanced truncation.
    """
    import control

    from flexred.reduction.reductors.balanced import balanced_truncation_arrays

    shift = check_positive_real(shift, "shift")
    form = damped_modal_form(sys)
    order, flexible_order = _check_order_split(order, form, even=False)
    _check_uncoupled(form, "rigid_shifted_bt")
    r = form.n_rigid
    flexible = form.sub(np.arange(r, form.n_modes))
    Af, Bf, Cf, Df = _form_arrays(flexible)
    p_all, m = Cf.shape[0], Bf.shape[1]
    bound = None
    if flexible_order == 0:
        reduced_arrays = (np.zeros((0, 0)), np.zeros((0, m)), np.zeros((p_all, 0)), Df.copy())
    else:
        out = balanced_truncation_arrays(Af, Bf, Cf, Df, flexible_order, shift=shift)
        reduced_arrays = (np.array(out.A), np.array(out.B), np.array(out.C), np.array(out.D))
        bound = float(out.error_bound)
    correction = np.zeros((p_all, m))
    if dc_correction and flexible.n_modes:
        dc_full = Df - Cf @ np.linalg.solve(Af, Bf)
        A_r, B_r, C_r, D_r = reduced_arrays
        if A_r.size:
            lu = sla.lu_factor(A_r)
            if np.abs(np.diag(lu[0])).min() <= 1e-13 * np.abs(A_r).max():
                raise FlexredValueError(
                    f"order={order}: the reduced flexible part has a pole at 0, no DC correction possible "
                    "(use dc_correction=False)"
                )
            dc_reduced = D_r - C_r @ sla.lu_solve(lu, B_r)
        else:
            dc_reduced = D_r
        correction = dc_full - dc_reduced
    A_r, B_r, C_r, D_r = reduced_arrays
    rigid = form.sub(np.arange(r))
    Ar, Br, Cr, Dr = _form_arrays(rigid)
    reduced = _statespace(
        (sla.block_diag(Ar, A_r), np.vstack([Br, B_r]), np.hstack([Cr, C_r]), Dr + D_r + correction), form
    )
    return _result(
        reduced,
        _shifted_hsv(form, shift),
        shift,
        order,
        "rigid_shifted_bt",
        error_bound=None if dc_correction else bound,
    )


@dataclass(frozen=True, eq=False)
class DampedStructuredReduction:
    r"""A damped structure-preserving reduction: the reduced second-order model and its projection.

    :math:`M_r\xi'' + D_r\xi' + K_r\xi = B_r u`, outputs :math:`C_r\xi`, :math:`C_{v,r}\xi'`,
    :math:`C_{a,r}\xi''` (plus the DC correction ``feedthrough`` on the position outputs), with
    :math:`X_r = W^T X W` for ``M, D, K``, :math:`B_r = W^T B`, :math:`C_r = C W` etc.

    Attributes
    ----------
    M, D, K : ndarray, shape (k, k)
        Reduced mass (``I``: ``W`` is ``M``-orthonormal), damping (PSD), stiffness (PSD; first
        ``n_rigid`` rows and columns exactly 0).
    B : ndarray, shape (k, m)
    C, C_velocity, C_acceleration : ndarray, shapes (p, k), (p_v, k), (p_a, k)
    feedthrough : ndarray, shape (p, m)
        DC correction of the position outputs.
    projection : ndarray, shape (n, k)
        ``W`` in the coordinates ``q``.
    n_rigid : int
    gramians : str
        The balanced Gramian pair (one of :data:`GRAMIAN_VARIANTS`).
    result : ReductionResult
    """

    M: np.ndarray
    D: np.ndarray
    K: np.ndarray
    B: np.ndarray
    C: np.ndarray
    C_velocity: np.ndarray
    C_acceleration: np.ndarray
    feedthrough: np.ndarray
    projection: np.ndarray
    n_rigid: int
    gramians: str
    result: ReductionResult

    def __post_init__(self) -> None:
        for name in ("M", "D", "K", "B", "C", "C_velocity", "C_acceleration", "feedthrough", "projection"):
            object.__setattr__(self, name, read_only(np.asarray(getattr(self, name), dtype=float)))


def second_order_balanced_basis(form: DampedModalForm, k: int, shift: float, gramians: str = "position"):
    """Orthonormal ``V (n, k)`` (modal coordinates of ``form``) and the second-order HSVs.

    The Gramians of the shifted first-order system ``(A - aI, B, C)`` (all output kinds) come
    from :func:`shifted_gramians`; ``gramians`` picks the pair of blocks that is balanced.
    """
    if gramians not in GRAMIAN_VARIANTS:
        raise FlexredValueError(f"gramians must be one of {GRAMIAN_VARIANTS}, got gramians={gramians!r}")
    n = form.n_modes
    P, Q = shifted_gramians(form, shift)
    pos, vel = slice(0, n), slice(n, 2 * n)
    Pc = P[pos, pos] if gramians in ("position", "position-velocity") else P[vel, vel]
    Qo = Q[pos, pos] if gramians == "position" else Q[vel, vel]
    return _balanced_directions(Pc, Qo, k, shift)


def _balanced_directions(Pc: np.ndarray, Qo: np.ndarray, k: int, shift: float):
    R = psd_square_root(Pc)
    L = psd_square_root(Qo)
    _, sigma, Zt = np.linalg.svd(L.T @ R)
    if k and sigma[k - 1] <= 1e-13 * sigma[0]:
        raise FlexredValueError(
            f"order: only {int(np.count_nonzero(sigma > 1e-13 * sigma[0]))} flexible second-order Hankel singular "
            f"values are nonzero at shift={shift}, {k} modes asked for"
        )
    V, _ = np.linalg.qr(R @ Zt[:k].T)
    return V, sigma


def damped_structure_preserving_second_order(
    sys, order: int, shift: float, *, keep_rigid: bool = True, dc_correction: bool = False, gramians: str = "position"
) -> DampedStructuredReduction:
    r"""Shifted second-order balanced truncation of a damped model with a one-sided (Galerkin) projection.

    In the undamped modal coordinates (``M = I``) of the flexible part, the shifted first-order
    system has Gramians ``P, Q``; ``gramians`` chooses the balanced pair (module docstring). With
    ``Pc = R Rᵀ``, ``Qo = L Lᵀ`` and ``Lᵀ R = U Σ Zᵀ``, ``V`` is an orthonormal basis of
    ``R Z_{:k}`` and the reduced model is

    .. math::

        M_r = V^T V = I, \quad D_r = V^T \Delta_f V \succeq 0, \quad K_r = V^T \Omega_f^2 V \succ 0,
        \quad B_r = V^T B_f, \quad C_{\cdot, r} = C_{\cdot, f} V,

    hence stable (all poles in the closed left half plane; in the open one when :math:`\Delta_f
    \succ 0`). With ``keep_rigid`` the rigid block is kept exactly (``W = [Φ_r, Φ_f V]``) and with
    ``dc_correction`` the position outputs get :math:`C_f\Omega_f^{-2}B_f - C_r K_r^{-1} B_r`.

    Parameters
    ----------
    sys : SecondOrderModel
    order : int
        ``2 k`` states (even; ``>= 2 n_rigid`` with ``keep_rigid``).
    shift : float
        ``a > 0`` (1/s).
    keep_rigid : bool, optional
        Keep the rigid modes exactly (default True; needs uncoupled damping).
    dc_correction : bool, optional
        Add the DC-restoring feedthrough (default False, as for the undamped methods).
    gramians : {"position", "velocity", "position-velocity"}

    Returns
    -------
    DampedStructuredReduction

    Raises
    ------
    FlexredValueError
        Odd order, order below ``2 n_rigid``, ``shift <= 0``, ``dc_correction`` without
        ``keep_rigid``, coupled damping with ``keep_rigid``, unknown ``gramians``, too few nonzero
        second-order Hankel singular values.
    """
    shift = check_positive_real(shift, "shift")
    if dc_correction and not keep_rigid:
        raise FlexredValueError("dc_correction=True needs keep_rigid=True (the rigid part has infinite DC gain)")
    if gramians not in GRAMIAN_VARIANTS:
        raise FlexredValueError(f"gramians must be one of {GRAMIAN_VARIANTS}, got gramians={gramians!r}")
    form = damped_modal_form(sys)
    if keep_rigid:
        order, flexible_order = _check_order_split(order, form, even=True)
        _check_uncoupled(form, "structure_bt")
        rigid = np.arange(form.n_rigid)
        flex = form.sub(np.arange(form.n_rigid, form.n_modes))
    else:
        order = check_order(order, 2 * form.n_modes)
        if order % 2:
            raise FlexredValueError(f"order must be even for a second-order reduction, got order={order}")
        flexible_order = order
        rigid = np.arange(0)
        flex = form
    k = flexible_order // 2
    V = second_order_balanced_basis(flex, k, shift, gramians)[0] if k else np.zeros((flex.n_modes, 0))
    r = rigid.size
    # reduced modal coordinates: [rigid modes, V-combinations of the flexible modes]
    n_red = r + k
    E = np.zeros((form.n_modes, n_red))  # modal -> reduced
    E[rigid, np.arange(r)] = 1.0
    flex_idx = np.arange(form.n_rigid, form.n_modes) if keep_rigid else np.arange(form.n_modes)
    E[np.ix_(flex_idx, np.arange(r, n_red))] = V
    K_r, D_r = project_matrix(form.omega_squared, E), project_matrix(form.damping, E)
    if r:
        K_r[:r, :] = 0.0
        K_r[:, :r] = 0.0
        D_r[:r, r:] = 0.0  # uncoupled (checked): exact zeros instead of round-off
        D_r[r:, :r] = 0.0
    B_r = E.T @ form.input_matrix
    Cp_r, Cv_r, Ca_r = (X @ E for X in (form.position_output, form.velocity_output, form.acceleration_output))
    p, m = Cp_r.shape[0], B_r.shape[1]
    feedthrough = np.zeros((p, m))
    if dc_correction and flex.n_modes:
        f = slice(r, None)
        dc_reduced = Cp_r[:, f] @ np.linalg.solve(K_r[f, f], B_r[f]) if k else 0.0
        feedthrough = _flexible_dc_position(form) - dc_reduced
    reduced = _statespace(modal_first_order(K_r, D_r, B_r, Cp_r, Cv_r, Ca_r, feedthrough), form)
    method = "structure_bt" if keep_rigid else "structure_bt_free"
    result = _result(reduced, _shifted_hsv(form, shift), shift, order, method)
    return DampedStructuredReduction(
        M=np.eye(n_red),
        D=D_r,
        K=K_r,
        B=B_r,
        C=Cp_r,
        C_velocity=Cv_r,
        C_acceleration=Ca_r,
        feedthrough=feedthrough,
        projection=form.basis @ E,
        n_rigid=r,
        gramians=gramians,
        result=result,
    )
