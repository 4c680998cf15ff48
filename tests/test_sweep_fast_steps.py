"""The batched structure-preserving reduction and the closed-form step errors of the sweep kernel.

``sweep_kernel.structure_bt`` reduces a stack of models at once and ``modal_step_response_errors``
evaluates both step responses in closed form (modal models: ``(1 - cos ωt)/ω²`` per flexible mode,
``t²/2`` per rigid mode). The references are independent of the kernel: the per-configuration
registry method ``flexred.reduction.reductors.structure.structure_bt`` (scipy Lyapunov solver, scipy ``eigh``)
and the sampled step responses of ``flexred.reduction.algorithms.metrics.sampled_step_response`` (python-control,
exact zero-order-hold discretization) of the full and reduced state-space models.

Tolerances: the two routes compute the same mathematics with different factorizations, so they
agree to rounding; the bounds below (1e-10 relative, 1e-9 for step errors) leave a factor ~1000 over
the largest differences seen (1e-13).
"""

from __future__ import annotations

import numpy as np
import pytest

from flexred.models.errors import FlexredValueError
from flexred.reduction.sweep import kernel
from flexred.reduction.algorithms.metrics import sampled_step_response
from flexred.reduction.reductors.methods import get_method

SHIFT = 0.2
RTOL = 1e-10
STEP_RTOL = 1e-9


@pytest.fixture(scope="module", params=[("radial", 6), ("tangential", 4), ("coupled", 12), ("coupled", 8)],
                ids=lambda x: f"{x[0]}-{x[1]}")  # fmt: skip
def case(request):
    from flexred import codegen
    from flexred.reduction.sweep import default_parameters

    name, order = request.param
    model = codegen.load(name)
    params = default_parameters(model)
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
            ref_moment = (
                np.asarray(reduced.C) @ np.linalg.matrix_power(np.asarray(reduced.A), 2 * j + 1) @ np.asarray(reduced.B)
            )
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
    import flexred.reduction.sweep.chunk as chunk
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


# ------------------------------------------------------------------ modes without input-output effect


@pytest.fixture(scope="module")
def right_angle():
    """The coupled model at θ2 = 90°, θ3 = 0° and 180° (two flexible modes without input-output effect
    each) and at θ2 = 45°, θ3 = 60° (a regular configuration in the same stack)."""
    from flexred import codegen
    from flexred.reduction.sweep import default_parameters

    model = codegen.load("coupled")
    params = default_parameters(model)
    angles = np.radians([[0.0, 90.0, 0.0], [0.0, 45.0, 60.0], [0.0, 90.0, 180.0]])
    M, K = model.M_K_batch(angles, params)
    modal = kernel.modal_form(M, K, np.asarray(model.B, float), np.asarray(model.C, float))
    return modal, [model.second_order(a, params) for a in angles]


@pytest.mark.parametrize("order", [6, 8, 10, 12])
def test_modes_without_input_output_effect_are_reduced_on_the_kernel(right_angle, order):
    """Before, these configurations were handed to the per-configuration method (which imports
    python-control); now the kernel drops the modes as the canonical form does, with the same
    numbers. At order 12 (above the minimal order 10 there) both refuse: invalid, no HSVs."""
    modal, seconds = right_angle
    red = kernel.structure_bt(modal, SHIFT, order, dc_correction=True)
    assert not red.irregular.any()
    A, B, C = red.state_space(order)
    times = np.linspace(0.0, 5.0, 201)
    error, peak = kernel.modal_step_response_errors(modal, red, times, per_channel=True)
    for k, second in enumerate(seconds):
        try:
            ref = get_method("structure_bt")(second, order, SHIFT, dc_correction=True)
        except FlexredValueError:
            assert k != 1 and order == 12
            assert not red.valid[k] and np.isnan(red.hsv[k]).all() and np.isnan(error[k]).all()
            continue
        assert red.valid[k]
        reduced = ref.reduced
        np.testing.assert_allclose(red.hsv[k], ref.hankel_singular_values, rtol=0, atol=RTOL * red.hsv[k, 0])
        for ours, theirs in ((A[k], reduced.A), (B[k], reduced.B), (C[k], reduced.C), (red.D[k], reduced.D)):
            theirs = np.asarray(theirs)
            np.testing.assert_allclose(ours, theirs, rtol=0, atol=1e-8 * max(1.0, np.abs(theirs).max()))
        y_full = sampled_step_response(second.to_statespace(), times)
        y_red = sampled_step_response(reduced, times)
        scale = np.abs(y_full).max()
        np.testing.assert_allclose(peak[k], np.abs(y_full).max(axis=0), rtol=0, atol=STEP_RTOL * scale)
        np.testing.assert_allclose(error[k], np.abs(y_full - y_red).max(axis=0), rtol=0, atol=STEP_RTOL * scale)


