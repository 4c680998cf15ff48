"""The one Gramian module and the one Galerkin projection (reduction/algorithms/gramians.py, projection.py).

Every Gramian route agrees with the others on the same modal model (SB03OD factors, Bartels--Stewart,
the damped and undamped closed forms), and the projection keeps the arithmetic of the call sites it
replaced (bit for bit: the sweep, lpv and closedloop outputs did not move, see the commit message).
"""

from __future__ import annotations

import numpy as np
import pytest

from flexred.errors import DimensionError, StabilityError
from flexred.reduction.algorithms.gramians import (
    cholesky_gramian_factors,
    dense_gramians,
    lyapunov_solution,
    modal_gramians,
    psd_square_root,
    stacked_psd_factors,
    undamped_modal_gramians,
)
from flexred.reduction.algorithms.projection import project_matrix, project_second_order

SHIFT = 0.3


def _modal(seed: int, k: int = 4, m: int = 2, p: int = 3):
    rng = np.random.default_rng(seed)
    w2 = np.sort(np.concatenate([[0.0], rng.uniform(0.5, 40.0, k - 1)]))
    return w2, rng.standard_normal((k, m)), rng.standard_normal((p, k))


def _interleaved(w2, d, beta, gamma):
    """``A`` (2k, 2k), ``B``, ``C`` of ``η'' + d η' + w2 η = β u``, ``y = γ η``, state ``[η_1, η_1', ...]``."""
    k = w2.size
    A = np.zeros((2 * k, 2 * k))
    for i in range(k):
        A[2 * i, 2 * i + 1] = 1.0
        A[2 * i + 1, 2 * i] = -w2[i]
        A[2 * i + 1, 2 * i + 1] = -d[i]
    B = np.zeros((2 * k, beta.shape[1]))
    B[1::2] = beta
    C = np.zeros((gamma.shape[0], 2 * k))
    C[:, ::2] = gamma
    return A, B, C


@pytest.mark.parametrize("damped", [False, True])
def test_every_gramian_route_gives_the_same_gramians_of_a_modal_model(damped):
    """Closed forms (damped per pair, undamped batched), Bartels--Stewart and SB03OD factors agree (1e-12)."""
    w2, beta, gamma = _modal(3)
    d = np.full(w2.size, 0.04) if damped else np.zeros(w2.size)
    A, B, C = _interleaved(w2, d, beta, gamma)
    As = A - SHIFT * np.eye(A.shape[0])
    P, Q = dense_gramians(As, B, C)
    assert np.abs(As @ P + P @ As.T + B @ B.T).max() <= 1e-12 * np.abs(P).max()
    assert np.abs(As.T @ Q + Q @ As + C.T @ C).max() <= 1e-12 * np.abs(Q).max()
    assert np.array_equal(P, P.T) and np.array_equal(Q, Q.T)
    Pm, Qm = modal_gramians(w2, d, beta, C, SHIFT)
    np.testing.assert_allclose(Pm, P, rtol=0, atol=1e-12 * np.abs(P).max())
    np.testing.assert_allclose(Qm, Q, rtol=0, atol=1e-12 * np.abs(Q).max())
    if not damped:
        Pu, Qu = undamped_modal_gramians(w2[None], beta[None], gamma[None], SHIFT)
        np.testing.assert_allclose(Pu[0], P, rtol=0, atol=1e-12 * np.abs(P).max())
        np.testing.assert_allclose(Qu[0], Q, rtol=0, atol=1e-12 * np.abs(Q).max())
    Lc, Lo = cholesky_gramian_factors(As, B, C, shift=SHIFT)
    np.testing.assert_allclose(Lc @ Lc.T, P, rtol=0, atol=1e-12 * np.abs(P).max())
    np.testing.assert_allclose(Lo @ Lo.T, Q, rtol=0, atol=1e-12 * np.abs(Q).max())


def test_cholesky_factors_refuse_an_unshifted_rigid_mode():
    w2, beta, gamma = _modal(4)
    A, B, C = _interleaved(w2, np.zeros(w2.size), beta, gamma)
    with pytest.raises(StabilityError, match="asymptotically stable"):
        cholesky_gramian_factors(A, B, C)


def test_lyapunov_solution_is_the_closed_loop_covariance_equation():
    rng = np.random.default_rng(5)
    A = rng.standard_normal((5, 5)) - 4.0 * np.eye(5)
    F = rng.standard_normal((5, 2))
    X = lyapunov_solution(A, F)
    assert np.abs(A @ X + X @ A.T + F @ F.T).max() <= 1e-12 * np.abs(X).max()


