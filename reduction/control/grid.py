"""Design on a reduced model at every configuration of a grid, close around the full linear model.

At each configuration the full model ``M(θ), K(θ)`` is reduced with a registered method
(:mod:`flexred.reduction.reductors.methods`; the structure-preserving methods with ``dc_correction=False``:
a feedthrough in the design model puts an algebraic loop through the observer), the controller is
designed on the reduced model, the *same* design is done on the full model, and both are closed
around the full model: stability, cost (:mod:`flexred.reduction.control.closedloop`), their ratio,
and the spillover to every flexible mode.
"""

from __future__ import annotations

import dataclasses
import inspect
import math
from dataclasses import dataclass, field

import numpy as np

from flexred.models.errors import FlexredTypeError, FlexredValueError
from flexred.reduction.algorithms.projection import project_second_order
from flexred.reduction.control.closedloop import ClosedLoop, ModeSpillover, close_loop, spillover
from flexred.reduction.control.design import (
    Controller,
    JointServo,
    LQGWeights,
    check_sample_time,
    design_dlqg,
    design_lqg,
    servo_torque,
    servoed,
)
from flexred.reduction.control.mpc import design_mpc
from flexred.reduction.reductors.methods import method_info

__all__ = ["DESIGNS", "GridConfiguration", "GridResult", "closed_loop_grid", "default_weights", "design"]

DESIGNS = ("lqg", "dlqg", "mpc", "loopshape")


@dataclass(frozen=True, eq=False)
class GridConfiguration:
    """One configuration of the grid.

    Attributes
    ----------
    angles_deg : ndarray (n_angles,)
        The configuration [deg], in the order of :attr:`GridResult.angle_names`.
    loop : ClosedLoop
        The controller designed on the reduced model, closed around the full model.
    full_loop : ClosedLoop
        The optimal design for the cost on the full model, closed around it: the LQG with the same
        weights and no margin (``alpha = 0``); for the discrete designs the discrete LQG at the
        same sample time.
    cost_ratio : float
        ``loop.cost / full_loop.cost`` (inf if the loop is unstable; >= 1 up to round-off).
    certificate : ConfigurationCertificate or None
        ``loopshape``: the ν-gap certificate on the shaped plant, made with the design.
    gap_bound : float
        ``loopshape``: the a-priori bound of the NCF truncation of the shaped plant (NaN otherwise).
    spillover : tuple of ModeSpillover
    controller : Controller
    reduced : control.StateSpace
        The design model.
    """

    angles_deg: np.ndarray
    loop: ClosedLoop
    full_loop: ClosedLoop
    cost_ratio: float
    spillover: tuple[ModeSpillover, ...]
    controller: Controller
    reduced: object
    certificate: object = None  # ConfigurationCertificate of the design (loopshape: on the shaped plant)
    gap_bound: float = math.nan  # the a-priori NCF bound of the loopshape design's truncation


