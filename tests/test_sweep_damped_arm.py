"""The sweep of damped arms and of arms with velocity / acceleration outputs (the general path).

Every number of the dataset is checked against an independent per-configuration computation:
the registered reduction method on ``arm.second_order(theta_deg=...)`` (the arm's own symbolic
evaluation, not the generated batched evaluator), the poles of ``to_statespace().A`` and
python-control step responses (``control.step_response``) of the full and reduced models.
"""

from __future__ import annotations

import control
import numpy as np
import pytest

from flexred.models.arm import ArmModel
from flexred.models.arm.examples import elastic_two_link_matrices
from flexred.reduction.reductors.methods import get_method
from flexred.reduction.sweep import sweep

HORIZON, N_TIME, SHIFT, ORDER = 0.5, 201, 1.0, 6
GRID = {"q2": "0:90:4"}  # q2 = 0, 30, 60, 90 deg; q1 fixed at 0


def _sensor_arm(D=None, name="sensor_arm", damping=None):
    """The elastic two-link arm with the tip position, a joint-1 rate gyro and an accelerometer on
    deflection d1 (its feedthrough C_a M^-1 B is nonzero), optionally with a damping matrix D."""
    base = elastic_two_link_matrices()
    return ArmModel.from_matrices(
        base.M, base.K, base.B, base.C, angles=list(base.angles), D=D, coordinates=base.coordinates,
        inputs=base.inputs, outputs=("tip_x", "tip_y", "rate_q1", "acc_d1"), C_velocity=[[1.0, 0.0, 0.0, 0.0]],
        C_acceleration=[[0.0, 0.0, 1.0, 0.0]], damping=damping, name=name,
    )  # fmt: skip


def _step(sys, times):
    y = control.step_response(sys, T=times).outputs
    return np.asarray(y).reshape(sys.noutputs, sys.ninputs, times.size)


def _check_against_reference(arm, ds, method, q2_values, *, options=None):
    """At the given grid points: dataset poles, reduced poles and step error = the per-configuration
    computation (returns the largest relative deviations seen)."""
    times = np.linspace(0.0, HORIZON, N_TIME)
    worst = {"poles_full": 0.0, "poles_reduced": 0.0, "step_error": 0.0, "D_r": 0.0}
    for q2 in q2_values:
        row = ds.sel(q2=q2)
        model = arm.second_order(theta_deg={"q1": 0.0, "q2": q2})
        full = model.to_statespace()
        result = get_method(method)(model, ORDER, SHIFT, **(options or {}))
        red = result.reduced
        assert int(row.status) == 0 and int(row.order) == ORDER
        scale = max(1.0, np.abs(np.linalg.eigvals(full.A)).max())
        ref_full = np.sort_complex(np.linalg.eigvals(full.A))
        got_full = np.sort_complex(row.poles_full.values)
        np.testing.assert_allclose(got_full, ref_full, rtol=0, atol=1e-9 * scale)
        ref_red = np.sort_complex(np.linalg.eigvals(red.A))
        got_red = np.sort_complex(row.poles_reduced.values[:ORDER])
        np.testing.assert_allclose(got_red, ref_red, rtol=0, atol=1e-7 * scale)
        np.testing.assert_allclose(row.D_r.values, red.D, rtol=0, atol=1e-9 * max(1.0, np.abs(red.D).max()))
        y_full, y_red = _step(full, times), _step(red, times)
        ref_err = np.abs(y_full - y_red).max()
        peak = np.abs(y_full).max()
        np.testing.assert_allclose(float(row.step_error), ref_err, rtol=1e-9, atol=1e-10 * peak)
        # per input-output channel, each relative to its own peak (NaN: no response, e.g. tip_x at q2 = 0)
        channel_peak = np.abs(y_full).max(axis=2)  # y: (output, input, time)
        with np.errstate(invalid="ignore", divide="ignore"):
            ref_channel = np.where(channel_peak > 0, np.abs(y_full - y_red).max(axis=2) / channel_peak, np.nan)
        got_channel = row.step_error_rel_channel.transpose("output", "input").values
        np.testing.assert_allclose(got_channel, ref_channel, rtol=1e-9, atol=1e-10)
        np.testing.assert_allclose(float(row.step_error_rel), np.nanmax(ref_channel), rtol=1e-9, atol=1e-10)
        worst["poles_full"] = max(worst["poles_full"], np.abs(got_full - ref_full).max() / scale)
        worst["poles_reduced"] = max(worst["poles_reduced"], np.abs(got_red - ref_red).max() / scale)
        worst["step_error"] = max(worst["step_error"], abs(float(row.step_error) - ref_err) / max(ref_err, 1e-300))
    return worst


@pytest.mark.parametrize(
    "damping, kind",
    [({"rayleigh": (0.5, 1e-3)}, "rayleigh"), ({"modal": 0.05}, "modal")],
    ids=["rayleigh", "modal"],
)
@pytest.mark.parametrize("method", ["shifted_bt", "structure_bt"])
def test_damped_arm_sweep_equals_per_configuration_reduction(damping, kind, method):
    arm = elastic_two_link_matrices().with_damping(damping)
    ds = sweep(arm, grid=GRID, order=ORDER, shift=SHIFT, method=method, horizon=HORIZON, n_time=N_TIME,
               executor="serial", progress=False)  # fmt: skip
    assert (ds.status == 0).all() and ds.attrs["damping_kind"] == kind
    assert ds.attrs["reduction_path"].startswith("general")
    if kind == "rayleigh":
        assert ds.attrs["damping_rayleigh_alpha"] == 0.5 and ds.attrs["damping_rayleigh_beta"] == 1e-3
    else:
        np.testing.assert_array_equal(ds.attrs["damping_modal_ratios"], [0.05])
    # damped: every flexible pole strictly in the left half-plane, the 4 rigid poles at (or near) 0
    real = np.sort(ds.poles_full.values.real, axis=-1)
    assert (real[..., :4] < -1e-3).all()
    _check_against_reference(arm, ds, method, [30.0, 90.0])


