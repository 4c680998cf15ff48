"""Finite-element two-link arm (models/examples/fe_arm.py): assembly invariants and closed forms.

References: rigid-body inertias from the geometry (integrals of ρA r² along the links, point
masses), and the clamped-free Euler–Bernoulli beam eigenvalues β_k L = 1.87510407, 4.69409113,
7.85475744 (roots of 1 + cos βL cosh βL = 0, computed here with brentq). The Exudyn cross-check
is in tests/test_fe_arm_exudyn.py.
"""

from __future__ import annotations

import numpy as np
import pytest
import scipy.linalg as sla
import scipy.optimize
import sympy

from flexred.errors import DimensionError, FlexredError, FlexredTypeError, FlexredValueError
from flexred.models.examples.fe_arm import FEArmParameters, fe_arm


def rigid_inertias(par: FEArmParameters, theta2: float) -> np.ndarray:
    """2 x 2 rigid-body mass matrix in (theta1, theta2) from the geometry."""
    L1, L2 = par.L1, par.L2
    link2_about_elbow = par.J2 + par.rhoA2 * L2**3 / 3 + par.m_payload * L2**2 + par.J_payload
    coupling = L1 * np.cos(theta2) * (par.rhoA2 * L2**2 / 2 + par.m_payload * L2)
    m11 = (
        par.J1
        + par.rhoA1 * L1**3 / 3
        + (par.rhoA2 * L2 + par.m_joint + par.m_payload) * L1**2
        + link2_about_elbow
        + 2 * coupling
    )
    m12 = link2_about_elbow + coupling
    return np.array([[m11, m12], [m12, link2_about_elbow]])


@pytest.mark.parametrize("theta2", [0.0, 0.7, 2.0, -2.9])
def test_rigid_body_inertia_matches_the_geometry(theta2):
    arm = fe_arm(6)
    mats = arm.matrices([0.3, theta2])
    M = mats["M"].toarray()
    np.testing.assert_allclose(M[:2, :2], rigid_inertias(arm.parameters, theta2), rtol=1e-13)


def test_structure_symmetric_definite_two_rigid_modes_and_affine_form():
    arm = fe_arm(8, rayleigh=(0.1, 1e-3))
    theta = np.array([0.4, 1.1])
    mats = arm.matrices(theta)
    M, K, D = (mats[k].toarray() for k in ("M", "K", "D"))
    for X in (M, K, D):
        np.testing.assert_array_equal(X, X.T)
    assert np.linalg.eigvalsh(M)[0] > 0
    eig_K = np.linalg.eigvalsh(K)
    assert np.count_nonzero(np.abs(eig_K) <= 1e-9 * eig_K.max()) == 2
    np.testing.assert_array_equal(K[:2], 0.0)  # angles: the null space of K
    M0, Mc = (X.toarray() for _, X in arm.M_terms)
    np.testing.assert_allclose(M, M0 + np.cos(theta[1]) * Mc, rtol=0, atol=1e-15 * np.abs(M).max())
    np.testing.assert_allclose(D, 0.1 * M + 1e-3 * K, rtol=1e-14, atol=1e-15 * np.abs(D).max())
    assert all(f.free_symbols <= set(arm.angles) for terms in (arm.M_terms, arm.C_terms) for f, _ in terms)
    model = arm.second_order(theta)
    assert model.n_rigid == 2 and model.n == 2 + 4 * 8 and model.is_damped
    assert model.output_kinds == ("position",) * 4 + ("velocity",) * 2 + ("acceleration",)


