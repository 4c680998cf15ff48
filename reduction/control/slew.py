"""A point-to-point slew of the sampled full linear model under an MPC (with its observer).

The model is linearized at the *target* configuration; the slew is its response to the initial
joint-angle offset ``start - target`` (all other states at rest), the MPC regulating the deviation
to zero. The plant is the exact zero-order-hold sampling of the full model (no reduction); the MPC
and its observer run on their own (reduced) design model.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from flexred.models.errors import FlexredValueError, NonFiniteError
from flexred.models.solver_calls import solver_call
from flexred.reduction.control.design import discretize, signal_names
from flexred.reduction.control.mpc import MPC
from flexred.reduction.reductors.methods import method_info

__all__ = ["SlewResult", "linear_slew", "NonlinearSlewResult", "nonlinear_slew", "slew_at_target", "RADIAL_ANGLE_BOX"]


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
    return SlewResult(
        time, {n: ys[:, i] for i, n in enumerate(outputs)}, {n: us[:, i] for i, n in enumerate(mpc.outputs)}
    )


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
    start_deg, target_deg : ndarray (n_angles,)
        In the order of the plant's ``angles``.
    stable : bool
        The stability verdict of :func:`nonlinear_slew`.
    max_tip_deflection : float
        ``max |deflection|`` over the slew (for the manipulator ``v̄_y3``, the tip of link 3, units of ℓ3).
    final_joint_error_deg : float
        ``max_j |θ_j - target_j|`` at the last sample [deg], over the driven joints.
    deflection : str
        The plant coordinate of ``max_tip_deflection``.
    about_equilibrium : bool
        The plant has gravity: it started at rest at its static equilibrium, ``max_tip_deflection`` and
        :attr:`tail_tip_deflection` are measured from the reference's equilibrium deflection ``e*(θ_ref(t))``.
    tail_tip_deflection : float
        ``max |deflection|`` (so measured) over the last 20 % of the horizon.
    feedforward : str
        What was fed forward: ``"holding torque tau*(theta_ref(t))"``, or ``"none ..."``.
    right_hand_side : str
        What the integrator evaluated: ``"compiled C (<library>)"`` (the plant's compiled
        right-hand side, the default where a C compiler exists) or ``"casadi SX"``.
    """

    time: np.ndarray
    coordinates: dict
    torques: dict
    start_deg: np.ndarray
    target_deg: np.ndarray
    stable: bool
    max_tip_deflection: float
    final_joint_error_deg: float
    deflection: str = "vbar_y3"
    about_equilibrium: bool = False  # gravity: deflections measured from e*(θ_ref(t)), τ*(θ_ref(t)) fed forward
    tail_tip_deflection: float = float("nan")  # max |deflection| over the last 20 % of the horizon
    feedforward: str = "none"
    right_hand_side: str = "casadi SX"


def _check_box(angles_deg: np.ndarray, box: dict, name: str, names=("theta1", "theta2", "theta3")) -> None:
    for axis, value in zip(names, angles_deg):
        lo, hi = box.get(axis, (-np.inf, np.inf))
        if not (lo - 1e-9 <= value <= hi + 1e-9):
            raise FlexredValueError(
                f"{name} {axis}={value:g} deg is outside the model's angle box [{lo:g}, {hi:g}] deg "
                f"(the range the controllers were checked on)"
            )


def _slew_angles(value, name: str, names: tuple[str, ...]) -> np.ndarray:
    """``start_deg`` / ``target_deg``: one angle per plant angle (in ``names`` order) or a mapping name -> deg."""
    from collections.abc import Mapping

    from flexred.models.angles import finite_angles

    if isinstance(value, Mapping):
        unknown = [k for k in value if k not in names]
        missing = [k for k in names if k not in value]
        if unknown or missing:
            raise FlexredValueError(
                f"{name}={dict(value)!r} must give every angle of the plant, {', '.join(names)}"
                + (f"; {unknown[0]!r} is not one of them" if unknown else f"; {missing[0]!r} is missing")
            )
        value = [value[k] for k in names]
    angles = finite_angles(value, name, "deg").reshape(-1)
    if angles.shape != (len(names),):
        raise FlexredValueError(
            f"{name}={value!r} must be {len(names)} angles [deg] ({', '.join(names)}) or a mapping name -> deg"
        )
    return angles


