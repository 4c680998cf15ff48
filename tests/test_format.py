"""The code is formatted: ``ruff format --check`` (configured in pyproject.toml: 120 columns, notebooks
left to jupytext) passes on the repository. Run ``ruff format .`` to fix a failure."""

from __future__ import annotations

import subprocess
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]


def _ruff(*args: str, cwd: Path = ROOT) -> subprocess.CompletedProcess:
    from ruff.__main__ import find_ruff_bin  # the test extra pins ruff

    return subprocess.run([find_ruff_bin(), *args], cwd=cwd, capture_output=True, text=True, timeout=120)


def test_the_repository_is_formatted():
    result = _ruff("format", "--check", ".")
    assert result.returncode == 0, f"run `ruff format .`:\n{result.stdout}{result.stderr}"


def test_the_check_sees_an_unformatted_file(tmp_path):
    (tmp_path / "pyproject.toml").write_text((ROOT / "pyproject.toml").read_text(encoding="utf-8"), encoding="utf-8")
    (tmp_path / "probe.py").write_text("x = {  'a':1 }\n", encoding="utf-8")
    result = _ruff("format", "--check", ".", cwd=tmp_path)
    assert result.returncode == 1, result.stdout + result.stderr
    assert "probe.py" in result.stdout
