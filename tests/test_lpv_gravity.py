"""lpv of gravity-loaded arms (issues 18 and 19): the parametric model of the deviations from the static
equilibrium, its export with e*(θ), τ*(θ), the CLI (an arm from a Python file and the URDF shortcut with
--urdf-gravity), and the refusals (a method that cannot reduce the open loop, a fit over tolerance, a buckled
link in the box)."""

from __future__ import annotations

import json
import subprocess
import sys

import numpy as np
import pytest
import sympy as sp

from flexred.errors import FlexredValueError, GravityFitError, StabilityError
from flexred.models.gravity import GRAVITY_SYMBOLS, STANDARD_GRAVITY
from flexred.models.gravity_examples import GRAVITY_TWO_LINK_DEFAULTS, gravity_two_link, gravity_two_link_energies
from flexred.reduction.parametric import AngleBox, ParametricROM, build_parametric
from flexred.reduction.parametric.export import export_casadi, load_export

BOX = {"q1": (-90.0, -60.0, 3)}  # link 1 near hanging: the open loop is stable
UNSTABLE_BOX = {"q1": (-30.0, 60.0, 3)}  # above horizontal: real poles up to +5.66 1/s
FAST = dict(order=4, n_validation=4, n_check=4, horizon=0.5)


@pytest.fixture(scope="module")
def stiffened():
    """Link 2 with foreshortening: e*(θ) rational in sin/cos θ, so M, K, C are fitted."""
    return gravity_two_link(n_modes=1, foreshortening=True)


@pytest.fixture(scope="module")
def built(stiffened):
    return build_parametric(stiffened, AngleBox.from_degrees(BOX), shift=5.0, fixed={"q2": 0.3}, **FAST)


def _energy_gradient(n_modes, foreshortening):
    """q -> ∇U (n,) of the energies (sympy, independent of the equilibrium solve and of the fit)."""
    T, U, qs, _, P, _ = gravity_two_link_energies(n_modes, foreshortening)
    subs = {P[k]: v for k, v in GRAVITY_TWO_LINK_DEFAULTS.items()}
    subs.update(dict(zip(GRAVITY_SYMBOLS, (0.0, -STANDARD_GRAVITY, 0.0))))
    U = U.xreplace(subs)
    grad = sp.lambdify(qs, [sp.diff(U, q) for q in qs], "numpy")
    return lambda q: np.array(grad(*q), dtype=float)


def test_exported_equilibrium_solves_the_static_equations_of_the_energies(built, stiffened, tmp_path):
    """rom_equilibrium's e*, τ* at random θ of the box: ∂U/∂e = 0 and ∂U/∂θ = τ* (B = [I; 0]) from the energies."""
    rom = built.rom
    exp = export_casadi(rom, tmp_path / "x", sample_time=0.01)
    f = load_export(exp.files["rom_equilibrium"])
    grad = _energy_gradient(1, True)
    theta = AngleBox.from_degrees(BOX).random(10, 7)
    taus, es = [], []
    for t in theta:
        q_star, e_star, tau_star = (np.array(v, dtype=float).ravel() for v in f(t))
        np.testing.assert_allclose(q_star[:2], [t[0], 0.3], rtol=0, atol=1e-15)
        np.testing.assert_array_equal(q_star[2:], e_star)
        g, H = grad(q_star), stiffened.evaluate(q_star[None, :2])["K"][0]  # K = ∇²U at the equilibrium
        es.append((np.abs(g[2:]), np.linalg.norm(H[2:, 2:], 2), np.abs(e_star)))
        taus.append((g[:2], tau_star))
    # the fit's promise (gravity_fit_tol 1e-6 of max|e*|, max|τ*| over the box) with a margin of 10 for
    # points outside its check set: |∂U/∂e| <= ||K_ee|| δe*, |∂U/∂θ - τ*| <= 1e-5 max|τ*| (+ the δe* term)
    e_scale = max(float(e.max()) for _, _, e in es)
    assert e_scale > 1e-3  # the link does sag (m): the check is not of zeros
    for r, kee, _ in es:
        assert r.max() <= 1e-5 * kee * e_scale
    tau_scale = max(float(np.abs(t).max()) for _, t in taus)
    for g, t in taus:
        np.testing.assert_allclose(t, g, rtol=0, atol=1e-5 * tau_scale)


