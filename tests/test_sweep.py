"""The configuration sweep: batched kernel against per-model references, dataset, bad input.

Reference computations are independent of the batched kernel: scipy's Lyapunov solver on the
contract's realization ``A = [[0, I], [-M⁻¹K, 0]]``, python-control, and the per-model
``flexred.reduction.shifted_balanced_truncation`` / ``flexred.reduction.algorithms.metrics.step_error``.
"""

from __future__ import annotations

import dataclasses
import re
from pathlib import Path

import control
import numpy as np
import pytest
import scipy.linalg as sla
import xarray as xr

from flexred.models.errors import FlexredTypeError, FlexredValueError, NonFiniteError, ParameterError
from flexred.reduction.algorithms.gramians import undamped_block_pair_solutions, undamped_modal_gramians
from flexred.reduction.sweep import kernel
from flexred.reduction.sweep import parse_axis, sweep
from flexred.reduction.sweep.store import open_sweep, write_dataset

from _sweep_double import DEFAULT, RadialDouble, reference_statespace

SHIFT = 0.2


@pytest.fixture(scope="module")
def double():
    return RadialDouble()


@pytest.fixture(scope="module")
def toy(tmp_path_factory):
    """The codegen toy model (5 coordinates, depends on θ2 and θ3), through the real code generator."""
    from flexred import codegen
    from flexred.codegen.toy import toy_model

    return codegen.from_symbolic(
        toy_model(), backend="numpy", cache_dir=tmp_path_factory.mktemp("cache"), compile=False
    )


TOY_PARAMS = {
    "J1": 1.0,
    "J2": 0.8,
    "J3": 0.5,
    "m2": 1.2,
    "m3": 0.7,
    "l2": 1.0,
    "l3": 0.8,
    "k2": 30.0,
    "k3": 20.0,
    "kc": 5.0,
}


def _stack(model, params, n=6, seed=0):
    rng = np.random.default_rng(seed)
    angles = rng.uniform(-np.pi, np.pi, size=(n, 3))
    M, K = model.M_K_batch(angles, params)
    return M, K, np.asarray(model.B, float), np.asarray(model.C, float)


# ------------------------------------------------------------------ kernel against references


def test_closed_form_block_solutions_solve_their_sylvester_equations():
    rng = np.random.default_rng(1)
    w2 = np.sort(np.concatenate([[0.0, 0.0], rng.uniform(0.1, 50.0, 4)]))[None, :]
    for a in (0.05, 0.2, 3.0):
        G, H = undamped_block_pair_solutions(w2, a)
        for i in range(w2.shape[1]):
            for j in range(w2.shape[1]):
                Ai = np.array([[-a, 1.0], [-w2[0, i], -a]])
                Aj = np.array([[-a, 1.0], [-w2[0, j], -a]])
                res_g = Ai @ G[0, i, j] + G[0, i, j] @ Aj.T + np.diag([0.0, 1.0])
                res_h = Ai.T @ H[0, i, j] + H[0, i, j] @ Aj + np.diag([1.0, 0.0])
                assert np.abs(res_g).max() <= 1e-13 * max(1.0, np.abs(G[0, i, j]).max())
                assert np.abs(res_h).max() <= 1e-13 * max(1.0, np.abs(H[0, i, j]).max())


@pytest.mark.parametrize("which", ["double", "toy"])
def test_gramians_and_hsv_match_scipy_on_the_contract_realization(which, double, toy):
    model, params = (double, DEFAULT) if which == "double" else (toy, TOY_PARAMS)
    M, K, B, C = _stack(model, params)
    modal = kernel.modal_form(M, K, B, C)
    P, Q = undamped_modal_gramians(modal.omega2, modal.beta, modal.gamma, SHIFT)
    A_m, B_m, C_m = modal.state_space(SHIFT)
    red = kernel.balance_and_truncate(modal, SHIFT, np.full(M.shape[0], 3), 3)
    for k in range(M.shape[0]):
        # Lyapunov residuals of the modal Gramians
        assert np.abs(A_m[k] @ P[k] + P[k] @ A_m[k].T + B_m[k] @ B_m[k].T).max() <= 1e-11 * np.abs(P[k]).max()
        assert np.abs(A_m[k].T @ Q[k] + Q[k] @ A_m[k] + C_m[k].T @ C_m[k]).max() <= 1e-11 * np.abs(Q[k]).max()
        # HSVs from scipy on the physical-coordinate realization of the contract
        A, Bp, Cp = reference_statespace(M[k], K[k], B, C)
        As = A - SHIFT * np.eye(A.shape[0])
        Pr = sla.solve_continuous_lyapunov(As, -Bp @ Bp.T)
        Qr = sla.solve_continuous_lyapunov(As.T, -Cp.T @ Cp)
        hsv_ref = np.sqrt(np.sort(np.abs(np.linalg.eigvals(Pr @ Qr)))[::-1])
        assert np.allclose(red.hsv[k], hsv_ref, rtol=1e-8, atol=1e-10 * hsv_ref[0])


