"""Structure- and rigid-body-preserving reductions (issue 4): each method's promised property.

Test systems: random undamped ``M q'' + K q = B u``, ``y = C q`` with a chosen number of
rigid modes (``K = Y Yᵀ`` with ``Y`` of rank ``n - n_rigid``), seeded.
"""

from __future__ import annotations

import control
import numpy as np
import pytest
from hypothesis import example, given, settings
from hypothesis import strategies as st

from flexred.errors import FlexredTypeError, FlexredValueError, MinimalityError
from flexred.models.second_order import SecondOrderModel
from flexred.reduction.reductors.methods import METHODS
from flexred.reduction.reductors.structure import (
    as_modal_form,
    rigid_modal_truncation,
    rigid_shifted_balanced_truncation,
    structure_preserving_second_order,
)
from flexred.reduction.reductors.structure_modal import modal_form_from_statespace, modal_statespace

from _structure_models import random_model  # noqa: E402  (tests/ is on sys.path under pytest)

ON_AXIS_RTOL = 1e-12  # |Re λ| <= ON_AXIS_RTOL * spectral radius


def _poles(result) -> np.ndarray:
    return np.linalg.eigvals(result.reduced.A)


def _flexible_dc(sys, n_rigid_states: int) -> np.ndarray:
    """DC gain of the part of a block realization after its first ``n_rigid_states`` states."""
    A = np.asarray(sys.A)[n_rigid_states:, n_rigid_states:]
    B = np.asarray(sys.B)[n_rigid_states:]
    C = np.asarray(sys.C)[:, n_rigid_states:]
    return (-C @ np.linalg.solve(A, B) if A.size else 0.0) + np.asarray(sys.D)


def _full_flexible_dc(model) -> np.ndarray:
    form = as_modal_form(model)
    f = slice(form.n_rigid, None)
    return form.output_matrix[:, f] @ (form.input_matrix[f] / form.omega_squared[f, None])


def _rigid_gain(sys, n_rigid_states: int) -> np.ndarray:
    """``lim s² G_rigid(s)`` = C A B of the leading rigid block (Jordan blocks [[0, 1], [0, 0]])."""
    A = np.asarray(sys.A)[:n_rigid_states, :n_rigid_states]
    return np.asarray(sys.C)[:, :n_rigid_states] @ A @ np.asarray(sys.B)[:n_rigid_states]


# ---------------------------------------------------------------------------------------------
# rigid_modal


@pytest.mark.parametrize("n_rigid", [0, 1, 2])
@pytest.mark.parametrize("seed", [0, 1])
def test_rigid_modal_poles_are_full_model_poles_and_dc_is_kept(n_rigid, seed):
    model = random_model(seed, n_rigid=n_rigid)
    full_w = np.sqrt(np.clip(np.linalg.eigvals(np.linalg.solve(model.M, model.K)).real, 0, None))
    for order in range(max(2 * n_rigid, 2), 2 * model.n, 2):
        result = rigid_modal_truncation(model, order, 0.1, dc_correction=True)
        poles = _poles(result)
        assert result.order == order == result.reduced.nstates and result.method == "rigid_modal"
        assert np.all(poles.real == 0.0)  # exactly on the axis by construction
        assert np.count_nonzero(poles == 0.0) == 2 * n_rigid  # rigid double poles exact
        for w in np.abs(poles.imag[poles.imag > 0]):
            assert np.min(np.abs(full_w - w)) <= 1e-9 * full_w.max()
        np.testing.assert_allclose(
            _flexible_dc(result.reduced, 2 * n_rigid), _full_flexible_dc(model), rtol=1e-9, atol=1e-12
        )


def test_rigid_modal_keeps_largest_step_amplitude_modes():
    model = SecondOrderModel(np.eye(4), np.diag([0.0, 1.0, 4.0, 400.0]), np.ones((4, 1)), np.ones((1, 4)))
    result = rigid_modal_truncation(model, 4, 0.1, dc_correction=True)
    poles = _poles(result)
    # step amplitudes 1/ω²: 1 (ω = 1) > 1/4 > 1/400, so ω = 1 is kept; D = 1/4 + 1/400
    np.testing.assert_allclose(np.sort(np.abs(poles.imag)), [0, 0, 1, 1], atol=1e-14)
    np.testing.assert_allclose(result.reduced.D, [[0.25 + 0.0025]], rtol=1e-14)
    result_hsv = rigid_modal_truncation(model, 4, 0.1, ranking="hsv")
    assert result_hsv.reduced.nstates == 4


