r"""Controller design on a (reduced) linear model: continuous LQG, discrete LQG at a sample time.

Every design reads the plant as a ``control.StateSpace`` whose output and input labels name the
signals (``theta2``, ``vbar_y2``, ... and ``taubar2``, ...), so a controller designed on a reduced
model can be closed around the full model, or anyone else's model with the same signal names.

The weights (:class:`LQGWeights`) are stated in physical signals, never in states, so the same
design can be done on models of different orders:

.. math::

    J = \mathbb E\left[\, y^T W_y\, y + u^T R\, u \,\right], \qquad
    \dot x = A x + B (u + w), \quad y_m = C_m x + D_m u + v,

with :math:`y` all position outputs of the model, :math:`w` white process noise at the joint
torques (intensity ``W``) and :math:`v` white measurement noise on the measured outputs ``sensors``
(intensity ``V``). The *margin* ``alpha`` (prescribed degree of stability) solves both Riccati
equations for :math:`A + \alpha I`, so every closed-loop pole of the design model has
:math:`\operatorname{Re} s < -\alpha` (continuous) or :math:`|z| < e^{-\alpha\,dt}` (discrete): the
flexible modes are damped, not only the rigid ones.

Examples
--------
>>> import control, numpy as np
>>> from flexred.reduction.control.design import LQGWeights, design_lqg
>>> plant = control.ss([[0, 1], [0, 0]], [[0], [1]], [[1, 0]], 0, inputs=["tau"], outputs=["theta"])
>>> controller = design_lqg(plant, LQGWeights(sensors=("theta",), output_weights={"theta": 1.0}))
>>> controller.n_states, controller.inputs, controller.outputs
(2, ('theta',), ('tau',))
"""

from __future__ import annotations

import math
import numbers
from dataclasses import dataclass, field
from typing import Any, Mapping

import numpy as np
import scipy.linalg as sla

from flexred.models.errors import DimensionError, FlexredTypeError, FlexredValueError, NonFiniteError
from flexred.reduction.algorithms.projection import project_second_order
from flexred.reduction.result import read_only

__all__ = [
    "JointServo",
    "ServoTorque",
    "servo_columns",
    "servo_directions",
    "servo_torque",
    "servoed",
    "rigid_body_model",
    "LQGWeights",
    "Controller",
    "check_sample_time",
    "design_lqg",
    "design_dlqg",
    "discretize",
    "signal_names",
]


def check_sample_time(dt: Any, name: str = "dt") -> float:
    """Return ``dt`` as a float after checking it is a finite number > 0 [s].

    Raises
    ------
    FlexredTypeError
        ``dt`` is not a real number.
    NonFiniteError
        ``dt`` is NaN or infinite.
    FlexredValueError
        ``dt <= 0``.
    """
    if isinstance(dt, bool) or not isinstance(dt, numbers.Real):
        raise FlexredTypeError(f"{name} must be a real number of seconds, got {type(dt).__name__} {dt!r}")
    value = float(dt)
    if not math.isfinite(value):
        raise NonFiniteError(f"{name} must be a finite sample time > 0 [s], got {name}={value!r}")
    if value <= 0.0:
        raise FlexredValueError(f"{name} must be a sample time > 0 [s], got {name}={value!r}")
    return value


def signal_names(sys, kind: str) -> tuple[str, ...]:
    """The ``"inputs"`` or ``"outputs"`` labels of a ``control.StateSpace``."""
    labels = sys.input_labels if kind == "inputs" else sys.output_labels
    return tuple(str(label) for label in labels)


