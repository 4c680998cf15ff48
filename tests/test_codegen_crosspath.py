"""Cross-path agreement: sympy (30-digit mpmath), casadi SX, compiled C and numpy give the same M, K.

Agreement is measured matrix-wise: ``max|X - X_ref| <= RTOL * max|X_ref|`` for each of M and K
at each configuration (entries that cancel to ~0 make an entry-wise relative error meaningless).
"""

from __future__ import annotations

import mpmath
import numpy as np
import pytest
import sympy as sp

from flexred import codegen
from flexred.codegen.toy import toy_model
from flexred.errors import (
    DimensionError,
    FlexredTypeError,
    FlexredValueError,
    NonFiniteError,
    ParameterError,
)

RTOL = 1e-12
#: models whose mass matrix is singular by construction (the 13-coordinate model: six massless tip rotations)
SINGULAR_MASS = {"full13"}
BACKENDS = ("casadi", "casadi-c", "numpy")
N_CONFIGS = 6


MODEL_NAMES = ["toy", *codegen.MODEL_NAMES]


def _symbolic(name: str):
    return toy_model() if name == "toy" else codegen.symbolic_model(name)


@pytest.fixture(scope="module")
def cache_root(tmp_path_factory):
    return tmp_path_factory.mktemp("crosspath-cache")


@pytest.fixture(scope="module", params=MODEL_NAMES)
def case(request, cache_root):
    """(symbolic model, {backend: GeneratedModel}, angles, params, reference M, reference K)."""
    model = _symbolic(request.param)
    generated = {b: codegen.from_symbolic(model, b, cache_dir=cache_root) for b in BACKENDS}
    rng = np.random.default_rng(20260 + MODEL_NAMES.index(request.param))
    angles = rng.uniform(-np.pi, np.pi, size=(N_CONFIGS, 3))
    params = rng.uniform(0.5, 2.0, size=len(model.parameters))  # positive: masses, lengths, stiffnesses
    symbols = list(model.angles) + list(model.parameters)
    with mpmath.workdps(30):
        f_M = sp.lambdify(symbols, model.M, modules="mpmath")
        f_K = sp.lambdify(symbols, model.K, modules="mpmath")
        args = [[mpmath.mpf(float(v)) for v in np.concatenate([a, params])] for a in angles]
        M_ref = np.array([np.array(f_M(*arg).tolist(), dtype=float) for arg in args])
        K_ref = np.array([np.array(f_K(*arg).tolist(), dtype=float) for arg in args])
    return model, generated, angles, params, M_ref, K_ref


def _matrixwise_error(X: np.ndarray, X_ref: np.ndarray) -> float:
    scale = np.abs(X_ref).max(axis=(1, 2))
    return float((np.abs(X - X_ref).max(axis=(1, 2)) / scale).max())


@pytest.mark.parametrize("backend", BACKENDS)
def test_backends_agree_with_sympy(case, backend):
    model, generated, angles, params, M_ref, K_ref = case
    M, K = generated[backend].M_K_batch(angles, params)
    assert generated[backend].backend == backend
    assert M.shape == K.shape == (N_CONFIGS, len(model.coordinates), len(model.coordinates))
    assert _matrixwise_error(M, M_ref) <= RTOL
    assert _matrixwise_error(K, K_ref) <= RTOL


def test_double_precision_lambdify_agrees(case):
    """The plain sympy lambdify path (the benchmark baseline) is a fourth, independent path."""
    model, generated, angles, params, M_ref, K_ref = case
    f = sp.lambdify(list(model.angles) + list(model.parameters), [model.M, model.K], modules="numpy")
    pairs = [f(*a, *params) for a in angles]
    assert _matrixwise_error(np.array([np.array(m, dtype=float) for m, _ in pairs]), M_ref) <= RTOL
    assert _matrixwise_error(np.array([np.array(k, dtype=float) for _, k in pairs]), K_ref) <= RTOL


