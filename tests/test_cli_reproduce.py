"""`flexred reproduce`: the PNG, the JSON with the keys documented in docs/reproduce.md, dispatching."""

from __future__ import annotations

import json
import os
import re
import types
from pathlib import Path

import pytest

import flexred.reduction.cli.reproduce as cli_reproduce
from flexred.models.report.example1 import HR_DENOMINATOR, HR_NUMERATOR, TABLE1_POLES, TABLE1_ZEROS
from flexred.reduction.cli import main

PNG_MAGIC = b"\x89PNG\r\n\x1a\n"
DOCS = Path(__file__).resolve().parents[1] / "docs" / "reproduce.md"


@pytest.fixture(scope="module")
def example1_run(tmp_path_factory):
    outdir = tmp_path_factory.mktemp("out")
    json_path = outdir / "sub" / "numbers.json"
    cwd = os.getcwd()
    os.chdir(outdir)  # the default --outdir is relative to the working directory
    try:
        status = main(["reproduce", "example1", "--json", str(json_path)])
    finally:
        os.chdir(cwd)
    return status, outdir, json_path


def test_example1_writes_png_into_default_outdir(example1_run):
    status, outdir, _ = example1_run
    assert status == 0
    pngs = list((outdir / "flexred-output").glob("*.png"))
    assert len(pngs) == 1
    assert pngs[0].read_bytes()[:8] == PNG_MAGIC
    assert pngs[0].stat().st_size > 10_000


def test_example1_json_documented_keys(example1_run):
    _, _, json_path = example1_run
    data = json.loads(json_path.read_text())
    assert list(data) == ["example1"]
    ex1 = data["example1"]
    assert len(ex1["poles"]) == len(TABLE1_POLES) and len(ex1["zeros"]) == len(TABLE1_ZEROS)
    assert ex1["poles"][0] == 0.0
    assert all(p.half_ulp * 4 > abs(p.value - v) for p, v in zip(TABLE1_POLES, ex1["poles"]))
    assert all(p.half_ulp * 4 > abs(p.value - v) for p, v in zip(TABLE1_ZEROS, ex1["zeros"]))
    lower, upper = ex1["shift_interval"]
    assert lower <= ex1["shift"] <= upper
    num, den = ex1["reduced"]["num"], ex1["reduced"]["den"]
    assert len(num) == 3 and len(den) == 3 and den[0] == 1.0
    for printed, value in zip(HR_NUMERATOR + HR_DENOMINATOR, num + den):
        assert printed.contains(value)
    assert Path(ex1["figure"]).name.endswith(".png")
    # no temporary file left next to the JSON; beside it only the record of what flexred wrote
    assert sorted(p.name for p in json_path.parent.iterdir()) == sorted([json_path.name, ".flexred-written.json"])


def test_every_json_key_is_documented(example1_run):
    _, _, json_path = example1_run
    text = DOCS.read_text()
    section = text.split("### Example 1", 1)[1].split("### Example 2", 1)[0]
    documented = set(re.findall(r"`(example1\.[A-Za-z0-9_.\[\]]+)`", section))

    def keys(prefix, value):
        yield prefix
        if isinstance(value, dict):
            for key, item in value.items():
                yield from keys(f"{prefix}.{key}", item)

    ex1 = json.loads(json_path.read_text())["example1"]
    top_and_second_level = {k for k in keys("example1", ex1) if k.count(".") <= 2 and k != "example1"}
    # table1 rows and figure_errors entries are lists/dicts keyed by data: documented as a group
    top_and_second_level = {k for k in top_and_second_level if not k.startswith("example1.figure_errors.")}
    missing = sorted(k for k in top_and_second_level if k not in documented)
    assert not missing, f"undocumented JSON keys: {missing}"
    # and the other way round: every documented key is produced (docs/reproduce.md lists exactly
    # the keys of the JSON, no stale ones)
    produced = set(keys("example1", ex1))
    stale = sorted(k for k in documented if k not in produced)
    assert not stale, f"documented but not produced: {stale}"


