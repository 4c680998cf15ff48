"""Error measures (reduction/algorithms/metrics.py) against closed forms and independent computations."""

from __future__ import annotations

import control
import numpy as np
import pytest
import scipy.optimize

from flexred.errors import DimensionError, FlexredTypeError, FlexredValueError
from flexred.reduction import shifted_balanced_truncation
from flexred.reduction.algorithms.metrics import (
    ResponseError,
    impulse_error,
    sampled_impulse_response,
    sampled_step_response,
    shifted_hinf_error,
    step_error,
)

T = 4.0
N = 401


def times():
    return np.linspace(0.0, T, N)


@pytest.mark.parametrize(
    "num,den,step,impulse",
    [
        ([1.0], [1.0, 0.0], lambda t: t, lambda t: np.ones_like(t)),  # integrator
        ([1.0], [1.0, 0.0, 0.0], lambda t: t**2 / 2, lambda t: t),  # rigid body
        ([1.0], [1.0, 1.0], lambda t: 1 - np.exp(-t), lambda t: np.exp(-t)),
        ([9.0], [1.0, 0.0, 9.0], lambda t: 1 - np.cos(3 * t), lambda t: 3 * np.sin(3 * t)),  # flexible mode
        ([1.0, 0.0, 4.0], [1.0, 0.0, 9.0], lambda t: (4 + 5 * np.cos(3 * t)) / 9, lambda t: -5 / 3 * np.sin(3 * t)),
    ],
    ids=["1/s", "1/s^2", "1/(s+1)", "9/(s^2+9)", "(s^2+4)/(s^2+9)"],
)
def test_sampled_responses_match_closed_forms(num, den, step, impulse):
    G = control.tf(num, den)
    t = times()
    y = sampled_step_response(G, t)
    assert y.shape == (N, 1, 1)
    np.testing.assert_allclose(y[:, 0, 0], step(t), rtol=0, atol=1e-12 * max(1.0, np.abs(step(t)).max()))
    h = sampled_impulse_response(G, t)
    np.testing.assert_allclose(h[:, 0, 0], impulse(t), rtol=0, atol=1e-12 * max(1.0, np.abs(impulse(t)).max()))


def test_mimo_step_response_matches_control_step_response():
    rng = np.random.default_rng(0)
    sys = control.rss(6, 3, 2, strictly_proper=False)
    sys = control.ss(sys.A, sys.B, sys.C, rng.standard_normal((3, 2)))
    t = times()
    y = sampled_step_response(sys, t)
    ref = control.step_response(sys, T=t)  # independent: python-control's simulation
    np.testing.assert_allclose(y, np.moveaxis(ref.outputs, -1, 0), rtol=0, atol=1e-9 * np.abs(y).max())


def test_step_error_fields_and_definitions():
    full = control.tf([1.0], [1.0, 0.0, 0.0]) + control.tf([0.1], [1.0, 0.02, 100.0])
    reduced = shifted_balanced_truncation(full, 2, 0.5)
    err = step_error(full, reduced, T, n_samples=N)
    assert isinstance(err, ResponseError) and err.kind == "step"
    assert err.times.shape == (N,) and err.full.shape == (N, 1, 1) and err.reduced.shape == (N, 1, 1)
    diff = np.abs(err.full - err.reduced)
    assert err.max_abs_error == diff.max()
    assert err.full_peak == np.abs(err.full).max()
    assert err.relative_error == err.max_abs_error / err.full_peak
    np.testing.assert_array_equal(err.channel_max_abs_error, diff.max(axis=0))
    assert err.horizon == T
    assert not err.full.flags.writeable
    y_reduced = sampled_step_response(reduced.reduced, err.times)
    np.testing.assert_array_equal(err.reduced, y_reduced)


def test_impulse_error_mimo_per_channel():
    rng = np.random.default_rng(3)
    A = -np.diag([1.0, 2.0, 3.0])
    B, C = rng.standard_normal((3, 2)), rng.standard_normal((2, 3))
    full = (A, B, C, np.zeros((2, 2)))
    reduced = (A[:2, :2], B[:2], C[:, :2], np.zeros((2, 2)))
    err = impulse_error(full, reduced, T, n_samples=N)
    t = times()
    # the dropped state contributes C[i, 2] B[2, j] exp(-3 t), largest at t = 0
    expected = np.abs(np.outer(C[:, 2], B[2]))
    np.testing.assert_allclose(err.channel_max_abs_error, expected, rtol=1e-13)
    assert err.full.shape == (N, 2, 2)
    np.testing.assert_allclose(
        err.full[:, 0, 1], sum(C[0, k] * B[k, 1] * np.exp(A[k, k] * t) for k in range(3)), rtol=0, atol=1e-13
    )


def _grid_peak(full, reduced, shift):
    """Independent estimate of sup_w sigma_max(G(a+jw) - G_r(a+jw)): dense grid + local refinement."""

    def gain(w):
        def H(sys):
            A, B, C, D = (np.asarray(X) for X in (sys.A, sys.B, sys.C, sys.D))
            return C @ np.linalg.solve((shift + 1j * w) * np.eye(A.shape[0]) - A, B) + D

        return np.linalg.svd(H(full) - H(reduced), compute_uv=False)[0]

    grid = np.concatenate([[0.0], np.logspace(-3, 3, 4000)])
    values = np.array([gain(w) for w in grid])
    k = int(np.argmax(values))
    lo, hi = grid[max(k - 1, 0)], grid[min(k + 1, grid.size - 1)]
    best = scipy.optimize.minimize_scalar(
        lambda w: -gain(w), bounds=(lo, hi), method="bounded", options={"xatol": 1e-12}
    )
    return max(values[k], -best.fun)


