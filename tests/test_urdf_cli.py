"""A URDF arm with one flexible link from the command line (``--model robot.py:arm``, the file calls
``ArmModel.from_urdf``): the sweep's numbers equal the method run in Python on the same arm."""

from __future__ import annotations

import numpy as np
import pytest

pytest.importorskip("yourdfpy", reason="URDF tests need yourdfpy (pip install 'flexred[urdf]')")

from flexred.reduction.cli import main  # noqa: E402
from flexred.reduction.reductors.methods import get_method  # noqa: E402
from flexred.reduction.algorithms.metrics import step_error  # noqa: E402
from flexred.reduction.sweep.store import open_sweep  # noqa: E402

ROBOT = '''
from flexred import ArmModel

URDF = """<robot name="planar_flex">
  <link name="base"/>
  <link name="link1"/>
  <link name="link2"><inertial><origin xyz="0.3 0 0"/><mass value="1.0"/>
    <inertia ixx="0.001" iyy="0.05" izz="0.05" ixy="0" ixz="0" iyz="0"/></inertial></link>
  <link name="tip"/>
  <joint name="j1" type="revolute"><parent link="base"/><child link="link1"/><axis xyz="0 0 1"/>
    <limit lower="-3" upper="3" effort="10" velocity="1"/></joint>
  <joint name="j2" type="revolute"><parent link="link1"/><child link="link2"/><origin xyz="1.0 0 0"/>
    <axis xyz="0 0 1"/><limit lower="-3" upper="3" effort="10" velocity="1"/></joint>
  <joint name="tool" type="fixed"><parent link="link2"/><child link="tip"/><origin xyz="0.6 0 0"/></joint>
</robot>"""

arm = ArmModel.from_urdf(URDF, flexible={"link1": {"EI": 400.0, "mass_per_length": 1.5, "n_modes": 2}},
                         outputs=("tip_x", "tip_y"), damping={"modal": 0.02})
'''

SHIFT, ORDER, HORIZON = 2.0, 4, 0.5


@pytest.mark.slow  # ~5 s alone (python-control, sympy derivation, the sweep); this branch's one slow test
def test_urdf_arm_from_a_python_file_through_the_sweep(tmp_path):
    path = tmp_path / "robot.py"
    path.write_text(ROBOT, encoding="utf-8")
    out = tmp_path / "sweep.nc"
    assert main(["sweep", "--model", f"{path}:arm", "--angle", "j2=0:90:3", "--angle", "j1=10", "--order", str(ORDER),
                 "--shift", str(SHIFT), "--method", "shifted_bt", "--horizon", str(HORIZON), "--out", str(out),
                 "--no-plot", "--quiet"]) == 0  # fmt: skip
    ds = open_sweep(out)
    assert (ds.status == 0).all()
    assert list(ds.coordinate.values) == ["j1", "j2", "link1_e1", "link1_e2"]
    assert "tau_j1: N m" in ds.attrs["input_units"] and "tip_y: m" in ds.attrs["output_units"]
    namespace: dict = {}
    exec(compile(ROBOT, str(path), "exec"), namespace)
    at45 = namespace["arm"].second_order(theta_deg=[10.0, 45.0])
    reduced = get_method("shifted_bt")(at45, ORDER, SHIFT).reduced
    expected = step_error(
        at45.to_statespace(), reduced, horizon=HORIZON, n_samples=int(ds.attrs["n_time"])
    ).max_abs_error
    np.testing.assert_allclose(float(ds.sel(j2=45.0).step_error), expected, rtol=1e-6)


URDF_FILE = ROBOT.split('URDF = """')[1].split('"""')[0]


def test_urdf_shortcut_options_are_checked_before_any_work(tmp_path, capsys):
    path = tmp_path / "planar.urdf"
    path.write_text(URDF_FILE, encoding="utf-8")
    out = str(tmp_path / "s.nc")
    assert (
        main(["sweep", "--model", str(path), "--flexible", "link1=400,1.5", "--angle", "j2=0:90:3", "--out", out]) == 2
    )
    assert "--flexible 'link1=400,1.5' must have the form LINK=EI,MASS_PER_LENGTH,N_MODES" in capsys.readouterr().err
    assert main(["sweep", "--model", "radial", "--flexible", "link1=400,1.5,2", "--out", out]) == 2
    assert "apply to --model FILE.urdf only" in capsys.readouterr().err
    assert (
        main(["sweep", "--model", str(path), "--flexible", "forearm=400,1.5,2", "--angle", "j2=0:90:3", "--out", out])
        == 2
    )
    assert "flexible link 'forearm' is not a link of the URDF" in capsys.readouterr().err
    assert not (tmp_path / "s.nc").exists()


def test_urdf_shortcut_makes_the_same_arm_as_from_urdf(tmp_path):
    from flexred import ArmModel
    from flexred.reduction.cli.arm_option import load_arm_reference, urdf_options
    from flexred.reduction.cli import build_parser

    path = tmp_path / "planar.urdf"
    path.write_text(URDF_FILE, encoding="utf-8")
    args = build_parser().parse_args(["sweep", "--model", str(path), "--flexible", "link1=400,1.5,1", "--urdf-tip", "tip",
                                      "--urdf-joints", "j2", "--angle", "j2=0:90:3"])  # fmt: skip
    arm = load_arm_reference(args.model, urdf_options(args))
    expected = ArmModel.from_urdf(str(path), flexible={"link1": (400.0, 1.5, 1)}, tip="tip", joints=["j2"])
    assert arm.source_hash == expected.source_hash and arm.coordinates == ("j2", "link1_e1")
