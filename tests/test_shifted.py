"""Shifted balanced truncation (section 3 of the report) on marginally stable systems.

Test systems: undamped second-order models with rigid-body modes (double poles at 0, Jordan
blocks) and flexible modes (poles on the imaginary axis), SISO and MIMO. Reference values come
from independent computations (Bartels-Stewart Gramians of the shifted system, SLICOT AB09AD).
"""

from __future__ import annotations

import control
import numpy as np
import pytest
import scipy.linalg

from flexred.models.second_order import SecondOrderModel
from flexred.reduction import BalancingTransform, ReductionResult, shifted_balanced_truncation
from flexred.reduction.algorithms.metrics import shifted_hinf_error
from flexred.reduction.reductors.methods import get_method
from flexred.reduction.reductors.shifted import shifted_balanced_truncation_arrays

# (coordinates, inputs, outputs, rigid modes)
CASES = [(2, 1, 1, 1), (3, 1, 2, 1), (4, 2, 2, 1), (5, 2, 3, 2), (6, 2, 4, 1)]
SHIFTS = [0.1, 0.5, 2.0]


def random_second_order(n: int, m: int, p: int, n_rigid: int, seed: int) -> SecondOrderModel:
    """Random undamped model with ``n_rigid`` rigid-body modes; frequencies of order 1..10 rad/s."""
    rng = np.random.default_rng(seed)
    R = rng.standard_normal((n, n))
    M = R @ R.T + n * np.eye(n)
    L = rng.standard_normal((n, n - n_rigid)) * rng.uniform(1.0, 10.0, n - n_rigid)
    K = L @ L.T
    K = 0.5 * (K + K.T)
    return SecondOrderModel(M=M, K=K, B=rng.standard_normal((n, m)), C=rng.standard_normal((p, n)))


def shifted_gramians(A, B, C, shift):
    As = A - shift * np.eye(A.shape[0])
    P = scipy.linalg.solve_continuous_lyapunov(As, -B @ B.T)
    Q = scipy.linalg.solve_continuous_lyapunov(As.T, -C.T @ C)
    return P, Q


def freqresp(A, B, C, D, s):
    return C @ np.linalg.solve(s * np.eye(A.shape[0]) - A, B) + D


@pytest.fixture(params=CASES, ids=lambda c: "n%d_m%d_p%d_rigid%d" % c)
def model(request):
    return random_second_order(*request.param, seed=sum(request.param))


def test_test_systems_are_marginally_stable(model):
    poles = np.linalg.eigvals(model.to_statespace().A)
    assert np.max(np.abs(poles.real)) < 1e-6 * np.max(np.abs(poles))
    assert model.n_rigid >= 1


@pytest.mark.parametrize("shift", SHIFTS)
def test_hankel_singular_values_of_the_shifted_system(model, shift):
    sys = model.to_statespace()
    result = shifted_balanced_truncation(sys, 2, shift)
    hsv = result.hankel_singular_values
    P, Q = shifted_gramians(sys.A, sys.B, sys.C, shift)
    reference = np.sort(np.sqrt(np.abs(np.linalg.eigvals(P @ Q))))[::-1]
    assert hsv.shape == (sys.nstates,) and np.all(np.diff(hsv) <= 0.0)
    large = hsv >= 1e-3 * hsv[0]
    np.testing.assert_allclose(hsv[large], reference[large], rtol=1e-8, atol=0.0)
    np.testing.assert_allclose(hsv, reference, rtol=0.0, atol=1e-8 * hsv[0])


@pytest.mark.parametrize("shift", SHIFTS)
def test_hankel_singular_values_match_slicot_on_the_shifted_system(model, shift):
    from slycot import ab09ad

    sys = model.to_statespace()
    n, m, p = sys.nstates, sys.ninputs, sys.noutputs
    As = sys.A - shift * np.eye(n)
    *_, hsv_slicot = ab09ad("C", "B", "N", n, m, p, As, sys.B.copy(), sys.C.copy(), nr=1, tol=0.0)
    hsv = shifted_balanced_truncation(sys, 1, shift).hankel_singular_values
    np.testing.assert_allclose(hsv, hsv_slicot, rtol=1e-8, atol=1e-12 * hsv[0])


