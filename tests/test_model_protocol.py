"""Every model a stage takes conforms to :class:`flexred.models.protocol.ParametricSecondOrder`.

For each one -- an own ArmModel (affine terms, a velocity sensor, Rayleigh or modal damping), the
report's arm as an ArmModel, the built-in generated models through ``resolve_model`` (radial,
tangential, coupled, full13), the finite-element arm and a ParametricROM -- the test checks
``isinstance`` AND calls every member, comparing shapes and values with the existing APIs:
``at(θ)`` against the wrapped object's own model at θ, bit for bit (the adapters add no
arithmetic), ``evaluate`` against the existing batched evaluators, and the affine form against
``evaluate`` at random configurations (relative 1e-12 of the matrix norm: the affine sum of
well-scaled coefficient matrices, as :data:`flexred.codegen.affine.RECONSTRUCTION_RTOL`).
"""

from __future__ import annotations

import numpy as np
import pytest
import sympy as sp

from flexred.errors import FlexredTypeError, FlexredValueError
from flexred.models.arm import ArmModel
from flexred.models import resolve_model
from flexred.models.protocol import OUTPUT_KINDS, ParametricSecondOrder

RNG = np.random.default_rng(15)


def own_arm(damping):
    """Two coordinates, angle ``q2``, one parameter ``m`` [kg], a tip position and a rate sensor."""
    q2 = sp.Symbol("q2", real=True)
    m = sp.Symbol("m", positive=True)
    M = sp.Matrix([[m * (2 + sp.cos(q2)), sp.Rational(1, 10)], [sp.Rational(1, 10), 1]])
    return ArmModel.from_matrices(
        M,
        [(1, np.diag([0.0, 40.0]))],
        [[1.0], [0.0]],
        [(1, [[1.0, 0.0]]), (sp.sin(q2), [[0.0, 0.5]])],
        angles=[q2],
        parameters={m: 1.5},
        coordinates=("q1", "w"),
        inputs=("tau",),
        outputs=("tip", "rate"),
        C_velocity=[[1.0, 0.0]],
        damping=damping,
        name="own_two_dof",
        units={"coordinates": ("rad", "m"), "inputs": "N m", "outputs": ("m", "rad/s"), "parameters": {"m": "kg"}},
    )


def small_rom():
    """A ParametricROM of the 1-element finite-element arm (Galerkin projection onto 4 coordinates)."""
    from flexred.reduction.parametric.box import AngleBox
    from flexred.reduction.parametric.rom import ParametricROM
    from flexred.reduction.algorithms.projection import project_second_order

    from flexred.models.examples.fe_arm import fe_arm

    full = resolve_model(fe_arm(1))
    affine = full.affine()
    V = np.eye(full.arm.n)[:, :4]
    red = project_second_order(
        V, M=affine.M, K=affine.K, D=affine.D, B=affine.B, C=affine.C, C_velocity=affine.C_velocity
    )
    box = AngleBox(names=affine.angle_names, lower=(-1.0, -1.0), upper=(1.0, 1.0), counts=(3, 3))
    return ParametricROM(
        basis=affine.basis,
        M=red.M,
        K=red.K,
        D=red.D,
        B=red.B,
        C=red.C,
        projection=V,
        box=box,
        n_rigid=0,
        coordinates=tuple(f"xi{i + 1}" for i in range(4)),
        inputs=affine.inputs,
        outputs=affine.outputs,
        shift=0.1,
        model="fe_arm(1), 4 coordinates",
    )


@pytest.fixture(scope="module")
def models():
    from flexred.models.examples.fe_arm import fe_arm
    from flexred.models.manipulator.arms import report_arm

    return {
        "own_rayleigh": own_arm({"rayleigh": (0.02, 0.001)}),
        "own_modal": own_arm({"modal": 0.01}),
        "report_radial": report_arm("radial"),
        "radial": resolve_model("radial"),
        "tangential": resolve_model("tangential"),
        "coupled": resolve_model("coupled"),
        "full13": resolve_model("full13"),
        "fe_arm": resolve_model(fe_arm(2, rayleigh=(0.1, 1e-4))),
        "rom": resolve_model(small_rom()),
    }


