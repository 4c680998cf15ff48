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
from flexred.reduction.result import read_only

__all__ = ["JointServo", "servoed", "rigid_body_model", "LQGWeights", "Controller", "check_sample_time", "design_lqg", "design_dlqg", "discretize", "signal_names"]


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
    r"""Collocated joint servo (the inner loop): :math:`u = v - k_p B^T q - k_d B^T \dot q`.

    ``B^T q`` are the coordinates the torques act on (the joint angles θ2, θ3 of the radial model),
    so the servoed arm :math:`M\ddot q + k_d B B^T \dot q + (K + k_p B B^T) q = B v` is passive
    and damped: every mode that moves a joint gets damping, whatever the controller designed on a
    reduced model does. This is the margin that makes designs on reduced models safe on the full
    undamped plant. Joint rates are assumed measured (tachometers or a fast differentiating
    servo drive), noise-free; ``v`` is the torque the outer controller commands.

    Attributes
    ----------
    kp : float
        Joint stiffness gain >= 0 (torque / rad).
    kd : float
        Joint rate gain > 0 (torque s / rad).
    """

    kp: float = 1.0
    kd: float = 3.0

    def __post_init__(self) -> None:
        for name in ("kp", "kd"):
            value = getattr(self, name)
            if isinstance(value, bool) or not isinstance(value, numbers.Real) or not math.isfinite(value) or value < 0:
                raise FlexredValueError(f"servo gain {name} must be a finite number >= 0, got {name}={value!r}")
            object.__setattr__(self, name, float(value))
        if self.kd == 0:
            raise FlexredValueError("servo gain kd must be > 0 (the rate loop is what damps the flexible modes)")

    def describe(self) -> str:
        return f"joint servo u = v - {self.kp:g} B^T q - {self.kd:g} B^T q' (collocated, damps every joint-coupled mode)"


def servoed(model, servo: JointServo):
    """The :class:`~flexred.models.second_order.SecondOrderModel` ``model`` with the inner loop ``servo`` closed."""
    from flexred.models.second_order import SecondOrderModel

    B = np.asarray(model.B, dtype=float)
    BBt = B @ B.T
    damping = np.asarray(model.damping, dtype=float) if getattr(model, "damping", None) is not None else 0.0
    return SecondOrderModel(model.M, model.K + servo.kp * BBt, model.B, model.C, coordinates=model.coordinates,
                            inputs=model.inputs, outputs=model.outputs, damping=damping + servo.kd * BBt)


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
    sym = lambda X: (X + X.T) / 2  # noqa: E731
    return SecondOrderModel(sym(rigid.T @ model.M @ rigid), np.zeros((rigid.shape[1],) * 2), rigid.T @ model.B,
                            model.C @ rigid, inputs=model.inputs, outputs=model.outputs)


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
        default_factory=lambda: {"theta2": 1.0, "vbar_y2": 10.0, "theta3": 1.0, "vbar_y3": 10.0})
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
        if isinstance(self.alpha, bool) or not isinstance(self.alpha, numbers.Real) or not math.isfinite(self.alpha) or self.alpha < 0:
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
            raise FlexredValueError(f"output_weights names {unknown} are not outputs of the model; outputs: {list(outputs)}")
        return np.array([self.output_weights.get(name, 0.0) for name in outputs])

    def sensor_rows(self, outputs: tuple[str, ...]) -> np.ndarray:
        missing = [s for s in self.sensors if s not in outputs]
        if missing:
            raise FlexredValueError(f"sensors {missing} are not outputs of the model; outputs: {list(outputs)}")
        return np.array([outputs.index(s) for s in self.sensors], dtype=int)

    def as_dict(self) -> dict:
        return {"sensors": list(self.sensors), "output_weights": dict(self.output_weights),
                "input_weight": self.input_weight, "process_noise": self.process_noise,
                "measurement_noise": self.measurement_noise, "alpha": self.alpha}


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
        if A.shape != (k, k) or B.shape != (k, len(self.inputs)) or C.shape != (len(self.outputs), k) \
                or D.shape != (len(self.outputs), len(self.inputs)):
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

        return control.ss(self.A, self.B, self.C, self.D, 0 if self.dt is None else self.dt,
                          inputs=list(self.inputs), outputs=list(self.outputs))


def _plant_arrays(plant):
    import control

    if not isinstance(plant, control.StateSpace):
        raise FlexredTypeError(f"plant must be a control.StateSpace with named signals, got {type(plant).__name__}")
    if not plant.isctime():
        raise FlexredValueError(f"plant must be a continuous-time model, got dt={plant.dt!r}")
    return (np.asarray(plant.A, float), np.asarray(plant.B, float), np.asarray(plant.C, float),
            np.asarray(plant.D, float), signal_names(plant, "inputs"), signal_names(plant, "outputs"))


