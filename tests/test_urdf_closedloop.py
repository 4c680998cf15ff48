"""Issue 19 ("Done when": a closed loop) with issue 18's gravity: ``flexred closedloop --model robot.urdf
--flexible LINK=EI,MASS_PER_LENGTH,N_MODES --urdf-gravity GX,GY,GZ`` on a planar two-joint URDF written here,
link 2 flexible, the slew on the URDF's own nonlinear plant (foreshortening kept) with the holding torques fed
forward.

Independent reference: the holding torques of the horizontal arm by hand (rigid link 1, uniform beam link 2:
its transverse deflection moves its mass vertically only, so with ``--no-foreshortening`` they are exact).
"""

from __future__ import annotations

import json

import numpy as np
import pytest

pytest.importorskip("yourdfpy", reason="URDF tests need yourdfpy (pip install 'flexred[urdf]')")

from flexred.reduction.cli import main  # noqa: E402

G = 9.81
M1, C1, L1 = 2.0, 0.25, 0.5  # link 1: mass [kg], centre of mass [m], length [m]
RHO, L2 = 0.75, 0.8  # link 2 (flexible): mass per length [kg/m], length [m]
URDF = f"""<robot name="planar_g">
  <link name="base"/>
  <link name="link1"><inertial><origin xyz="{C1} 0 0"/><mass value="{M1}"/>
    <inertia ixx="0.001" iyy="0.04" izz="0.04" ixy="0" ixz="0" iyz="0"/></inertial></link>
  <link name="link2"/>
  <link name="tip"/>
  <joint name="j1" type="revolute"><parent link="base"/><child link="link1"/><axis xyz="0 0 1"/>
    <limit lower="-3" upper="3" effort="50" velocity="1"/></joint>
  <joint name="j2" type="revolute"><parent link="link1"/><child link="link2"/><origin xyz="{L1} 0 0"/>
    <axis xyz="0 0 1"/><limit lower="-3" upper="3" effort="50" velocity="1"/></joint>
  <joint name="tool" type="fixed"><parent link="link2"/><child link="tip"/><origin xyz="{L2} 0 0"/></joint>
</robot>"""


def _urdf(tmp_path):
    path = tmp_path / "planar_g.urdf"
    path.write_text(URDF)
    return path


@pytest.mark.slow  # ~15 s alone (sympy derivation of the URDF arm and its plant, certificates, the slew)
def test_closedloop_on_a_urdf_robot_under_gravity_with_its_slew(tmp_path):
    import xarray as xr

    out = tmp_path / "cl.json"
    argv = ["closedloop", "--model", str(_urdf(tmp_path)), "--flexible", f"link2=20,{RHO:g},1", "--no-foreshortening",
            "--urdf-gravity", f"0,{-G:g},0", "--angle", "j1=-90:0:2", "--sensors", "tip_x,tip_y", "--servo", "300,20",
            "--method", "structure_bt", "--order", "4", "--shift", "1", "--design", "dlqg", "--dt", "0.02",
            "--slew=-90:-45", "--slew-ramp", "1.5", "--slew-duration", "3", "--json", str(out)]  # fmt: skip
    assert main(argv) == 0
    summary = json.loads(out.read_text())
    eq = summary["equilibrium"]
    assert summary["linearized_about"].startswith(
        "deviations from the static equilibrium under gravity g=(0, -9.81, 0)"
    )
    assert eq["inputs"] == ["tau_j1", "tau_j2"] and eq["deflections"] == ["link2_e1"]
    m2 = RHO * L2
    horizontal = [G * (M1 * C1 + m2 * (L1 + L2 / 2)), G * m2 * L2 / 2]
    np.testing.assert_allclose(eq["holding_torque"][1], horizontal, rtol=1e-12)
    np.testing.assert_allclose(eq["holding_torque"][0], 0.0, atol=1e-12)  # hanging
    assert eq["static_deflection"][1][0] < 0  # sags down
    assert summary["stable_fraction"] == 1.0
    slew = summary["nonlinear_slew"]
    assert slew["settled"] and slew["feedforward"].startswith("holding torque") and slew["final_joint_error_deg"] < 0.01
    assert slew["tail_tip_deflection"] < 0.05 * slew["max_tip_deflection"]
    with xr.open_dataset(out.with_suffix(".nc")) as ds:
        np.testing.assert_allclose(ds.holding_torque.values[1], horizontal, rtol=1e-12)


@pytest.mark.parametrize(
    "extra, match",
    [
        (["--urdf-gravity", "0,-9.81"], "--urdf-gravity '0,-9.81' must be three numbers GX,GY,GZ"),
        (["--urdf-gravity", "0,x,0"], "must be three numbers"),
    ],
)
def test_bad_urdf_gravity_is_a_one_line_error(tmp_path, capsys, extra, match):
    argv = ["closedloop", "--model", str(_urdf(tmp_path)), "--angle", "j1=-90:0:2", "--no-slew", "--json",
            str(tmp_path / "x.json"), *extra]  # fmt: skip
    assert main(argv) == 2
    err = capsys.readouterr().err.strip()
    assert match in err and "\n" not in err


@pytest.mark.parametrize(
    "option", [["--urdf-gravity", "0,0,-9.81"], ["--flexible", "link1=1,1,1"], ["--no-foreshortening"]]
)
def test_urdf_options_need_a_urdf_model(tmp_path, capsys, option):
    """Every URDF option, the new ones too, is refused with a built-in model before any work (not ignored)."""
    argv = ["closedloop", "--model", "radial", "--angle", "theta3=0:90:2", "--no-slew", "--json",
            str(tmp_path / "x.json"), *option]  # fmt: skip
    assert main(argv) == 2
    assert "--urdf-gravity and --no-foreshortening apply to --model FILE.urdf only" in capsys.readouterr().err
    assert not (tmp_path / "x.json").exists()