@dataclass(frozen=True)
class JointServo:
    r"""Collocated joint servo (the inner loop): :math:`u_j = v_j - k_p b_j^T q - k_d b_j^T (\dot q + n)`.

    ``b_j^T q`` is the coordinate the torque ``j`` does work on (the joint angle θ2, θ3 of the
    radial model; the motor angle ``q_i + d_i`` of an elastic joint), so the servoed arm
    :math:`M\ddot q + k_d B_s B_s^T \dot q + (K + k_p B_s B_s^T) q = B v` is passive and damped:
    every mode that moves a servoed joint gets damping, whatever the controller designed on a
    reduced model does. This is the margin that makes designs on reduced models safe on the full
    undamped plant. ``v`` is the torque the outer controller commands; ``u`` the torque the motors
    apply (``v`` plus the servo's part), which is what the closed-loop cost counts.

    Attributes
    ----------
    kp : float
        Joint stiffness gain >= 0 (torque / rad).
    kd : float
        Joint rate gain > 0 (torque s / rad).
    joints : tuple of str or None
        The servoed joints, by the model's coordinate (angle) names, e.g. ``("q2",)``; each is
        driven by the inputs whose generalized-force direction moves it. ``None``: every input
        is servoed (``B_s = B``).
    rate_noise : float or None
        Intensity [(rad/time unit)² · time unit] of the white noise ``n`` on the measured joint
        rate. ``None``: the design's measurement noise (``LQGWeights.measurement_noise``); ``0``:
        a noise-free rate measurement.
    """

    kp: float = 1.0
    kd: float = 3.0
    joints: tuple[str, ...] | None = None
    rate_noise: float | None = None

    def __post_init__(self) -> None:
        for name in ("kp", "kd"):
            value = getattr(self, name)
            if isinstance(value, bool) or not isinstance(value, numbers.Real) or not math.isfinite(value) or value < 0:
                raise FlexredValueError(f"servo gain {name} must be a finite number >= 0, got {name}={value!r}")
            object.__setattr__(self, name, float(value))
        if self.kd == 0:
            raise FlexredValueError("servo gain kd must be > 0 (the rate loop is what damps the flexible modes)")
        if self.joints is not None:
            joints = (self.joints,) if isinstance(self.joints, str) else tuple(self.joints)
            if not joints or not all(isinstance(j, str) and j for j in joints) or len(set(joints)) != len(joints):
                raise FlexredValueError(
                    f"servo joints must be distinct joint names, e.g. ('q2',), got joints={self.joints!r}"
                )
            object.__setattr__(self, "joints", joints)
        if self.rate_noise is not None:
            value = self.rate_noise
            if isinstance(value, bool) or not isinstance(value, numbers.Real) or not math.isfinite(value) or value < 0:
                raise FlexredValueError(
                    f"servo rate_noise must be a finite intensity >= 0 (or None), got rate_noise={value!r}"
                )
            object.__setattr__(self, "rate_noise", float(value))

    def describe(self) -> str:
        where = "" if self.joints is None else " on " + ", ".join(self.joints)
        return f"joint servo u = v - {self.kp:g} B^T q - {self.kd:g} B^T q'{where} (collocated, damps every joint-coupled mode)"

    def noise_intensity(self, weights: "LQGWeights") -> float:
        """The rate noise intensity used: :attr:`rate_noise`, or the design's measurement noise."""
        return weights.measurement_noise if self.rate_noise is None else self.rate_noise


def servo_columns(model, servo: JointServo) -> np.ndarray:
    """Indices of the inputs of ``model`` that ``servo`` closes (all of them when ``servo.joints`` is None).

    Raises
    ------
    FlexredValueError
        A joint that is not a coordinate of the model, or that no input moves (the message names
        the joint and the allowed names).
    """
    B = np.asarray(model.B, dtype=float)
    if servo.joints is None:
        return np.arange(B.shape[1])
    coordinates = tuple(model.coordinates)
    driven = [c for i, c in enumerate(coordinates) if np.any(B[i] != 0)]
    columns: list[int] = []
    for joint in servo.joints:
        if joint not in coordinates or joint not in driven:
            raise FlexredValueError(
                f"servo joints={servo.joints!r}: {joint!r} is not a joint an input acts on; allowed: {', '.join(driven)}"
            )
        columns += [j for j in np.flatnonzero(B[coordinates.index(joint)] != 0) if j not in columns]
    return np.array(sorted(columns), dtype=int)


