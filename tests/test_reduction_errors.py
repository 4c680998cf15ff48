"""Every bad input of the reduction functions raises a clear flexred error (one test per case)."""

from __future__ import annotations

import control
import numpy as np
import pytest

from flexred.errors import (
    DimensionError,
    FlexredError,
    FlexredTypeError,
    FlexredValueError,
    MinimalityError,
    NonFiniteError,
    StabilityError,
)
from flexred.reduction import balanced_truncation, shifted_balanced_truncation
from flexred.reduction.reductors.balanced import balanced_truncation_arrays
from flexred.reduction.reductors.methods import METHODS, get_method, register_method
from flexred.reduction.reductors.shifted import shifted_balanced_truncation_arrays


def marginal_system():
    """1/s^2 + 1/(s^2 + 4) + 1/(s^2 + 25): 6 states, minimal, marginally stable."""
    G = control.tf([1.0], [1.0, 0.0, 0.0]) + control.tf([1.0], [1.0, 0.0, 4.0]) + control.tf([1.0], [1.0, 0.0, 25.0])
    return control.ss(G)


def arrays():
    sys = marginal_system()
    return tuple(np.array(X) for X in (sys.A, sys.B, sys.C, sys.D))


def raises(error, pattern):
    """pytest.raises that also checks the error belongs to the flexred hierarchy."""

    class _Ctx:
        def __enter__(self):
            self.ctx = pytest.raises(error, match=pattern)
            self.info = self.ctx.__enter__()
            return self.info

        def __exit__(self, *exc):
            result = self.ctx.__exit__(*exc)
            assert isinstance(self.info.value, FlexredError)
            return result

    return _Ctx()


# --- order ---------------------------------------------------------------------------------
@pytest.mark.parametrize("order", [0, -1, 6, 7])
def test_order_outside_range(order):
    with raises(FlexredValueError, rf"order must be in 1 \.\. 5 for a system with 6 states; got order={order}"):
        shifted_balanced_truncation(marginal_system(), order, 0.5)


@pytest.mark.parametrize("order", [2.0, True, "2", None])
def test_order_wrong_type(order):
    with raises(FlexredTypeError, "order must be an integer"):
        shifted_balanced_truncation(marginal_system(), order, 0.5)


def test_order_numpy_integer_accepted():
    result = shifted_balanced_truncation(marginal_system(), np.int64(2), 0.5)
    assert result.order == 2 and type(result.order) is int


def test_single_state_cannot_be_reduced():
    with raises(FlexredValueError, "a system with a single state cannot be reduced"):
        balanced_truncation(control.tf([1.0], [1.0, 1.0]), 1)


# --- shift ---------------------------------------------------------------------------------
@pytest.mark.parametrize("shift", [0.0, -0.5])
def test_shift_not_positive(shift):
    with raises(FlexredValueError, rf"shift must be > 0, got shift={shift!r}"):
        shifted_balanced_truncation(marginal_system(), 2, shift)


@pytest.mark.parametrize("shift", [np.nan, np.inf])
def test_shift_not_finite(shift):
    with raises(NonFiniteError, "shift must be finite"):
        shifted_balanced_truncation(marginal_system(), 2, shift)


@pytest.mark.parametrize("shift", ["0.5", 0.5j, None, True])
def test_shift_wrong_type(shift):
    with raises(FlexredTypeError, "shift must be a real number"):
        shifted_balanced_truncation(marginal_system(), 2, shift)


def test_shift_too_small_lists_poles_and_admissible_shift():
    # poles at +1 +- 2j, -3, 0, 0 (an unstable oscillation plus a rigid-body mode)
    G = control.tf([1.0], [1.0, -2.0, 5.0]) + control.tf([1.0], [1.0, 3.0]) + control.tf([1.0], [1.0, 0.0, 0.0])
    with raises(StabilityError, r"shift=0\.5 does not make A - shift\*I asymptotically stable") as info:
        shifted_balanced_truncation(G, 2, 0.5)
    message = str(info.value)
    assert "1+2j" in message and "1-2j" in message  # the offending poles
    assert "-3" not in message.split("Re >= shift (to rounding):")[1].split("]")[0]  # only the offending ones
    assert "must be > max Re(pole of A) = 1" in message
    result = shifted_balanced_truncation(G, 2, 1.5)  # above the bound it works
    assert result.reduced.nstates == 2


def test_balanced_truncation_of_marginally_stable_system_points_to_shifted():
    with raises(StabilityError, "use shifted_balanced_truncation with shift > max Re"):
        balanced_truncation(marginal_system(), 2)


