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
from flexred.reduction.control.design import discretize, signal_names
from flexred.reduction.control.mpc import MPC

__all__ = ["SlewResult", "linear_slew"]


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