# ------------------------------------------------------------------ the peaks without the rigid blocks


@pytest.mark.parametrize("nt", [2, 37, 501])
def test_peaks_with_the_rigid_part_only_where_it_decides_are_the_peaks_of_the_sum(nt):
    """``_peaks_with_rigid`` adds R0 t²/2 only in the blocks that can hold the peak; the result is
    the largest |R0 t²/2 + y_flex| over all samples bit for bit (the same floating-point sums).
    Channels where the rigid part dominates, where the flexible part does (small R0, of either
    sign), and without rigid part (R0 = 0); sample counts that do not fill the last block."""
    rng = np.random.default_rng(3)
    dt = 0.01
    L, J = kernel._time_blocks(nt)
    N, p, m = 5, 3, 4
    y_flex = rng.standard_normal((N, p, L, J, m)) * np.linspace(0.1, 3.0, L * J).reshape(1, 1, L, J, 1)
    R0 = rng.standard_normal((N, p, m)) * np.array([1e3, 1.0, 1e-4])[None, :, None]
    R0[:, :, 0] = 0.0
    R0[0, 1] *= -1.0
    k = (np.arange(J)[None, :] * L + np.arange(L)[:, None]).T.reshape(-1)[:nt]  # sample index in block order (j, l)
    t = dt * k
    blocks = y_flex.transpose(0, 1, 3, 2, 4).reshape(N, p, J * L, m)[:, :, :nt]
    brute = np.abs(blocks + R0[:, :, None, :] * (0.5 * t * t)[None, None, :, None]).max(axis=2)
    got = kernel._peaks_with_rigid(y_flex.copy(), R0, dt, nt)
    np.testing.assert_array_equal(got, brute)


def test_closed_form_step_errors_against_a_scipy_simulation():
    """A small model (one rigid and three flexible modes, two inputs, two outputs): the kernel's
    per-channel step errors and peaks against scipy.signal.lsim of the full and the reduced
    first-order models (a time-domain simulation, exact for a constant input up to its expm)."""
    import scipy.signal

    rng = np.random.default_rng(11)
    n = 4
    M = np.eye(n) + 0.1 * np.diag(rng.uniform(size=n))
    K = np.diag([0.0, 2.0, 7.0, 20.0])
    K[1:, 1:] += 0.3 * np.ones((3, 3))
    Bq, Cq = rng.standard_normal((n, 2)), rng.standard_normal((2, n))
    modal = kernel.modal_form(M[None], K[None], Bq, Cq)
    red = kernel.structure_bt(modal, SHIFT, 4, dc_correction=False)
    assert red.valid[0] and red.n_rigid[0] == 1
    times = np.linspace(0.0, 6.0, 301)
    error, peak = kernel.modal_step_response_errors(modal, red, times, per_channel=True)
    A_full = np.block([[np.zeros((n, n)), np.eye(n)], [-np.linalg.solve(M, K), np.zeros((n, n))]])
    B_full = np.vstack([np.zeros((n, 2)), np.linalg.solve(M, Bq)])
    C_full = np.hstack([Cq, np.zeros((2, n))])
    A_r, B_r, C_r = (x[0] for x in red.state_space(4))
    ones = np.ones_like(times)
    for j in range(2):
        _, y, _ = scipy.signal.lsim((A_full, B_full[:, j : j + 1], C_full, np.zeros((2, 1))), ones, times)
        _, y_r, _ = scipy.signal.lsim((A_r, B_r[:, j : j + 1], C_r, red.D[0][:, j : j + 1]), ones, times)
        scale = np.abs(y).max()
        np.testing.assert_allclose(peak[0, :, j], np.abs(y).max(axis=0), rtol=0, atol=1e-9 * scale)
        np.testing.assert_allclose(error[0, :, j], np.abs(y - y_r).max(axis=0), rtol=0, atol=1e-9 * scale)