def test_shift_equal_to_the_largest_real_part_rejected():
    A = np.diag([-1.0, -2.0, 0.3])
    with raises(StabilityError, "must be > max Re"):
        shifted_balanced_truncation((A, np.ones((3, 1)), np.ones((1, 3)), np.zeros((1, 1))), 1, 0.3)


# --- arrays ----------------------------------------------------------------------------------
@pytest.mark.parametrize("index", [0, 1, 2, 3])
@pytest.mark.parametrize("bad", [np.nan, np.inf])
def test_non_finite_entries(index, bad):
    data = list(arrays())
    data[index] = data[index].copy()
    data[index][0, 0] = bad
    name = "ABCD"[index]
    with raises(NonFiniteError, rf"{name} must contain only finite numbers, got {bad!r} at index \(0, 0\)"):
        shifted_balanced_truncation(tuple(data), 2, 0.5)


def test_non_square_A():
    A, B, C, D = arrays()
    with raises(DimensionError, r"A must be square, got shape \(6, 5\)"):
        shifted_balanced_truncation_arrays(A[:, :5], B, C, D, 2, 0.5)


@pytest.mark.parametrize(
    "index,shape,pattern",
    [
        (1, (5, 1), r"B must have n = 6 rows"),
        (2, (1, 5), r"C must have n = 6 columns"),
        (3, (2, 1), r"D must have shape \(p, m\) = \(1, 1\)"),
    ],
)
def test_mismatched_shapes(index, shape, pattern):
    data = list(arrays())
    data[index] = np.ones(shape)
    with raises(DimensionError, pattern):
        shifted_balanced_truncation(tuple(data), 2, 0.5)


def test_one_dimensional_matrix_rejected():
    A, B, C, D = arrays()
    with raises(DimensionError, "B must be a two-dimensional matrix"):
        shifted_balanced_truncation((A, B.ravel(), C, D), 2, 0.5)


@pytest.mark.parametrize(
    "sys,pattern",
    [
        ("system", "sys must be a control.StateSpace"),
        (np.eye(3), "sys must be a control.StateSpace"),
        ([np.eye(2)] * 4, "sys must be a control.StateSpace"),
        ((np.eye(2), np.ones((2, 1)), np.ones((1, 2))), "tuple must be \\(A, B, C, D\\) with 4 entries, got 3"),
        ((np.eye(2) * 1j, np.ones((2, 1)), np.ones((1, 2)), np.zeros((1, 1))), "A must have a real numeric dtype"),
        ((np.eye(2), "B", np.ones((1, 2)), np.zeros((1, 1))), "B must be a real numeric matrix"),
        (
            (np.eye(2), np.ones((2, 1), dtype=bool), np.ones((1, 2)), np.zeros((1, 1))),
            "B must have a real numeric dtype",
        ),
    ],
    ids=["str", "ndarray", "list", "tuple3", "complex", "str-entry", "bool"],
)
def test_wrong_types(sys, pattern):
    with raises(FlexredTypeError, pattern) as info:
        shifted_balanced_truncation(sys, 1, 0.5)
    assert isinstance(info.value, TypeError)


@pytest.mark.parametrize("dt", [0.1, True])
def test_discrete_time_rejected(dt):
    G = control.tf([1.0], [1.0, -0.5, 0.1], dt=dt)
    with raises(FlexredValueError, "must be a continuous-time system"):
        shifted_balanced_truncation(G, 1, 0.5)
    with raises(FlexredValueError, "must be a continuous-time system"):
        shifted_balanced_truncation(control.ss(G), 1, 0.5)


# --- minimality --------------------------------------------------------------------------------
def non_minimal_system():
    """4 states, of which 2 are uncontrollable: the shifted system has 2 nonzero HSVs."""
    A = np.diag([0.0, -1.0, -2.0, -3.0])
    B = np.array([[1.0], [1.0], [0.0], [0.0]])
    C = np.ones((1, 4))
    return A, B, C, np.zeros((1, 1))


def test_order_beyond_numerically_nonzero_hsv_explains():
    with raises(MinimalityError, r"only 2 of its 4 Hankel singular values are numerically nonzero") as info:
        shifted_balanced_truncation(non_minimal_system(), 3, 0.5)
    message = str(info.value)
    assert "order=3" in message and "use order <= 2" in message and "control.minreal" in message


def test_order_within_nonzero_hsv_of_a_non_minimal_system_works():
    result = shifted_balanced_truncation(non_minimal_system(), 2, 0.5)
    assert result.error_bound < 1e-12 * result.hankel_singular_values[0]


def test_transform_of_a_non_minimal_system_refused():
    with raises(MinimalityError, "return_transform=True needs a minimal system"):
        shifted_balanced_truncation(non_minimal_system(), 2, 0.5, return_transform=True)


