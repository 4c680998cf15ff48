"""``--modal-damping ZETA`` / ``--rayleigh A,B`` of the built-in models in closedloop, sweep and lpv."""

import json

import numpy as np
import pytest

from flexred.reduction.cli import main


@pytest.mark.parametrize("command", ["closedloop", "sweep", "lpv"])
@pytest.mark.parametrize(
    "options, message",
    [
        (
            ["--modal-damping", "0.01", "--rayleigh", "0,1"],
            "--modal-damping '0.01' and --rayleigh '0,1' are both given",
        ),
        (["--modal-damping=-0.01"], "--modal-damping '-0.01' is negative"),
        (["--modal-damping", "nan"], "--modal-damping 'nan' is not finite"),
        (["--modal-damping", "x"], "--modal-damping 'x' is not a number"),
        (["--rayleigh", "0.1"], "--rayleigh must be A,B"),
        (["--rayleigh", "0,inf"], "--rayleigh B 'inf' is not finite"),
        (["--rayleigh=-1,0"], "--rayleigh A '-1' is negative"),
    ],
)
def test_bad_damping_options_exit_2_with_one_line_naming_the_option(tmp_path, capsys, command, options, message):
    where = {
        "closedloop": ["--json", str(tmp_path / "c.json"), "--no-slew", "--angle", "theta3=0:90:3"],
        "sweep": ["--out", str(tmp_path / "s.nc"), "--theta2", "30", "--theta3", "0:90:3"],
        "lpv": ["--out", str(tmp_path / "l"), "--order", "4", "--angle", "theta3=0:90:3"],
    }[command]
    assert main([command, "--model", "radial", *options, *where]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and message in err[0] and "Traceback" not in err[0]
    assert not any(tmp_path.iterdir())  # nothing written


def test_damping_options_are_refused_for_the_finite_element_arm(tmp_path, capsys):
    assert (
        main(
            [
                "lpv",
                "--model",
                "fe_arm",
                "--modal-damping",
                "0.01",
                "--angle",
                "theta2=0:90:3",
                "--order",
                "4",
                "--out",
                str(tmp_path / "l"),
            ]
        )
        == 2
    )
    assert "applies to the built-in models" in capsys.readouterr().err


def test_closedloop_grid_model_gets_the_modal_damping_ratio_at_every_configuration():
    from flexred.models.arm.spec import Damping
    from flexred.reduction.control.grid import grid_model

    for damping, check in ((Damping.modal(0.01), "modal"), (Damping.rayleigh(0.0, 0.002), "rayleigh")):
        source = grid_model("radial", None, damping)
        undamped = grid_model("radial", None)
        for theta3 in (0.0, 75.0):
            model, plain = source.at(np.array([0.0, 60.0, theta3])), undamped.at(np.array([0.0, 60.0, theta3]))
            assert not plain.is_damped
            if check == "modal":  # every flexible mode gets exactly the ratio, the rigid ones none
                np.testing.assert_allclose(model.modal_damping_ratios(), 0.01, rtol=1e-8)
            else:  # independent: D = beta K
                np.testing.assert_allclose(model.damping, 0.002 * plain.K, rtol=1e-12, atol=1e-15)


def test_sweep_records_the_modal_damping_and_reduces_the_damped_model(tmp_path):
    import xarray as xr

    from flexred.models.manipulator.arms import report_arm

    out = tmp_path / "s.nc"
    assert (
        main(
            [
                "sweep",
                "--model",
                "radial",
                "--modal-damping",
                "0.02",
                "--theta2",
                "30",
                "--theta3",
                "0:90:2",
                "--order",
                "6",
                "--no-step-error",
                "--no-plot",
                "--quiet",
                "--out",
                str(out),
            ]
        )
        == 0
    )
    with xr.open_dataset(out) as ds:
        assert ds.attrs["damping_kind"] == "modal"
        assert np.ravel(ds.attrs["damping_modal_ratios"]).tolist() == [0.02]
        assert (ds.status.values == 0).all()
    # the damped model the sweep reduced: the report's radial model at theta3 = 90 with ratio 0.02
    model = (
        report_arm("radial")
        .with_damping({"modal": 0.02})
        .second_order(theta_deg={"theta1": 0, "theta2": 30, "theta3": 90})
    )
    np.testing.assert_allclose(model.modal_damping_ratios(), 0.02, rtol=1e-8)
