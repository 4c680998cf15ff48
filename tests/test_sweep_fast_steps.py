"""The batched structure-preserving reduction and the closed-form step errors of the sweep kernel.

``sweep_kernel.structure_bt`` reduces a stack of models at once and ``modal_step_response_errors``
evaluates both step responses in closed form (modal models: ``(1 - cos ωt)/ω²`` per flexible mode,
``t²/2`` per rigid mode). The references are independent of the kernel: the per-configuration
registry method ``flexred.reduction.structure.structure_bt`` (scipy Lyapunov solver, scipy ``eigh``)
and the sampled step responses of ``flexred.reduction.metrics.sampled_step_response`` (python-control,
exact zero-order-hold discretization) of the full and reduced state-space models.

Tolerances: the two routes compute the same mathematics with different factorizations, so they
agree to rounding; the bounds below (1e-10 relative, 1e-9 for step errors) leave a factor ~1000 over
the largest differences seen (1e-13).
"""

from __future__ import annotations

import numpy as np
import pytest

from flexred.models.errors import FlexredValueError
from flexred.reduction import sweep_kernel as kernel
from flexred.reduction.metrics import sampled_step_response
from flexred.reduction.methods import get_method

SHIFT = 0.2
RTOL = 1e-10
STEP_RTOL = 1e-9


@pytest.fixture(scope="module", params=[("radial", 6), ("tangential", 4), ("coupled", 12), ("coupled", 8)],
                ids=lambda x: f"{x[0]}-{x[1]}")  # fmt: skip
def case(request):
    from flexred import codegen
    from flexred.reduction.sweep import _default_parameters

    name, order = request.param
    model = codegen.load(name)
    params = _default_parameters(model)
    rng = np.random.default_rng(7)
    angles = np.radians(np.c_[np.zeros(4), rng.uniform(0, 90, 4), rng.uniform(0, 180, 4)])
    angles[0] = np.radians([0.0, 60.0, 60.0])  # Example 2's configuration
    M, K = model.M_K_batch(angles, params)
    B, C = np.asarray(model.B, float), np.asarray(model.C, float)
    modal = kernel.modal_form(M, K, B, C)
    red = kernel.structure_bt(modal, SHIFT, order, dc_correction=True)
    seconds = [model.second_order(a, params) for a in angles]
    refs = [get_method("structure_bt")(s, order, SHIFT, dc_correction=True) for s in seconds]
    return model, order, modal, red, seconds, refs


def test_batched_structure_bt_gives_the_per_configuration_models(case):
    _, order, modal, red, _, refs = case
    assert red.valid.all() and (red.order == order).all()
    A, B, C = red.state_space(order)
    for k, ref in enumerate(refs):
        reduced = ref.reduced
        # invariants, not realizations: poles, DC gain (D and the Markov-like moments C A^j B), HSVs
        poles_ref = np.sort(np.abs(np.linalg.eigvals(np.asarray(reduced.A)).imag))
        poles = np.sort(np.abs(np.linalg.eigvals(A[k]).imag))
        assert np.abs(poles - poles_ref).max() <= RTOL * poles_ref.max()
        assert np.all(np.linalg.eigvals(A[k]).real == 0.0)  # exactly on the axis (modal blocks)
        np.testing.assert_allclose(red.D[k], reduced.D, rtol=0, atol=RTOL * np.abs(reduced.D).max())
        np.testing.assert_allclose(red.hsv[k], ref.hankel_singular_values, rtol=0, atol=RTOL * red.hsv[k, 0])
        # the same realization (canonical modal coordinates, signs as the per-configuration method's)
        for ours, theirs in ((A[k], reduced.A), (B[k], reduced.B), (C[k], reduced.C)):
            theirs = np.asarray(theirs)
            np.testing.assert_allclose(ours, theirs, rtol=0, atol=1e-8 * max(1.0, np.abs(theirs).max()))
        for j in range(3):
            ref_moment = np.asarray(reduced.C) @ np.linalg.matrix_power(np.asarray(reduced.A), 2 * j + 1) @ np.asarray(reduced.B)
            moment = C[k] @ np.linalg.matrix_power(A[k], 2 * j + 1) @ B[k]
            np.testing.assert_allclose(moment, ref_moment, rtol=0, atol=RTOL * max(1.0, np.abs(ref_moment).max()))


