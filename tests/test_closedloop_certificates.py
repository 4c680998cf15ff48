"""``flexred closedloop``: loop shaping, certificates of every design, cost ratios against the optimal design."""

import json
from pathlib import Path

import numpy as np
import pytest

from flexred.models.arm.spec import Damping
from flexred.models.errors import FlexredValueError
from flexred.reduction.cli import main


def test_the_bilinear_image_has_the_discrete_frequency_response_on_the_axis():
    from flexred.reduction.control.certify_grid import bilinear_to_continuous

    rng = np.random.default_rng(3)
    A = 0.5 * rng.standard_normal((4, 4))
    B, C, D = rng.standard_normal((4, 2)), rng.standard_normal((3, 4)), rng.standard_normal((3, 2))
    Ac, Bc, Cc, Dc = bilinear_to_continuous(A, B, C, D)
    for w in (0.0, 0.3, 2.0, 40.0):
        z = (1 + 1j * w) / (1 - 1j * w)  # the point of the unit circle the axis point maps to
        Gd = C @ np.linalg.solve(z * np.eye(4) - A, B) + D
        Gc = Cc @ np.linalg.solve(1j * w * np.eye(4) - Ac, Bc) + Dc
        np.testing.assert_allclose(Gc, Gd, rtol=1e-10, atol=1e-12)
        T = 0.05  # Tustin at a sample time: the frequency w of the axis is the point z = (1 + jwT/2)/(1 - jwT/2)
        At, Bt, Ct, Dt = bilinear_to_continuous(A, B, C, D, T)
        z = (1 + 0.5j * w * T) / (1 - 0.5j * w * T)
        Gd = C @ np.linalg.solve(z * np.eye(4) - A, B) + D
        np.testing.assert_allclose(Ct @ np.linalg.solve(1j * w * np.eye(4) - At, Bt) + Dt, Gd, rtol=1e-10, atol=1e-12)
    with pytest.raises(FlexredValueError, match="z = -1"):
        bilinear_to_continuous(-np.eye(2), np.ones((2, 1)), np.ones((1, 2)), np.zeros((1, 1)))


def test_cost_ratios_are_taken_against_the_optimal_full_design_so_they_are_at_least_one():
    from flexred.reduction.control.design import JointServo, LQGWeights
    from flexred.reduction.control.grid import closed_loop_grid

    # with the margin alpha = 0.3 the same-alpha design on the full model is not the optimal one:
    # against it the reduced design's ratio dropped below 1 (issue 17); against the LQG without margin it cannot
    grid = closed_loop_grid(
        "radial", "theta3", [0.0], None, "shifted_bt", 6, 0.2, "lqg", LQGWeights(alpha=0.3), servo=JointServo(1.0, 3.0)
    )
    (config,) = grid.configurations
    assert config.loop.stable and config.cost_ratio >= 1.0 - 1e-9


@pytest.fixture(scope="module")
def loopshape_grid():
    from flexred.reduction.control.grid import closed_loop_grid

    return closed_loop_grid(
        "radial", "theta3", [89.0, 90.0], None, "ncf_bt", 6, 0.2, "loopshape", damping=Damping.modal(0.01)
    )


def test_the_loopshape_certificate_holds_on_the_full_shaped_plant(loopshape_grid):
    from flexred.reduction.control.grid import grid_model
    from flexred.reduction.control.loopshape_grid import design_loopshape, sensor_plant
    from flexred.reduction.algorithms.gap import stability_margin
    from flexred.reduction.loopshape import shaped_plant

    source = grid_model("radial", None, Damping.modal(0.01))
    for config in loopshape_grid.configurations:
        cert = config.certificate
        assert cert.certified and cert.stability_margin > cert.nu_gap
        assert config.gap_bound >= cert.nu_gap - 1e-9  # the a-priori NCF bound of the truncation holds
        full = source.at(config.angles_deg)
        shaped = design_loopshape(full, "ncf_bt", 6, loopshape_grid.weights, loopshape_grid.shaping)
        # independent of the theorem: the margin of K_inf on the FULL shaped plant, by its own H-infinity norm
        G_s = shaped_plant(
            sensor_plant(full.to_statespace(), loopshape_grid.weights.sensors), loopshape_grid.shaping.W1(full.inputs)
        )
        b_full = stability_margin(G_s, shaped.design.shaped_controller)
        assert b_full.internally_stable and b_full.value >= cert.guaranteed_margin * (1 - 1e-6)
        assert config.loop.stable and config.cost_ratio >= 1.0 - 1e-9


def test_grid_certificates_prove_the_box_of_the_loopshape_design(loopshape_grid):
    from flexred.reduction.control.certify_grid import grid_certificates
    from flexred.reduction.control.grid import grid_model

    source = grid_model("radial", None, loopshape_grid.damping)
    full = [source.at(c.angles_deg) for c in loopshape_grid.configurations]
    certs = grid_certificates(loopshape_grid, "radial", {"theta1": 0.0, "theta2": 60.0}, full, max_depth=1)
    summary = certs.summary()
    assert summary["certified_fraction"] == 1.0 and summary["grid_certified_fraction"] == 1.0
    assert "FROZEN" in summary["theorem"] and "shaped plant" in summary["theorem"]
    assert summary["min_stability_margin"] > summary["max_nu_gap"]


