"""Issue 18, "Done when": one gravity-loaded two-link arm with a flexible link *with foreshortening* goes from its
energies to a sweep, a parametric model, a casadi export carrying the equilibrium, and a closed loop on its
nonlinear plant with joint friction, from the command line and from Python, and the two routes agree.

The arm: :func:`flexred.models.gravity_loop_examples.sensed_gravity_two_link` (link 2 flexible, one assumed mode,
foreshortening on: ``e*(θ)`` is rational in sin/cos θ, so lpv takes its fitted path), joint servo kp = 300 N m/rad
(above the gravity stiffness), hanging box ``q1 in [-90, -60] deg``. Independent references: the static equations of
the energies themselves (``∂U/∂e = 0``, ``∂U/∂q = τ*``, by sympy) for the exported equilibrium, and the Python
route for the command line's numbers.
"""

from __future__ import annotations

import json

import numpy as np
import pytest

SERVO = (300.0, 5.0)
FRICTION = {
    "tau1": {"viscous": 0.2, "coulomb": 0.5, "velocity_scale": 0.01},
    "tau2": {"viscous": 0.1, "coulomb": 0.2, "velocity_scale": 0.01},
}
ARM_FILE = f"""
from flexred.models.gravity_loop_examples import gravity_two_link_plant, sensed_gravity_two_link
arm = sensed_gravity_two_link(n_modes=1, foreshortening=True)
plant = gravity_two_link_plant(n_modes=1, foreshortening=True, friction={FRICTION!r})
"""


def _static_residuals(q1_deg: float, e: np.ndarray, tau: np.ndarray) -> tuple[float, float]:
    """``|∂U/∂e|`` and ``|∂U/∂q - τ*|`` of the energies at ``(q1, q2 = 0, e)``, relative to the gravity loads."""
    import sympy as sp

    from flexred.models.gravity import GRAVITY_SYMBOLS
    from flexred.models.gravity_examples import GRAVITY_TWO_LINK_DEFAULTS, gravity_two_link_energies
    from flexred.models.gravity_loop_examples import GRAVITY

    _, U, qs, _, P, _ = gravity_two_link_energies(1, True)
    values = {P[k]: v for k, v in GRAVITY_TWO_LINK_DEFAULTS.items()} | dict(zip(GRAVITY_SYMBOLS, GRAVITY))
    values |= {qs[0]: np.radians(q1_deg), qs[1]: 0.0, qs[2]: float(e[0])}
    grad = np.array([float(sp.diff(U, q).subs(values)) for q in qs])
    scale = np.abs(tau).max()
    return abs(grad[2]) / scale, float(np.abs(grad[:2] - tau).max() / scale)


