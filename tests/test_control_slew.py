"""Slews of the nonlinear plant under controllers designed on reduced models (issue 11 items 3b, 6)."""

import numpy as np
import pytest

from flexred.models.errors import FlexredValueError, IntegrationError
from flexred.reduction.control import LQGWeights, design_dlqg
from flexred.reduction.control.design import Controller, JointServo, servoed


@pytest.fixture(scope="module")
def setup():
    from flexred import codegen
    from flexred.models.manipulator.parameters import DEFAULT_NORMALIZED
    from flexred.models.nonlinear import nonlinear_plant
    from flexred.reduction.control.grid import reduce_for_control

    servo = JointServo(1.0, 3.0)
    model = servoed(codegen.load("radial").second_order(np.radians([0.0, 60.0, 40.0]), DEFAULT_NORMALIZED), servo)
    weights = LQGWeights(alpha=0.3)
    controller = design_dlqg(reduce_for_control(model, "shifted_bt", 6, 0.2, weights), weights, 0.1)
    return nonlinear_plant(), servo, controller


def test_short_slew_tracks_the_reference_and_stays_small(setup):
    from flexred.reduction.control.slew import nonlinear_slew

    plant, servo, controller = setup
    r = nonlinear_slew(
        plant, controller, start_deg=[0, 60, 30], target_deg=[0, 60, 40], duration=4.0, ramp=2.0, servo=servo
    )
    assert r.time[-1] == pytest.approx(4.0)
    assert np.isfinite(r.coordinates["vbar_y3"]).all()
    assert abs(np.degrees(r.coordinates["theta3"][-1]) - 40.0) < 1.0  # tracked to within 1 deg
    assert 0 < r.max_tip_deflection < 0.1
    assert set(r.torques) == {"tau1", "tau2", "tau3"} and np.all(r.torques["tau1"] == 0)


def test_slew_outside_the_angle_box_is_refused(setup):
    from flexred.reduction.control.slew import nonlinear_slew

    plant, servo, controller = setup
    with pytest.raises(FlexredValueError, match="theta3=200.*outside the model's angle box"):
        nonlinear_slew(plant, controller, start_deg=[0, 60, 30], target_deg=[0, 60, 200], duration=1.0, servo=servo)


@pytest.mark.parametrize(
    "start, axis",
    [([0, 60, -10], "theta3=-10"), ([0, -5, 30], "theta2=-5"), ([5, 60, 30], "theta1=5"), ([0, 95, 30], "theta2=95")],
)
def test_slew_starting_below_or_above_the_angle_box_is_refused(setup, start, axis):
    """Both bounds of the box (θ1 in [0, 0], θ2 in [0, 90], θ3 in [0, 180] deg), before any work.
    Kills the box check without its lower bound (slew.py _check_box)."""
    from flexred.reduction.control.slew import nonlinear_slew

    plant, servo, controller = setup
    with pytest.raises(FlexredValueError, match=f"start_deg {axis} deg is outside the model's angle box"):
        nonlinear_slew(plant, controller, start_deg=start, target_deg=[0, 60, 40], duration=1.0, servo=servo)


def test_stable_verdict_needs_the_joints_within_2_percent_of_the_slew(setup):
    """A 10 s slew of 10 deg ends 0.67 deg (6.7 %) short on θ2 with the tip vibration decayed (last 20 %
    of the horizon below 20 % of the maximum): not stable by the documented 2 % rule. Kills the
    threshold 2 % -> 20 % (slew.py). At rest at the target the verdict is stable."""
    from flexred.reduction.control.slew import nonlinear_slew

    plant, servo, controller = setup
    r = nonlinear_slew(
        plant, controller, start_deg=[0, 60, 30], target_deg=[0, 60, 40], duration=10.0, ramp=2.0, servo=servo
    )
    errors = np.abs(np.degrees([r.coordinates["theta2"][-1], r.coordinates["theta3"][-1]]) - [60.0, 40.0])
    assert r.final_joint_error_deg == pytest.approx(errors.max(), rel=1e-12)
    assert 0.02 * 10.0 < errors.max() < 0.2 * 10.0  # measured 0.67 deg
    tip = np.abs(r.coordinates["vbar_y3"])
    assert tip[r.time >= 8.0].max() < 0.2 * tip.max()  # measured 0.06: the tip criterion alone would pass
    assert r.stable is False
    rest = nonlinear_slew(plant, controller, start_deg=[0, 60, 40], target_deg=[0, 60, 40], duration=1.0, servo=servo)
    assert rest.stable is True and rest.final_joint_error_deg == 0.0


def test_integrator_failure_reports_time_and_state_never_nan(setup):
    from flexred.reduction.control.slew import nonlinear_slew

    plant, servo, controller = setup
    brutal = Controller(
        controller.A,
        controller.B,
        controller.C,
        -1e9 * np.ones_like(controller.D),
        controller.dt,
        controller.inputs,
        controller.outputs,
        "dlqg",
        controller.weights,
    )
    with pytest.raises(IntegrationError, match=r"t = \d.*theta3=") as info:
        nonlinear_slew(plant, brutal, start_deg=[0, 60, 30], target_deg=[0, 60, 40], duration=1.0, servo=servo)
    assert info.value.time is not None and np.isfinite(info.value.state).all()


def test_the_slew_integrates_the_compiled_right_hand_side_and_agrees_with_sx(setup):
    """issue 16 item 4: the slew (and the closedloop command's, through slew_at_target) integrates
    the plant's compiled right-hand side where there is one (it integrated casadi SX always); the
    states agree with SX's within 10·N·(rtol·|x|max + atol), N intervals, the slew's tolerances."""
    from flexred.models.nonlinear import nonlinear_plant
    from flexred.reduction.control.slew import nonlinear_slew

    plant, servo, controller = setup
    if plant.compiled_ode is None:
        pytest.skip("no C compiler: the default plant is casadi SX")
    kwargs = dict(start_deg=[0, 60, 30], target_deg=[0, 60, 40], duration=1.0, ramp=1.0, servo=servo)
    compiled = nonlinear_slew(plant, controller, **kwargs)
    sx = nonlinear_slew(nonlinear_plant(compile=False), controller, **kwargs)
    assert compiled.right_hand_side.startswith("compiled C") and sx.right_hand_side == "casadi SX"
    intervals = compiled.time.size - 1
    for name, values in sx.coordinates.items():
        bound = 10 * intervals * (1e-8 * np.abs(values).max() + 1e-10)
        assert np.abs(compiled.coordinates[name] - values).max() <= bound, name
    for name, values in sx.torques.items():
        assert np.abs(compiled.torques[name] - values).max() <= 10 * intervals * (1e-8 * np.abs(values).max() + 1e-10)