def minimum_jerk(tau):
    """``(s, ds/dτ)`` of the minimum-jerk profile ``s = 10τ³ - 15τ⁴ + 6τ⁵`` on ``τ`` clipped to [0, 1]."""
    import casadi

    if isinstance(tau, (casadi.SX, casadi.MX)):
        tau = casadi.fmin(casadi.fmax(tau, 0.0), 1.0)
    else:
        tau = np.clip(tau, 0.0, 1.0)
    return 10 * tau**3 - 15 * tau**4 + 6 * tau**5, 30 * tau**2 - 60 * tau**3 + 30 * tau**4


def _servo_integrator(
    plant, servo, start_rad, target_rad, joints, ramp: float, rtol: float, atol: float, max_steps: int
):
    """CVODES over one sample: ``x' = f(x, v + u_servo(x, t))``, the servo continuous, ``v`` held.

    ``joints``: ``(input index, {coordinate index: coefficient})`` per servoed input, the servo
    measuring ``Σ c_i q_i`` (its collocated coordinate). The servo tracks the minimum-jerk reference
    from ``start_rad`` to ``target_rad`` in ``ramp`` s; at most ``max_steps`` CVODES steps per sample.
    ``f`` is the plant's compiled right-hand side where it has one (an MX expression around the
    library, as :meth:`~flexred.models.nonlinear.NonlinearPlant.simulate` integrates it; three times
    faster than SX), else its casadi SX function.
    """
    import casadi

    from flexred.models.nonlinear import cvodes_options

    n = plant.n
    compiled = getattr(plant, "compiled_ode", None)
    if compiled is not None:  # the right-hand side compiled to C, called from an MX expression (as plant.simulate)
        f, sym = compiled.function, casadi.MX.sym
    else:
        f, sym = plant.ode_function, casadi.SX.sym
        if not f.is_a("SXFunction"):
            f = f.expand()
    x = sym("x", 2 * n)
    v = sym("v", len(plant.inputs))
    h = sym("h")
    t0 = sym("t0")
    t = sym("t")  # integrator time on [0, 1]: real time t0 + h t
    u = v
    if servo is not None:
        sr, dsr = minimum_jerk((t0 + h * t) / ramp) if ramp > 0 else (1.0, 0.0)
        corrections = [0] * len(plant.inputs)
        for i_in, direction in joints:
            if len(direction) == 1 and next(iter(direction.values())) == 1:  # one joint coordinate (the manipulator)
                (i_coord,) = direction
                delta = float(target_rad[i_coord] - start_rad[i_coord])
                ref, dref = float(start_rad[i_coord]) + delta * sr, (delta * dsr / ramp if ramp > 0 else 0.0)
                corrections[i_in] = -servo.kp * (x[i_coord] - ref) - servo.kd * (x[n + i_coord] - dref)
                continue
            position, rate, ref, dref = 0, 0, 0.0, 0.0
            for i_coord, c in direction.items():
                delta = float(target_rad[i_coord] - start_rad[i_coord])
                position, rate = position + c * x[i_coord], rate + c * x[n + i_coord]
                ref = ref + c * (float(start_rad[i_coord]) + delta * sr)
                dref = dref + c * (delta * dsr / ramp if ramp > 0 else 0.0)
            corrections[i_in] = -servo.kp * (position - ref) - servo.kd * (rate - dref)
        u = v + casadi.vertcat(*corrections)
    ode = h * f(x, u, plant.parameters)
    opts = cvodes_options(rtol, atol, max_steps)
    F = casadi.integrator(
        "slew_step", "cvodes", {"x": x, "t": t, "p": casadi.vertcat(v, h, t0), "ode": ode}, 0.0, 1.0, opts
    )
    torque = casadi.Function("torque", [x, v, t0, h, t], [u])
    return F, torque


def _input_mapping(plant, controller, input_map) -> dict:
    """Controller output -> plant input: ``input_map``, else the same name, else :data:`DEFAULT_INPUT_MAP`."""
    if input_map is not None:
        return dict(input_map)
    return {s: (s if s in plant.inputs else DEFAULT_INPUT_MAP.get(s)) for s in controller.outputs}


