"""Controllers on reduced models (issue 11): designs, closing loops, MPC, LQG balanced truncation, bad input."""

import math

import control
import numpy as np
import pytest
import scipy.linalg as sla

from flexred.models.errors import DimensionError, FlexredTypeError, FlexredValueError, NonFiniteError
from flexred.reduction.control import LQGWeights, close_loop, design_dlqg, design_lqg, design_mpc, spillover
from flexred.reduction.control.design import Controller, check_sample_time
from flexred.reduction.reductors.lqg_bt import lqg_balanced_truncation


@pytest.fixture(scope="module")
def radial60():
    from flexred import codegen
    from flexred.models.manipulator.parameters import DEFAULT_NORMALIZED

    model = codegen.load("radial").second_order(np.radians([0.0, 60.0, 60.0]), DEFAULT_NORMALIZED)
    return model, model.to_statespace()


def test_lqg_margin_alpha_places_every_design_pole_left_of_minus_alpha(radial60):
    _, full = radial60
    for alpha in (0.0, 0.3):
        loop = close_loop(full, design_lqg(full, LQGWeights(alpha=alpha)))
        assert loop.stable
        assert loop.max_real_part < -alpha + 1e-9


def test_lqg_cost_equals_riccati_formula_of_the_optimal_lqg(radial60):
    # independent: J* = tr(X B W B^T) + tr(Y K^T R K) for the optimal LQG (alpha = 0)
    _, full = radial60
    w = LQGWeights()
    A, B, C = full.A, full.B, full.C
    wy = np.array([w.output_weights.get(n, 0.0) for n in full.output_labels])
    Q = (np.sqrt(wy)[:, None] * C).T @ (np.sqrt(wy)[:, None] * C)
    R = w.input_weight * np.eye(2)
    X = sla.solve_continuous_are(A, B, Q, R)
    Cm = C[[0, 2]]
    Y = sla.solve_continuous_are(A.T, Cm.T, w.process_noise * B @ B.T, w.measurement_noise * np.eye(2))
    K = np.linalg.solve(R, B.T @ X)
    expected = np.trace(X @ B @ B.T) * w.process_noise + np.trace(Y @ K.T @ R @ K)
    loop = close_loop(full, design_lqg(full, w))
    assert loop.cost == pytest.approx(expected, rel=1e-8)
    # any other stabilizing controller costs more under the same criterion
    other = design_lqg(full, LQGWeights(input_weight=1.0, measurement_noise=1.0))
    other = Controller(other.A, other.B, other.C, other.D, None, other.inputs, other.outputs, "lqg", w)
    assert close_loop(full, other).cost > loop.cost


def test_discrete_lqg_margin_bounds_the_spectral_radius(radial60):
    _, full = radial60
    dt, alpha = 0.05, 0.5
    loop = close_loop(full, design_dlqg(full, LQGWeights(alpha=alpha), dt))
    assert loop.spectral_radius < math.exp(-alpha * dt) + 1e-12
    # the s-plane real part from the z-plane poles computed here (not from the result's own radius);
    # poles, radius and cost against an independently assembled loop: tests/test_control_references.py
    assert loop.max_real_part == pytest.approx(np.log(np.abs(np.linalg.eigvals(loop.A))).max() / dt, rel=1e-9)
    assert loop.max_real_part < -alpha


@pytest.mark.parametrize("solver", ["osqp", "qpoases"])
def test_mpc_is_the_discrete_lqg_while_no_bound_is_active_and_respects_bounds(radial60, solver):
    _, full = radial60
    w = LQGWeights()
    mpc = design_mpc(full, w, dt=0.05, horizon=20, u_max=2.0, solver=solver)
    dlqg = design_dlqg(full, w, 0.05)
    np.testing.assert_allclose(mpc.linear_controller().C, dlqg.C, rtol=0, atol=1e-8 * np.abs(dlqg.C).max())
    x0 = np.random.default_rng(0).normal(size=8) * 1e-3
    np.testing.assert_allclose(mpc.control(x0), -mpc.unconstrained_gain() @ x0, atol=1e-7)
    u = mpc.control(x0 * 1e4)
    assert np.all(np.abs(u) <= 2.0 + 1e-6) and np.isclose(np.abs(u).max(), 2.0, atol=1e-6)


def test_lqg_bt_reduced_design_is_the_truncated_full_design(radial60):
    _, full = radial60
    w = LQGWeights(alpha=0.2)
    balanced = lqg_balanced_truncation(full, 8, 0.2, weights=w)
    mu = balanced.hankel_singular_values
    assert np.all(np.diff(mu) <= 0)
    # full order: the same controller (transfer function) as on the original realization
    c_full = design_lqg(full, w).to_statespace()
    c_bal = design_lqg(balanced.reduced, w).to_statespace()
    for omega in (0.3, 3.0, 12.7):
        np.testing.assert_allclose(c_bal(1j * omega), c_full(1j * omega), rtol=1e-6)
    # order 6: the design on the truncation is the truncation of the balanced design
    reduced = lqg_balanced_truncation(full, 6, 0.2, weights=w).reduced
    c6 = design_lqg(reduced, w)
    cb = design_lqg(balanced.reduced, w)
    np.testing.assert_allclose(c6.A, cb.A[:6, :6], atol=1e-6 * np.abs(cb.A).max())
    np.testing.assert_allclose(c6.B, cb.B[:6], atol=1e-6 * np.abs(cb.B).max())
    np.testing.assert_allclose(c6.C, cb.C[:, :6], atol=1e-6 * np.abs(cb.C).max())


