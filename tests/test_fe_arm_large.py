"""Scalable reductions of the finite-element arm (reduction/reductors/large.py).

References: dense computations of the same quantities (scipy.linalg.solve_continuous_lyapunov,
scipy.linalg.eigh, the first-order realization of the dense model) on models small enough for
them; tolerances relative.
"""

from __future__ import annotations

import numpy as np
import pytest
import scipy.linalg as sla
import scipy.sparse as sp

from flexred.errors import FlexredTypeError, FlexredValueError
from flexred.models.examples.fe_arm import fe_arm
from flexred.models.sparse_second_order import SparseSecondOrderModel
from flexred.reduction.algorithms.gramians import modal_gramians
from flexred.reduction.reductors.large import (
    large_reduction,
    lowest_modes,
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
    np.testing.assert_allclose(
        Q, sla.solve_continuous_lyapunov(As.T, -C.T @ C), rtol=1e-10, atol=1e-12 * np.abs(Q).max()
    )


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
    return SparseSecondOrderModel(
        M=sp.csr_matrix(dense.M), K=sp.csr_matrix(dense.K), B=dense.B, C=dense.C, damping=sp.csr_matrix(dense.damping)
    )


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
    errors = {
        k: shifted_frequency_error(
            model, modal_shifted_balanced_truncation(model, 16, SHIFT, n_modes=k).result.reduced, SHIFT, grid
        )
        for k in (40, model.n)
    }
    assert errors[40] <= 1.2 * errors[model.n]


def _resolvent_reference(M, D, K, B, s, dps=40):
    """``(s^2 M + s D + K)^{-1} B`` in 40-digit arithmetic (mpmath), rounded once to double."""
    import mpmath

    with mpmath.workdps(dps):
        sm = mpmath.mpc(s)
        Z = sm * sm * mpmath.matrix(M.tolist()) + sm * mpmath.matrix(D.tolist()) + mpmath.matrix(K.tolist())
        cols = [mpmath.lu_solve(Z, mpmath.matrix(B[:, j].tolist())) for j in range(B.shape[1])]
        return np.array([[complex(v) for v in col] for col in cols]).T


def test_frequency_response_matches_the_dense_realization():
    """Both routes against a 40-digit solve of the second-order resolvent, each at the forward-error
    bound of its own conditioning.

    Before: sparse vs dense at rtol 1e-6; failed under OPENBLAS_CORETYPE=Prescott (1.05e-6): the dense
    first-order realization (``M^-1 K``, ``cond(sI - A)`` up to 1.3e11 here) carries errors up to
    ``cond(sI - A) eps`` (~3e-5 of an output row's scale), measured 1.0e-6 (Prescott) and 4.8e-7
    (Haswell/default) on the small tip2 row at s = 400j. Now each output row i is compared with the
    reference at ``cond * eps * ||C_i|| ||x||`` (a backward-stable solve's forward-error bound; the norm
    factors make it a bound for rows smaller than the largest): the sparse route with
    ``cond(s^2 M + s D + K)`` (<= 1e7; measured errors ~1e-12, bound ~1e-9 relative) and the dense one with
    ``cond(sI - A)``. The reference itself is exact to ~1e-16 relative.
    """
    arm = fe_arm(6, rayleigh=(0.01, 1e-4))
    model = arm.sparse_model([0.0, 0.8])
    sys = model.to_dense().to_statespace()
    A, Css = np.asarray(sys.A), np.asarray(sys.C)
    M, D, K = (x.toarray() for x in (model.M, model.damping, model.K))
    B = np.asarray(model.B)
    C_pos, C_vel, C_acc = (np.asarray(x) for x in (model.C, model.C_velocity, model.C_acceleration))
    eps = np.finfo(float).eps
    s_values = [0.5j, 2.0 + 30.0j, 400.0j]
    G = sparse_frequency_response(model, s_values)
    for s, Gs in zip(s_values, G):
        X = _resolvent_reference(M, D, K, B, s)
        reference = np.vstack([C_pos @ X, s * (C_vel @ X), s * s * (C_acc @ X)])
        # sparse route: X = Z^-1 B, rows C X, s C_v X, s^2 C_a X
        C_rows = np.vstack([C_pos, abs(s) * C_vel, abs(s) ** 2 * C_acc])
        bound = np.linalg.cond(s * s * M + s * D + K) * eps * np.linalg.norm(C_rows, axis=1) * np.linalg.norm(X)
        assert np.all(np.abs(Gs - reference).max(axis=1) <= bound), (s, np.abs(Gs - reference).max(axis=1), bound)
        # dense first-order route: state x = [X; s X], G = C_ss x + D_ss
        Gd = np.asarray(sys(s)).reshape(Gs.shape)
        state = np.vstack([X, s * X])
        bound = np.linalg.cond(s * np.eye(A.shape[0]) - A) * eps * np.linalg.norm(Css, axis=1) * np.linalg.norm(state)
        assert np.all(np.abs(Gd - reference).max(axis=1) <= bound), (s, np.abs(Gd - reference).max(axis=1), bound)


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
