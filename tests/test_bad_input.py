"""Bad input that used to get through (issue 14, items 4.1-4.5), refused at once in the caller's terms.

CLI cases run ``flexred.reduction.cli.main`` in-process with the expensive stage replaced by a
sentinel that fails the test if it is reached: "refused before any work" is checked by the work
never starting, not by timing.
"""

from __future__ import annotations

import doctest
import importlib

import numpy as np
import pytest
import sympy as sp

from flexred.errors import FlexredValueError, NonFiniteError
from flexred.reduction.cli import main


class WorkStarted(Exception):
    """Raised by the sentinels: the command started its work although its input was bad."""


def _sentinel(*args, **kwargs):
    raise WorkStarted("the command started its work")


@pytest.fixture
def no_work(monkeypatch):
    import flexred.reduction.control.grid as grid
    import flexred.reduction.parametric as parametric
    import flexred.reduction.parametric.build as build
    import flexred.reduction.sweep as sweep

    monkeypatch.setattr(parametric, "build_parametric", _sentinel)
    monkeypatch.setattr(build, "model_for_box", _sentinel)
    monkeypatch.setattr(grid, "closed_loop_grid", _sentinel)
    monkeypatch.setattr(sweep, "sweep", _sentinel)


def _refused(argv, capsys, *options):
    """``argv`` exits 2 with one line naming each of ``options`` and no Python keyword."""
    status = main(argv)
    err = capsys.readouterr().err
    assert status == 2, err
    lines = err.strip().splitlines()
    assert len(lines) == 1 and "Traceback" not in err, err
    for option in options:
        assert option in err, (option, err)
    for keyword in (
        "theta_deg",
        "theta_rad",
        "fixed_deg",
        "dt=",
        "n_validation",
        "n_time",
        "max_workers",
        "shift=",
        "horizon=",
        "tol=",
    ):
        assert keyword not in err, (keyword, err)
    return err


# ------------------------------------------------------------------------- 4.1 arm matrices
def _arm(**overrides):
    from flexred.models.arm import ArmModel

    q = sp.Symbol("q", real=True)
    spec = dict(M=sp.Matrix([[2 + sp.cos(q), 0], [0, 1]]), K=np.diag([0.0, 4.0]), B=[[1.0], [0.0]], C=[[1.0, 1.0]])
    spec.update(overrides)
    return ArmModel.from_matrices(spec.pop("M"), spec.pop("K"), spec.pop("B"), spec.pop("C"), angles=[q], **spec)


@pytest.mark.parametrize(
    "label, overrides",
    [
        ("B", {"B": [[np.nan], [0.0]]}),
        ("B", {"B": [[1.0], [np.inf]]}),
        ("M[0, 1]", {"M": sp.Matrix([[1, sp.nan], [sp.nan, 1]])}),
        ("M[1, 1]", {"M": sp.Matrix([[1, 0], [0, sp.oo]])}),
        ("K term 1 coefficient", {"K": [(1, np.eye(2)), (sp.zoo, np.eye(2))]}),
        ("C", {"C": [[np.nan, 1.0]]}),
        ("D", {"D": [[0.0, np.nan], [np.nan, 0.0]]}),
    ],
)
def test_non_finite_arm_matrices_are_refused_at_construction(label, overrides):
    """Issue 14 4.1: NaN in B was accepted (the sweep then failed with a 48-line LinAlgError)."""
    with pytest.raises(NonFiniteError) as info:
        _arm(**overrides)
    assert str(info.value).startswith(label), str(info.value)


@pytest.mark.parametrize("damping", [{"rayleigh": (np.nan, 0.0)}, {"modal": [np.inf]}])
def test_non_finite_damping_is_refused(damping):
    with pytest.raises(FlexredValueError, match="not finite"):
        _arm(damping=damping)


# ------------------------------------------------------------------------- 4.2, 4.4 lpv
LPV = ["lpv", "--order", "6", "--angle", "theta3=0:180:7", "--quiet"]


@pytest.mark.parametrize(
    "extra, option",
    [
        (["--n-validation", "-5"], "--n-validation"),
        (["--n-validation", "0"], "--n-validation"),
        (["--sample-time", "0"], "--sample-time"),
        (["--sample-time", "nan"], "--sample-time"),
        (["--horizon", "-1"], "--horizon"),
        (["--shift", "inf"], "--shift"),
        (["--elements", "0"], "--elements"),
    ],
)
def test_lpv_numeric_options_are_refused_before_any_work(no_work, capsys, tmp_path, extra, option):
    _refused([*LPV, *extra, "--out", str(tmp_path / "out")], capsys, option)
    assert not (tmp_path / "out").exists()