def test_rigid_modal_rigid_gain_is_exact():
    model = random_model(3, n_rigid=2)
    result = rigid_modal_truncation(model, 6, 0.2)
    form = as_modal_form(model)
    np.testing.assert_allclose(
        _rigid_gain(result.reduced, 4), form.output_matrix[:, :2] @ form.input_matrix[:2], rtol=1e-12, atol=1e-14
    )


# ---------------------------------------------------------------------------------------------
# rigid_shifted_bt


@pytest.mark.parametrize("n_rigid", [1, 2])
def test_rigid_shifted_bt_keeps_rigid_poles_and_dc(n_rigid):
    model = random_model(4, n_rigid=n_rigid)
    for order in range(2 * n_rigid, 2 * model.n):
        result = rigid_shifted_balanced_truncation(model, order, 0.05, dc_correction=True)
        A = np.asarray(result.reduced.A)
        rigid_block = A[: 2 * n_rigid, : 2 * n_rigid]
        assert np.all(np.linalg.eigvals(rigid_block) == 0.0)
        assert np.all(A[: 2 * n_rigid, 2 * n_rigid :] == 0.0) and np.all(A[2 * n_rigid :, : 2 * n_rigid] == 0.0)
        np.testing.assert_allclose(
            _flexible_dc(result.reduced, 2 * n_rigid), _full_flexible_dc(model), rtol=1e-8, atol=1e-11
        )


def test_rigid_shifted_bt_without_dc_correction_has_the_shifted_bound():
    model = random_model(5, n_rigid=1)
    result = rigid_shifted_balanced_truncation(model, 6, 0.05)  # dc_correction=False is the default
    assert np.all(np.asarray(result.reduced.D) == 0.0) and result.error_bound > 0
    assert rigid_shifted_balanced_truncation(model, 6, 0.05, dc_correction=True).error_bound is None


# ---------------------------------------------------------------------------------------------
# structure_bt (rigid exact) and structure_bt_free


@pytest.mark.parametrize("n_rigid", [0, 1, 2])
@pytest.mark.parametrize("shift", [0.02, 0.5])
def test_structure_bt_projects_M_K_definitely_and_keeps_rigid(n_rigid, shift):
    model = random_model(6, n_rigid=n_rigid)
    M, K = np.asarray(model.M), np.asarray(model.K)
    for order in range(max(2 * n_rigid, 2), 2 * model.n, 2):
        red = structure_preserving_second_order(model, order, shift, dc_correction=True)
        V, W = red.V, red.W
        k = order // 2
        assert red.M.shape == (k, k) and V.shape == W.shape == (model.n, k)
        # M_r = Wᵀ M V, K_r = Wᵀ K V, B_r = Wᵀ B, C_r = C V (up to the exact zeros put into the rigid rows)
        np.testing.assert_allclose(
            red.M, W.T @ M @ V, rtol=0, atol=1e-12 * np.abs(M).max() * np.abs(W).max() * np.abs(V).max()
        )
        np.testing.assert_allclose(
            red.K, W.T @ K @ V, rtol=0, atol=1e-10 * np.abs(K).max() * np.abs(W).max() * np.abs(V).max()
        )
        np.testing.assert_allclose(red.B, W.T @ np.asarray(model.B), rtol=0, atol=1e-10 * np.abs(red.B).max())
        np.testing.assert_allclose(red.C, np.asarray(model.C) @ V, rtol=0, atol=1e-10 * np.abs(red.C).max())
        assert np.array_equal(red.M, red.M.T) and np.array_equal(red.K, red.K.T)
        assert np.linalg.eigvalsh(red.M).min() > 1e-8 * np.linalg.eigvalsh(red.M).max()
        eig_K = np.linalg.eigvalsh(red.K)
        assert eig_K.min() >= -1e-12 * max(eig_K.max(), 1.0)
        assert np.all(red.K[:n_rigid] == 0.0)
        poles = _poles(red.result)
        rho = np.abs(poles).max()
        assert np.abs(poles.real).max() <= ON_AXIS_RTOL * rho
        assert np.count_nonzero(poles == 0.0) == 2 * n_rigid
        np.testing.assert_allclose(
            _flexible_dc(red.result.reduced, 2 * n_rigid), _full_flexible_dc(model), rtol=1e-8, atol=1e-11
        )
        if n_rigid:  # lim s² G_r(s) = lim s² G(s): the rigid-body gain is exact
            form = as_modal_form(model)
            np.testing.assert_allclose(
                _rigid_gain(red.result.reduced, 2 * n_rigid),
                form.output_matrix[:, :n_rigid] @ form.input_matrix[:n_rigid],
                rtol=1e-12,
                atol=1e-14,
            )