def servoed(model, servo: JointServo):
    """The :class:`~flexred.models.second_order.SecondOrderModel` ``model`` with the inner loop ``servo`` closed."""
    import dataclasses

    Bs = np.asarray(model.B, dtype=float)[:, servo_columns(model, servo)]
    BBt = Bs @ Bs.T
    damping = np.asarray(model.damping, dtype=float) if getattr(model, "damping", None) is not None else 0.0
    # every other field (names, units, velocity and acceleration sensors) kept
    return dataclasses.replace(model, K=model.K + servo.kp * BBt, damping=damping + servo.kd * BBt)


@dataclass(frozen=True, eq=False)
class ServoTorque:
    r"""The torque the motors apply in the servoed arm, in its first-order state ``x = [q; q']``.

    .. math::

        u = v + T_x\, x + T_n\, n, \qquad \dot x = A_s x + B v + G_n n,

    ``v`` the outer controller's torque, ``n`` the white noise (intensity ``noise_intensity``) on
    the servoed joints' rate measurements, ``A_s`` the servoed arm (:func:`servoed`).

    Attributes
    ----------
    torque_state : ndarray (m, 2 n)
        ``T_x = -[k_p B_s^T, k_d B_s^T]`` in the rows of the servoed inputs (0 elsewhere).
    noise_torque : ndarray (m, s)
        ``T_n = -k_d`` in the rows of the ``s`` servoed inputs.
    noise_input : ndarray (2 n, s)
        ``G_n = [0; M^{-1} B T_n]``: how the rate noise enters the state.
    noise_intensity : float
        Intensity of ``n`` (0: noise-free rate measurement).
    """

    torque_state: np.ndarray
    noise_torque: np.ndarray
    noise_input: np.ndarray
    noise_intensity: float

    def __post_init__(self) -> None:
        for name in ("torque_state", "noise_torque", "noise_input"):
            object.__setattr__(self, name, read_only(np.asarray(getattr(self, name), dtype=float)))


def servo_torque(model, servo: JointServo, weights: "LQGWeights") -> ServoTorque:
    """The :class:`ServoTorque` of ``servo`` on the (unservoed) :class:`SecondOrderModel` ``model``."""
    B = np.asarray(model.B, dtype=float)
    n, m = B.shape
    columns = servo_columns(model, servo)
    Bs = B[:, columns]
    torque_state = np.zeros((m, 2 * n))
    torque_state[columns, :n] = -servo.kp * Bs.T
    torque_state[columns, n:] = -servo.kd * Bs.T
    noise_torque = np.zeros((m, columns.size))
    noise_torque[columns, np.arange(columns.size)] = -servo.kd
    noise_input = np.zeros((2 * n, columns.size))
    noise_input[n:] = np.linalg.solve(np.asarray(model.M, dtype=float), B @ noise_torque)
    return ServoTorque(torque_state, noise_torque, noise_input, servo.noise_intensity(weights))


def rigid_body_model(model):
    """The rigid-body part of ``model`` alone: Galerkin projection on the null space of ``K``.

    ``M_r = Φᵀ M Φ``, ``K_r = 0``, ``B_r = Φᵀ B``, ``C_r = C Φ`` with ``Φ`` the rigid-body modes
    (``K Φ = 0``): the model a controller "that ignores the flexibility" is designed on.
    """
    from flexred.models.second_order import SecondOrderModel

    w2, Phi = sla.eigh(np.asarray(model.K, float), np.asarray(model.M, float))
    rigid = Phi[:, : model.n_rigid]
    if rigid.shape[1] == 0:
        raise FlexredValueError("model has no rigid-body modes (K is positive definite)")
    red = project_second_order(rigid, M=model.M, B=model.B, C=model.C)
    return SecondOrderModel(
        red.M,
        np.zeros((rigid.shape[1],) * 2),
        red.B,
        red.C,
        inputs=model.inputs,
        outputs=model.outputs,
    )