# ------------------------------------------------------------------------- 4.3 angles of every command
@pytest.mark.parametrize(
    "argv, option",
    [
        (
            ["lpv", "--model", "coupled", "--order", "10", "--angle", "theta3=0:180:7", "--fix", "theta2=nan"],
            "--fix theta2",
        ),
        (
            ["lpv", "--model", "coupled", "--order", "10", "--angle", "theta3=0:180:7", "--fix", "theta2=inf"],
            "--fix theta2",
        ),
        (["lpv", "--order", "6", "--angle", "theta3=nan:1:3"], "--angle"),
        (["lpv", "--order", "6", "--angle", "theta3=0:inf:3"], "--angle"),
        (["sweep", "--theta1", "nan", "--no-plot"], "--theta1"),
        (["sweep", "--theta3", "0:nan:3", "--no-plot"], "--theta3"),
        (["sweep", "--angle", "theta3=nan:1:3", "--no-plot"], "--angle theta3"),
        (["closedloop", "--fixed", "0,nan,60", "--json", "{tmp}/cl.json"], "--fixed theta2"),
        (["closedloop", "--angle", "theta3=nan:1:3", "--json", "{tmp}/cl.json"], "--angle theta3"),
        (["closedloop", "--angle", "theta3=0:inf:3", "--json", "{tmp}/cl.json"], "--angle theta3"),
        (["closedloop", "--slew", "30:nan", "--json", "{tmp}/cl.json"], "--slew TARGET"),
    ],
)
def test_nan_and_inf_angles_are_refused_by_every_command(no_work, capsys, tmp_path, argv, option):
    """Issue 14 4.3: ``lpv --fix theta2=nan`` exited 0 with a different model."""
    argv = [a.replace("{tmp}", str(tmp_path)) for a in argv]
    if argv[0] in ("lpv", "sweep"):
        argv += ["--out", str(tmp_path / ("out" if argv[0] == "lpv" else "s.nc"))]
    _refused(argv, capsys, option)
    assert not list(tmp_path.iterdir())


def test_nan_angles_are_refused_by_the_python_api():
    from flexred import codegen
    from flexred.reduction.control.slew import nonlinear_slew
    from flexred.reduction.parametric import AngleBox

    arm = _arm()
    with pytest.raises(NonFiniteError, match="theta_rad"):
        arm.second_order(theta_rad=[np.nan])
    with pytest.raises(NonFiniteError, match="theta_deg"):
        arm.second_order(theta_deg={"q": np.inf})
    with pytest.raises(NonFiniteError, match="theta_rad"):
        arm.evaluate(np.array([[np.nan]]))
    radial = codegen.load("radial")
    with pytest.raises(NonFiniteError, match="angles"):
        radial.second_order(theta_rad=[0.0, np.nan, 0.0])
    with pytest.raises(NonFiniteError, match="theta"):
        AngleBox(("theta3",), (0.0,), (1.0,), (3,)).check(np.array([[np.nan]]), extrapolate=False)
    with pytest.raises(NonFiniteError, match="start_deg"):  # was "outside the model's angle box"
        nonlinear_slew(None, None, start_deg=[0.0, 60.0, np.nan], target_deg=[0.0, 60.0, 120.0], duration=1.0)
    from flexred.models.nonlinear_slews import slew_validity

    with pytest.raises(NonFiniteError, match=r"base_deg\[1\] = nan"):
        slew_validity(object(), base_deg=(0.0, np.nan, 30.0))


# ------------------------------------------------------------------------- 4.4 closedloop
CL = ["closedloop", "--json"]


@pytest.mark.parametrize(
    "extra, option",
    [
        (["--dt", "0"], "--dt"),
        (["--dt", "nan"], "--dt"),
        (["--design", "dlqg", "--dt", "-1"], "--dt"),
        (["--angle", "theta3=0:90:3", "--angle", "theta3=0:180:3"], "--angle"),
        (["--horizon", "0", "--design", "mpc"], "--horizon"),
        (["--u-max", "inf", "--design", "mpc"], "--u-max"),
        (["--slew-duration", "0"], "--slew-duration"),
        (["--slew-ramp", "nan"], "--slew-ramp"),
        (["--servo", "1,nan"], "--servo KD"),
        (["--order", "0"], "--order"),
        (["--slew", "30:200"], "--slew 30:200"),
        (["--angle", "theta2=0:180:3"], "default slew"),  # 45:135 leaves theta2's box 0..90
        (["--angle", "theta3=0:60:3"], "--slew START:TARGET"),  # too short for the default slew
    ],
)
def test_closedloop_options_are_refused_before_any_work(no_work, capsys, tmp_path, extra, option):
    """Issue 14 4.4: ``--dt 0``/``nan`` was accepted with ``--design lqg`` (the slew runs the
    controller sampled at it) and a repeated ``--angle`` silently kept the last."""
    _refused([*CL, str(tmp_path / "cl.json"), *extra], capsys, option)
    assert not list(tmp_path.iterdir())


