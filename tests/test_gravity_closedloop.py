"""Issue 18 (closed loop, item 1; the slew, "Done when"): ``closed_loop_grid``, ``flexred closedloop`` and the
nonlinear slew of a gravity-loaded arm, on the deviations from its static equilibrium.

The arm: two links in a vertical plane, link 2 flexible with one assumed mode
(:func:`flexred.models.gravity_loop_examples.sensed_gravity_two_link`), joint encoders ``q1``, ``q2``; its
nonlinear plant from the same energies with joint viscous and smoothed Coulomb friction.

Independent references: the holding torques of the horizontal arm by hand (statics of the rigid links:
the transverse deflection of a horizontal link moves its masses vertically only, so without foreshortening
the torques are exact); the open-loop pole from :func:`flexred.models.gravity_views.open_loop`; the slew
without the feedforward of the holding torque (it must be measurably worse, so the test can fail).
"""

from __future__ import annotations

import json

import numpy as np
import pytest

from flexred.errors import FlexredValueError
from flexred.models.gravity_examples import GRAVITY_TWO_LINK_DEFAULTS
from flexred.reduction.cli import main

G = 9.80665
SERVO = (300.0, 5.0)  # kp above the gravity stiffness: K + kp B B^T definite everywhere
FRICTION = {
    "tau1": {"viscous": 0.2, "coulomb": 0.5, "velocity_scale": 0.01},
    "tau2": {"viscous": 0.1, "coulomb": 0.2, "velocity_scale": 0.01},
}
ARM_FILE = f"""
from flexred.models.gravity_loop_examples import gravity_two_link_plant, sensed_gravity_two_link
arm = sensed_gravity_two_link(n_modes=1)
plant = gravity_two_link_plant(n_modes=1, friction={FRICTION!r})
"""


@pytest.fixture(scope="module")
def arm():
    from flexred.models.gravity_loop_examples import sensed_gravity_two_link

    return sensed_gravity_two_link(n_modes=1)


@pytest.fixture(scope="module")
def servoed_grid(arm):
    from flexred.reduction.control.design import JointServo
    from flexred.reduction.control.grid import closed_loop_grid

    return closed_loop_grid(
        arm, axis="q1", values="-90:0:3", method="structure_bt", order=4, shift=1.0, servo=JointServo(*SERVO)
    )


def _rigid_holding_torques_horizontal():
    p = GRAVITY_TWO_LINK_DEFAULTS
    tau2 = G * (p["m2"] * p["l2"] / 2 + p["mp"] * p["l2"])
    tau1 = G * (p["m1"] * p["l1"] / 2 + p["mh2"] * p["l1"] + p["m2"] * (p["l1"] + p["l2"] / 2))
    return np.array([tau1 + G * p["mp"] * (p["l1"] + p["l2"]), tau2])


def test_servoed_closed_loop_grid_is_on_the_deviations_from_the_equilibrium(arm, servoed_grid):
    from flexred.models.gravity_views import open_loop, servoed_arm

    grid = servoed_grid
    eq = grid.equilibrium
    assert grid.stable_fraction == 1.0 and eq.view == "servoed" and eq.inputs == ("tau1", "tau2")
    # hanging: no torque, no deflection; horizontal: the statics by hand (exact for this arm)
    np.testing.assert_allclose(eq.holding_torque[0], 0.0, atol=1e-12)
    np.testing.assert_allclose(eq.holding_torque[2], _rigid_holding_torques_horizontal(), rtol=1e-12)
    assert eq.static_deflection[2, 0] < 0 < -eq.static_deflection[1, 0] < -eq.static_deflection[2, 0]  # sags down
    # the view's poles by another route: the symbolic servoed arm (servoed_arm: K + kp B Bᵀ, D + kd B Bᵀ as an ArmModel)
    servoed = servoed_arm(arm, *SERVO)
    for k, cfg in enumerate(grid.configurations):
        assert eq.max_real_pole[k] == pytest.approx(
            open_loop(servoed, theta_deg=cfg.angles_deg)[1].largest_real_part, rel=1e-9
        )
    summary = grid.summary()
    assert "deviations from the static equilibrium under gravity g=(0, -9.80665, 0)" in summary["linearized_about"]
    assert np.shape(summary["equilibrium"]["holding_torque"]) == (3, 2)
    assert summary["equilibrium"]["unstable_before_control"] == [False, False, False]