def _servo_joints(plant, servo, driven: list[str], coords: list[str], servo_directions) -> list:
    """``(input index, {coordinate index: coefficient})`` of every servoed plant input.

    Default (``servo_directions`` None): the input ``tau<j>`` of the manipulator acts on ``theta<j>``.
    ``servo_directions``: plant input -> {coordinate: coefficient} (its generalized-force direction,
    e.g. :func:`flexred.reduction.control.design.servo_directions` of the linear model).
    """
    inputs = list(plant.inputs)
    if servo_directions is not None:
        out = []
        for name, direction in servo_directions.items():
            if name not in inputs:
                raise FlexredValueError(
                    f"servo_directions names {name!r}, not an input of the plant; allowed: {', '.join(inputs)}"
                )
            unknown = [c for c in direction if c not in coords]
            if unknown:
                raise FlexredValueError(
                    f"servo_directions[{name!r}] names {unknown[0]!r}, not a coordinate of the plant; allowed: {', '.join(coords)}"
                )
            out.append((inputs.index(name), {coords.index(c): float(v) for c, v in direction.items()}))
        return out
    out = []
    for name in driven:
        joint = "theta" + name[-1]
        if joint not in coords:
            raise FlexredValueError(
                f"servo: the plant input {name!r} has no joint coordinate {joint!r} (coordinates: {', '.join(coords)}); "
                "give servo_directions={input: {coordinate: coefficient}}, e.g. servo_directions(model, servo)"
            )
        if servo is None or servo.joints is None or joint in servo.joints:
            out.append((inputs.index(name), {coords.index(joint): 1.0}))
    return out


def _default_deflection(plant, coords: list[str]) -> str:
    if "vbar_y3" in coords:
        return "vbar_y3"
    flexible = [c for c in coords if c not in plant.angles]
    if not flexible:
        raise FlexredValueError(f"the plant has no deflection coordinate (coordinates: {', '.join(coords)})")
    return flexible[-1]


