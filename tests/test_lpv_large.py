"""The large-model path of reduction/parametric (n > LARGE_N): lowest modes, modal responses, grid errors."""

import json

import numpy as np
import pytest
import sympy as sp

from flexred.codegen.affine import affine_from_terms
from flexred.reduction.parametric.local import modal_response, relative_grid_error, statespace_response


@pytest.fixture(scope="module")
def chain():
    """A free-free chain of n masses and springs (one rigid mode), mass M0 + cos θ2 Mc (Mc ⪰ 0 small)."""
    return _chain(40)  # the functions work for any n; small keeps the reference (dense solves) and Lanczos cheap


def _chain(n):
    th = sp.symbols("theta1 theta2", real=True)
    K = np.diag(np.r_[1.0, 2.0 * np.ones(n - 2), 1.0]) * 400.0 - 400.0 * (np.eye(n, k=1) + np.eye(n, k=-1))
    M0 = np.diag(1.0 + 0.5 * np.linspace(0, 1, n))
    e = np.zeros(n)
    e[-1] = e[-2] = 1.0
    Mc = 0.2 * np.outer(e, e)
    B = np.zeros((n, 1))
    B[0, 0] = 1.0
    C = np.zeros((2, n))
    C[0, 0] = C[1, -1] = 1.0
    return affine_from_terms(
        ["theta2"],
        all_angles=th,
        M_terms=[(sp.Integer(1), M0), (sp.cos(th[1]), Mc)],
        K_terms=[(sp.Integer(1), K)],
        B=B,
        C_terms=[(sp.Integer(1), C)],
        coordinates=[f"q{i}" for i in range(n)],
        inputs=["u"],
        outputs=["y0", "y1"],
    )


def _direct(model, theta, s):
    M, K, _ = (x[0] for x in model.evaluate(np.array([[theta]])))
    C = model.C_at(np.array([[theta]]))[0]
    return np.array([C @ np.linalg.solve(z * z * M + K, model.B) for z in s])


def test_modal_response_matches_direct_solves(chain):
    """Modes + static correction of the rest converge to the direct solve as modes are added.

    Theory: the error is O(|s|²/ω²) of the omitted modes' contribution; 39 of 40 modes leave
    only the highest (ω ≈ 37), so at |s| <= 10 the error is below 1e-5 of the response.
    """
    s = 0.2 + 1j * np.array([0.0, 0.5, 3.0, 10.0])
    ref = _direct(chain, 0.7, s)
    errors = [
        np.abs(modal_response(chain, np.array([0.7]), n_rigid=1, count=c)(s) - ref).max() / np.abs(ref).max()
        for c in (10, 20, 39)
    ]
    assert errors[0] > errors[1] > errors[2]
    assert errors[2] <= 1e-5
    # at s = a (ω = 0) the static correction makes even 10 modes accurate
    s0 = np.array([0.2 + 0j])
    few = modal_response(chain, np.array([0.7]), n_rigid=1, count=10)
    ref0 = _direct(chain, 0.7, s0)
    assert np.abs(few(s0) - ref0).max() <= 1e-3 * np.abs(ref0).max()


def test_grid_error_of_exact_and_zero_models(chain):
    """The grid error of the full model against itself is ~0 and of a zero model exactly 1."""
    from flexred.reduction.parametric.local import full_state_matrices

    resp = modal_response(chain, np.array([0.3]), n_rigid=1, count=39)
    A, B, C, D = (x[0] for x in full_state_matrices(chain, np.array([[0.3]])))
    assert relative_grid_error(resp, (A, B, C, D), 0.2) <= 1e-5
    zero = (np.zeros((1, 1)), np.zeros((1, 1)), np.zeros((2, 1)), np.zeros((2, 1)))
    assert relative_grid_error(resp, zero, 0.2) == pytest.approx(1.0, abs=1e-12)
    s = np.array([0.2 + 1.0j])
    np.testing.assert_allclose(statespace_response(A, B, C, D, s), resp(s), rtol=1e-5)


def test_fe_arm_parametric_model():
    """The finite-element arm (stiff spectrum: frequency-grid errors) over θ2: structure and accuracy."""
    from flexred.reduction.parametric import AngleBox, build_parametric
    from flexred.reduction.parametric.build import model_for_box

    box = AngleBox.from_degrees({"theta2": (0.0, 180.0, 4)})
    model = model_for_box("fe_arm", box, {"n_elements": 4})
    built = build_parametric(model, box, order=8, n_check=3, n_validation=5, max_samples=2)
    rom, rep = built.rom, built.report
    assert rom.n_rigid == 2 and rom.outputs == ("theta1", "theta2", "tip1", "tip2")
    mats = rom.matrices(box.random(50, seed=3))
    assert np.linalg.eigvalsh(mats.M).min() > 0 and not mats.K[:, :2].any()
    assert np.all(np.isfinite(rep.parametric)) and rep.parametric_step is None
    assert rep.parametric.max() < rep.elementwise.max()


