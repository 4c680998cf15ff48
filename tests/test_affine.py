"""Exact affine decomposition of M(θ), K(θ) (codegen/affine.py): reconstruction against codegen."""

import numpy as np
import pytest

from flexred import codegen
from flexred.codegen.affine import AffineModel, TrigBasis, affine_decomposition
from flexred.errors import DimensionError, FlexredValueError
from flexred.models.manipulator.parameters import DEFAULT_NORMALIZED


@pytest.mark.parametrize(
    "name, angles", [("radial", ["theta3"]), ("tangential", ["theta2", "theta3"]), ("coupled", ["theta2", "theta3"])]
)
def test_reconstruction_matches_generated_functions(name, angles):
    """Σ f_k(θ) X_k equals the generated casadi M(θ), K(θ) (an independent path) to 1e-12."""
    model = affine_decomposition(name, angles, DEFAULT_NORMALIZED)
    gen = codegen.load(name, backend="casadi", compile=False)
    theta = np.random.default_rng(3).uniform(-np.pi, np.pi, size=(40, len(angles)))
    full = np.zeros((40, 3))
    for i, a in enumerate(angles):
        full[:, int(a[-1]) - 1] = theta[:, i]
    M, K = gen.M_K_batch(full, DEFAULT_NORMALIZED)
    Ma, Ka, Da = model.evaluate(theta)
    assert np.abs(Ma - M).max() <= 1e-12 * np.abs(M).max()
    assert np.abs(Ka - K).max() <= 1e-12 * np.abs(K).max()
    assert not Da.any()
    # sin² = 1 - cos² applied: no numerator has a sine power above 1
    assert model.basis.sin_powers.max() <= 1


def test_fixed_angle_is_substituted():
    model = affine_decomposition("tangential", ["theta3"], DEFAULT_NORMALIZED, fixed={"theta2": 0.7})
    gen = codegen.load("tangential", backend="casadi", compile=False)
    theta = np.linspace(-3, 3, 7)[:, None]
    full = np.column_stack([np.zeros(7), np.full(7, 0.7), theta[:, 0]])
    M, K = gen.M_K_batch(full, DEFAULT_NORMALIZED)
    Ma, Ka, _ = model.evaluate(theta)
    assert np.abs(Ma - M).max() <= 1e-12 * np.abs(M).max()
    assert np.abs(Ka - K).max() <= 1e-12 * np.abs(K).max()


def test_galerkin_is_term_by_term_projection():
    from flexred.reduction.algorithms.projection import project_second_order

    model = affine_decomposition("coupled", ["theta2", "theta3"], DEFAULT_NORMALIZED)
    V = np.linalg.qr(np.random.default_rng(0).standard_normal((7, 4)))[0]
    red = project_second_order(V, M=model.M, K=model.K)  # the affine terms X_k, projected term by term
    theta = np.array([[0.3, 1.1], [1.0, -2.0]])
    M, K, _ = model.evaluate(theta)
    f = model.basis(theta)
    Mr, Kr = (np.einsum("nk,kij->nij", f, X) for X in (red.M, red.K))
    np.testing.assert_allclose(Mr, V.T @ M @ V, rtol=0, atol=1e-13 * np.abs(M).max())
    np.testing.assert_allclose(Kr, V.T @ K @ V, rtol=0, atol=1e-13 * np.abs(K).max())


def test_casadi_coefficients_match_numpy():
    import casadi as ca

    model = affine_decomposition("tangential", ["theta2", "theta3"], DEFAULT_NORMALIZED)
    th = ca.SX.sym("theta", 2)
    f = ca.Function("f", [th], [model.basis.casadi(th)])
    theta = np.array([0.4, -1.3])
    np.testing.assert_allclose(np.array(f(theta)).ravel(), model.basis(theta)[0], rtol=1e-14, atol=1e-15)


def test_bad_input():
    with pytest.raises(FlexredValueError, match="theta9"):
        affine_decomposition("radial", ["theta9"], DEFAULT_NORMALIZED)
    with pytest.raises(FlexredValueError, match="fixed"):
        affine_decomposition("radial", ["theta3"], DEFAULT_NORMALIZED, fixed={"theta3": 1.0})
    model = affine_decomposition("radial", ["theta3"], DEFAULT_NORMALIZED)
    with pytest.raises(DimensionError, match="theta has shape"):
        model.evaluate(np.zeros((2, 2)))