@pytest.mark.parametrize("which", ["double", "toy"])
def test_reduced_models_match_per_model_shifted_balanced_truncation(which, double, toy):
    from flexred.reduction import shifted_balanced_truncation

    model, params = (double, DEFAULT) if which == "double" else (toy, TOY_PARAMS)
    M, K, B, C = _stack(model, params, n=4, seed=3)
    n_states = 2 * M.shape[1]
    order = n_states - 2
    red = kernel.balance_and_truncate(kernel.modal_form(M, K, B, C), SHIFT, np.full(4, order), order)
    for k in range(4):
        A, Bp, Cp = reference_statespace(M[k], K[k], B, C)
        ref = shifted_balanced_truncation(control.ss(A, Bp, Cp, 0), order, SHIFT)
        assert np.allclose(red.hsv[k], ref.hankel_singular_values, rtol=1e-8, atol=1e-10 * red.hsv[k, 0])
        assert red.bound[k] == pytest.approx(ref.error_bound, rel=1e-7)
        mine = control.ss(red.A[k], red.B[k], red.C[k], red.D[k])
        for s in (SHIFT + 0.7j, SHIFT + 3.1j, 1.0 + 0.0j, 0.5 + 12.0j):  # compare transfer functions, not realizations
            G_ref, G_mine = ref.reduced(s), mine(s)
            assert np.abs(G_mine - G_ref).max() <= 1e-8 * max(1.0, np.abs(G_ref).max())
        # balanced: the reduced shifted Gramians are diag(σ_1..σ_r)
        Ar_shift = red.A[k] - SHIFT * np.eye(order)
        Wc = sla.solve_continuous_lyapunov(Ar_shift, -red.B[k] @ red.B[k].T)
        assert np.allclose(Wc, np.diag(red.hsv[k, :order]), atol=1e-8 * red.hsv[k, 0])


def test_step_errors_match_reduction_metrics(double):
    from flexred.reduction.algorithms.metrics import step_error
    from flexred.reduction.sweep import chunk_step_errors

    M, K, B, C = _stack(double, DEFAULT, n=3, seed=5)
    modal = kernel.modal_form(M, K, B, C)
    red = kernel.balance_and_truncate(modal, SHIFT, np.full(3, 6), 6)
    times = np.linspace(0.0, 4.0, 401)
    err, rel, rel_channel, peak_channel = chunk_step_errors(modal, red.A, red.B, red.C, red.D, red.order, times)
    for k in range(3):
        A, Bp, Cp = reference_statespace(M[k], K[k], B, C)
        ref = step_error(
            control.ss(A, Bp, Cp, 0), control.ss(red.A[k], red.B[k], red.C[k], red.D[k]), 4.0, n_samples=401
        )
        assert err[k] == pytest.approx(ref.max_abs_error, rel=1e-7)
        # each input-output channel relative to its own peak; the summary is their largest
        np.testing.assert_allclose(rel_channel[k], ref.channel_relative_error, rtol=1e-7)
        np.testing.assert_allclose(peak_channel[k], ref.channel_peak, rtol=1e-9)
        assert rel[k] == pytest.approx(ref.max_channel_relative_error, rel=1e-7)
        assert rel[k] >= ref.relative_error * (1 - 1e-12)  # never below the old max-error-over-max-peak


def test_batched_expm_matches_scipy():
    rng = np.random.default_rng(7)
    X = rng.standard_normal((20, 6, 6)) * np.geomspace(1e-3, 30.0, 20)[:, None, None]
    E = kernel.batched_expm(X)
    for k in range(20):
        ref = sla.expm(X[k])
        assert np.abs(E[k] - ref).max() <= 1e-12 * np.abs(ref).max()