def test_undamped_arm_still_takes_the_batched_kernel():
    ds = sweep(elastic_two_link_matrices(), grid=GRID, order=ORDER, shift=SHIFT, method="shifted_bt", horizon=HORIZON,
               n_time=N_TIME, executor="serial", progress=False)  # fmt: skip
    assert ds.attrs["reduction_path"] == "batched undamped modal kernel" and ds.attrs["damping_kind"] == "none"
    assert list(ds.output_kind.values) == ["position", "position"]


@pytest.mark.parametrize("D", [None, np.diag([0.0, 0.0, 0.02, 0.01])], ids=["undamped", "deflection-damped"])
def test_velocity_and_acceleration_outputs(D):
    arm = _sensor_arm(D=D)
    ds = sweep(arm, grid=GRID, order=ORDER, shift=SHIFT, method="shifted_bt", horizon=HORIZON, n_time=N_TIME,
               executor="serial", progress=False)  # fmt: skip
    assert (ds.status == 0).all()
    assert list(ds.output_kind.values) == ["position", "position", "velocity", "acceleration"]
    assert ds.attrs["damping_kind"] == ("none" if D is None else "matrix D(θ)")
    np.testing.assert_array_equal(ds.C_velocity.values, [[1.0, 0.0, 0.0, 0.0]])
    np.testing.assert_array_equal(ds.C_acceleration.values, [[0.0, 0.0, 1.0, 0.0]])
    assert np.abs(ds.D_r.sel(output="acc_d1")).max() > 1.0  # the accelerometer's feedthrough C_a M^-1 B
    _check_against_reference(arm, ds, "shifted_bt", [0.0, 60.0])


def test_coupling_damping_fails_those_configurations_with_the_reason():
    arm = _sensor_arm(D=0.01 * np.eye(4), name="coupled")
    ds = sweep(arm, grid=GRID, order=ORDER, shift=SHIFT, method="structure_bt", horizon=HORIZON, n_time=N_TIME,
               executor="serial", progress=False)  # fmt: skip
    assert (ds.status == 1).all() and np.isnan(ds.step_error).all()
    assert "couples the rigid-body modes" in ds.attrs["first_failure"]


def test_cli_sweeps_a_damped_arm_file_and_resumes(tmp_path):
    from flexred.reduction.cli import main
    from flexred.reduction.sweep.store import open_sweep

    source = tmp_path / "my_arm.py"
    source.write_text(
        "from flexred.models.arm.examples import elastic_two_link_matrices\n"
        "arm = elastic_two_link_matrices('damped_cli_arm').with_damping({'modal': 0.03})\n"
    )
    out = tmp_path / "damped.nc"
    args = ["sweep", "--model", f"{source}:arm", "--angle", "q2=0:90:3", "--order", "6", "--shift", "1",
            "--method", "shifted_bt", "--horizon", "0.5", "--n-time", "101", "--out", str(out), "--quiet"]  # fmt: skip
    assert main(args) == 0
    assert out.exists() and out.with_suffix(".png").exists()
    ds = open_sweep(out)
    assert ds.attrs["damping_kind"] == "modal" and (ds.status == 0).all() and ds.step_error.shape == (3,)
    stamp = out.stat().st_mtime_ns
    assert main(args) == 0  # finished file: reused, not recomputed
    assert out.stat().st_mtime_ns == stamp


def test_the_general_path_computes_repeated_configurations_once(monkeypatch):
    """A damped arm with a rate gyro whose matrices do not depend on q1: a grid over q1 repeats every
    configuration, and the general path computes each distinct one once (as the undamped kernel
    does), the copies bit for bit the numbers of a sweep without repetitions."""
    import flexred.reduction.sweep.chunk as chunk
    import flexred.reduction.sweep.general as general

    base = elastic_two_link_matrices()
    arm = ArmModel.from_matrices(
        base.M, base.K, base.B, [[1.0, 0.0, 0.0, 0.0], [0.0, 0.0, 1.0, 0.0]], angles=list(base.angles),
        coordinates=base.coordinates, inputs=base.inputs, outputs=("q1", "d1", "rate_q2"),
        C_velocity=[[0.0, 1.0, 0.0, 0.0]], damping={"modal": 0.05}, name="q1_free_arm",
    )  # fmt: skip
    computed = []
    reduce_general = general.reduce_general

    def counting(task):
        computed.append(task.M.shape[0])
        return reduce_general(task)

    monkeypatch.setattr(general, "reduce_general", counting)
    monkeypatch.setattr(chunk, "reduce_general", counting, raising=False)  # the name the chunk module calls
    kw = dict(order=ORDER, shift=SHIFT, horizon=HORIZON, n_time=N_TIME, progress=False, executor="serial")
    repeated = sweep(arm, grid={"q1": "0:90:3", "q2": "0:90:2"}, **kw)
    assert sum(computed) == 2  # 6 configurations, 2 distinct (q2 = 0, 90)
    once = sweep(arm, grid={"q1": "0:0:1", "q2": "0:90:2"}, **kw)
    for name, value in once.data_vars.items():
        if "q1" not in value.dims:  # e.g. the constant output matrix
            np.testing.assert_array_equal(repeated[name].values, value.values, err_msg=name)
            continue
        for q1 in (0.0, 45.0, 90.0):
            np.testing.assert_array_equal(repeated[name].sel(q1=q1).values, value.sel(q1=0.0).values, err_msg=name)
    assert (repeated.status.values == 0).all()