def test_certificates_of_the_servoed_grid_are_on_the_model_about_the_equilibrium(arm, servoed_grid):
    """The box certificate works on the arm's exact affine form: between the grid points it is the linear model
    about the equilibrium there (checked at angles off the grid), and it certifies the servoed LQG grid."""
    from flexred.reduction.control.certify_grid import grid_certificates
    from flexred.reduction.control.design import servoed
    from flexred.reduction.control.gravity_loop import deviation_model

    affine = arm.affine_form(("q1",), fixed={"q2": 0.0})
    for deg in (-77.0, -13.0):
        M, K, _ = (x[0] for x in affine.evaluate(np.radians([deg])))
        model = deviation_model(arm, [deg, 0.0])
        np.testing.assert_allclose(M, model.M, rtol=1e-12, atol=1e-12 * np.abs(model.M).max())
        np.testing.assert_allclose(K, model.K, rtol=1e-12, atol=1e-12 * np.abs(model.K).max())
    full = [servoed(deviation_model(arm, c.angles_deg), servoed_grid.servo) for c in servoed_grid.configurations]
    certificates = grid_certificates(servoed_grid, arm, {"q2": 0.0}, full, max_depth=2)
    assert certificates.certified.all()
    assert certificates.box is not None and certificates.box.certified_fraction == 1.0


def test_open_loop_view_applies_the_methods_rules_and_reports_the_unstable_pole(arm):
    """Held by τ* only, above horizontal the arm is unstable: structure_bt is refused (K indefinite), shifted_bt
    needs a shift beyond the largest unstable real pole; beyond it the grid runs and reports the pole."""
    from flexred.models.gravity_views import open_loop
    from flexred.reduction.control.design import JointServo
    from flexred.reduction.control.grid import closed_loop_grid

    sigma = open_loop(arm, theta_deg=[90.0, 0.0])[1].largest_real_part
    with pytest.raises(
        FlexredValueError,
        match=r"method 'structure_bt'\) on the open loop arm .* needs K positive semidefinite.*q1=90 deg",
    ):
        closed_loop_grid(arm, axis="q1", values="-90:90:3", method="structure_bt", order=4, shift=1.0)
    with pytest.raises(FlexredValueError, match=f"shifted_bt needs shift > {sigma:.6g}"):
        closed_loop_grid(arm, axis="q1", values="-90:90:3", method="shifted_bt", order=4, shift=0.5 * sigma)
    with pytest.raises(FlexredValueError, match="servoed arm .* keeps the rigid-body modes exact.*no null space"):
        closed_loop_grid(arm, axis="q1", values="-90:0:2", method="rigid_modal", order=4, servo=JointServo(*SERVO))
    grid = closed_loop_grid(arm, axis="q1", values="-90:90:3", method="shifted_bt", order=4, shift=1.1 * sigma)
    eq = grid.equilibrium
    assert eq.view == "open loop" and eq.unstable.tolist() == [False, False, True]
    assert eq.max_real_pole[2] == pytest.approx(sigma, rel=1e-12)
    assert grid.configurations[0].loop.stable  # hanging: the 4-state design (joint modes) holds the arm
    # standing, shifted_bt's order-4 model keeps the flexible pair and the fast unstable pole +σ but drops the
    # second one (about +3.4 1/s here): said per configuration, and no design on it stabilizes the full model there
    missed = eq.unstable_poles_missed.tolist()
    assert missed == [0, 0, 1] and grid.summary()["equilibrium"]["unstable_poles_missed_by_the_design_model"] == missed
    assert not grid.configurations[2].loop.stable
    assert len({len(c.spillover) for c in grid.configurations}) == 1  # the flexible mode, also where K < 0


