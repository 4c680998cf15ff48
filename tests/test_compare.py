"""``flexred compare`` on a reduced set of orders: table, CSV, PNG, target lines, failures reported."""

from __future__ import annotations

import csv

import numpy as np
import pytest

from reduction.cli import main
from reduction.compare import (
    CSV_COLUMNS,
    _common_denominator_realization,
    build_case,
    compare_case,
    sampled_step,
    target_lines,
)


@pytest.fixture(scope="module")
def example1_rows():
    case = build_case("example1")
    return case, compare_case(case, orders=[1, 2, 3])


def test_cli_writes_table_csv_and_png(tmp_path, capsys):
    csv_path = tmp_path / "rows.csv"
    png_path = tmp_path / "fig.png"
    status = main(["compare", "--examples", "example1", "--orders", "2-3", "--csv", str(csv_path),
                   "--png", str(png_path)])
    out = capsys.readouterr().out
    assert status == 0
    assert "== example1" in out and "Target:" in out and "MET     example1  order 2 shifted_bt" in out
    with open(csv_path) as handle:
        rows = list(csv.DictReader(handle))
    assert tuple(rows[0].keys()) == CSV_COLUMNS
    methods = {(r["method"], int(r["order"])) for r in rows}
    for method in ("shifted_bt", "balred", "rigid_modal", "structure_bt", "structure_bt_free", "rigid_shifted_bt"):
        assert (method, 2) in methods and (method, 3) in methods  # failures are rows too
    assert ("printed", 2) in methods
    by_key = {(r["method"], int(r["order"])): r for r in rows}
    assert by_key[("balred", 2)]["status"].startswith("failed: balred returned order 10")
    assert by_key[("rigid_modal", 3)]["status"].startswith("failed:") and by_key[("rigid_modal", 3)]["error_long"] == ""
    assert png_path.stat().st_size > 10_000


def test_properties_shown_by_the_table(example1_rows):
    case, rows = example1_rows
    by_key = {(r.method, r.order): r for r in rows}
    report = by_key[("shifted_bt", 2)]
    printed = by_key[("printed", 2)]
    assert report.rhp_poles == 1 and not report.rigid_kept  # the report's weakness
    assert printed.rhp_poles == 1 and not printed.rigid_kept
    # computed and printed order-2 models agree (printed to 5 digits)
    assert printed.error_long == pytest.approx(report.error_long, rel=0.02)
    for method in ("rigid_modal", "structure_bt"):
        row = by_key[(method, 2)]
        assert row.ok and row.rhp_poles == 0 and row.rigid_kept
        assert row.error_long <= 0.1 * report.error_long
    # every certified bound covers the measured long-horizon error (same normalization)
    for row in rows:
        if row.ok:
            assert row.bound is not None and row.error_long <= row.bound * (1 + 1e-9)


def test_target_lines_say_met_and_explain_misses(example1_rows):
    _, rows = example1_rows
    lines = {(t.report_method, t.order): t for t in target_lines(rows)}
    assert lines[("shifted_bt", 2)].met and lines[("shifted_bt", 3)].met and lines[("printed", 2)].met
    assert lines[("shifted_bt", 3)].best_order == 2  # "same or lower order"
    miss = lines[("shifted_bt", 1)]
    assert not miss.met and miss.best_method is None and "rigid-body double poles" in miss.reason


def test_example2_printed_model_is_realized_with_its_printed_poles():
    case = build_case("example2")
    assert case.n_states == 8 and case.printed_order == 7
    rows = compare_case(case, methods=("printed", "rigid_modal"), orders=[6, 7], with_bound=False)
    printed = next(r for r in rows if r.method == "printed")
    assert printed.rhp_poles == 3 and not printed.rigid_kept  # DENR = s²(...) with 3 RHP roots
    best = next(r for r in rows if r.method == "rigid_modal" and r.order == 6)
    assert best.rhp_poles == 0 and best.rigid_kept and best.error_long <= 0.1 * printed.error_long


