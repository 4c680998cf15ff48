"""The horizon certificate (issue 4) is never below the exact error, and not uselessly loose.

"Exact error": step and impulse responses sampled exactly (zero-order-hold / matrix
exponential, :mod:`flexred.reduction.algorithms.metrics`) on a fine uniform grid; the sampled maximum is a lower
bound of the true supremum, so ``sampled <= certified`` must hold up to float round-off
(relative 1e-9).
"""

from __future__ import annotations

import control
import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from flexred.errors import DimensionError, FlexredValueError
from flexred.reduction.certificate import certified_order, certified_shift, horizon_certificate
from flexred.reduction.reductors.methods import METHODS
from flexred.reduction.algorithms.metrics import impulse_error, step_error
from _structure_models import random_model  # tests/ is on sys.path under pytest

ROUND_OFF = 1e-9


def _assert_certified(full, reduced, horizon, n_samples=4001):
    cert = horizon_certificate(full, reduced, horizon)
    step = step_error(full, reduced, horizon, n_samples=n_samples)
    impulse = impulse_error(full, reduced, horizon, n_samples=n_samples)
    scale_s = max(step.full_peak, 1.0)
    scale_i = max(impulse.full_peak, 1.0)
    assert np.all(step.channel_max_abs_error <= cert.step_bound + ROUND_OFF * scale_s), (
        step.channel_max_abs_error,
        cert.step_bound,
    )
    assert np.all(impulse.channel_max_abs_error <= cert.impulse_bound + ROUND_OFF * scale_i), (
        impulse.channel_max_abs_error,
        cert.impulse_bound,
    )
    return cert, step, impulse


def test_single_truncated_mode_is_bounded_and_tight_within_a_factor():
    # G = 1/(s² + 4), G_r = 1/4 (DC only): step error -cos(2t)/4, impulse error sin(2t)/2
    full = control.ss([[0, 1], [-4, 0]], [[0], [1]], [[1, 0]], 0)
    reduced = control.ss([[-1.0]], [[0.0]], [[0.0]], [[0.25]])  # a DC gain (the state is unreachable)
    for horizon in (1.0, 10.0, 50.0):
        cert, step, impulse = _assert_certified(full, reduced, horizon)
        assert step.max_abs_error == pytest.approx(0.25, rel=1e-6)
        # the bound grows like sqrt(ω T): a few times the true error, not orders of magnitude
        assert cert.step <= 0.25 * 3.0 * np.sqrt(2.0 * max(horizon, 1.0))
        assert cert.impulse <= 0.5 * 3.0 * np.sqrt(2.0 * max(horizon, 1.0))


def test_unstable_reduced_model_and_uncancelled_rigid_pole_stay_valid():
    # reduced model with a right-half-plane pole against a double integrator (error grows)
    full = control.ss([[0, 1], [0, 0]], [[0], [1]], [[1, 0]], 0)
    reduced = control.ss([[0.05, 1], [0.0004, -0.05]], [[0], [1]], [[1, 0]], 0)
    for horizon in (1.0, 20.0, 60.0):
        _assert_certified(full, reduced, horizon)
    # nothing cancels: error = t²/2, bound must cover it
    nothing = control.ss([[-1.0]], [[0.0]], [[0.0]], [[0.0]])
    cert, step, _ = _assert_certified(full, nothing, 10.0)
    assert step.max_abs_error == pytest.approx(50.0, rel=1e-9)
    assert cert.step < 50.0 * 20


@settings(max_examples=12, deadline=None)
@given(
    seed=st.integers(0, 10_000),
    n=st.integers(2, 6),
    n_rigid=st.integers(0, 2),
    method=st.sampled_from(["shifted_bt", "rigid_modal", "rigid_shifted_bt", "structure_bt", "structure_bt_free"]),
    shift=st.floats(0.02, 1.0),
    horizon=st.floats(0.5, 40.0),
    order_fraction=st.floats(0.0, 1.0),
)
def test_certificate_never_below_the_exact_error_on_random_systems(
    seed, n, n_rigid, method, shift, horizon, order_fraction
):
    n_rigid = min(n_rigid, n - 1)
    model = random_model(seed, n=n, n_rigid=n_rigid, m=1 + seed % 2, p=1 + seed % 3)
    order = 1 + int(order_fraction * (2 * n - 2.0001))
    if method in ("rigid_modal", "structure_bt", "structure_bt_free"):
        order -= order % 2
        order = max(order, 2)
    if method in ("rigid_modal", "rigid_shifted_bt", "structure_bt"):
        order = max(order, 2 * n_rigid)
    if order >= 2 * n:
        return
    try:
        result = METHODS[method](model, order, shift)
    except FlexredValueError:  # e.g. the report's method on a non-minimal shifted system
        return
    _assert_certified(model, result.reduced, horizon, n_samples=2001)


def test_certified_shift_returns_the_smallest_bound_among_candidates():
    model = random_model(11, n=5, n_rigid=1, m=1, p=1)
    choice = certified_shift(model, 6, 20.0, method="shifted_bt", shifts=[0.05, 0.2, 1.0])
    bounds = [c[2] for c in choice.candidates if c[2] is not None]
    assert choice.certificate.step == min(bounds)
    assert choice.result.shift in (0.05, 0.2, 1.0)