@pytest.mark.parametrize("backend", BACKENDS)
def test_matrices_symmetric_and_mass_positive_definite(case, backend):
    model, generated, angles, params, M_ref, K_ref = case
    M, K = generated[backend].M_K_batch(angles, params)
    assert _matrixwise_error(M.transpose(0, 2, 1), M) <= 1e-14
    assert _matrixwise_error(K.transpose(0, 2, 1), K) <= 1e-14
    eigenvalues = np.linalg.eigvalsh(M)
    if model.name in SINGULAR_MASS:
        # positive semidefinite: massless links and point masses leave directions without inertia
        assert np.all(eigenvalues.min(axis=1) >= -1e-12 * np.abs(eigenvalues).max(axis=1))
    else:
        assert np.all(eigenvalues.min(axis=1) > 0)


@pytest.mark.parametrize("backend", BACKENDS)
def test_batch_equals_one_by_one_and_inputs_untouched(case, backend):
    model, generated, angles, params, M_ref, K_ref = case
    angles_copy, params_copy = angles.copy(), params.copy()
    M, K = generated[backend].M_K_batch(angles, params)
    for k in range(N_CONFIGS):
        M_k, K_k = generated[backend].M_K(angles[k], params)
        np.testing.assert_array_equal(M_k, M[k])
        np.testing.assert_array_equal(K_k, K[k])
    # a non-contiguous view of the angles gives the same numbers
    wide = np.zeros((N_CONFIGS, 6))
    wide[:, ::2] = angles
    M_view, _ = generated[backend].M_K_batch(wide[:, ::2], params)
    np.testing.assert_array_equal(M_view, M)
    np.testing.assert_array_equal(angles, angles_copy)
    np.testing.assert_array_equal(params, params_copy)


def test_parameter_mapping_equals_vector(case):
    model, generated, angles, params, M_ref, K_ref = case
    g = generated["casadi"]
    by_name = dict(zip(g.parameter_names, params.tolist()))
    M_map, K_map = g.M_K_batch(angles, by_name)
    M_vec, K_vec = g.M_K_batch(angles, params)
    np.testing.assert_array_equal(M_map, M_vec)
    np.testing.assert_array_equal(K_map, K_vec)
    assert g.parameter_names == tuple(str(s) for s in model.parameters)
    assert g.coordinates == tuple(model.coordinates)
    np.testing.assert_array_equal(g.B, model.B)
    np.testing.assert_array_equal(g.C, model.C)


# --- validation of user input -------------------------------------------------------------


@pytest.fixture(scope="module")
def toy(cache_root):
    return codegen.from_symbolic(toy_model(), "casadi", cache_dir=cache_root)


P_TOY = np.linspace(1.0, 2.0, 10)


@pytest.mark.parametrize(
    "angles, error, message",
    [
        (np.zeros(3), DimensionError, r"angles has shape \(3,\); expected \(N, 3\)"),
        (np.zeros((2, 2)), DimensionError, r"angles has shape \(2, 2\)"),
        (np.zeros((0, 3)), DimensionError, r"angles has shape \(0, 3\); expected \(N, 3\) with N >= 1"),
        (np.array([[0.0, np.nan, 0.0]]), NonFiniteError, r"angles\[0, 1\] = nan; all angles must be finite"),
        (np.array([[0.0, 0.0, np.inf]]), NonFiniteError, r"angles\[0, 2\] = inf"),
        ([["a", "b", "c"]], FlexredTypeError, "is not a numeric array"),
    ],
    ids=["1d", "wrong-columns", "empty", "nan", "inf", "strings"],
)
def test_bad_angles_raise(toy, angles, error, message):
    with pytest.raises(error, match=message):
        toy.M_K_batch(angles, P_TOY)