@dataclass(frozen=True)
class LQGWeights:
    """Weights of the LQG / MPC designs, in named physical signals.

    Attributes
    ----------
    sensors : tuple of str
        Measured outputs (names of model outputs), e.g. the joint encoders ``("theta2", "theta3")``.
    output_weights : mapping str -> float
        ``W_y``: weight of each model output in the cost (1/unit²); outputs not named weigh 0.
    input_weight : float
        ``R = input_weight · I`` (1/torque unit²).
    process_noise : float
        ``W = process_noise · I``, intensity of the white torque disturbance (torque² s).
    measurement_noise : float
        ``V = measurement_noise · I``, intensity of the white sensor noise (unit² s).
    alpha : float
        Prescribed degree of stability [1/s], >= 0 (the margin; 0 = plain LQG).
    """

    sensors: tuple[str, ...] = ("theta2", "theta3")
    output_weights: Mapping[str, float] = field(
        default_factory=lambda: {"theta2": 1.0, "vbar_y2": 10.0, "theta3": 1.0, "vbar_y3": 10.0}
    )
    input_weight: float = 0.1
    process_noise: float = 1.0
    measurement_noise: float = 1e-2
    alpha: float = 0.0

    def __post_init__(self) -> None:
        if isinstance(self.sensors, str) or not all(isinstance(s, str) for s in self.sensors) or not self.sensors:
            raise FlexredTypeError(f"sensors must be a non-empty sequence of output names, got {self.sensors!r}")
        object.__setattr__(self, "sensors", tuple(self.sensors))
        if not isinstance(self.output_weights, Mapping):
            raise FlexredTypeError(f"output_weights must be a mapping name -> weight, got {self.output_weights!r}")
        weights = {}
        for key, value in self.output_weights.items():
            value = float(value)
            if not math.isfinite(value) or value < 0:
                raise FlexredValueError(f"output_weights[{key!r}] must be finite and >= 0, got {value!r}")
            weights[str(key)] = value
        object.__setattr__(self, "output_weights", weights)
        for name in ("input_weight", "process_noise", "measurement_noise"):
            value = getattr(self, name)
            if isinstance(value, bool) or not isinstance(value, numbers.Real) or not math.isfinite(value) or value <= 0:
                raise FlexredValueError(f"{name} must be a finite number > 0, got {name}={value!r}")
            object.__setattr__(self, name, float(value))
        if (
            isinstance(self.alpha, bool)
            or not isinstance(self.alpha, numbers.Real)
            or not math.isfinite(self.alpha)
            or self.alpha < 0
        ):
            raise FlexredValueError(f"alpha must be a finite number >= 0 [1/s], got alpha={self.alpha!r}")
        object.__setattr__(self, "alpha", float(self.alpha))

    def margin(self) -> str:
        """One line naming the design margin."""
        if self.alpha > 0:
            return f"prescribed degree of stability alpha={self.alpha:g} 1/s (Re s < -alpha on the design model)"
        return "none (plain LQG: only the closed-loop poles of the design model are guaranteed stable)"

    # --- matrices in the signals of a model --------------------------------------------------
    def output_weight_vector(self, outputs: tuple[str, ...]) -> np.ndarray:
        unknown = sorted(set(self.output_weights) - set(outputs))
        if unknown:
            raise FlexredValueError(
                f"output_weights names {unknown} are not outputs of the model; outputs: {list(outputs)}"
            )
        return np.array([self.output_weights.get(name, 0.0) for name in outputs])

    def sensor_rows(self, outputs: tuple[str, ...]) -> np.ndarray:
        missing = [s for s in self.sensors if s not in outputs]
        if missing:
            raise FlexredValueError(f"sensors {missing} are not outputs of the model; outputs: {list(outputs)}")
        return np.array([outputs.index(s) for s in self.sensors], dtype=int)

    def as_dict(self) -> dict:
        return {
            "sensors": list(self.sensors),
            "output_weights": dict(self.output_weights),
            "input_weight": self.input_weight,
            "process_noise": self.process_noise,
            "measurement_noise": self.measurement_noise,
            "alpha": self.alpha,
        }


