"""``flexred closedloop``: the JSON's numbers are reproduced from the NetCDF with plain numpy."""

import json

import numpy as np
import pytest
import scipy.linalg as sla

from flexred.reduction.cli import main


def _full_model(theta_deg):
    from flexred import codegen
    from flexred.models.manipulator.parameters import DEFAULT_NORMALIZED

    return codegen.load("radial").second_order(np.radians(theta_deg), DEFAULT_NORMALIZED)


@pytest.mark.parametrize("servo", [None, "1,3"])
def test_closedloop_json_is_reproduced_from_the_netcdf_with_plain_numpy(tmp_path, servo):
    import xarray as xr

    out = tmp_path / "cl.json"
    extra = [] if servo is None else ["--servo", servo, "--order", "6"]
    assert (
        main(
            [
                "closedloop",
                "--method",
                "shifted_bt",
                "--order",
                "7",
                "--design",
                "dlqg",
                "--dt",
                "0.05",
                "--angle",
                "theta3=30:90:3",
                "--no-slew",
                "--json",
                str(out),
            ]
            + extra
        )
        == 0
    )
    summary = json.loads(out.read_text())
    for key in ("stable_fraction", "max_spectral_radius", "cost_ratio_max", "nonlinear_slew", "controllers", "margin"):
        assert key in summary
    assert (tmp_path / "cl.png").stat().st_size > 0
    radii = []
    with xr.open_dataset(tmp_path / summary["controllers"]) as ds:
        dt = float(ds.attrs["dt"])
        kp, kd = float(ds.attrs["servo_kp"]), float(ds.attrs["servo_kd"])
        sensors = [str(s) for s in ds.sensor.values]
        for i in range(ds.sizes["configuration"]):
            model = _full_model([float(ds.theta1[i]), float(ds.theta2[i]), float(ds.theta3[i])])
            n, m = model.n, model.n_inputs
            # independent first-order form and ZOH sampling (not the package's)
            BBt = model.B @ model.B.T  # the joint servo u = v - kp B^T q - kd B^T q' (none: kp = kd = 0)
            A = np.block(
                [
                    [np.zeros((n, n)), np.eye(n)],
                    [-np.linalg.solve(model.M, model.K + kp * BBt), -np.linalg.solve(model.M, kd * BBt)],
                ]
            )
            B = np.vstack([np.zeros((n, m)), np.linalg.solve(model.M, model.B)])
            E = sla.expm(np.block([[A, B], [np.zeros((m, 2 * n + m))]]) * dt)
            Ad, Bd = E[: 2 * n, : 2 * n], E[: 2 * n, 2 * n :]
            rows = [list(model.outputs).index(s) for s in sensors]
            Cm = np.hstack([model.C, np.zeros_like(model.C)])[rows]
            Ak, Bk, Ck, Dk = (ds[f"controller_{x}"].values[i] for x in "ABCD")
            Acl = np.block([[Ad + Bd @ Dk @ Cm, Bd @ Ck], [Bk @ Cm, Ak]])
            radii.append(np.abs(np.linalg.eigvals(Acl)).max())
    assert max(radii) == pytest.approx(summary["max_spectral_radius"], rel=1e-9)
    assert summary["stable_fraction"] == pytest.approx(np.mean(np.array(radii) < 1))
    if servo is not None:  # the margin: designs on the 6-state model stay stable on the full model
        assert summary["stable_fraction"] == 1.0 and summary["cost_ratio_max"] < 1.1


def test_closedloop_never_overwrites_a_file_it_did_not_write(tmp_path, capsys):
    out = tmp_path / "cl.json"
    out.write_text('{"mine": 1}')
    assert main(["closedloop", "--angle", "theta3=60:60:1", "--no-slew", "--json", str(out)]) == 2
    assert "not written by flexred closedloop" in capsys.readouterr().err
    assert json.loads(out.read_text()) == {"mine": 1}
    (tmp_path / "b.png").write_bytes(b"not a png")
    assert (
        main(
            ["closedloop", "--angle", "theta3=60:60:1", "--no-slew", "--json", str(tmp_path / "b.json"), "--overwrite"]
        )
        == 2
    )
    assert (tmp_path / "b.png").read_bytes() == b"not a png"
