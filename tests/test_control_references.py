"""Discrete LQG, MPC, closed-loop costs and grid ratios against independent references (issue 14 item 5).

References: python-control's ``dlqr``/``dlqe`` and ``c2d`` (SLICOT / its own ZOH), a closed loop
assembled here from the sampled plant and the controller's matrices, the cost as a brute-force sum
of the covariance recursion, the MPC as a stacked (non-condensed) QP solved by casadi's qpOASES
with the states as decision variables, and the continuous LQG optimum from its two Riccati
equations. Each test names the one-line mutation of the package it kills.
"""

import math

import control
import numpy as np
import pytest
import scipy.linalg as sla

from flexred.reduction.control import LQGWeights, close_loop, design_dlqg, design_lqg, design_mpc

DT = 0.05


@pytest.fixture(scope="module")
def radial60():
    from flexred import codegen
    from flexred.models.manipulator.parameters import DEFAULT_NORMALIZED

    model = codegen.load("radial").second_order(np.radians([0.0, 60.0, 60.0]), DEFAULT_NORMALIZED)
    return model, model.to_statespace()


def _sampled(full, dt):
    """ZOH sampling by python-control (not the package's ``discretize``)."""
    sysd = control.c2d(control.ss(full.A, full.B, full.C, full.D), dt, "zoh")
    return np.asarray(sysd.A), np.asarray(sysd.B)


def _weights_matrices(full, w, dt):
    wy = np.array([w.output_weights.get(name, 0.0) for name in full.output_labels])
    Cz = np.sqrt(wy)[:, None] * np.asarray(full.C)
    Cm = np.asarray(full.C)[[list(full.output_labels).index(s) for s in w.sensors]]
    return Cz, Cm, Cz.T @ Cz * dt, w.input_weight * dt * np.eye(full.B.shape[1])


@pytest.mark.parametrize("alpha", [0.0, 0.5])
def test_discrete_lqr_gain_is_python_controls_dlqr_on_the_scaled_model(radial60, alpha):
    """u = -K x with K = dlqr(ρ A_d, ρ B_d, Q dt, R dt), ρ = e^{α dt} (SLICOT's DARE, python-control's c2d)."""
    _, full = radial60
    w = LQGWeights(alpha=alpha)
    Ad, Bd = _sampled(full, DT)
    _, _, Qd, Rd = _weights_matrices(full, w, DT)
    rho = math.exp(alpha * DT)
    K, _, _ = control.dlqr(rho * Ad, rho * Bd, Qd, Rd)
    c = design_dlqg(full, w, DT)
    # both are backward-stable DARE solutions (scipy's QZ vs SLICOT's); measured agreement 4e-12
    # (α = 0) and 1.7e-11 (α = 0.5) of max |K|; 1e-9 keeps a 60-fold margin
    np.testing.assert_allclose(c.C, -K, rtol=0, atol=1e-9 * np.abs(K).max())


def test_discrete_kalman_gain_is_python_controls_dlqe_with_the_sampled_noises(radial60):
    """Predictor gain = dlqe(A_d, I, C_m, B_d W B_d^T / dt, V / dt) (α = 0).

    Kills ``W_d = W B_d B_d^T / dt`` -> ``* dt`` in ``discrete_lqg_gains`` (design.py): the gain
    then weighs the process noise 1/dt^2 = 400 times less."""
    _, full = radial60
    w = LQGWeights()
    Ad, Bd = _sampled(full, DT)
    _, Cm, _, _ = _weights_matrices(full, w, DT)
    Wd = w.process_noise * Bd @ Bd.T / DT
    L, _, _ = control.dlqe(Ad, np.eye(Ad.shape[0]), Cm, (Wd + Wd.T) / 2, w.measurement_noise / DT * np.eye(2))
    c = design_dlqg(full, w, DT)
    # the controller's input matrix is the predictor gain (x_k[t+1] = ... + L y_m[t]); measured 3e-12
    np.testing.assert_allclose(c.B, L, rtol=0, atol=1e-9 * np.abs(L).max())


def _independent_loop(full, c, dt, w):
    """The sampled closed loop assembled here, and its noise input and cost output matrices."""
    Ad, Bd = _sampled(full, dt)
    _, Cm, _, _ = _weights_matrices(full, w, dt)
    wy = np.array([w.output_weights.get(name, 0.0) for name in full.output_labels])
    Ak, Bk, Ck, Dk = c.A, c.B, c.C, c.D
    assert not Dk.any()  # a predictor: u[t] does not read y[t]
    Acl = np.block([[Ad, Bd @ Ck], [Bk @ Cm, Ak]])
    n, k, m = Ad.shape[0], Ak.shape[0], Bd.shape[1]
    # w held over a sample with variance W/dt enters like u; v with variance V/dt enters the observer
    Bcl = np.block(
        [
            [math.sqrt(w.process_noise / dt) * Bd, np.zeros((n, 2))],
            [np.zeros((k, m)), math.sqrt(w.measurement_noise / dt) * Bk],
        ]
    )
    Ccl = np.block(
        [
            [np.sqrt(wy)[:, None] * np.asarray(full.C), np.zeros((len(wy), k))],
            [np.zeros((m, n)), math.sqrt(w.input_weight) * Ck],
        ]
    )
    return Acl, Bcl, Ccl