@pytest.mark.parametrize("shift", [0.2, 1.0])
def test_shifted_hinf_error_matches_frequency_grid(shift):
    full = control.ss(control.tf([1.0], [1.0, 0.0, 0.0]) + control.tf([2.0, 1.0], [1.0, 0.0, 25.0]))
    reduced = shifted_balanced_truncation(full, 2, shift).reduced
    value = shifted_hinf_error(full, reduced, shift)
    reference = _grid_peak(full, reduced, shift)
    assert reference <= value * (1 + 1e-9)
    assert value == pytest.approx(reference, rel=1e-6)


def test_shifted_hinf_error_zero_for_identical_models_and_feedthrough():
    G = control.ss(control.tf([1.0, 3.0], [1.0, 0.0, 4.0]))
    assert shifted_hinf_error(G, G, 0.5) == pytest.approx(0.0, abs=1e-12)
    G_d = control.ss(G.A, G.B, G.C, [[0.25]])
    assert shifted_hinf_error(G_d, G, 0.5) == pytest.approx(0.25, rel=1e-9)


def test_shifted_hinf_error_infinite_with_pole_on_the_line():
    # 1/s compared with 0 on Re s = 0: the pole lies on the line
    assert shifted_hinf_error(control.tf([1.0], [1.0, 0.0]), (0.0, 0.0, 0.0, 0.0), 0.0) == float("inf")


def test_metric_argument_errors():
    G = control.tf([1.0], [1.0, 1.0])
    with pytest.raises(DimensionError, match="outputs and inputs"):
        step_error(G, control.ss(-np.eye(1), np.ones((1, 2)), np.ones((1, 1)), np.zeros((1, 2))), T)
    with pytest.raises(DimensionError, match="outputs and inputs"):
        shifted_hinf_error(G, control.ss(-np.eye(1), np.ones((1, 2)), np.ones((1, 1)), np.zeros((1, 2))), 0.0)
    with pytest.raises(FlexredValueError, match="horizon must be > 0, got horizon=0.0"):
        step_error(G, G, 0.0)
    with pytest.raises(FlexredValueError, match="n_samples must be >= 2"):
        impulse_error(G, G, 1.0, n_samples=1)
    with pytest.raises(FlexredTypeError, match="n_samples must be an integer"):
        impulse_error(G, G, 1.0, n_samples=10.0)
    with pytest.raises(FlexredValueError, match="identically zero"):
        step_error((np.zeros((1, 1)), np.zeros((1, 1)), np.ones((1, 1)), np.zeros((1, 1))), G, 1.0)
    with pytest.raises(FlexredValueError, match="tol must be in"):
        shifted_hinf_error(G, G, 0.0, tol=2.0)
    with pytest.raises(FlexredValueError, match="continuous-time"):
        step_error(control.tf([1.0], [1.0, -0.5], dt=0.1), G, 1.0)
    with pytest.raises(FlexredValueError, match="overflow"):
        step_error(control.tf([1.0], [1.0, -200.0]), G, 10.0)
    with pytest.raises(FlexredValueError, match="uniformly spaced"):
        sampled_step_response(G, np.array([0.0, 1.0, 3.0]))
    with pytest.raises(FlexredValueError, match="start at 0"):
        sampled_impulse_response(G, np.array([1.0, 2.0, 3.0]))
    with pytest.raises(DimensionError, match="at least 2 samples"):
        sampled_step_response(G, np.array([0.0]))


@pytest.mark.parametrize("bad", [np.nan, np.inf])
def test_non_finite_times_rejected_naming_the_sample(bad):
    from flexred.errors import NonFiniteError

    grid = np.linspace(0.0, 1.0, 5)
    grid[3] = bad
    with pytest.raises(NonFiniteError, match=rf"times must contain only finite numbers, got times\[3\]={bad!r}"):
        sampled_step_response(control.tf([1.0], [1.0, 1.0]), grid)


def test_metrics_do_not_mutate_their_inputs():
    rng = np.random.default_rng(7)
    A = -np.diag([1.0, 2.0, 3.0]) + 0.1 * rng.standard_normal((3, 3))
    B, C, D = rng.standard_normal((3, 2)), rng.standard_normal((2, 3)), rng.standard_normal((2, 2))
    full = (A, B, C, D)
    reduced = (A[:2, :2].copy(), B[:2].copy(), C[:, :2].copy(), D.copy())
    copies = [X.copy() for X in full + reduced]
    t = np.linspace(0.0, 2.0, 11)
    t_copy = t.copy()
    step_error(full, reduced, 2.0, n_samples=11)
    impulse_error(full, reduced, 2.0, n_samples=11)
    sampled_step_response(full, t)
    sampled_impulse_response(full, t)
    shifted_hinf_error(full, reduced, 0.5)
    for X, X0 in zip(full + reduced, copies):
        np.testing.assert_array_equal(X, X0)
    np.testing.assert_array_equal(t, t_copy)
