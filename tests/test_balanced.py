"""Square-root balanced truncation of stable systems (reduction/reductors/balanced.py, balanced_truncation).

Reference values are independent computations: Gramians from scipy's Bartels-Stewart solver
(``scipy.linalg.solve_continuous_lyapunov``), Hankel singular values as ``sqrt(eig(P Q))``, and
SLICOT's own balanced truncation ``AB09AD`` (through slycot).
"""

from __future__ import annotations

import doctest
import importlib

import control
import numpy as np
import pytest
import scipy.linalg

from flexred.errors import StabilityError
from flexred.reduction import balanced_truncation
from flexred.reduction.reductors.balanced import balanced_truncation_arrays, gramian_factors, hankel_singular_values
from flexred.reduction.algorithms.metrics import shifted_hinf_error

SIZES = [(4, 1, 1), (8, 2, 3), (12, 3, 2), (16, 2, 2)]


def random_stable(n: int, m: int, p: int, seed: int, margin: float = 0.5):
    """Random asymptotically stable (A, B, C, D) with max Re(pole) = -margin."""
    rng = np.random.default_rng(seed)
    A = rng.standard_normal((n, n)) / np.sqrt(n)
    A -= (np.max(np.linalg.eigvals(A).real) + margin) * np.eye(n)
    return A, rng.standard_normal((n, m)), rng.standard_normal((p, n)), rng.standard_normal((p, m))


def gramians(A, B, C):
    """Controllability and observability Gramians by Bartels-Stewart (independent of SB03OD)."""
    P = scipy.linalg.solve_continuous_lyapunov(A, -B @ B.T)
    Q = scipy.linalg.solve_continuous_lyapunov(A.T, -C.T @ C)
    return P, Q


@pytest.mark.parametrize("n,m,p", SIZES)
def test_hankel_singular_values_match_eigenvalues_of_PQ(n, m, p):
    A, B, C, _ = random_stable(n, m, p, seed=n)
    hsv = hankel_singular_values(A, B, C)
    P, Q = gramians(A, B, C)
    reference = np.sort(np.sqrt(np.abs(np.linalg.eigvals(P @ Q))))[::-1]
    assert np.all(np.diff(hsv) <= 0.0), "descending"
    # sqrt(eig(PQ)) loses accuracy like eps * sigma_1^2 / sigma_i^2 for small sigma_i: compare
    # elementwise (1e-8 relative) where sigma_i >= 1e-3 sigma_1, and to 1e-8 sigma_1 everywhere.
    large = hsv >= 1e-3 * hsv[0]
    np.testing.assert_allclose(hsv[large], reference[large], rtol=1e-8, atol=0.0)
    np.testing.assert_allclose(hsv, reference, rtol=0.0, atol=1e-8 * hsv[0])


@pytest.mark.parametrize("n,m,p", SIZES)
def test_hankel_singular_values_match_slicot_ab09ad(n, m, p):
    from slycot import ab09ad

    A, B, C, D = random_stable(n, m, p, seed=100 + n)
    hsv = hankel_singular_values(A, B, C)
    *_, hsv_slicot = ab09ad("C", "B", "N", n, m, p, A.copy(), B.copy(), C.copy(), nr=n - 1, tol=0.0)
    np.testing.assert_allclose(hsv, hsv_slicot, rtol=1e-9, atol=1e-13 * hsv[0])


@pytest.mark.parametrize("n,m,p", SIZES)
def test_gramian_factors_satisfy_lyapunov_equations(n, m, p):
    A, B, C, _ = random_stable(n, m, p, seed=200 + n)
    factors = gramian_factors(A, B, C)
    P = factors.Lc @ factors.Lc.T
    Q = factors.Lo @ factors.Lo.T
    res_c = np.linalg.norm(A @ P + P @ A.T + B @ B.T) / np.linalg.norm(B @ B.T)
    res_o = np.linalg.norm(A.T @ Q + Q @ A + C.T @ C) / np.linalg.norm(C.T @ C)
    assert res_c < 1e-12 and res_o < 1e-12
    P_ref, Q_ref = gramians(A, B, C)
    np.testing.assert_allclose(P, P_ref, rtol=0.0, atol=1e-10 * np.linalg.norm(P_ref))
    np.testing.assert_allclose(Q, Q_ref, rtol=0.0, atol=1e-10 * np.linalg.norm(Q_ref))


