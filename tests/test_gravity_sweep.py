"""The sweep of a gravity-loaded arm (issue 18, items 1 and 2): the equilibrium and open-loop stability per
configuration in the dataset, and which reduction methods apply (the others refused with the reason)."""

import numpy as np
import pytest

from flexred.errors import FlexredValueError
from flexred.models.gravity_examples import GRAVITY_TWO_LINK_DEFAULTS, gravity_two_link
from flexred.models.gravity_views import open_loop, servoed_arm, static_equilibrium
from flexred.reduction.gravity_sweep import equilibrium_dataset
from flexred.reduction.sweep import sweep as _sweep


def sweep(model, **kwargs):
    """The sweep on the numpy back end of the generated arm (no C compile in the tests)."""
    from flexred.codegen import load_arm

    return _sweep(load_arm(model, backend="numpy"), **kwargs)


GRID = {"q1": "-90:90:3"}  # hanging, horizontal, standing (q2 = 0)


@pytest.fixture(scope="module")
def arm():
    return gravity_two_link(n_modes=1)


def test_servoed_sweep_holds_the_equilibrium_and_stability(arm):
    servo = servoed_arm(arm, kp=300.0, kd=5.0)
    ds = sweep(servo, grid=GRID, order=4, shift=1.0, method="structure_bt", horizon=0.5, progress=False)
    assert (ds.status.values == 0).all()
    for k, q1 in enumerate((-90.0, 0.0, 90.0)):
        eq = static_equilibrium(arm, theta_deg=[q1, 0.0])
        np.testing.assert_allclose(
            ds.holding_torque.values[k], list(eq.holding_torques.values()), rtol=1e-12, atol=1e-12
        )
        np.testing.assert_allclose(
            ds.static_deflection.values[k], list(eq.deflections.values()), rtol=1e-12, atol=1e-15
        )
    assert not ds.open_loop_unstable.values.any() and not ds.buckled.values.any()
    for k, q1 in enumerate((-90.0, 0.0, 90.0)):  # the servo's damping counted: the loop's poles are damped
        _, stab = open_loop(servo, theta_deg=[q1, 0.0])
        assert stab.largest_real_part < 0
        assert ds.open_loop_max_real_pole.values[k] == pytest.approx(stab.largest_real_part, rel=1e-9)
    assert list(ds.deflection.values) == ["e1"] and tuple(ds.attrs["gravity_vector"]) == (0.0, -9.80665, 0.0)
    # horizontal link 2: it holds its own weight and the payload (rigid part by hand; the deflection changes it by <1 %)
    p = GRAVITY_TWO_LINK_DEFAULTS
    rigid = 9.80665 * (p["m2"] * p["l2"] / 2 + p["mp"] * p["l2"])
    assert ds.holding_torque.sel(input="tau2").values[1] == pytest.approx(rigid, rel=1e-2)


def test_open_loop_methods_under_gravity_are_refused_with_the_reason(arm):
    _, standing = open_loop(arm, theta_deg=[90.0, 0.0])
    sigma = standing.largest_real_part
    with pytest.raises(FlexredValueError, match=r"needs K positive semidefinite.*q1=90 deg"):
        sweep(arm, grid=GRID, order=4, shift=1.0, method="structure_bt", horizon=0.5, progress=False)
    with pytest.raises(FlexredValueError, match=f"shifted_bt needs shift > {sigma:.6g}"):
        sweep(arm, grid=GRID, order=4, shift=0.5 * sigma, method="shifted_bt", horizon=0.5, progress=False)
    servo = servoed_arm(arm, kp=300.0, kd=5.0)
    with pytest.raises(FlexredValueError, match="no null space"):
        sweep(servo, grid=GRID, order=4, shift=1.0, method="rigid_modal", horizon=0.5, progress=False)


def test_equilibrium_dataset_flags_unstable_and_buckled_configurations():
    soft = gravity_two_link(n_modes=1, foreshortening=True)
    # one mode (x/l)²: bending stiffness 4 EI / l³ against the geometric stiffness of the axial load, 5.72 N/m here
    # (test_gravity_arm checks it by hand): standing link 2 buckles below EI2 = 5.72 l³ / 4 = 0.73 N m²
    params = dict(GRAVITY_TWO_LINK_DEFAULTS, EI2=0.5)
    ds = equilibrium_dataset(soft, {"q1": "-90:90:3"}, params=params)
    assert ds.open_loop_unstable.values[0] == 0 and ds.open_loop_unstable.values[2] == 1
    assert ds.buckled.values.tolist() == [0, 0, 1]
    assert ds.flexible_stiffness_min.values[0] > 0 > ds.flexible_stiffness_min.values[2]
    stiff = equilibrium_dataset(soft, {"q1": "-90:90:3"})
    assert stiff.buckled.values.tolist() == [0, 0, 0] and stiff.open_loop_unstable.values.tolist() == [0, 0, 1]


def test_open_loop_sweep_by_shifted_bt_beyond_the_unstable_pole(arm):
    _, standing = open_loop(arm, theta_deg=[90.0, 0.0])
    sigma = standing.largest_real_part
    ds = sweep(arm, grid=GRID, order=5, shift=1.3 * sigma, method="shifted_bt", horizon=0.5, progress=False)
    assert (ds.status.values == 0).all() and ds.open_loop_unstable.values.tolist() == [0, 0, 1]
    assert ds.poles_full.values[2].real.max() == pytest.approx(sigma, rel=1e-9)
    assert ds.open_loop_max_real_pole.values[2] == pytest.approx(sigma, rel=1e-12)
    assert np.isfinite(ds.step_error.values).all() and "K indefinite" in ds.attrs["reduction_path"]


def test_structure_methods_refuse_a_model_with_indefinite_stiffness(arm):
    from flexred.models.second_order import SecondOrderModel
    from flexred.reduction.reductors.methods import get_method

    m = arm.evaluate(np.radians([[90.0, 0.0]]))
    with pytest.raises(FlexredValueError, match="positive semidefinite"):
        SecondOrderModel(m["M"][0], m["K"][0], arm.B, m["C"][0])  # unchanged default: K >= 0 required
    model = SecondOrderModel(m["M"][0], m["K"][0], arm.B, m["C"][0], allow_indefinite_stiffness=True)
    for name in ("structure_bt", "structure_bt_free", "rigid_modal", "rigid_shifted_bt"):
        with pytest.raises(FlexredValueError, match="K is indefinite"):
            get_method(name)(model, 4, 10.0)
    result = get_method("shifted_bt")(model, 5, 10.0)
    assert result.order == 5