@dataclass(frozen=True, eq=False)
class GridResult:
    """All configurations of a closed-loop grid, with the summary numbers of ``flexred closedloop``.

    Attributes
    ----------
    model : str
        The model's name (a built-in name or the arm's ``name``).
    angle_names : tuple of str
        The model's angles (columns of :attr:`angles_deg`); ``axis`` is one of them.
    order_stability : mapping int -> bool
        For ``order`` and every extra order checked: the design on the reduced model of that
        order closed around the full model is stable at every configuration of the grid.
    """

    model: str
    method: str
    order: int
    shift: float
    design: str
    dt: float | None
    weights: LQGWeights
    axis: str
    configurations: tuple[GridConfiguration, ...]
    servo: JointServo | None = None
    angle_names: tuple[str, ...] = ("theta1", "theta2", "theta3")
    order_stability: dict = field(default_factory=dict)
    damping: object = None  # the built-in model's Damping (None: undamped or an arm's own)
    shaping: object = None  # the loopshape design's ShapingWeights
    equilibrium: object = None  # a gravity-loaded arm: EquilibriumLoops (tau*, e* per configuration)

    @property
    def stable_orders(self) -> tuple[int, ...]:
        """The reduced orders (of those checked) whose designs were stable at every configuration."""
        return tuple(sorted(order for order, stable in self.order_stability.items() if stable))

    @property
    def margin(self) -> str:
        if self.design == "loopshape" and self.shaping is not None:
            text = (
                f"H-infinity loop shaping (McFarlane-Glover central controller at gamma = "
                f"{self.shaping.gamma_factor:g} gamma_min): a robust stability margin b(G_s,r, K_inf) on the "
                f"shaped reduced plant (roll-off {self.shaping.bandwidth:g} rad/s, order {self.shaping.roll_off_order}); "
                "the LQG weights only price the cost"
            )
        else:
            text = self.weights.margin()
        return text if self.servo is None else f"{self.servo.describe()}; {text}"

    @property
    def angles_deg(self) -> np.ndarray:
        return np.array([c.angles_deg for c in self.configurations])

    @property
    def stable_fraction(self) -> float:
        return float(np.mean([c.loop.stable for c in self.configurations]))

    @property
    def max_real_part(self) -> float:
        return float(max(c.loop.max_real_part for c in self.configurations))

    @property
    def max_spectral_radius(self) -> float | None:
        if self.dt is None:
            return None
        return float(max(c.loop.spectral_radius for c in self.configurations))

    @property
    def cost_ratio_max(self) -> float:
        return float(max(c.cost_ratio for c in self.configurations))

    @property
    def full_design_max_real_part(self) -> float:
        return float(max(c.full_loop.max_real_part for c in self.configurations))

    def servo_summary(self) -> dict:
        """The servo's gains (and, when given, its joints and rate noise) for the JSON summary."""
        out = {"kp": self.servo.kp, "kd": self.servo.kd}
        if self.servo.joints is not None:
            out["joints"] = list(self.servo.joints)
        out["rate_noise"] = self.servo.noise_intensity(self.weights)
        return out

    def summary(self) -> dict:
        out = {
            "model": self.model,
            "method": self.method,
            "order": self.order,
            "shift": self.shift,
            "design": self.design,
            "dt": self.dt,
            "axis": self.axis,
            "n_configurations": len(self.configurations),
            "stable_fraction": self.stable_fraction,
            "cost_ratio_max": _finite_or_none(self.cost_ratio_max),
            "full_design_max_real_part": self.full_design_max_real_part,
            "margin": self.margin,
            "weights": self.weights.as_dict(),
            "servo": None if self.servo is None else self.servo_summary(),
            "stable_orders": list(self.stable_orders),
            "damping": _damping_json(self.damping),
            "orders_checked": sorted(self.order_stability),
        }
        if self.dt is None:
            out["max_real_part"] = self.max_real_part
        else:
            out["max_spectral_radius"] = self.max_spectral_radius
            out["max_real_part_equivalent"] = self.max_real_part
        modes = []
        for i in range(len(self.configurations[0].spillover)):
            rows = [c.spillover[i] for c in self.configurations]
            modes.append(
                {
                    "mode": i + 1,
                    "frequency_min": min(r.frequency for r in rows),
                    "frequency_max": max(r.frequency for r in rows),
                    "kept_fraction": float(np.mean([r.kept for r in rows])),
                    "predicted_real_part_max": _finite_or_none(max(r.predicted_real_part for r in rows)),
                    "closed_loop_real_part_max": max(r.closed_loop_real_part for r in rows),
                }
            )
        out["spillover"] = modes
        if self.equilibrium is not None:  # issue 18: the loops are on deviations from the static equilibrium
            out["equilibrium"] = self.equilibrium.summary()
            out["linearized_about"] = self.equilibrium.statement
        return out


def _damping_json(damping):
    if damping is None:
        return None
    if damping.kind == "modal":
        return {"kind": "modal", "ratios": [float(z) for z in damping.ratios]}
    return {"kind": "rayleigh", "alpha": float(damping.alpha), "beta": float(damping.beta)}


def _finite_or_none(x: float):
    return None if not math.isfinite(x) else float(x)


def design(
    plant, kind: str, weights: LQGWeights, dt: float | None = None, horizon: int = 30, u_max: float = 2.0
) -> Controller:
    """The controller of design ``kind`` (``"lqg"``, ``"dlqg"``, ``"mpc"``: its unconstrained law)."""
    if kind == "lqg":
        return design_lqg(plant, weights)
    if kind == "dlqg":
        return design_dlqg(plant, weights, dt)
    if kind == "mpc":
        return design_mpc(plant, weights, dt, horizon, u_max).linear_controller()
    if kind == "loopshape":
        raise FlexredValueError("design 'loopshape' shapes and reduces the full model itself: use design_loopshape")
    raise FlexredValueError(f"design must be one of {DESIGNS}, got design={kind!r}")