@pytest.mark.parametrize("n,m,p", SIZES)
def test_balanced_realization_has_equal_diagonal_gramians(n, m, p):
    A, B, C, D = random_stable(n, m, p, seed=300 + n)
    out = balanced_truncation_arrays(A, B, C, D, 1, return_transform=True)
    T, T_inv = out.T, out.T_inv
    np.testing.assert_allclose(T_inv @ T, np.eye(n), rtol=0.0, atol=1e-9)
    Ab, Bb, Cb = T_inv @ A @ T, T_inv @ B, C @ T
    P, Q = gramians(Ab, Bb, Cb)
    sigma = np.diag(out.hankel_singular_values)
    scale = out.hankel_singular_values[0]
    np.testing.assert_allclose(P, sigma, rtol=0.0, atol=1e-10 * scale)
    np.testing.assert_allclose(Q, sigma, rtol=0.0, atol=1e-10 * scale)


@pytest.mark.parametrize("n,m,p", SIZES)
@pytest.mark.parametrize("fraction", [0.25, 0.5, 0.75])
def test_reduced_model_is_balanced_and_within_the_bound(n, m, p, fraction):
    A, B, C, D = random_stable(n, m, p, seed=400 + n)
    order = max(1, int(round(fraction * n)))
    out = balanced_truncation_arrays(A, B, C, D, order)
    hsv = out.hankel_singular_values
    P, Q = gramians(out.A, out.B, out.C)
    np.testing.assert_allclose(P, np.diag(hsv[:order]), rtol=0.0, atol=1e-10 * hsv[0])
    np.testing.assert_allclose(Q, np.diag(hsv[:order]), rtol=0.0, atol=1e-10 * hsv[0])
    error = shifted_hinf_error((A, B, C, D), (out.A, out.B, out.C, out.D), 0.0)
    assert out.error_bound == pytest.approx(2.0 * hsv[order:].sum(), rel=1e-15)
    # sigma_{r+1} <= ||G - G_r||_inf <= 2 sum_{i>r} sigma_i (AB13DD accuracy 1e-10)
    assert hsv[order] * (1 - 1e-8) <= error <= out.error_bound * (1 + 1e-8)
    np.testing.assert_array_equal(out.D, D)


@pytest.mark.parametrize("n,m,p", SIZES[:3])
def test_reduced_transfer_function_matches_slicot_ab09ad(n, m, p):
    """Balanced truncation is unique up to state sign changes when the sigma_i are distinct."""
    from slycot import ab09ad

    A, B, C, D = random_stable(n, m, p, seed=500 + n)
    order = n // 2
    out = balanced_truncation_arrays(A, B, C, D, order)
    nr, Ar, Br, Cr, _ = ab09ad("C", "B", "N", n, m, p, A.copy(), B.copy(), C.copy(), nr=order, tol=0.0)
    assert nr == order
    for s in (0.3j, 1.0 + 2.0j, 7.0j):
        ours = out.C @ np.linalg.solve(s * np.eye(order) - out.A, out.B)
        theirs = Cr[:, :nr] @ np.linalg.solve(s * np.eye(nr) - Ar[:nr, :nr], Br[:nr])
        np.testing.assert_allclose(ours, theirs, rtol=0.0, atol=1e-9 * np.abs(theirs).max())


