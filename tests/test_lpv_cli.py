"""``flexred lpv``: files written, report contents, refusal to overwrite foreign files, bad input."""

import json

import numpy as np

from flexred.reduction.cli import main
from flexred.reduction.parametric import ParametricROM


def test_lpv_writes_everything_and_refuses_foreign_files(tmp_path, capsys):
    out = tmp_path / "radial"
    argv = [
        "lpv",
        "--model",
        "radial",
        "--order",
        "6",
        "--angle",
        "theta3=0:180:7",
        "--out",
        str(out),
        "--n-validation",
        "6",
        "--quiet",
    ]
    assert main(argv) == 0
    for name in (
        "rom_matrices.casadi",
        "rom_dynamics.casadi",
        "rom_discrete.casadi",
        "manifest.json",
        "coefficients.nc",
        "coefficients.mat",
        "report.json",
        "errors.png",
    ):
        assert (out / name).stat().st_size > 0, name
    report = json.loads((out / "report.json").read_text())
    for key in ("order", "method", "max_validation_error", "max_local_error", "max_elementwise_error", "build_time_s"):
        assert key in report
    assert report["order"] == 6 and report["method"] == "global"
    assert report["error_estimate"]["applies"] is False  # dense route: no mode dropped
    assert report["discrete"]["max_rel_error_vs_expm_zoh"] < 1e-10
    rom = ParametricROM.load(out / "coefficients.nc")
    assert rom.order == 6 and rom.angle_names == ("theta3",)
    np.testing.assert_array_equal(ParametricROM.load(out / "coefficients.mat").M, rom.M)
    assert main(argv) == 0  # its own files may be rewritten
    (out / "report.json").write_text("{}")  # changed by someone else: no longer ours
    assert main(argv) == 2
    assert "refusing to overwrite" in capsys.readouterr().err


def test_lpv_bad_angles(tmp_path, capsys):
    base = ["lpv", "--model", "radial", "--order", "6", "--out", str(tmp_path / "x"), "--quiet"]
    assert main(base + ["--angle", "theta2=0:90:3"]) == 2
    assert "depends on the angles ['theta3'] only" in capsys.readouterr().err
    assert main(base + ["--angle", "theta3=90:0:3"]) == 2
    assert "empty or degenerate box" in capsys.readouterr().err
    assert main(base[:4] + ["2"] + base[5:] + ["--angle", "theta3=0:90:3"]) == 2
    assert "allowed are even orders from 4" in capsys.readouterr().err