def test_orders_for_tolerance_is_the_smallest_order_meeting_the_bound():
    rng = np.random.default_rng(2)
    hsv = np.sort(rng.uniform(0.0, 3.0, size=(50, 8)), axis=1)[:, ::-1]
    for tol in (1e-3, 0.5, 2.0, 10.0):
        orders = kernel.orders_for_tolerance(hsv, tol)
        for k in range(50):
            r = orders[k]
            assert 2 * hsv[k, r:].sum() <= tol
            if r > 1:
                assert 2 * hsv[k, r - 1 :].sum() > tol


# ------------------------------------------------------------------ the sweep and its dataset


@pytest.fixture(scope="module")
def ds_double(double):
    return sweep(double, theta2="0:90:4", theta3="0:180:13", order=7, shift=SHIFT, method="shifted_bt", progress=False)


def test_dataset_has_named_dimensions_units_and_attributes(ds_double):
    ds = ds_double
    for dim in ("theta2", "theta3", "state", "input", "output", "hsv_index", "state_r", "pole", "pole_r"):
        assert dim in ds.dims
    for var in (
        "hsv",
        "poles_full",
        "poles_reduced",
        "A_r",
        "B_r",
        "C_r",
        "D_r",
        "bound",
        "step_error",
        "order",
        "n_rhp_poles",
    ):
        assert var in ds.data_vars
        assert "units" in ds[var].attrs
    assert ds.A_r.dims == ("theta2", "theta3", "state_r", "state_r_col")
    assert ds.theta2.attrs["units"] == "degree"
    for attr in ("model", "shift", "method", "order_requested", "parameters_json", "flexred_version", "fingerprint"):
        assert attr in ds.attrs
    assert ds.attrs["shift"] == SHIFT and ds.attrs["order_requested"] == 7 and ds.attrs["method"] == "shifted_bt"


def test_dataset_agrees_with_a_per_configuration_computation(ds_double, double):
    from flexred.reduction import shifted_balanced_truncation

    point = ds_double.sel(theta2=30.0, theta3=60.0)
    M, K = double.M_K_batch(np.deg2rad([[0.0, 30.0, 60.0]]), DEFAULT)
    A, B, C = reference_statespace(M[0], K[0], double.B, double.C)
    ref = shifted_balanced_truncation(control.ss(A, B, C, 0), 7, SHIFT)
    assert np.allclose(point.hsv.values, ref.hankel_singular_values, rtol=1e-8)
    assert np.allclose(np.sort_complex(point.poles_reduced.values), np.sort_complex(ref.reduced.poles()), atol=1e-6)
    full_poles = np.linalg.eigvals(A)
    assert np.allclose(np.sort(np.abs(point.poles_full.values.imag)), np.sort(np.abs(full_poles.imag)), atol=1e-6)
    assert np.all(point.poles_full.values.real == 0.0)


def test_rhp_count_is_the_number_of_reduced_poles_right_of_the_tolerance(ds_double):
    poles = ds_double.poles_reduced.values
    scale = np.maximum(1.0, np.abs(ds_double.poles_full.values).max(axis=-1))
    expected = np.sum(poles.real > 1e-7 * scale[..., None], axis=-1)
    assert np.array_equal(ds_double.n_rhp_poles.values, expected)
    assert (ds_double.n_rhp_poles.values >= 1).all()  # shifted BT at order 7 moves a pole to Re s > 0 here


def test_models_without_theta2_dependence_give_identical_results_over_theta2(ds_double):
    """The double's M, K depend on θ3 only (as the radial model's); every θ2 row must be the same."""
    for var in ("hsv", "A_r", "bound", "step_error", "poles_full", "poles_reduced"):
        values = ds_double[var].values
        assert np.array_equal(values, np.broadcast_to(values[:1], values.shape), equal_nan=True), var


def test_toy_depends_on_theta2_and_theta3(toy):
    ds = sweep(
        toy,
        theta2="0:90:3",
        theta3="0:180:3",
        order=6,
        shift=SHIFT,
        method="shifted_bt",
        params=TOY_PARAMS,
        progress=False,
    )
    assert not np.allclose(ds.hsv.values[0], ds.hsv.values[1])  # along θ2
    assert not np.allclose(ds.hsv.values[:, 0], ds.hsv.values[:, 1])  # along θ3
    assert (ds.n_rigid.values == 3).all()
    assert np.isfinite(ds.A_r.values).all()


