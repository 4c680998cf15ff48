"""Tests of models.one_link: the pinned-free beam of Example 1, its roots and its N-mode models.

Reference values are independent computations: mpmath root finding at 30 digits, the sympy
derivation of the boundary-value problem, numerical quadrature of the mode shapes, and the
python-control poles/zeros of the realizations.
"""

from __future__ import annotations

import math

import mpmath
import numpy as np
import pytest

from flexred.errors import DimensionError, FlexredTypeError, FlexredValueError, NonFiniteError
from flexred.models.one_link import (
    MAX_POLYNOMIAL_ORDER,
    ModalModel,
    OneLinkArm,
    PoleZeroModel,
    pinned_free_roots,
    pole_equation,
    report_tenth_order_model,
    symbolic_tip_transfer_function,
    tip_zero_roots,
    zero_equation,
)

EPS = np.finfo(float).eps
N_LARGE = 300


# ----------------------------------------------------------------------------- roots


def test_first_roots_agree_with_mpmath_at_30_digits():
    mpmath.mp.dps = 30
    lam = pinned_free_roots(5)
    c = tip_zero_roots(5)
    for k in range(5):
        ref_pole = mpmath.findroot(lambda x: mpmath.tan(x) - mpmath.tanh(x), (k + 1.25) * math.pi - 1e-3)
        ref_zero = mpmath.findroot(lambda x: mpmath.tan(x) + mpmath.tanh(x), (k + 0.75) * math.pi + 1e-3)
        assert abs(lam[k] - float(ref_pole)) <= 2 * EPS * lam[k]
        assert abs(c[k] - float(ref_zero)) <= 2 * EPS * c[k]


@pytest.mark.parametrize("roots, equation", [(pinned_free_roots, pole_equation), (tip_zero_roots, zero_equation)])
def test_large_n_residual_monotone(roots, equation):
    x = roots(N_LARGE)
    assert x.shape == (N_LARGE,)
    # |d equation / dx| ~ sqrt(2): the residual is the absolute root error, limited by rounding of x
    assert np.all(np.abs(equation(x)) <= 4 * EPS * np.maximum(1.0, x))
    assert np.all(np.diff(x) > 0)


def test_large_n_asymptotics_and_spacing():
    n = np.arange(1, N_LARGE + 1)
    lam = pinned_free_roots(N_LARGE)
    c = tip_zero_roots(N_LARGE)
    # lambda_n = (n + 1/4) pi - arctan(exp(-2 lambda_n)), c_n = (n - 1/4) pi + arctan(exp(-2 c_n))
    assert np.all(np.abs(lam - (n + 0.25) * np.pi) <= np.exp(-2 * lam) + 4 * EPS * lam)
    assert np.all(np.abs(c - (n - 0.25) * np.pi) <= np.exp(-2 * c) + 4 * EPS * c)
    assert np.all(lam - (n + 0.25) * np.pi <= 0.0) and np.all(c - (n - 0.25) * np.pi >= 0.0)
    # spacing pi up to exponentially small corrections
    assert np.all(np.abs(np.diff(lam) - np.pi) <= 2 * np.exp(-2 * lam[:-1]) + 8 * EPS * lam[1:])
    assert np.all(np.abs(np.diff(c) - np.pi) <= 2 * np.exp(-2 * c[:-1]) + 8 * EPS * c[1:])
    # zeros interlace with the poles: c_n < lambda_n < c_{n+1}
    assert np.all(c < lam) and np.all(lam[:-1] < c[1:])


def test_zero_values_spacing_sqrt2_pi():
    arm = OneLinkArm()
    sigma = arm.zeros(N_LARGE)
    spacing = np.diff(np.sqrt(sigma))  # sqrt(sigma_n) = sqrt(2) c_n
    assert np.all(np.abs(spacing[10:] - math.sqrt(2) * math.pi) <= 1e-11 * np.sqrt(sigma[11:]))


@pytest.mark.parametrize("bad", [0, -3])
def test_roots_reject_bad_count_value(bad):
    with pytest.raises(FlexredValueError, match="count"):
        pinned_free_roots(bad)
    with pytest.raises(FlexredValueError, match="count"):
        tip_zero_roots(bad)


@pytest.mark.parametrize("bad", [2.0, "3", True, None])
def test_roots_reject_bad_count_type(bad):
    with pytest.raises(FlexredTypeError, match="count"):
        pinned_free_roots(bad)


# ----------------------------------------------------------------------------- derivation


