r"""Close a controller around a plant model: stability, closed-loop cost, spillover.

The loop is ``plant -> measured outputs (controller.inputs) -> controller -> torques
(controller.outputs) -> plant``, matched by signal name. A discrete controller is closed around the
zero-order-hold sampling of the continuous plant at its sample time.

Closed-loop cost (both the design on the reduced model and the same design on the full model are
scored with it, on the full plant):

.. math::

    J = \lim_{t\to\infty} \mathbb E\left[y^T W_y y + u^T R u\right]

for white torque disturbance ``w`` (intensity ``W``) at the plant input and white noise ``v``
(intensity ``V``) on the measured outputs: the LQG criterion, i.e. the squared H2 norm of the closed
loop from ``(W^{1/2} w, V^{1/2} v)`` to ``(W_y^{1/2} y, R^{1/2} u)``. In discrete time the noises are
sampled (variances ``W/dt``, ``V/dt``, ``w`` held over a sample) and ``J = E[z^T z]`` at the samples.
For the design on the full model with ``alpha = 0`` this is the optimal LQG cost, so the
cost ratio of a design on a reduced model is >= 1 (continuous time).

With a joint servo (:class:`~flexred.reduction.control.design.ServoTorque`, the plant being the
servoed arm) ``u`` is the torque the motors apply, ``u = v + T_x x + T_n n``: the controller's
``v`` plus the servo's part, and the servo's rate measurement carries white noise ``n``
(intensity ``N``, by default the design's ``V``) that enters the plant through ``G_n``. In
continuous time the direct term ``T_n n`` of white noise has infinite variance for every
controller alike and is left out of ``J`` (its state response is in); in discrete time the noise
is sampled like the others (variance ``N/dt``, held over a sample) and the term is in ``J``.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
import scipy.linalg as sla

from flexred.models.errors import DimensionError, FlexredTypeError, FlexredValueError
from flexred.reduction.algorithms.gramians import lyapunov_solution
from flexred.reduction.control.design import Controller, discretize, signal_names
from flexred.reduction.result import read_only

__all__ = ["ClosedLoop", "ModeSpillover", "close_loop", "spillover"]


@dataclass(frozen=True, eq=False)
class ModeSpillover:
    """What a controller does to one flexible mode of the full model.

    Attributes
    ----------
    frequency : float
        Natural frequency ω of the mode in the full model [rad/s] (of ``M, K``; for a damped model,
        its open-loop pole nearest to ``jω`` stands for the mode below).
    kept : bool
        The reduced design model has a pole within 2 % of the mode's open-loop pole (it is modelled).
    predicted_real_part : float
        First-order estimate of the closed-loop real part of the mode,
        :math:`\\operatorname{Re}\\, b^T H(j\\omega) c / (2 j \\omega)` [1/s], ``H`` the controller,
        ``b``, ``c`` the modal input and measured-output vectors (valid for small loop gain at ω;
        NaN for a damped model).
    closed_loop_real_part : float
        Real part [1/s] of the exact closed-loop pole nearest to the mode's open-loop pole.
    """

    frequency: float
    kept: bool
    predicted_real_part: float
    closed_loop_real_part: float


@dataclass(frozen=True, eq=False)
class ClosedLoop:
    """A controller closed around a plant.

    Attributes
    ----------
    A : ndarray (n + k, n + k)
        Closed-loop matrix, state ``[plant; controller]`` (discrete when ``dt`` is set).
    dt : float or None
    poles : ndarray (n + k,)
        Continuous: eigenvalues of ``A``; discrete: eigenvalues of ``A`` (the ``z`` plane).
    max_real_part : float
        Largest real part of the poles in the ``s`` plane [1/s] (discrete: ``max log|z| / dt``).
    spectral_radius : float or None
        ``max |z|`` (discrete only).
    stable : bool
        ``max_real_part < 0`` (continuous) or ``spectral_radius < 1`` (discrete).
    cost : float
        The closed-loop cost of the module docstring; ``inf`` if unstable.
    """

    A: np.ndarray
    dt: float | None
    poles: np.ndarray
    max_real_part: float
    spectral_radius: float | None
    stable: bool
    cost: float

    def __post_init__(self) -> None:
        object.__setattr__(self, "A", read_only(self.A))
        poles = np.array(self.poles, dtype=complex)
        poles.flags.writeable = False
        object.__setattr__(self, "poles", poles)


def _matched(plant, controller: Controller):
    import control

    if not isinstance(controller, Controller):
        raise FlexredTypeError(f"controller must be a flexred Controller, got {type(controller).__name__}")
    if not isinstance(plant, control.StateSpace) or not plant.isctime():
        raise FlexredTypeError(f"plant must be a continuous-time control.StateSpace, got {plant!r:.80}")
    outputs = signal_names(plant, "outputs")
    inputs = signal_names(plant, "inputs")
    A, B, C, D = (np.asarray(getattr(plant, n), dtype=float) for n in "ABCD")
    if len(controller.outputs) != B.shape[1] or len(controller.inputs) > C.shape[0]:
        raise DimensionError(
            f"controller with {controller.B.shape[1]} inputs and {controller.C.shape[0]} outputs does not fit a plant "
            f"with {C.shape[0]} outputs and {B.shape[1]} inputs (controller drives {list(controller.outputs)}, "
            f"plant inputs {list(inputs)})"
        )
    missing = [name for name in controller.inputs if name not in outputs]
    if missing or set(controller.outputs) != set(inputs):
        raise DimensionError(
            f"controller signals do not match the plant: it reads {list(controller.inputs)} (plant outputs "
            f"{list(outputs)}) and drives {list(controller.outputs)} (plant inputs {list(inputs)})"
        )
    rows = np.array([outputs.index(name) for name in controller.inputs], dtype=int)
    order = np.array([controller.outputs.index(name) for name in inputs], dtype=int)
    if np.abs(D).max(initial=0.0) > 0:
        raise FlexredValueError("plant must be strictly proper (D = 0) to be closed with these functions")
    # controller outputs permuted to the plant's input order
    return A, B, C, rows, controller.C[order], controller.D[order], outputs


def close_loop(plant, controller: Controller, servo=None) -> ClosedLoop:
    """Close ``controller`` around the continuous-time ``plant`` (sampled with ZOH if discrete).

    Parameters
    ----------
    plant : control.StateSpace
        Continuous-time, ``D = 0``, labelled outputs (containing ``controller.inputs``) and inputs
        (exactly ``controller.outputs``, any order).
    controller : Controller
    servo : ServoTorque, optional
        The joint servo closed inside ``plant`` (the servoed arm, state ``[q; q']``): the cost then
        counts the applied torque and the rate noise (module docstring).

    Returns
    -------
    ClosedLoop

    Raises
    ------
    DimensionError
        Controller dimensions or signal names that do not match the plant.
    FlexredTypeError
        Wrong object types.
    """
    A, B, C, rows, Ck, Dk, outputs = _matched(plant, controller)
    w = controller.weights
    wy = np.sqrt(w.output_weight_vector(outputs))
    Cm = C[rows]
    n, m = B.shape
    k = controller.n_states
    r_half = math.sqrt(w.input_weight)
    dt = controller.dt
    if servo is not None and servo.torque_state.shape != (m, n):
        raise DimensionError(f"servo torque has shape {servo.torque_state.shape}; the plant needs ({m}, {n})")
    G = np.zeros((n, 0)) if servo is None else servo.noise_input
    if dt is None:
        Ap, Bp, Gp, sw, sv = A, B, G, math.sqrt(w.process_noise), math.sqrt(w.measurement_noise)
        sn = 0.0 if servo is None else math.sqrt(servo.noise_intensity)
    else:
        Ap, Bp = discretize(A, B, dt)
        Gp = discretize(A, G, dt)[1] if servo is not None else G
        sw, sv = math.sqrt(w.process_noise / dt), math.sqrt(w.measurement_noise / dt)
        sn = 0.0 if servo is None else math.sqrt(servo.noise_intensity / dt)
    Acl = np.block([[Ap + Bp @ Dk @ Cm, Bp @ Ck], [controller.B @ Cm, controller.A]])
    ms = rows.size
    Bcl = np.block([[sw * Bp, sv * Bp @ Dk], [np.zeros((k, m)), sv * controller.B]])
    Ccl = np.block([[wy[:, None] * C, np.zeros((C.shape[0], k))], [r_half * Dk @ Cm, r_half * Ck]])
    Dcl = np.block([[np.zeros((C.shape[0], m + ms))], [np.zeros((m, m)), r_half * sv * Dk]])
    if servo is not None:  # the applied torque u = v + T_x x + T_n n, and the rate noise n
        s = G.shape[1]
        Bcl = np.hstack([Bcl, np.vstack([sn * Gp, np.zeros((k, s))])])
        Ccl = Ccl + np.vstack(
            [np.zeros((C.shape[0], n + k)), np.hstack([r_half * servo.torque_state, np.zeros((m, k))])]
        )
        direct = r_half * sn * servo.noise_torque if dt is not None else np.zeros((m, s))  # module docstring
        Dcl = np.hstack([Dcl, np.vstack([np.zeros((C.shape[0], s)), direct])])
    poles = np.linalg.eigvals(Acl)
    if dt is None:
        max_real = float(poles.real.max())
        radius = None
        stable = max_real < 0.0
    else:
        radius = float(np.abs(poles).max())
        max_real = float(math.log(radius) / dt) if radius > 0 else -math.inf
        stable = radius < 1.0
    cost = math.inf
    if stable:
        if dt is None:
            if np.abs(Dk).max(initial=0.0) > 0:
                cost = math.inf  # white noise through a feedthrough: infinite variance
            else:
                P = lyapunov_solution(Acl, Bcl)
                cost = float(np.trace(Ccl @ P @ Ccl.T))
        else:
            P = sla.solve_discrete_lyapunov(Acl, Bcl @ Bcl.T)
            cost = float(np.trace(Ccl @ P @ Ccl.T + Dcl @ Dcl.T))
    return ClosedLoop(Acl, dt, poles, max_real, radius, bool(stable), cost)


def _frequency_response(controller: Controller, omega: float) -> np.ndarray:
    s = 1j * omega if controller.dt is None else np.exp(1j * omega * controller.dt)
    k = controller.n_states
    H = controller.C @ np.linalg.solve(s * np.eye(k) - controller.A, controller.B) + controller.D
    if controller.dt is not None:  # zero-order hold and sampler: the hold's half-sample delay
        x = omega * controller.dt / 2
        H = H * np.exp(-1j * x) * (np.sin(x) / x if x else 1.0)
    return H


def spillover(model, controller: Controller, loop: ClosedLoop, reduced=None) -> tuple[ModeSpillover, ...]:
    """Per flexible mode of the full second-order ``model``: is it modelled, and what the loop does to it.

    Parameters
    ----------
    model : SecondOrderModel
        The full model (``M, K, B, C`` and signal names) the loop was closed around.
    controller : Controller
    loop : ClosedLoop
        ``close_loop(model.to_statespace(), controller)``.
    reduced : control.StateSpace, optional
        The design model (for ``kept``); without it ``kept`` is False for every mode.
    """
    from flexred.reduction.reductors.structure_modal import modal_form

    form = modal_form(model.M, model.K, model.B, model.C)
    outputs = tuple(model.outputs)
    rows = np.array([outputs.index(name) for name in controller.inputs], dtype=int)
    inputs = tuple(model.inputs)
    order = np.array([controller.outputs.index(name) for name in inputs], dtype=int)
    if loop.dt is None:
        s_poles = loop.poles
    else:
        s_poles = np.log(loop.poles.astype(complex)) / loop.dt
    reduced_poles = np.asarray(reduced.poles(), dtype=complex) if reduced is not None else np.zeros(0)
    damped = bool(getattr(model, "is_damped", False))
    open_loop = np.asarray(model.to_statespace().poles(), dtype=complex) if damped else np.zeros(0)
    out = []
    for i in range(form.n_rigid, form.n_modes):
        omega = float(math.sqrt(form.omega_squared[i]))
        # the mode's open-loop pole: jω, or (damped model) the open-loop pole nearest to jω
        pole = 1j * omega if not damped else open_loop[np.argmin(np.abs(open_loop - 1j * omega))]
        scale = max(abs(pole), omega)
        if damped:  # the undamped first-order formula does not apply
            predicted = math.nan
        else:
            b = form.input_matrix[i]
            c = form.output_matrix[rows, i]
            H = _frequency_response(controller, omega)[order]
            predicted = float(((b @ H @ c) / (2j * omega)).real)
        nearest = s_poles[np.argmin(np.abs(s_poles - pole))]
        kept = bool(reduced_poles.size and np.min(np.abs(reduced_poles - pole)) < 0.02 * scale)
        out.append(ModeSpillover(omega, kept, predicted, float(nearest.real)))
    return tuple(out)