def test_common_denominator_realization_matches_the_transfer_function():
    nums = [[[1.0, 2.0], [3.0, 0.0, 1.0]], [[0.5], [2.0, 1.0, 0.0]]]
    den = [2.0, 3.0, 4.0]
    sys = _common_denominator_realization(nums, den)
    for s in (0.3j, 1.0 + 2.0j):
        expected = np.array([[np.polyval(n, s) / np.polyval(den, s) for n in row] for row in nums])
        np.testing.assert_allclose(sys(s), expected, rtol=1e-12)


def test_sampled_step_matches_the_closed_form():
    # G = 1/(s² + 4): step response (1 - cos 2t)/4
    y = sampled_step(np.array([[0, 1], [-4, 0.0]]), np.array([[0], [1.0]]), np.array([[1, 0.0]]), np.zeros((1, 1)),
                     10.0, 1001)
    t = np.linspace(0, 10, 1001)
    np.testing.assert_allclose(y[:, 0, 0], (1 - np.cos(2 * t)) / 4, atol=1e-12)


@pytest.mark.parametrize(
    ("argv", "message"),
    [
        (["compare", "--examples", "example9"], "--examples"),
        (["compare", "--orders", "two"], "--orders"),
        (["compare", "--orders", "0-2"], "--orders"),
        (["compare", "--methods", "magic"], "--methods"),
    ],
)
def test_bad_options_exit_with_status_2(argv, message, capsys):
    assert main(argv) == 2
    assert f"flexred compare: error: {message}" in capsys.readouterr().err


def test_certified_shift_improves_the_reports_method_on_the_long_horizon(example1_rows):
    case, rows = example1_rows
    report = next(r for r in rows if r.method == "shifted_bt" and r.order == 2)
    [cert] = compare_case(case, methods=("shifted_bt_cert",), orders=[2])
    assert cert.ok and cert.error_long < report.error_long / 100
    assert cert.bound < report.bound and cert.error_long <= cert.bound


def test_sweep_case_on_the_own_grid_is_the_worst_configuration():
    import math

    from reduction.compare import _radial_model, _identified, _step_relative_error
    from reduction.shifted import shifted_balanced_truncation

    case = build_case("sweep", use_sweep_module=False)
    theta3 = float(case.description.split("θ3 = ")[1].split("°")[0])
    assert theta3 in np.linspace(0.0, 180.0, 37)
    params, shift = _identified()
    worst = _step_relative_error(case.full, shifted_balanced_truncation(case.full, 7, shift).reduced, 40.0)
    for other in (theta3 - 30.0, theta3 + 20.0):
        if 0.0 <= other <= 180.0:
            model = _radial_model(math.radians(other), params)
            err = _step_relative_error(model, shifted_balanced_truncation(model, 7, shift).reduced, 40.0)
            assert err <= worst
    rows = compare_case(case, methods=("shifted_bt", "rigid_modal"), orders=[4], with_bound=False)
    [line] = target_lines(rows)
    assert line.met and line.best_method == "rigid_modal"


def test_worst_configuration_is_read_from_the_sweep_dataset(monkeypatch):
    import xarray as xr

    import reduction.sweep
    from reduction.compare import _worst_from_sweep

    theta2 = np.array([0.0, 45.0])
    theta3 = np.array([30.0, 60.0, 150.0])
    values = np.array([[0.1, 0.2, 0.3], [0.1, 2.5, 0.3]])  # largest at θ2 = 45°, θ3 = 60°
    calls = {}

    def fake_sweep(model, **kwargs):
        calls.update(kwargs, model=model)
        return xr.Dataset({"step_error_rel": (("theta2", "theta3"), values)},
                          coords={"theta2": theta2, "theta3": theta3})

    monkeypatch.setattr(reduction.sweep, "sweep", fake_sweep)
    theta, source = _worst_from_sweep(0.2, 40.0, 7)
    assert theta == 60.0 and "step_error_rel" in source
    assert calls["model"] == "radial" and calls["horizon"] == 40.0 and calls["order"] == 7 and calls["shift"] == 0.2
