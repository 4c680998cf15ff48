"""``flexred lpv`` and ``build_parametric`` for a user's own arm (issue 15, items 2-lpv and 5).

The arm (tests/_flexible_link_arm.py): sympy energies, two links, link 2 flexible (two assumed
modes), SI units, a velocity sensor. Every check of the export is against an independent
computation: the arm's own numeric matrices (``arm.evaluate`` / ``arm.second_order``) projected
with numpy, ``Vᵀ M(θ) V`` etc., at an angle that is no grid point.
"""

from __future__ import annotations

import ast
import json
from pathlib import Path

import numpy as np
import pytest

from _flexible_link_arm import ARM_SOURCE, load_arm
from flexred.codegen.affine import affine_decomposition
from flexred.codegen.affine_arm import DampingFitError
from flexred.models.errors import FlexredTypeError, FlexredValueError
from flexred.reduction.cli import main
from flexred.reduction.parametric import AngleBox, build_parametric
from flexred.reduction.parametric.build import model_for_box
from flexred.reduction.parametric.export import export_casadi, load_export

MODAL, RAYLEIGH = {"modal": 0.01}, {"rayleigh": (0.4, 2e-4)}
THETA_DEG = 37.0  # not a grid point of q2 = 0:90:3
SHIFT, HORIZON = 5.0, 0.5


def _projected(arm, V, theta_deg):
    """First-order (A, B, C) of the Galerkin projection of ``arm.second_order`` with ``V`` (numpy)."""
    model = arm.second_order(theta_deg={"q1": 0.0, "q2": theta_deg})
    Mr, Kr, Dr = (V.T @ X @ V for X in (model.M, model.K, model.damping))
    r = V.shape[1]
    A = np.block([[np.zeros((r, r)), np.eye(r)], [-np.linalg.solve(Mr, Kr), -np.linalg.solve(Mr, Dr)]])
    B = np.vstack([np.zeros((r, model.B.shape[1])), np.linalg.solve(Mr, V.T @ model.B)])
    Cp, Cv = model.C @ V, model.C_velocity @ V
    C = np.block([[Cp, np.zeros_like(Cp)], [np.zeros_like(Cv), Cv]])
    return A, B, C, model


def _write_arm(tmp_path: Path, damping) -> Path:
    path = tmp_path / "my_arm.py"
    path.write_text(ARM_SOURCE + f"\narm = arm.with_damping({damping!r})\n", encoding="utf-8")
    return path


@pytest.fixture(scope="module")
def modal_arm():
    return load_arm(MODAL)