def reduce_for_control(full_model, method: str, order: int, shift: float, weights: LQGWeights):
    """Reduce ``full_model`` (SecondOrderModel) with ``method``; the result labelled like the full model."""
    import control

    from flexred.reduction.reductors.methods import get_method
    from flexred.reduction.reductors.lqg_bt import lqg_balanced_truncation

    info = method_info(method)
    full = full_model.to_statespace()
    if getattr(full_model, "is_damped", False) and info.damped_galerkin:
        return _damped_structure_bt(full_model, method, order, shift, full)
    # lqg_bt is resolved here, not through the registry (see flexred.reduction.reductors.lqg_bt.register)
    function = lqg_balanced_truncation if info.needs_weights else get_method(method)
    options = {}
    parameters = inspect.signature(function).parameters
    if "dc_correction" in parameters or info.dc_correction:
        options["dc_correction"] = False
    if "weights" in parameters:
        options["weights"] = weights
    source = full_model if info.needs_second_order_model else full
    reduced = function(source, order, shift, **options).reduced
    return control.ss(
        reduced.A, reduced.B, reduced.C, reduced.D, inputs=list(full.input_labels), outputs=list(full.output_labels)
    )


def _damped_structure_bt(model, method: str, order: int, shift: float, full):
    """Galerkin projection of a damped model on the structure-preserving basis of its undamped twin.

    ``W`` from :func:`flexred.reduction.reductors.structure.structure_preserving_second_order` of
    ``(M, K, B, C)``; the reduced model is ``(W^T M W, W^T D W, W^T K W, W^T B, C W)``: symmetric,
    ``M_r > 0``, ``D_r >= 0``, ``K_r >= 0``, so it is passive and stable like the full one.
    """
    import control

    from flexred.models.second_order import SecondOrderModel
    from flexred.reduction.reductors.structure import structure_preserving_second_order

    undamped = SecondOrderModel(
        model.M,
        model.K,
        model.B,
        model.C,
        coordinates=model.coordinates,
        inputs=model.inputs,
        outputs=model.position_outputs,
    )  # the basis from the position outputs
    W = structure_preserving_second_order(
        undamped, order, shift, keep_rigid=method_info(method).preserves_rigid_modes, dc_correction=False
    ).V  # trial basis in q: Galerkin q = W xi
    red = project_second_order(
        W, M=model.M, K=model.K, D=model.damping, B=model.B, C=model.C,
        C_velocity=model.C_velocity, C_acceleration=model.C_acceleration,
    )  # fmt: skip
    reduced = SecondOrderModel(
        red.M,
        red.K,
        red.B,
        red.C,
        inputs=model.inputs,
        outputs=model.outputs,
        damping=red.D,
        C_velocity=red.C_velocity,
        C_acceleration=red.C_acceleration,
    ).to_statespace()
    return control.ss(
        reduced.A, reduced.B, reduced.C, reduced.D, inputs=list(full.input_labels), outputs=list(full.output_labels)
    )


@dataclass(frozen=True, eq=False)
class GridModel:
    """The full linear model of a grid: a built-in generated model or an :class:`ArmModel`."""

    name: str
    angle_names: tuple[str, ...]
    default_fixed_deg: tuple[float, ...]
    at: object  # angles_deg (n_angles,) -> SecondOrderModel
    arm: object = None