def test_tolerance_chooses_order_and_pads_with_nan(double):
    tol = 1.5
    ds = sweep(double, theta2=[0.0], theta3="0:180:7", tol=tol, shift=SHIFT, method="shifted_bt", progress=False)
    orders = ds.order.values[0]
    assert ds.sizes["state_r"] == 8
    for k, r in enumerate(orders):
        assert ds.bound.values[0, k] <= tol
        assert 2 * ds.hsv.values[0, k, r - 1 :].sum() > tol or r == 1
        assert np.isfinite(ds.A_r.values[0, k, :r, :r]).all()
        assert np.isnan(ds.A_r.values[0, k, r:, :]).all() and np.isnan(ds.poles_reduced.values[0, k, r:]).all()
    assert ds.attrs["order_requested"] == -1 and ds.attrs["tol"] == tol


def test_complex_poles_round_trip_through_netcdf(ds_double, tmp_path):
    path = tmp_path / "s.nc"
    write_dataset(ds_double, path)
    back = open_sweep(path)
    for var in ds_double.data_vars:
        assert back[var].dtype == ds_double[var].dtype, var
        assert np.array_equal(back[var].values, ds_double[var].values, equal_nan=True), var
    assert np.iscomplexobj(back.poles_full.values)
    with xr.open_dataset(path) as raw:  # on disk: real and imaginary parts, a plain NetCDF-4 file
        assert raw.poles_full.dims[-1] == "complex_part"
        assert np.array_equal(raw.poles_full.values[..., 1], ds_double.poles_full.values.imag)


def test_processes_give_the_same_numbers_as_serial(double):
    kw = dict(
        theta2=[0.0, 45.0], theta3="0:180:9", order=5, shift=SHIFT, method="shifted_bt", progress=False, chunk_size=4
    )
    serial = sweep(double, executor="serial", **kw)
    procs = sweep(double, executor="processes", max_workers=2, **kw)
    for var in serial.data_vars:
        assert np.array_equal(serial[var].values, procs[var].values, equal_nan=True), var


def _generic(sys, order, shift, **options):
    from flexred.reduction import shifted_balanced_truncation

    return shifted_balanced_truncation(sys, order, shift, **options)


def _no_bound(sys, order, shift, **options):
    return dataclasses.replace(_generic(sys, order, shift), error_bound=None, method="no_bound")


def test_registered_methods_run_per_configuration_and_agree_with_the_kernel(double, monkeypatch):
    from flexred.reduction.reductors import methods

    monkeypatch.setitem(methods.METHODS, "generic_shifted_bt", _generic)
    monkeypatch.setitem(methods.METHODS, "no_bound", _no_bound)
    kw = dict(theta2=[0.0], theta3="0:180:5", order=6, shift=SHIFT, progress=False, executor="serial")
    fast = sweep(double, method="shifted_bt", **kw)
    slow = sweep(double, method="generic_shifted_bt", **kw)
    assert slow.attrs["method"] == "generic_shifted_bt"
    assert np.allclose(slow.hsv.values, fast.hsv.values, rtol=1e-8)
    assert np.allclose(slow.bound.values, fast.bound.values, rtol=1e-7)
    assert np.allclose(slow.step_error.values, fast.step_error.values, rtol=1e-6)
    assert np.allclose(
        np.sort_complex(slow.poles_reduced.values), np.sort_complex(fast.poles_reduced.values), atol=1e-6
    )
    none = sweep(double, method="no_bound", **kw)
    assert np.isnan(none.bound.values).all() and np.isfinite(none.step_error.values).all()
    with pytest.raises(FlexredValueError, match="no a-priori error bound"):
        sweep(double, method="no_bound", theta2=[0.0], theta3=[10.0], tol=1.0, progress=False, executor="serial")


# ------------------------------------------------------------------ bad input, before any work


def test_parse_axis_accepts_start_stop_count_and_single_values():
    assert np.allclose(parse_axis("0:90:19", "theta2").degrees, np.linspace(0, 90, 19))
    assert parse_axis("30", "theta2").degrees.tolist() == [30.0]
    assert parse_axis("30:30:1", "theta2").degrees.tolist() == [30.0]
    assert parse_axis([1.0, 2.0], "theta3").degrees.tolist() == [1.0, 2.0]