def test_spillover_flags_kept_modes_and_predicts_the_sign_for_a_weak_loop(radial60):
    model, full = radial60
    c = design_lqg(full)
    weak = Controller(c.A, c.B, 1e-3 * c.C, c.D, None, c.inputs, c.outputs, "lqg", c.weights)
    loop = close_loop(full, weak)
    modes = spillover(model, weak, loop, full)
    assert [m.kept for m in modes] == [True, True]
    assert [m.kept for m in spillover(model, weak, loop, None)] == [False, False]
    for m in modes:  # weak loop: the first-order estimate is the exact shift to O(gain^2)
        assert m.predicted_real_part == pytest.approx(m.closed_loop_real_part, rel=1e-2)


@pytest.mark.parametrize("frequency_factor, kept", [(1.005, True), (1.1, False)])
def test_spillover_keeps_a_mode_only_if_the_design_model_has_a_pole_within_2_percent(radial60, frequency_factor, kept):
    """Design model = the full model with every frequency scaled by ``frequency_factor`` (K by its
    square): its poles lie 0.5 % (kept) or 10 % (not kept: the documented threshold is 2 %) from the
    full model's. Kills the threshold 2 % -> 50 % of closedloop.spillover."""
    import dataclasses

    model, full = radial60
    c = design_lqg(full)
    loop = close_loop(full, c)
    scaled = dataclasses.replace(model, K=frequency_factor**2 * np.asarray(model.K)).to_statespace()
    modes = spillover(model, c, loop, scaled)
    assert len(modes) == 2 and [m.kept for m in modes] == [kept, kept]


def test_lqg_bt_registers_on_demand_only():
    from flexred.reduction.reductors.lqg_bt import register
    from flexred.reduction.reductors.methods import METHODS

    had = "lqg_bt" in METHODS
    try:
        register()
        register()  # idempotent
        assert METHODS["lqg_bt"] is lqg_balanced_truncation
    finally:
        if not had:
            del METHODS["lqg_bt"]


def test_bad_input_is_a_clear_error(radial60):
    model, full = radial60
    c = design_lqg(full)
    with pytest.raises(DimensionError, match="does not fit|do not match"):
        close_loop(
            control.ss(
                full.A[:4, :4], full.B[:4, :1], full.C[:, :4], 0, inputs=["taubar2"], outputs=list(full.output_labels)
            ),
            c,
        )
    with pytest.raises(DimensionError, match="do not match"):
        close_loop(control.ss(full.A, full.B, full.C, 0, inputs=["a", "b"], outputs=list(full.output_labels)), c)
    with pytest.raises(DimensionError, match="do not fit"):
        Controller(c.A, c.B[:, :1], c.C, c.D, None, c.inputs, c.outputs, "lqg", c.weights)
    for dt in (0.0, -0.1):
        with pytest.raises(FlexredValueError, match="dt"):
            design_dlqg(full, None, dt)
    with pytest.raises(NonFiniteError, match="dt"):
        design_mpc(full, None, dt=float("nan"))
    with pytest.raises(FlexredTypeError, match="dt"):
        check_sample_time("0.1")
    with pytest.raises(FlexredValueError, match="sensors"):
        design_lqg(full, LQGWeights(sensors=("theta9",)))


def test_joint_servo_damps_every_mode_and_its_structured_reduction_stays_passive(radial60):
    from flexred.reduction.control.design import JointServo, servoed
    from flexred.reduction.control.grid import reduce_for_control

    model, _ = radial60
    arm = servoed(model, JointServo(1.0, 3.0))
    assert arm.to_statespace().poles().real.max() < -0.1
    reduced = reduce_for_control(arm, "structure_bt", 4, 0.2, LQGWeights())
    assert reduced.nstates == 4 and reduced.poles().real.max() < 0
    with pytest.raises(FlexredValueError, match="kd"):
        JointServo(1.0, 0.0)
    with pytest.raises(FlexredValueError, match="kp"):
        JointServo(float("nan"), 1.0)


def test_rigid_body_model_keeps_only_the_rigid_modes(radial60):
    from flexred.reduction.control.design import rigid_body_model

    model, full = radial60
    rigid = rigid_body_model(model)
    assert rigid.n == model.n_rigid == 2 and not np.any(rigid.K)
    # the rigid-body transfer function is the R0 / s^2 term of the full model, which dominates the
    # joint-angle outputs at low frequency (flexible terms O(1) against O(1/s^2) = 1e6)
    s = 1e-3j
    np.testing.assert_allclose(rigid.to_statespace()(s)[[0, 2]], full(s)[[0, 2]], rtol=1e-5)