@pytest.mark.slow  # ~40 s: the sympy derivation, the fitted lpv, three commands, two slews
def test_a_gravity_arm_with_foreshortening_goes_from_energies_to_a_closed_loop_on_its_plant(tmp_path):
    import xarray as xr

    from flexred.reduction.cli import main
    from flexred.reduction.control.design import JointServo
    from flexred.reduction.control.grid import closed_loop_grid
    from flexred.reduction.control.slew import slew_at_target
    from flexred.reduction.parametric import AngleBox, build_parametric, export_casadi, load_export
    from flexred.reduction.sweep import sweep

    (tmp_path / "arm_g.py").write_text(ARM_FILE)
    namespace: dict = {}
    exec(ARM_FILE, namespace)
    arm, plant = namespace["arm"], namespace["plant"]
    model = f"{tmp_path / 'arm_g.py'}:arm"

    # --- sweep: CLI and Python agree; the dataset holds the equilibrium and the open-loop stability
    nc = tmp_path / "sweep.nc"
    cli = ["sweep", "--model", model, "--angle", "q1=-90:-60:3", "--angle", "q2=0:0:1", "--method", "structure_bt",
           "--order", "2", "--quiet", "--out", str(nc)]  # fmt: skip
    assert main(cli) == 0
    ds_py = sweep(arm, grid={"q1": "-90:-60:3", "q2": "0:0:1"}, method="structure_bt", order=2, progress=False)
    with xr.open_dataset(nc) as ds:
        assert (ds.status.values == 0).all()
        np.testing.assert_array_equal(ds.holding_torque.values, ds_py.holding_torque.values)
        np.testing.assert_array_equal(ds.static_deflection.values, ds_py.static_deflection.values)
        assert not ds.open_loop_unstable.values.any()  # hanging: the held open loop is stable
        np.testing.assert_allclose(ds.hsv.values, ds_py.hsv.values, rtol=1e-12)

    # --- lpv: the fitted parametric model of the deviations, exported with e*(θ), τ*(θ)
    out = tmp_path / "lpv"
    cli = ["lpv", "--model", model, "--order", "4", "--angle", "q1=-90:-60:3", "--fixed", "q2=0", "--shift", "5",
           "--n-validation", "4", "--horizon", "0.5", "--quiet", "--out", str(out)]  # fmt: skip
    assert main(cli) == 0
    report = json.loads((out / "report.json").read_text())
    assert report["linearized_about"].startswith("deviations from the static equilibrium under gravity")
    assert report["gravity"]["fit"]["matrices"]["kind"] != "exact"  # foreshortening: the fitted path
    equilibrium = load_export(out / "rom_equilibrium.casadi")
    for q1 in (-84.0, -71.0):
        _, e, tau = (np.array(v, dtype=float).ravel() for v in equilibrium(np.radians([q1])))
        static_e, static_tau = _static_residuals(q1, e, tau)
        assert static_e < 1e-5 and static_tau < 1e-5, (q1, static_e, static_tau)
    build = build_parametric(arm, AngleBox.from_degrees({"q1": (-90.0, -60.0, 3)}), order=4, shift=5.0,
                             fixed={"q2": 0.0}, n_validation=4, horizon=0.5, progress=False)  # fmt: skip
    exported = export_casadi(build.rom, tmp_path / "lpv-python")
    assert exported is not None
    f_py = load_export(tmp_path / "lpv-python" / "rom_equilibrium.casadi")
    theta = np.radians([-77.0])
    for a, b in zip(equilibrium(theta), f_py(theta)):
        np.testing.assert_allclose(np.array(a, dtype=float), np.array(b, dtype=float), rtol=1e-12, atol=1e-15)

    # --- closedloop with the servo, its slew on the nonlinear plant with friction (the command's --plant)
    cl = tmp_path / "cl" / "cl.json"
    cli = ["closedloop", "--model", model, "--plant", f"{tmp_path / 'arm_g.py'}:plant", "--angle", "q1=-90:-60:3",
           "--servo", f"{SERVO[0]:g},{SERVO[1]:g}", "--method", "structure_bt", "--order", "4", "--shift", "1",
           "--design", "dlqg", "--dt", "0.02", "--slew=-85:-65", "--slew-ramp", "1.5", "--slew-duration", "3",
           "--json", str(cl)]  # fmt: skip
    assert main(cli) == 0
    summary = json.loads(cl.read_text())
    assert summary["linearized_about"].startswith("deviations from the static equilibrium under gravity")
    assert summary["stable_fraction"] == 1.0
    slew = summary["nonlinear_slew"]
    assert slew["settled"] and slew["feedforward"].startswith("holding torque")
    assert slew["final_joint_error_deg"] < 0.05
    # the same from Python: the grid's loops and the slew agree with the command's
    grid = closed_loop_grid(arm, axis="q1", values="-90:-60:3", method="structure_bt", order=4, shift=1.0,
                            servo=JointServo(*SERVO), kind="dlqg", dt=0.02)  # fmt: skip
    assert grid.stable_fraction == 1.0
    result = slew_at_target(grid, arm, plant, [-85.0, 0.0], [-65.0, 0.0], design="dlqg", dt=0.02, horizon=30,
                            u_max=2.0, shift=1.0, duration=3.0, ramp=1.5, angle_box={})  # fmt: skip
    assert result.stable and result.final_joint_error_deg < 0.05
    assert result.final_joint_error_deg == pytest.approx(slew["final_joint_error_deg"], rel=1e-3, abs=1e-6)