def test_example1_grouped_json_entries_have_the_documented_fields(example1_run):
    """table1 rows and figure_errors entries are documented as field lists in one table cell."""
    _, _, json_path = example1_run
    ex1 = json.loads(json_path.read_text())["example1"]
    assert [row["pair"] for row in ex1["table1"]] == [1, 2, 3, 4, 5]
    for row in ex1["table1"]:
        assert set(row) == {"pair", "pole", "pole_printed", "pole_matches", "zero", "zero_printed", "zero_matches"}
    assert [row["pole_printed"] for row in ex1["table1"]] == [p.text for p in TABLE1_POLES]
    assert [row["zero_printed"] for row in ex1["table1"]] == [p.text for p in TABLE1_ZEROS]
    assert list(ex1["figure_errors"]) == ["1", "50", "200"]
    for key, entry in ex1["figure_errors"].items():
        assert set(entry) == {"horizon", "max_abs_error", "max_abs_full", "relative_error", "relative_error_at_end"}
        assert entry["horizon"] == float(key)
        assert entry["relative_error"] == pytest.approx(entry["max_abs_error"] / entry["max_abs_full"], rel=1e-12)
    assert len(ex1["reduced"]["hankel_singular_values"]) == 10
    assert ex1["full"]["den"][0] == 1.0 and len(ex1["full"]["num"]) == len(ex1["full"]["den"]) == 11


def test_example1_text_output_has_table_shift_reduced_model_and_figure(example1_run, capsys, tmp_path):
    """What the issue asks `flexred reproduce example1` to print."""
    assert main(["reproduce", "example1", "--outdir", str(tmp_path)]) == 0
    out = capsys.readouterr().out
    assert "Table 1" in out
    for p in TABLE1_POLES + TABLE1_ZEROS:
        assert p.text in out
    assert re.search(r"Recovered shift a = 0\.(19999|20000)\d+ 1/s", out)
    assert "printed:  H_r(s) = (s^2 + 1.6013e4 s - 7.6801e5) / (s^2 + 3.3671e-3 s - 3.3552e-4)" in out
    assert re.search(r"computed: H_r\(s\) = \(s\^2 \+ 1\.6013\de\+04 s - 7\.6801\de\+05\)", out)
    assert "Figure 3 written to" in out and (tmp_path / "example1_figure3_step_responses.png").is_file()


def _stub_module(name):
    return types.SimpleNamespace(
        reproduce=lambda outdir: {"name": name, "outdir": str(outdir)},
        format_text=lambda result: f"stub {result['name']}",
    )


def test_all_examples_skip_missing_ones(tmp_path, monkeypatch, capsys):
    monkeypatch.setattr(cli_reproduce, "known_examples", lambda: ("example1", "example2"))
    monkeypatch.setattr(cli_reproduce, "is_available", lambda name: name == "example1")
    monkeypatch.setattr(cli_reproduce, "load_example", lambda name: _stub_module(name))
    status = main(["reproduce", "--outdir", str(tmp_path), "--json", str(tmp_path / "r.json")])
    out = capsys.readouterr().out
    assert status == 0
    assert "stub example1" in out
    assert "example2: not available" in out
    assert list(json.loads((tmp_path / "r.json").read_text())) == ["example1"]


def test_all_examples_run_every_available_one(tmp_path, monkeypatch, capsys):
    monkeypatch.setattr(cli_reproduce, "known_examples", lambda: ("example1", "example2"))
    monkeypatch.setattr(cli_reproduce, "is_available", lambda name: True)
    monkeypatch.setattr(cli_reproduce, "load_example", lambda name: _stub_module(name))
    assert main(["reproduce", "--json", str(tmp_path / "r.json")]) == 0
    assert list(json.loads((tmp_path / "r.json").read_text())) == ["example1", "example2"]