@pytest.mark.parametrize(
    "value, error, match",
    [
        ("0:90:0", FlexredValueError, "COUNT must be >= 1"),
        ("0:90:-3", FlexredValueError, "COUNT must be >= 1"),
        ("90:0:5", FlexredValueError, "STOP"),
        ("nan:90:5", NonFiniteError, "finite"),
        ([], FlexredValueError, "empty"),
        ("  ", FlexredValueError, "theta2 is empty"),
        ([0.0, np.nan], NonFiniteError, "NaN"),
        ([10.0, 5.0], FlexredValueError, "strictly increasing"),
        ("0:90", FlexredValueError, "START:STOP:COUNT"),
        ("a:b:c", FlexredValueError, "numbers"),
        ({"x": 1}, FlexredTypeError, "theta2"),
    ],
)
def test_bad_grids_are_rejected(value, error, match, double):
    with pytest.raises(error, match=match):
        sweep(double, theta2=value, theta3=[0.0], progress=False)


@pytest.mark.parametrize(
    "kwargs, error, match",
    [
        ({"order": 8}, FlexredValueError, "order = 8 must satisfy 1 <= order < 8"),
        ({"order": 0}, FlexredValueError, "order = 0"),
        ({"order": 2.5}, FlexredTypeError, "order must be an integer"),
        ({"shift": 0.0}, FlexredValueError, "shift must be > 0, got shift=0.0"),
        ({"shift": -1.0}, FlexredValueError, "shift must be > 0, got shift=-1.0"),
        ({"shift": float("nan")}, NonFiniteError, "shift"),
        ({"tol": -1.0}, FlexredValueError, "tol"),
        ({"order": 3, "tol": 1.0}, FlexredValueError, "not both"),
        ({"method": "nonsense"}, FlexredValueError, "unknown reduction method 'nonsense'"),
        ({"executor": "threads"}, FlexredValueError, "unknown executor 'threads'"),
        ({"executor": "dask"}, FlexredValueError, "needs scheduler"),
        ({"executor": "processes", "scheduler": "tcp://x:1"}, FlexredValueError, "only used by executor 'dask'"),
        ({"horizon": 0.0}, FlexredValueError, "horizon"),
        ({"n_time": 1}, FlexredValueError, "n_time"),
    ],
)
def test_bad_arguments_are_rejected(kwargs, error, match, double):
    with pytest.raises(error, match=match):
        sweep(double, theta2=[0.0], theta3=[0.0], progress=False, **kwargs)


def test_unknown_model_name_is_rejected():
    with pytest.raises(FlexredValueError, match="unknown model 'radiall'"):
        sweep("radiall", theta2=[0.0], theta3=[0.0])


def test_parameters_making_M_not_positive_definite_are_rejected(double):
    bad = dict(DEFAULT, j3=-1.5)  # M[2, 2] = 1 + j3 < 0
    with pytest.raises(ParameterError, match="mass matrix M is singular or not positive definite"):
        sweep(double, theta2=[0.0], theta3="0:180:5", params=bad, progress=False)
    singular = dict(DEFAULT, j3=0.0, j2=0.0, m=0.0, l=0.0)
    with pytest.raises(ParameterError, match="j3=0"):
        sweep(double, theta2=[0.0], theta3=[0.0], params=singular, progress=False)


def test_unknown_executor_name_from_the_dispatcher():
    from flexred.reduction.sweep.executors import get_executor

    with pytest.raises(FlexredValueError, match="unknown executor 'gpu'; known executors: dask, processes, serial"):
        get_executor("gpu")


class _PartlyUncontrollable:
    """Two decoupled masses; the second (spring-mounted, ω² = 4 + θ3-dependent) is not actuated."""

    name = "partly-uncontrollable"
    coordinates = ("q1", "q2")
    inputs = ("u",)
    outputs = ("q1", "q2")
    parameter_names = ("k",)
    B = np.array([[1.0], [0.0]])
    C = np.eye(2)

    def M_K_batch(self, angles, params):
        N = angles.shape[0]
        M = np.broadcast_to(np.eye(2), (N, 2, 2)).copy()
        K = np.zeros((N, 2, 2))
        K[:, 1, 1] = float(params[0]) * (2.0 + np.cos(angles[:, 2]))
        return M, K