def grid_model(model, params, damping=None) -> GridModel:
    """``model`` (a built-in name or an ArmModel) as a :class:`GridModel`; ``damping``
    (:class:`~flexred.models.arm.spec.Damping`, built-in models only) is added at every configuration."""
    from flexred.models.arm.model import ArmModel

    if damping is not None and not isinstance(model, str):
        raise FlexredValueError(
            f"damping={damping!r} is for the built-in models; an ArmModel carries its own (with_damping)"
        )
    if isinstance(model, ArmModel) and model.equilibrium is not None:  # gravity: deviations from the equilibrium
        from flexred.reduction.control.gravity_loop import deviation_model

        names = model.angle_names
        return GridModel(model.name, names, (0.0,) * len(names), lambda deg: deviation_model(model, deg, params), model)
    if isinstance(model, ArmModel):
        names = model.angle_names
        return GridModel(
            model.name,
            names,
            (0.0,) * len(names),
            lambda deg: model.second_order(theta_deg=dict(zip(names, deg)), params=params),
            model,
        )
    if not isinstance(model, str):
        raise FlexredTypeError(f"model must be a built-in model name or an ArmModel, got model={type(model).__name__}")
    from flexred import codegen
    from flexred.reduction.sweep.api import default_parameters

    generated = codegen.load(model)
    values = default_parameters(generated) if params is None else params

    def at(deg):
        linear = generated.second_order(theta_rad=np.radians(deg), params=values)  # the unit is known
        return linear if damping is None else linear.with_damping(damping.matrix(linear.M, linear.K))

    return GridModel(model, ("theta1", "theta2", "theta3"), (0.0, 60.0, 60.0), at)


def _fixed_angles(source: GridModel, fixed) -> np.ndarray:
    """The angles [deg] not swept: a sequence in the model's angle order, or a mapping name -> deg."""
    from collections.abc import Mapping

    from flexred.models.angles import finite_angles

    names = source.angle_names
    if fixed is None:
        return np.array(source.default_fixed_deg, dtype=float)
    if isinstance(fixed, Mapping):
        unknown = [k for k in fixed if k not in names]
        if unknown:
            raise FlexredValueError(
                f"fixed={dict(fixed)!r}: {unknown[0]!r} is not an angle of {source.name}; allowed: {', '.join(names)}"
            )
        angles = np.array(source.default_fixed_deg, dtype=float)
        for key, value in fixed.items():
            angles[names.index(key)] = finite_angles(value, f"fixed[{key!r}]", "deg").reshape(())
        return angles
    angles = finite_angles(fixed, "fixed", "deg").reshape(-1)
    if angles.shape != (len(names),):
        raise FlexredValueError(
            f"fixed={fixed!r} must give {len(names)} angles [deg] ({', '.join(names)}) or a mapping name -> deg"
        )
    return angles


def default_weights(arm) -> LQGWeights:
    """Weights for an :class:`ArmModel` without given ones: its outputs named like its angles as the
    sensors (joint encoders), every position output weighed 1 (1/unit²).

    Raises
    ------
    FlexredValueError
        No output of the arm is named like one of its angles (give ``LQGWeights(sensors=...)``).
    """
    sensors = tuple(name for name in arm.outputs if name in arm.angle_names)
    if not sensors:
        raise FlexredValueError(
            f"weights: arm {arm.name!r} has no output named like an angle {list(arm.angle_names)} to measure by default; "
            f"give weights=LQGWeights(sensors=..., output_weights=...) from its outputs: {', '.join(arm.outputs)}"
        )
    n_position = arm.C.shape[0]
    return LQGWeights(sensors=sensors, output_weights={name: 1.0 for name in arm.outputs[:n_position]})


def _check_design(kind: str, dt):
    if kind not in DESIGNS:
        raise FlexredValueError(f"design must be one of {DESIGNS}, got design={kind!r}")
    if kind in ("lqg", "loopshape"):
        if dt is not None:
            raise FlexredValueError(f"dt={dt!r} given for the continuous design {kind!r}; use design 'dlqg' or 'mpc'")
        return None
    if dt is None:
        raise FlexredValueError(f"design {kind!r} needs a sample time dt > 0 [s]")
    return check_sample_time(dt)


def _check_orders(order, orders) -> tuple[int, ...]:
    extra = () if orders is None else tuple(orders)
    for value in (order, *extra):
        if isinstance(value, bool) or not isinstance(value, (int, np.integer)) or value < 1:
            raise FlexredValueError(f"orders={orders!r}, order={order!r}: every reduced order must be an integer >= 1")
    return tuple(sorted({int(v) for v in extra} - {int(order)}))


@dataclass(frozen=True)
class _Plan:
    """What every configuration of a grid does (the checked options)."""

    method: str
    order: int
    shift: float
    kind: str
    weights: LQGWeights
    dt: float | None
    horizon: int
    u_max: float
    servo: JointServo | None
    shaping: object = None
    about_equilibrium: bool = False  # a gravity-loaded arm (its modes from equilibrium_spillover)


