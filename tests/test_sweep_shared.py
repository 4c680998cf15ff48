"""Identical configurations across chunks: computed once per process, copied bit for bit."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

import flexred.reduction.sweep as sweep_module
import flexred.reduction.sweep.chunk as chunk_module
import flexred.reduction.sweep.plan as plan_module
from flexred.reduction.sweep import sweep

from _sweep_double import RadialDouble

SHIFT = 0.2
KW = dict(
    theta2="0:90:6", theta3="0:180:7", order=6, shift=SHIFT, method="shifted_bt", progress=False, executor="serial"
)


@pytest.fixture()
def counted(monkeypatch):
    """Count the configurations that reduce_unique really computes."""
    rows = []
    original = chunk_module.reduce_unique

    def counting(task):
        rows.append(task.M.shape[0])
        return original(task)

    monkeypatch.setattr(chunk_module, "reduce_unique", counting)
    return rows


def test_repeated_configurations_of_later_chunks_are_not_recomputed(counted):
    double = RadialDouble()  # depends on θ3 only: 7 distinct configurations among 6 x 7
    ds = sweep(double, chunk_size=4, **KW)
    assert sum(counted) == 7
    assert not sweep_module.SHARED_RESULTS  # nothing kept after the sweep
    for var in ("hsv", "A_r", "step_error", "poles_reduced"):
        values = ds[var].values
        assert np.array_equal(values, np.broadcast_to(values[:1], values.shape), equal_nan=True), var


def test_shared_results_are_the_numbers_of_separate_computations(counted, monkeypatch):
    double = RadialDouble()
    shared = sweep(double, chunk_size=4, **KW)
    computed_shared = sum(counted)
    monkeypatch.setattr(chunk_module, "SHARED_RESULT_ROWS", 0)  # every chunk computes its own
    counted.clear()
    separate = sweep(double, chunk_size=4, **KW)
    assert sum(counted) > computed_shared
    for var in shared.data_vars:
        assert np.array_equal(shared[var].values, separate[var].values, equal_nan=True), var


def test_the_settings_digest_covers_everything_but_the_configurations():
    double = RadialDouble()
    M, K = double.M_K_batch(np.deg2rad([[0.0, 0.0, 30.0]]), double.default_parameters)
    task = sweep_module.ChunkTask(
        chunk_id=0,
        indices=np.arange(1),
        M=M,
        K=K,
        B=double.B,
        C=double.C,
        coordinates=double.coordinates,
        inputs=double.inputs,
        outputs=double.outputs,
        order=6,
        tol=None,
        shift=SHIFT,
        method="shifted_bt",
        horizon=5.0,
        n_time=501,
        r_max=6,
    )
    digest = sweep_module.task_settings_digest
    same = dataclasses.replace(task, chunk_id=3, indices=np.arange(5, 6), M=M * 2.0, K=K * 3.0)
    assert digest(same) == digest(task)
    for change in (
        dict(shift=0.3),
        dict(order=5, r_max=5),
        dict(horizon=4.0),
        dict(n_time=401),
        dict(method="structure_bt"),
        dict(B=double.B * 2.0),
        dict(C=double.C[:2]),
        dict(tol=1e-3),
    ):
        assert digest(dataclasses.replace(task, **change)) != digest(task), change


def _spec(n2: int, n3: int):
    double = RadialDouble()
    return sweep_module.SweepSpec(
        model="radial-double",
        model_source_hash="",
        coordinates=double.coordinates,
        inputs=double.inputs,
        outputs=double.outputs,
        parameter_names=(),
        parameter_values=(),
        theta1=0.0,
        theta2=sweep_module.parse_axis(f"0:90:{n2}", "theta2"),
        theta3=sweep_module.parse_axis(f"0:180:{n3}", "theta3"),
        order=7,
        tol=None,
        shift=SHIFT,
        method="shifted_bt",
        horizon=5.0,
        n_time=501,
    )


def test_auto_counts_distinct_configurations_only_for_long_sweeps(monkeypatch):
    monkeypatch.setattr(plan_module, "local_cores", lambda: 2)
    calls = []

    def distinct(n):
        return lambda: calls.append(n) or n

    big = _spec(300, 300)  # 90 000 configurations: ~5 s estimated without duplicates
    assert sweep_module.choose_executor("auto", big, 352, None, count_distinct=distinct(90_000)) == "processes"
    assert sweep_module.choose_executor("auto", big, 352, None, count_distinct=distinct(300)) == "serial"
    assert calls == [90_000, 300]
    small = _spec(19, 37)
    assert sweep_module.choose_executor("auto", small, 3, None, count_distinct=distinct(703)) == "serial"
    assert calls == [90_000, 300]  # not counted: short anyway
    assert sweep_module.choose_executor("serial", big, 352, None) == "serial"


def test_count_distinct_is_bitwise():
    rng = np.random.default_rng(4)
    M = rng.standard_normal((6, 3, 3))
    K = rng.standard_normal((6, 3, 3))
    assert sweep_module.count_distinct_configurations(M, K) == 6
    assert sweep_module.count_distinct_configurations(np.concatenate([M, M[:2]]), np.concatenate([K, K[:2]])) == 6
    K2 = K.copy()
    K2[0, 0, 0] = np.nextafter(K2[0, 0, 0], np.inf)
    assert sweep_module.count_distinct_configurations(np.concatenate([M, M[:1]]), np.concatenate([K, K2[:1]])) == 7