@pytest.mark.parametrize(
    "params, error, message",
    [
        (np.ones(9), ParameterError, r"params has shape \(9,\); expected \(10,\)"),
        (np.ones((1, 10)), ParameterError, r"params has shape \(1, 10\)"),
        ({"J1": 1.0}, ParameterError, r"lacks \['J2'"),
        (
            dict.fromkeys("J1 J2 J3 m2 m3 l2 l3 k2 k3 kc".split(), 1.0) | {"kc": "x"},
            FlexredTypeError,
            r"params\['kc'\] = 'x' is not a real number",
        ),
        (np.r_[np.ones(9), np.nan], NonFiniteError, r"non-finite values for \['kc'\]"),
        ("ten values", FlexredTypeError, "is neither a parameter set"),
        (np.r_[np.ones(5), -0.5, np.ones(4)], ParameterError, r"params\['l2'\] = -0.5 is negative; l2 must be .* > 0"),
        (np.r_[np.ones(8), 0.0, 1.0], ParameterError, r"params\['k3'\] = 0.0 is zero; k3 must be .* > 0"),
        (
            dict.fromkeys("J1 J2 J3 m2 m3 l2 l3 k2 k3 kc".split(), 1.0) | {"m2": -1.0},
            ParameterError,
            r"params\['m2'\] = -1.0 is negative",
        ),
        (
            dict.fromkeys("J1 J2 J3 m2 m3 l2 l3 k2 k3 kc".split(), 1.0) | {"k4": 1.0},
            ParameterError,
            r"params has unknown name\(s\) \['k4'\]; the model's parameters are \['J1'",
        ),
    ],
    ids=[
        "short",
        "2d",
        "missing-names",
        "not-a-number",
        "nan",
        "string",
        "negative",
        "zero",
        "negative-in-mapping",
        "unknown-name",
    ],
)
def test_bad_params_raise(toy, params, error, message):
    with pytest.raises(error, match=message):
        toy.M_K_batch(np.zeros((1, 3)), params)


def test_parameters_outside_the_domain_raise(toy):
    p = P_TOY.copy()
    p[7] = p[9] = 1e308  # k2 + kc cos²θ3 overflows: K[v2, v2] = inf although every value is finite and > 0
    with pytest.raises(NonFiniteError, match=r"K of model 'toy' is not finite at angles\[0\]"):
        toy.M_K_batch(np.zeros((1, 3)), p)


def test_every_backend_rejects_non_positive_parameters_before_evaluating(case):
    """Masses, inertias, lengths and stiffnesses (symbols declared positive) must be > 0, on every back end."""
    model, generated, angles, params, _, _ = case
    assert generated["casadi"].positive_parameters == tuple(str(s) for s in model.parameters)
    for backend in BACKENDS:
        for value, what in ((0.0, "zero"), (-1.0, "negative")):
            bad = params.copy()
            bad[-1] = value
            name = str(model.parameters[-1])
            with pytest.raises(ParameterError, match=rf"params\['{name}'\] = {value!r} is {what}"):
                generated[backend].M_K_batch(angles, bad)


def test_single_configuration_needs_three_angles(toy):
    with pytest.raises(DimensionError, match=r"angles has shape \(1, 3\); expected \(3,\)"):
        toy.M_K(np.zeros((1, 3)), P_TOY)


@pytest.mark.parametrize("backend", ["fortran", "", None, "CASADI"])
def test_unknown_backend_raises(backend):
    with pytest.raises(FlexredValueError, match="Unknown evaluation backend backend = .*; allowed: 'auto', 'casadi-c'"):
        codegen.from_symbolic(toy_model(), backend)


def test_unknown_model_name_raises():
    with pytest.raises(FlexredValueError, match="name = 'full12' is not a manipulator model; allowed: full13"):
        codegen.load("full12")


def test_from_symbolic_needs_a_symbolic_model():
    with pytest.raises(FlexredTypeError, match="expected a SymbolicModel"):
        codegen.from_symbolic("toy")


