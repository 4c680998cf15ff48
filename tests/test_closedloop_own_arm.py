"""Issue 15, item 2: ``closed_loop_grid``, ``flexred closedloop`` and the nonlinear slew for a user's own arm.

The arm is the elastic-joint planar two-link arm of :mod:`flexred.models.arm.examples` written with
sympy energies in a user's file (SI units: N m in; rad, m and m/s out; s), with 1 % modal damping,
joint encoders ``q1``, ``q2``, a tip sensor ``tip_y`` and a velocity sensor ``tip_vy``; its
nonlinear plant from the same energies with the same damping. Everything is addressed by the arm's
own names (``q2``, ``tau2``, ``tip_y``); the servo closes joint ``q2`` only (kp = 5, kd = 1).

Independent routes: the closed-loop cost with the servo's torque and rate noise from a closed loop
assembled here with numpy; the plant's damped linearization from casadi's Jacobian of its ODE against
the linear model's poles; the plant's damping along a motion against numpy's modal damping of M(a), K(a).
"""

from __future__ import annotations

import json

import numpy as np
import pytest
import scipy.linalg as sla

from flexred.reduction.cli import main

ARM_SOURCE = """
from flexred import ArmModel
from flexred.models.arm.examples import ELASTIC_TWO_LINK_DEFAULTS, elastic_two_link_energies
from flexred.models.nonlinear import nonlinear_plant_from_arm_energies

T, U, qs, qds, P, tip = elastic_two_link_energies()
q1, q2, d1, d2 = qs
DAMPING = {"modal": 0.01}
COMMON = dict(coordinates=qs, velocities=qds, angles=[q1, q2], inputs={"tau1": {q1: 1, d1: 1}, "tau2": {q2: 1, d2: 1}},
              parameters={P[n]: v for n, v in ELASTIC_TWO_LINK_DEFAULTS.items()})
arm = ArmModel.from_energies(
    T, U, outputs={"q1": q1, "q2": q2, "tip_y": tip[1]}, velocity_outputs={"tip_vy": tip[1]}, damping=DAMPING,
    units={"time": "s", "inputs": "N m", "outputs": {"q1": "rad", "q2": "rad", "tip_y": "m", "tip_vy": "m/s"}},
    name="cl_own_arm", **COMMON)


def plant():
    return nonlinear_plant_from_arm_energies(T, U, damping=DAMPING, **COMMON)


def frozen_plant():
    return nonlinear_plant_from_arm_energies(T, U, damping=DAMPING, freeze_damping_at=[0.0, 0.0], **COMMON)


def rayleigh_plant():
    return nonlinear_plant_from_arm_energies(T, U, damping={"rayleigh": (0.5, 1e-3)}, **COMMON)
"""

KP, KD = 5.0, 1.0
WEIGHTS = dict(output_weights={"q1": 1.0, "q2": 1.0, "tip_y": 10.0})


@pytest.fixture(scope="module")
def own(tmp_path_factory):
    """``(path of the user's file, its arm)``; the file is run once (the CLI reuses the run of the same content)."""
    from flexred.reduction.cli.arm_option import load_arm_reference

    path = tmp_path_factory.mktemp("own_arm") / "my_arm.py"
    path.write_text(ARM_SOURCE, encoding="utf-8")
    return path, load_arm_reference(f"{path}:arm")


def _plant(path, name="plant"):
    from flexred.models.nonlinear import NonlinearPlant
    from flexred.reduction.cli.arm_option import load_python_object

    return load_python_object(f"{path}:{name}", "--plant", NonlinearPlant, "NonlinearPlant")