def test_structure_bt_free_is_marginally_stable_below_the_rigid_dimension():
    model = random_model(7, n_rigid=2)
    red = structure_preserving_second_order(model, 2, 0.1, keep_rigid=False)
    poles = _poles(red.result)
    assert red.result.method == "structure_bt_free" and red.result.order == 2
    assert np.abs(poles.real).max() <= ON_AXIS_RTOL * max(np.abs(poles).max(), 1.0)
    assert np.linalg.eigvalsh(red.M).min() > 0 and np.linalg.eigvalsh(red.K).min() >= -1e-12 * np.abs(red.K).max()
    # M_r = Wᵀ M V, K_r = Wᵀ K V exactly symmetric (projection of the whole model)
    V, W = red.V, red.W
    assert np.array_equal(red.M, red.M.T) and np.array_equal(red.K, red.K.T)
    np.testing.assert_allclose(red.M, W.T @ np.asarray(model.M) @ V, rtol=0, atol=1e-10)
    np.testing.assert_allclose(red.K, W.T @ np.asarray(model.K) @ V, rtol=0, atol=1e-10 * np.abs(red.K).max())
    assert np.all(np.asarray(red.result.reduced.D) == 0.0)


@settings(max_examples=15, deadline=None, derandomize=True)
@given(
    seed=st.integers(0, 10_000),
    n=st.integers(3, 7),
    n_rigid=st.integers(0, 2),
    shift=st.floats(0.01, 2.0),
    method=st.sampled_from(["rigid_modal", "rigid_shifted_bt", "structure_bt", "structure_bt_free"]),
)
@example(seed=0, n=7, n_rigid=0, shift=2.0, method="rigid_shifted_bt")  # order 13: MinimalityError, documented
@example(seed=1, n=7, n_rigid=2, shift=0.01, method="rigid_shifted_bt")
@example(seed=2, n=6, n_rigid=2, shift=1.5, method="structure_bt")  # SISO: one rigid mode in the canonical form
def test_registered_methods_keep_their_promises(seed, n, n_rigid, shift, method):
    """Every order the canonical modal form allows works, except where the documented refusal applies.

    The allowed orders come from the canonical (minimal) modal form: a model with ``m = 1`` or
    ``p = 1`` and two rigid modes has one double integrator there. ``rigid_shifted_bt`` balances the
    flexible part and, like the report's method, refuses (MinimalityError) an order that would keep
    a Hankel singular value below ``DEFAULT_MINIMALITY_RTOL * sigma_1``: with 7 modes at shift 2 the
    flexible part's singular values fall to 5e-13 of the largest (seed 0), so order 13 is refused,
    and that refusal is exactly what is checked here.
    """
    from flexred.reduction.reductors.balanced import DEFAULT_MINIMALITY_RTOL, hankel_singular_values
    from flexred.reduction.reductors.structure import _first_order, sub_form

    model = random_model(seed, n=n, n_rigid=n_rigid, m=1 + seed % 2, p=1 + seed % 3)
    form = as_modal_form(model)
    rigid = form.n_rigid
    assert rigid == min(n_rigid, 1 + seed % 2, 1 + seed % 3)  # rank of the rigid residue
    even = method != "rigid_shifted_bt"
    low = 2 if method == "structure_bt_free" else max(2 * rigid, 1 if not even else 2)
    flexible_hsv = None
    if method == "rigid_shifted_bt" and form.n_modes > rigid:
        flexible = _first_order(sub_form(form, np.arange(rigid, form.n_modes)))
        flexible_hsv = hankel_singular_values(flexible.A, flexible.B, flexible.C, shift=shift)
    for order in range(low, 2 * form.n_modes, 2 if even else 1):
        k = order - 2 * rigid
        if flexible_hsv is not None and k >= 1 and not flexible_hsv[k - 1] > DEFAULT_MINIMALITY_RTOL * flexible_hsv[0]:
            with pytest.raises(MinimalityError, match="not minimal"):
                METHODS[method](model, order, shift)
            continue
        result = METHODS[method](model, order, shift)
        assert result.order == order and result.reduced.nstates == order and result.method == method
        poles = np.linalg.eigvals(result.reduced.A)
        rho = max(np.abs(poles).max(), 1.0)
        if method != "rigid_shifted_bt":
            assert np.abs(poles.real).max() <= ON_AXIS_RTOL * rho
        if method != "structure_bt_free":
            assert np.count_nonzero(poles == 0.0) >= 2 * rigid


# ---------------------------------------------------------------------------------------------
# state-space input, errors, and the motivation