@dataclass(frozen=True, eq=False)
class Controller:
    r"""A linear output-feedback controller, continuous or discrete.

    .. math::

        \dot x_k\ (\text{or } x_k[t+1]) = A x_k + B y_m, \qquad u = C x_k + D y_m .

    Attributes
    ----------
    A : ndarray (k, k)
    B : ndarray (k, len(inputs))
    C : ndarray (len(outputs), k)
    D : ndarray (len(outputs), len(inputs))
    dt : float or None
        Sample time [s]; None for a continuous-time controller.
    inputs : tuple of str
        The measured signals it reads (plant output names).
    outputs : tuple of str
        The signals it drives (plant input names, the joint torques).
    design : str
        ``"lqg"``, ``"dlqg"`` or ``"mpc"`` (the unconstrained MPC law with its observer).
    weights : LQGWeights
        The weights it was designed with (also define the closed-loop cost).
    """

    A: np.ndarray
    B: np.ndarray
    C: np.ndarray
    D: np.ndarray
    dt: float | None
    inputs: tuple[str, ...]
    outputs: tuple[str, ...]
    design: str
    weights: LQGWeights

    def __post_init__(self) -> None:
        A, B, C, D = (np.atleast_2d(np.asarray(getattr(self, n), dtype=float)) for n in "ABCD")
        k = A.shape[0]
        if (
            A.shape != (k, k)
            or B.shape != (k, len(self.inputs))
            or C.shape != (len(self.outputs), k)
            or D.shape != (len(self.outputs), len(self.inputs))
        ):
            raise DimensionError(
                f"controller matrices do not fit together or with its {len(self.inputs)} inputs and "
                f"{len(self.outputs)} outputs: A {A.shape}, B {B.shape}, C {C.shape}, D {D.shape}"
            )
        for n, X in zip("ABCD", (A, B, C, D)):
            if not np.isfinite(X).all():
                raise NonFiniteError(f"controller matrix {n} contains NaN or infinity")
            object.__setattr__(self, n, read_only(X))
        if self.dt is not None:
            object.__setattr__(self, "dt", check_sample_time(self.dt))
        object.__setattr__(self, "inputs", tuple(self.inputs))
        object.__setattr__(self, "outputs", tuple(self.outputs))

    @property
    def n_states(self) -> int:
        return self.A.shape[0]

    @property
    def margin(self) -> str:
        return self.weights.margin()

    def to_statespace(self):
        """The controller as a ``control.StateSpace`` (``dt`` = its sample time, 0 if continuous)."""
        import control

        return control.ss(
            self.A,
            self.B,
            self.C,
            self.D,
            0 if self.dt is None else self.dt,
            inputs=list(self.inputs),
            outputs=list(self.outputs),
        )


def _plant_arrays(plant):
    import control

    if not isinstance(plant, control.StateSpace):
        raise FlexredTypeError(f"plant must be a control.StateSpace with named signals, got {type(plant).__name__}")
    if not plant.isctime():
        raise FlexredValueError(f"plant must be a continuous-time model, got dt={plant.dt!r}")
    return (
        np.asarray(plant.A, float),
        np.asarray(plant.B, float),
        np.asarray(plant.C, float),
        np.asarray(plant.D, float),
        signal_names(plant, "inputs"),
        signal_names(plant, "outputs"),
    )


def discretize(A: np.ndarray, B: np.ndarray, dt: float) -> tuple[np.ndarray, np.ndarray]:
    """Zero-order-hold discretization ``(A_d, B_d)`` at sample time ``dt`` [s] (matrix exponential)."""
    dt = check_sample_time(dt)
    n, m = B.shape
    block = np.zeros((n + m, n + m))
    block[:n, :n] = A
    block[:n, n:] = B
    E = sla.expm(block * dt)
    return E[:n, :n], E[:n, n:]


def stabilizing_riccati(solver, A, B, Q, R, what: str, S=None):
    """Stabilizing Riccati solution by scipy (QZ); SLICOT (python-control ``care``/``dare``) when QZ
    reordering fails, as it does for the repeated rigid-body eigenvalues scaled by ``e^{alpha dt}``.
    ``S``: the cross term ``2 xᵀ S u`` of the cost (None: none)."""
    try:
        X = solver(A, B, Q, R) if S is None else solver(A, B, Q, R, s=S)
    except (np.linalg.LinAlgError, ValueError) as first:
        import control

        fallback = control.dare if solver is sla.solve_discrete_are else control.care
        try:
            X = np.asarray((fallback(A, B, Q, R) if S is None else fallback(A, B, Q, R, S))[0], dtype=float)
        except Exception as exc:  # slycot raises its own error types
            raise FlexredValueError(
                f"{what}: the Riccati equation has no stabilizing solution (scipy: {first}; SLICOT: {exc})"
            ) from exc
    return (X + X.T) / 2