def test_closed_form_step_errors_equal_the_sampled_route(case):
    _, _, modal, red, seconds, refs = case
    times = np.linspace(0.0, 5.0, 501)
    error, peak = kernel.modal_step_response_errors(modal, red, times)
    for k, (second, ref) in enumerate(zip(seconds, refs)):
        y_full = sampled_step_response(second.to_statespace(), times)
        y_red = sampled_step_response(ref.reduced, times)
        assert abs(peak[k] - np.abs(y_full).max()) <= STEP_RTOL * np.abs(y_full).max()
        assert abs(error[k] - np.abs(y_full - y_red).max()) <= STEP_RTOL * np.abs(y_full).max()


def test_closed_form_step_errors_equal_the_zero_order_hold_route(case):
    """The same reduced models through the generic route (exponential of the reduced A, doubling)."""
    _, order, modal, red, _, _ = case
    times = np.linspace(0.0, 12.0, 301)
    A, B, C = red.state_space(order)
    e_modal, p_modal = kernel.modal_step_response_errors(modal, red, times)
    e_zoh, p_zoh = kernel.step_response_errors(modal, A, B, C, red.D, times)
    np.testing.assert_allclose(p_modal, p_zoh, rtol=STEP_RTOL)
    np.testing.assert_allclose(e_modal, e_zoh, rtol=0, atol=STEP_RTOL * p_zoh.max())


def test_without_dc_correction_the_feedthrough_is_zero(case):
    _, order, modal, _, seconds, _ = case
    red = kernel.structure_bt(modal, SHIFT, order, dc_correction=False)
    assert np.all(red.D == 0.0)
    ref = get_method("structure_bt")(seconds[1], order, SHIFT, dc_correction=False).reduced
    times = np.linspace(0.0, 5.0, 201)
    error, _ = kernel.modal_step_response_errors(modal, red, times)
    y_full = sampled_step_response(seconds[1].to_statespace(), times)
    y_red = sampled_step_response(ref, times)
    assert abs(error[1] - np.abs(y_full - y_red).max()) <= STEP_RTOL * np.abs(y_full).max()


def test_each_model_of_a_stack_is_reduced_independently(case):
    """Reducing a model alone or in a stack gives the same numbers (the sweep de-duplicates on this)."""
    _, order, modal, red, _, _ = case
    one = kernel.structure_bt(kernel._sub_modal(modal, np.array([2]), slice(None)), SHIFT, order, dc_correction=True)
    for name in ("omega2", "beta", "gamma", "D", "hsv"):
        np.testing.assert_array_equal(getattr(one, name)[0], getattr(red, name)[2])


def test_orders_below_the_rigid_part_are_invalid_not_wrong():
    rng = np.random.default_rng(0)
    n = 4
    M = np.broadcast_to(np.eye(n), (3, n, n)).copy()
    K = np.zeros((3, n, n))
    K[:, 1:, 1:] = np.diag([1.0, 4.0, 9.0])
    K[2, 1:, 1:] = np.diag([0.0, 4.0, 9.0])  # the third model has two rigid modes
    modal = kernel.modal_form(M, K, rng.standard_normal((n, 2)), rng.standard_normal((2, n)))
    red = kernel.structure_bt(modal, SHIFT, 2, dc_correction=True)
    assert red.valid.tolist() == [True, True, False]
    assert np.isnan(red.omega2[2]).all() and np.isnan(red.D[2]).all()
    error, peak = kernel.modal_step_response_errors(modal, red, np.linspace(0.0, 1.0, 11))
    assert np.isfinite(error[:2]).all() and np.isnan(error[2]) and np.isnan(peak[2])
    odd = kernel.structure_bt(modal, SHIFT, 3, dc_correction=True)  # the per-configuration method raises
    assert not odd.valid.any() and np.isnan(odd.omega2).all()
    with pytest.raises(FlexredValueError, match="uniform grid"):
        kernel.modal_step_response_errors(modal, red, np.array([0.0, 0.1, 0.3]))


# ------------------------------------------------------------------ through sweep()


