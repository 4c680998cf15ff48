r"""Closed loops of a gravity-loaded arm on the deviations from its static equilibrium (issue 18).

At a configuration ``θ`` the arm rests at ``q*(θ) = (θ, e*(θ))`` held by the torques ``τ*(θ)``
(:mod:`flexred.models.gravity_views`); its linear model is that of the deviations
``δq = q - q*(θ)``, ``δu = u - τ*(θ)``. :func:`flexred.reduction.control.grid.closed_loop_grid` designs
the controller on the reduced model of those deviations and closes it around the full one: the torque
the motors apply is ``τ*(θ) + δu``, the controller's ``δu`` plus the holding torque (the feedforward).

Two views, as the sweep's (:mod:`flexred.reduction.gravity_sweep`): the open loop held by ``τ*`` only
(above horizontal its ``K`` is indefinite, with unstable real poles: only ``shifted_bt`` with a shift
beyond the largest of them reduces it), or the servoed arm (``servo=JointServo(kp, kd)``: ``K + k_p B Bᵀ``
definite once ``k_p`` exceeds the gravity stiffness, and the structure-preserving methods apply). The
methods' rules are checked at every configuration before any work
(:func:`flexred.reduction.gravity_sweep.check_method_under_gravity`); :class:`EquilibriumLoops` holds
``τ*``, ``e*`` and the open-loop stability of the view per configuration, for the JSON and the NetCDF.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from flexred.errors import FlexredValueError

__all__ = [
    "EquilibriumLoops",
    "add_equilibrium_variables",
    "deviation_model",
    "equilibrium_loops",
    "equilibrium_spillover",
    "is_gravity_arm",
    "missed_unstable_poles",
]


def is_gravity_arm(model) -> bool:
    """Whether ``model`` is an arm with gravity (:attr:`~flexred.models.arm.ArmModel.equilibrium` set)."""
    return getattr(model, "equilibrium", None) is not None


def deviation_model(arm, angles_deg, params=None):
    """The linear model of the deviations from the static equilibrium at ``angles_deg`` (deg, the arm's order).

    A :class:`~flexred.models.second_order.SecondOrderModel` like ``arm.second_order``, built with
    ``allow_indefinite_stiffness=True`` where ``K`` is indefinite (the open loop held above horizontal),
    with the arm's damping (modal damping refused there with the reason: :func:`modal_safe_damping`).
    """
    from flexred.models.gravity_views import modal_safe_damping
    from flexred.models.second_order import SecondOrderModel

    theta = np.radians(np.asarray(angles_deg, dtype=float).reshape(1, -1))
    mats = {k: v[0] for k, v in arm.evaluate(theta, params).items()}
    where = dict(zip(arm.angle_names, theta[0].tolist()))
    D = modal_safe_damping(arm, mats["M"], mats["K"], mats.get("D"), where)
    K = np.asarray(mats["K"], dtype=float)
    lam = np.linalg.eigvalsh(0.5 * (K + K.T))
    indefinite = bool(lam.size and lam[0] < -1e-9 * max(float(np.abs(lam).max()), np.finfo(float).tiny))
    if indefinite and D is not None:
        lam_D = np.linalg.eigvalsh(0.5 * (D + D.T))
        if lam_D[0] < -1e-9 * max(float(np.abs(lam_D).max()), np.finfo(float).tiny):
            raise FlexredValueError(
                f"arm {arm.name!r}: at {_where(arm, angles_deg)} the open loop held against gravity has an indefinite K, "
                f"so its damping (Rayleigh beta K) has the eigenvalue {lam_D[0]:.6g} < 0; use mass-proportional damping "
                "({'rayleigh': (alpha, 0)}) or the servoed arm (servo=JointServo(kp, kd))"
            )
    kwargs = dict(coordinates=arm.coordinates, inputs=arm.inputs, outputs=arm.outputs, units=arm.units)
    if D is not None:
        kwargs["damping"] = D
    for label in ("C_velocity", "C_acceleration"):
        if label in mats:
            kwargs[label] = np.asarray(mats[label], dtype=float)
    return SecondOrderModel(M=mats["M"], K=K, B=arm.B, C=mats["C"], allow_indefinite_stiffness=indefinite, **kwargs)


def _where(arm, angles_deg) -> str:
    return ", ".join(f"{n}={v:g} deg" for n, v in zip(arm.angle_names, np.ravel(angles_deg)))


@dataclass(frozen=True, eq=False)
class EquilibriumLoops:
    """The static equilibria of a closed-loop grid of a gravity-loaded arm.

    Attributes
    ----------
    gravity : tuple of 3 float
        The free-fall vector in the base frame [m/s²].
    view : str
        ``"servoed"`` (the joint servo closed first) or ``"open loop"`` (held by ``τ*`` only).
    inputs, deflections : tuple of str
        Names of the columns of :attr:`holding_torque` and :attr:`static_deflection`.
    holding_torque : ndarray (N, m)
        ``τ*(θ)`` per configuration [input units]: the feedforward added to the controller's torque.
    static_deflection : ndarray (N, n_e)
        ``e*(θ)`` per configuration [coordinate units].
    max_real_pole : ndarray (N,)
        Largest real part of the poles of the view's linear model (before the controller) [1/time unit].
    unstable : ndarray of bool (N,)
        That model is unstable (an unstable real pole of the arm held above horizontal).
    time_unit : str
    unstable_poles_missed : ndarray of int (N,) or None
        Unstable poles of the view that the reduced design model does not have (none within 2 % of the
        pole): balanced truncation of the shifted system may drop an unstable mode, and a design on such a
        model cannot stabilize the full one there (:func:`missed_unstable_poles`).
    """

    gravity: tuple
    view: str
    inputs: tuple
    deflections: tuple
    holding_torque: np.ndarray
    static_deflection: np.ndarray
    max_real_pole: np.ndarray
    unstable: np.ndarray
    time_unit: str = "s"
    unstable_poles_missed: np.ndarray | None = None

    @property
    def statement(self) -> str:
        """What the loops are about, for the JSON and the NetCDF."""
        g = ", ".join(f"{v:g}" for v in self.gravity)
        return (
            f"deviations from the static equilibrium under gravity g=({g}) m/s^2: states dq = q - q*(theta), "
            "inputs du = u - tau*(theta); the torque applied is tau*(theta) (holding_torque) plus the controller's"
        )

    def summary(self) -> dict:
        """The JSON record (per configuration lists in the grid's order)."""
        return {
            "linearized_about": self.statement,
            "gravity_vector": [float(v) for v in self.gravity],
            "gravity_units": "m/s^2",
            "view": self.view,
            "inputs": list(self.inputs),
            "deflections": list(self.deflections),
            "holding_torque": self.holding_torque.tolist(),
            "static_deflection": self.static_deflection.tolist(),
            "max_real_pole": self.max_real_pole.tolist(),
            "max_real_pole_units": f"1/{self.time_unit}",
            "unstable_before_control": [bool(v) for v in self.unstable],
            **(
                {}
                if self.unstable_poles_missed is None
                else {
                    "unstable_poles_missed_by_the_design_model": [int(v) for v in self.unstable_poles_missed],
                    "unstable_poles_missed_note": "unstable poles of the full model the reduced design model does not "
                    "have (none within 2 %): a design on it cannot stabilize the full model there; a larger order "
                    "or the servoed arm",
                }
            ),
        }


def equilibrium_loops(arm, angles_deg: np.ndarray, models, *, method: str, shift: float, servo, params=None,
                      design: str = "lqg"):  # fmt: skip
    """The equilibria at every configuration, the methods' rules checked on the models the loops close.

    Parameters
    ----------
    arm : ArmModel
        With gravity.
    angles_deg : ndarray (N, n_angles)
    models : sequence of SecondOrderModel
        The view's linear model at each configuration (servoed when ``servo`` is given).
    method, shift : the reduction (``shift`` the one the method uses)
    design : str
        The controller design (named in a refusal: ``loopshape`` reduces the shaped plant by ``ncf_bt``).
    servo : JointServo or None
    params : optional

    Returns
    -------
    EquilibriumLoops

    Raises
    ------
    FlexredValueError
        A method that does not apply at some configuration (the rule, the configuration and what
        applies instead: :func:`flexred.reduction.gravity_sweep.check_method_under_gravity`).
    """
    from flexred.models.gravity_views import equilibria, open_loop_stability
    from flexred.reduction.gravity_sweep import check_method_under_gravity

    angles_deg = np.atleast_2d(np.asarray(angles_deg, dtype=float))
    e_star, tau_star = equilibria(arm, np.radians(angles_deg), params)
    N = angles_deg.shape[0]
    data = {
        k: np.zeros(N, dtype=np.int8)
        for k in ("open_loop_unstable", "stiffness_negative_count", "stiffness_zero_count", "buckled")
    }
    data["open_loop_max_real_pole"] = np.zeros(N)
    for k, m in enumerate(models):
        s = open_loop_stability(m.M, m.K, m.B, m.damping if getattr(m, "is_damped", False) else None)
        data["open_loop_max_real_pole"][k] = s.largest_real_part
        data["open_loop_unstable"][k] = s.unstable
        data["stiffness_negative_count"][k] = s.n_negative_stiffness
        data["stiffness_zero_count"][k] = s.n_zero_stiffness
        data["buckled"][k] = s.flexible_indefinite
    time_unit = arm.units.time or "time unit"
    view = "open loop" if servo is None else "servoed"
    try:
        check_method_under_gravity(method, shift, data, arm.angle_names, angles_deg, time_unit)
    except FlexredValueError as exc:
        raise FlexredValueError(
            f"closedloop (design {design!r}, method {method!r}) on the {view} arm {arm.name!r} under gravity: {exc}"
        ) from None
    return EquilibriumLoops(
        gravity=tuple(float(v) for v in arm.equilibrium.gravity.vector),
        view=view,
        inputs=tuple(arm.inputs),
        deflections=tuple(arm.equilibrium.deflections),
        holding_torque=tau_star,
        static_deflection=e_star,
        max_real_pole=data["open_loop_max_real_pole"],
        unstable=data["open_loop_unstable"].astype(bool),
        time_unit=time_unit,
    )


def missed_unstable_poles(model, reduced) -> int:
    """How many unstable poles of ``model`` (SecondOrderModel) the reduced ``control.StateSpace`` lacks (no reduced
    pole within 2 % of ``max(|p|, 1)``); unstable as :data:`flexred.models.gravity_views.UNSTABLE_RTOL` says."""
    from flexred.models.gravity_views import UNSTABLE_RTOL

    poles = np.linalg.eigvals(np.asarray(model.to_statespace().A, dtype=float))
    unstable = poles[poles.real > UNSTABLE_RTOL * max(1.0, float(np.abs(poles).max()))]
    kept = np.asarray(reduced.poles(), dtype=complex)
    return int(sum(not (kept.size and np.abs(kept - p).min() < 0.02 * max(abs(p), 1.0)) for p in unstable))


def _controller_response(controller, omega: float) -> np.ndarray:
    """``H(jω)`` of the controller (sampled: ``z = e^{jω dt}`` with the hold's half-sample delay)."""
    s = 1j * omega if controller.dt is None else np.exp(1j * omega * controller.dt)
    k = controller.n_states
    H = controller.C @ np.linalg.solve(s * np.eye(k) - controller.A, controller.B) + controller.D
    if controller.dt is not None:
        x = omega * controller.dt / 2
        H = H * np.exp(-1j * x) * (np.sin(x) / x if x else 1.0)
    return H


def equilibrium_spillover(model, controller, loop, reduced=None) -> tuple:
    """:func:`flexred.reduction.control.closedloop.spillover` for a model about an equilibrium under gravity.

    The flexible modes are the ``n - rank(B)`` highest eigenpairs of ``(K, M)`` (the others are the joint
    directions, whose gravity stiffness may be negative: no oscillatory mode there), so that every
    configuration of a grid reports the same modes whatever the sign of its pendulum stiffness.
    """
    import scipy.linalg

    from flexred.reduction.control.closedloop import ModeSpillover

    M, K = np.asarray(model.M, dtype=float), np.asarray(model.K, dtype=float)
    B, C = np.asarray(model.B, dtype=float), np.asarray(model.C, dtype=float)
    omega_squared, basis = scipy.linalg.eigh(0.5 * (K + K.T), 0.5 * (M + M.T))
    n_flexible = M.shape[0] - int(np.linalg.matrix_rank(B))
    outputs, inputs = tuple(model.outputs), tuple(model.inputs)
    rows = np.array([outputs.index(name) for name in controller.inputs], dtype=int)
    order = np.array([controller.outputs.index(name) for name in inputs], dtype=int)
    s_poles = loop.poles if loop.dt is None else np.log(loop.poles.astype(complex)) / loop.dt
    reduced_poles = np.asarray(reduced.poles(), dtype=complex) if reduced is not None else np.zeros(0)
    damped = bool(getattr(model, "is_damped", False))
    open_poles = np.asarray(model.to_statespace().poles(), dtype=complex) if damped else np.zeros(0)
    out = []
    for i in range(M.shape[0] - n_flexible, M.shape[0]):
        omega = float(math.sqrt(max(omega_squared[i], 0.0)))
        pole = 1j * omega if not damped else open_poles[np.argmin(np.abs(open_poles - 1j * omega))]
        if damped or omega == 0.0:
            predicted = math.nan
        else:
            b, c = basis[:, i] @ B, C[rows] @ basis[:, i]  # mass-normalized mode shape
            predicted = float(((b @ _controller_response(controller, omega)[order] @ c) / (2j * omega)).real)
        nearest = s_poles[np.argmin(np.abs(s_poles - pole))]
        kept = bool(reduced_poles.size and np.min(np.abs(reduced_poles - pole)) < 0.02 * max(abs(pole), omega))
        out.append(ModeSpillover(omega, kept, predicted, float(nearest.real)))
    return tuple(out)


def add_equilibrium_variables(ds, equilibrium: EquilibriumLoops) -> None:
    """Add ``holding_torque (configuration, torque)``, ``static_deflection (configuration, deflection)``, the
    view's largest real pole and the statement (attribute ``linearized_about``) to a controllers dataset."""
    torques = [str(v) for v in ds["torque"].values]
    columns = [equilibrium.inputs.index(name) for name in torques]
    ds["holding_torque"] = (("configuration", "torque"), equilibrium.holding_torque[:, columns])
    ds["holding_torque"].attrs["long_name"] = "holding torques tau*(theta): the feedforward added to the controller's"
    ds["static_deflection"] = (("configuration", "deflection"), equilibrium.static_deflection)
    ds["static_deflection"].attrs["long_name"] = "static deflections e*(theta) at the equilibrium"
    ds.coords["deflection"] = list(equilibrium.deflections)
    ds["open_loop_max_real_pole"] = (("configuration",), equilibrium.max_real_pole)
    ds["open_loop_max_real_pole"].attrs.update(
        units=f"1/{equilibrium.time_unit}", long_name=f"largest real part of the poles of the {equilibrium.view} arm"
    )
    if equilibrium.unstable_poles_missed is not None:
        ds["unstable_poles_missed"] = (("configuration",), equilibrium.unstable_poles_missed)
        ds["unstable_poles_missed"].attrs["long_name"] = "unstable poles of the full model the design model lacks"
    ds.attrs["linearized_about"] = equilibrium.statement
    ds.attrs["gravity_vector"] = np.array(equilibrium.gravity, dtype=float)
    ds.attrs["gravity_view"] = equilibrium.view