def test_model_is_of_the_deviations_and_says_so(built, tmp_path):
    rom, summary = built.rom, built.report.summary()
    assert summary["gravity"]["linearized_about"].startswith("deviations from the static equilibrium under gravity g")
    fit = summary["gravity"]["fit"]
    assert fit["matrices"]["kind"] == "fit" and fit["matrices"]["max_relative_error"] <= 1e-6
    assert fit["equilibrium"]["max_relative_error"] <= 1e-6
    assert summary["gravity"]["open_loop"]["open_loop_unstable"] is False
    assert summary["max_validation_error"] <= 2 * summary["max_local_error"]
    exp = export_casadi(rom, tmp_path / "x")
    manifest = json.loads(exp.manifest.read_text())
    assert (
        manifest["linearized_about"]
        == "deviations from the static equilibrium under gravity g = (0, -9.80665, 0) m/s^2"
    )
    assert [d["name"] for d in manifest["equilibrium"]["deflections"]] == ["e1"]
    assert manifest["equilibrium"]["deflections"][0]["unit"] == "m"
    assert [h["unit"] for h in manifest["equilibrium"]["holding_torques"]] == ["N m", "N m"]
    # a plant state onto the reduced deviation state: q = q*(θ) + V ξ, q' = V ξ' -> x = [ξ; ξ']
    dev = load_export(exp.files["rom_deviation"])
    theta = np.radians([-71.0])
    xi = np.array([0.01, -0.02, 0.3, 0.4])
    V = rom.projection
    q = rom.equilibrium.coordinates(theta[None])[0] + V @ xi[:2]
    np.testing.assert_allclose(np.array(dev(q, V @ xi[2:], theta)).ravel(), xi, rtol=0, atol=1e-14)
    # the fitted M, K project as the exact arm's at angles the fit never saw (V^T M(θ) V, from arm.evaluate)
    arm = gravity_two_link(n_modes=1, foreshortening=True)
    theta_r = AngleBox.from_degrees(BOX).random(5, 11)
    exact = arm.evaluate(np.column_stack([theta_r[:, 0], np.full(5, 0.3)]))
    red = rom.matrices(theta_r)
    for X, Xr in ((exact["M"], red.M), (exact["K"], red.K)):
        ref = np.einsum("ji,njk,kl->nil", V, X, V)
        assert np.abs(Xr - ref).max() <= 1e-5 * np.abs(ref).max()
    # the coefficient files carry the same equilibrium
    for name in ("coefficients.nc", "coefficients.mat"):
        loaded = ParametricROM.load(tmp_path / "x" / name)
        assert loaded.checksum() == rom.checksum()
        np.testing.assert_array_equal(loaded.equilibrium(theta[None])[0], rom.equilibrium(theta[None])[0])


def test_reduced_matrices_and_equilibrium_match_the_nonlinear_plant(built):
    """An independent derivation: the casadi plant of the same energies (AD, its own Newton solve for the
    equilibrium): q*, τ* and V^T M V, V^T K V there against the exported equilibrium and the fitted model."""
    from flexred.models.nonlinear import nonlinear_plant_from_arm_energies

    T, U, qs, qds, P, outs = gravity_two_link_energies(1, True)
    plant = nonlinear_plant_from_arm_energies(
        T, U, coordinates=qs, velocities=qds, angles=qs[:2], inputs={"tau1": qs[0], "tau2": qs[1]},
        parameters={P[k]: v for k, v in GRAVITY_TWO_LINK_DEFAULTS.items()}, outputs=outs,
        gravity=(0.0, -STANDARD_GRAVITY, 0.0), compile=False)  # fmt: skip
    rom, V = built.rom, built.rom.projection
    theta = AngleBox.from_degrees(BOX).random(3, 13)
    q_star = rom.equilibrium.coordinates(theta)
    _, tau_star = rom.equilibrium(theta)
    red = rom.matrices(theta)
    for i, t in enumerate(theta):
        x, u = plant.equilibrium([t[0], 0.3])
        np.testing.assert_allclose(x[:3], q_star[i], rtol=0, atol=1e-5 * np.abs(q_star[:, 2]).max() + 1e-15)
        np.testing.assert_allclose(u, tau_star[i], rtol=0, atol=1e-5 * np.abs(tau_star).max())
        M, K = plant.linearize([t[0], 0.3])
        for X, Xr in ((M, red.M[i]), (K, red.K[i])):
            np.testing.assert_allclose(Xr, V.T @ X @ V, rtol=0, atol=1e-5 * np.abs(V.T @ X @ V).max())