def nonlinear_slew(
    plant,
    controller,
    *,
    start_deg,
    target_deg,
    duration: float,
    ramp: float = 0.0,
    servo=None,
    dt: float | None = None,
    angle_box: dict | None = None,
    input_map: dict | None = None,
    rtol: float = 1e-8,
    atol: float = 1e-10,
    servo_directions: dict | None = None,
    deflection: str | None = None,
    feedforward: bool = True,
) -> NonlinearSlewResult:
    """Slew the nonlinear plant from ``start_deg`` to ``target_deg`` under a sampled controller.

    The controller was designed on a linear model at the *target* configuration and regulates
    the deviation from it: it reads the measured signals minus their values on the reference
    (its ``inputs``: coordinates or outputs of the plant) and commands torques (its ``outputs``,
    mapped to the plant's inputs by ``input_map``). With ``servo`` the collocated joint servo
    ``u = v - kp (b^T q - ref) - kd (b^T q̇ - ref')`` runs in continuous time inside the integration.

    Parameters
    ----------
    plant : flexred.models.nonlinear.NonlinearPlant
        The manipulator (:func:`~flexred.models.nonlinear.nonlinear_plant`) or any plant from
        energies (:func:`~flexred.models.nonlinear.nonlinear_plant_from_arm_energies`, with the
        arm's damping).
    controller : MPC or Controller
        An :class:`~flexred.reduction.control.mpc.MPC` (solves its QP each sample), a discrete
        :class:`~flexred.reduction.control.design.Controller`, or a continuous one (run as a
        sampled controller at ``dt``: its state equation integrated exactly over each sample
        with the measurement held).
    start_deg, target_deg : sequence or mapping
        The plant's ``angles`` [deg] at rest at the start, and the target: one per angle, in
        the order of ``plant.angles`` (θ1, θ2, θ3 for the manipulator), or a mapping name -> deg.
    duration : float
        [s] > 0.
    ramp : float, optional
        Duration [s] of the minimum-jerk reference from start to target (0: a step). The servo
        tracks it, and the controller reads the joint angles minus the reference.
    servo : JointServo, optional
    dt : float, optional
        Sample time [s] (default the controller's; required for a continuous controller).
    angle_box : dict, optional
        ``name -> (lo, hi)`` [deg]; default :data:`RADIAL_ANGLE_BOX` (angles it does not name are free).
    input_map : dict, optional
        Controller output name -> plant input name (default: the same name when the plant has
        it, else :data:`DEFAULT_INPUT_MAP`).
    servo_directions : dict, optional
        Plant input -> {coordinate: coefficient}: what the servo of each servoed input measures
        (default: ``tau<j>`` measures ``theta<j>``, the manipulator's joints);
        :func:`~flexred.reduction.control.design.servo_directions` gives it for a linear model.
    deflection : str, optional
        The plant coordinate of ``max_tip_deflection`` and of the stability verdict (default
        ``vbar_y3`` when the plant has it, else its last coordinate that is not an angle).
    feedforward : bool, optional
        A plant with gravity (issue 18): add the holding torque ``τ*(θ_ref(t))`` of the reference
        (:meth:`~flexred.models.nonlinear.NonlinearPlant.equilibrium`) to the controller's torque, the mean of
        its values at the ends of each sample (default True; False shows what the controller alone does).
        With gravity the slew starts at the static equilibrium at ``start_deg``, the deflection is measured
        from the equilibrium deflection of the reference, and the controller regulates the deviations.

    Returns
    -------
    NonlinearSlewResult
        ``stable``: no integration failure, the final joint error below 2 % of the slew, and
        the deflection amplitude over the last 20 % of the horizon below 20 % of its maximum.

    Raises
    ------
    FlexredValueError
        Start or target outside the angle box; names that do not map (the message names the
        argument, the name and the allowed names); bad ``duration``/``dt``.
    EquilibriumError
        A plant with gravity whose static equilibrium along the reference cannot be solved (the configuration named).
    IntegrationError
        The integrator failed (the message gives the time and the state); never a NaN trajectory.
    KeyboardInterrupt
        SIGINT during an integration or a QP solve (never turned into an ``IntegrationError``).
    """
    from flexred.reduction.control.design import Controller, check_sample_time

    names = tuple(plant.angles) if hasattr(plant, "angles") else ("theta1", "theta2", "theta3")
    start = _slew_angles(start_deg, "start_deg", names)
    target = _slew_angles(target_deg, "target_deg", names)
    box = RADIAL_ANGLE_BOX if angle_box is None else angle_box
    _check_box(start, box, "start_deg", names)
    _check_box(target, box, "target_deg", names)
    if not (isinstance(duration, (int, float)) and np.isfinite(duration) and duration > 0):
        raise FlexredValueError(f"duration must be a finite number > 0 [s], got duration={duration!r}")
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
    mapping = _input_mapping(plant, controller, input_map)
    coords = list(plant.coordinates)
    missing = [s for s in controller.inputs if s not in coords and s not in plant.outputs]
    unmapped = [s for s in controller.outputs if mapping.get(s) not in plant.inputs]
    if missing or unmapped:
        raise FlexredValueError(
            f"controller signals do not fit the plant: reads {list(controller.inputs)} (allowed: plant coordinates {coords} "
            f"and outputs {list(plant.outputs)}), drives {list(controller.outputs)} (mapped by {mapping} to plant inputs "
            f"{list(plant.inputs)})"
        )
    if not (isinstance(ramp, (int, float)) and np.isfinite(ramp) and 0 <= ramp):
        raise FlexredValueError(f"ramp must be a finite duration >= 0 [s], got ramp={ramp!r}")
    deflection = _default_deflection(plant, coords) if deflection is None else deflection
    if deflection not in coords:
        raise FlexredValueError(
            f"deflection={deflection!r} is not a coordinate of the plant; allowed: {', '.join(coords)}"
        )
    joints = _servo_joints(plant, servo, [mapping[s] for s in controller.outputs], coords, servo_directions)
    setup = _SlewSetup(
        plant,
        controller,
        is_mpc,
        dt,
        float(ramp),
        np.radians(start),
        np.radians(target),
        mapping,
        joints,
        servo,
        rtol,
        atol,
        bool(feedforward),
    )
    X, U = _run_slew(setup, int(round(duration / dt)))
    time = dt * np.arange(X.shape[0])
    coordinates = {name: X[:, i] for i, name in enumerate(coords)}
    tip = np.abs(coordinates[deflection] - setup.reference_deflection(time, coords.index(deflection)))
    tail = time >= 0.8 * time[-1]
    if servo_directions is None:  # the manipulator: the joints the controller drives
        checked = [j for _, direction in joints for j in direction] or [coords.index(a) for a in names]
    else:
        checked = [coords.index(a) for a in names]
    target_rad = setup.target_state
    final_error = float(np.degrees(np.max(np.abs(X[-1, checked] - target_rad[checked]))))
    amplitude = float(np.max(np.abs(target - start)))
    stable = bool(final_error <= 0.02 * max(amplitude, 1e-9) and tip[tail].max() <= 0.2 * max(tip.max(), 1e-300))
    torques = {plant.inputs[i]: U[:, i] for i in range(len(plant.inputs))}
    rhs = plant.right_hand_side if getattr(plant, "compiled_ode", None) is not None else "casadi SX"
    return NonlinearSlewResult(
        time, coordinates, torques, start, target, stable, float(tip.max()), final_error, deflection,
        setup.gravity, float(tip[tail].max()), setup.feedforward_text, rhs,
    )  # fmt: skip