def _independent_cost(arm, theta_deg, controller, weights, rate_noise):
    """The LQG criterion of ``controller`` closed around the arm with the joint servo on q2 (tau2), the
    applied torque u = v - kp b^T q - kd b^T (q' + n) in the cost: every matrix assembled here."""
    model = arm.second_order(theta_deg=theta_deg)
    M, K, D, B = model.M, model.K, model.damping, model.B
    n = M.shape[0]
    b = B[:, [1]]  # tau2 does work on q2 + d2
    Ms = np.linalg.inv(M)
    A = np.block([[np.zeros((n, n)), np.eye(n)], [-Ms @ (K + KP * b @ b.T), -Ms @ (D + KD * b @ b.T)]])
    Bp = np.vstack([np.zeros((n, 2)), Ms @ B])
    G = np.vstack([np.zeros((n, 1)), Ms @ b * -KD])  # rate noise enters the state
    C = np.block([[model.C, np.zeros_like(model.C)], [np.zeros_like(model.C_velocity), model.C_velocity]])
    outputs = list(model.outputs)
    Cm = C[[outputs.index(s) for s in controller.inputs]]
    Ak, Bk, Ck = controller.A, controller.B, controller.C
    assert not np.any(controller.D) and list(controller.outputs) == ["tau1", "tau2"]
    Tx = np.zeros((2, 2 * n))
    Tx[1] = -np.hstack([KP * b.ravel(), KD * b.ravel()])
    k = Ak.shape[0]
    Acl = np.block([[A, Bp @ Ck], [Bk @ Cm, Ak]])
    sw, sv, sn = np.sqrt(weights.process_noise), np.sqrt(weights.measurement_noise), np.sqrt(rate_noise)
    Bcl = np.block([[sw * Bp, np.zeros((2 * n, Cm.shape[0])), sn * G], [np.zeros((k, 2)), sv * Bk, np.zeros((k, 1))]])
    wy = np.array([weights.output_weights.get(o, 0.0) for o in outputs])
    r = np.sqrt(weights.input_weight)
    Ccl = np.block([[np.sqrt(wy)[:, None] * C, np.zeros((len(outputs), k))], [r * Tx, r * Ck]])
    P = sla.solve_continuous_lyapunov(Acl, -Bcl @ Bcl.T)
    # the rightmost pole, and how far rounding may move it: cond(λ) ‖δA‖ with ‖δA‖ <= 1e-13 ‖A‖
    w, vl, vr = sla.eig(Acl, left=True, right=True)
    i = int(np.argmax(w.real))
    cond = np.linalg.norm(vl[:, i]) * np.linalg.norm(vr[:, i]) / abs(vl[:, i].conj() @ vr[:, i])
    return float(np.trace(Ccl @ P @ Ccl.T)), float(w[i].real), cond * 1e-13 * np.linalg.norm(Acl, 2)


def test_closed_loop_grid_takes_the_arm_in_its_own_names_and_says_which_orders_are_safe(own):
    """The grid over the arm's own angle ``q2`` with the servo on its own joint ``q2`` and a velocity sensor
    among the measured outputs: the loop's cost (servo torque and rate noise counted) is the one of a closed
    loop assembled here; ``order_stability`` is the stability at every configuration of each order's design
    (with the velocity sensor both 4 and 5 are stable; without it 4 is not: the CLI test); the bare output
    names match (units are metadata)."""
    from flexred.reduction.control.design import JointServo, LQGWeights
    from flexred.reduction.control.grid import closed_loop_grid

    _, arm = own
    weights = LQGWeights(sensors=("q1", "q2", "tip_vy"), **WEIGHTS)
    servo = JointServo(KP, KD, joints=("q2",))
    result = closed_loop_grid(
        arm,
        axis="q2",
        values="0:90:2",
        fixed={"q1": 10.0},
        method="shifted_bt",
        order=5,
        shift=1.0,
        weights=weights,
        servo=servo,
        orders=(4,),
    )
    assert result.model == "cl_own_arm" and result.angle_names == ("q1", "q2") and result.axis == "q2"
    np.testing.assert_array_equal(result.angles_deg, [[10.0, 0.0], [10.0, 90.0]])
    for cfg in result.configurations:
        cost, max_real, tol = _independent_cost(arm, cfg.angles_deg, cfg.controller, weights, weights.measurement_noise)
        assert abs(cfg.loop.max_real_part - max_real) <= tol
        assert cfg.loop.stable and cfg.loop.cost == pytest.approx(cost, rel=1e-8)
        assert cfg.cost_ratio >= 1.0 - 1e-9  # the full design is the optimal one for this cost
    assert result.order_stability == {4: True, 5: True} and result.stable_orders == (4, 5)
    summary = result.summary()
    assert summary["stable_orders"] == [4, 5] and summary["servo"] == {
        "kp": KP,
        "kd": KD,
        "joints": ["q2"],
        "rate_noise": 0.01,
    }