def _configuration(plan: _Plan, raw_model, angles: np.ndarray, extra_orders: tuple[int, ...]):
    """One configuration: reduce, design on the reduced and on the full model, close both around the
    full model; and whether the designs of ``extra_orders`` are stable there (a dict order -> bool)."""
    full_model = raw_model if plan.servo is None else servoed(raw_model, plan.servo)
    torque = None if plan.servo is None else servo_torque(raw_model, plan.servo, plan.weights)
    full = full_model.to_statespace()

    def reduced_design(order: int):
        reduced = reduce_for_control(full_model, plan.method, order, plan.shift, plan.weights)
        controller = design(reduced, plan.kind, plan.weights, plan.dt, plan.horizon, plan.u_max)
        return reduced, controller, close_loop(full, controller, torque)

    if plan.kind == "loopshape":
        from flexred.reduction.control.loopshape_grid import design_loopshape

        def reduced_design(order: int):  # noqa: F811 - the loop-shaping design on the reduced shaped plant
            shaped = design_loopshape(full_model, plan.method, order, plan.weights, plan.shaping)
            return shaped, shaped.controller, close_loop(full, shaped.controller, torque)

        shaped, controller, loop = reduced_design(plan.order)
        reduced, certificate, gap_bound = shaped.reduced, shaped.certificate, shaped.gap_bound
    else:
        reduced, controller, loop = reduced_design(plan.order)
        certificate, gap_bound = None, math.nan
    # the reference is the optimal design on the full model for the cost: the (d)LQG with the same weights
    # and no margin (alpha = 0), knowing the servo's torque and rate noise; discrete designs (dlqg, mpc):
    # the discrete LQG at the same sample time. No controller beats it on that cost, so a ratio is >= 1.
    optimal = dataclasses.replace(plan.weights, alpha=0.0)
    if plan.dt is None:
        full_controller = design_lqg(full, optimal, torque)
    else:
        full_controller = design_dlqg(full, optimal, plan.dt, torque)
    full_loop = close_loop(full, dataclasses.replace(full_controller, weights=plan.weights), torque)
    ratio = loop.cost / full_loop.cost if loop.stable else math.inf
    config = GridConfiguration(
        angles,
        loop,
        full_loop,
        float(ratio),
        _spillover(plan, full_model, controller, loop, reduced),
        controller,
        reduced,
        certificate,
        gap_bound,
    )
    return config, {order: reduced_design(order)[2].stable for order in extra_orders}


def _spillover(plan: _Plan, full_model, controller, loop, reduced):
    if plan.about_equilibrium:
        from flexred.reduction.control.gravity_loop import equilibrium_spillover

        return equilibrium_spillover(full_model, controller, loop, reduced)
    return spillover(full_model, controller, loop, reduced)