NAMES = ["own_rayleigh", "own_modal", "report_radial", "radial", "tangential", "coupled", "full13", "fe_arm", "rom"]


def _theta(model, count):
    """Configurations inside [-1, 1] rad (inside the ROM's box)."""
    return RNG.uniform(-1.0, 1.0, (count, len(model.angle_names)))


@pytest.mark.parametrize("name", NAMES)
def test_members_and_shapes(models, name):
    model = models[name]
    assert isinstance(model, ParametricSecondOrder)
    assert resolve_model(model) is model
    n, m, p_all = len(model.coordinates), len(model.inputs), len(model.outputs)
    assert isinstance(model.name, str) and model.name
    assert len(model.angle_units) == len(model.angle_names) and set(model.angle_units) == {"rad"}
    assert len(model.parameter_units) == len(model.parameter_names)
    assert (len(model.coordinate_units), len(model.input_units), len(model.output_units)) == (n, m, p_all)
    assert set(model.output_kinds) <= set(OUTPUT_KINDS) and len(model.output_kinds) == p_all
    assert list(model.output_kinds) == sorted(model.output_kinds, key=OUTPUT_KINDS.index)  # position first
    assert isinstance(model.time_unit, str)
    assert isinstance(model.source_hash, str) and len(model.source_hash) == 64
    assert all(" [" not in s for s in model.outputs + model.inputs + model.coordinates)  # bare names
    theta = _theta(model, 3)
    mats = model.evaluate(theta)
    p = model.output_kinds.count("position")
    assert mats["M"].shape == mats["K"].shape == (3, n, n) and mats["C"].shape == (3, p, n)
    if "D" in mats:
        assert mats["D"].shape == (3, n, n)
    if "C_velocity" in mats:
        assert mats["C_velocity"].shape == (3, model.output_kinds.count("velocity"), n)
    if name == "full13":  # M is singular (massless links): no SecondOrderModel, as before
        with pytest.raises(FlexredValueError):
            model.at(theta_rad=theta[0])
        return
    sys = model.at(theta_rad=theta[0])
    assert (sys.M.shape, sys.B.shape, sys.coordinates, sys.inputs, sys.outputs) == (
        (n, n),
        (n, m),
        model.coordinates,
        model.inputs,
        model.outputs,
    )
    one = model.evaluate(theta[:1])  # the same evaluation (one row: a batch may round differently in BLAS)
    assert np.array_equal(sys.M, one["M"][0]) and np.array_equal(sys.K, one["K"][0])
    assert np.abs(one["M"][0] - mats["M"][0]).max() <= 1e-14 * np.abs(mats["M"][0]).max()
    by_name = model.at(theta_deg=dict(zip(model.angle_names, np.rad2deg(theta[1]))))
    in_degrees = model.at(theta_deg=np.rad2deg(theta[1]))
    scale = np.abs(mats["M"][1]).max()  # degrees -> radians may round θ by an ulp
    assert np.array_equal(by_name.M, in_degrees.M) and np.abs(by_name.M - mats["M"][1]).max() <= 1e-13 * scale


@pytest.mark.parametrize("name", ["radial", "tangential", "coupled"])
def test_builtin_at_is_the_generated_second_order_model_bit_for_bit(models, name):
    from flexred import codegen
    from flexred.models.manipulator.parameters import DEFAULT_NORMALIZED

    model, generated = models[name], codegen.load(name)
    assert model.default_parameters() is DEFAULT_NORMALIZED
    theta = [0.3, -0.7, 1.1]
    ours, theirs = model.at(theta_rad=theta), generated.second_order(theta_rad=theta, params=DEFAULT_NORMALIZED)
    for label in ("M", "K", "B", "C"):
        assert np.array_equal(getattr(ours, label), getattr(theirs, label)), label
    M, K = generated.M_K_batch(np.array([theta]), DEFAULT_NORMALIZED)
    mats = model.evaluate([theta])
    assert np.array_equal(mats["M"], M) and np.array_equal(mats["K"], K)
    assert model.source_hash == generated.source_hash and model.parameter_units == ("1",) * 7