@pytest.mark.parametrize("backend", BACKENDS)
def test_second_order_model_at_one_configuration(case, backend):
    from flexred.models.second_order import SecondOrderModel

    model, generated, angles, params, M_ref, K_ref = case
    if model.name in SINGULAR_MASS:  # a SecondOrderModel needs a positive definite M
        with pytest.raises(FlexredValueError, match="M must be positive definite"):
            generated[backend].second_order(angles[0], params)
    else:
        linear = generated[backend].second_order(angles[0], params)
        assert isinstance(linear, SecondOrderModel)
        assert _matrixwise_error(linear.M[None], M_ref[:1]) <= RTOL
        assert _matrixwise_error(linear.K[None], K_ref[:1]) <= RTOL
        np.testing.assert_array_equal(linear.B, model.B)
        np.testing.assert_array_equal(linear.C, model.C)
        assert linear.coordinates == tuple(model.coordinates)
        assert linear.inputs == tuple(model.inputs) and linear.outputs == tuple(model.outputs)
        # the joint angles are rigid-body coordinates wherever K has zero rows and columns
        zero_rows = int(np.sum(np.all(K_ref[0] == 0.0, axis=1)))
        assert zero_rows >= 1 and linear.n_rigid >= zero_rows


@pytest.mark.parametrize("backend", BACKENDS)
def test_generated_model_pickles_by_reloading_from_the_cache(toy, cache_root, backend):
    import pickle

    model = codegen.from_symbolic(toy_model(), backend, cache_dir=cache_root)
    clone = pickle.loads(pickle.dumps(model))
    for attribute in ("name", "backend", "source_hash", "parameter_names", "coordinates", "inputs", "outputs"):
        assert getattr(clone, attribute) == getattr(model, attribute)
    np.testing.assert_array_equal(clone.B, model.B)
    angles = np.random.default_rng(5).uniform(-3, 3, size=(3, 3))
    for a, b in zip(clone.M_K_batch(angles, P_TOY), model.M_K_batch(angles, P_TOY)):
        np.testing.assert_array_equal(a, b)


def test_loading_cached_code_does_not_import_sympy(toy, cache_root):
    """Worker processes that unpickle a GeneratedModel need numpy and casadi only."""
    import pickle
    import subprocess
    import sys

    payload = pickle.dumps(codegen.from_symbolic(toy_model(), "casadi", cache_dir=cache_root))
    script = (
        "import pickle, sys, numpy as np\n"
        "m = pickle.loads(sys.stdin.buffer.read())\n"
        "M, K = m.M_K_batch(np.zeros((2, 3)), np.linspace(1.0, 2.0, 10))\n"
        "print(M.shape, 'sympy' in sys.modules)\n"
    )
    done = subprocess.run([sys.executable, "-c", script], input=payload, capture_output=True, check=True)
    assert done.stdout.decode().strip() == "(2, 5, 5) False"


@pytest.mark.parametrize("backend", ["casadi", "casadi-c"])
def test_batches_longer_than_a_chunk(cache_root, backend):
    """N spanning every chunk size of the casadi evaluator (twice each but the last)."""
    from flexred.codegen.evaluate import _CasadiEvaluator

    sizes = _CasadiEvaluator.CHUNKS
    N = 2 * sum(sizes) - 1
    boundaries, start = [], 0
    for size in sizes:  # first and last configuration of every chunk
        while N - start >= size:
            boundaries += [start, start + size - 1]
            start += size
    assert start == N and len(boundaries) == 2 * (2 * len(sizes) - 1)
    angles = np.random.default_rng(11).uniform(-np.pi, np.pi, size=(N, 3))
    model = codegen.from_symbolic(toy_model(), backend, cache_dir=cache_root)
    M, K = model.M_K_batch(angles, P_TOY)
    M_np, K_np = codegen.from_symbolic(toy_model(), "numpy", cache_dir=cache_root).M_K_batch(angles, P_TOY)
    assert _matrixwise_error(M, M_np) <= 1e-13 and _matrixwise_error(K, K_np) <= 1e-13
    for k in boundaries:
        M_k, K_k = model.M_K(angles[k], P_TOY)
        np.testing.assert_array_equal(M_k, M[k])
        np.testing.assert_array_equal(K_k, K[k])


