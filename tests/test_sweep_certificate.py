"""The sweep with every registered method: certificate, method attribute, right-half-plane poles.

Real generated radial model (``flexred.codegen.load``), package default parameters, a tiny grid
(θ3 = 30°, 150°; θ2 does not matter for this model), horizon T = 40 (the long horizon of
``flexred compare``). For every method of ``flexred.reduction.reductors.methods.METHODS`` at orders 6 (allowed
for every method) and 7 (odd: not allowed for the second-order methods):

* the certified bound is never below the measured step error -- neither the sweep's
  ``step_error`` nor an independent, denser exact sampling of the dataset's reduced model
  against the full model (``flexred.reduction.algorithms.metrics.step_samples``, >= 40 samples per fastest period);
* ``certificate`` is NaN exactly where the reduction failed (``status == 1``), and everywhere
  when it was not asked for;
* ``n_rhp_poles`` equals an independent count of ``eigvals(A_r)`` with the sweep's tolerance,
  is 0 for the structure-preserving methods, and -1 where the reduction failed.
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from flexred import codegen
from flexred.models.manipulator.parameters import DEFAULT_NORMALIZED
from flexred.reduction.algorithms.metrics import step_samples as sampled_step
from flexred.reduction.reductors.methods import METHODS
from flexred.reduction.sweep import RHP_RTOL, sweep

THETA3 = [30.0, 150.0]
HORIZON = 40.0
SHIFT = 0.2
#: methods whose reduced poles are on the imaginary axis by construction (docs/compare.md)
AXIS_METHODS = ("rigid_modal", "structure_bt", "structure_bt_free")
#: methods that allow odd orders (first-order balanced truncation)
ODD_ORDER_METHODS = ("shifted_bt", "rigid_shifted_bt")


@pytest.fixture(scope="module")
def radial():
    return codegen.load("radial")


@pytest.fixture(
    scope="module", params=[(m, r) for m in sorted(METHODS) for r in (6, 7)], ids=lambda mr: f"{mr[0]}-{mr[1]}"
)
def swept(request, radial):
    method, order = request.param
    ds = sweep(
        radial,
        theta2=[0.0],
        theta3=THETA3,
        order=order,
        shift=SHIFT,
        params=DEFAULT_NORMALIZED,
        method=method,
        horizon=HORIZON,
        n_time=1001,
        certificate=True,
        progress=False,
        executor="serial",
    )
    return method, order, ds


def _dense_step_error(radial, ds, theta3: float) -> float:
    """max |y - y_r| over channels on [0, T], exact samples, >= 40 per period of the fastest pole."""
    point = ds.sel(theta2=0.0, theta3=theta3)
    r = int(point.order)
    full = radial.second_order(np.deg2rad([0.0, 0.0, theta3]), DEFAULT_NORMALIZED).to_statespace()
    A_r = point.A_r.values[:r, :r]
    rho = max(np.abs(np.linalg.eigvals(np.asarray(full.A))).max(), np.abs(np.linalg.eigvals(A_r)).max())
    n = max(4001, math.ceil(40 * HORIZON * rho / (2 * math.pi)) + 1)
    y = sampled_step(full.A, full.B, full.C, full.D, HORIZON, n)
    y_r = sampled_step(A_r, point.B_r.values[:r], point.C_r.values[:, :r], point.D_r.values, HORIZON, n)
    return float(np.abs(y - y_r).max())


def test_dataset_records_method_and_certificate(swept):
    method, order, ds = swept
    assert ds.attrs["method"] == method and ds.attrs["certificate_computed"] == 1
    failed = ds.status.values != 0
    # order 7 is impossible for the second-order methods, possible for the others (a method
    # registered later is only checked for the NaN rule below)
    if method in AXIS_METHODS:
        assert failed.all() == (order % 2 == 1)
    if method in ODD_ORDER_METHODS:
        assert not failed.any()
    # NaN exactly where the reduction failed (docs/sweep.md)
    np.testing.assert_array_equal(np.isnan(ds.certificate.values), failed)
    np.testing.assert_array_equal(np.isnan(ds.step_error.values), failed)


def test_certificate_is_never_below_the_measured_step_error(swept, radial):
    method, order, ds = swept
    ok = ds.status.values[0] == 0
    for theta3, is_ok in zip(THETA3, ok):
        if not is_ok:
            continue
        bound = float(ds.certificate.sel(theta2=0.0, theta3=theta3))
        sampled = float(ds.step_error.sel(theta2=0.0, theta3=theta3))
        dense = _dense_step_error(radial, ds, theta3)
        # the sweep's own samples and the dense exact samples agree where they coincide (t = 0, T, ...)
        assert dense >= sampled * (1 - 1e-6)
        # 1e-9 relative: round-off of the sampled responses, nothing else
        assert sampled <= bound * (1 + 1e-9), (method, order, theta3, sampled, bound)
        assert dense <= bound * (1 + 1e-9), (method, order, theta3, dense, bound)
        assert np.isfinite(bound)


def test_rhp_pole_count_per_method(swept):
    method, order, ds = swept
    for theta3 in THETA3:
        point = ds.sel(theta2=0.0, theta3=theta3)
        if int(point.status) != 0:
            assert int(point.n_rhp_poles) == -1
            continue
        r = int(point.order)
        poles = np.linalg.eigvals(point.A_r.values[:r, :r])
        scale = max(1.0, float(np.abs(point.frequencies.values).max()))
        assert int(point.n_rhp_poles) == int(np.count_nonzero(poles.real > RHP_RTOL * scale))
        if method in AXIS_METHODS:
            assert int(point.n_rhp_poles) == 0
            assert np.abs(poles.real).max() <= 1e-7 * scale
        if method == "shifted_bt" and order == 7:
            # the report's weakness, as in its printed Example 2 model (DENR has right-half-plane roots)
            assert int(point.n_rhp_poles) >= 1


def test_no_certificate_unless_asked(radial):
    ds = sweep(
        radial,
        theta2=[0.0],
        theta3=THETA3,
        order=6,
        shift=SHIFT,
        method="rigid_modal",
        horizon=HORIZON,
        progress=False,
        executor="serial",
    )
    assert np.isnan(ds.certificate.values).all() and ds.attrs["certificate_computed"] == 0
    assert (ds.status.values == 0).all()


def test_cli_sweep_with_method_and_certificate(tmp_path, capsys):
    from flexred.reduction.cli import main
    from flexred.reduction.sweep import open_sweep

    out = tmp_path / "r.nc"
    status = main(
        [
            "sweep",
            "--method",
            "structure_bt",
            "--order",
            "6",
            "--theta2",
            "0",
            "--theta3",
            "150",
            "--horizon",
            "40",
            "--certificate",
            "--out",
            str(out),
            "--no-plot",
        ]
    )
    assert status == 0
    assert "certified bound of the step error on [0, 40]" in capsys.readouterr().out
    ds = open_sweep(out)
    assert ds.attrs["method"] == "structure_bt" and int(ds.n_rhp_poles.values.ravel()[0]) == 0
    assert ds.step_error.values.ravel()[0] <= ds.certificate.values.ravel()[0] * (1 + 1e-9)


def test_default_order_is_the_largest_the_method_accepts():
    """Without order/tol, second-order methods get 2n - 2 (even) and first-order ones 2n - 1."""
    from flexred.reduction.reductors.methods import SECOND_ORDER_METHODS, default_order
    from flexred.reduction.sweep import sweep

    assert default_order("shifted_bt", 8) == 7
    for name in SECOND_ORDER_METHODS:
        assert default_order(name, 8) == 6
    ds = sweep(model="radial", theta2="0:0:1", theta3="60:60:1", method="structure_bt", horizon=None, progress=False)
    assert int(ds.order.max()) == 6
    assert int(ds.status.max()) == 0