def test_more_inputs_and_outputs_than_states():
    """SB03OD takes at most n right-hand-side columns; the factor is compressed by QR first."""
    A, B, C, D = random_stable(3, 5, 6, seed=7)
    hsv = hankel_singular_values(A, B, C)
    P, Q = gramians(A, B, C)
    reference = np.sort(np.sqrt(np.abs(np.linalg.eigvals(P @ Q))))[::-1]
    np.testing.assert_allclose(hsv, reference, rtol=1e-9)


def test_balanced_truncation_of_system_objects_and_inputs_unchanged():
    A, B, C, D = random_stable(10, 2, 2, seed=11)
    copies = [X.copy() for X in (A, B, C, D)]
    sys = control.ss(A, B, C, D)
    result = balanced_truncation(sys, 4)
    for X, X0 in zip((A, B, C, D), copies):
        np.testing.assert_array_equal(X, X0)
    np.testing.assert_array_equal(sys.A, A)
    assert result.method == "bt" and result.shift == 0.0 and result.order == 4
    assert isinstance(result.reduced, control.StateSpace) and result.reduced.nstates == 4
    assert result.transform is None
    np.testing.assert_array_equal(result.reduced.D, D)
    out = balanced_truncation_arrays(A, B, C, D, 4)
    np.testing.assert_allclose(result.reduced.A, out.A, rtol=0, atol=0)
    assert not result.hankel_singular_values.flags.writeable


def test_residual_check_raises_instead_of_returning_a_gramian():
    """With a zero tolerance no computed factor can pass: the check must raise, not return."""
    A, B, C, D = random_stable(6, 1, 1, seed=3)
    with pytest.raises(StabilityError, match="residual"):
        balanced_truncation_arrays(A, B, C, D, 2, lyapunov_rtol=0.0)


@pytest.mark.parametrize(
    "module",
    [
        "flexred.reduction.reductors.balanced",
        "flexred.reduction.reductors.shifted",
        "flexred.reduction.algorithms.metrics",
        "flexred.reduction.algorithms.projection",
        "flexred.reduction.reductors.methods",
        "flexred.reduction.result",
        "flexred.models.second_order",
    ],
)
def test_docstring_examples_run(module):
    result = doctest.testmod(importlib.import_module(module), optionflags=doctest.ELLIPSIS)
    assert result.failed == 0


@pytest.mark.parametrize("trans", ["T", "N"])
def test_private_sb03od_layer_matches_public_slycot_function(trans):
    """algorithms/gramians.py calls slycot's f2py layer for SB03OD; it must agree with slycot.sb03od."""
    from slycot import sb03od

    from flexred.reduction.algorithms.gramians import sb03od_factor

    A, B, C, _ = random_stable(7, 2, 3, seed=9)
    S, Z = scipy.linalg.schur(A, output="real")
    n = 7
    if trans == "T":
        padded = np.zeros((n, n))
        padded[:, :2] = B
        public, scale, _ = sb03od(n, 2, S.copy(), Z.copy(), padded, "C", fact="F", trans="T")
        ours = sb03od_factor(S, Z, B, "T", 0.0, A)
    else:
        padded = np.zeros((n, n))
        padded[:3] = C
        public, scale, _ = sb03od(n, 3, S.copy(), Z.copy(), padded, "C", fact="F", trans="N")
        ours = sb03od_factor(S, Z, C, "N", 0.0, A)
    assert scale == 1.0
    np.testing.assert_allclose(ours, public, rtol=0, atol=0)
    np.testing.assert_array_equal(np.tril(ours, -1), 0.0)


def test_hankel_singular_values_match_control_hsvd():
    """python-control's hsvd (Gramians by SLICOT SB03MD, then eigenvalues of W_c W_o)."""
    A, B, C, D = random_stable(6, 2, 2, seed=21)
    reference = control.hsvd(control.ss(A, B, C, D))
    np.testing.assert_allclose(hankel_singular_values(A, B, C), reference, rtol=1e-8)
