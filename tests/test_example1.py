"""Example 1 against the report: Table 1 at its 2 printed decimals, H_r at its 5 significant digits.

The shift is not printed; it is recovered here from the printed H_r (reduction.studies.example1
.recover_shift), never typed in from a previous run. Discrepancies the report really has are
asserted explicitly (which rows, how large) and documented in docs/errata.md, "Example 1".
"""

from __future__ import annotations

import numpy as np
import pytest

from flexred.models.one_link import OneLinkArm, pinned_free_roots, report_tenth_order_model
from flexred.models.report.example1 import HR_DENOMINATOR, HR_NUMERATOR, TABLE1_POLES, TABLE1_ZEROS, PrintedNumber
from flexred.reduction.studies.example1 import (
    COEFFICIENT_NAMES,
    recover_shift,
    reduced_coefficients,
    simplest_decimal,
    step_responses,
)
from flexred.reduction.reductors.shifted import shifted_balanced_truncation

PRINTED_COEFFICIENTS = (HR_NUMERATOR[1], HR_NUMERATOR[2], HR_DENOMINATOR[1], HR_DENOMINATOR[2])


@pytest.fixture(scope="module")
def full():
    return report_tenth_order_model("printed")


@pytest.fixture(scope="module")
def recovery(full):
    return recover_shift(full)


# ----------------------------------------------------------------------------- Table 1


def test_table1_is_printed_with_two_decimals():
    assert all(p.decimals == 2 for p in TABLE1_POLES + TABLE1_ZEROS)


def test_table1_poles_at_printed_decimals():
    omega = np.concatenate([[0.0], OneLinkArm().natural_frequencies(4)])
    matches = [p.contains(w) for p, w in zip(TABLE1_POLES, omega)]
    # rows 1 (rigid body), 3, 4, 5 agree; row 2 prints 49.97 for 49.96486 (erratum)
    assert matches == [True, True, False, True, True]
    assert abs(omega[2] - TABLE1_POLES[2].value) < 0.006


def test_table1_poles_are_the_squares_of_lambda_rounded_to_4_decimals():
    # explains row 2: the classical 4-decimal table 3.9266, 7.0686, 10.2102, 13.3518 was squared
    lam4 = np.round(pinned_free_roots(4), 4)
    assert all(p.contains(x**2) for p, x in zip(TABLE1_POLES[1:], lam4))


def test_table1_zeros_at_printed_decimals():
    sigma = OneLinkArm().zeros(5)
    matches = [p.contains(z) for p, z in zip(TABLE1_ZEROS, sigma)]
    # rows 2 and 4 agree; 11.18, 149.27, 445.35 are printed for 11.1866, 149.2778, 445.3659 (erratum)
    assert matches == [False, True, False, True, False]
    differences = sigma - np.array([p.value for p in TABLE1_ZEROS])
    assert np.all(differences >= 0) and np.all(differences < 0.017)


def test_free_free_equation_of_the_text_does_not_give_table1():
    # section 2.1 states cosh(mu l) cos(mu l) = 1; its first root 4.7300 gives 22.37, not 15.42
    from scipy.optimize import brentq

    mu1 = brentq(lambda m: np.cosh(m) * np.cos(m) - 1.0, 4.0, 5.0)
    assert not TABLE1_POLES[1].contains(mu1**2)
    assert abs(mu1**2 - 22.373) < 1e-3


# ----------------------------------------------------------------------------- H_r and the shift


def test_printed_hr_has_five_significant_digits():
    assert all(p.significant_digits == 5 for p in PRINTED_COEFFICIENTS)


def test_recovered_shift_reproduces_every_printed_coefficient(recovery):
    assert recovery.matches.tolist() == [True, True, True, True]
    assert np.all(np.abs(recovery.deviation_in_half_ulps) <= 1.0)
    lower, upper = recovery.interval
    assert lower <= recovery.shift <= upper
    assert 0.0 < upper - lower < 1e-5


def test_interval_ends_are_where_a_printed_digit_is_lost(full, recovery):
    lower, upper = recovery.interval
    width = upper - lower
    for a in (lower - 0.01 * width, upper + 0.01 * width):
        coefficients = reduced_coefficients(full, a)
        assert not all(p.contains(c) for p, c in zip(PRINTED_COEFFICIENTS, coefficients))
    for a in (lower + 0.01 * width, upper - 0.01 * width):
        coefficients = reduced_coefficients(full, a)
        assert all(p.contains(c) for p, c in zip(PRINTED_COEFFICIENTS, coefficients))


def test_the_report_used_the_round_shift_in_the_recovered_interval(full, recovery):
    a = recovery.simplest_decimal
    lower, upper = recovery.interval
    assert lower <= a <= upper
    assert a == round(a, 1)  # one decimal: a = 0.2 1/s
    coefficients = reduced_coefficients(full, a)
    for printed, value in zip(PRINTED_COEFFICIENTS, coefficients):
        assert printed.contains(value), (printed.text, value)


def test_exact_roots_do_not_reproduce_hr():
    exact = recover_shift(report_tenth_order_model("exact"))
    assert exact.interval is None
    names = [name for name, ok in zip(COEFFICIENT_NAMES, exact.matches) if not ok]
    assert "num s^0" in names  # the DC coefficient follows prod(z^2)/prod(w^2) of the rounded table
    assert np.max(np.abs(exact.deviation_in_half_ulps)) > 100


