"""The sweep's step error per input-output channel (issue 15, item 3): each channel relative to its
own peak, the summary number the largest of them, the figure per output kind."""

from __future__ import annotations

import numpy as np
import pytest

from flexred.models.arm import ArmModel
from flexred.models.arm.examples import elastic_two_link_matrices
from flexred.reduction.algorithms.metrics import (
    CHANNEL_PEAK_RTOL,
    channel_relative_errors,
    responding_channels,
    step_error,
)
from flexred.reduction.reductors.methods import get_method
from flexred.reduction.sweep import sweep
from flexred.reduction.sweep.summary import step_error_by_output_kind, summary_figure, summary_lines

HORIZON, N_TIME, SHIFT, ORDER = 0.5, 201, 1.0, 6


@pytest.fixture(scope="module")
def sensor_arm():
    """Outputs of three kinds and three units: tip position [m], joint rate [rad/s], deflection acceleration [rad/s^2]."""
    base = elastic_two_link_matrices()
    return ArmModel.from_matrices(
        base.M, base.K, base.B, base.C, angles=list(base.angles), coordinates=base.coordinates, inputs=base.inputs,
        outputs=("tip_x", "tip_y", "rate_q1", "acc_d1"), C_velocity=[[1.0, 0.0, 0.0, 0.0]],
        C_acceleration=[[0.0, 0.0, 1.0, 0.0]], name="channel_arm",
        units={"outputs": {"tip_x": "m", "tip_y": "m", "rate_q1": "rad/s", "acc_d1": "rad/s^2"}, "inputs": "N m"},
    )  # fmt: skip


@pytest.fixture(scope="module")
def ds(sensor_arm):
    return sweep(sensor_arm, grid={"q2": "0:90:4"}, order=ORDER, shift=SHIFT, method="shifted_bt", horizon=HORIZON,
                 n_time=N_TIME, executor="serial", progress=False)  # fmt: skip


def test_each_channel_is_relative_to_its_own_peak_not_to_the_largest_output(sensor_arm, ds):
    """Independent reference: python-control-free zero-order-hold responses of flexred.reduction.algorithms.metrics
    on the per-configuration method's reduced model."""
    assert ds.step_error_rel_channel.dims == ("q2", "output", "input")
    for q2 in (30.0, 60.0):
        model = sensor_arm.second_order(theta_deg={"q1": 0.0, "q2": q2})
        reduced = get_method("shifted_bt")(model, ORDER, SHIFT).reduced
        ref = step_error(model.to_statespace(), reduced, HORIZON, n_samples=N_TIME)
        got = ds.step_error_rel_channel.sel(q2=q2).transpose("output", "input").values
        # the two routes' responses agree to rounding (~1e-12) of each channel's peak: compare the
        # errors on that scale (the accelerometer's error is itself only ~1e-7 of its peak)
        np.testing.assert_allclose(
            got * ref.channel_peak, ref.channel_max_abs_error, rtol=0, atol=1e-9 * ref.channel_peak.max()
        )
        np.testing.assert_allclose(got, ref.channel_relative_error, rtol=1e-6)
        assert float(ds.step_error_rel.sel(q2=q2)) == pytest.approx(ref.max_channel_relative_error, rel=1e-9)
        # the old number divided the largest error by the largest response (here the accelerometer's,
        # in rad/s^2): far below the worst channel's error
        assert ref.relative_error < 0.2 * ref.max_channel_relative_error


def test_a_channel_without_response_is_nan_and_does_not_count(ds):
    # q2 = 0: tip_x does not move under either torque (the arm is stretched along x)
    at_zero = ds.step_error_rel_channel.sel(q2=0.0, output="tip_x").values
    assert np.isnan(at_zero).all()
    rest = ds.step_error_rel_channel.sel(q2=0.0).values
    assert float(ds.step_error_rel.sel(q2=0.0)) == np.nanmax(rest)


def test_responding_channels_use_the_rows_and_columns_of_the_same_configuration():
    # config 0: a rounding-size peak next to a large one in its column (the coupled model at θ2 = 90°)
    # is no response; config 1: every channel responds; config 2: a non-finite model responds nowhere
    peak = np.array([[[3.0e2, 0.0], [5.8e-15, 2.0]], [[1.0, 1e-3], [1e-6, 1.0]], [[np.nan] * 2] * 2])
    responds = responding_channels(peak)
    assert responds.tolist() == [
        [[True, False], [False, True]],
        [[True, True], [True, True]],
        [[False, False], [False, False]],
    ]
    rel = channel_relative_errors(np.full_like(peak, 0.5), peak)
    assert np.isnan(rel[0, 0, 1]) and np.isnan(rel[0, 1, 0]) and rel[0, 1, 1] == 0.25 and rel[1, 1, 0] == 0.5e6
    assert CHANNEL_PEAK_RTOL == 1e-10


def test_the_figure_and_the_summary_show_the_error_per_output_kind(ds):
    by_kind = step_error_by_output_kind(ds)
    assert list(by_kind.kind.values) == ["position", "velocity", "acceleration"]
    channel = ds.step_error_rel_channel
    np.testing.assert_array_equal(
        by_kind.sel(kind="velocity").values, channel.sel(output="rate_q1").max("input").values
    )
    np.testing.assert_array_equal(by_kind.sel(kind="position").values,
                                  channel.sel(output=["tip_x", "tip_y"]).max(("output", "input"), skipna=True).values)  # fmt: skip
    np.testing.assert_array_equal(by_kind.max("kind").values, ds.step_error_rel.values)
    fig = summary_figure(ds)
    legends = [[t.get_text() for t in ax.get_legend().get_texts()] for ax in fig.axes if ax.get_legend() is not None]
    assert ["position", "velocity", "acceleration"] in legends
    line = next(x for x in summary_lines(ds) if x.startswith("relative step error"))
    assert "per input-output channel" in line and "largest:" in line
