r"""Linear MPC with input bounds on a (reduced) model, solved by a QP solver that casadi ships.

At every sample the MPC minimizes, over the torques ``u_0 .. u_{N-1}``,

.. math::

    \sum_{j=0}^{N-1} \rho^{2j}\left(x_j^T Q_d x_j + u_j^T R_d u_j\right) + \rho^{2N} x_N^T P x_N,
    \qquad |u_j| \le u_{max}, \qquad \rho = e^{\alpha\, dt},

from the estimate ``x_0`` of the predictor-form Kalman filter of
:func:`flexred.reduction.control.design.discrete_lqg_gains`, with ``P`` the regulator's Riccati
solution, and applies ``u_0``. While no bound is active this *is* the discrete LQG with margin
``alpha`` (the terminal cost makes the finite horizon exact); :meth:`MPC.linear_controller` returns
that law, computed from the QP's own matrices, for the stability analysis over a grid.
"""

from __future__ import annotations

import math
import numbers
from dataclasses import dataclass

import numpy as np

from flexred.models.errors import FlexredTypeError, FlexredValueError, NonFiniteError
from flexred.models.solver_calls import solver_call
from flexred.reduction.control.design import Controller, LQGWeights, check_sample_time, discrete_lqg_gains, signal_names

__all__ = ["MPC", "design_mpc", "QP_SOLVERS"]

#: QP plugins of casadi that :func:`design_mpc` accepts (checked with ``casadi.has_conic``).
QP_SOLVERS = ("qpoases", "osqp")


@dataclass(frozen=True, eq=False)
class MPC:
    """A linear MPC (condensed QP) with its observer. Build it with :func:`design_mpc`.

    Attributes
    ----------
    Ad, Bd : ndarray
        ZOH model of the design plant at ``dt``.
    Cm : ndarray
        Measured-output matrix of the design plant.
    L : ndarray
        Predictor gain of the observer ``x[t+1] = Ad x + Bd u + L (y_m - Cm x)``.
    H, F : ndarray
        Condensed QP: minimize ``1/2 U^T H U + (F x0)^T U``.
    dt, horizon, u_max : float, int, float
    solver : str
    weights : LQGWeights
    inputs, outputs : tuple of str
        Measured signals read and torques driven.
    """

    Ad: np.ndarray
    Bd: np.ndarray
    Cm: np.ndarray
    L: np.ndarray
    H: np.ndarray
    F: np.ndarray
    dt: float
    horizon: int
    u_max: float
    solver: str
    weights: LQGWeights
    inputs: tuple[str, ...]
    outputs: tuple[str, ...]
    _qp: object = None

    @property
    def n_states(self) -> int:
        return self.Ad.shape[0]

    def unconstrained_gain(self) -> np.ndarray:
        """``K`` with ``u_0 = -K x0`` when no bound is active (first block of ``H^{-1} F``)."""
        m = self.Bd.shape[1]
        return np.linalg.solve(self.H, self.F)[:m]

    def linear_controller(self) -> Controller:
        """The MPC with its observer while no bound is active, as a discrete :class:`Controller`."""
        K = self.unconstrained_gain()
        A = self.Ad - self.Bd @ K - self.L @ self.Cm
        return Controller(
            A,
            self.L,
            -K,
            np.zeros((K.shape[0], self.L.shape[1])),
            self.dt,
            self.inputs,
            self.outputs,
            "mpc",
            self.weights,
        )

    def control(self, x0: np.ndarray) -> np.ndarray:
        """Solve the QP from the state estimate ``x0`` (shape (n,)) and return ``u_0`` (shape (m,))."""
        x0 = np.asarray(x0, dtype=float).reshape(-1)
        if x0.shape != (self.n_states,):
            raise FlexredValueError(f"x0 must have shape ({self.n_states},), got {x0.shape}")
        if not np.isfinite(x0).all():
            raise NonFiniteError(f"x0 contains NaN or infinity: {x0}")
        m = self.Bd.shape[1]
        try:
            with solver_call():  # a SIGINT during the solve is a KeyboardInterrupt, not a failed QP
                sol = self._qp(
                    h=self.H,
                    g=self.F @ x0,
                    a=np.zeros((0, self.H.shape[0])),
                    lbx=-self.u_max,
                    ubx=self.u_max,
                    lba=np.zeros(0),
                    uba=np.zeros(0),
                )
        except RuntimeError as exc:
            raise FlexredValueError(
                f"the MPC's QP ({self.solver}) failed from the state estimate x0 = {x0.tolist()}"
            ) from exc
        return np.asarray(sol["x"], dtype=float).reshape(-1)[:m]

    def observe(self, x: np.ndarray, y: np.ndarray, u: np.ndarray) -> np.ndarray:
        """Observer update: the estimate at the next sample from the measurement ``y`` and torque ``u``."""
        return self.Ad @ x + self.Bd @ u + self.L @ (np.asarray(y, float) - self.Cm @ x)