def test_zero_transfer_function():
    A, B, C, D = non_minimal_system()
    with raises(MinimalityError, r"\(numerically\) zero: B or C vanishes"):
        shifted_balanced_truncation((A, np.zeros_like(B), C, D), 1, 0.5)


def test_minimality_rtol_validated():
    with raises(FlexredValueError, "minimality_rtol must be a number in"):
        balanced_truncation_arrays(*non_minimal_system(), 1, shift=0.5, minimality_rtol=2.0)


@pytest.mark.parametrize("rtol", [-1e-9, 1.0, float("nan")])
def test_lyapunov_rtol_validated(rtol):
    # without the check a negative or NaN tolerance fails every residual test and is reported as
    # a StabilityError (wrong diagnosis)
    with raises(FlexredValueError, rf"lyapunov_rtol must be a number in \[0, 1\), got lyapunov_rtol="):
        shifted_balanced_truncation(marginal_system(), 2, 0.5, lyapunov_rtol=rtol)


@pytest.mark.parametrize("name", ["lyapunov_rtol", "minimality_rtol"])
@pytest.mark.parametrize("rtol", ["1e-9", None, True])
def test_tolerance_wrong_type(name, rtol):
    # without the check a string or None raises a bare TypeError from a comparison
    with raises(FlexredTypeError, rf"{name} must be a real number in \[0, 1\), got"):
        shifted_balanced_truncation(marginal_system(), 2, 0.5, **{name: rtol})


def test_tolerance_numpy_scalars_accepted():
    result = shifted_balanced_truncation(
        marginal_system(), 2, 0.5, lyapunov_rtol=np.float32(1e-9), minimality_rtol=np.float64(1e-10)
    )
    assert result.order == 2


def test_shift_below_rounding_level_of_the_poles():
    # a shift of 1e-300 leaves the double pole at 0 numerically on the imaginary axis
    with raises(StabilityError, "does not make A - shift\\*I asymptotically stable"):
        shifted_balanced_truncation(marginal_system(), 2, 1e-300)
    # 1e-9 is positive but below the resolution of the rigid-body double pole (~sqrt(eps)||A||)
    with raises(StabilityError, r"margin that rounding errors cannot destroy.*use shift > \d\.\d+e-07") as info:
        shifted_balanced_truncation(marginal_system(), 2, 1e-9)
    assert isinstance(info.value, ValueError)
    # a shift above the suggested one is accepted
    suggested = float(str(info.value).rsplit("use shift > ", 1)[1])
    shifted_balanced_truncation(marginal_system(), 2, 1.01 * suggested)


def test_plain_balanced_truncation_of_a_barely_stable_system():
    A = np.diag([-1e-12, -1.0, -2.0])
    with raises(StabilityError, "margin that rounding errors cannot destroy.*shifted_balanced_truncation"):
        balanced_truncation((A, np.ones((3, 1)), np.ones((1, 3)), np.zeros((1, 1))), 1)


# --- registry ----------------------------------------------------------------------------------
def test_unknown_method_lists_known_names():
    with raises(FlexredValueError, r"unknown reduction method 'nope'; known methods: .*'shifted_bt'"):
        get_method("nope")
    with raises(FlexredTypeError, "method name must be a str"):
        get_method(3)


def test_register_method_refuses_duplicates_and_non_callables():
    with raises(FlexredValueError, "already registered"):
        register_method("shifted_bt", lambda sys, order, shift, **options: None)
    with raises(FlexredTypeError, "method must be callable"):
        register_method("test_dummy", 3)
    with raises(FlexredValueError, "non-empty"):
        register_method("", shifted_balanced_truncation)
    assert "test_dummy" not in METHODS


def test_array_level_shift_validated():
    A, B, C, D = non_minimal_system()
    with raises(FlexredValueError, "shift must be >= 0, got shift=-1.0"):
        balanced_truncation_arrays(A - np.eye(4), B, C, D, 1, shift=-1.0)
    with raises(FlexredTypeError, "shift must be a real number"):
        balanced_truncation_arrays(A - np.eye(4), B, C, D, 1, shift="1")


@pytest.mark.parametrize(
    "num,den,bad,part",
    [([np.nan, 1.0], [1.0, 0.0, 0.0], "nan", "numerator"), ([1.0], [1.0, np.inf, 0.0], "inf", "denominator")],
)
def test_non_finite_transfer_function_coefficients(num, den, bad, part):
    # control.ss(tf) would raise a bare numpy LinAlgError
    with raises(NonFiniteError, rf"sys must have only finite transfer-function coefficients, got {bad} in the {part}"):
        shifted_balanced_truncation(control.tf(num, den), 1, 0.5)