@dataclass(frozen=True, eq=False)
class _SlewSetup:
    """The checked inputs of one :func:`nonlinear_slew` (start and target in radians)."""

    plant: object
    controller: object
    is_mpc: bool
    dt: float
    ramp: float
    start_angles: np.ndarray
    target_angles: np.ndarray
    mapping: dict
    joints: list
    servo: object
    rtol: float
    atol: float
    feedforward: bool = True
    _equilibria: dict = field(default_factory=dict, repr=False)  # times -> reference equilibria (solved once)

    @property
    def gravity(self) -> bool:
        return getattr(self.plant, "gravity", None) is not None

    @property
    def feedforward_text(self) -> str:
        if not self.gravity:
            return "none"
        return "holding torque tau*(theta_ref(t))" if self.feedforward else "none (controller alone)"

    @property
    def start_state(self) -> np.ndarray:
        if self.gravity:  # issue 18: at rest at the static equilibrium under gravity
            return self.plant.equilibrium(self.start_angles)[0]
        return self.plant.rest_state(self.start_angles)

    @property
    def target_state(self) -> np.ndarray:
        if self.gravity:
            return self.plant.equilibrium(self.target_angles)[0]
        return self.plant.rest_state(self.target_angles)

    def reference_angles(self, t: float) -> np.ndarray:
        """The reference's angles [rad] at ``t`` (the plant's ``angles`` order): the minimum-jerk ramp."""
        s_t = minimum_jerk(t / self.ramp)[0] if self.ramp > 0 else 1.0
        return self.start_angles + (self.target_angles - self.start_angles) * s_t

    def reference_equilibria(self, times) -> tuple[np.ndarray, np.ndarray]:
        """``(x* (k, 2 n), u* (k, m))``: the static equilibria of the reference at ``times`` (gravity plants;
        solved once for the times after the ramp, where the reference rests at the target)."""
        times = np.asarray(times, dtype=float)
        key = (times.size, float(times[0]) if times.size else 0.0, float(times[-1]) if times.size else 0.0)
        if key not in self._equilibria:
            self._equilibria[key] = self._solve_equilibria(times)
        return self._equilibria[key]

    def _solve_equilibria(self, times):
        plant = self.plant
        xs, us, rest = [], [], None
        for t in np.asarray(times, dtype=float):
            if self.ramp > 0 and t < self.ramp:
                x, u = plant.equilibrium(self.reference_angles(t))
            else:
                rest = plant.equilibrium(self.target_angles) if rest is None else rest
                x, u = rest
            xs.append(x)
            us.append(u)
        return np.array(xs), np.array(us)

    def reference_deflection(self, times, index: int) -> np.ndarray:
        """The equilibrium value of the coordinate ``index`` along the reference (0 without gravity)."""
        if not self.gravity:
            return np.zeros(len(times))
        return self.reference_equilibria(times)[0][:, index]