def test_open_loop_above_horizontal_needs_a_shift_beyond_its_unstable_pole(stiffened):
    box = AngleBox.from_degrees(UNSTABLE_BOX)
    with pytest.raises(FlexredValueError, match=r"shift = 1: .*unstable real pole \+5\.66.* at q1=60 deg.*servoed_arm"):
        build_parametric(stiffened, box, shift=1.0, **FAST)
    with pytest.raises(FlexredValueError, match=r"method = 'aligned' cannot reduce the open loop.*K is indefinite"):
        build_parametric(stiffened, box, shift=6.0, method="aligned", **FAST)
    b = build_parametric(stiffened, box, shift=6.0, **FAST)
    assert b.report.summary()["gravity"]["open_loop"]["open_loop_unstable"] is True
    assert b.report.parametric_step is None  # no step errors of an unstable open loop


def test_the_servoed_arm_reduces_where_the_open_loop_is_unstable(stiffened):
    from flexred.models.gravity_views import servoed_arm

    b = build_parametric(servoed_arm(stiffened, kp=300.0, kd=5.0), AngleBox.from_degrees(UNSTABLE_BOX), shift=1.0,
                         method="aligned", **FAST)  # fmt: skip
    assert b.report.summary()["gravity"]["open_loop"]["open_loop_unstable"] is False


def test_modal_damping_of_an_unstable_open_loop_is_refused(stiffened):
    with pytest.raises(
        FlexredValueError, match=r"modal damping ratios are defined by the modes of a positive semidefinite K"
    ):
        build_parametric(
            stiffened.with_damping({"modal": 0.01}), AngleBox.from_degrees(UNSTABLE_BOX), shift=6.0, **FAST
        )


def test_a_fit_over_the_tolerance_and_unknown_fixed_angles_are_refused(stiffened):
    with pytest.raises(
        FlexredValueError, match=r"\['elbow'\] are not angles of the arm 'gravity_two_link'.*allowed: \['q2'\]"
    ):
        build_parametric(stiffened, AngleBox.from_degrees(BOX), shift=5.0, fixed={"elbow": 0.1}, **FAST)
    with pytest.raises(GravityFitError, match=r"relative error .* > gravity_fit_tol = 1e-15.*narrower box"):
        build_parametric(stiffened, AngleBox.from_degrees(BOX), shift=5.0, gravity_fit_tol=1e-15, **FAST)


def test_a_link_beyond_its_buckling_load_in_the_box_is_refused():
    """30 g: link 2 standing (q1 near 90°, q2 = 0) carries more than its buckling load."""
    arm = gravity_two_link(n_modes=1, foreshortening=True, gravity=(0.0, -30 * STANDARD_GRAVITY, 0.0), name="heavy")
    with pytest.raises(
        StabilityError, match=r"at q1=[0-9.]+ deg is unstable whatever the joints do: a link is beyond its buckling"
    ):
        build_parametric(arm, AngleBox.from_degrees({"q1": (60.0, 90.0, 3)}), shift=50.0, **FAST)


ARM_FILE = "from flexred.models.gravity_examples import gravity_two_link\narm = gravity_two_link(n_modes=1)\n"


def test_lpv_command_on_a_gravity_arm_from_a_python_file(tmp_path, capsys):
    """No foreshortening: e*(θ) is a trigonometric polynomial and M, K take the exact affine form."""
    from flexred.reduction.cli import main

    (tmp_path / "arm_g.py").write_text(ARM_FILE)
    out = tmp_path / "lpv"
    args = ["lpv", "--model", f"{tmp_path / 'arm_g.py'}:arm", "--order", "4", "--angle", "q1=-90:-60:3", "--shift", "5",
            "--n-validation", "4", "--horizon", "0.5", "--quiet", "--out", str(out)]  # fmt: skip
    assert main(args) == 0
    report = json.loads((out / "report.json").read_text())
    assert report["linearized_about"].startswith("deviations from the static equilibrium under gravity")
    assert report["gravity"]["fit"]["matrices"]["kind"] == "exact"
    f = load_export(out / "rom_equilibrium.casadi")
    arm = gravity_two_link(n_modes=1)
    from flexred.models.gravity_views import static_equilibrium

    for q1 in (-87.0, -66.0):
        _, e, tau = (np.array(v, dtype=float).ravel() for v in f(np.radians([q1])))
        eq = static_equilibrium(arm, theta_deg=[q1, 0.0])
        np.testing.assert_allclose(e, list(eq.deflections.values()), rtol=1e-12)
        np.testing.assert_allclose(tau, list(eq.holding_torques.values()), rtol=1e-12)
    # bad input: the aligned interpolation of an unstable open loop, named, exit 2, nothing written
    bad = args[:-1] + [str(tmp_path / "bad")]
    bad[bad.index("q1=-90:-60:3")] = "q1=-30:60:3"
    bad[bad.index("5")] = "6"
    assert main(bad + ["--method", "aligned"]) == 2
    err = capsys.readouterr().err
    assert "method = 'aligned' cannot reduce the open loop" in err and len(err.strip().splitlines()) == 1
    assert not (tmp_path / "bad" / "manifest.json").exists()