@pytest.mark.parametrize("alpha", [0.0, 0.5])
def test_discrete_loop_poles_and_cost_from_an_independent_assembly(radial60, alpha):
    """Poles, spectral radius, s-plane real part and the cost E[z^T z] of the sampled loop.

    The cost is the brute-force sum ``Σ_t tr(C A^t B B^T A^tT C^T)`` (the covariance recursion,
    summed until a term is 1e-16 of the total: 4275 terms at α = 0 (ρ(A) = 0.997), 409 at α = 0.5). Kills the
    swapped noise pair (``sw``, ``sv``) of closedloop.py's discrete cost: W = 1 and V = 0.01 differ
    100-fold. Replaces the old check that recomputed ``log(radius) / dt`` from the result itself."""
    _, full = radial60
    w = LQGWeights(alpha=alpha)
    c = design_dlqg(full, w, DT)
    loop = close_loop(full, c)
    Acl, Bcl, Ccl = _independent_loop(full, c, DT, w)
    z = np.linalg.eigvals(Acl)
    radius = np.abs(z).max()
    assert loop.spectral_radius == pytest.approx(radius, rel=1e-10)
    assert loop.max_real_part == pytest.approx(np.log(np.abs(z)).max() / DT, rel=1e-8)
    assert loop.stable and radius < math.exp(-alpha * DT) + 1e-12
    total, X = 0.0, Bcl @ Bcl.T
    for _ in range(200000):
        term = float(np.trace(Ccl @ X @ Ccl.T))
        total += term
        if term <= 1e-16 * total:
            break
        X = Acl @ X @ Acl.T
    else:
        pytest.fail("the covariance sum did not converge")
    # the truncated geometric tail is <= 1e-16 / (1 - ρ²) ~ 2e-14 relative and the sum's rounding
    # ~terms * eps ~ 1e-12; measured agreement 3e-12 (α = 0) and 1.6e-10 (α = 0.5, the package's
    # Lyapunov solve); rel 1e-8 keeps a 60-fold margin over the worst
    assert loop.cost == pytest.approx(total, rel=1e-8)


def _stacked_qp_first_move(full, w, dt, horizon, u_max):
    """The MPC's first torque ``x_0 -> u_0`` from the stacked QP (states and torques as decision variables).

    ``min Σ_j ρ^{2j} (x_j^T Q_d x_j + u_j^T R_d u_j) + ρ^{2N} x_N^T P x_N`` subject to
    ``x_{j+1} = A_d x_j + B_d u_j``, ``x_0`` given, ``|u_j| <= u_max``; ``P`` = python-control's
    DARE solution of the scaled model, ``A_d, B_d`` its ``c2d``. Solved by casadi's qpOASES."""
    import casadi

    Ad, Bd = _sampled(full, dt)
    _, _, Qd, Rd = _weights_matrices(full, w, dt)
    rho = math.exp(w.alpha * dt)
    P, _, _ = control.dare(rho * Ad, rho * Bd, Qd, Rd)
    n, m = Bd.shape
    opti = casadi.Opti("conic")
    X = opti.variable(n, horizon + 1)
    U = opti.variable(m, horizon)
    x0 = opti.parameter(n)
    cost = 0
    for j in range(horizon):
        cost += rho ** (2 * j) * (casadi.bilin(Qd, X[:, j], X[:, j]) + casadi.bilin(Rd, U[:, j], U[:, j]))
        opti.subject_to(X[:, j + 1] == Ad @ X[:, j] + Bd @ U[:, j])
    cost += rho ** (2 * horizon) * casadi.bilin(np.asarray(P), X[:, horizon], X[:, horizon])
    opti.subject_to(X[:, 0] == x0)
    opti.subject_to(opti.bounded(-u_max, casadi.vec(U), u_max))
    opti.minimize(cost)
    opti.solver("qpoases", {"printLevel": "none"})
    first = opti.to_function("first_move", [x0], [U[:, 0]])
    return lambda x: np.asarray(first(x)).ravel()