def test_closedloop_cli_with_the_arm_its_servo_and_a_nonlinear_slew(own, tmp_path):
    """``flexred closedloop --model FILE.py:arm --plant FILE.py:plant --angle q2=...`` with the servo on q2:
    the JSON's numbers are those of ``closed_loop_grid`` on the same arm, the orders safe for it are named
    (measured with the joint encoders alone: 4 unstable at q2 = 0, 5 stable), the NetCDF is over the arm's
    angles, and the slew ran on the nonlinear plant in the arm's names (from q2 = 0 to 90 deg)."""
    import xarray as xr

    from flexred.reduction.control.design import JointServo, LQGWeights
    from flexred.reduction.control.grid import closed_loop_grid

    path, arm = own
    out = tmp_path / "cl.json"
    assert (
        main(
            [
                "closedloop",
                "--model",
                f"{path}:arm",
                "--plant",
                f"{path}:plant",
                "--angle",
                "q2=0:90:2",
                "--method",
                "shifted_bt",
                "--order",
                "5",
                "--orders",
                "4",
                "--shift",
                "1",
                "--servo",
                f"{KP:g},{KD:g}",
                "--servo-joints",
                "q2",
                "--sensors",
                "q1,q2",
                "--output-weights",
                "q1=1,q2=1,tip_y=10",
                "--slew",
                "0:90",
                "--slew-ramp",
                "0.5",
                "--slew-duration",
                "1",
                "--json",
                str(out),
            ]
        )
        == 0
    )
    summary = json.loads(out.read_text())
    grid = closed_loop_grid(
        arm,
        "q2",
        "0:90:2",
        None,
        "shifted_bt",
        5,
        1.0,
        weights=LQGWeights(sensors=("q1", "q2"), **WEIGHTS),
        servo=JointServo(KP, KD, joints=("q2",)),
        orders=(4,),
    )
    expected = grid.summary()
    for key in (
        "stable_fraction",
        "max_real_part",
        "cost_ratio_max",
        "stable_orders",
        "orders_checked",
        "servo",
        "axis",
        "model",
    ):
        assert summary[key] == expected[key], key
    assert summary["stable_orders"] == [5] and summary["orders_checked"] == [4, 5]
    with xr.open_dataset(tmp_path / summary["controllers"]) as ds:
        assert ds.attrs["angles"] == "q1,q2" and ds.attrs["servo_joints"] == "q2"
        np.testing.assert_array_equal(ds.q2.values, [0.0, 90.0])
        assert list(ds.sensor.values) == ["q1", "q2"] and list(ds.torque.values) == ["tau1", "tau2"]
    slew = summary["nonlinear_slew"]
    assert slew["start_deg"] == [0.0, 0.0] and slew["target_deg"] == [0.0, 90.0]
    assert "d2" in slew["tip_deflection"] and 0 < slew["max_tip_deflection"] < 0.1 and slew["max_abs_torque"] > 0
    assert (tmp_path / summary["figure"]).stat().st_size > 0


@pytest.mark.parametrize(
    "argv, names",
    [
        (["--angle", "theta3=0:90:2"], ["--angle", "theta3", "q1, q2"]),
        (["--angle", "q2=0:90:2", "--sensors", "q1,tip_z"], ["--sensors", "tip_z", "q1, q2, tip_y, tip_vy"]),
        (
            ["--angle", "q2=0:90:2", "--servo", "5,1", "--servo-joints", "q7"],
            ["--servo-joints", "q7", "q1, q2, d1, d2"],
        ),
        (["--angle", "q2=0:90:2", "--fixed", "q9=3"], ["--fixed", "q9", "q1, q2"]),
        (["--angle", "q2=0:90:2"], ["--plant", "--no-slew"]),
    ],
    ids=["angle", "sensor", "servo_joint", "fixed", "no_plant"],
)
def test_bad_names_for_the_arm_are_one_line_errors(own, tmp_path, capsys, argv, names):
    """Exit status 2, one line naming the option, the value and the allowed names; nothing written."""
    path, _ = own
    out = tmp_path / "bad.json"
    assert main(["closedloop", "--model", f"{path}:arm", *argv, "--json", str(out)]) == 2
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1 and "Traceback" not in err, err
    for name in names:
        assert name in err, (name, err)
    assert not out.exists()