def closed_loop_grid(
    model="radial",
    axis: str = "theta3",
    values="0:180:19",
    fixed=None,
    method: str = "structure_bt",
    order: int = 6,
    shift: float = 0.2,
    kind: str = "lqg",
    weights: LQGWeights | None = None,
    dt: float | None = None,
    horizon: int = 30,
    u_max: float = 2.0,
    params=None,
    servo: JointServo | None = None,
    orders=None,
    damping=None,
    shaping=None,
) -> GridResult:
    """Close designs on reduced models around the full model over a 1-D grid of one joint angle.

    Parameters
    ----------
    model : str or ArmModel
        A built-in generated model name (``codegen.load``), e.g. ``"radial"``, or your own arm
        (:class:`flexred.models.arm.ArmModel`); sensors, torques and servo joints are then its
        own signal names (bare names such as ``q1``, ``tip_defl``).
    axis : str
        The angle swept (one of the model's angle names: ``theta1..3`` for the built-in models);
        the others stay at ``fixed``.
    values : str or sequence
        ``"START:STOP:COUNT"`` [deg] or angles (as :func:`flexred.reduction.sweep.parse_axis`).
    fixed : sequence or mapping, optional
        The angles [deg] not swept: one per angle of the model, in its order, or a mapping
        name -> deg. Default ``(0, 60, 60)`` for the built-in models, 0 for an arm.
    method, order, shift
        Reduction (``shift`` is replaced by ``weights.alpha`` for ``lqg_bt``).
    kind : {"lqg", "dlqg", "mpc"}
    weights : LQGWeights, optional
        Default :class:`LQGWeights` (built-in models) or :func:`default_weights` (an arm).
    dt : float, optional
        Sample time [s] of ``dlqg`` / ``mpc`` (required for them).
    horizon, u_max
        MPC horizon (samples) and torque bound.
    params : optional
        Model parameters (default: the report's normalized set; an arm's own defaults).
    servo : JointServo, optional
        Inner joint loop closed on the full model before anything else (the margin that damps
        the flexible modes); the reduction, both designs and both loops then use the servoed arm.
        The cost counts the torque the motors apply (servo included) and the rate noise
        (:mod:`flexred.reduction.control.closedloop`); the continuous design on the full model
        knows both (:func:`design_lqg` with the servo torque), so it stays the optimal one.
    orders : sequence of int, optional
        Further reduced orders whose designs are closed around the full model at every
        configuration for :attr:`GridResult.order_stability` (which orders are safe).
    damping : Damping, optional
        Structural damping of a built-in model (:class:`flexred.models.arm.spec.Damping`: modal
        ratios or Rayleigh), added at every configuration (an ArmModel carries its own).

    Raises
    ------
    FlexredValueError
        Unknown design, axis, fixed angle, servo joint or method; ``dt`` missing, <= 0 or NaN
        for a discrete design (each message names the argument, the value and what is allowed).
    """
    from flexred.reduction.sweep.api import parse_axis

    dt = _check_design(kind, dt)
    extra_orders = _check_orders(order, orders)
    source = grid_model(model, params, damping)
    if axis not in source.angle_names:
        raise FlexredValueError(
            f"axis={axis!r} is not an angle of {source.name}; allowed: {', '.join(source.angle_names)}"
        )
    grid = parse_axis(values, axis).degrees
    base = _fixed_angles(source, fixed)
    if weights is None:
        weights = LQGWeights() if source.arm is None else default_weights(source.arm)
    if kind == "loopshape" and shaping is None:
        from flexred.reduction.control.loopshape_grid import ShapingWeights

        shaping = ShapingWeights()
    plan = _Plan(
        method,
        int(order),
        float(weights.alpha if method_info(method).needs_weights else shift),
        kind,
        weights,
        dt,
        horizon,
        u_max,
        servo,
        shaping if kind == "loopshape" else None,
        source.arm is not None and source.arm.equilibrium is not None,
    )
    points = []
    for value in grid:
        angles = base.copy()
        angles[source.angle_names.index(axis)] = value
        points.append(angles)
    raw_models = [source.at(angles) for angles in points]
    equilibrium = None
    if plan.about_equilibrium:  # issue 18: the methods' rules checked on the view the loops close, before any work
        from flexred.reduction.control.gravity_loop import equilibrium_loops

        views = raw_models if servo is None else [servoed(m, servo) for m in raw_models]
        equilibrium = equilibrium_loops(
            source.arm,
            np.array(points),
            views,
            method=method,
            shift=plan.shift,
            servo=servo,
            params=params,
            design=kind,
        )
    configurations, stability = [], {plan.order: True, **{o: True for o in extra_orders}}
    for angles, raw_model in zip(points, raw_models):
        config, extra = _configuration(plan, raw_model, angles, extra_orders)
        configurations.append(config)
        stability[plan.order] &= config.loop.stable
        for o, stable in extra.items():
            stability[o] &= stable
    if equilibrium is not None and kind != "loopshape":  # does the design model have every unstable pole?
        from flexred.reduction.control.gravity_loop import missed_unstable_poles

        missed = [missed_unstable_poles(v, c.reduced) for v, c in zip(views, configurations)]
        equilibrium = dataclasses.replace(equilibrium, unstable_poles_missed=np.array(missed, dtype=int))
    return GridResult(
        source.name,
        method,
        plan.order,
        plan.shift,
        kind,
        dt,
        weights,
        axis,
        tuple(configurations),
        servo,
        source.angle_names,
        {o: bool(v) for o, v in sorted(stability.items())},
        damping,
        plan.shaping,
        equilibrium,
    )
