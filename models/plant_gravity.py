r"""Gravity and joint friction in the nonlinear plant (issue 18, items 3 and 4).

* **Gravity.** :func:`flexred.models.nonlinear.nonlinear_plant_from_arm_energies` (and
  ``nonlinear_plant_from_energies``) take ``gravity=`` as :meth:`flexred.models.arm.ArmModel.from_energies`
  does. The plant's :meth:`~flexred.models.nonlinear.NonlinearPlant.equilibrium` solves the static
  equilibrium at a configuration by Newton's method on the casadi gradient (any ``U``; the
  linear model's ``e*`` where ``U`` is quadratic in the deflections): the state ``x*`` and the holding
  input ``u*``. ``simulate(theta0_rad=...)`` starts there, and ``linearize`` is about it. The input of
  the plant is the total torque: to hold the arm at ``θ`` apply ``u*(θ)``; the linear model's input
  is the deviation ``δu = u - u*(θ)`` (the holding torque is the input offset).
* **Joint friction** (:class:`JointFriction`), per input ``j`` on the motion ``v_j = b_jᵀ q̇`` its
  torque does work on (the joint rate; the motor rate of an elastic joint), the generalized force
  ``-b_j (c_j v_j + F_j tanh(v_j / v_s))``: viscous ``c_j`` [input unit · s / coordinate unit] and
  smoothed Coulomb ``F_j`` [input unit] with the velocity scale ``v_s`` [coordinate unit / s]
  (default :data:`DEFAULT_VELOCITY_SCALE`; the Coulomb torque reaches 76 % of ``F_j`` at ``v = v_s``).
  The linear model of viscous friction is the damping ``Σ c_j b_j b_jᵀ`` (:func:`friction_damping`);
  Coulomb friction has no linearization at rest (its slope ``F_j / v_s`` is the smoothing's artefact).
"""

from __future__ import annotations

import math
import numbers
from collections.abc import Mapping
from dataclasses import dataclass

import numpy as np

from flexred.errors import FlexredTypeError, FlexredValueError

__all__ = ["DEFAULT_VELOCITY_SCALE", "JointFriction", "friction_spec", "friction_forces", "friction_damping",
           "plant_equilibrium", "plant_state_jacobian"]  # fmt: skip

#: Default velocity scale ``v_s`` of the smoothed Coulomb friction [coordinate unit / s].
DEFAULT_VELOCITY_SCALE = 1e-2


def _nonnegative(value, name: str, positive: bool = False) -> float:
    if (
        isinstance(value, bool)
        or not isinstance(value, numbers.Real)
        or not math.isfinite(value)
        or value < 0
        or (positive and value == 0)
    ):
        raise FlexredValueError(f"friction {name}={value!r} must be a finite number {'> 0' if positive else '>= 0'}")
    return float(value)


@dataclass(frozen=True)
class JointFriction:
    """Friction on one joint (see the module docstring).

    Attributes
    ----------
    viscous : float
        ``c >= 0`` [input unit · s / coordinate unit].
    coulomb : float
        ``F >= 0`` [input unit].
    velocity_scale : float
        ``v_s > 0`` [coordinate unit / s] of ``tanh(v / v_s)``.
    """

    viscous: float = 0.0
    coulomb: float = 0.0
    velocity_scale: float = DEFAULT_VELOCITY_SCALE

    def __post_init__(self) -> None:
        object.__setattr__(self, "viscous", _nonnegative(self.viscous, "viscous"))
        object.__setattr__(self, "coulomb", _nonnegative(self.coulomb, "coulomb"))
        object.__setattr__(self, "velocity_scale", _nonnegative(self.velocity_scale, "velocity_scale", positive=True))


