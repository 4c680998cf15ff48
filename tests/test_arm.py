"""User-defined arms (issue 9): from energies and from matrices, units, names, every stage, bad input."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
import sympy as sp

from flexred.models.arm import ArmModel
from flexred.models.arm.examples import ELASTIC_TWO_LINK_DEFAULTS, elastic_two_link, elastic_two_link_matrices
from flexred.errors import DimensionError, FlexredTypeError, FlexredValueError, ParameterError

CONFIGS_RAD = ([0.0, 0.0], [0.3, 1.1], [2.0, -1.0], [-0.7, 2.9])


@pytest.fixture(scope="module")
def energy_arm():
    return elastic_two_link()


@pytest.fixture(scope="module")
def matrix_arm():
    return elastic_two_link_matrices()


# --- the two routes agree (independent: Lagrange from energies vs. the textbook M0 + cos(q2) M1) ------
def test_energies_and_affine_matrices_give_the_same_model(energy_arm, matrix_arm):
    for theta in CONFIGS_RAD:
        a = energy_arm.second_order(theta_rad=theta)
        b = matrix_arm.second_order(theta_rad=theta)
        for X, Y in ((a.M, b.M), (a.K, b.K), (a.B, b.B), (a.C, b.C)):
            np.testing.assert_allclose(X, Y, rtol=0, atol=1e-13 * max(1.0, np.abs(Y).max()))
        assert a.coordinates == b.coordinates == ("q1", "q2", "d1", "d2")
        assert a.inputs == ("tau1", "tau2") and a.outputs == ("tip_x", "tip_y")


def test_output_matrix_depends_on_configuration_and_is_the_tip_jacobian(energy_arm):
    p = ELASTIC_TWO_LINK_DEFAULTS
    q1, q2 = 0.4, 1.3
    C = energy_arm.second_order(theta_rad=[q1, q2]).C
    eps = 1e-6  # central differences of the tip position (independent of the symbolic Jacobian)

    def tip(a, b):
        return np.array([p["l1"] * np.cos(a) + p["l2"] * np.cos(a + b), p["l1"] * np.sin(a) + p["l2"] * np.sin(a + b)])

    J = np.stack(
        [(tip(q1 + eps, q2) - tip(q1 - eps, q2)) / (2 * eps), (tip(q1, q2 + eps) - tip(q1, q2 - eps)) / (2 * eps)],
        axis=1,
    )
    np.testing.assert_allclose(C[:, :2], J, atol=1e-9)
    assert np.all(C[:, 2:] == 0)
    assert not np.allclose(C, energy_arm.second_order(theta_rad=[0.0, 0.0]).C)


def test_velocity_and_acceleration_sensors_from_energies():
    from flexred.models.arm.examples import elastic_two_link_energies

    T, U, qs, qds, P, (tip_x, _) = elastic_two_link_energies()
    q1, q2, d1, d2 = qs
    arm = ArmModel.from_energies(
        T, U, coordinates=qs, velocities=qds, angles=[q1, q2], inputs={"tau1": {q1: 1, d1: 1}, "tau2": {q2: 1, d2: 1}},
        outputs={"tip_x": tip_x}, velocity_outputs={"tip_vx": tip_x}, acceleration_outputs={"tip_ax": tip_x},
        parameters={P[n]: v for n, v in ELASTIC_TWO_LINK_DEFAULTS.items()},
        units={"outputs": {"tip_x": "m", "tip_vx": "m/s", "tip_ax": "m/s^2"}}, name="sensors",
    )  # fmt: skip
    model = arm.second_order(theta_deg=[20.0, 50.0])
    assert model.output_kinds == ("position", "velocity", "acceleration")
    np.testing.assert_allclose(model.C_velocity, model.C, atol=1e-15)
    np.testing.assert_allclose(model.C_acceleration, model.C, atol=1e-15)
    sys = model.to_statespace()
    assert list(sys.output_labels) == ["tip_x", "tip_vx", "tip_ax"]  # bare names; units beside them
    assert model.signal_units()["outputs"] == ("m", "m/s", "m/s^2")
    # elastic joints: a motor torque accelerates the rotor, not the link, at t = 0+, so the
    # accelerometer's feedthrough C_a M^-1 B is zero (here to rounding)
    assert np.abs(sys.D).max() < 1e-12
    from flexred.reduction.sweep import sweep

    ds = sweep(arm, grid={"q2": "0:90:2"}, order=4, horizon=0.5, n_time=101, progress=False)  # the general path
    assert list(ds.output_kind.values) == ["position", "velocity", "acceleration"] and (ds.status == 0).all()


def test_angles_need_their_unit(energy_arm):
    a = energy_arm.second_order(theta_deg={"q1": 30.0, "q2": 60.0})
    b = energy_arm.second_order(theta_rad=np.radians([30.0, 60.0]))
    np.testing.assert_array_equal(a.M, b.M)
    with pytest.raises(FlexredTypeError, match="theta_rad=.*theta_deg="):
        energy_arm.second_order([0.0, 60.0])
    with pytest.raises(FlexredTypeError, match="exactly one of theta_rad"):
        energy_arm.second_order(theta_rad=[0, 0], theta_deg=[0, 0])
    with pytest.raises(FlexredValueError, match="lacks the angle"):
        energy_arm.second_order(theta_deg={"q1": 0.0})


def test_static_condensation_of_a_massless_tip_slope_gives_the_cantilever_stiffness():
    # one link: massless Euler-Bernoulli cantilever with a tip mass; the tip slope phi carries no
    # mass. Condensed tip stiffness 3 EI / l^3 and slope 3 v / (2 l) (textbook cantilever values).
    th, v, phi, thd, vd, phid = sp.symbols("theta v phi theta_dot v_dot phi_dot", real=True)
    J, m, l, EI = sp.symbols("J m l EI", positive=True)
    Kb = EI / l**3
    p = sp.Matrix([l * sp.cos(th) - v * sp.sin(th), l * sp.sin(th) + v * sp.cos(th)])
    pd = p.jacobian([th, v]) * sp.Matrix([thd, vd])
    T = J * thd**2 / 2 + m * (pd.T * pd)[0] / 2
    U = 2 * Kb * (3 * v**2 - 3 * l * v * phi + l**2 * phi**2)
    arm = ArmModel.from_energies(T, U, coordinates=[th, v, phi], angles=[th], inputs={"tau": th},
                                 outputs={"v": v, "slope": phi}, parameters={J: 0.1, m: 2.0, l: 0.5, EI: 3.0})  # fmt: skip
    assert arm.coordinates == ("theta", "v")
    model = arm.second_order(theta_rad=[0.7])
    np.testing.assert_allclose(model.K, [[0.0, 0.0], [0.0, 3 * 3.0 / 0.5**3]], rtol=1e-14)
    np.testing.assert_allclose(model.C, [[0.0, 1.0], [0.0, 3 / (2 * 0.5)]], rtol=1e-14)


# --- the report's manipulator through the same public API -----------------------------------------
@pytest.mark.parametrize("name", ["tangential", "radial", "coupled"])
def test_report_arms_equal_the_built_in_models(name):
    from flexred import codegen
    from flexred.codegen.arm import load_arm
    from flexred.models.manipulator.arms import report_arm
    from flexred.models.manipulator.parameters import DEFAULT_NORMALIZED

    arm = report_arm(name)
    builtin = codegen.load(name, backend="casadi", compile=False)
    angles = np.radians([[0.0, 30.0, 60.0], [0.0, 90.0, 170.0], [0.0, -20.0, 5.0]])
    M0, K0 = builtin.M_K_batch(angles, DEFAULT_NORMALIZED)
    gen = load_arm(arm, backend="casadi", compile=False)
    M1, K1 = gen.M_K_batch(angles, DEFAULT_NORMALIZED)
    np.testing.assert_array_equal(M1, M0)  # the same expressions through the same translator
    np.testing.assert_array_equal(K1, K0)
    one = arm.second_order(theta_rad=angles[0])  # lambdified sympy: equal to rounding
    np.testing.assert_allclose(one.K, K0[0], rtol=0, atol=1e-14 * np.abs(K0[0]).max())
    assert arm.units.time == "normalized time" and one.inputs == builtin.inputs


def test_report_radial_in_si_units_is_the_documented_transform_of_the_normalized_model():
    from flexred.models.manipulator.arms import physical_parameters, report_arm
    from flexred.models.manipulator.parameters import normalize, time_scale, torque_scale

    phys = physical_parameters(l2=0.9, l3=0.7, m2=1.3, m3=2.0, EI2=4.0, EI3=1.7, GJ2=2.5, GJ3=2.0,
                               motor_inertia=(3e-6, 2e-6, 1e-6), gear_ratio=(120, 100, 80))  # fmt: skip
    assert phys["J2"] == pytest.approx(100**2 * 2e-6) and phys["Kb3"] == pytest.approx(1.7 / 0.7**3)
    si = report_arm("radial", "SI").second_order(theta_deg=[0, 30, 60], params=phys)
    nm = report_arm("radial").second_order(theta_deg=[0, 30, 60], params=normalize(phys))
    w, tau = time_scale(phys), torque_scale(phys)
    np.testing.assert_allclose(si.natural_frequencies(), w * nm.natural_frequencies(), rtol=1e-10, atol=1e-12)
    s = 1j * 0.37  # G_SI(j ω x) = G(j x) / τ_ref: frequency responses of the two realizations
    g_si = si.to_statespace()(s * w)
    g_nm = nm.to_statespace()(s)
    np.testing.assert_allclose(g_si, g_nm / tau, rtol=1e-9)
    assert report_arm("radial", "SI").units.inputs == ("N m", "N m")


def test_a_new_parameter_reaches_the_condensed_models_and_the_sweep():
    # before: the normalization knew only the seven report parameters (this raised in normalize)
    from flexred import codegen
    from flexred.models.manipulator.energies import default_energies
    from flexred.models.manipulator.parameters import DEFAULT_NORMALIZED
    from flexred.models.manipulator.symbolic import symbolic_model
    from flexred.reduction.sweep import sweep

    E = default_energies()
    Jp, jp = sp.Symbol("Jp", positive=True), sp.Symbol("jp", positive=True)
    m3, l3, _ = E.reference_scales
    qd = {s.name: s for s in E.velocities}
    e2 = E.with_energies(T=E.T + Jp * qd["theta3_dot"] ** 2 / 2, parameters=(Jp,), normalization={Jp: jp * m3 * l3**2})
    model = symbolic_model("radial", e2)
    assert [p.name for p in model.parameters][-1] == "jp"
    J3 = sp.Symbol("j3", positive=True)
    assert (model.M - symbolic_model("radial").M.subs(J3, J3 + jp)).applyfunc(sp.expand).is_zero_matrix
    gen = codegen.from_symbolic(model, backend="casadi", compile=False)
    params = {**DEFAULT_NORMALIZED.as_dict(), "jp": 0.01}
    ds = sweep(gen, theta2=[0.0], theta3=[60.0], order=7, shift=0.2, params=params, progress=False)
    ref = sweep("radial", theta2=[0.0], theta3=[60.0], order=7, shift=0.2,
                params=DEFAULT_NORMALIZED.replace(j3=DEFAULT_NORMALIZED["j3"] + 0.01), progress=False)  # fmt: skip
    np.testing.assert_allclose(ds.hsv.values, ref.hsv.values, rtol=1e-10)


# --- code generation and cache -------------------------------------------------------------------
def test_generated_arm_matches_lambdified_and_is_cached_by_its_own_hash(energy_arm, tmp_path):
    from flexred.codegen.arm import load_arm

    theta = np.array(CONFIGS_RAD)
    ref = energy_arm.evaluate(theta)
    for backend in ("casadi", "numpy"):
        gen = load_arm(energy_arm, backend, cache_dir=tmp_path, compile=False)
        out = gen.evaluate_batch(theta)
        for k in ("M", "K", "C"):
            np.testing.assert_allclose(out[k], ref[k], rtol=0, atol=1e-13 * max(1.0, np.abs(ref[k]).max()))
    again = load_arm(energy_arm, "casadi", cache_dir=tmp_path, compile=False)
    assert again.cache_status == "unchanged"
    stiffer = ArmModel.from_matrices(energy_arm.M, energy_arm.K, energy_arm.B, energy_arm.C, angles=energy_arm.angles,
                                     parameters={**{s: energy_arm.parameter_defaults[s.name] for s in energy_arm.parameters},
                                                 sp.Symbol("k1", positive=True): 900.0},
                                     coordinates=energy_arm.coordinates, inputs=energy_arm.inputs,
                                     outputs=energy_arm.outputs, name=energy_arm.name)  # fmt: skip
    assert stiffer.source_hash != energy_arm.source_hash
    assert load_arm(stiffer, "casadi", cache_dir=tmp_path, compile=False).cache_status == "new"
    # a corrupted artefact is rebuilt, never trusted
    path = next(Path(again.directory).glob("*.casadi"))
    path.write_text("garbage")
    fixed = load_arm(energy_arm, "casadi", cache_dir=tmp_path, compile=False)
    assert fixed.cache_status == "repaired"
    np.testing.assert_allclose(fixed.evaluate_batch(theta)["M"], ref["M"], atol=1e-12)


# --- sweep, methods, certificates, damping -------------------------------------------------------
def test_sweep_of_an_arm_over_named_angles_carries_names_and_units(energy_arm, tmp_path):
    from flexred.reduction.sweep import sweep, summary_lines

    ds = sweep(energy_arm, grid={"q2": "0:180:4", "q1": "0:90:2"}, order=6, shift=5.0, horizon=0.5,
               certificate=True, progress=False, out=tmp_path / "arm.nc")  # fmt: skip
    assert ds.step_error.dims == ("q2", "q1")
    assert list(ds.output.values) == ["tip_x", "tip_y"] and list(ds.input.values) == ["tau1", "tau2"]
    assert ds.attrs["time_unit"] == "s" and "tip_x: m" in ds.attrs["output_units"]
    assert ds.frequencies.attrs["units"] == "rad/s"
    assert ds.C.dims == ("q2", "q1", "output", "coordinate")
    assert (ds.status == 0).all() and np.isfinite(ds.certificate).all()
    assert (ds.certificate >= ds.step_error * (1 - 1e-9)).all()  # the certificate bounds the error
    # a configuration of the sweep equals the reduction of that configuration's own model
    from flexred.reduction import shifted_balanced_truncation

    full = energy_arm.second_order(theta_deg={"q1": 90.0, "q2": 120.0})
    hsv = shifted_balanced_truncation(full.to_statespace(), order=6, shift=5.0).hankel_singular_values
    np.testing.assert_allclose(ds.hsv.sel(q2=120.0, q1=90.0).values, hsv, rtol=1e-8)
    assert "4 x 2 = 8 configurations" in summary_lines(ds)[0]


def test_every_reduction_method_takes_an_arm_model(matrix_arm):
    from flexred.reduction.reductors.methods import METHODS, default_order

    full = matrix_arm.second_order(theta_deg=[10.0, 70.0])
    G = full.to_statespace()
    for name, method in METHODS.items():
        order = default_order(name, 2 * full.n)
        result = method(full, order, 5.0)
        reduced = result.reduced
        assert reduced.nstates == order
        # every method keeps the signal names, bare (units are metadata beside them: issue 15 item 3)
        assert list(reduced.output_labels) == ["tip_x", "tip_y"], name
        assert list(reduced.input_labels) == ["tau1", "tau2"], name
        if name == "ncf_bt":  # no shift: its error is a gap, bounded by 2 Σ of the factors' dropped σ_i
            from flexred.reduction.algorithms.gap import nu_gap

            assert nu_gap(G, reduced).value <= result.gap_bound * (1 + 1e-9), name
            continue
        # and approximates the arm on the shifted axis Re s = 5 (measured: 0.2 % to 1.5 % at s = 5)
        assert np.linalg.norm(G(5.0) - reduced(5.0), 2) <= 0.05 * np.linalg.norm(G(5.0), 2), name
        if name == "shifted_bt":  # the balanced-truncation bound on Re s = a: 2 Σ of the dropped σ_i
            bound = 2 * np.sum(result.hankel_singular_values[order:])
            for s in (5.0, 5.0 + 10.0j, 5.0 + 40.0j):
                assert np.linalg.norm(G(s) - reduced(s), 2) <= bound * (1 + 1e-9)


def test_statespace_labels_are_bare_names_with_the_units_beside_them(energy_arm):
    """Issue 15 item 3: matching by name never depends on units (the labels were 'tau1 [N m]')."""
    import pickle

    model = energy_arm.second_order(theta_deg=[0.0, 30.0])
    sys = model.to_statespace()
    assert list(sys.input_labels) == ["tau1", "tau2"] and list(sys.output_labels) == ["tip_x", "tip_y"]
    assert sys.state_labels[0] == "q1" and sys.state_labels[4] == "dq1/dt"
    units = model.signal_units()
    assert units["inputs"] == ("N m", "N m") and units["outputs"] == ("m", "m")
    assert units["states"][0] == "rad" and units["states"][4] == "rad/s" and len(units["states"]) == sys.nstates
    assert pickle.loads(pickle.dumps(model)).units == model.units
    from flexred.models.manipulator.arms import report_arm

    radial = report_arm("radial").second_order(theta_deg=[0, 0, 60])
    assert radial.to_statespace().input_labels[0] == "taubar2"
    assert radial.signal_units()["inputs"][0] == "1 (torque / (Kb3 l3^2))"


def test_controller_weights_name_the_arms_signals_without_units(energy_arm):
    from flexred.reduction.control.design import LQGWeights, design_lqg
    from flexred.reduction.reductors.methods import get_method

    model = energy_arm.second_order(theta_deg=[0.0, 30.0])
    reduced = get_method("shifted_bt")(model, 6, 5.0).reduced
    weights = LQGWeights(sensors=("tip_x", "tip_y"), output_weights={"tip_x": 1.0, "tip_y": 1.0})
    controller = design_lqg(reduced, weights)  # refused before: the outputs were 'tip_x [m]', ...
    assert tuple(controller.inputs) == ("tip_x", "tip_y") and tuple(controller.outputs) == ("tau1", "tau2")


def test_damping_reaches_the_numeric_model(energy_arm):
    from flexred.models.arm import Damping

    rayleigh = energy_arm.with_damping({"rayleigh": (0.0, 1e-3)}).second_order(theta_deg=[0.0, 45.0])
    plain = energy_arm.second_order(theta_deg=[0.0, 45.0])
    np.testing.assert_allclose(rayleigh.damping, 1e-3 * plain.K)
    modal = energy_arm.with_damping(Damping.modal(0.05)).second_order(theta_deg=[0.0, 45.0])
    np.testing.assert_allclose(modal.modal_damping_ratios()[plain.n_rigid :], 0.05, rtol=1e-9)
    from flexred.reduction.sweep import sweep

    ds = sweep(energy_arm.with_damping(Damping.modal(0.05)), grid={"q2": "0:90:2"}, order=4, horizon=0.5, n_time=101,
               progress=False)  # the general path (tests/test_sweep_damped_arm.py checks its numbers)  # fmt: skip
    assert ds.attrs["damping_kind"] == "modal" and (ds.status == 0).all()


# --- bad input: each a clear error naming the argument -------------------------------------------
def _simple():
    q, qd = sp.symbols("q q_dot", real=True)
    v, vd = sp.symbols("v v_dot", real=True)
    k = sp.Symbol("k", positive=True)
    return q, qd, v, vd, k


def test_bad_matrices_are_refused_with_the_argument_named():
    t = sp.Symbol("t", real=True)
    B, C = np.eye(2)[:, :1], np.eye(2)
    with pytest.raises(FlexredValueError, match="M is not symmetric"):
        ArmModel.from_matrices(sp.Matrix([[1, t], [0, 1]]), np.eye(2), B, C, angles=[t])
    with pytest.raises(FlexredValueError, match="M indefinite"):
        ArmModel.from_matrices(np.diag([1.0, -1.0]), np.eye(2), B, C, angles=[t])
    with pytest.raises(FlexredValueError, match="K has negative eigenvalues"):
        ArmModel.from_matrices(np.eye(2), sp.Matrix([[sp.cos(t), 0], [0, 1]]), B, C, angles=[t])
    with pytest.raises(DimensionError, match="M: affine term 1 .* shape"):
        ArmModel.from_matrices([(1, np.eye(2)), (sp.cos(t), np.eye(3))], np.eye(2), B, C, angles=[t])
    with pytest.raises(FlexredValueError, match="K depends on \\['c'\\]"):
        ArmModel.from_matrices(np.eye(2), sp.Symbol("c") * sp.eye(2), B, C, angles=[t])


def test_bad_energies_are_refused_with_the_argument_named():
    q, qd, v, vd, k = _simple()
    w = sp.Symbol("w", real=True)
    T, U = (qd**2 + (qd + vd) ** 2) / 2, k * v**2 / 2
    with pytest.raises(FlexredValueError, match="coordinates \\['w'\\] appear in neither T nor U"):
        ArmModel.from_energies(T, U, coordinates=[q, v, w], angles=[q], inputs={"u": q})
    with pytest.raises(FlexredValueError, match="angles: .* is not one of the coordinates"):
        ArmModel.from_energies(T, U, coordinates=[q, v], angles=[k], inputs={"u": q})
    with pytest.raises(FlexredValueError, match="outputs\\['tip'\\] .* depends on \\['z'\\]"):
        ArmModel.from_energies(T, U, coordinates=[q, v], angles=[q], inputs={"u": q},
                               outputs={"tip": q + sp.Symbol("z")}, parameters=[k])  # fmt: skip
    with pytest.raises(FlexredValueError, match="inputs\\['u'\\] .* not a coordinate"):
        ArmModel.from_energies(T, U, coordinates=[q, v], angles=[q], inputs={"u": "x"})
    with pytest.raises(FlexredValueError, match="damping ratio \\[0\\] = -0.1 is negative"):
        ArmModel.from_energies(T, U, coordinates=[q, v], angles=[q], inputs={"u": q}, damping={"modal": -0.1})
    with pytest.raises(ParameterError, match="no default values"):
        ArmModel.from_energies(T, U, coordinates=[q, v], angles=[q], inputs={"u": q}).second_order(theta_rad=[0.0])


# --- the command line --------------------------------------------------------------------------------
ARM_FILE = """
from flexred.models.arm.examples import elastic_two_link
arm = elastic_two_link()
not_an_arm = 42
"""


def test_cli_sweep_of_an_arm_file_and_its_errors(tmp_path, capsys):
    from flexred.reduction.cli import main

    path = tmp_path / "my_arm.py"
    path.write_text(ARM_FILE)
    out = tmp_path / "arm.nc"
    assert main(["sweep", "--model", f"{path}:arm", "--angle", "q2=0:90:3", "--angle", "q1=15", "--order", "6",
                 "--shift", "5", "--horizon", "0.5", "--param", "k2=500", "--out", str(out), "--no-plot"]) == 0  # fmt: skip
    text = capsys.readouterr().out
    assert "model elastic_two_link: 3 x 1 = 3 configurations" in text
    import xarray as xr

    with xr.open_dataset(out) as ds:
        assert float(ds.q1) == 15.0 and list(ds.q2.values) == [0.0, 45.0, 90.0]
        assert dict(zip(ds.attrs["parameter_names"], ds.attrs["parameter_values"]))["k2"] == 500.0
    for model, message in ((f"{tmp_path}/nothere.py:arm", "does not exist"), (f"{path}:not_an_arm", "not an ArmModel"),
                           (f"{path}:missing", "defines no 'missing'")):  # fmt: skip
        assert main(["sweep", "--model", model, "--angle", "q2=0:90:3", "--no-plot", "--quiet"]) == 2
        assert message in capsys.readouterr().err
    assert main(["sweep", "--model", f"{path}:arm", "--angle", "theta9=0:90:3", "--no-plot", "--quiet"]) == 2
    assert "not angles of the arm" in capsys.readouterr().err


def test_cli_compare_on_an_arm(tmp_path, capsys):
    from flexred.reduction.cli import main

    path = tmp_path / "my_arm.py"
    path.write_text(ARM_FILE)
    assert main(["compare", "--model", f"{path}:arm", "--angle", "q2=60", "--shift", "5", "--horizons", "0.2,2",
                 "--orders", "4,6", "--methods", "shifted_bt,structure_bt", "--no-bound", "--png", str(tmp_path / "c.png")]) == 0  # fmt: skip
    text = capsys.readouterr().out
    assert "elastic_two_link" in text and "structure_bt" in text and (tmp_path / "c.png").is_file()
    assert main(["compare", "--model", f"{path}:arm", "--angle", "q2=60"]) == 2
    assert "--shift" in capsys.readouterr().err


def test_summary_figures_of_an_arm_sweep_name_its_angles_and_signals(energy_arm, tmp_path):
    from flexred.reduction.sweep import sweep
    from flexred.reduction.sweep.summary import summary_figure
    from flexred.reduction.sweep.summary import plot_summary

    ds = sweep(energy_arm, grid={"q2": "0:180:3", "q1": "0:90:2"}, order=6, shift=5.0, horizon=0.5, progress=False)
    fig = summary_figure(ds)
    assert "tau1, tau2 → tip_x, tip_y" in fig._suptitle.get_text()
    labels = {ax.get_xlabel() for ax in fig.axes} | {ax.get_ylabel() for ax in fig.axes}
    assert {"q1 [deg]", "q2 [deg]"} <= labels and "rad/s" in " ".join(ax.get_title() for ax in fig.axes)
    assert plot_summary(ds, tmp_path / "s.png").is_file()


def test_built_in_models_make_the_angle_unit_explicit():
    # before: second_order([0, 0, 60], p) silently meant 60 rad
    from flexred import codegen
    from flexred.models.manipulator.parameters import DEFAULT_NORMALIZED as P

    radial = codegen.load("radial", backend="casadi", compile=False)
    with pytest.raises(FlexredValueError, match="theta_deg=\\[0.0, 0.0, 60.0\\]"):
        radial.second_order([0.0, 0.0, 60.0], P)
    a = radial.second_order(theta_deg=[0.0, 0.0, 60.0], params=P)
    b = radial.second_order(np.radians([0.0, 0.0, 60.0]), P)
    np.testing.assert_array_equal(a.K, b.K)
    np.testing.assert_array_equal(
        radial.M_K(theta_rad=[0.0, 0.0, 60.0], params=P)[0], radial.M_K_batch([[0.0, 0.0, 60.0]], P)[0][0]
    )
    with pytest.raises(FlexredTypeError, match="once"):
        radial.second_order([0.0, 0.0, 1.0], P, theta_deg=[0, 0, 1])


def test_public_names_and_a_damping_matrix_given_as_a_matrix():
    import subprocess
    import sys

    code = ("import sys, flexred, flexred.models; assert 'sympy' not in sys.modules; "
            "from flexred.models import ArmModel, Damping; assert flexred.ArmModel is ArmModel; "
            "assert flexred.load_arm.__module__ == 'flexred.codegen'")  # fmt: skip
    subprocess.run([sys.executable, "-c", code], check=True, timeout=120)
    t = sp.Symbol("t", real=True)
    K = np.array([[2.0, -1.0], [-1.0, 1.0]])
    arm = ArmModel.from_matrices(np.eye(2), K, [[1.0], [0.0]], [[0.0, 1.0]], angles=[t], D=0.05 * K,
                                 damping={"rayleigh": (0.1, 0.0)})  # fmt: skip
    model = arm.second_order(theta_rad=[0.0])
    np.testing.assert_allclose(model.damping, 0.05 * K + 0.1 * np.eye(2))


def test_the_report_energies_through_from_energies_condense_link_3_tip_rotations():
    # the report's T, U through the public constructor: phi_x3, phi_y3, phi_z3 move no mass and are
    # condensed; K equals the numeric Schur complement of the full13 K (independent computation)
    from flexred.models.manipulator.energies import default_energies
    from flexred.models.manipulator.parameters import DEFAULT_PHYSICAL
    from flexred.models.manipulator.symbolic import FULL13_OUTPUTS, symbolic_model

    E = default_energies()
    by = {s.name: s for s in E.coordinates}
    arm = ArmModel.from_energies(E.T, E.U, coordinates=E.coordinates, velocities=E.velocities, angles=E.angles,
                                 inputs={"tau1": "theta1", "tau2": "theta2", "tau3": "theta3"},
                                 outputs={n: by[n] for n in FULL13_OUTPUTS}, parameters=E.parameters,
                                 name="report_energies")  # fmt: skip
    kept = [n for n in by if n not in ("phi_x3", "phi_y3", "phi_z3")]
    assert arm.coordinates == tuple(kept)
    full = symbolic_model("full13")
    theta = np.radians([10.0, 35.0, 70.0])
    values = {**dict(zip(full.angles, theta)), **{s: DEFAULT_PHYSICAL[s.name] for s in full.parameters}}
    M13 = np.array(full.M.subs(values).tolist(), dtype=float)
    K13 = np.array(full.K.subs(values).tolist(), dtype=float)
    a = [list(by).index(n) for n in kept]
    c = [list(by).index(n) for n in ("phi_x3", "phi_y3", "phi_z3")]
    K_schur = K13[np.ix_(a, a)] - K13[np.ix_(a, c)] @ np.linalg.solve(K13[np.ix_(c, c)], K13[np.ix_(c, a)])
    mats = arm.evaluate(theta[None, :], DEFAULT_PHYSICAL.as_dict())
    np.testing.assert_allclose(mats["M"][0], M13[np.ix_(a, a)], atol=1e-13)
    np.testing.assert_allclose(mats["K"][0], K_schur, rtol=1e-10, atol=1e-10 * np.abs(K_schur).max())
    # the rest of the massless directions are combinations (the report's adapted coordinates): M stays singular
    assert np.linalg.eigvalsh(mats["M"][0])[0] < 1e-12 * np.linalg.eigvalsh(mats["M"][0])[-1]


def test_configuration_dependent_C_in_the_batched_structure_bt_sweep(energy_arm):
    # C changes along q1 (M, K do not): the stacked-C kernel path must give, at q1 = 90°, the numbers
    # of a sweep with q1 fixed at 90° (one constant C)
    from flexred.reduction.sweep import sweep

    settings = dict(method="structure_bt", order=6, shift=5.0, horizon=0.5, progress=False)
    varying = sweep(energy_arm, grid={"q1": [0.0, 90.0], "q2": [30.0]}, **settings)
    fixed = sweep(energy_arm, grid={"q2": [30.0]}, fixed={"q1": 90.0}, **settings)
    assert varying.C.dims == ("q1", "q2", "output", "coordinate") and fixed.C.dims == ("output", "coordinate")
    for name in ("C_r", "step_error", "hsv", "A_r"):
        np.testing.assert_allclose(varying[name].sel(q1=90.0).values, fixed[name].values, rtol=1e-12, atol=1e-15)
    assert not np.allclose(varying.C_r.sel(q1=0.0).values, fixed.C_r.values)


def test_affine_terms_accept_sparse_element_matrices():
    import scipy.sparse

    t = sp.Symbol("t", real=True)
    K1 = scipy.sparse.csr_matrix(np.array([[1.0, -1.0], [-1.0, 1.0]]))
    arm = ArmModel.from_matrices(np.eye(2), [(1, K1), (sp.cos(t) ** 2, K1)], [[1.0], [0.0]], [[0.0, 1.0]], angles=[t])
    np.testing.assert_allclose(arm.second_order(theta_deg=[60.0]).K, 1.25 * K1.toarray())
