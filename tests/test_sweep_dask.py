"""The same sweep on a dask.distributed cluster (a LocalCluster in this process) gives the same numbers."""

from __future__ import annotations

import numpy as np
import pytest

from flexred.models.errors import FlexredValueError
from flexred.reduction.sweep import sweep

from _sweep_double import RadialDouble, load_generated

distributed = pytest.importorskip("distributed")

KW = dict(theta2=[0.0, 45.0], theta3="0:180:9", order=6, shift=0.2, method="shifted_bt", chunk_size=5, progress=False)


@pytest.fixture(scope="module")
def cluster():
    with distributed.LocalCluster(n_workers=1, threads_per_worker=1, processes=False, dashboard_address=None) as lc:
        yield lc


def test_dask_cluster_gives_the_serial_numbers(cluster, tmp_path):
    serial = sweep(RadialDouble(), executor="serial", **KW)
    on_dask = sweep(RadialDouble(), scheduler=cluster.scheduler_address, out=tmp_path / "d.nc", **KW)
    for var in serial.data_vars:
        assert np.array_equal(serial[var].values, on_dask[var].values, equal_nan=True), var


def test_dask_client_object_is_accepted(cluster):
    with distributed.Client(cluster) as client:
        ds = sweep(RadialDouble(), executor="dask", scheduler=client, **KW)
    assert ds.sizes["theta3"] == 9 and (ds.status.values == 0).all()


def test_unreachable_scheduler_is_a_clear_error():
    from flexred.reduction.sweep.executors import get_executor

    with pytest.raises(FlexredValueError, match="cannot connect to the dask scheduler at 'tcp://127.0.0.1:1'"):
        get_executor("dask", scheduler="tcp://127.0.0.1:1", timeout=1.0)


def test_dask_without_scheduler_is_a_clear_error():
    from flexred.reduction.sweep.executors import get_executor

    with pytest.raises(FlexredValueError, match="needs a scheduler address"):
        get_executor("dask")


def test_cli_scheduler_option_runs_on_the_cluster(cluster, tmp_path, capsys):
    load_generated("radial")  # skips only when no C compiler exists; any other failure fails
    from flexred.reduction.cli import main
    from flexred.reduction.sweep.store import open_sweep

    out = tmp_path / "cli.nc"
    args = [
        "sweep",
        "--method",
        "shifted_bt",
        "--theta2",
        "0:90:2",
        "--theta3",
        "0:180:5",
        "--chunk-size",
        "3",
        "--no-plot",
        "--quiet",
        "--out",
        str(out),
    ]
    assert main([*args, "--scheduler", cluster.scheduler_address]) == 0, capsys.readouterr().err
    serial_out = tmp_path / "serial.nc"
    assert main([*args[:-1], str(serial_out), "--executor", "serial"]) == 0
    a, b = open_sweep(out), open_sweep(serial_out)
    for var in a.data_vars:
        assert np.array_equal(a[var].values, b[var].values, equal_nan=True), var