@pytest.mark.parametrize("alpha", [0.0, 0.5])
def test_mpc_receding_horizon_is_the_stacked_qp_solution(radial60, alpha):
    """30 receding-horizon steps on the sampled plant from a state that saturates both torques:
    the torques go from the bounds through partly active sets to the interior, at α = 0 and 0.5.

    Kills the discount ``exp(2 α dt)`` -> ``exp(α dt)`` of mpc.py (α > 0 only: at α = 0 both are 1)."""
    _, full = radial60
    w = LQGWeights(alpha=alpha)
    horizon, u_max = 10, 2.0
    mpc = design_mpc(full, w, dt=DT, horizon=horizon, u_max=u_max, solver="qpoases")
    reference = _stacked_qp_first_move(full, w, DT, horizon, u_max)
    Ad, Bd = _sampled(full, DT)
    x = np.random.default_rng(1).normal(size=8) * 0.3
    saturated = interior = 0
    for _ in range(30):
        u_ref = reference(x)
        # qpOASES on two formulations (condensed, cond(H) = 335 / 821, vs stacked) of one QP:
        # measured agreement 3e-12 (α = 0) and 1.4e-11 (α = 0.5) of u_max; 1e-9 keeps a 70-fold margin
        np.testing.assert_allclose(mpc.control(x), u_ref, rtol=0, atol=1e-9 * u_max)
        saturated += int(np.isclose(np.abs(u_ref), u_max).any())
        interior += int((np.abs(u_ref) < 0.99 * u_max).all())
        x = Ad @ x + Bd @ u_ref
    assert saturated >= 1 and interior >= 1


def test_mpc_without_active_bounds_is_the_discrete_lqg_with_margin(radial60):
    """α = 0.5: the terminal cost makes the finite horizon exact only with the discount ρ^{2j}."""
    _, full = radial60
    w = LQGWeights(alpha=0.5)
    mpc = design_mpc(full, w, dt=DT, horizon=10, u_max=2.0)
    K, _, _ = control.dlqr(
        *(math.exp(w.alpha * DT) * x for x in _sampled(full, DT)), *_weights_matrices(full, w, DT)[2:]
    )
    # measured 8e-12 relative (both are DARE solutions, the MPC's through H^{-1} F, cond(H) ~ 800)
    np.testing.assert_allclose(mpc.unconstrained_gain(), K, rtol=0, atol=1e-9 * np.abs(K).max())


@pytest.mark.parametrize("rate_noise", [None, 0.0])
def test_grid_cost_ratio_is_the_reduced_design_cost_over_the_optimal_lqg_cost(rate_noise):
    """Continuous LQG, α = 0, joint servo: the cost counts the torque the motors apply,
    u = v - kp Bᵀq - kd Bᵀ(q' + n), the rate noise n with the design's measurement noise (or none),
    and the denominator is the optimal LQG cost for it, tr(X W_tot) + tr(Y Kᵀ R K) with the LQR's cross
    term Sᵀ = R T_x and W_tot = W B Bᵀ + N G Gᵀ (two Riccati equations solved here, the servo's matrices
    written out here), so the ratio is >= 1 for any design; a 4-state design is measurably worse (measured
    1.017 and 1.020 at θ3 = 30°, 90°, with and without the rate noise). Kills the cost of v alone (the old
    cost, 1.96 at θ3 = 30°, where this one is 18.43; 16.95 without the rate noise), a noise-free servo when
    the noise is the design's, and the inverted ratio of grid.py."""
    from flexred import codegen
    from flexred.models.manipulator.parameters import DEFAULT_NORMALIZED
    from flexred.reduction.control.design import JointServo, servoed
    from flexred.reduction.control.grid import closed_loop_grid

    w, servo = LQGWeights(), JointServo(1.0, 3.0, rate_noise=rate_noise)
    result = closed_loop_grid(
        axis="theta3", values=[30.0, 90.0], method="shifted_bt", order=4, shift=0.2, kind="lqg", weights=w, servo=servo
    )
    N = w.measurement_noise if rate_noise is None else rate_noise
    for cfg in result.configurations:
        arm = codegen.load("radial").second_order(np.radians(cfg.angles_deg), DEFAULT_NORMALIZED)
        full = servoed(arm, servo).to_statespace()
        A, B, C = (np.asarray(x) for x in (full.A, full.B, full.C))
        Bq = np.asarray(arm.B)
        Tx = -np.hstack([servo.kp * Bq.T, servo.kd * Bq.T])  # applied torque u = v + Tx x - kd n
        G = np.vstack([np.zeros_like(Bq), np.linalg.solve(arm.M, -servo.kd * Bq)])  # n enters the state
        Cz, Cm, _, _ = _weights_matrices(full, w, 1.0)
        R = w.input_weight * np.eye(2)
        S = Tx.T @ R
        X = sla.solve_continuous_are(A, B, Cz.T @ Cz + Tx.T @ R @ Tx, R, s=S)
        W_tot = w.process_noise * B @ B.T + N * G @ G.T
        Y = sla.solve_continuous_are(A.T, Cm.T, W_tot, w.measurement_noise * np.eye(2))
        K = np.linalg.solve(R, B.T @ X + S.T)
        optimal = np.trace(X @ W_tot) + np.trace(Y @ K.T @ R @ K)
        assert cfg.full_loop.cost == pytest.approx(optimal, rel=1e-7)
        assert cfg.loop.stable
        assert cfg.cost_ratio == pytest.approx(cfg.loop.cost / optimal, rel=1e-7)
        assert cfg.cost_ratio > 1.01
    assert result.cost_ratio_max == max(c.cost_ratio for c in result.configurations)