def test_orders_that_keep_uncontrollable_states_are_flagged_not_fatal():
    ds = sweep(
        _PartlyUncontrollable(),
        theta2=[0.0],
        theta3="0:90:3",
        order=3,
        shift=SHIFT,
        method="shifted_bt",
        params=[4.0],
        progress=False,
    )
    # the actuated free mass gives 2 nonzero HSVs; order 3 would keep an uncontrollable state
    hsv = ds.hsv.values[0]
    assert (hsv[:, 2:] <= 1e-10 * hsv[:, :1]).all()
    assert (ds.status.values == 1).all() and np.isnan(ds.A_r.values).all() and (ds.n_rhp_poles.values == -1).all()
    ok = sweep(
        _PartlyUncontrollable(),
        theta2=[0.0],
        theta3="0:90:3",
        order=2,
        shift=SHIFT,
        method="shifted_bt",
        params=[4.0],
        progress=False,
    )
    assert (ok.status.values == 0).all() and np.isfinite(ok.A_r.values).all()
    assert np.allclose(ok.bound.values, 0.0, atol=1e-8 * hsv[:, 0].max())  # only zero HSVs truncated


def test_certificate_bounds_the_step_error(double):
    ds = sweep(
        double,
        theta2=[0.0],
        theta3="0:180:4",
        order=6,
        shift=SHIFT,
        method="shifted_bt",
        horizon=3.0,
        certificate=True,
        progress=False,
    )
    assert np.isfinite(ds.certificate.values).all()
    # the certificate bounds the error at all t in [0, T], so also at the samples
    assert (ds.step_error.values <= ds.certificate.values * (1 + 1e-9)).all()
    assert ds.attrs["certificate_computed"] == 1


def test_without_horizon_step_errors_are_nan_and_the_rest_is_unchanged(double, ds_double):
    ds = sweep(
        double,
        theta2="0:90:4",
        theta3="0:180:13",
        order=7,
        shift=SHIFT,
        method="shifted_bt",
        horizon=None,
        progress=False,
    )
    assert np.isnan(ds.step_error.values).all()
    for var in ("hsv", "A_r", "bound", "poles_reduced"):
        assert np.array_equal(ds[var].values, ds_double[var].values, equal_nan=True)
    with pytest.raises(FlexredValueError, match="certificate=True needs a horizon"):
        sweep(double, theta2=[0.0], theta3=[0.0], horizon=None, certificate=True)


def test_fused_step_errors_equal_the_difference_of_the_responses(toy):
    M, K, B, C = _stack(toy, TOY_PARAMS, n=5, seed=11)
    modal = kernel.modal_form(M, K, B, C)
    red = kernel.balance_and_truncate(modal, SHIFT, np.full(5, 7), 7)
    times = np.linspace(0.0, 3.0, 301)
    err, peak = kernel.step_response_errors(modal, red.A, red.B, red.C, red.D, times)
    y_full = kernel.full_step_responses(modal, times)
    y_red = kernel.reduced_step_responses(red.A, red.B, red.C, red.D, times)
    assert np.allclose(err, np.abs(y_full - y_red).max(axis=(1, 2, 3)), rtol=1e-12, atol=0)
    assert np.allclose(peak, np.abs(y_full).max(axis=(1, 2, 3)), rtol=1e-12, atol=0)


def _registered_methods():
    from flexred.reduction.reductors import methods

    return sorted(methods.METHODS)


@pytest.mark.parametrize("name", _registered_methods())
def test_every_registered_method_sweeps_and_stores_its_bound_or_nan(name, double):
    from flexred.models.second_order import SecondOrderModel
    from flexred.reduction.reductors.methods import get_method

    ds = sweep(
        double, theta2=[0.0], theta3=[30.0, 120.0], order=6, shift=SHIFT, method=name, progress=False, executor="serial"
    )
    assert ds.attrs["method"] == name and (ds.status.values == 0).all()
    M, K = double.M_K_batch(np.deg2rad([[0.0, 0.0, 120.0]]), DEFAULT)
    from flexred.reduction.sweep.chunk import DC_CORRECTION_METHODS

    options = {"dc_correction": False} if name in DC_CORRECTION_METHODS else {}  # the sweep's default, always passed
    direct = get_method(name)(SecondOrderModel(M=M[0], K=K[0], B=double.B, C=double.C), 6, SHIFT, **options)
    stored = float(ds.bound.values[0, 1])
    if direct.error_bound is None:
        assert np.isnan(stored)
    else:
        assert stored == pytest.approx(direct.error_bound, rel=1e-7)
    poles = np.sort_complex(ds.poles_reduced.values[0, 1])
    assert np.allclose(poles, np.sort_complex(direct.reduced.poles()), atol=1e-6)