# --- codegen.load of the manipulator models -------------------------------------------------


@pytest.mark.parametrize("name", codegen.MODEL_NAMES)
def test_source_hash_without_derivation_matches_the_derived_model(name, tmp_path):
    assert codegen.source_hash(name, tmp_path) == codegen.symbolic_model(name).source_hash
    assert codegen.source_hash(name, tmp_path) == codegen.symbolic_model(name).source_hash  # from the memo


@pytest.mark.parametrize("name", codegen.MODEL_NAMES)
def test_load_by_name_uses_the_entries_built_from_the_symbolic_model(name, case_dir_with_all):
    model = codegen.load(name, cache_dir=case_dir_with_all)
    assert model.backend == "casadi-c" and model.source_hash == codegen.symbolic_model(name).source_hash
    assert model.n == len(codegen.symbolic_model(name).coordinates)


@pytest.fixture(scope="module")
def case_dir_with_all(cache_root):
    for name in codegen.MODEL_NAMES:
        codegen.from_symbolic(codegen.symbolic_model(name), "casadi-c", cache_dir=cache_root)
    return cache_root


def test_warm_load_imports_no_sympy(case_dir_with_all):
    import subprocess
    import sys

    script = (
        "import sys, numpy as np, codegen\n"
        f"m = codegen.load('radial', cache_dir={str(case_dir_with_all)!r})\n"
        "M, K = m.M_K_batch(np.zeros((2, 3)), np.ones(7))\n"
        "print(m.backend, M.shape, 'sympy' in sys.modules)\n"
    )
    codegen.source_hash("radial", case_dir_with_all)  # the memo exists after a first load
    done = subprocess.run([sys.executable, "-c", script], capture_output=True, check=True, text=True)
    assert done.stdout.strip() == "casadi-c (2, 4, 4) False"


def test_a_wrong_memo_is_corrected_by_load(tmp_path):
    from flexred.codegen import cache

    true_hash = codegen.symbolic_model("radial").source_hash
    cache.remember_source_hash("radial", "0" * 64, tmp_path)
    model = codegen.load("radial", "casadi", cache_dir=tmp_path, compile=False)
    assert model.source_hash == true_hash
    assert codegen.source_hash("radial", tmp_path) == true_hash
    assert cache.entry_status("radial", true_hash, tmp_path, compiled=False) == "unchanged"


def test_parameter_sets_of_models_manipulator_are_accepted(case_dir_with_all):
    from flexred.models.manipulator import parameters
    from flexred.errors import ParameterError

    radial = codegen.load("radial", "casadi", cache_dir=case_dir_with_all)
    normalized = parameters.DEFAULT_NORMALIZED
    M_set, K_set = radial.M_K_batch(np.zeros((2, 3)), normalized)
    M_vec, K_vec = radial.M_K_batch(np.zeros((2, 3)), normalized.as_array(radial.parameter_names))
    np.testing.assert_array_equal(M_set, M_vec)
    np.testing.assert_array_equal(K_set, K_vec)
    with pytest.raises(ParameterError, match=r"lacks \['j1'.*normalize\(params\)"):
        radial.M_K_batch(np.zeros((2, 3)), parameters.DEFAULT_PHYSICAL)
    with pytest.raises(ParameterError, match=r"unknown name\(s\) \['Kt3'\]"):
        radial.M_K_batch(np.zeros((2, 3)), normalized.as_dict() | {"Kt3": 1.0})
    with pytest.raises(ParameterError, match=r"params\['kt'\] = -0.1 is negative"):
        radial.M_K_batch(np.zeros((2, 3)), normalized.as_dict() | {"kt": -0.1})
    full = codegen.load("full13", "casadi", cache_dir=case_dir_with_all)
    M_full, _ = full.M_K_batch(np.zeros((1, 3)), parameters.DEFAULT_PHYSICAL)
    assert M_full.shape == (1, 13, 13)