def test_builtin_units_are_the_report_arms(models):
    from flexred.models.manipulator.arms import report_arm

    arm = report_arm("radial")
    radial = models["radial"]
    assert (
        radial.coordinate_units,
        radial.input_units,
        radial.output_units,
        radial.parameter_units,
        radial.time_unit,
    ) == (arm.coordinate_units, arm.input_units, arm.output_units, arm.parameter_units, arm.time_unit)
    full13 = models["full13"]
    assert full13.time_unit == "s" and dict(zip(full13.parameter_names, full13.parameter_units))["J1"] == "kg m^2"
    assert full13.default_parameters().as_dict().keys() >= set(full13.parameter_names)


def test_report_arm_is_the_builtin_model(models):
    """The report's ArmModel evaluates the same matrices as the generated model (sympy vs casadi C)."""
    arm, radial = models["report_radial"], models["radial"]
    theta = _theta(radial, 4)
    a, b = arm.evaluate(theta), radial.evaluate(theta)
    for label in ("M", "K"):
        scale = np.abs(b[label]).max()
        assert np.abs(a[label] - b[label]).max() <= 1e-13 * scale, label
    assert arm.angle_names == radial.angle_names and arm.coordinates == radial.coordinates


def test_arm_at_is_its_second_order_model(models):
    arm = models["own_rayleigh"]
    ours, theirs = arm.at(theta_deg=[40.0]), arm.second_order(theta_deg=[40.0])
    for label in ("M", "K", "B", "C", "damping", "C_velocity"):
        assert np.array_equal(getattr(ours, label), getattr(theirs, label)), label
    assert arm.parameter_units == ("kg",) and arm.output_kinds == ("position", "velocity")
    assert arm.output_units == ("m", "rad/s") and arm.default_parameters() == {"m": 1.5}


def test_fe_arm_at_and_evaluate_are_its_matrices(models):
    fe = models["fe_arm"]
    theta = np.array([0.2, -0.6])
    ours, theirs = fe.at(theta_rad=theta), fe.arm.second_order(theta)
    for label in ("M", "K", "B", "C", "damping", "C_velocity", "C_acceleration"):
        assert np.array_equal(getattr(ours, label), getattr(theirs, label)), label
    mats, direct = fe.evaluate(theta[None, :]), fe.arm.matrices(theta)
    for label in ("M", "K", "D"):
        assert np.array_equal(mats[label][0], direct[label].toarray()), label
    assert fe.parameter_names == () and fe.default_parameters() is None
    with pytest.raises(FlexredValueError, match="no parameters"):
        fe.at(theta_rad=theta, params={"EI": 1.0})
    from flexred.models.examples.fe_arm import fe_arm

    assert fe.source_hash == resolve_model(fe_arm(2, rayleigh=(0.1, 1e-4))).source_hash
    assert fe.source_hash != resolve_model(fe_arm(2, rayleigh=(0.1, 2e-4))).source_hash


def test_rom_at_and_evaluate_are_its_matrices(models):
    rom_model = models["rom"]
    rom = rom_model.rom
    theta = np.array([0.4, -0.3])
    mats = rom.matrices(theta[None, :])
    sys = rom_model.at(theta_rad=theta)
    assert np.array_equal(sys.M, mats.M[0]) and np.array_equal(sys.K, mats.K[0])
    assert np.array_equal(sys.damping, mats.D[0]) and np.array_equal(sys.C, mats.C[0])
    # the first-order form equals the ROM's own state space (two routes to M_r^-1 K_r: conditioning-level agreement)
    ss_ours, ss_rom = sys.to_statespace(), rom.statespace(theta)
    for label in ("A", "B", "C"):
        X, Y = np.asarray(getattr(ss_ours, label)), np.asarray(getattr(ss_rom, label))
        tol = 1e-12 * np.linalg.cond(mats.M[0]) * max(np.abs(Y).max(), 1.0)
        assert np.abs(X - Y).max() <= tol, label
    assert rom_model.source_hash == rom.checksum()
    with pytest.raises(FlexredValueError):
        rom_model.at(theta_rad=[2.0, 0.0])  # outside the box, as ParametricROM.matrices