def test_symbolic_derivation_gives_the_stated_equations():
    import sympy as sp

    d = symbolic_tip_transfer_function()
    mu, l, ei = d.mu, d.length, d.flexural_rigidity
    expected = (sp.sin(mu * l) + sp.sinh(mu * l)) / (
        ei * mu**2 * (sp.cos(mu * l) * sp.sinh(mu * l) - sp.sin(mu * l) * sp.cosh(mu * l))
    )
    assert sp.simplify(d.transfer_function - expected) == 0
    # at real s, mu l = c (1 + j): numerator = (1 + j)(sinh c cos c + cosh c sin c)
    c = sp.Symbol("c", positive=True)
    numerator_at_real_s = (sp.sin(mu * l) + sp.sinh(mu * l)).subs(mu, c * (1 + sp.I) / l)
    stated = (1 + sp.I) * (sp.sinh(c) * sp.cos(c) + sp.cosh(c) * sp.sin(c))
    assert sp.simplify(sp.expand(sp.expand_complex(numerator_at_real_s - stated))) == 0


@pytest.mark.parametrize("params", [(1.0, 1.0, 1.0), (2.5, 0.4, 1.7)])
def test_numeric_transfer_function_matches_sympy(params):
    import sympy as sp

    ei, rho_a, length = params
    arm = OneLinkArm(ei, rho_a, length)
    d = symbolic_tip_transfer_function()
    g = sp.lambdify((d.mu, d.length, d.flexural_rigidity), d.transfer_function, "mpmath")
    mpmath.mp.dps = 30
    rng = np.random.default_rng(0)
    points = np.concatenate(
        [rng.normal(size=6) * 3 + 1j * rng.normal(size=6) * 3, 1j * np.array([0.7, 5.0, 80.0]), [-4.0, 0.05]]
    )
    for s in points:
        mu = mpmath.sqrt(mpmath.sqrt(-rho_a / ei * mpmath.mpc(s) ** 2))
        reference = complex(g(mu, length, ei))
        assert abs(arm.transfer_function(s) - reference) <= 1e-13 * abs(reference)


def test_transfer_function_limits():
    arm = OneLinkArm(2.0, 0.5, 1.5)
    s = np.array([1e-4, 1e-4j])
    # rigid body: G ~ 3 / (rho A l^2 s^2)
    assert np.allclose(arm.transfer_function(s) * s**2, arm.rigid_body_gain, rtol=1e-8)
    assert math.isclose(arm.rigid_body_gain, 3.0 / (0.5 * 1.5**2))
    # scaling: omega_n = (a / l^2) lambda_n^2
    assert np.allclose(
        arm.natural_frequencies(3), math.sqrt(2.0 / 0.5) / 1.5**2 * pinned_free_roots(3) ** 2, rtol=1e-15
    )
    with pytest.raises(FlexredValueError, match="double pole"):
        arm.transfer_function([1.0, 0.0])
    with pytest.raises(NonFiniteError):
        arm.transfer_function(np.nan)


def test_transfer_function_vanishes_at_zeros_and_blows_up_at_poles():
    arm = OneLinkArm()
    sigma = arm.zeros(4)
    omega = arm.natural_frequencies(4)
    scale = np.abs(arm.transfer_function(sigma * 1.3))
    assert np.all(np.abs(arm.transfer_function(sigma)) <= 1e-11 * scale)
    assert np.all(
        np.abs(arm.transfer_function(1j * omega * (1 + 1e-9))) >= 1e6 * np.abs(arm.transfer_function(1j * omega * 1.2))
    )


def test_mode_shape_norm_identity_used_by_the_residues():
    from scipy.integrate import quad

    for lam in pinned_free_roots(3):
        phi = lambda x, lam=lam: math.sin(lam) * math.sinh(lam * x) + math.sinh(lam) * math.sin(lam * x)
        integral, _ = quad(lambda x: phi(x) ** 2, 0.0, 1.0, epsabs=0, epsrel=1e-13)
        assert math.isclose(integral, phi(1.0) ** 2 / 4.0, rel_tol=1e-11)


def test_truncations_converge_to_exact_transfer_function():
    arm = OneLinkArm()
    s = np.array([0.3j, 2.0 + 1.0j, 20.0, 7.0j])
    exact = arm.transfer_function(s)
    n = 2000
    product = arm.pole_zero_truncation(n).evaluate(s)
    modal = arm.modal_truncation(n).evaluate(s)
    # tail of the product: |log| <= |s|^2 sum_{k>n} (1/sigma_k^2 + 1/omega_k^2), sigma_k ~ 2 (k pi)^2,
    # omega_k ~ (k pi)^2, so ~ |s|^2 (5/4) / (3 n^3 pi^4); a factor 2 covers the asymptotics
    tail = np.abs(s) ** 2 * 1.25 / (3 * n**3 * np.pi**4)
    assert np.all(np.abs(product / exact - 1) <= 2 * tail)
    # modal truncation converges more slowly (alternating residues ~ lambda_k over omega_k^2 ~ lambda_k^4)
    assert np.all(np.abs(modal / exact - 1) <= 1e-8)
    # and the residues alternate in sign, R_n ~ (-1)^n 2 sqrt(2) lambda_n / (rho A l^2)
    residues = arm.modal_residues(50)
    lam = pinned_free_roots(50)
    assert np.allclose(residues[10:] / ((-1.0) ** np.arange(11, 51) * 2 * math.sqrt(2) * lam[10:]), 1.0, rtol=1e-12)