def friction_spec(friction, input_names) -> dict[str, JointFriction]:
    """``{input name: JointFriction}`` from ``{input: JointFriction | {"viscous", "coulomb", "velocity_scale"}}``.

    Raises
    ------
    FlexredTypeError, FlexredValueError
        Not a mapping, an unknown input name or key, a parameter out of range (each named).
    """
    if friction is None:
        return {}
    if not isinstance(friction, Mapping):
        raise FlexredTypeError(f"friction={friction!r} must be a mapping input name -> JointFriction or "
                               "{'viscous': c, 'coulomb': F, 'velocity_scale': v_s}")  # fmt: skip
    out = {}
    for name, spec in friction.items():
        if name not in input_names:
            raise FlexredValueError(f"friction names {name!r}, which is not an input; allowed: {list(input_names)}")
        if isinstance(spec, JointFriction):
            out[name] = spec
        elif isinstance(spec, Mapping):
            unknown = set(spec) - {"viscous", "coulomb", "velocity_scale"}
            if unknown:
                raise FlexredValueError(
                    f"friction[{name!r}] has unknown keys {sorted(unknown)}; allowed: viscous, coulomb, velocity_scale"
                )
            out[name] = JointFriction(**spec)
        else:
            raise FlexredTypeError(f"friction[{name!r}] = {spec!r} must be a JointFriction or a mapping")
    return out


def friction_forces(friction: Mapping[str, JointFriction], B: np.ndarray, input_names, velocities) -> list:
    """The friction's generalized forces (sympy, one per coordinate) in the velocity symbols ``velocities``."""
    import sympy as sp

    forces = [sp.Integer(0)] * B.shape[0]
    for j, name in enumerate(input_names):
        f = friction.get(name)
        if f is None or (f.viscous == 0 and f.coulomb == 0):
            continue
        b = B[:, j]
        v = sum((float(b[i]) * velocities[i] for i in range(len(b)) if b[i]), sp.Integer(0))
        torque = f.viscous * v + (f.coulomb * sp.tanh(v / f.velocity_scale) if f.coulomb else 0)
        for i in np.flatnonzero(b):
            forces[i] -= float(b[i]) * torque
    return forces


def friction_damping(friction: Mapping[str, JointFriction], B: np.ndarray, input_names) -> np.ndarray:
    """``Σ_j c_j b_j b_jᵀ`` (n, n): the linear model of the viscous friction."""
    n = B.shape[0]
    D = np.zeros((n, n))
    for j, name in enumerate(input_names):
        f = friction.get(name)
        if f is not None:
            D += f.viscous * np.outer(B[:, j], B[:, j])
    return D


def plant_equilibrium(plant, angles) -> tuple[np.ndarray, np.ndarray]:
    """The static equilibrium ``(x*, u*)`` of a gravity plant at ``angles`` [rad] (Newton, from zero deflection).

    Raises
    ------
    EquilibriumError
        Newton's method fails (the configuration named).
    """
    from flexred.models.gravity import newton_equilibrium

    x0 = plant.rest_state(angles)
    n = plant.n
    idx = [plant.coordinates.index(a) for a in plant.angles]
    p = plant.parameters

    def grad(a):
        return np.array(plant.potential_gradient_function(a, p)).ravel()

    def hess(a):
        return np.array(plant.stiffness_function(a, p))

    Bm = np.array(plant.input_matrix_function(x0[:n], p))
    theta = {name: float(x0[i]) for name, i in zip(plant.angles, idx)}
    e_idx = [i for i in range(n) if i not in idx]
    a_star, u_star = newton_equilibrium(grad, hess, theta, np.zeros(len(e_idx)), Bm, idx)
    x = np.zeros(2 * n)
    x[:n] = a_star
    return x, u_star


def plant_state_jacobian(plant, x, u) -> tuple[np.ndarray, np.ndarray]:
    """``(∂f/∂x, ∂f/∂u)`` of the plant's ODE ``ẋ = f(x, u)`` at ``(x, u)`` (casadi AD of ``ode_function``)."""
    import casadi

    fn = plant._integrators.get("_state_jacobian")
    if fn is None:
        xs = casadi.SX.sym("x", 2 * plant.n)
        us = casadi.SX.sym("u", len(plant.inputs))
        ps = casadi.SX.sym("p", len(plant.parameters))
        f = plant.ode_function(xs, us, ps)
        fn = casadi.Function("ode_jacobian", [xs, us, ps], [casadi.jacobian(f, xs), casadi.jacobian(f, us)])
        plant._integrators["_state_jacobian"] = fn
    A, Bu = fn(np.asarray(x, dtype=float), np.asarray(u, dtype=float), plant.parameters)
    return np.array(A), np.array(Bu)
