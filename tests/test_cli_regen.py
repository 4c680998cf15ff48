"""Tests of ``flexred regen`` in temporary cache directories."""

from __future__ import annotations

import dataclasses
import json

import pytest

from flexred import codegen
from flexred.codegen import cache
from flexred.codegen.toy import toy_model
from flexred.reduction.cli import main


@pytest.fixture
def toy_only(monkeypatch):
    """Make the command see the toy model (fast) instead of the manipulator models."""
    model = {"current": toy_model()}
    monkeypatch.setattr(codegen, "MODEL_NAMES", ("toy",))
    monkeypatch.setattr(codegen, "source_hash", lambda name, *args, **kwargs: model["current"].source_hash)
    monkeypatch.setattr(codegen, "symbolic_model", lambda name: model["current"])
    return model


def _rows(output: str) -> dict[str, list[str]]:
    lines = output.strip().splitlines()
    header = next(i for i, line in enumerate(lines) if line.startswith("model"))
    rows = {}
    for line in lines[header + 1 :]:
        if line.startswith("total"):
            break
        cells = line.split()
        rows[cells[0]] = cells
    return rows


def test_cold_warm_check_and_changed(toy_only, tmp_path, capsys):
    root = tmp_path / "c"
    assert main(["regen", "--check", "--cache-dir", str(root)]) == 1
    out = capsys.readouterr()
    assert _rows(out.out)["toy"][1] == "new" and "stale cache entries: toy" in out.err

    assert main(["regen", "--cache-dir", str(root)]) == 0
    row = _rows(capsys.readouterr().out)["toy"]
    assert row[1] == "new" and row[2] == "->" and row[3] == toy_only["current"].source_hash[:12]
    assert cache.entry_status("toy", toy_only["current"].source_hash, root) == "unchanged"

    assert main(["regen", "--cache-dir", str(root)]) == 0
    row = _rows(capsys.readouterr().out)["toy"]
    assert row[1] == "unchanged" and row[4] == "-"  # nothing derived

    assert main(["regen", "--check", "--cache-dir", str(root)]) == 0
    assert _rows(capsys.readouterr().out)["toy"][1] == "unchanged"

    old = toy_only["current"].source_hash
    toy_only["current"] = dataclasses.replace(toy_only["current"], source_hash="f" * 64)
    assert main(["regen", "--check", "--cache-dir", str(root)]) == 1
    assert _rows(capsys.readouterr().out)["toy"][1] == "changed"
    assert main(["regen", "--cache-dir", str(root)]) == 0
    row = _rows(capsys.readouterr().out)["toy"]
    assert row[1:5] == ["changed", old[:12], "->", "f" * 12]

    # back to the first energies: their entry is still there, so nothing is derived or built
    toy_only["current"] = dataclasses.replace(toy_only["current"], source_hash=old)
    assert main(["regen", "--check", "--cache-dir", str(root)]) == 0
    assert _rows(capsys.readouterr().out)["toy"][1:5] == ["unchanged", "f" * 12, "->", old[:12]]
    assert cache.read_latest("toy", root).source_hash == "f" * 64  # --check writes nothing
    assert main(["regen", "--cache-dir", str(root)]) == 0
    row = _rows(capsys.readouterr().out)["toy"]
    assert row[1:5] == ["unchanged", "f" * 12, "->", old[:12]] and row[6] == "-"  # nothing derived
    assert cache.read_latest("toy", root).source_hash == old
    assert main(["regen", "--cache-dir", str(root)]) == 0
    assert _rows(capsys.readouterr().out)["toy"][1:3] == ["unchanged", old[:12]]


def test_prune_removes_the_other_entries(toy_only, tmp_path, capsys):
    root = tmp_path / "c"
    first = toy_only["current"]
    assert main(["regen", "--no-compile", "--cache-dir", str(root)]) == 0
    toy_only["current"] = dataclasses.replace(first, source_hash="e" * 64)
    assert main(["regen", "--no-compile", "--cache-dir", str(root)]) == 0
    assert len(cache.entry_keys("toy", root)) == 2
    toy_only["current"] = first
    capsys.readouterr()
    assert main(["regen", "--no-compile", "--prune", "--cache-dir", str(root)]) == 0
    out = capsys.readouterr().out
    assert _rows(out)["toy"][1] == "unchanged" and "pruned toy: 1 other entry" in out
    assert cache.entry_keys("toy", root) == (cache.cache_key(first.source_hash),)
    assert main(["regen", "--check", "--no-compile", "--cache-dir", str(root)]) == 0
    assert main(["regen", "--check", "--prune", "--cache-dir", str(root)]) == 2
    assert "--prune cannot be combined with --check" in capsys.readouterr().err