def test_cli_own_arm_modal_damping_velocity_sensor_end_to_end(modal_arm, tmp_path):
    arm = modal_arm
    out = tmp_path / "lpv"
    assert main(["lpv", "--model", f"{_write_arm(tmp_path, MODAL)}:arm", "--order", "6", "--angle", "q2=0:90:3",
                 "--angle", "q1=0", "--shift", str(SHIFT), "--horizon", str(HORIZON), "--n-validation", "4",
                 "--out", str(out), "--quiet"]) == 0  # fmt: skip
    manifest = json.loads((out / "manifest.json").read_text())
    report = json.loads((out / "report.json").read_text())

    # the modal-damping fit: its error measured over the box and reported, below the default threshold
    for where in (report["damping"], manifest["damping"]):
        assert where["kind"] == "modal" and where["exact"] is False and where["threshold"] == 0.05
        assert 0 < where["relative_error"] < 0.05 and where["n_check"] == 64
    fit_error = report["damping"]["relative_error"]

    # names and units: states, inputs, outputs (the velocity sensor named as such), V's rows
    signals = manifest["signals"]
    assert signals["time_unit"] == "s"
    assert [(s["name"], s["unit"]) for s in signals["inputs"]] == [("tau1", "N m"), ("tau2", "N m")]
    assert [(s["name"], s["unit"], s["kind"]) for s in signals["outputs"]] == [
        ("q1", "rad", "position"), ("q2", "rad", "position"), ("tip_defl", "m", "position"),
        ("q2_rate", "rad/s", "velocity")]  # fmt: skip
    assert [(s["name"], s["unit"]) for s in signals["projection"]["rows"]] == [
        ("q1", "rad"), ("q2", "rad"), ("e1", "m"), ("e2", "m")]  # fmt: skip
    V = np.array(signals["projection"]["V"])
    assert V.shape == (4, 3) and np.allclose(V.T @ V, np.eye(3), atol=1e-12)
    states = [(s["name"], s["unit"]) for s in signals["states"]]
    # the rigid columns of V are the joint angles, the flexible one combines e1, e2 (both m)
    assert states == [("rigid1", "rad"), ("rigid2", "rad"), ("xi1", "m"), ("drigid1/dt", "rad/s"),
                      ("drigid2/dt", "rad/s"), ("dxi1/dt", "m/s")]  # fmt: skip

    # the export at an angle between grid points equals the projection of the arm's own model
    f = load_export(out / "rom_matrices.casadi")
    A, B, C, D = (np.array(x) for x in f(np.radians(THETA_DEG)))
    A_ref, B_ref, C_ref, model = _projected(arm, V, THETA_DEG)
    r = V.shape[1]
    scale = np.abs(A_ref).max()
    assert np.abs(A[:, :r] - A_ref[:, :r]).max() <= 1e-11 * scale  # M_r⁻¹ K_r: exact
    np.testing.assert_allclose(B, B_ref, rtol=1e-11, atol=1e-13 * np.abs(B_ref).max())
    np.testing.assert_allclose(C, C_ref, rtol=1e-12, atol=1e-14)
    assert not D.any()
    # the damping block: the fitted D, projected, is within the fit's measured error of V^T D_modal V
    Mr = V.T @ model.M @ V
    Dr_export = -Mr @ A[r:, r:]
    Dr_modal = V.T @ model.damping @ V
    assert np.linalg.norm(Dr_export - Dr_modal, 2) <= fit_error * np.linalg.norm(
        model.damping, 2
    )  # (measured: 6e-4 of it)
    # the plant state onto the reduced one and back
    q, qdot = np.array([0.1, -0.2, 0.01, 0.002]), np.array([1.0, 0.5, -0.1, 0.03])
    x = np.array(load_export(out / "rom_projection.casadi")(q, qdot)).ravel()
    np.testing.assert_allclose(x, np.concatenate([V.T @ q, V.T @ qdot]), rtol=1e-14, atol=1e-15)
    q_back, _ = (np.array(v).ravel() for v in load_export(out / "rom_lift.casadi")(x))
    np.testing.assert_allclose(q_back, V @ (V.T @ q), rtol=1e-14, atol=1e-15)


def test_python_rayleigh_arm_exact_damping_and_coefficients_written(tmp_path):
    arm = load_arm(RAYLEIGH)
    box = AngleBox.from_degrees({"q2": (0.0, 90.0, 3)})
    built = build_parametric(arm, box, order=6, shift=SHIFT, horizon=HORIZON, n_check=4, n_validation=4,
                             step_errors=False)  # fmt: skip
    rom = built.rom
    assert built.report.summary()["damping"]["kind"] == "rayleigh" and built.report.summary()["damping"]["exact"]
    assert rom.full_coordinates == arm.coordinates and rom.outputs == arm.outputs
    theta = np.radians([[THETA_DEG]])
    A_ref, B_ref, C_ref, _ = _projected(arm, rom.projection, THETA_DEG)
    A, B, C, _ = (x[0] for x in rom.state_matrices(theta))
    np.testing.assert_allclose(A, A_ref, rtol=1e-10, atol=1e-11 * np.abs(A_ref).max())  # damping block included
    np.testing.assert_allclose(C, C_ref, rtol=1e-12, atol=1e-14)
    mats = rom.matrices(theta)
    alpha, beta = RAYLEIGH["rayleigh"]
    np.testing.assert_allclose(mats.D[0], alpha * mats.M[0] + beta * mats.K[0], rtol=1e-13, atol=1e-15)
    # export_casadi writes the coefficients docs/lpv.md lists, listed in the manifest, and they load back
    exp = export_casadi(rom, tmp_path / "export")
    manifest = json.loads(exp.manifest.read_text())
    assert {"coefficients.nc", "coefficients.mat", "rom_projection.casadi"} <= set(manifest["sha256"])
    from flexred.reduction.parametric import ParametricROM

    back = ParametricROM.load(tmp_path / "export" / "coefficients.nc")
    assert back.checksum() == rom.checksum() and back.full_coordinates == arm.coordinates
    assert back.signal_units()["outputs"] == ["rad", "rad", "m", "rad/s"]
    np.testing.assert_array_equal(back.C_velocity, rom.C_velocity)
    mat = ParametricROM.load(tmp_path / "export" / "coefficients.mat")
    np.testing.assert_array_equal(mat.state_matrices(theta)[2], rom.state_matrices(theta)[2])