@pytest.fixture(scope="module")
def coupled_sweeps():
    """The same coupled sweep with structure_bt on the batched kernel and through the per-configuration method."""
    import flexred.reduction.sweep_chunk as chunk
    from flexred.reduction.sweep import sweep

    out = {}
    for dc in (False, True):
        kw = dict(theta2="0:90:3", theta3="0:180:4", method="structure_bt", order=10, shift=SHIFT, executor="serial",
                  progress=False, dc_correction=dc)  # fmt: skip
        batched = sweep("coupled", **kw)
        original = chunk.BATCHED_FIXED_ORDER_METHODS
        chunk.BATCHED_FIXED_ORDER_METHODS = ()
        try:
            generic = sweep("coupled", **kw)
        finally:
            chunk.BATCHED_FIXED_ORDER_METHODS = original
        out[dc] = (batched, generic)
    return out


@pytest.mark.parametrize("dc", [False, True], ids=["no-dc", "dc"])
def test_sweep_structure_bt_on_the_kernel_equals_the_per_configuration_route(coupled_sweeps, dc):
    batched, generic = coupled_sweeps[dc]
    # at θ2 = 90°, θ3 = 0° and 180° two modes have no input-output effect: the canonical form drops them,
    # 10 states remain (the McMillan degree), so order 10 is the minimal model itself there: both
    # routes return it (status 0) and its step error vanishes
    np.testing.assert_array_equal(batched.status.values, generic.status.values)
    assert int((batched.status != 0).sum()) == 0
    if not dc:
        exact = batched.sel(theta2=90.0, theta3=[0.0, 180.0])
        assert float(exact.step_error_rel.max()) <= 1e-8
    assert (np.nanmax(np.abs(batched.D_r.values)) > 0) == dc
    for name in ("hsv", "D_r", "A_r", "B_r", "C_r", "step_error", "step_error_rel"):
        a, b = batched[name].values, generic[name].values
        assert np.array_equal(np.isnan(a), np.isnan(b)), name
        a, b = np.nan_to_num(a), np.nan_to_num(b)
        assert np.abs(a - b).max() <= 1e-8 * max(1.0, np.abs(b).max()), name
    ok = batched.status.values == 0
    pa = np.sort(np.abs(batched.poles_reduced.values[ok].imag), -1)
    pb = np.sort(np.abs(generic.poles_reduced.values[ok].imag), -1)
    assert np.abs(pa - pb).max() <= RTOL * pb.max()
    assert np.all(batched.poles_reduced.values[ok].real == 0.0) and (batched.n_rhp_poles.values[ok] == 0).all()
    np.testing.assert_array_equal(batched.order.values, generic.order.values)
    assert np.isnan(batched.bound.values).all()


def test_sweep_structure_bt_step_error_against_python_control(coupled_sweeps):
    """At two grid points: the dataset's step error against python-control step responses of the
    per-configuration method's reduced model and the full model (rtol 1e-9 of the peak)."""
    import json

    from flexred import codegen

    batched, _ = coupled_sweeps[False]
    model = codegen.load("coupled")
    params = json.loads(batched.attrs["parameters_json"])
    times = np.linspace(0.0, float(batched.attrs["horizon"]), int(batched.attrs["n_time"]))
    for t2, t3 in ((45.0, 60.0), (90.0, 120.0)):
        second = model.second_order(np.radians([0.0, t2, t3]), params)
        reduced = get_method("structure_bt")(second, 10, SHIFT).reduced
        y_full = sampled_step_response(second.to_statespace(), times)
        y_red = sampled_step_response(reduced, times)
        point = batched.sel(theta2=t2, theta3=t3)
        peak = np.abs(y_full).max()
        assert abs(float(point.step_error) - np.abs(y_full - y_red).max()) <= STEP_RTOL * peak
        # per channel, relative to the channel's peak; channels without response (the radial and
        # tangential subsystems are decoupled at these angles: zero blocks) are NaN
        channel_peak = np.abs(y_full).max(axis=0)
        channel_error = np.abs(y_full - y_red).max(axis=0)
        got = point.step_error_rel_channel.transpose("output", "input").values
        responds = channel_peak > 1e-10 * peak
        assert np.array_equal(np.isfinite(got), responds)
        assert np.all(np.abs(got[responds] * channel_peak[responds] - channel_error[responds]) <= STEP_RTOL * peak)
        assert float(point.step_error_rel) == np.nanmax(got)
