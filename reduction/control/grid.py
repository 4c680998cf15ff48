"""Design on a reduced model at every configuration of a grid, close around the full linear model.

At each configuration the full model ``M(θ), K(θ)`` is reduced with a registered method
(:mod:`flexred.reduction.methods`; the structure-preserving methods with ``dc_correction=False``:
a feedthrough in the design model puts an algebraic loop through the observer), the controller is
designed on the reduced model, the *same* design is done on the full model, and both are closed
around the full model: stability, cost (:mod:`flexred.reduction.control.closedloop`), their ratio,
and the spillover to every flexible mode.
"""

from __future__ import annotations

import inspect
import math
from dataclasses import dataclass

import numpy as np

from flexred.models.errors import FlexredValueError
from flexred.reduction.control.closedloop import ClosedLoop, ModeSpillover, close_loop, spillover
from flexred.reduction.control.design import (
    Controller,
    JointServo,
    LQGWeights,
    check_sample_time,
    design_dlqg,
    design_lqg,
    servoed,
)
from flexred.reduction.control.mpc import design_mpc

__all__ = ["DESIGNS", "GridConfiguration", "GridResult", "closed_loop_grid", "design"]

DESIGNS = ("lqg", "dlqg", "mpc")


@dataclass(frozen=True, eq=False)
class GridConfiguration:
    """One configuration of the grid.

    Attributes
    ----------
    angles_deg : ndarray (3,)
        θ1, θ2, θ3 [deg].
    loop : ClosedLoop
        The controller designed on the reduced model, closed around the full model.
    full_loop : ClosedLoop
        The same design done on the full model, closed around the full model.
    cost_ratio : float
        ``loop.cost / full_loop.cost`` (inf if the loop is unstable).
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


@dataclass(frozen=True, eq=False)
class GridResult:
    """All configurations of a closed-loop grid, with the summary numbers of ``flexred closedloop``."""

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

    @property
    def margin(self) -> str:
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

    def summary(self) -> dict:
        out = {
            "model": self.model, "method": self.method, "order": self.order, "shift": self.shift,
            "design": self.design, "dt": self.dt, "axis": self.axis,
            "n_configurations": len(self.configurations),
            "stable_fraction": self.stable_fraction,
            "cost_ratio_max": _finite_or_none(self.cost_ratio_max),
            "full_design_max_real_part": self.full_design_max_real_part,
            "margin": self.margin, "weights": self.weights.as_dict(),
            "servo": None if self.servo is None else {"kp": self.servo.kp, "kd": self.servo.kd},
        }
        if self.dt is None:
            out["max_real_part"] = self.max_real_part
        else:
            out["max_spectral_radius"] = self.max_spectral_radius
            out["max_real_part_equivalent"] = self.max_real_part
        modes = []
        for i in range(len(self.configurations[0].spillover)):
            rows = [c.spillover[i] for c in self.configurations]
            modes.append({
                "mode": i + 1,
                "frequency_min": min(r.frequency for r in rows), "frequency_max": max(r.frequency for r in rows),
                "kept_fraction": float(np.mean([r.kept for r in rows])),
                "predicted_real_part_max": _finite_or_none(max(r.predicted_real_part for r in rows)),
                "closed_loop_real_part_max": max(r.closed_loop_real_part for r in rows),
            })
        out["spillover"] = modes
        return out


def _finite_or_none(x: float):
    return None if not math.isfinite(x) else float(x)


def design(plant, kind: str, weights: LQGWeights, dt: float | None = None, horizon: int = 30,
           u_max: float = 2.0) -> Controller:
    """The controller of design ``kind`` (``"lqg"``, ``"dlqg"``, ``"mpc"``: its unconstrained law)."""
    if kind == "lqg":
        return design_lqg(plant, weights)
    if kind == "dlqg":
        return design_dlqg(plant, weights, dt)
    if kind == "mpc":
        return design_mpc(plant, weights, dt, horizon, u_max).linear_controller()
    raise FlexredValueError(f"design must be one of {DESIGNS}, got design={kind!r}")


def reduce_for_control(full_model, method: str, order: int, shift: float, weights: LQGWeights):
    """Reduce ``full_model`` (SecondOrderModel) with ``method``; the result labelled like the full model."""
    import control

    from flexred.reduction.methods import get_method
    from flexred.reduction.control.lqg_bt import lqg_balanced_truncation

    full = full_model.to_statespace()
    if getattr(full_model, "is_damped", False) and method in ("structure_bt", "structure_bt_free"):
        return _damped_structure_bt(full_model, method, order, shift, full)
    # lqg_bt is resolved here, not through the registry (see flexred.reduction.control.lqg_bt.register)
    function = lqg_balanced_truncation if method == "lqg_bt" else get_method(method)
    options = {}
    parameters = inspect.signature(function).parameters
    if "dc_correction" in parameters or method in ("structure_bt", "rigid_modal", "rigid_shifted_bt"):
        options["dc_correction"] = False
    if "weights" in parameters:
        options["weights"] = weights
    source = full_model if method in ("structure_bt", "structure_bt_free", "rigid_modal", "rigid_shifted_bt") else full
    reduced = function(source, order, shift, **options).reduced
    return control.ss(reduced.A, reduced.B, reduced.C, reduced.D, inputs=list(full.input_labels),
                      outputs=list(full.output_labels))


def _damped_structure_bt(model, method: str, order: int, shift: float, full):
    """Galerkin projection of a damped model on the structure-preserving basis of its undamped twin.

    ``W`` from :func:`flexred.reduction.structure.structure_preserving_second_order` of
    ``(M, K, B, C)``; the reduced model is ``(W^T M W, W^T D W, W^T K W, W^T B, C W)``: symmetric,
    ``M_r > 0``, ``D_r >= 0``, ``K_r >= 0``, so it is passive and stable like the full one.
    """
    import control

    from flexred.models.second_order import SecondOrderModel
    from flexred.reduction.structure import structure_preserving_second_order

    undamped = SecondOrderModel(model.M, model.K, model.B, model.C, coordinates=model.coordinates,
                                inputs=model.inputs, outputs=model.outputs)
    W = structure_preserving_second_order(undamped, order, shift, keep_rigid=(method == "structure_bt"),
                                          dc_correction=False).V  # trial basis in q: Galerkin q = W xi
    sym = lambda X: (X + X.T) / 2  # noqa: E731
    reduced = SecondOrderModel(sym(W.T @ model.M @ W), sym(W.T @ model.K @ W), W.T @ np.asarray(model.B),
                               np.asarray(model.C) @ W, inputs=model.inputs, outputs=model.outputs,
                               damping=sym(W.T @ model.damping @ W)).to_statespace()
    return control.ss(reduced.A, reduced.B, reduced.C, reduced.D, inputs=list(full.input_labels),
                      outputs=list(full.output_labels))


def closed_loop_grid(model: str = "radial", axis: str = "theta3", values="0:180:19",
                     fixed_deg=(0.0, 60.0, 60.0), method: str = "structure_bt", order: int = 6,
                     shift: float = 0.2, kind: str = "lqg", weights: LQGWeights | None = None,
                     dt: float | None = None, horizon: int = 30, u_max: float = 2.0,
                     params=None, servo: JointServo | None = None) -> GridResult:
    """Close designs on reduced models around the full model over a 1-D grid of one joint angle.

    Parameters
    ----------
    model : str
        Generated model name (``codegen.load``), e.g. ``"radial"``.
    axis : {"theta1", "theta2", "theta3"}
        The angle swept; the others stay at ``fixed_deg``.
    values : str or sequence
        ``"START:STOP:COUNT"`` [deg] or angles (as :func:`flexred.reduction.sweep.parse_axis`).
    fixed_deg : (3,) floats
        The angles [deg] not swept.
    method, order, shift
        Reduction (``shift`` is replaced by ``weights.alpha`` for ``lqg_bt``).
    kind : {"lqg", "dlqg", "mpc"}
    weights : LQGWeights, optional
    dt : float, optional
        Sample time [s] of ``dlqg`` / ``mpc`` (required for them).
    horizon, u_max
        MPC horizon (samples) and torque bound.
    params : optional
        Model parameters (default: the report's normalized set).
    servo : JointServo, optional
        Inner joint loop closed on the full model before anything else (the margin that damps
        the flexible modes); the reduction, both designs and both loops then use the servoed arm.

    Raises
    ------
    FlexredValueError
        Unknown design, axis or method; ``dt`` missing, <= 0 or NaN for a discrete design.
    """
    from flexred import codegen
    from flexred.reduction.sweep import parse_axis

    weights = weights or LQGWeights()
    if kind not in DESIGNS:
        raise FlexredValueError(f"design must be one of {DESIGNS}, got design={kind!r}")
    if kind == "lqg":
        if dt is not None:
            raise FlexredValueError(f"dt={dt!r} given for the continuous design 'lqg'; use design 'dlqg' or 'mpc'")
    else:
        if dt is None:
            raise FlexredValueError(f"design {kind!r} needs a sample time dt > 0 [s]")
        dt = check_sample_time(dt)
    names = ("theta1", "theta2", "theta3")
    if axis not in names:
        raise FlexredValueError(f"axis must be one of {names}, got axis={axis!r}")
    grid = parse_axis(values, axis).degrees
    if method == "lqg_bt":
        shift = weights.alpha
    generated = codegen.load(model)
    if params is None:
        from flexred.reduction.sweep import _default_parameters

        params = _default_parameters(generated)
    configurations = []
    for value in grid:
        angles = np.array(fixed_deg, dtype=float)
        angles[names.index(axis)] = value
        full_model = generated.second_order(theta_rad=np.radians(angles), params=params)  # the unit is known
        if servo is not None:
            full_model = servoed(full_model, servo)
        full = full_model.to_statespace()
        reduced = reduce_for_control(full_model, method, order, shift, weights)
        controller = design(reduced, kind, weights, dt, horizon, u_max)
        loop = close_loop(full, controller)
        full_loop = close_loop(full, design(full, kind, weights, dt, horizon, u_max))
        ratio = loop.cost / full_loop.cost if loop.stable else math.inf
        configurations.append(GridConfiguration(angles, loop, full_loop, float(ratio),
                                                spillover(full_model, controller, loop, reduced), controller, reduced))
    return GridResult(model, method, int(order), float(shift), kind, dt, weights, axis, tuple(configurations), servo)