def test_stiffness_proportional_damping_of_an_indefinite_k_is_refused_with_the_configuration(arm):
    from flexred.models.gravity_views import open_loop
    from flexred.reduction.control.grid import closed_loop_grid

    sigma = open_loop(arm, theta_deg=[90.0, 0.0])[1].largest_real_part
    damped = arm.with_damping({"rayleigh": (0.0, 2e-3)})
    with pytest.raises(FlexredValueError, match=r"at q1=90 deg, q2=0 deg .*\(Rayleigh beta K\) has the eigenvalue"):
        closed_loop_grid(damped, axis="q1", values="-90:90:3", method="shifted_bt", order=4, shift=1.1 * sigma)
    grid = closed_loop_grid(  # mass-proportional damping is positive there
        arm.with_damping({"rayleigh": (0.5, 0.0)}), axis="q1", values="-90:90:3", method="shifted_bt", order=4,
        shift=1.1 * sigma,
    )  # fmt: skip
    assert grid.equilibrium.unstable.tolist() == [False, False, True]


def test_slew_with_gravity_and_friction_settles_and_needs_the_feedforward(arm, servoed_grid):
    """On the nonlinear plant with joint viscous and Coulomb friction, from rest at the equilibrium at q1 = -60 deg
    to -20 deg: with the holding torque of the reference fed forward the arm settles; the controller alone
    (designed on the deviations, no integral action) leaves a large joint error."""
    from flexred.models.gravity_loop_examples import gravity_two_link_plant
    from flexred.models.gravity_views import static_equilibrium
    from flexred.reduction.control.slew import slew_at_target

    plant = gravity_two_link_plant(n_modes=1, friction=FRICTION)
    common = dict(design="dlqg", dt=0.02, horizon=10, u_max=2.0, shift=1.0, duration=3.0, ramp=1.5, angle_box={})
    fed = slew_at_target(servoed_grid, arm, plant, [-60.0, 0.0], [-20.0, 0.0], **common)
    alone = slew_at_target(servoed_grid, arm, plant, [-60.0, 0.0], [-20.0, 0.0], feedforward=False, **common)
    start = static_equilibrium(arm, theta_deg=[-60.0, 0.0])
    assert fed.coordinates["e1"][0] == pytest.approx(start.deflections["e1"], rel=1e-9)  # starts at rest there
    assert fed.about_equilibrium and fed.feedforward.startswith("holding torque")
    assert fed.stable and fed.final_joint_error_deg < 0.01
    assert fed.tail_tip_deflection < 0.05 * fed.max_tip_deflection
    hold = static_equilibrium(arm, theta_deg=[-20.0, 0.0]).holding_torques
    assert fed.torques["tau2"][-1] == pytest.approx(hold["tau2"], rel=0.05)  # the motors end up holding the arm
    assert not alone.stable and alone.final_joint_error_deg > 100 * fed.final_joint_error_deg
    assert alone.final_joint_error_deg > 1.0


def _write_arm(tmp_path):
    path = tmp_path / "arm_g.py"
    path.write_text(ARM_FILE)
    return path