def test_a_controller_that_does_not_stabilize_the_reduced_model_is_reported_with_b_0_and_why():
    import control

    from flexred.reduction.control.certify_grid import GridCertificates
    from flexred.reduction.robust_certificate import certify_configuration

    G = control.ss([[0.0, 1.0], [0.0, 0.0]], [[0.0], [1.0]], [[1.0, 0.0]], 0.0)  # 1/s^2
    bad = certify_configuration(G, G, control.ss([], [], [], [[1.0]]))  # u = +y: destabilizing
    good = certify_configuration(G, G, control.ss([[-10.0]], [[1.0]], [[180.0]], [[-20.0]]))  # lead 20 (s+1)/(s+10)
    certs = GridCertificates(
        np.array([bad.stability_margin, good.stability_margin]),
        np.array([bad.nu_gap, good.nu_gap]),
        np.zeros(2),
        np.array([bad.certified, good.certified]),
        None,
        "none",
        "test",
        (bad.reason, good.reason),
    )
    summary = certs.summary()
    assert bad.stability_margin == 0.0 and not bad.certified
    assert summary["grid_certified_fraction"] == 0.5 and summary["min_stability_margin"] == 0.0
    assert any("does not stabilize the reduced model" in r for r in summary["uncertified_reasons"])


@pytest.mark.parametrize(
    "options, message",
    [
        (
            ["--shaping-gain", "0"],
            "--shaping-gain '0' is not allowed; a weight gain (a zero or negative weight makes the loop-shaping problem ill-posed)",
        ),
        (["--shaping-gain", "taubar2=0.3,tau9=1"], "must be NAME=G with NAME one of"),
        (["--gamma-factor", "1"], "--gamma-factor 1.0 must be > 1"),
        (["--roll-off", "nan"], "--roll-off"),
        (["--method", "shifted_bt"], "reduces the shaped plant by ncf_bt"),
    ],
)
def test_ill_posed_loop_shaping_options_exit_2(tmp_path, capsys, options, message):
    args = [
        "closedloop",
        "--design",
        "loopshape",
        "--method",
        "ncf_bt",
        "--order",
        "6",
        "--angle",
        "theta3=0:90:3",
        "--no-slew",
        "--json",
        str(tmp_path / "c.json"),
    ]
    assert main(args + options) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and message in err[0]
    assert not any(tmp_path.iterdir())


def test_shaping_weights_refuse_ill_posed_values():
    from flexred.reduction.control.loopshape_grid import ShapingWeights

    with pytest.raises(FlexredValueError, match="gain must be a finite number > 0"):
        ShapingWeights(gain=0.0)
    with pytest.raises(FlexredValueError, match="ill-posed"):
        ShapingWeights(gains={"taubar2": 0.0})
    with pytest.raises(FlexredValueError, match="not torques of the model"):
        ShapingWeights(gains={"tau9": 1.0}).W1(("taubar2", "taubar3"))


@pytest.mark.slow
def test_the_target_command_certifies_its_box_without_a_servo_and_records_everything(tmp_path):
    import xarray as xr

    out = tmp_path / "ls.json"
    assert (
        main(
            [
                "closedloop",
                "--model",
                "radial",
                "--modal-damping",
                "0.01",
                "--method",
                "ncf_bt",
                "--order",
                "6",
                "--design",
                "loopshape",
                "--angle",
                "theta3=80:100:5",
                "--slew",
                "80:100",
                "--json",
                str(out),
            ]
        )
        == 0
    )
    summary = json.loads(out.read_text())
    assert summary["servo"] is None and summary["certified_without_servo"] is True
    assert summary["certified_fraction"] == 1.0 and "FROZEN" in summary["certificate"]["theorem"]
    assert summary["min_stability_margin"] > summary["max_nu_gap"] > 0
    assert summary["damping"]["kind"] == "modal" and summary["damping"]["ratios"] == [0.01]
    assert summary["stable_fraction"] == 1.0 and summary["cost_ratio_max"] >= 1.0
    assert summary["nonlinear_slew"]["stable"] is True
    with xr.open_dataset(tmp_path / summary["controllers"]) as ds:
        b, gap = ds["stability_margin"].values, ds["nu_gap"].values
        assert b.shape == gap.shape == (5,) and (b > gap).all() and (ds["nu_gap_certified"].values == 1).all()
        assert (ds["ncf_gap_bound"].values >= gap - 1e-9).all()
        assert json.loads(ds.attrs["damping_json"])["kind"] == "modal"


@pytest.mark.slow
def test_the_target_command_on_an_arm_from_energies_certifies_its_whole_box(tmp_path):
    """Issue 17's target on a user's arm (two links, link 2 flexible, 1 % modal damping, SI units): loop
    shaping on the ncf_bt model of 4 plant states certifies every frozen q2 in [0, 180] deg without a servo
    (37 grid points: with 19 the cells are too wide and 42 % is certified, with 7, 17 %)."""
    import sys

    sys.path.insert(0, str(Path(__file__).parent))
    from _flexible_link_arm import ARM_SOURCE

    arm_file = tmp_path / "arm.py"
    arm_file.write_text(ARM_SOURCE + '\narm = arm.with_damping({"modal": 0.01})\n', encoding="utf-8")
    out = tmp_path / "arm-ls.json"
    assert (
        main(
            [
                "closedloop",
                "--model",
                f"{arm_file}:arm",
                "--design",
                "loopshape",
                "--order",
                "4",
                "--angle",
                "q2=0:180:37",
                "--no-slew",
                "--json",
                str(out),
            ]
        )
        == 0
    )
    summary = json.loads(out.read_text())
    assert summary["method"] == "ncf_bt" and summary["servo"] is None  # loop shaping's default method
    assert summary["certified_fraction"] == 1.0 and summary["certified_without_servo"] is True
    assert summary["min_stability_margin"] > summary["max_nu_gap"] > 0
    assert summary["cost_ratio_max"] >= 1.0 and "loop shaping" in summary["margin"]