@pytest.mark.parametrize("name", ["own_rayleigh", "report_radial", "radial", "fe_arm", "rom"])
def test_affine_form_reproduces_evaluate(models, name):
    model = models[name]
    affine = model.affine()
    assert affine is not None and affine.angle_names == model.angle_names
    theta = _theta(model, 5)
    mats = model.evaluate(theta)
    M, K, D = affine.evaluate(theta)
    C = affine.C_at(theta)
    for label, ours in (("M", M), ("K", K), ("C", C)):
        scale = max(np.abs(mats[label]).max(), 1e-300)
        assert np.abs(ours - mats[label]).max() <= 1e-12 * scale, label
    if "D" in mats:
        assert np.abs(D - mats["D"]).max() <= 1e-12 * np.abs(mats["D"]).max()
    if name == "own_rayleigh":  # Rayleigh damping α M + β K is affine and enters D
        expected = 0.02 * mats["M"] + 0.001 * mats["K"]
        assert np.abs(D - expected).max() <= 1e-12 * np.abs(expected).max()
        assert np.abs(D[0] - model.at(theta_rad=theta[0]).damping).max() <= 1e-12 * np.abs(expected).max()
    if name == "rom":  # the ROM's own coefficients: the same sums
        assert np.array_equal(M, mats["M"]) and np.array_equal(K, mats["K"])


def test_modal_damping_and_non_trigonometric_arms_have_no_affine_form(models):
    assert models["own_modal"].affine() is None
    q = sp.Symbol("q", real=True)
    arm = ArmModel.from_matrices(sp.Matrix([[1 + q**2]]), [[1.0]], [[1.0]], [[1.0]], angles=[q])
    assert arm.affine() is None


def test_resolve_model_refuses_clearly():
    with pytest.raises(FlexredValueError, match="allowed: radial, tangential, coupled, full13, fe_arm"):
        resolve_model("radiall")
    with pytest.raises(FlexredTypeError) as info:
        resolve_model(np.zeros((500, 500)))
    assert len(str(info.value)) < 300 and "numpy.ndarray" in str(info.value)


def test_affine_decomposition_takes_an_arm_and_refuses_other_objects_in_one_line(models):
    """Before: ``affine_decomposition(arm, ...)`` raised a FlexredTypeError of thousands of characters
    (the arm's repr); now an arm goes through its affine terms, and the refusal names the type."""
    from flexred.codegen.affine import affine_decomposition

    arm = models["report_radial"]
    kept = affine_decomposition(arm, ["theta3"], None, fixed={"theta2": 0.5})
    assert kept.angle_names == ("theta3",)
    theta3 = np.array([[0.2], [-0.9]])
    full = np.column_stack([np.zeros(2), np.full(2, 0.5), theta3[:, 0]])
    M, K, _ = kept.evaluate(theta3)
    mats = arm.evaluate(full)
    assert np.abs(M - mats["M"]).max() <= 1e-12 * np.abs(mats["M"]).max()
    assert np.abs(K - mats["K"]).max() <= 1e-12 * np.abs(mats["K"]).max()
    # modal damping is not affine in θ: fitted (codegen.affine_arm), its error measured and reported
    fitted = affine_decomposition(models["own_modal"], ["q2"], None)
    assert (
        fitted.damping["kind"] == "modal"
        and not fitted.damping["exact"]
        and 0 < fitted.damping["relative_error"] <= 0.05
    )
    assert models["own_modal"].affine() is None  # the protocol's affine form is the exact one only
    with pytest.raises(FlexredValueError, match="expected distinct angles of the arm"):
        affine_decomposition(arm, ["q9"], None)
    with pytest.raises(FlexredTypeError) as info:
        affine_decomposition(np.zeros((300, 300)), ["theta3"], None)
    assert len(str(info.value)) < 200