def test_closedloop_command_on_a_gravity_arm_with_friction(tmp_path, arm):
    import xarray as xr

    path = _write_arm(tmp_path)
    out = tmp_path / "out" / "cl.json"
    argv = [
        "closedloop",
        "--model",
        f"{path}:arm",
        "--angle",
        "q1=-90:0:2",
        "--servo",
        f"{SERVO[0]:g},{SERVO[1]:g}",
        "--method",
        "structure_bt",
        "--order",
        "4",
        "--shift",
        "1",
        "--design",
        "dlqg",
        "--dt",
        "0.02",
        "--no-slew",
        "--json",
        str(out),
    ]  # fmt: skip  (the command's slew: tests/test_urdf_closedloop.py)
    assert main(argv) == 0
    summary = json.loads(out.read_text())
    assert summary["linearized_about"].startswith(
        "deviations from the static equilibrium under gravity g=(0, -9.80665, 0)"
    )
    np.testing.assert_allclose(
        summary["equilibrium"]["holding_torque"][1], _rigid_holding_torques_horizontal(), rtol=1e-12
    )
    assert summary["stable_fraction"] == 1.0
    assert summary["certificate"]["grid_certified_fraction"] == 1.0  # the ν-gap per configuration
    with xr.open_dataset(out.with_suffix(".nc")) as ds:
        assert "static equilibrium under gravity" in ds.attrs["linearized_about"]
        np.testing.assert_allclose(
            ds.holding_torque.sel(torque="tau2").values[1], _rigid_holding_torques_horizontal()[1]
        )
        assert ds.static_deflection.dims == ("configuration", "deflection")
        assert ds.unstable_poles_missed.values.tolist() == [0, 0]


@pytest.mark.parametrize(
    "extra, match",
    [
        (["--method", "structure_bt", "--angle", "q1=-90:90:3"], "needs K positive semidefinite"),
        (["--method", "rigid_modal", "--servo", "300,5", "--angle", "q1=-90:0:3"], "no null space"),
        (["--method", "shifted_bt", "--shift", "1", "--angle", "q1=-90:90:3"], "shifted_bt needs shift >"),
        (
            ["--design", "loopshape", "--method", "ncf_bt", "--angle", "q1=-90:90:3"],
            "closedloop (design 'loopshape', method 'ncf_bt') on the open loop arm",
        ),
    ],
)
def test_closedloop_command_refuses_a_method_that_does_not_apply_under_gravity(tmp_path, capsys, arm, extra, match):
    path = _write_arm(tmp_path)
    argv = ["closedloop", "--model", f"{path}:arm", "--order", "4", "--no-slew", "--json", str(tmp_path / "x.json")]
    assert main(argv + extra) == 2
    err = capsys.readouterr().err.strip()
    assert match in err and "\n" not in err and "Traceback" not in err
    assert not (tmp_path / "x.json").exists()


def test_a_slew_outside_the_grid_is_refused_before_any_work(tmp_path, capsys, arm):
    path = _write_arm(tmp_path)
    argv = ["closedloop", "--model", f"{path}:arm", "--plant", f"{path}:plant", "--angle", "q1=-90:0:3",
            "--servo", "300,5", "--method", "structure_bt", "--order", "4", "--slew=-60:30", "--json",
            str(tmp_path / "x.json")]  # fmt: skip
    assert main(argv) == 2
    assert "leaves -90..0 deg" in capsys.readouterr().err


def test_nonlinear_slew_of_a_gravity_plant_refuses_a_start_outside_the_box():
    from flexred.models.gravity_loop_examples import gravity_two_link_plant
    from flexred.reduction.control.design import Controller, LQGWeights
    from flexred.reduction.control.slew import nonlinear_slew

    plant = gravity_two_link_plant(n_modes=1)
    controller = Controller(np.zeros((0, 0)), np.zeros((0, 2)), np.zeros((2, 0)), np.zeros((2, 2)), 0.02,
                            ("q1", "q2"), ("tau1", "tau2"), "dlqg", LQGWeights(sensors=("q1", "q2")))  # fmt: skip
    with pytest.raises(FlexredValueError, match=r"start_deg q1=-120 deg is outside the model's angle box \[-90, 0\]"):
        nonlinear_slew(plant, controller, start_deg=[-120.0, 0.0], target_deg=[-30.0, 0.0], duration=0.1,
                       angle_box={"q1": (-90.0, 0.0)})  # fmt: skip