def test_statespace_input_gives_the_same_transfer_function():
    model = random_model(8, n_rigid=1, m=2, p=2)
    ss = model.to_statespace()
    form = modal_form_from_statespace(ss)
    modal = modal_statespace(form.omega_squared, form.input_matrix, form.output_matrix)
    assert form.n_rigid == 1
    for s in (0.3j, 1.7j, 0.5 + 2j):
        np.testing.assert_allclose(modal(s), ss(s), rtol=1e-9, atol=1e-12)
    a = rigid_modal_truncation(ss, 6, 0.1).reduced
    b = rigid_modal_truncation(model, 6, 0.1).reduced
    for s in (0.3j, 1.7j):
        np.testing.assert_allclose(a(s), b(s), rtol=1e-8)


def test_damped_or_velocity_output_statespace_is_rejected():
    damped = control.ss([[0, 1], [-4, -0.1]], [[0], [1]], [[1, 0]], 0)
    with pytest.raises(FlexredValueError, match="real part"):
        rigid_modal_truncation(damped, 2, 0.1)
    velocity = control.ss(
        [[0, 1, 0, 0], [-4, 0, 0, 0], [0, 0, 0, 1], [0, 0, -9, 0]], [[0], [1], [0], [1]], [[1, 1, 1, 0]], 0
    )
    with pytest.raises(FlexredValueError, match="velocity term"):
        rigid_modal_truncation(velocity, 2, 0.1)


@pytest.mark.parametrize(
    ("call", "error", "match"),
    [
        (lambda m: rigid_modal_truncation(m, 5, 0.1), FlexredValueError, "even"),
        (lambda m: rigid_modal_truncation(m, 2, 0.1), FlexredValueError, r"order must be >= 4"),
        (lambda m: rigid_modal_truncation(m, 6, 0.0), FlexredValueError, "shift"),
        (lambda m: rigid_modal_truncation(m, 6, 0.1, ranking="energy"), FlexredValueError, "ranking"),
        (lambda m: rigid_shifted_balanced_truncation(m, 3, 0.1), FlexredValueError, r"order must be >= 4"),
        (lambda m: structure_preserving_second_order(m, 5, 0.1), FlexredValueError, "even"),
        (
            lambda m: structure_preserving_second_order(m, 4, 0.1, keep_rigid=False, dc_correction=True),
            FlexredValueError,
            "dc_correction",
        ),
        (lambda m: structure_preserving_second_order(m, 12, 0.1), FlexredValueError, "order must be in"),
        (lambda m: rigid_modal_truncation("model", 4, 0.1), FlexredTypeError, "sys"),
        (lambda m: rigid_modal_truncation(m, 4.0, 0.1), FlexredTypeError, "order"),
    ],
)
def test_bad_arguments_raise(call, error, match):
    with pytest.raises(error, match=match):
        call(random_model(9, n_rigid=2))


def test_balred_keeps_every_axis_pole_so_it_cannot_reduce():
    """The motivation: python-control's balred returns the full order for undamped structures."""
    model = random_model(10, n=4, n_rigid=1, m=1, p=1)
    reduced = control.balred(model.to_statespace(), 2)
    assert reduced.nstates == 8
    assert rigid_modal_truncation(model, 2, 0.1).reduced.nstates == 2


def test_statespace_with_repeated_frequencies_and_feedthrough():
    rng = np.random.default_rng(13)
    model = SecondOrderModel(
        np.eye(4), np.diag([0.0, 4.0, 4.0, 9.0]), rng.standard_normal((4, 2)), rng.standard_normal((3, 4))
    )
    ss = model.to_statespace()
    biproper = control.ss(ss.A, ss.B, ss.C, np.ones((3, 2)))
    form = modal_form_from_statespace(biproper)
    assert form.n_rigid == 1 and np.allclose(form.omega_squared, [0, 4, 4, 9], rtol=1e-10)
    np.testing.assert_array_equal(form.feedthrough, np.ones((3, 2)))
    modal = modal_statespace(form.omega_squared, form.input_matrix, form.output_matrix, form.feedthrough)
    for s in (0.3j, 1.1 + 0.5j, 2.5j):
        np.testing.assert_allclose(modal(s), biproper(s), rtol=1e-9, atol=1e-12)
    # the feedthrough is carried into every reduced model
    reduced = rigid_modal_truncation(biproper, 4, 0.1, dc_correction=True).reduced
    dc_flexible = _full_flexible_dc(model)
    np.testing.assert_allclose(_flexible_dc(reduced, 2), dc_flexible + 1.0, rtol=1e-9)