def test_identical_configurations_are_computed_once_with_the_same_numbers(double):
    """The double (like the radial model) does not depend on θ2, so a chunk holds repeated (M, K);
    chunks of one configuration cannot share, and must give bitwise the same numbers."""
    kw = dict(
        theta2="0:90:3", theta3="0:180:5", order=6, shift=SHIFT, method="shifted_bt", progress=False, executor="serial"
    )
    shared = sweep(double, chunk_size=15, **kw)
    separate = sweep(double, chunk_size=1, **kw)
    for var in shared.data_vars:
        assert np.array_equal(shared[var].values, separate[var].values, equal_nan=True), var


# ------------------------------------------------------------------ docs/sweep.md describes the dataset

DOCS = Path(__file__).resolve().parents[1] / "docs" / "sweep.md"


def _docs_section(title: str) -> str:
    text = DOCS.read_text(encoding="utf-8")
    start = text.index(f"## {title}")
    end = text.find("\n## ", start + 3)
    return text[start : end if end > 0 else None]


def test_docs_list_every_variable_with_its_dimensions_and_units(ds_double):
    documented = {}
    for line in _docs_section("Dataset variables").splitlines():
        cells = [c.strip() for c in line.strip().strip("|").split("|")]
        if len(cells) < 4 or not cells[0].startswith("`"):
            continue
        dims = () if cells[1] in ("–", "-", "") else tuple(d.strip() for d in cells[1].split(","))
        for name in re.findall(r"`([A-Za-z_]+)`", cells[0]):
            documented[name] = (dims, cells[2])
    assert set(documented) == set(ds_double.data_vars)
    for name, (dims, units) in documented.items():
        assert ds_double[name].dims == ("theta2", "theta3", *dims), name
        assert ds_double[name].attrs["units"] == units, name
    attributes = set(
        re.findall(r"`([A-Za-z_]+)`", _docs_section("Dataset variables").split("Attributes:")[1].split("**Complex")[0])
    )
    assert set(ds_double.attrs) <= attributes, set(ds_double.attrs) - attributes


def test_tol_with_a_method_without_bound_is_refused_before_any_file_is_written(double, monkeypatch, tmp_path):
    """Raised before the partial-results directory exists: otherwise the corrected command
    (same --out, an order instead of tol) would be refused as "a different sweep"."""
    from flexred.reduction.reductors import methods

    monkeypatch.setitem(methods.METHODS, "no_bound", _no_bound)
    out = tmp_path / "nb.nc"
    kw = dict(
        theta2=[0.0], theta3="0:180:3", shift=SHIFT, method="no_bound", progress=False, executor="serial", out=out
    )
    with pytest.raises(FlexredValueError, match="method 'no_bound' gives no a-priori error bound"):
        sweep(double, tol=1.0, **kw)
    assert not out.exists() and not (tmp_path / "nb.nc.partial").exists()
    ds = sweep(double, order=6, **kw)  # the corrected command runs
    assert (ds.status.values == 0).all() and np.isnan(ds.bound.values).all()


# ------------------------------------------------------------------ defaults that suit control (issue 8, item 7)


def test_default_method_is_structure_bt_without_dc_correction(double):
    ds = sweep(double, theta2=[0.0], theta3=[30.0, 120.0], shift=SHIFT, progress=False, executor="serial")
    assert ds.attrs["method"] == "structure_bt" and ds.attrs["dc_correction"] == 0 and ds.attrs["order_requested"] == 6
    assert (ds.status.values == 0).all() and (ds.n_rhp_poles.values == 0).all()
    assert np.all(ds.D_r.values == 0.0)  # strictly proper, as the full model


def test_dc_correction_is_passed_to_the_method_and_recorded(double):
    from flexred.models.second_order import SecondOrderModel
    from flexred.reduction.reductors.structure import structure_bt

    kw = dict(theta2=[0.0], theta3=[30.0, 120.0], order=6, shift=SHIFT, progress=False, executor="serial")
    off = sweep(double, **kw)
    on = sweep(double, dc_correction=True, **kw)
    assert on.attrs["dc_correction"] == 1 and on.attrs["fingerprint"] != off.attrs["fingerprint"]
    M, K = double.M_K_batch(np.deg2rad([[0.0, 0.0, 120.0]]), DEFAULT)
    model = SecondOrderModel(M=M[0], K=K[0], B=double.B, C=double.C)
    for ds, flag in ((on, True), (off, False)):
        direct = structure_bt(model, 6, SHIFT, dc_correction=flag)
        assert np.allclose(ds.D_r.values[0, 1], np.asarray(direct.reduced.D), rtol=1e-9, atol=1e-12)
    assert np.abs(on.D_r.values).max() > 1e-6  # the correction is a real feedthrough here