def test_certified_shift_default_candidates_cover_the_horizon_scale():
    model = random_model(11, n=5, n_rigid=1, m=1, p=1)
    horizon = 20.0
    choice = certified_shift(model, 6, horizon, method="structure_bt")
    shifts = [c[0] for c in choice.candidates]
    assert len(shifts) == 18 and shifts == sorted(shifts)
    w2 = np.linalg.eigvals(np.linalg.solve(model.M, model.K)).real
    omega_1 = np.sqrt(w2[w2 > 1e-9].min())  # smallest nonzero pole modulus
    assert np.isclose(min(shifts), min(0.1 / horizon, 1e-3 * max(1.0, omega_1)))
    bounds = [c[2] for c in choice.candidates if c[2] is not None]
    assert choice.certificate.step == min(bounds) and choice.result.shift in shifts
    # a failure at every shift is reported once, not once per shift
    with pytest.raises(FlexredValueError, match=r"all 18 shifts: order must be even") as info:
        certified_shift(model, 5, horizon, method="rigid_modal")
    assert str(info.value).count("order must be even") == 1


def test_certified_order_is_the_smallest_order_reaching_the_tolerance():
    model = random_model(12, n=5, n_rigid=1, m=1, p=1)
    bounds = {
        r: certified_shift(model, r, 10.0, method="rigid_modal", shifts=[0.1]).certificate.step for r in (2, 4, 6, 8)
    }
    tolerance = bounds[6] * 1.0001
    choice = certified_order(model, tolerance, 10.0, method="rigid_modal", shifts=[0.1], orders=[2, 4, 6, 8])
    expected = min(r for r, b in bounds.items() if b <= tolerance)
    assert choice.result.order == expected
    with pytest.raises(FlexredValueError, match="no order"):
        certified_order(model, min(bounds.values()) / 2, 10.0, method="rigid_modal", shifts=[0.1], orders=[2, 4, 6, 8])


def test_bad_arguments_raise():
    full = control.ss([[0, 1], [-4, 0]], [[0], [1]], [[1, 0]], 0)
    with pytest.raises(FlexredValueError, match="horizon"):
        horizon_certificate(full, full, 0.0)
    with pytest.raises(DimensionError, match="outputs"):
        horizon_certificate(full, control.ss([[-1.0]], [[1.0]], [[1.0], [1.0]], [[0.0], [0.0]]), 1.0)
    with pytest.raises(FlexredValueError, match="abscissa"):
        horizon_certificate(full, control.ss([[1.0]], [[1.0]], [[1.0]], 0), 1.0, weights=[0.5])
    with pytest.raises(FlexredValueError, match="method"):
        certified_shift(full, 1, 1.0, method="nope")


def _exact_channel_errors(full, reduced, horizon):
    """Per-channel sup of the step and impulse errors on a grid of >= 40 samples per fastest period."""
    from flexred.reduction._validation import system_arrays
    from flexred.reduction.algorithms.metrics import impulse_samples as sampled_impulse
    from flexred.reduction.algorithms.metrics import step_samples as sampled_step
    from flexred.reduction.studies.compare import _n_samples

    Af, Bf, Cf, Df = system_arrays(full)
    Ar, Br, Cr, Dr = system_arrays(reduced)
    n = 2 * _n_samples(horizon, Af, Ar)
    step = np.abs(sampled_step(Af, Bf, Cf, Df, horizon, n) - sampled_step(Ar, Br, Cr, Dr, horizon, n))
    impulse = np.abs(sampled_impulse(Af, Bf, Cf, horizon, n) - sampled_impulse(Ar, Br, Cr, horizon, n))
    peak = np.abs(sampled_step(Af, Bf, Cf, Df, horizon, n)).max()
    return step.max(axis=0), impulse.max(axis=0), peak


@pytest.mark.parametrize("name", ["example1", "example2"])
def test_certificate_holds_on_the_report_examples(name):
    from flexred.reduction.studies.compare import build_case

    case = build_case(name)
    models = [("printed", case.printed)]
    for method, order in (
        ("shifted_bt", 2),
        ("shifted_bt", 7),
        ("rigid_modal", 4),
        ("structure_bt", 6),
        ("rigid_shifted_bt", 5),
    ):
        models.append((f"{method}/{order}", METHODS[method](case.full, order, case.shift).reduced))
    for label, reduced in models:
        for horizon in case.horizons:
            cert = horizon_certificate(case.full, reduced, horizon)
            step, impulse, peak = _exact_channel_errors(case.full, reduced, horizon)
            assert np.all(step <= cert.step_bound * (1 + ROUND_OFF) + ROUND_OFF * peak), (label, horizon)
            assert np.all(impulse <= cert.impulse_bound * (1 + ROUND_OFF) + ROUND_OFF * peak), (label, horizon)


def test_fast_growing_reduced_model_gives_an_infinite_bound_without_overflow_warnings():
    full = control.ss([[0, 1], [0, 0]], [[0], [1]], [[1, 0]], 0)
    reduced = control.ss([[20.0]], [[1.0]], [[1.0]], 0)  # e^{20 t} on T = 50: e^{1000}
    with np.errstate(over="raise"):
        cert = horizon_certificate(full, reduced, 50.0)
    assert np.isinf(cert.step) and np.isinf(cert.impulse)
    assert np.isfinite(horizon_certificate(full, reduced, 1.0).step)