def test_square_root_factors_reproduce_and_drop_null_directions():
    rng = np.random.default_rng(6)
    G = rng.standard_normal((5, 2))
    S = G @ G.T  # rank 2
    R = psd_square_root(S)
    assert R.shape == (5, 5)
    np.testing.assert_allclose(R @ R.T, S, rtol=0, atol=1e-13 * np.abs(S).max())
    low = psd_square_root(S, drop_rtol=1e-14)
    assert low.shape == (5, 2)
    np.testing.assert_allclose(low @ low.T, S, rtol=0, atol=1e-13 * np.abs(S).max())
    stack = np.stack([S + np.eye(5), S])  # positive definite, then singular: Cholesky, then eigh
    F = stacked_psd_factors(stack)
    np.testing.assert_allclose(F @ np.swapaxes(F, -1, -2), stack, rtol=0, atol=1e-12 * np.abs(stack).max())
    np.testing.assert_array_equal(F[0], np.linalg.cholesky(stack[0]))  # one model's factor alone


def test_projection_keeps_the_arithmetic_of_the_call_sites_it_replaced():
    """Bit for bit: ``sym(Wᵀ X W)`` (control/grid, parametric/local), ``Vᵀ V`` and ``(Vᵀ * ω²) V``
    (structure), ``Wᵀ B``, ``C W``; stacks of affine terms term by term."""
    rng = np.random.default_rng(7)
    n, r = 6, 3
    V = np.linalg.qr(rng.standard_normal((n, r)))[0]
    X = rng.standard_normal((n, n))
    X = X + X.T
    w2 = rng.uniform(0.0, 9.0, n)
    B, C = rng.standard_normal((n, 2)), rng.standard_normal((4, n))
    sym = lambda Y: (Y + Y.T) / 2  # noqa: E731
    red = project_second_order(V, M=X, K=w2, B=B, C=C)
    assert np.array_equal(red.M, sym(V.T @ X @ V))
    assert np.array_equal(red.K, sym((V.T * w2) @ V))
    assert np.array_equal(red.B, V.T @ B) and np.array_equal(red.C, C @ V)
    assert red.D is None and red.C_velocity is None
    assert np.array_equal(project_second_order(V, identity_mass=True).M, sym(V.T @ V))
    terms = np.stack([X, 2.0 * X + np.eye(n), -X])
    stacked = project_matrix(terms, V)
    for k in range(3):
        np.testing.assert_allclose(stacked[k], sym(V.T @ terms[k] @ V), rtol=0, atol=1e-14 * np.abs(terms[k]).max())


def test_petrov_galerkin_is_not_symmetrized_and_shapes_are_checked():
    rng = np.random.default_rng(8)
    V, W = rng.standard_normal((5, 2)), rng.standard_normal((5, 2))
    X = rng.standard_normal((5, 5))
    np.testing.assert_array_equal(project_matrix(X, V, W), W.T @ X @ V)
    with pytest.raises(DimensionError, match="W has shape"):
        project_second_order(V, M=X, W=W[:, :1])
    with pytest.raises(DimensionError, match="K has shape"):
        project_second_order(V, K=np.eye(4))
    with pytest.raises(DimensionError, match="C has shape"):
        project_second_order(V, C=np.ones((2, 4)))


@pytest.mark.slow  # ~4-12 s: the finite-element arm's local bases at two nodes (the aligned path had no test)
def test_aligned_interpolation_reproduces_the_local_galerkin_models_at_its_nodes():
    """parametric/interpolated projects the aligned local bases through algorithms/projection: at a grid node
    the interpolated model has the poles of the local Galerkin model there (basis-invariant; 1e-9 rel)."""
    from flexred.models.examples.fe_arm import fe_arm
    from flexred.models.resolve import resolve_model
    from flexred.reduction.parametric.box import AngleBox
    from flexred.reduction.parametric.interpolated import build_interpolated
    from flexred.reduction.parametric.local import galerkin_state_matrices, local_basis

    model = resolve_model(fe_arm(1)).affine()  # numeric affine terms (no sympy): 6 coordinates
    box = AngleBox.from_degrees({"theta1": (0, 0, 1), "theta2": (0, 90, 2)})
    rom = build_interpolated(model, box, 3, 0.2)
    for node in box.grid():
        A_interp = rom.state_matrices(node[None])[0][0]
        A_local = galerkin_state_matrices(model, node, local_basis(model, node, 3, 0.2).W)[0]
        poles_interp, poles_local = np.linalg.eigvals(A_interp), np.linalg.eigvals(A_local)
        scale = np.abs(poles_local).max()
        for part in (np.real, np.imag):  # undamped: a conjugate pair per mode, rigid poles at 0
            np.testing.assert_allclose(
                np.sort(part(poles_interp)), np.sort(part(poles_local)), rtol=0, atol=1e-9 * scale
            )