@pytest.mark.parametrize("shift", SHIFTS)
def test_balanced_shifted_realization_has_equal_diagonal_gramians(model, shift):
    sys = model.to_statespace()
    n = sys.nstates
    result = shifted_balanced_truncation(sys, n // 2, shift, return_transform=True)
    T, T_inv = result.transform.T, result.transform.T_inv
    assert isinstance(result.transform, BalancingTransform)
    np.testing.assert_allclose(T_inv @ T, np.eye(n), rtol=0.0, atol=1e-8)
    Ab = T_inv @ (sys.A - shift * np.eye(n)) @ T
    P, Q = shifted_gramians(Ab + shift * np.eye(n), T_inv @ sys.B, sys.C @ T, shift)
    sigma = np.diag(result.hankel_singular_values)
    scale = result.hankel_singular_values[0]
    np.testing.assert_allclose(P, sigma, rtol=0.0, atol=1e-10 * scale)
    np.testing.assert_allclose(Q, sigma, rtol=0.0, atol=1e-10 * scale)


@pytest.mark.parametrize("shift", SHIFTS)
def test_reduced_shifted_model_is_balanced(model, shift):
    sys = model.to_statespace()
    order = sys.nstates // 2
    result = shifted_balanced_truncation(sys, order, shift)
    hsv = result.hankel_singular_values
    red = result.reduced
    P, Q = shifted_gramians(red.A, red.B, red.C, shift)
    np.testing.assert_allclose(P, np.diag(hsv[:order]), rtol=0.0, atol=1e-10 * hsv[0])
    np.testing.assert_allclose(Q, np.diag(hsv[:order]), rtol=0.0, atol=1e-10 * hsv[0])


@pytest.mark.parametrize("shift", SHIFTS)
def test_error_on_the_shifted_axis_within_bounds(model, shift):
    sys = model.to_statespace()
    for order in range(1, sys.nstates):
        result = shifted_balanced_truncation(sys, order, shift)
        hsv = result.hankel_singular_values
        if hsv[order - 1] <= hsv[order] * (1 + 1e-9):
            continue  # tie at the truncation point: the bound's hypotheses do not hold
        error = shifted_hinf_error(sys, result.reduced, shift)
        assert result.error_bound == pytest.approx(2.0 * hsv[order:].sum(), rel=1e-15)
        assert hsv[order] * (1 - 1e-8) <= error <= result.error_bound * (1 + 1e-8), order


@pytest.mark.parametrize("shift", SHIFTS)
def test_shift_back_poles_and_feedthrough(model, shift):
    sys = model.to_statespace()
    rng = np.random.default_rng(1)
    D = rng.standard_normal((sys.noutputs, sys.ninputs))
    sys = control.ss(sys.A, sys.B, sys.C, D)
    order = sys.nstates // 2
    result = shifted_balanced_truncation(sys, order, shift, return_transform=True)
    T, T_inv = result.transform.T, result.transform.T_inv
    Ab = T_inv @ (sys.A - shift * np.eye(sys.nstates)) @ T
    expected = np.sort_complex(np.linalg.eigvals(Ab[:order, :order] + shift * np.eye(order)))
    poles = np.sort_complex(result.reduced.poles())
    np.testing.assert_allclose(poles, expected, rtol=0.0, atol=1e-9 * np.abs(expected).max())
    np.testing.assert_allclose(
        result.reduced.B, (T_inv @ sys.B)[:order], rtol=0, atol=1e-9 * np.abs(T_inv @ sys.B).max()
    )
    np.testing.assert_allclose(result.reduced.C, (sys.C @ T)[:, :order], rtol=0, atol=1e-9 * np.abs(sys.C @ T).max())
    np.testing.assert_array_equal(result.reduced.D, D)
    # the reduced shifted model is asymptotically stable (sigma_r > sigma_{r+1} here)
    assert np.max(poles.real) < shift


def test_inputs_not_mutated(model):
    sys = model.to_statespace()
    arrays = [np.array(X) for X in (sys.A, sys.B, sys.C, sys.D)]
    copies = [X.copy() for X in arrays]
    shifted_balanced_truncation(sys, 2, 0.5, return_transform=True)
    shifted_balanced_truncation(tuple(arrays), 2, 0.5)
    shifted_balanced_truncation_arrays(*arrays, 2, 0.5)
    for X, X0 in zip(arrays, copies):
        np.testing.assert_array_equal(X, X0)
    for X, X0 in zip((sys.A, sys.B, sys.C, sys.D), copies):
        np.testing.assert_array_equal(X, X0)


# control.tf(ss) of the MIMO test models warns about tiny leading numerator coefficients
@pytest.mark.filterwarnings("ignore:Badly conditioned filter coefficients")
def test_transfer_function_tuple_and_model_inputs_agree(model):
    sys = model.to_statespace()
    shift, order = 0.5, 3
    reference = shifted_balanced_truncation(sys, order, shift)
    others = {
        "tuple": shifted_balanced_truncation((sys.A, sys.B, sys.C, sys.D), order, shift),
        "model": shifted_balanced_truncation(model, order, shift),
    }
    # python-control realizes a transfer function with slycot td04ad: minimal for SISO, for MIMO
    # a larger realization whose extra Hankel singular values are numerically zero
    others["tf"] = shifted_balanced_truncation(control.tf(sys), order, shift)
    n = sys.nstates
    for name, other in others.items():
        hsv = other.hankel_singular_values
        np.testing.assert_allclose(
            hsv[:n],
            reference.hankel_singular_values,
            rtol=1e-7,
            atol=1e-9 * reference.hankel_singular_values[0],
            err_msg=name,
        )
        assert np.all(hsv[n:] < 1e-12 * hsv[0]), name
        assert other.error_bound == pytest.approx(
            reference.error_bound, rel=1e-6, abs=1e-9 * reference.hankel_singular_values[0]
        )
        for s in (shift + 0.7j, shift + 3.0j, 1j, 2.0):
            ours = freqresp(
                *(np.asarray(X) for X in (other.reduced.A, other.reduced.B, other.reduced.C, other.reduced.D)), s
            )
            ref = freqresp(reference.reduced.A, reference.reduced.B, reference.reduced.C, reference.reduced.D, s)
            np.testing.assert_allclose(ours, ref, rtol=0.0, atol=1e-7 * np.abs(ref).max(), err_msg=name)


def test_result_is_frozen_and_read_only(model):
    result = shifted_balanced_truncation(model, 2, 0.5, return_transform=True)
    assert isinstance(result, ReductionResult)
    assert result.method == "shifted_bt" and result.shift == 0.5 and result.order == 2
    with pytest.raises(AttributeError):
        result.order = 3
    reduced = result.reduced
    for array in (
        result.hankel_singular_values,
        result.transform.T,
        result.transform.T_inv,
        reduced.A,
        reduced.B,
        reduced.C,
        reduced.D,
    ):
        assert not array.flags.writeable
    with pytest.raises(ValueError, match="read-only"):
        reduced.A[0, 0] = 1.0


def test_registered_method_is_the_public_function(model):
    method = get_method("shifted_bt")
    a = method(model, 2, 0.5)
    b = shifted_balanced_truncation(model, 2, 0.5)
    np.testing.assert_array_equal(a.reduced.A, b.reduced.A)


def test_double_integrator_matches_closed_form_hankel_singular_values():
    """G(s) = 1/s^2 (a rigid-body mode) shifted by a: G(s + a) = 1/(s + a)^2.

    Closed form, derived by hand: the realization A = [[-a, 1], [0, -a]], B = [0; 1], C = [1, 0]
    has Gramians P = [[1/(4a^3), 1/(4a^2)], [1/(4a^2), 1/(2a)]] and
    Q = [[1/(2a), 1/(4a^2)], [1/(4a^2), 1/(4a^3)]], so eig(PQ) = ((3 +- 2 sqrt 2)/16)/a^4 and
    sigma = (sqrt(2) +- 1)/(4 a^2).
    """
    G = control.tf([1.0], [1.0, 0.0, 0.0])
    for a in (0.1, 0.5, 3.0):
        closed_form = np.array([np.sqrt(2.0) + 1.0, np.sqrt(2.0) - 1.0]) / (4.0 * a**2)
        result = shifted_balanced_truncation(G, 1, a)
        np.testing.assert_allclose(result.hankel_singular_values, closed_form, rtol=1e-12)
        # the bound 2 sigma_2 holds on Re s = a for the first-order model
        error = shifted_hinf_error(G, result.reduced, a)
        assert closed_form[1] * (1 - 1e-8) <= error <= 2.0 * closed_form[1] * (1 + 1e-8)


# --- checks behind the errata of section 3 (docs/errata.md, "Section 3: the algorithm") -------
def three_mode_system():
    """1/s^2 + 1/(s^2 + 4) + 1/(s^2 + 25): rigid-body mode and two undamped flexible modes."""
    return control.tf([1.0], [1.0, 0.0, 0.0]) + control.tf([1.0], [1.0, 0.0, 4.0]) + control.tf([1.0], [1.0, 0.0, 25.0])


def test_minimality_is_kept_by_the_shift_although_rank_changes():
    """Theorem 2's proof argues from rank(J) = rank(J - aI); that is false with a pole at 0, while
    controllability/observability are invariant (PBH: [λI - (A - aI), B] = [(λ + a)I - A, B])."""
    sys = control.ss(three_mode_system())
    A, B, C = sys.A, sys.B, sys.C
    n, a = A.shape[0], 0.5
    assert np.linalg.matrix_rank(A) == n - 1  # the double pole at 0 is one Jordan block
    assert np.linalg.matrix_rank(A - a * np.eye(n)) == n
    for As in (A, A - a * np.eye(n)):
        assert np.linalg.matrix_rank(control.ctrb(As, B)) == n
        assert np.linalg.matrix_rank(control.obsv(As, C)) == n


def test_bound_holds_on_re_s_equal_a_but_not_on_the_imaginary_axis():
    G = control.tf([1.0], [1.0, 0.0, 0.0]) + control.tf([0.1], [1.0, 0.02, 100.0])
    result = shifted_balanced_truncation(G, 2, 0.5)
    assert shifted_hinf_error(G, result.reduced, 0.5) <= result.error_bound
    # on Re s = 0 the error is unbounded (G has poles there, G_r does not)
    assert shifted_hinf_error(G, result.reduced, 0.0) == float("inf")
    # and close to the axis it is already far above the bound
    assert shifted_hinf_error(G, result.reduced, 0.1) > 100 * result.error_bound


def test_imaginary_axis_poles_are_not_kept():
    """Remark 3 claims the imaginary-axis poles are kept; for this system no reduced order keeps
    any of them and every reduced model has poles in the open right half plane."""
    G = three_mode_system()
    for order in range(1, 6):
        poles = shifted_balanced_truncation(G, order, 0.5).reduced.poles()
        assert np.min(np.abs(poles.real)) > 1e-3, (order, poles)
        assert np.max(poles.real) > 0.0, (order, poles)


def test_example1_printed_reduced_model_has_a_right_half_plane_pole():
    """Example 1 (section 4): printed H_r denominator s^2 + 3.3671e-3 s - 3.3552e-4 (5
    significant digits): a negative constant term means one real pole in the right half plane."""
    poles = np.roots([1.0, 3.3671e-3, -3.3552e-4])
    np.testing.assert_allclose(np.sort(poles), [-0.020078, 0.016711], rtol=1e-4)


def test_time_domain_error_grows_like_exp_at():
    """Remark 2: H(t) - H_r(t) = e^{at} (Ĥ(t) - Ĥ_r(t)); a small shifted error does not give a
    small error on long horizons."""
    from flexred.reduction.algorithms.metrics import impulse_error

    G = control.tf([1.0], [1.0, 0.0, 0.0]) + control.tf([0.1], [1.0, 0.02, 100.0])
    result = shifted_balanced_truncation(G, 2, 0.5)
    assert impulse_error(G, result, 10.0, n_samples=2001).relative_error < 0.01
    assert impulse_error(G, result, 100.0, n_samples=20001).relative_error > 0.5


from hypothesis import HealthCheck, assume, given, settings  # noqa: E402
from hypothesis import strategies as st  # noqa: E402

from flexred.errors import MinimalityError  # noqa: E402


@settings(max_examples=40, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(
    n=st.integers(1, 5),
    m=st.integers(1, 3),
    p=st.integers(1, 3),
    n_rigid=st.integers(0, 2),
    shift=st.floats(0.05, 3.0),
    order_fraction=st.floats(0.0, 1.0),
    seed=st.integers(0, 2**31 - 1),
)
def test_property_bound_and_shifted_stability(n, m, p, n_rigid, shift, order_fraction, seed):
    n_rigid = min(n_rigid, n)
    model = random_second_order(n, m, p, n_rigid, seed)
    sys = model.to_statespace()
    order = 1 + int(order_fraction * (sys.nstates - 2))
    try:
        result = shifted_balanced_truncation(sys, order, shift)
    except MinimalityError:
        assume(False)  # numerically non-minimal draw: a documented error, not a property failure
    hsv = result.hankel_singular_values
    assume(hsv[order - 1] > hsv[order] * (1 + 1e-6))  # no tie at the truncation point
    error = shifted_hinf_error(sys, result.reduced, shift)
    # the computed error cannot go below rounding level (~eps * ||G||_H-inf <= eps * 2 sum sigma)
    # even when the exact bound does (e.g. K = 0: two states carry sigma ~ 1e-34 and 1e-80)
    rounding_floor = 1e-12 * hsv[0]
    assert hsv[order] * (1 - 1e-8) <= error <= result.error_bound * (1 + 1e-8) + rounding_floor
    assert np.max(result.reduced.poles().real) < shift


def test_reduced_model_keeps_signal_names_and_flag_checked():
    from flexred.errors import FlexredTypeError

    model = random_second_order(3, 2, 2, 1, seed=5)
    model = SecondOrderModel(
        M=model.M, K=model.K, B=model.B, C=model.C, inputs=("tau1", "tau2"), outputs=("th2", "th3")
    )
    result = shifted_balanced_truncation(model, 3, 0.5)
    assert result.reduced.input_labels == ["tau1", "tau2"]
    assert result.reduced.output_labels == ["th2", "th3"]
    assert result.reduced.state_labels == ["xb[0]", "xb[1]", "xb[2]"]
    with pytest.raises(FlexredTypeError, match="return_transform must be True or False"):
        shifted_balanced_truncation(model, 3, 0.5, return_transform="yes")


def test_result_pickles_across_processes():
    """ReductionResult must survive pickling (process-based sweeps), arrays read-only again."""
    import pickle

    model = random_second_order(3, 1, 2, 1, seed=8)
    result = shifted_balanced_truncation(model, 3, 0.5, return_transform=True)
    clone = pickle.loads(pickle.dumps(result))
    for name in ("A", "B", "C", "D"):
        np.testing.assert_array_equal(getattr(clone.reduced, name), getattr(result.reduced, name))
    assert clone.reduced.output_labels == result.reduced.output_labels
    np.testing.assert_array_equal(clone.hankel_singular_values, result.hankel_singular_values)
    np.testing.assert_array_equal(clone.transform.T_inv, result.transform.T_inv)
    assert (clone.shift, clone.order, clone.error_bound, clone.method) == (
        result.shift,
        result.order,
        result.error_bound,
        result.method,
    )
    assert not clone.hankel_singular_values.flags.writeable and not clone.transform.T.flags.writeable