URDF = """<robot name="planar_gravity">
  <link name="base"/>
  <link name="link1"><inertial><origin xyz="0.25 0 0"/><mass value="2.0"/>
    <inertia ixx="0.001" iyy="0.04" izz="0.04" ixy="0" ixz="0" iyz="0"/></inertial></link>
  <link name="link2"/>
  <link name="tip"/>
  <joint name="j1" type="revolute"><parent link="base"/><child link="link1"/><axis xyz="0 0 1"/>
    <limit lower="-3" upper="3" effort="10" velocity="1"/></joint>
  <joint name="j2" type="revolute"><parent link="link1"/><child link="link2"/><origin xyz="0.5 0 0"/>
    <axis xyz="0 0 1"/><limit lower="-3" upper="3" effort="10" velocity="1"/></joint>
  <joint name="tool" type="fixed"><parent link="link2"/><child link="tip"/><origin xyz="0.6 0 0"/></joint>
</robot>"""


def test_urdf_gravity_option_is_checked_before_any_work(tmp_path, capsys):
    from flexred.reduction.cli import main

    path = tmp_path / "planar.urdf"
    path.write_text(URDF)
    common = ["lpv", "--model", str(path), "--flexible", "link2=400,1.5,1", "--order", "4", "--angle", "j1=-90:-60:3"]
    assert main(common + ["--urdf-gravity=0,-9.81", "--out", str(tmp_path / "o")]) == 2
    assert "--urdf-gravity '0,-9.81' must be three numbers GX,GY,GZ" in capsys.readouterr().err
    assert (
        main(["lpv", "--model", "radial", "--urdf-gravity=0,-9.81,0", "--order", "6", "--angle", "theta3=0:180:3"]) == 2
    )
    assert "apply to --model FILE.urdf only" in capsys.readouterr().err
    assert not (tmp_path / "o").exists()


@pytest.mark.slow  # ~8 s (the URDF derivation with foreshortening, the build, the export); this helper's one slow test
def test_lpv_command_on_a_urdf_robot_with_gravity(tmp_path):
    """The URDF shortcut with --urdf-gravity (planar two joints, link 2 flexible with foreshortening: the fitted path),
    run as a real process; the exported equilibrium equals the arm's own from Python."""
    pytest.importorskip("yourdfpy")
    from flexred import ArmModel
    from flexred.models.gravity_views import equilibria

    path = tmp_path / "planar.urdf"
    path.write_text(URDF)
    out = tmp_path / "lpv"
    cmd = [sys.executable, "-m", "flexred", "lpv", "--model", str(path), "--flexible", "link2=400,1.5,1",
           "--urdf-tip", "tip", "--urdf-gravity=0,-9.81,0", "--order", "4", "--angle", "j1=-90:-60:3", "--angle", "j2=0",
           "--shift", "5", "--n-validation", "4", "--horizon", "0.5", "--quiet", "--out", str(out)]  # fmt: skip
    done = subprocess.run(cmd, capture_output=True, text=True, timeout=300)
    assert done.returncode == 0, done.stderr
    report = json.loads((out / "report.json").read_text())
    assert report["linearized_about"] == "deviations from the static equilibrium under gravity g = (0, -9.81, 0) m/s^2"
    assert report["gravity"]["fit"]["matrices"]["kind"] == "fit"
    arm = ArmModel.from_urdf(str(path), flexible={"link2": (400.0, 1.5, 1)}, tip="tip", gravity=(0.0, -9.81, 0.0))
    f = load_export(out / "rom_equilibrium.casadi")
    theta = np.radians([[-83.0, 0.0], [-64.0, 0.0]])
    e_ref, tau_ref = equilibria(arm, theta)
    for t, e, tau in zip(theta, e_ref, tau_ref):
        _, e_got, tau_got = (np.array(v, dtype=float).ravel() for v in f(t[:1]))
        np.testing.assert_allclose(e_got, e, rtol=1e-6)
        np.testing.assert_allclose(tau_got, tau, rtol=1e-6)