def test_damped_parametric_model(chain):
    """Rayleigh damping D(θ) = 0.01 M(θ) + 1e-3 K is projected too: poles in the closed left half plane."""
    from flexred.codegen.affine import AffineModel
    from flexred.reduction.parametric import AngleBox, build_parametric

    damped = AffineModel(
        basis=chain.basis,
        M=chain.M,
        K=chain.K,
        D=0.01 * chain.M + 1e-3 * chain.K,
        B=chain.B,
        C=chain.C,
        coordinates=chain.coordinates,
        inputs=chain.inputs,
        outputs=chain.outputs,
    )
    box = AngleBox.from_degrees({"theta2": (0.0, 90.0, 3)})
    built = build_parametric(damped, box, order=8, n_check=3, n_validation=4, max_samples=2, step_errors=False)
    rom = built.rom
    theta = box.random(20, seed=1)
    A = rom.state_matrices(theta)[0]
    poles = np.linalg.eigvals(A)
    assert poles.real.max() <= 1e-9 * np.abs(poles).max()
    mats = rom.matrices(theta)
    V = rom.projection
    M, K, D = damped.evaluate(theta)
    np.testing.assert_allclose(mats.D, np.einsum("ia,nij,jb->nab", V, D, V), atol=1e-12 * np.abs(D).max())
    assert np.isfinite(built.report.parametric).all()
    # n = 40 <= LARGE_N: the dense route keeps every mode, so the pre-truncation estimate does not apply
    assert built.report.summary()["error_estimate"]["applies"] is False
    # the first-order realization carries the damping: its response is C_r (s²M_r + s D_r + K_r)^-1 B_r
    # of the reduced matrices (one LU each; measured 6e-16 relative), and every flexible pole is
    # damped (Rayleigh: Re p = -(0.01 + 1e-3 ω²)/2 <= -0.005, measured -0.006; rigid poles 0, -0.01).
    # Kills ParametricROM.state_matrices dropping D (rom.py).
    A, B, C, Dss = rom.state_matrices(theta)
    for i in (0, 7, 19):
        for s in (0.2 + 1.0j, 0.2 + 10.0j):
            second_order = mats.C[i] @ np.linalg.solve(s * s * mats.M[i] + s * mats.D[i] + mats.K[i], mats.B[i])
            first_order = C[i] @ np.linalg.solve(s * np.eye(A.shape[1]) - A[i], B[i]) + Dss[i]
            np.testing.assert_allclose(first_order, second_order, rtol=1e-9, atol=1e-12 * np.abs(second_order).max())
    flexible = poles[np.abs(poles) > 0.05]
    assert flexible.real.max() < -0.004


def test_tol_path_returns_the_smallest_adequate_order():
    """With ``tol``, build_parametric returns the smallest order whose held-out error meets it.

    A 12-mass chain over θ2 in [0, 180] deg: the fixed-order builds give the max check error
    0.0222 (order 4), 0.0137 (6), 0.0094 (8), 0.0066 (10) (measured); so tol = 0.0115 must give
    order 8, and order 6 built on its own must miss it. Kills the tol path skipping the smallest
    adequate order (parametric/build.py)."""
    from flexred.reduction.parametric import AngleBox, build_parametric

    model = _chain(12)
    box = AngleBox.from_degrees({"theta2": (0.0, 180.0, 5)})
    options = dict(n_check=4, n_validation=4, step_errors=False)
    tol = 0.0115
    built = build_parametric(model, box, tol=tol, **options)
    assert 2 * built.rom.M.shape[1] == 8
    assert json.loads(built.rom.info)["history"][-1] <= tol
    below = build_parametric(model, box, order=6, **options)
    assert min(json.loads(below.rom.info)["history"]) > tol
    # the smallest allowed order (2 x 1 rigid + 2) when it is adequate
    assert 2 * build_parametric(model, box, tol=0.03, **options).rom.M.shape[1] == 4


def test_large_lowest_modes_find_repeated_eigenvalues():
    """Above 500 coordinates: 4 identical chains (every eigenvalue 4-fold) against dense eigh.

    The former single-vector Lanczos (eigsh) returns one vector per eigenspace of such a model.
    """
    import scipy.linalg as sla
    import scipy.sparse as sps

    from flexred.reduction.parametric.local import lowest_modes

    th = sp.symbols("theta1 theta2", real=True)
    n1 = 130
    chain = sps.diags([-np.ones(n1 - 1), np.r_[2.0 * np.ones(n1 - 1), 1.0], -np.ones(n1 - 1)], [-1, 0, 1])
    K = sps.block_diag([100.0 * chain] * 4).toarray()
    n = K.shape[0]
    model = affine_from_terms(
        ["theta2"],
        all_angles=th,
        M_terms=[(sp.Integer(1), np.eye(n))],
        K_terms=[(sp.Integer(1), K)],
        B=np.ones((n, 1)),
        C_terms=[(sp.Integer(1), np.ones((1, n)))],
        coordinates=[f"q{i}" for i in range(n)],
        inputs=["u"],
        outputs=["y"],
    )
    w2, Phi, _, _ = lowest_modes(model, np.array([0.3]), 24, 0)
    reference = sla.eigh(K, eigvals_only=True, subset_by_index=(0, 23))
    np.testing.assert_allclose(w2, reference, rtol=1e-10)
    np.testing.assert_allclose(Phi.T @ Phi, np.eye(24), atol=1e-12)