def _run_slew(setup: _SlewSetup, steps: int):
    """The sampled loop: ``(X (steps + 1, 2 n), U (steps, m))`` (states at the samples, applied torques)."""
    from flexred.models.errors import IntegrationError
    from flexred.models.nonlinear import integration_failure_detail, step_budget
    from flexred.reduction.control.design import discretize

    plant, controller, dt = setup.plant, setup.controller, setup.dt
    coords = list(plant.coordinates)
    x = setup.start_state
    start_rad, target_rad = x.copy(), setup.target_state
    budget = step_budget(dt)
    F, torque_fn = _servo_integrator(
        plant, setup.servo, start_rad, target_rad, setup.joints, setup.ramp, setup.rtol, setup.atol, budget
    )
    ramp = setup.ramp

    def reference(t):
        s_t = minimum_jerk(t / ramp)[0] if ramp > 0 else 1.0
        return start_rad + (target_rad - start_rad) * s_t

    sensor_index = [coords.index(s) if s in coords else None for s in controller.inputs]
    output_index = [
        None if i is not None else list(plant.outputs).index(s) for s, i in zip(controller.inputs, sensor_index)
    ]
    by_output = any(i is not None for i in output_index)

    def measured(x, t):
        ref = reference(t)
        if not by_output:
            return x[sensor_index] - ref[sensor_index]
        y, y_ref = (np.array(plant.output_function(z, plant.parameters)).ravel() for z in (x, ref))
        return np.array(
            [x[i] - ref[i] if i is not None else y[j] - y_ref[j] for i, j in zip(sensor_index, output_index)]
        )

    out_index = [list(plant.inputs).index(setup.mapping[s]) for s in controller.outputs]
    xk = np.zeros(controller.n_states)
    if not setup.is_mpc:
        if controller.dt is None:  # sampled implementation of the continuous controller
            Ak, Bk = discretize(controller.A, controller.B, dt)
        else:
            Ak, Bk = controller.A, controller.B
    feedforward = np.zeros((steps + 1, len(plant.inputs)))
    if setup.gravity and setup.feedforward:  # the reference's holding torque, the mean over each sample's ends
        feedforward = setup.reference_equilibria(dt * np.arange(steps + 1))[1]
    X, U = [x], []
    for k in range(steps):
        y = measured(x, k * dt)
        if setup.is_mpc:
            u_c = controller.control(xk)
            xk = controller.observe(xk, y, u_c)
        else:
            u_c = controller.C @ xk + controller.D @ y
            xk = Ak @ xk + Bk @ y
        v = 0.5 * (feedforward[k] + feedforward[k + 1])
        v[out_index] += u_c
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
                time=k * dt,
                state=np.array(x),
                input=v,
            )
        U.append(np.array(torque_fn(x, v, k * dt, dt, 0.0)).ravel())
        x = x_next
        X.append(x)
    return np.array(X), np.array(U).reshape(len(U), len(plant.inputs))


def slew_at_target(
    grid,
    model,
    plant,
    start_deg,
    target_deg,
    *,
    design: str,
    dt: float,
    horizon: int,
    u_max: float,
    shift: float,
    duration: float,
    ramp: float,
    angle_box: dict | None = None,
    feedforward: bool = True,
) -> NonlinearSlewResult:
    """The slew of ``flexred closedloop``: the grid's design (``design`` on ``grid.method`` of ``grid.order``)
    done at the *target* on the (servoed) reduced model and run on the nonlinear ``plant``.

    Parameters
    ----------
    grid : GridResult
        Gives the method, order, weights and servo.
    model : str or ArmModel
        The linear model (a built-in name, the manipulator's plant then by default) or the arm.
    plant : NonlinearPlant or None
        The nonlinear plant (None: :func:`flexred.models.nonlinear.nonlinear_plant`, built-in models only).
    start_deg, target_deg : sequence of float
        In the model's angle order [deg].
    feedforward : bool
        A gravity plant: add the reference's holding torque (:func:`nonlinear_slew`).
    """
    from flexred.models.nonlinear import nonlinear_plant
    from flexred.reduction.control.design import JointServo, design_dlqg, design_lqg, servo_directions, servoed
    from flexred.reduction.control.grid import grid_model, reduce_for_control
    from flexred.reduction.control.mpc import design_mpc

    damping = getattr(grid, "damping", None)
    source = grid_model(model, None, damping)
    linear = source.at(np.asarray(target_deg, dtype=float))
    servo = grid.servo
    designed_on = linear if servo is None else servoed(linear, servo)
    shift = grid.weights.alpha if method_info(grid.method).needs_weights else shift
    reduced = (
        None if design == "loopshape" else reduce_for_control(designed_on, grid.method, grid.order, shift, grid.weights)
    )
    if design == "loopshape":
        from flexred.reduction.control.loopshape_grid import design_loopshape

        controller = design_loopshape(designed_on, grid.method, grid.order, grid.weights, grid.shaping).controller
    elif design == "mpc":
        controller = design_mpc(reduced, grid.weights, dt, horizon, u_max)
    elif design == "dlqg":
        controller = design_dlqg(reduced, grid.weights, dt)
    else:
        controller = design_lqg(reduced, grid.weights)  # run sampled at dt
    if source.arm is None:
        if plant is None:  # the built-in model's damping on the nonlinear plant too
            plant = nonlinear_plant(damping=damping)
        return nonlinear_slew(
            plant,
            controller,
            start_deg=start_deg,
            target_deg=target_deg,
            duration=duration,
            ramp=ramp,
            servo=servo,
            dt=dt,
            angle_box=angle_box,
        )
    # the directions of the inputs (which coordinate each torque drives) also without a servo: an arm's
    # torques have no manipulator names (tau<j> -> theta<j>) to fall back on
    directions = servo_directions(linear, servo if servo is not None else JointServo(0.0, 1.0))
    return nonlinear_slew(
        plant,
        controller,
        start_deg=dict(zip(source.angle_names, start_deg)),
        target_deg=dict(zip(source.angle_names, target_deg)),
        duration=duration,
        ramp=ramp,
        servo=servo,
        dt=dt,
        angle_box=angle_box or {},
        servo_directions=directions,
        feedforward=feedforward,
    )