def design_lqg(plant, weights: LQGWeights | None = None, servo: ServoTorque | None = None) -> Controller:
    r"""Continuous-time LQG (Kalman filter + LQR) on ``plant``, with the margin ``weights.alpha``.

    Parameters
    ----------
    plant : control.StateSpace
        Continuous-time design model (full or reduced) with output labels containing
        ``weights.sensors`` and the weighted outputs.
    weights : LQGWeights, optional
    servo : ServoTorque, optional
        For ``plant`` the full servoed arm (state ``[q; q']``): the regulator weighs the applied
        torque ``v + T_x x`` (``Q + T_xᵀ R T_x`` and the cross term ``T_xᵀ R``) and the filter
        knows the rate noise (``W B Bᵀ + N G_n G_nᵀ``), so with ``alpha = 0`` the design is the
        optimal one for the cost of :func:`~flexred.reduction.control.closedloop.close_loop`.

    Returns
    -------
    Controller
        ``dt=None``, ``design="lqg"``; reads ``weights.sensors``, drives the plant's inputs;
        ``A = A_p - B_p K - L (C_m - D_m K)``, ``B = L``, ``C = -K``, ``D = 0``.

    Raises
    ------
    FlexredTypeError, FlexredValueError
        Plant not a continuous StateSpace; unknown signal names; no stabilizing Riccati solution.
    """
    weights = weights or LQGWeights()
    A, B, C, D, inputs, outputs = _plant_arrays(plant)
    n, m = B.shape
    rows = weights.sensor_rows(outputs)
    wy = weights.output_weight_vector(outputs)
    Cz = np.sqrt(wy)[:, None] * C
    Cm, Dm = C[rows], D[rows]
    shifted = A + weights.alpha * np.eye(n)
    R = weights.input_weight * np.eye(m)
    V = weights.measurement_noise * np.eye(rows.size)
    Q, W = Cz.T @ Cz, weights.process_noise * B @ B.T
    if servo is None:
        X = stabilizing_riccati(sla.solve_continuous_are, shifted, B, Q, R, "LQR")
        K = np.linalg.solve(R, B.T @ X)
    else:
        if servo.torque_state.shape != (m, n):
            raise DimensionError(f"servo torque has shape {servo.torque_state.shape}; the plant needs ({m}, {n})")
        S = servo.torque_state.T @ R
        X = stabilizing_riccati(
            sla.solve_continuous_are, shifted, B, Q + servo.torque_state.T @ R @ servo.torque_state, R, "LQR", S=S
        )
        K = np.linalg.solve(R, B.T @ X + S.T)
        W = W + servo.noise_intensity * servo.noise_input @ servo.noise_input.T
    Y = stabilizing_riccati(sla.solve_continuous_are, shifted.T, Cm.T, W, V, "Kalman filter")
    L = Y @ Cm.T / weights.measurement_noise
    Ak = A - B @ K - L @ (Cm - Dm @ K)
    return Controller(Ak, L, -K, np.zeros((m, rows.size)), None, weights.sensors, inputs, "lqg", weights)