# ------------------------------------------------------------------------- 4.5 the language of the interface
def test_radians_given_with_their_unit_are_never_refused_as_degrees():
    """Issue 14 4.5: ``second_order(theta_rad=...)`` passed the angles on positionally, so an angle
    beyond 2π (``closedloop --fixed 0,60,400``) was refused with 'pass theta_deg=' to a shell user."""
    from flexred import codegen

    from flexred.reduction.sweep import default_parameters

    radial = codegen.load("radial")
    params = default_parameters(radial)
    beyond = radial.second_order(theta_rad=np.radians([0.0, 60.0, 400.0]), params=params)
    same = radial.second_order(theta_rad=np.radians([0.0, 60.0, 40.0]), params=params)
    assert np.abs(beyond.K - same.K).max() < 1e-12 * np.abs(same.K).max()  # 400° = 40° (periodic)
    with pytest.raises(FlexredValueError, match="theta_deg"):  # a bare positional 400 still asks for the unit
        radial.second_order([0.0, 0.0, 400.0], params)


def test_cli_angle_errors_name_the_option_not_the_python_keyword(no_work, capsys, tmp_path):
    err = _refused(
        ["lpv", "--order", "6", "--angle", "theta3=0:180:7", "--fix", "theta2=abc", "--out", str(tmp_path / "o")],
        capsys,
        "--fix theta2",
    )
    assert "degrees" in err


@pytest.mark.parametrize("module", ["flexred.models.angles", "flexred.models.solver_calls"])
def test_docstring_examples_run(module):
    result = doctest.testmod(importlib.import_module(module), optionflags=doctest.ELLIPSIS)
    assert result.failed == 0 and result.attempted > 0


@pytest.mark.parametrize(
    "extra, option",
    [
        (["--shift", "0"], "--shift"),
        (["--shift", "nan"], "--shift"),
        (["--horizon", "inf"], "--horizon"),
        (["--n-time", "1"], "--n-time"),
        (["--workers", "0"], "--workers"),
        (["--tol", "-1"], "--tol"),
        (["--param", "m=nan"], "--param"),
        (["--param", "m=1", "--param", "m=2"], "--param"),
    ],
)
def test_sweep_options_are_refused_in_the_command_lines_terms(no_work, capsys, tmp_path, extra, option):
    """Issue 14 4.5: the sweep's own checks named its Python arguments (``n_time must be ...``,
    ``max_workers``); the command line now checks its options first."""
    _refused(["sweep", "--no-plot", "--quiet", "--out", str(tmp_path / "s.nc"), *extra], capsys, option)
    assert not list(tmp_path.iterdir())


ARM_FILE = """
import numpy as np, sympy as sp
from flexred.models.arm import ArmModel
q = sp.Symbol("q", real=True)
arm = ArmModel.from_matrices(sp.Matrix([[2 + sp.cos(q), 0], [0, 1]]), np.diag([0.0, 4.0]), [[1.0], [0.0]],
                             [[1.0, 1.0]], angles=[q], name="bad_input_arm")
"""


@pytest.mark.parametrize("command", ["compare", "sweep"])
def test_nan_angles_of_a_user_arm_are_refused_by_the_command_line(monkeypatch, capsys, tmp_path, command):
    import flexred.reduction.studies.compare as compare

    monkeypatch.setattr(compare, "arm_case", _sentinel)
    import flexred.reduction.sweep as sweep

    monkeypatch.setattr(sweep, "sweep", _sentinel)
    (tmp_path / "my_arm.py").write_text(ARM_FILE)
    argv = [command, "--model", f"{tmp_path / 'my_arm.py'}:arm", "--angle", "q=nan"]
    argv += (
        ["--shift", "1", "--horizons", "1,2", "--no-png"]
        if command == "compare"
        else ["--no-plot", "--out", str(tmp_path / "s.nc")]
    )
    _refused(argv, capsys, "--angle q")