def test_modal_damping_fit_refused_above_threshold(modal_arm, tmp_path, capsys):
    box = AngleBox.from_degrees({"q2": (0.0, 90.0, 3)})
    with pytest.raises(DampingFitError, match=r"relative error .* > damping_fit_tol = 1e-06") as info:
        model_for_box(modal_arm, box, damping_fit_tol=1e-6)
    assert "\n" not in str(info.value) and "flexible_link2" in str(info.value)
    accepted = model_for_box(modal_arm, box, damping_fit_tol=None)  # told otherwise: measured, reported, kept
    assert accepted.damping["threshold"] is None and accepted.damping["relative_error"] > 1e-6
    # from the CLI, with the arm saved (--model FILE.nc): exit 2, one line, nothing written
    saved = modal_arm.save(tmp_path / "arm.nc")
    out = tmp_path / "lpv"
    assert main(["lpv", "--model", str(saved), "--order", "6", "--angle", "q2=0:90:3", "--damping-fit-tol", "1e-6",
                 "--out", str(out), "--quiet"]) == 2  # fmt: skip
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1 and "damping_fit_tol" in err and "Traceback" not in err
    assert not (out / "manifest.json").exists()


def test_bad_input_is_one_short_line(modal_arm):
    box = AngleBox.from_degrees({"q1": (0.0, 90.0, 3)})
    with pytest.raises(FlexredValueError, match=r"arm 'flexible_link2' depends on the angles \['q2'\] only") as info:
        model_for_box(modal_arm, box)
    assert len(str(info.value)) < 200
    with pytest.raises(FlexredTypeError, match="model is a dict; allowed: a built-in name") as info:
        model_for_box({"M": 1}, box)
    assert len(str(info.value)) < 200
    with pytest.raises(FlexredValueError, match="model = 'radia'; allowed"):
        model_for_box("radia", box)
    with pytest.raises(FlexredTypeError, match="model is a list") as info:
        affine_decomposition([1, 2], ["q2"], None)
    assert len(str(info.value)) < 200
    # affine_decomposition takes the arm itself
    model = affine_decomposition(modal_arm, ["q2"], None, fixed={"q1": 0.0})
    assert model.angle_names == ("q2",) and model.outputs == modal_arm.outputs


def test_cli_arm_angle_names_checked(modal_arm, tmp_path, capsys):
    path = _write_arm(tmp_path, MODAL)
    assert main(["lpv", "--model", f"{path}:arm", "--order", "6", "--angle", "theta3=0:90:3",
                 "--out", str(tmp_path / "o"), "--quiet"]) == 2  # fmt: skip
    err = capsys.readouterr().err.strip()
    assert "--angle names ['theta3'] are not angles of the arm 'flexible_link2'; allowed: ['q1', 'q2']" in err


def test_rom_and_export_do_not_import_each_other():
    """The manifest helpers live in their own module: rom.py and manifest.py never import export.py."""
    import flexred.reduction.parametric as pkg

    root = Path(pkg.__file__).parent

    def imported(name):
        tree = ast.parse((root / f"{name}.py").read_text(encoding="utf-8"))
        out = set()
        for node in ast.walk(tree):
            if isinstance(node, ast.ImportFrom) and node.module:
                out.add(node.module)
            elif isinstance(node, ast.Import):
                out.update(a.name for a in node.names)
        return out

    assert "flexred.reduction.parametric.export" not in imported("rom")
    assert not {"flexred.reduction.parametric.export", "flexred.reduction.parametric.rom"} & imported("manifest")