def test_explicit_missing_example_is_an_error(monkeypatch, capsys):
    monkeypatch.setattr(cli_reproduce, "known_examples", lambda: ("example1", "example2"))
    monkeypatch.setattr(cli_reproduce, "is_available", lambda name: name == "example1")
    assert main(["reproduce", "example2"]) == 2
    err = capsys.readouterr().err
    assert "flexred reproduce: error:" in err and "example2 is not available" in err


def test_unknown_example_is_an_error(capsys):
    assert main(["reproduce", "example9"]) == 2
    assert "EXAMPLE must be one of" in capsys.readouterr().err


def test_json_write_is_atomic(tmp_path):
    target = tmp_path / "r.json"
    cli_reproduce.write_json_atomically(target, {"a": 1})
    assert json.loads(target.read_text()) == {"a": 1}
    with pytest.raises(ValueError):
        cli_reproduce.write_json_atomically(target, {"a": float("nan")})
    assert json.loads(target.read_text()) == {"a": 1}  # old content intact
    assert [p.name for p in tmp_path.iterdir()] == ["r.json"]


def test_failing_example_does_not_stop_the_others(tmp_path, monkeypatch, capsys):
    from flexred.errors import FlexredValueError

    def failing(outdir):
        raise FlexredValueError("shift: no fit")

    def load(name):
        return types.SimpleNamespace(reproduce=failing, format_text=str) if name == "example2" else _stub_module(name)

    monkeypatch.setattr(cli_reproduce, "known_examples", lambda: ("example1", "example2"))
    monkeypatch.setattr(cli_reproduce, "is_available", lambda name: True)
    monkeypatch.setattr(cli_reproduce, "load_example", load)
    assert main(["reproduce", "--json", str(tmp_path / "r.json")]) == 1
    assert "example2: shift: no fit" in capsys.readouterr().err
    assert list(json.loads((tmp_path / "r.json").read_text())) == ["example1"]


def test_outdir_and_json_paths_are_checked(tmp_path, capsys):
    a_file = tmp_path / "file"
    a_file.write_text("x")
    assert main(["reproduce", "example1", "--outdir", str(a_file)]) == 2
    assert "--outdir" in (err := capsys.readouterr().err) and "is an existing file" in err
    assert main(["reproduce", "example1", "--json", str(tmp_path)]) == 2
    assert "--json" in (err := capsys.readouterr().err) and "is a directory" in err


def test_figure3_error_numbers_are_pinned_and_recomputed_independently(example1_run):
    """Figure 3's errors max|y - y_r| / max|y| (full model in the denominator) on [0, 1], [0, 50], [0, 200].

    Pinned at the digits the command prints (5.0 %, 2.5 %, 118 %) and recomputed here with
    python-control's simulation of the tenth-order realization and of the reduced H_r from the JSON
    (independent of the command's responses); swapping full and reduced changes them.
    """
    import control
    import numpy as np

    from flexred.models.one_link import report_tenth_order_model

    status, _, json_path = example1_run
    assert status == 0
    numbers = json.loads(json_path.read_text())["example1"]
    errors = numbers["figure_errors"]
    assert [round(100 * errors[h]["relative_error"], 1) for h in ("1", "50")] == [5.0, 2.5]
    assert round(100 * errors["200"]["relative_error"]) == 118
    full = report_tenth_order_model("printed").to_statespace()
    reduced = control.tf(numbers["reduced"]["num"], numbers["reduced"]["den"])
    for horizon in ("1", "50", "200"):
        t = np.linspace(0.0, float(horizon), 1201)
        y = np.squeeze(control.step_response(full, T=t).outputs)
        y_r = np.squeeze(control.step_response(reduced, T=t).outputs)
        relative = np.abs(y - y_r).max() / np.abs(y).max()
        assert errors[horizon]["relative_error"] == pytest.approx(relative, rel=1e-5), horizon
        assert errors[horizon]["max_abs_full"] == pytest.approx(np.abs(y).max(), rel=1e-6), horizon