def design_mpc(
    plant,
    weights: LQGWeights | None = None,
    dt: float = 0.05,
    horizon: int = 30,
    u_max: float = 2.0,
    solver: str = "osqp",
) -> MPC:
    """Linear MPC with ``|u| <= u_max`` on the continuous-time design ``plant``, sampled at ``dt``.

    Parameters
    ----------
    plant : control.StateSpace
        Design model (full or reduced), labelled as for :func:`design_lqg`.
    weights : LQGWeights, optional
    dt : float
        Sample time > 0 [s].
    horizon : int
        Prediction horizon N >= 1 (samples).
    u_max : float
        Torque bound > 0 (both joints).
    solver : {"osqp", "qpoases"}  (default osqp)

    Raises
    ------
    FlexredValueError, NonFiniteError, FlexredTypeError
        Bad ``dt``, ``horizon``, ``u_max`` or ``solver``; solver plugin not available in casadi.
    """
    import casadi

    weights = weights or LQGWeights()
    dt = check_sample_time(dt)
    if isinstance(horizon, bool) or not isinstance(horizon, numbers.Integral) or horizon < 1:
        raise FlexredValueError(f"horizon must be an integer >= 1 (samples), got horizon={horizon!r}")
    if isinstance(u_max, bool) or not isinstance(u_max, numbers.Real) or not math.isfinite(u_max) or u_max <= 0:
        raise FlexredValueError(f"u_max must be a finite torque bound > 0, got u_max={u_max!r}")
    if solver not in QP_SOLVERS:
        raise FlexredValueError(f"solver must be one of {QP_SOLVERS}, got solver={solver!r}")
    if not casadi.has_conic(solver):
        raise FlexredValueError(f"the casadi QP plugin {solver!r} cannot be loaded on this installation")
    Ad, Bd, Cm, Dm, K, L, P = discrete_lqg_gains(plant, weights, dt)
    if np.abs(Dm).max(initial=0.0) > 0:
        raise FlexredValueError("design_mpc needs a design model without feedthrough to the measured outputs (D_m = 0)")
    C = np.asarray(plant.C, float)
    outputs = signal_names(plant, "outputs")
    wy = weights.output_weight_vector(outputs)
    Qd = (np.sqrt(wy)[:, None] * C).T @ (np.sqrt(wy)[:, None] * C) * dt
    Rd = weights.input_weight * dt * np.eye(Bd.shape[1])
    n, m = Bd.shape
    N = int(horizon)
    rho2 = math.exp(2 * weights.alpha * dt)
    # prediction x_j = Phi_j x0 + Gamma_j U, j = 0..N
    Phi = [np.eye(n)]
    for _ in range(N):
        Phi.append(Ad @ Phi[-1])
    Gamma = np.zeros((N + 1, n, N * m))
    for j in range(1, N + 1):
        Gamma[j] = Ad @ Gamma[j - 1]
        Gamma[j][:, (j - 1) * m : j * m] += Bd
    H = np.zeros((N * m, N * m))
    F = np.zeros((N * m, n))
    for j in range(N + 1):
        W = rho2**j * (Qd if j < N else P)
        H += Gamma[j].T @ W @ Gamma[j]
        F += Gamma[j].T @ W @ Phi[j]
    for j in range(N):
        H[j * m : (j + 1) * m, j * m : (j + 1) * m] += rho2**j * Rd
    H = H + H.T  # 1/2 U^T H U with H = 2 (Γ^T Q Γ + R)
    F = 2 * F
    options = (
        {"printLevel": "none"}
        if solver == "qpoases"
        else {"osqp": {"verbose": False, "eps_abs": 1e-9, "eps_rel": 1e-9}}
    )
    qp = casadi.conic(
        "mpc_qp", solver, {"h": casadi.Sparsity.dense(N * m, N * m), "a": casadi.Sparsity(0, N * m)}, options
    )
    return MPC(
        Ad, Bd, Cm, L, H, F, dt, N, float(u_max), solver, weights, weights.sensors, signal_names(plant, "inputs"), qp
    )