def discrete_lqg_gains(plant, weights: LQGWeights, dt: float, servo: ServoTorque | None = None):
    """``(A_d, B_d, C_m, D_m, K, L, P)`` of the discrete LQG (predictor form) at sample time ``dt``.

    ``P`` is the regulator's Riccati solution (the MPC's terminal cost). Costs are the
    continuous ones sampled: ``Q_d = Q dt``, ``R_d = R dt``, ``W_d = B_d W B_d^T / dt``, ``V_d = V / dt``;
    with ``servo`` (the full servoed arm) also the applied torque's ``T_xᵀ R T_x dt``, the cross
    term ``T_xᵀ R dt`` and the rate noise ``G_d N G_dᵀ / dt``, as :func:`design_lqg`.
    """
    dt = check_sample_time(dt)
    A, B, C, D, inputs, outputs = _plant_arrays(plant)
    n, m = B.shape
    rows = weights.sensor_rows(outputs)
    wy = weights.output_weight_vector(outputs)
    Cz = np.sqrt(wy)[:, None] * C
    Cm, Dm = C[rows], D[rows]
    Ad, Bd = discretize(A, B, dt)
    rho = math.exp(weights.alpha * dt)
    Qd = Cz.T @ Cz * dt
    Rd = weights.input_weight * dt * np.eye(m)
    Wd = weights.process_noise * Bd @ Bd.T / dt
    Vd = weights.measurement_noise / dt * np.eye(rows.size)
    if servo is None:
        P = stabilizing_riccati(sla.solve_discrete_are, rho * Ad, rho * Bd, Qd, Rd, "discrete LQR")
        K = np.linalg.solve(Rd + (rho * Bd).T @ P @ (rho * Bd), (rho * Bd).T @ P @ (rho * Ad))
    else:
        if servo.torque_state.shape != (m, n):
            raise DimensionError(f"servo torque has shape {servo.torque_state.shape}; the plant needs ({m}, {n})")
        Tx = servo.torque_state
        Sd = Tx.T @ Rd
        P = stabilizing_riccati(
            sla.solve_discrete_are, rho * Ad, rho * Bd, Qd + Tx.T @ Rd @ Tx, Rd, "discrete LQR", S=Sd
        )
        K = np.linalg.solve(Rd + (rho * Bd).T @ P @ (rho * Bd), (rho * Bd).T @ P @ (rho * Ad) + Sd.T)
        Gd = discretize(A, servo.noise_input, dt)[1]
        Wd = Wd + servo.noise_intensity * Gd @ Gd.T / dt
    Y = stabilizing_riccati(sla.solve_discrete_are, (rho * Ad).T, rho * Cm.T, Wd, Vd, "discrete Kalman filter")
    L = Ad @ Y @ Cm.T @ np.linalg.inv(Cm @ Y @ Cm.T + Vd)
    return Ad, Bd, Cm, Dm, K, L, P


def design_dlqg(
    plant, weights: LQGWeights | None = None, dt: float = 0.05, servo: ServoTorque | None = None
) -> Controller:
    r"""Discrete-time LQG at sample time ``dt`` (ZOH), predictor-form observer, margin ``alpha``.

    .. math::

        x_k[t+1] = (A_d - B_d K - L (C_m - D_m K))\, x_k[t] + L\, y_m[t], \qquad u[t] = -K x_k[t]

    (a one-sample predictor: ``u[t]`` needs only measurements up to ``t - 1``). With ``alpha > 0``
    every closed-loop pole of the design model has ``|z| < exp(-alpha dt)``. ``servo``: for the full
    servoed arm, the applied torque and the rate noise in the design (:func:`discrete_lqg_gains`).

    Raises
    ------
    FlexredValueError, NonFiniteError, FlexredTypeError
        ``dt <= 0``, NaN or not a number; as :func:`design_lqg`.
    """
    weights = weights or LQGWeights()
    dt = check_sample_time(dt)
    Ad, Bd, Cm, Dm, K, L, _ = discrete_lqg_gains(plant, weights, dt, servo)
    Ak = Ad - Bd @ K - L @ (Cm - Dm @ K)
    return Controller(
        Ak,
        L,
        -K,
        np.zeros((K.shape[0], Cm.shape[0])),
        dt,
        weights.sensors,
        signal_names(plant, "inputs"),
        "dlqg",
        weights,
    )


def servo_directions(model, servo: JointServo) -> dict[str, dict[str, float]]:
    """What the servo of each servoed input measures: input name -> {coordinate: coefficient} (its
    column of ``B``, the generalized-force direction, so ``b^T q`` is the collocated coordinate), for
    :func:`flexred.reduction.control.slew.nonlinear_slew` on a plant with the same coordinate names."""
    B = np.asarray(model.B, dtype=float)
    return {
        model.inputs[j]: {c: float(B[i, j]) for i, c in enumerate(model.coordinates) if B[i, j] != 0}
        for j in servo_columns(model, servo)
    }