def discretize(A: np.ndarray, B: np.ndarray, dt: float) -> tuple[np.ndarray, np.ndarray]:
    """Zero-order-hold discretization ``(A_d, B_d)`` at sample time ``dt`` [s] (matrix exponential)."""
    dt = check_sample_time(dt)
    n, m = B.shape
    block = np.zeros((n + m, n + m))
    block[:n, :n] = A
    block[:n, n:] = B
    E = sla.expm(block * dt)
    return E[:n, :n], E[:n, n:]


def _riccati(solver, A, B, Q, R, what: str):
    """Stabilizing Riccati solution by scipy (QZ); SLICOT (python-control ``care``/``dare``) when QZ
    reordering fails, as it does for the repeated rigid-body eigenvalues scaled by ``e^{alpha dt}``."""
    try:
        X = solver(A, B, Q, R)
    except (np.linalg.LinAlgError, ValueError) as first:
        import control

        fallback = control.dare if solver is sla.solve_discrete_are else control.care
        try:
            X = np.asarray(fallback(A, B, Q, R)[0], dtype=float)
        except Exception as exc:  # slycot raises its own error types
            raise FlexredValueError(
                f"{what}: the Riccati equation has no stabilizing solution (scipy: {first}; SLICOT: {exc})"
            ) from exc
    return (X + X.T) / 2


def design_lqg(plant, weights: LQGWeights | None = None) -> Controller:
    r"""Continuous-time LQG (Kalman filter + LQR) on ``plant``, with the margin ``weights.alpha``.

    Parameters
    ----------
    plant : control.StateSpace
        Continuous-time design model (full or reduced) with output labels containing
        ``weights.sensors`` and the weighted outputs.
    weights : LQGWeights, optional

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
    X = _riccati(sla.solve_continuous_are, shifted, B, Cz.T @ Cz, R, "LQR")
    Y = _riccati(sla.solve_continuous_are, shifted.T, Cm.T, weights.process_noise * B @ B.T, V, "Kalman filter")
    K = np.linalg.solve(R, B.T @ X)
    L = Y @ Cm.T / weights.measurement_noise
    Ak = A - B @ K - L @ (Cm - Dm @ K)
    return Controller(Ak, L, -K, np.zeros((m, rows.size)), None, weights.sensors, inputs, "lqg", weights)


def discrete_lqg_gains(plant, weights: LQGWeights, dt: float):
    """``(A_d, B_d, C_m, D_m, K, L, P)`` of the discrete LQG (predictor form) at sample time ``dt``.

    ``P`` is the regulator's Riccati solution (the MPC's terminal cost). Costs are the
    continuous ones sampled: ``Q_d = Q dt``, ``R_d = R dt``, ``W_d = B_d W B_d^T / dt``, ``V_d = V / dt``.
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
    P = _riccati(sla.solve_discrete_are, rho * Ad, rho * Bd, Qd, Rd, "discrete LQR")
    K = np.linalg.solve(Rd + (rho * Bd).T @ P @ (rho * Bd), (rho * Bd).T @ P @ (rho * Ad))
    Y = _riccati(sla.solve_discrete_are, (rho * Ad).T, rho * Cm.T, Wd, Vd, "discrete Kalman filter")
    L = Ad @ Y @ Cm.T @ np.linalg.inv(Cm @ Y @ Cm.T + Vd)
    return Ad, Bd, Cm, Dm, K, L, P


def design_dlqg(plant, weights: LQGWeights | None = None, dt: float = 0.05) -> Controller:
    r"""Discrete-time LQG at sample time ``dt`` (ZOH), predictor-form observer, margin ``alpha``.

    .. math::

        x_k[t+1] = (A_d - B_d K - L (C_m - D_m K))\, x_k[t] + L\, y_m[t], \qquad u[t] = -K x_k[t]

    (a one-sample predictor: ``u[t]`` needs only measurements up to ``t - 1``). With ``alpha > 0``
    every closed-loop pole of the design model has ``|z| < exp(-alpha dt)``.

    Raises
    ------
    FlexredValueError, NonFiniteError, FlexredTypeError
        ``dt <= 0``, NaN or not a number; as :func:`design_lqg`.
    """
    weights = weights or LQGWeights()
    dt = check_sample_time(dt)
    Ad, Bd, Cm, Dm, K, L, _ = discrete_lqg_gains(plant, weights, dt)
    Ak = Ad - Bd @ K - L @ (Cm - Dm @ K)
    return Controller(Ak, L, -K, np.zeros((K.shape[0], Cm.shape[0])), dt, weights.sensors,
                      signal_names(plant, "inputs"), "dlqg", weights)