def slew_for_grid(
    grid,
    *,
    model,
    plant,
    angle_names,
    axis: str,
    fixed,
    box: dict,
    is_arm: bool,
    slew: str | None,
    design: str,
    dt: float,
    horizon: int,
    u_max: float,
    shift: float,
    duration: float,
    ramp: float,
):
    """The nonlinear slew of ``flexred closedloop`` (controller designed at the target on the reduced model) and
    its JSON summary; ``slew`` ``"START:TARGET"`` [deg] or None (a 90-degree slew inside the grid)."""
    index = angle_names.index(axis)
    grid_values = grid.angles_deg[:, index]
    lo, hi = float(grid_values.min()), float(grid_values.max())
    if slew is None:
        start, target = lo + (hi - lo - 90) / 2, lo + (hi - lo - 90) / 2 + 90
    else:
        start, target = (float(v) for v in slew.split(":"))
    start_deg, target_deg = list(fixed), list(fixed)
    start_deg[index], target_deg[index] = start, target
    angle_box = {name: ((lo, hi) if name == axis else (fixed[i], fixed[i])) for i, name in enumerate(angle_names)}
    for name, (a, b) in box.items():  # and inside the model's box
        if name == axis:
            angle_box[name] = (max(angle_box[name][0], a), min(angle_box[name][1], b))
    result = slew_at_target(
        grid,
        model,
        plant,
        start_deg,
        target_deg,
        design=design,
        dt=dt,
        horizon=horizon,
        u_max=u_max,
        shift=shift,
        duration=duration,
        ramp=ramp,
        angle_box=angle_box,
    )
    return result, {
        "stable": result.stable,
        "max_tip_deflection": result.max_tip_deflection,
        "tip_deflection": (
            "max |vbar_y3| (tip of link 3, units of l3), nonlinear plant coordinates"
            if not is_arm
            else f"max |{result.deflection}| (nonlinear plant coordinate)"
        ),
        "final_joint_error_deg": result.final_joint_error_deg,
        "max_abs_torque": float(max(np.abs(v).max() for v in result.torques.values())),
        "start_deg": start_deg,
        "target_deg": target_deg,
        "ramp": ramp,
        "duration": duration,
        "dt": dt,
        "controller": f"{design} on {grid.method} order {grid.order} at the target"
        + (" (continuous LQG run sampled at dt)" if design == "lqg" else ""),
        "stable_definition": "no integration failure, final joint error <= 2 % of the slew, tip-deflection "
        "amplitude over the last 20 % of the horizon <= 20 % of its maximum",
        "tail_tip_deflection": result.tail_tip_deflection,
        **(_gravity_slew_record(result) if result.about_equilibrium else {}),
    }


def _gravity_slew_record(result) -> dict:
    """What a slew of a plant with gravity did: its start, the feedforward and how the deflection is measured."""
    return {
        "about_equilibrium": "the plant starts at rest at its static equilibrium under gravity at start_deg; the tip "
        "deflection is measured from the static deflection e*(theta_ref(t)) of the reference",
        "feedforward": result.feedforward,
        "settled": bool(result.stable),
    }