def test_printed_hr_has_a_right_half_plane_pole(full, recovery):
    printed_poles = np.sort(np.roots([p.value for p in HR_DENOMINATOR]).real)
    assert printed_poles[0] < 0 < printed_poles[1]
    assert printed_poles[1] == pytest.approx(0.016711, abs=1e-6)
    result = shifted_balanced_truncation(full.to_statespace(), order=2, shift=recovery.shift)
    reduced_poles = np.sort(np.linalg.eigvals(np.asarray(result.reduced.A)).real)
    assert np.allclose(reduced_poles, printed_poles, rtol=1e-4)


def test_error_bound_holds_on_the_shifted_line(full, recovery):
    a = recovery.shift
    result = shifted_balanced_truncation(full.to_statespace(), order=2, shift=a)
    A, B, C, D = (np.asarray(m) for m in (result.reduced.A, result.reduced.B, result.reduced.C, result.reduced.D))
    omega = np.concatenate([[0.0], np.geomspace(1e-3, 1e4, 400)])
    s = a + 1j * omega
    reduced = np.array([(C @ np.linalg.solve(x * np.eye(2) - A, B) + D)[0, 0] for x in s])
    error = np.abs(full.evaluate(s) - reduced)
    assert np.max(error) <= result.error_bound * (1 + 1e-9)
    # the grid only gives a lower estimate of the sup; AB13DD (reduction.algorithms.metrics) gives the norm
    # itself: sigma_3 <= ||(H - H_r)(. + a)||_inf <= 2 (sigma_3 + ... + sigma_10)
    from flexred.reduction.algorithms.metrics import shifted_hinf_error

    hsv = result.hankel_singular_values
    assert np.all(np.diff(hsv) < 0.0)
    norm = shifted_hinf_error(full.to_statespace(), result.reduced, a)
    assert np.max(error) <= norm * (1 + 1e-8)
    assert hsv[2] * (1 - 1e-8) <= norm <= result.error_bound * (1 + 1e-8)


def test_step_responses_match_python_control(full, recovery):
    import control

    result = shifted_balanced_truncation(full.to_statespace(), order=2, shift=recovery.shift)
    t = np.linspace(0.0, 50.0, 51)
    y_full, y_reduced = step_responses(full, result.reduced, t)
    _, y_control = control.step_response(result.reduced, T=t)
    assert np.max(np.abs(y_reduced - np.squeeze(y_control))) <= 1e-11 * np.max(np.abs(y_reduced))
    # the full response is the closed-form modal sum; check it against python-control's
    # simulation of the tenth-order realization (independent of PoleZeroModel.step_response)
    _, y_full_control = control.step_response(full.to_statespace(), T=t)
    assert np.max(np.abs(y_full - np.squeeze(y_full_control))) <= 1e-9 * np.max(np.abs(y_full))


def test_simplest_decimal():
    assert simplest_decimal(0.1999989, 0.2000004) == 0.2
    assert simplest_decimal(0.123, 0.1231) == pytest.approx(0.123)
    with pytest.raises(ValueError, match="lower"):
        simplest_decimal(1.0, 0.5)


def test_recover_shift_rejects_wrong_number_of_printed_coefficients(full):
    with pytest.raises(ValueError, match="printed"):
        recover_shift(full, printed=PRINTED_COEFFICIENTS[:3])


def test_printed_number_parsing_and_errors():
    p = PrintedNumber("-3.3552e-4", "test")
    assert p.significant_digits == 5 and p.half_ulp == pytest.approx(5e-9)
    assert p.contains(-3.35524e-4) and not p.contains(-3.35526e-4)
    with pytest.raises(ValueError, match="text"):
        PrintedNumber("1,5", "test")
    with pytest.raises(TypeError, match="text"):
        PrintedNumber(1.5, "test")
    with pytest.raises(TypeError, match="x"):
        p.contains("1")


def test_bad_arguments_of_the_reproduction_helpers_are_named(full):
    import control

    from flexred.errors import FlexredTypeError, FlexredValueError, NonFiniteError

    exact_one = HR_NUMERATOR[0]  # the implicit leading 1: exact, no rounding interval
    with pytest.raises(FlexredValueError, match=r"printed\[0\] must be a rounded print.*'1'"):
        recover_shift(full, printed=(exact_one,) + PRINTED_COEFFICIENTS[1:])
    with pytest.raises(FlexredTypeError, match=r"printed\[2\] must be a PrintedNumber, got float"):
        recover_shift(full, printed=PRINTED_COEFFICIENTS[:2] + (3.3671e-3,) + PRINTED_COEFFICIENTS[3:])
    mimo = control.ss(-np.eye(3), np.ones((3, 2)), np.ones((1, 3)), np.zeros((1, 2)))
    with pytest.raises(FlexredValueError, match="full must be a SISO model.*2 inputs"):
        reduced_coefficients(mimo, 0.5, order=1)
    reduced = shifted_balanced_truncation(full.to_statespace(), order=2, shift=0.2).reduced
    with pytest.raises(FlexredValueError, match=r"starting at 0.*t\[0\]=1.0"):
        step_responses(full, reduced, np.linspace(1.0, 2.0, 5))
    with pytest.raises(FlexredValueError, match="evenly spaced.*deviations"):
        step_responses(full, reduced, np.array([0.0, 1.0, 3.0]))
    with pytest.raises(NonFiniteError, match="finite times, got nan"):
        step_responses(full, reduced, np.array([0.0, 1.0, np.nan]))