# ----------------------------------------------------------------------------- model objects


def _frequency_response(sys, s):
    A, B, C, D = (np.asarray(m) for m in (sys.A, sys.B, sys.C, sys.D))
    return np.array([(C @ np.linalg.solve(x * np.eye(A.shape[0]) - A, B) + D)[0, 0] for x in s])


def test_report_model_realization_poles_and_zeros():
    import control

    H = report_tenth_order_model("printed")
    sys = H.to_statespace()
    assert sys.nstates == 10 and H.order == 10
    poles = np.sort_complex(control.poles(sys))
    assert np.max(np.abs(poles - np.sort_complex(H.poles()))) <= 1e-12 * 178.27
    zeros = np.sort(control.zeros(sys).real)
    assert np.all(np.abs(control.zeros(sys).imag) <= 1e-10 * 445.35)
    assert np.allclose(zeros, np.sort(H.transmission_zeros()), rtol=1e-10, atol=0)
    assert np.allclose(np.sort(H.zeros), [11.18, 60.45, 149.27, 277.58, 445.35], rtol=0, atol=0)
    assert H.feedthrough == pytest.approx(1.0, rel=1e-14)


def test_pole_zero_truncation_realization_poles_and_zeros_moderate_n():
    import control

    arm = OneLinkArm()
    H = arm.pole_zero_truncation(6)
    sys = H.to_statespace()
    poles = control.poles(sys)
    assert np.all(np.abs(poles.real) <= 1e-12 * H.frequencies[-1])
    assert np.allclose(
        np.sort(np.abs(poles.imag)), np.sort(np.abs(H.poles().imag)), rtol=0, atol=1e-12 * H.frequencies[-1]
    )
    zeros = control.zeros(sys)
    assert zeros.size == 12
    assert np.all(np.abs(zeros.imag) <= 1e-10 * H.zeros[-1])
    assert np.allclose(np.sort(zeros.real), np.sort(H.transmission_zeros()), rtol=1e-10, atol=0)


def test_large_n_realization_matches_product_form():
    arm = OneLinkArm()
    H = arm.pole_zero_truncation(N_LARGE)
    sys = H.to_statespace()
    assert sys.nstates == 2 + 2 * N_LARGE
    s = np.array([0.5j, 3.0 + 4.0j, 30.0, 1000.0j + 5.0])
    assert np.allclose(_frequency_response(sys, s), H.evaluate(s), rtol=1e-11, atol=0)
    # well-conditioned modal blocks: every input/output coupling of mode i has |b| == |c|
    B, C = np.asarray(sys.B).ravel(), np.asarray(sys.C).ravel()
    assert np.allclose(np.abs(B[1::2]), np.abs(C[0::2]), rtol=1e-15)


def test_modal_model_step_response_matches_python_control():
    import control

    H = report_tenth_order_model("printed")
    t = np.linspace(0.0, 2.0, 401)
    _, y = control.step_response(H.to_statespace(), T=t)
    assert np.max(np.abs(H.step_response(t) - np.squeeze(y))) <= 1e-12 * np.max(np.abs(y))


def test_polynomials_of_report_model_have_table_roots():
    H = report_tenth_order_model("printed")
    num, den = H.polynomials()
    assert num[0] == pytest.approx(1.0) and den[0] == 1.0
    assert np.allclose(np.sort(np.roots(num).real), np.sort(H.transmission_zeros()), rtol=1e-9)
    big = OneLinkArm().pole_zero_truncation(MAX_POLYNOMIAL_ORDER)
    with pytest.raises(FlexredValueError, match="MAX_POLYNOMIAL_ORDER"):
        big.polynomials()


def test_exact_report_model_uses_computed_roots():
    H = report_tenth_order_model("exact")
    assert np.allclose(H.zeros, OneLinkArm().zeros(5), rtol=1e-15)
    with pytest.raises(FlexredValueError, match="values"):
        report_tenth_order_model("rounded")