def test_dc_correction_with_a_method_without_one_is_refused(double):
    with pytest.raises(FlexredValueError, match=r"dc_correction=True applies to the methods .*not 'shifted_bt'"):
        sweep(double, theta2=[0.0], theta3=[0.0], method="shifted_bt", dc_correction=True, progress=False)
    with pytest.raises(FlexredTypeError, match="dc_correction must be True or False, got str 'yes'"):
        sweep(double, theta2=[0.0], theta3=[0.0], dc_correction="yes", progress=False)


# ------------------------------------------------------------------ tests that could not fail (issue 8, item 9)


def test_generated_model_tests_skip_only_without_a_c_compiler(monkeypatch):
    """``load_generated`` (used by test_cli_sweep, test_sweep_resume, test_sweep_dask) skips on
    CompilerUnavailableError only; every other failure of ``codegen.load`` reaches the test."""
    from flexred import codegen
    from flexred.codegen.compiler import CompilerUnavailableError
    from flexred.models.errors import CacheError

    from _sweep_double import load_generated

    def raising(error):
        def load(name, *args, **kwargs):
            raise error

        return load

    monkeypatch.setattr(codegen, "load", raising(CompilerUnavailableError("no C compiler found on PATH")))
    with pytest.raises(pytest.skip.Exception, match="no C compiler"):
        load_generated("radial")
    for error in (CacheError("corrupt cache entry"), FlexredValueError("bad derivation"), RuntimeError("bug")):
        monkeypatch.setattr(codegen, "load", raising(error))
        with pytest.raises(type(error), match=str(error)):
            load_generated("radial")


# ------------------------------------------------------------------ failures per configuration (issue 8, item 3)


def test_a_nan_result_never_carries_status_0(double):
    """Order 7 of shifted_bt keeps an unstable pole (Example 2's DENR has one): over the longest
    accepted horizon its step response overflows; such configurations get status 2 and a reason."""
    ds = sweep(double, theta2=[0.0], theta3="0:180:5", order=7, shift=SHIFT, method="shifted_bt", horizon=1e4,
               n_time=1001, progress=False, executor="serial")  # fmt: skip
    bad = ~np.isfinite(ds.step_error.values)
    assert bad.any() and (ds.status.values[bad] == 2).all() and (ds.status.values[~bad] == 0).all()
    assert (ds.n_rhp_poles.values[bad] == -1).all()
    assert "results not finite" in ds.attrs["first_failure"] and "2 results not finite" in ds.attrs["status_meanings"]


def test_lapack_failure_fails_only_its_configuration(double, monkeypatch):
    """An SVD that does not converge (before: a raw LinAlgError traceback for the whole sweep at
    --shift 1e-300) marks the configurations it fails for, with the reason; the others are reduced."""
    original = kernel.balance_and_truncate

    def flaky(modal, shift, orders, r_max, tol=None):
        if np.any(np.isclose(modal.omega2[:, -1], bad_omega2)):
            raise np.linalg.LinAlgError("SVD did not converge")
        return original(modal, shift, orders, r_max, tol=tol)

    M, K = double.M_K_batch(np.deg2rad([[0.0, 0.0, 90.0]]), DEFAULT)
    bad_omega2 = kernel.modal_form(M, K, double.B, double.C).omega2[0, -1]
    ds = sweep(double, theta2=[0.0], theta3="0:180:5", order=6, shift=SHIFT, method="shifted_bt", progress=False,
               executor="serial")  # fmt: skip
    monkeypatch.setattr(kernel, "balance_and_truncate", flaky)
    failed = sweep(double, theta2=[0.0], theta3="0:180:5", order=6, shift=SHIFT, method="shifted_bt", progress=False,
                   executor="serial")  # fmt: skip
    assert failed.status.values.tolist() == [[0, 0, 1, 0, 0]]
    assert "LinAlgError: SVD did not converge" in failed.attrs["first_failure"]
    ok = failed.status.values[0] == 0
    assert np.array_equal(failed.A_r.values[0, ok], ds.A_r.values[0, ok], equal_nan=True)
    assert np.isnan(failed.A_r.values[0, 2]).all()