def test_bad_names_in_python_name_the_argument_value_and_allowed_names(own):
    from flexred.models.errors import FlexredValueError
    from flexred.reduction.control.design import JointServo, LQGWeights
    from flexred.reduction.control.grid import closed_loop_grid

    _, arm = own
    with pytest.raises(FlexredValueError, match=r"axis='theta3' is not an angle of cl_own_arm; allowed: q1, q2"):
        closed_loop_grid(arm, axis="theta3", values="0:90:2")
    with pytest.raises(FlexredValueError, match=r"servo joints=\('q7',\).*allowed: q1, q2, d1, d2"):
        closed_loop_grid(
            arm,
            axis="q2",
            values="0:0:1",
            weights=LQGWeights(sensors=("q1",), **WEIGHTS),
            servo=JointServo(KP, KD, joints=("q7",)),
        )
    with pytest.raises(
        FlexredValueError, match=r"fixed=\{'q5': 1\}: 'q5' is not an angle of cl_own_arm; allowed: q1, q2"
    ):
        closed_loop_grid(arm, axis="q2", values="0:0:1", fixed={"q5": 1})


def _rest_poles(plant, theta_rad):
    """Eigenvalues of casadi's Jacobian of the plant's ODE at rest (u = 0), and the Jacobian's norm."""
    import casadi

    x = casadi.SX.sym("x", 2 * plant.n)
    u = casadi.SX.sym("u", len(plant.inputs))
    jac = casadi.Function("J", [x, u], [casadi.jacobian(plant.ode_function(x, u, plant.parameters), x)])
    A = np.array(jac(plant.rest_state(theta_rad), np.zeros(len(plant.inputs))))
    return A


@pytest.mark.parametrize("which", ["modal", "rayleigh"])
def test_plant_linearization_at_rest_has_the_linear_models_damped_poles(own, which):
    """At three configurations the damped poles of the plant's linearization (casadi's Jacobian of the ODE,
    the damping force included) equal the linear model's. Tolerance from conditioning: a simple pole moves
    by at most cond(λ) ‖δA‖, ‖δA‖ ≤ 1e-12 ‖A‖ (two roundings of the same matrices, measured 7e-15), and
    the double pole at 0 of each rigid mode (a Jordan block) by sqrt(‖δA‖ ‖A‖). Kills an undamped plant (ζ ω
    ~ 0.5 1/s off) and damping frozen elsewhere."""
    path, arm = own
    plant = _plant(path, "plant" if which == "modal" else "rayleigh_plant")
    linear = arm if which == "modal" else arm.with_damping({"rayleigh": (0.5, 1e-3)})
    assert plant.coordinates == arm.coordinates
    for theta in ([0.0, 0.0], [0.3, 1.0], [-1.0, 2.5]):
        A_lin = np.asarray(linear.second_order(theta_rad=theta).to_statespace().A)
        A = _rest_poles(plant, theta)
        norm = np.linalg.norm(A_lin, 2)
        assert np.abs(A - A_lin).max() <= 1e-12 * norm
        w, vl, vr = sla.eig(A_lin, left=True, right=True)
        poles = np.linalg.eigvals(A)
        for i, lam in enumerate(w):
            nearest = poles[np.argmin(np.abs(poles - lam))]
            if abs(lam) < 1e-6 * norm:  # a rigid mode's double pole at 0
                assert abs(nearest) <= 10 * np.sqrt(1e-12 * norm * norm)
            else:
                cond = np.linalg.norm(vl[:, i]) * np.linalg.norm(vr[:, i]) / abs(vl[:, i].conj() @ vr[:, i])
                assert abs(nearest - lam) <= cond * 1e-12 * norm, (theta, lam, nearest)
        damped = w[np.abs(w) > 1e-6 * norm]
        assert damped.real.max() < -1e-3  # the flexible modes are damped