def test_models_are_immutable():
    H = OneLinkArm().pole_zero_truncation(3)
    with pytest.raises(ValueError):
        H.zeros[0] = 1.0
    with pytest.raises(AttributeError):
        H.rigid_body_gain = 2.0
    modal = H.to_modal()
    with pytest.raises(ValueError):
        modal.residues[0] = 1.0
    with pytest.raises(AttributeError):
        OneLinkArm().length = 2.0


def test_input_arrays_are_copied():
    zeros = np.array([1.0, 2.0])
    H = PoleZeroModel(1.0, zeros, [1.5])
    zeros[0] = 0.5
    assert H.zeros[0] == 1.0


@pytest.mark.parametrize(
    "kwargs, error, match",
    [
        (dict(flexural_rigidity=-1.0), FlexredValueError, "flexural_rigidity"),
        (dict(mass_per_length=0.0), FlexredValueError, "mass_per_length"),
        (dict(length=float("inf")), NonFiniteError, "length"),
        (dict(length="1"), FlexredTypeError, "length"),
    ],
)
def test_arm_rejects_bad_parameters(kwargs, error, match):
    with pytest.raises(error, match=match):
        OneLinkArm(**kwargs)


def test_pole_zero_model_rejects_bad_input():
    with pytest.raises(FlexredValueError, match="zeros"):
        PoleZeroModel(1.0, [1.0, 2.0, 3.0], [1.0])  # improper
    with pytest.raises(FlexredValueError, match="strictly increasing"):
        PoleZeroModel(1.0, [2.0, 1.0], [1.0])
    with pytest.raises(FlexredValueError, match="> 0"):
        PoleZeroModel(1.0, [1.0], [-1.0])
    with pytest.raises(FlexredValueError, match="rigid_body_gain"):
        PoleZeroModel(0.0, [1.0], [1.0])
    with pytest.raises(FlexredTypeError, match="rigid_body_gain"):
        PoleZeroModel("1", [1.0], [1.0])
    with pytest.raises(NonFiniteError, match="zeros"):
        PoleZeroModel(1.0, [np.nan], [1.0])
    with pytest.raises(FlexredValueError, match="gain"):
        PoleZeroModel.from_monic(0.0, [1.0], [1.0])
    with pytest.raises(FlexredValueError, match="n_zeros"):
        OneLinkArm().pole_zero_truncation(2, n_zeros=4)
    with pytest.raises(FlexredTypeError, match="n_flexible"):
        OneLinkArm().modal_truncation(1.5)


def test_modal_model_rejects_bad_input():
    with pytest.raises(DimensionError, match="residues"):
        ModalModel(1.0, [1.0, 2.0], [1.0])
    with pytest.raises(NonFiniteError, match="residues"):
        ModalModel(1.0, [np.inf], [1.0])
    with pytest.raises(FlexredValueError, match="t must be >= 0"):
        ModalModel(1.0, [1.0], [1.0]).step_response([-1.0, 0.0])


@pytest.mark.parametrize("extra_zeros", [-2, 0, 1])
def test_partial_fractions_equal_product_form_random_models(extra_zeros):
    rng = np.random.default_rng(42 + extra_zeros)
    for _ in range(20):
        n_f = int(rng.integers(2, 12))
        frequencies = np.cumsum(rng.uniform(0.5, 30.0, size=n_f))
        zeros = np.cumsum(rng.uniform(0.5, 30.0, size=n_f + extra_zeros))
        H = PoleZeroModel.from_monic(float(rng.choice([-1.0, 1.0]) * rng.uniform(0.1, 10.0)), zeros, frequencies)
        s = rng.normal(size=8) * 20 + 1j * rng.normal(size=8) * 20
        modal = H.to_modal()
        # rounding bound of the partial-fraction sum: eps-level times the sum of |terms|
        terms = np.abs(modal.residues / (s[:, None] ** 2 + modal.frequencies**2)).sum(axis=1)
        scale = abs(modal.feedthrough) + np.abs(modal.rigid_residue / s**2) + terms
        assert np.all(np.abs(modal.evaluate(s) - H.evaluate(s)) <= 1e-14 * n_f * scale)
        assert np.all(np.abs(_frequency_response(H.to_statespace(), s) - H.evaluate(s)) <= 1e-14 * n_f * scale)


def test_numeric_modules_do_not_import_sympy():
    import subprocess
    import sys

    code = (
        "import sys, flexred.models.one_link, flexred.reduction.studies.example1, flexred.reduction.cli.reproduce; "
        "sys.exit(1 if 'sympy' in sys.modules else 0)"
    )
    assert subprocess.run([sys.executable, "-c", code], check=False).returncode == 0