def test_link_alone_is_a_clamped_free_beam():
    par = FEArmParameters(m_payload=0.0, J_payload=0.0)
    N = 40  # Hermite elements: frequency error O(h^4), about 1e-6 for the third mode here
    arm = fe_arm(N, par)
    mats = arm.matrices([0.0, 0.0])
    link2 = slice(2 + 2 * N, 2 + 4 * N)  # joints and link 1 held: link 2 is a cantilever
    M, K = mats["M"].toarray()[link2, link2], mats["K"].toarray()[link2, link2]
    omega = np.sqrt(sla.eigh(K, M, eigvals_only=True)[:3])
    roots = [scipy.optimize.brentq(lambda b: 1 + np.cos(b) * np.cosh(b), lo, hi) for lo, hi in ((1, 3), (4, 6), (7, 9))]
    expected = np.array(roots) ** 2 * np.sqrt(par.EI2 / (par.rhoA2 * par.L2**4))
    np.testing.assert_allclose(omega, expected, rtol=2e-6)


def test_tip_outputs_of_a_rigid_motion():
    arm = fe_arm(5)
    par = arm.parameters
    theta2 = 0.6
    C = arm.matrices([0.0, theta2])["C"]
    q = np.zeros(arm.n)
    q[0] = 1e-3  # small rigid rotation of joint 1: the tip of link 2 moves r x δθ
    y = C @ q
    np.testing.assert_allclose(y[:3], [1e-3, 0.0, par.L1 * 1e-3], rtol=1e-14)
    np.testing.assert_allclose(y[3], 1e-3 * (par.L1 * np.cos(theta2) + par.L2), rtol=1e-14)


@pytest.mark.parametrize("theta2", [0.6, 2.0, -1.2])
def test_tip_acceleration_is_the_second_derivative_of_the_tip_position(theta2):
    """``acc_tip2`` (C_acceleration) at three elbow angles (cos θ2 > 0 and < 0): (1) a rigid angular
    acceleration of joint 1 accelerates the tip of link 2 by ``(L1 cos θ2 + L2) θ1''`` and one of the
    elbow by ``L2 θ2''`` (geometry, as the position test above); (2) the accelerometer measures the
    second derivative of ``tip2`` (linear kinematics at the frozen θ2), so its row is the ``tip2``
    row, deflection entries included. Kills the acceleration output losing its cos θ2 term
    (examples/fe_arm.py). The whole acceleration channel of the first-order realization is checked
    against a 40-digit reference in tests/test_fe_arm_large.py."""
    arm = fe_arm(5, rayleigh=(0.01, 1e-4))
    par = arm.parameters
    mats = arm.matrices([0.0, theta2])
    C_acc = np.asarray(mats["C_acceleration"])
    assert C_acc.shape == (1, arm.n)
    assert C_acc[0, 0] == pytest.approx(par.L1 * np.cos(theta2) + par.L2, rel=1e-14)
    assert C_acc[0, 1] == pytest.approx(par.L2, rel=1e-14)
    tip2 = list(arm.second_order([0.0, theta2]).outputs).index("tip2")
    np.testing.assert_allclose(C_acc[0], np.asarray(mats["C"])[tip2], rtol=1e-15, atol=0)


def test_large_mesh_assembles_sparse():
    arm = fe_arm(500)
    assert arm.n == 2002
    mats = arm.matrices([0.0, 1.0])
    assert mats["M"].nnz < 40 * arm.n and mats["K"].nnz < 10 * arm.n


@pytest.mark.parametrize(
    "call,error,pattern",
    [
        (lambda: fe_arm(0), FlexredValueError, "n_elements must be an integer >= 1"),
        (lambda: fe_arm(2.5), FlexredTypeError, "n_elements"),
        (lambda: fe_arm(3, rayleigh=(-0.1, 0.0)), FlexredValueError, "alpha >= 0"),
        (lambda: fe_arm(3, parameters=dict(L1=1.0)), FlexredTypeError, "FEArmParameters"),
        (lambda: FEArmParameters(EI1=-1.0), FlexredValueError, "EI1 must be > 0"),
        (lambda: FEArmParameters(m_payload=-1.0), FlexredValueError, "m_payload must be >= 0"),
        (lambda: fe_arm(3).matrices([0.0, 0.0, 0.0]), DimensionError, r"theta must have shape \(2,\)"),
    ],
)
def test_bad_input(call, error, pattern):
    with pytest.raises(error, match=pattern) as info:
        call()
    assert isinstance(info.value, FlexredError)
