"""Scalable reductions of the finite-element arm (reduction/large.py).

References: dense computations of the same quantities (scipy.linalg.solve_continuous_lyapunov,
scipy.linalg.eigh, the first-order realization of the dense model) on models small enough for
them; tolerances relative.
"""

from __future__ import annotations

import numpy as np
import pytest
import scipy.linalg as sla
import scipy.sparse as sp

from flexred.models.errors import FlexredTypeError, FlexredValueError
from flexred.models.examples.fe_arm import fe_arm
from flexred.models.sparse_second_order import SparseSecondOrderModel
from flexred.reduction.large import (
    large_reduction,
    lowest_modes,
    modal_gramians,
    modal_shifted_balanced_truncation,
    shifted_frequency_error,
    sparse_frequency_response,
)

SHIFT = 2.0


def interleaved_modal_system(w2, d, beta, C):
    k = w2.size
    A = np.zeros((2 * k, 2 * k))
    B = np.zeros((2 * k, beta.shape[1]))
    for i in range(k):
        A[2 * i, 2 * i + 1] = 1.0
        A[2 * i + 1, 2 * i] = -w2[i]
        A[2 * i + 1, 2 * i + 1] = -d[i]
        B[2 * i + 1] = beta[i]
    return A, B, C


@pytest.mark.parametrize("damped", [False, True])
def test_closed_form_modal_gramians_solve_the_lyapunov_equations(damped):
    rng = np.random.default_rng(2)
    k = 7
    w2 = np.r_[0.0, 0.0, rng.uniform(1.0, 400.0, k - 2)]
    d = rng.uniform(0.0, 2.0, k) if damped else np.zeros(k)
    beta = rng.standard_normal((k, 2))
    C = rng.standard_normal((3, 2 * k))
    P, Q = modal_gramians(w2, d, beta, C, 0.3)
    A, B, C = interleaved_modal_system(w2, d, beta, C)
    As = A - 0.3 * np.eye(2 * k)
    np.testing.assert_allclose(P, sla.solve_continuous_lyapunov(As, -B @ B.T), rtol=1e-10, atol=1e-12 * np.abs(P).max())
    np.testing.assert_allclose(Q, sla.solve_continuous_lyapunov(As.T, -C.T @ C), rtol=1e-10, atol=1e-12 * np.abs(Q).max())


def test_sparse_lowest_modes_match_the_dense_eigenproblem():
    arm = fe_arm(120)  # n = 482: the shift-invert Lanczos path
    model = arm.sparse_model([0.2, 1.3])
    modes = lowest_modes(model, 20)
    # reference: Rayleigh quotients of the dense eigenvectors (the dense eigenvalues themselves are
    # only good to ~5e-7 here, M^-1 K being ill conditioned; the quotients are far more accurate)
    K, M = model.K.toarray(), model.M.toarray()
    _, vectors = sla.eigh(K, M, subset_by_index=(0, 19))
    quotients = np.einsum("ij,ik,kj->j", vectors, K, vectors) / np.einsum("ij,ik,kj->j", vectors, M, vectors)
    assert modes.n_rigid == 2
    np.testing.assert_array_equal(modes.omega_squared[:2], 0.0)
    np.testing.assert_allclose(modes.omega_squared[2:], quotients[2:], rtol=5e-8)
    Phi = modes.basis
    np.testing.assert_allclose(Phi.T @ (model.M @ Phi), np.eye(20), atol=1e-12)


def small_damped_model(seed: int = 0) -> SparseSecondOrderModel:
    from _structure_models import random_model  # tests/ is on sys.path under pytest

    dense = random_model(seed, n=12, n_rigid=2, m=2, p=3).with_modal_damping(0.05)
    return SparseSecondOrderModel(M=sp.csr_matrix(dense.M), K=sp.csr_matrix(dense.K), B=dense.B, C=dense.C,
                                  damping=sp.csr_matrix(dense.damping))


def test_all_modes_give_the_hankel_singular_values_of_the_full_model():
    model = small_damped_model()
    dense = model.to_dense()
    A, B, C, _ = dense.state_matrices()
    As = A - SHIFT * np.eye(A.shape[0])
    P = sla.solve_continuous_lyapunov(As, -B @ B.T)
    Q = sla.solve_continuous_lyapunov(As.T, -C.T @ C)
    reference = np.sort(np.sqrt(np.abs(np.linalg.eigvals(P @ Q))))[::-1]
    full = modal_shifted_balanced_truncation(model, 8, SHIFT, n_modes=model.n)
    hsv = full.result.hankel_singular_values
    np.testing.assert_allclose(hsv[:8], reference[:8], rtol=1e-6)
    grid = np.linspace(0.0, 30.0, 301)
    assert shifted_frequency_error(model, full.result.reduced, SHIFT, grid) <= full.result.error_bound


def test_fewer_modes_cost_little_accuracy_on_the_fe_arm():
    model = fe_arm(30, rayleigh=(0.0, 1e-4)).sparse_model([0.0, 1.0])  # n = 122
    grid = np.unique(np.r_[0.0, np.geomspace(1.0, 1e4, 200)])
    errors = {k: shifted_frequency_error(model, modal_shifted_balanced_truncation(model, 16, SHIFT, n_modes=k)
                                         .result.reduced, SHIFT, grid) for k in (40, model.n)}
    assert errors[40] <= 1.2 * errors[model.n]


def test_frequency_response_matches_the_dense_realization():
    arm = fe_arm(6, rayleigh=(0.01, 1e-4))
    model = arm.sparse_model([0.0, 0.8])
    sys = model.to_dense().to_statespace()
    s_values = [0.5j, 2.0 + 30.0j, 400.0j]
    G = sparse_frequency_response(model, s_values)
    for s, Gs in zip(s_values, G):
        # the dense first-order realization (M^-1 K, cond ~1e8 here) is the less accurate side
        np.testing.assert_allclose(Gs, np.asarray(sys(s)).reshape(Gs.shape), rtol=1e-6, atol=1e-12 * np.abs(Gs).max())


def test_large_route_with_the_structure_preserving_method_keeps_rigid_modes_and_stability():
    arm = fe_arm(100, rayleigh=(0.0, 1e-4))  # n = 402
    model = arm.sparse_model([0.0, 1.0])
    out = large_reduction(model, 12, SHIFT, method="structure_bt", n_modes=30)
    reduced = out.result.reduced
    poles = np.linalg.eigvals(reduced.A)
    assert np.count_nonzero(np.abs(poles) <= 1e-9) == 4  # two rigid double poles, exact
    assert poles.real.max() <= 1e-12
    assert reduced.output_labels == list(model.outputs)


@pytest.mark.parametrize(
    "call,error,pattern",
    [
        (lambda m: lowest_modes(m.to_dense(), 4), FlexredTypeError, "SparseSecondOrderModel"),
        (lambda m: lowest_modes(m, 4, sigma=1.0), FlexredValueError, "sigma must be < 0"),
        (lambda m: lowest_modes(m, m.n + 1), FlexredValueError, "n_modes must be in"),
        (lambda m: modal_shifted_balanced_truncation(m, 4, -1.0), FlexredValueError, "shift must be >= 0"),
        (lambda m: modal_shifted_balanced_truncation(m, 4, 0.0), FlexredValueError, "shift=0 needs every mode damped"),
        (lambda m: large_reduction(m, 4, SHIFT, method="nope"), FlexredValueError, "unknown reduction method"),
    ],
)
def test_bad_input(call, error, pattern):
    with pytest.raises(error, match=pattern):
        call(small_damped_model())