def test_modal_damping_follows_the_configuration_and_differs_from_frozen(own):
    """Along a slew the plant's damping matrix is numpy's modal damping of M(a), K(a) at the current
    (deflected) state, and a slew with it differs from one with the damping frozen at the start."""
    from flexred.models.second_order import modal_damping
    from flexred.reduction.control.design import JointServo, LQGWeights, design_lqg, servo_directions, servoed
    from flexred.reduction.control.slew import nonlinear_slew

    path, arm = own
    plant, frozen = _plant(path), _plant(path, "frozen_plant")
    servo = JointServo(KP, KD, joints=("q2",))
    target = {"q1": 0.0, "q2": 60.0}
    linear = arm.second_order(theta_deg=target)
    controller = design_lqg(servoed(linear, servo).to_statespace(), LQGWeights(sensors=("q1", "q2"), **WEIGHTS))
    runs = {}
    for label, p in (("recomputed", plant), ("frozen", frozen)):
        runs[label] = nonlinear_slew(
            p,
            controller,
            start_deg={"q1": 0.0, "q2": 0.0},
            target_deg=target,
            duration=1.0,
            ramp=0.5,
            servo=servo,
            dt=0.05,
            angle_box={},
            servo_directions=servo_directions(linear, servo),
        )
    # the damping at a state of the slew (deflections nonzero) is the modal damping of that configuration
    k = len(runs["recomputed"].time) // 2
    a = np.array([runs["recomputed"].coordinates[c][k] for c in plant.coordinates])
    assert np.abs(a[2:]).max() > 1e-6  # deflected
    M = np.array(plant.mass_matrix_function(a, plant.parameters))
    K = np.array(plant.stiffness_function(a, plant.parameters))
    D = np.array(plant.damping_function(a, plant.parameters))
    np.testing.assert_allclose(D, modal_damping(M, K, 0.01), rtol=0, atol=1e-10 * np.abs(D).max())
    D0 = np.array(frozen.damping_function(a, frozen.parameters))
    assert np.abs(D0 - D).max() > 1e-3 * np.abs(D).max()  # M(q2) changed between 0 and q2(t)
    difference = max(
        np.abs(runs["recomputed"].coordinates[c] - runs["frozen"].coordinates[c]).max() for c in ("d1", "d2")
    )
    scale = max(np.abs(runs["recomputed"].coordinates[c]).max() for c in ("d1", "d2"))
    assert difference > 1e-4 * scale  # far above the integration tolerance (rtol 1e-8)


def test_nonlinear_slew_names_a_bad_servo_mapping_instead_of_a_bare_value_error(own):
    """Issue 15: with an input_map, a plant without theta<j> coordinates gave ``ValueError: 'theta1' is not
    in list``; now a FlexredValueError names the input, the missing joint and the way out."""
    from flexred.models.errors import FlexredValueError
    from flexred.reduction.control.design import JointServo, LQGWeights, design_lqg, servoed
    from flexred.reduction.control.slew import nonlinear_slew

    path, arm = own
    servo = JointServo(KP, KD)
    controller = design_lqg(
        servoed(arm.second_order(theta_deg=[0, 30]), servo).to_statespace(), LQGWeights(sensors=("q1", "q2"), **WEIGHTS)
    )
    with pytest.raises(
        FlexredValueError, match=r"plant input 'tau1' has no joint coordinate 'theta1'.*servo_directions"
    ):
        nonlinear_slew(
            _plant(path),
            controller,
            start_deg=[0, 0],
            target_deg=[0, 30],
            duration=0.1,
            servo=servo,
            dt=0.05,
            input_map={"tau1": "tau1", "tau2": "tau2"},
            angle_box={},
        )
    with pytest.raises(FlexredValueError, match=r"start_deg=.* must be 2 angles \[deg\] \(q1, q2\)"):
        nonlinear_slew(_plant(path), controller, start_deg=[0, 0, 0], target_deg=[0, 30], duration=0.1, dt=0.05)


def test_an_arms_slew_runs_without_a_servo(own):
    """Without a servo the slew needs each torque's joint from the arm's ``B`` (there are no manipulator
    names tau<j> -> theta<j> to fall back on; before, this was refused with 'no joint coordinate theta1')."""
    from flexred.reduction.control.design import LQGWeights
    from flexred.reduction.control.grid import closed_loop_grid
    from flexred.reduction.control.slew import slew_at_target

    path, arm = own
    weights = LQGWeights(sensors=("q1", "q2"), **WEIGHTS)
    grid = closed_loop_grid(arm, "q2", [30.0], {"q1": 0.0}, "shifted_bt", 6, 1.0, "lqg", weights)
    result = slew_at_target(
        grid,
        arm,
        _plant(path),
        [0.0, 20.0],
        [0.0, 30.0],
        design="lqg",
        dt=0.05,
        horizon=30,
        u_max=2.0,
        shift=1.0,
        duration=0.5,
        ramp=0.25,
        angle_box={"q1": (0, 0), "q2": (20, 30)},
    )
    assert set(result.torques) == {"tau1", "tau2"} and result.time[-1] == pytest.approx(0.5)
    assert np.isfinite(result.final_joint_error_deg)
