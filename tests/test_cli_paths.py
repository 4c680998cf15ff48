"""Output paths of `flexred reproduce` and `flexred compare`, progress, pipes and exit status (issue 8, items 3, 7).

Bad paths are refused before any work with one line naming the option and the path (status 2);
`compare` writes its CSV before its figure and survives `| head`; `reproduce` exits non-zero when
the computed numbers no longer reproduce the report's printed ones, still printing the comparison.
"""

from __future__ import annotations

import os
import subprocess
import sys
import types
from pathlib import Path

import pytest

import flexred.reduction.cli.reproduce as cli_reproduce
from flexred.reduction.cli import main

FAST_COMPARE = [
    "compare",
    "--examples",
    "example1",
    "--orders",
    "2",
    "--methods",
    "shifted_bt,rigid_modal",
    "--no-bound",
]


def _bad_paths(tmp_path: Path) -> dict[str, Path]:
    a_file = tmp_path / "a-file"
    a_file.write_text("x")
    paths = {"proc": Path("/proc/flexred-test/x"), "parent-is-file": a_file / "sub" / "x"}
    if os.name == "posix" and os.getuid() != 0:  # root writes into read-only directories
        read_only = tmp_path / "read-only"
        read_only.mkdir()
        read_only.chmod(0o555)
        paths["read-only"] = read_only / "x"
    return paths


def _no_work(monkeypatch):
    """Make any computation fail loudly: the checks must come first."""

    def forbidden(*args, **kwargs):
        raise AssertionError("work started before the output paths were checked")

    monkeypatch.setattr(cli_reproduce, "load_example", forbidden)
    from flexred.reduction.studies import compare

    monkeypatch.setattr(compare, "run_comparison", forbidden)


@pytest.mark.parametrize("kind", ["proc", "parent-is-file", "read-only"])
@pytest.mark.parametrize(
    ("argv", "option", "suffix"),
    [
        (["reproduce", "example1", "--outdir"], "--outdir", ""),
        (["reproduce", "example1", "--json"], "--json", ".json"),
        (FAST_COMPARE + ["--csv"], "--csv", ".csv"),
        (FAST_COMPARE + ["--png"], "--png", ".png"),
    ],
)
def test_bad_output_path_is_refused_before_any_work(tmp_path, monkeypatch, capsys, kind, argv, option, suffix):
    paths = _bad_paths(tmp_path)
    if kind not in paths:
        pytest.skip("running as root: a read-only directory is writable")
    _no_work(monkeypatch)
    path = str(paths[kind]) + suffix
    assert main([*argv, path]) == 2
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1 and option in err and path in err, err
    assert "Traceback" not in err


def test_bad_path_in_a_real_process_gives_one_line_and_status_2(tmp_path):
    process = subprocess.run(
        [sys.executable, "-m", "flexred.reduction.cli", "reproduce", "example1", "--json", "/proc/flexred/x.json"],
        capture_output=True,
        text=True,
        timeout=120,
    )
    assert process.returncode == 2
    assert process.stderr.strip().splitlines() == [process.stderr.strip()] and "--json" in process.stderr
    assert "Traceback" not in process.stderr


def test_compare_writes_csv_before_the_figure_and_survives_a_closed_pipe(tmp_path):
    csv_path, png = tmp_path / "r.csv", tmp_path / "r.png"
    command = [sys.executable, "-m", "flexred.reduction.cli", *FAST_COMPARE, "--csv", str(csv_path), "--png", str(png)]
    process = subprocess.Popen(command, stdout=subprocess.PIPE, stderr=subprocess.PIPE, cwd=tmp_path)
    first = process.stdout.readline()  # like `| head -1`: read one line, then close the pipe
    process.stdout.close()
    err = process.stderr.read().decode()
    status = process.wait(timeout=300)
    assert first.startswith(b"==")
    assert "Traceback" not in err and "BrokenPipeError" not in err, err
    assert status == 0
    assert csv_path.read_text().startswith("example,method,order")
    assert png.read_bytes()[:4] == b"\x89PNG"
    assert csv_path.stat().st_mtime_ns <= png.stat().st_mtime_ns  # CSV first


def test_compare_shows_progress_on_stderr_unless_quiet(tmp_path, capsys):
    assert main([*FAST_COMPARE, "--png", str(tmp_path / "a.png")]) == 0
    out = capsys.readouterr()
    assert "compare" in out.err and "model" in out.err and "it/s" not in out.out
    assert main([*FAST_COMPARE, "--png", str(tmp_path / "b.png"), "--quiet"]) == 0
    assert capsys.readouterr().err == ""


def _stub(name: str, ok: bool):
    return types.SimpleNamespace(
        reproduce=lambda outdir: {"name": name},
        format_text=lambda result: f"comparison table of {name}",
        reproduced=lambda result: (ok, "5/19 printed coefficients" if not ok else "19/19 printed coefficients"),
    )


@pytest.mark.parametrize("ok", [True, False])
def test_reproduce_exits_non_zero_when_the_print_is_not_reproduced(tmp_path, monkeypatch, capsys, ok):
    monkeypatch.setattr(cli_reproduce, "known_examples", lambda: ("example1", "example2"))
    monkeypatch.setattr(cli_reproduce, "is_available", lambda name: True)
    monkeypatch.setattr(cli_reproduce, "load_example", lambda name: _stub(name, ok or name == "example1"))
    status = main(["reproduce", "--outdir", str(tmp_path)])
    out = capsys.readouterr()
    assert "comparison table of example1" in out.out and "comparison table of example2" in out.out  # still printed
    if ok:
        assert status == 0 and out.err == ""
    else:
        assert status == 1
        assert "example2 does NOT reproduce" not in out.err and "example2 (5/19 printed coefficients)" in out.err
        assert "example2: does NOT reproduce the report's printed numbers" in out.out


def test_example_verdicts_follow_the_numbers():
    from flexred.reduction.studies import example1, example2

    good1 = {"reduced": {"matches": [True] * 4}}
    assert example1.reproduced(good1)[0]
    assert not example1.reproduced({"reduced": {"matches": [True, True, False, True]}})[0]
    summary = {"printed_coefficients": 19, "matched": 19, "structural_zeros": 61, "structural_zeros_ok": 61}
    good2 = {
        "full": {"summary": dict(summary)},
        "reduced": {
            "summary": dict(summary, printed_coefficients=53, matched=53, structural_zeros=18, structural_zeros_ok=18)
        },
    }
    assert example2.reproduced(good2) == (
        True,
        "NUM/DEN 19/19 printed coefficients, 61/61 unprinted powers vanish; "
        "NR/DENR 53/53 printed coefficients, 18/18 unprinted powers vanish",
    )
    edited = {"full": {"summary": dict(summary, matched=5)}, "reduced": good2["reduced"]}
    ok, text = example2.reproduced(edited)
    assert not ok and "5/19" in text
