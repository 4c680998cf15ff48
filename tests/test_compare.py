"""``flexred compare`` on a reduced set of orders: table, CSV, PNG, target lines, failures reported."""

from __future__ import annotations

import csv

import numpy as np
import pytest

from flexred.reduction.cli import main
from flexred.reduction.studies.compare import (
    CSV_COLUMNS,
    _common_denominator_realization,
    build_case,
    compare_case,
    target_lines,
)
from flexred.reduction.algorithms.metrics import step_samples as sampled_step


@pytest.fixture(scope="module")
def example1_rows():
    case = build_case("example1")
    return case, compare_case(case, orders=[1, 2, 3])


def test_cli_writes_table_csv_and_png(tmp_path, capsys):
    csv_path = tmp_path / "rows.csv"
    png_path = tmp_path / "fig.png"
    status = main(
        ["compare", "--examples", "example1", "--orders", "2-3", "--csv", str(csv_path), "--png", str(png_path)]
    )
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
    # DENR = s²·quintic with 5 RHP roots: +0.141 and the pairs at Re +8.1e-4, +1.0e-5 (docs/errata.md E2-9)
    assert printed.rhp_poles == 5 and not printed.rigid_kept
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
    y = sampled_step(
        np.array([[0, 1], [-4, 0.0]]), np.array([[0], [1.0]]), np.array([[1, 0.0]]), np.zeros((1, 1)), 10.0, 1001
    )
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


def test_compare_counts_right_half_plane_poles_like_the_sweep():
    import flexred.reduction.studies.compare as compare
    import flexred.reduction.sweep as sweep

    assert compare.RHP_RTOL == sweep.RHP_RTOL


#: a tiny sweep grid for the ``sweep`` case: 2 x 7 configurations (θ2 does not matter for the radial model)
TINY_THETA2 = "0:45:2"
TINY_THETA3 = "0:180:7"


def test_sweep_case_uses_the_real_sweep_and_its_worst_configuration():
    from flexred import codegen
    from flexred.models.manipulator.parameters import DEFAULT_NORMALIZED
    from flexred.reduction.studies.compare import SWEEP_ORDER, SWEEP_SHIFT, sweep_worst_configuration
    from flexred.reduction.sweep import sweep

    worst = sweep_worst_configuration(TINY_THETA2, TINY_THETA3)
    assert worst.source == "flexred.reduction.sweep" and worst.n_configs == 14
    # the worst configuration is the argmax of the sweep's long-horizon step error relative to the
    # largest full response (compare's own definition; the sweep's step_error_rel is per channel)
    ds = sweep(
        "radial",
        theta2=TINY_THETA2,
        theta3=TINY_THETA3,
        order=SWEEP_ORDER,
        shift=SWEEP_SHIFT,
        params=DEFAULT_NORMALIZED,
        method="shifted_bt",
        horizon=40.0,
        n_time=worst.n_time,
        progress=False,
    )
    relative = ds.step_error / ds.step_peak_channel.max(("output", "input"))
    assert worst.error == float(relative.max())
    assert worst.error == float(relative.sel(theta2=worst.theta2, theta3=worst.theta3))
    assert worst.theta2 == 0.0  # first of the equal θ2 columns
    # the independent loop (reduction.reductors.shifted + exact samples of this module) finds the same configuration
    own = sweep_worst_configuration(TINY_THETA2, TINY_THETA3, own_grid=True)
    assert (own.theta2, own.theta3) == (worst.theta2, worst.theta3)
    assert own.error == pytest.approx(worst.error, rel=1e-9)
    # the case is the generated radial model with the package default parameters at that configuration
    case = build_case("sweep", sweep_theta2=TINY_THETA2, sweep_theta3=TINY_THETA3)
    expected = codegen.load("radial").second_order(np.deg2rad([0.0, worst.theta2, worst.theta3]), DEFAULT_NORMALIZED)
    np.testing.assert_array_equal(case.full.M, expected.M)
    np.testing.assert_array_equal(case.full.K, expected.K)
    assert case.shift == SWEEP_SHIFT == 0.2 and case.horizons == (5.0, 40.0)
    assert f"θ3 = {worst.theta3:g}°" in case.description and "flexred.reduction.sweep" in case.description
    # compare's own measurement of the report's order-7 model there is the sweep's number (same samples)
    rows = compare_case(case, methods=("shifted_bt", "rigid_modal"), orders=[6, 7], with_bound=False)
    report = next(r for r in rows if r.method == "shifted_bt" and r.order == 7)
    assert report.error_long == pytest.approx(worst.error, rel=1e-9)
    assert report.rhp_poles >= 1 and not report.rigid_kept
    line = next(t for t in target_lines(rows) if t.order == 7)
    assert line.met and line.best_method == "rigid_modal" and line.best_order == 6


def test_sweep_grid_options_reach_the_sweep(capsys):
    status = main(
        [
            "compare",
            "--examples",
            "sweep",
            "--orders",
            "6",
            "--methods",
            "shifted_bt,rigid_modal",
            "--no-bound",
            "--png",
            "",
            "--sweep-theta2",
            "0",
            "--sweep-theta3",
            "0:180:7",
        ]
    )
    out = capsys.readouterr().out
    assert status == 0
    assert "sweep over θ2 = 0, θ3 = 0:180:7 [deg] (7 configurations, flexred.reduction.sweep)" in out
    assert main(["compare", "--examples", "sweep", "--sweep-theta3", "180:0:3"]) == 2
    err = capsys.readouterr().err
    assert "flexred compare: error: sweep_theta3 = '180:0:3'" in err


def test_gap_columns_ncf_bound_holds_and_the_cli_writes_them(tmp_path, capsys):
    """ncf_bt's row carries its a-priori bound, equal to the method's own; the measured ν-gap is
    below it (Vinnicombe's bound min(1, 2 Σ σ) is a theorem: a violation is a bug in one of the
    two); the CLI's ``--gap`` writes the columns. Example 1, order 7: bound 0.0038, gap 0.0032."""
    from flexred.reduction.reductors.methods import METHODS

    csv_path = tmp_path / "gap.csv"
    status = main(
        [
            "compare",
            "--examples",
            "example1",
            "--orders",
            "7",
            "--methods",
            "ncf_bt,shifted_bt",
            "--gap",
            "--no-bound",
            "--no-png",
            "--quiet",
            "--csv",
            str(csv_path),
        ]
    )
    out = capsys.readouterr().out
    assert status == 0 and "gap_bnd" in out and "nu_gap" in out
    with open(csv_path) as handle:
        rows = {r["method"]: r for r in csv.DictReader(handle)}
    ncf = rows["ncf_bt"]
    expected = METHODS["ncf_bt"](build_case("example1").full, 7, 0.0).gap_bound
    assert float(ncf["gap_bound"]) == expected
    assert 0.0 < float(ncf["nu_gap"]) <= float(ncf["gap_bound"]) * (1 + 1e-6)
    assert float(ncf["nu_gap_frequency"]) > 0.0
    # a dropped undamped mode is a resonance the reduced model lacks: chordal distance 1
    assert rows["shifted_bt"]["gap_bound"] == "" and float(rows["shifted_bt"]["nu_gap"]) == pytest.approx(1.0, abs=1e-6)
