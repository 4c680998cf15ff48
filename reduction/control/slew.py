"""A point-to-point slew of the sampled full linear model under an MPC (with its observer).

The model is linearized at the *target* configuration; the slew is its response to the initial
joint-angle offset ``start - target`` (all other states at rest), the MPC regulating the deviation
to zero. The plant is the exact zero-order-hold sampling of the full model (no reduction); the MPC
and its observer run on their own (reduced) design model.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from flexred.models.errors import FlexredValueError, NonFiniteError
from flexred.models.solver_calls import solver_call
from flexred.reduction.control.design import discretize, signal_names
from flexred.reduction.control.mpc import MPC

__all__ = ["SlewResult", "linear_slew", "NonlinearSlewResult", "nonlinear_slew", "RADIAL_ANGLE_BOX"]


@dataclass(frozen=True, eq=False)
class SlewResult:
    """Sampled slew.

    Attributes
    ----------
    time : ndarray (k,)
        [s]
    outputs : dict str -> ndarray (k,)
        Every plant output by name, deviation from the target configuration (angles [rad],
        tip deflections in the model's units).
    torques : dict str -> ndarray (k,)
        Applied torque per input name (held over each sample).
    """

    time: np.ndarray
    outputs: dict
    torques: dict

    def max_abs(self, name: str, after: float = 0.0) -> float:
        """``max |outputs[name]|`` over ``time >= after``."""
        return float(np.abs(self.outputs[name][self.time >= after]).max())


def linear_slew(plant, mpc: MPC, offset: dict, duration: float) -> SlewResult:
    """Simulate the sampled ``plant`` under ``mpc`` from the joint offsets ``offset`` [rad].

    Parameters
    ----------
    plant : control.StateSpace
        Full continuous-time model at the target configuration, state ``[q; q']`` with state
        labels naming ``q`` (as ``SecondOrderModel.to_statespace``).
    mpc : MPC
    offset : dict str -> float
        Initial deviation of coordinates from the target [rad], e.g. ``{"theta3": -pi/2}``.
    duration : float
        [s], > 0.

    Raises
    ------
    FlexredValueError
        Unknown coordinate names, duration <= 0.
    NonFiniteError
        The trajectory left the finite numbers (the message gives the time and the state).
    """
    if not duration > 0:
        raise FlexredValueError(f"duration must be > 0 [s], got duration={duration!r}")
    states = [str(s) for s in plant.state_labels]
    x = np.zeros(len(states))
    for name, value in offset.items():
        if name not in states:
            raise FlexredValueError(f"offset names {name!r}, not a coordinate of the plant; coordinates: {states}")
        x[states.index(name)] = float(value)
    Ad, Bd = discretize(np.asarray(plant.A, float), np.asarray(plant.B, float), mpc.dt)
    C = np.asarray(plant.C, float)
    outputs = signal_names(plant, "outputs")
    rows = [outputs.index(s) for s in mpc.inputs]
    steps = int(round(duration / mpc.dt))
    xhat = np.zeros(mpc.n_states)
    ys, us = [], []
    for k in range(steps + 1):
        y = C @ x
        if not (np.isfinite(x).all() and np.isfinite(xhat).all()):
            raise NonFiniteError(f"the slew diverged at t = {k * mpc.dt:.4g} s: state {x.tolist()}")
        u = mpc.control(xhat)
        ys.append(y)
        us.append(u)
        xhat = mpc.observe(xhat, y[rows], u)
        x = Ad @ x + Bd @ u
    time = mpc.dt * np.arange(steps + 1)
    ys, us = np.array(ys), np.array(us)
    return SlewResult(time, {n: ys[:, i] for i, n in enumerate(outputs)},
                      {n: us[:, i] for i, n in enumerate(mpc.outputs)})


# ---------------------------------------------------------------------------------------------
# the nonlinear plant in the loop

#: The angle box [deg] of the report's radial model: the ranges its sweeps cover (θ2 0..90°,
#: θ3 0..180°); a slew must start and end inside it (the controllers were checked there).
RADIAL_ANGLE_BOX = {"theta1": (0.0, 0.0), "theta2": (0.0, 90.0), "theta3": (0.0, 180.0)}

#: Torque names of the linear (normalized) models -> inputs of the nonlinear plant
#: (with DEFAULT_PHYSICAL, m3 = l3 = Kb3 = 1, the plant's torques are the normalized torques).
DEFAULT_INPUT_MAP = {"taubar1": "tau1", "taubar2": "tau2", "taubar3": "tau3"}


@dataclass(frozen=True, eq=False)
class NonlinearSlewResult:
    """A slew of the nonlinear plant under a sampled controller.

    Attributes
    ----------
    time : ndarray (k,)
        Sample times [s] (normalized time with the default parameters).
    coordinates : dict str -> ndarray (k,)
        The plant's retained coordinates (angles [rad], deflections v̄ [units of ℓ3]) at the samples.
    torques : dict str -> ndarray (k - 1,)
        Total joint torque (outer controller + servo) at the start of each sample interval.
    start_deg, target_deg : ndarray (3,)
    stable : bool
        The stability verdict of :func:`nonlinear_slew`.
    max_tip_deflection : float
        ``max |v̄_y3|`` over the slew (the tip of link 3, units of ℓ3).
    final_joint_error_deg : float
        ``max_j |θ_j - target_j|`` at the last sample [deg].
    """

    time: np.ndarray
    coordinates: dict
    torques: dict
    start_deg: np.ndarray
    target_deg: np.ndarray
    stable: bool
    max_tip_deflection: float
    final_joint_error_deg: float


def _check_box(angles_deg: np.ndarray, box: dict, name: str) -> None:
    for axis, value in zip(("theta1", "theta2", "theta3"), angles_deg):
        lo, hi = box.get(axis, (-np.inf, np.inf))
        if not (lo - 1e-9 <= value <= hi + 1e-9):
            raise FlexredValueError(
                f"{name} {axis}={value:g} deg is outside the model's angle box [{lo:g}, {hi:g}] deg "
                f"(the range the controllers were checked on)"
            )


def minimum_jerk(tau):
    """``(s, ds/dτ)`` of the minimum-jerk profile ``s = 10τ³ - 15τ⁴ + 6τ⁵`` on ``τ`` clipped to [0, 1]."""
    import casadi

    if isinstance(tau, (casadi.SX, casadi.MX)):
        tau = casadi.fmin(casadi.fmax(tau, 0.0), 1.0)
    else:
        tau = np.clip(tau, 0.0, 1.0)
    return 10 * tau**3 - 15 * tau**4 + 6 * tau**5, 30 * tau**2 - 60 * tau**3 + 30 * tau**4


def _servo_integrator(plant, servo, start_rad, target_rad, joints, ramp: float, rtol: float, atol: float,
                      max_steps: int):
    """CVODES over one sample: ``x' = f(x, v + u_servo(x, t))``, the servo continuous, ``v`` held.

    The servo tracks the minimum-jerk reference from ``start_rad`` to ``target_rad`` in ``ramp`` s;
    at most ``max_steps`` CVODES steps per sample.
    """
    import casadi

    from flexred.models.nonlinear import cvodes_options

    n = plant.n
    f = plant.ode_function
    if not f.is_a("SXFunction"):
        f = f.expand()
    x = casadi.SX.sym("x", 2 * n)
    v = casadi.SX.sym("v", len(plant.inputs))
    h = casadi.SX.sym("h")
    t0 = casadi.SX.sym("t0")
    t = casadi.SX.sym("t")  # integrator time on [0, 1]: real time t0 + h t
    u = v
    if servo is not None:
        sr, dsr = minimum_jerk((t0 + h * t) / ramp) if ramp > 0 else (1.0, 0.0)
        corrections = [0] * len(plant.inputs)
        for i_in, i_coord in joints:
            delta = float(target_rad[i_coord] - start_rad[i_coord])
            ref, dref = float(start_rad[i_coord]) + delta * sr, (delta * dsr / ramp if ramp > 0 else 0.0)
            corrections[i_in] = -servo.kp * (x[i_coord] - ref) - servo.kd * (x[n + i_coord] - dref)
        u = v + casadi.vertcat(*corrections)
    ode = h * f(x, u, plant.parameters)
    opts = cvodes_options(rtol, atol, max_steps)
    F = casadi.integrator("slew_step", "cvodes", {"x": x, "t": t, "p": casadi.vertcat(v, h, t0), "ode": ode}, 0.0, 1.0, opts)
    torque = casadi.Function("torque", [x, v, t0, h, t], [u])
    return F, torque


def nonlinear_slew(plant, controller, *, start_deg, target_deg, duration: float, ramp: float = 0.0,
                   servo=None, dt: float | None = None,
                   angle_box: dict | None = None, input_map: dict | None = None, rtol: float = 1e-8,
                   atol: float = 1e-10) -> NonlinearSlewResult:
    """Slew the nonlinear plant from ``start_deg`` to ``target_deg`` under a sampled controller.

    The controller was designed on a linear model at the *target* configuration and regulates
    the deviation from it: it reads the measured joint angles minus their targets (its
    ``inputs``, coordinates of the plant) and commands torques (its ``outputs``, mapped to the
    plant's inputs by ``input_map``). With ``servo`` the collocated joint servo
    ``u = v - kp (θ_j - θ_j*) - kd θ̇_j`` runs in continuous time inside the integration.

    Parameters
    ----------
    plant : flexred.models.nonlinear.NonlinearPlant
    controller : MPC or Controller
        An :class:`~flexred.reduction.control.mpc.MPC` (solves its QP each sample), a discrete
        :class:`~flexred.reduction.control.design.Controller`, or a continuous one (run as a
        sampled controller at ``dt``: its state equation integrated exactly over each sample
        with the measurement held).
    start_deg, target_deg : (3,) floats
        θ1, θ2, θ3 [deg] at rest at the start, and the target.
    duration : float
        [s] > 0.
    ramp : float, optional
        Duration [s] of the minimum-jerk reference from start to target (0: a step). The servo
        tracks it, and the controller reads the joint angles minus the reference.
    servo : JointServo, optional
    dt : float, optional
        Sample time [s] (default the controller's; required for a continuous controller).
    angle_box : dict, optional
        ``name -> (lo, hi)`` [deg]; default :data:`RADIAL_ANGLE_BOX`.
    input_map : dict, optional
        Controller output name -> plant input name (default :data:`DEFAULT_INPUT_MAP`).

    Returns
    -------
    NonlinearSlewResult
        ``stable``: no integration failure, the final joint error below 2 % of the slew, and
        the tip-deflection amplitude over the last 20 % of the horizon below 20 % of its maximum.

    Raises
    ------
    FlexredValueError
        Start or target outside the angle box; names that do not map; bad ``duration``/``dt``.
    IntegrationError
        The integrator failed (the message gives the time and the state); never a NaN trajectory.
    KeyboardInterrupt
        SIGINT during an integration or a QP solve (never turned into an ``IntegrationError``).
    """
    from flexred.models.angles import finite_angles
    from flexred.models.errors import IntegrationError
    from flexred.models.nonlinear import integration_failure_detail, step_budget
    from flexred.reduction.control.design import Controller, check_sample_time, discretize

    box = RADIAL_ANGLE_BOX if angle_box is None else angle_box
    start = finite_angles(start_deg, "start_deg", "deg").reshape(-1)
    target = finite_angles(target_deg, "target_deg", "deg").reshape(-1)
    if start.shape != (3,) or target.shape != (3,):
        raise FlexredValueError(f"start_deg and target_deg must be 3 angles [deg], got {start_deg!r}, {target_deg!r}")
    _check_box(start, box, "start_deg")
    _check_box(target, box, "target_deg")
    if not (isinstance(duration, (int, float)) and np.isfinite(duration) and duration > 0):
        raise FlexredValueError(f"duration must be a finite number > 0 [s], got duration={duration!r}")
    mapping = DEFAULT_INPUT_MAP if input_map is None else input_map
    is_mpc = isinstance(controller, MPC)
    if not is_mpc and not isinstance(controller, Controller):
        raise FlexredValueError(f"controller must be an MPC or a Controller, got {type(controller).__name__}")
    if dt is None:
        dt = controller.dt
    if dt is None:
        raise FlexredValueError("dt is required to run a continuous-time controller as a sampled one")
    dt = check_sample_time(dt)
    if controller.dt is not None and abs(dt - controller.dt) > 1e-12 * dt:
        raise FlexredValueError(f"dt={dt!r} differs from the controller's sample time {controller.dt!r}")
    coords = list(plant.coordinates)
    missing = [s for s in controller.inputs if s not in coords]
    unmapped = [s for s in controller.outputs if mapping.get(s) not in plant.inputs]
    if missing or unmapped:
        raise FlexredValueError(
            f"controller signals do not fit the plant: reads {list(controller.inputs)} (plant coordinates {coords}), "
            f"drives {list(controller.outputs)} (mapped by {mapping} to plant inputs {list(plant.inputs)})"
        )
    sensor_index = [coords.index(s) for s in controller.inputs]
    out_index = [list(plant.inputs).index(mapping[s]) for s in controller.outputs]
    # collocated joints: the torque tau_j acts on theta_j
    joints = [(list(plant.inputs).index(mapping[s]), coords.index("theta" + mapping[s][-1])) for s in controller.outputs]
    x = plant.rest_state(np.radians(start))
    target_rad = plant.rest_state(np.radians(target))
    if not (isinstance(ramp, (int, float)) and np.isfinite(ramp) and 0 <= ramp):
        raise FlexredValueError(f"ramp must be a finite duration >= 0 [s], got ramp={ramp!r}")
    start_rad = x.copy()
    budget = step_budget(dt)
    F, torque_fn = _servo_integrator(plant, servo, start_rad, target_rad, joints, float(ramp), rtol, atol, budget)

    def reference(t):
        s_t = minimum_jerk(t / ramp)[0] if ramp > 0 else 1.0
        return start_rad + (target_rad - start_rad) * s_t
    if is_mpc:
        xk = np.zeros(controller.n_states)
    else:
        xk = np.zeros(controller.n_states)
        if controller.dt is None:  # sampled implementation of the continuous controller
            Ak, Bk = discretize(controller.A, controller.B, dt)
        else:
            Ak, Bk = controller.A, controller.B
    steps = int(round(duration / dt))
    X = [x]
    U = []
    for k in range(steps):
        y = x[sensor_index] - reference(k * dt)[sensor_index]
        if is_mpc:
            u_c = controller.control(xk)
            xk = controller.observe(xk, y, u_c)
        else:
            u_c = controller.C @ xk + controller.D @ y
            xk = Ak @ xk + Bk @ y
        v = np.zeros(len(plant.inputs))
        v[out_index] = u_c
        try:
            with solver_call():
                res = F(x0=x, p=np.r_[v, dt, k * dt])
            x_next = np.array(res["xf"]).ravel()
        except RuntimeError as exc:
            x_next = None
            detail = integration_failure_detail(str(exc), budget)
        if x_next is None or not np.isfinite(x_next).all():
            state = ", ".join(f"{n}={val:.6g}" for n, val in zip(plant.state_names, x))
            raise IntegrationError(
                f"the slew failed in the sample starting at t = {k * dt:.6g} s with the torques "
                f"{np.array2string(np.array(torque_fn(x, v, k * dt, dt, 0.0)).ravel(), precision=6)} and the state {state} "
                f"({'non-finite state' if x_next is not None else detail})",
                time=k * dt, state=np.array(x), input=v,
            )
        U.append(np.array(torque_fn(x, v, k * dt, dt, 0.0)).ravel())
        x = x_next
        X.append(x)
    X = np.array(X)
    U = np.array(U)
    time = dt * np.arange(steps + 1)
    coordinates = {name: X[:, i] for i, name in enumerate(coords)}
    tip = np.abs(coordinates["vbar_y3"])
    tail = time >= 0.8 * time[-1]
    final_error = float(np.degrees(np.max(np.abs(X[-1, [j for _, j in joints]] - target_rad[[j for _, j in joints]]))))
    amplitude = float(np.max(np.abs(target - start)))
    stable = bool(final_error <= 0.02 * max(amplitude, 1e-9) and tip[tail].max() <= 0.2 * max(tip.max(), 1e-300))
    torques = {plant.inputs[i]: U[:, i] for i in range(len(plant.inputs))}
    return NonlinearSlewResult(time, coordinates, torques, start, target, stable, float(tip.max()), final_error)