def test_corrupt_entry_is_reported_and_repaired(toy_only, tmp_path, capsys):
    root = tmp_path / "c"
    assert main(["regen", "--cache-dir", str(root)]) == 0
    entry_dir = root / "toy" / cache.cache_key(toy_only["current"].source_hash)
    manifest = json.loads((entry_dir / "manifest.json").read_text())
    (entry_dir / manifest["artefacts"]["library"]["file"]).write_bytes(b"broken")
    capsys.readouterr()
    assert main(["regen", "--check", "--cache-dir", str(root)]) == 1
    assert _rows(capsys.readouterr().out)["toy"][1] == "incomplete"
    assert main(["regen", "--cache-dir", str(root)]) == 0
    assert _rows(capsys.readouterr().out)["toy"][1] == "repaired"
    assert main(["regen", "--check", "--cache-dir", str(root)]) == 0


def test_no_compile_and_force(toy_only, tmp_path, capsys):
    root = tmp_path / "c"
    assert main(["regen", "--no-compile", "--cache-dir", str(root)]) == 0
    row = _rows(capsys.readouterr().out)["toy"]
    assert row[1] == "new" and row[-3] == "-"  # the compile column (before verify and total) is empty
    assert main(["regen", "--check", "--no-compile", "--cache-dir", str(root)]) == 0
    assert main(["regen", "--check", "--cache-dir", str(root)]) == 1  # compiled C is missing
    capsys.readouterr()
    assert main(["regen", "--force", "--no-compile", "--cache-dir", str(root)]) == 0
    assert _rows(capsys.readouterr().out)["toy"][1] == "rebuilt"


def test_cache_dir_from_environment(toy_only, tmp_path, monkeypatch, capsys):
    monkeypatch.setenv("FLEXRED_CACHE_DIR", str(tmp_path / "env"))
    assert main(["regen", "--no-compile"]) == 0
    assert f"cache {tmp_path / 'env'}" in capsys.readouterr().out
    key = cache.cache_key(toy_only["current"].source_hash)
    assert (tmp_path / "env" / "toy" / key / "manifest.json").is_file()
    assert cache.read_latest("toy", tmp_path / "env").key == key


def test_missing_compiler_is_a_warning_not_a_failure(toy_only, tmp_path, monkeypatch, capsys):
    from flexred.codegen import compiler

    monkeypatch.setattr(compiler, "find_c_compiler", lambda: None)
    assert main(["regen", "--cache-dir", str(tmp_path)]) == 0
    captured = capsys.readouterr()
    assert "warning: compiled C unavailable: no C compiler found on PATH" in captured.err
    assert _rows(captured.out)["toy"][1] == "new"
    assert "library" not in cache.read_entry("toy", toy_only["current"].source_hash, tmp_path).paths
    # without a compiler, compiled C is not required: the SX/numpy entry counts as current
    assert main(["regen", "--check", "--cache-dir", str(tmp_path)]) == 0


def test_unknown_model_is_an_error(toy_only, tmp_path, capsys):
    assert main(["regen", "--model", "full14", "--cache-dir", str(tmp_path)]) == 2
    assert "flexred regen: error: --model 'full14' is not a model; allowed: toy" in capsys.readouterr().err


def test_cache_dir_that_is_a_file_is_an_error(toy_only, tmp_path, capsys):
    path = tmp_path / "file"
    path.write_text("")
    assert main(["regen", "--cache-dir", str(path)]) == 2
    assert "is not a directory" in capsys.readouterr().err


def test_manipulator_models_end_to_end(tmp_path, capsys):
    """The four real models: regen from the energies, then --check, then load by name."""
    from flexred.models.manipulator import symbolic

    assert codegen.MODEL_NAMES == symbolic.MODEL_NAMES
    root = tmp_path / "c"
    assert main(["regen", "--cache-dir", str(root)]) == 0
    rows = _rows(capsys.readouterr().out)
    assert sorted(rows) == sorted(codegen.MODEL_NAMES)
    for name, row in rows.items():
        assert row[1] == "new" and row[3] == codegen.symbolic_model(name).source_hash[:12]
    assert main(["regen", "--check", "--cache-dir", str(root)]) == 0
    assert {row[1] for row in _rows(capsys.readouterr().out).values()} == {"unchanged"}
    for name in codegen.MODEL_NAMES:
        model = codegen.load(name, cache_dir=root)
        assert model.backend == "casadi-c" and model.coordinates == codegen.symbolic_model(name).coordinates
