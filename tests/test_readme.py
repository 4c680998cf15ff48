"""README.md and .ci/run must agree on the test command, and the CLI must answer --help."""

from __future__ import annotations

import os
import re
import subprocess
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]


def _bash_blocks(text: str) -> list[str]:
    return [b.strip() for b in re.findall(r"```bash\n(.*?)```", text, flags=re.S)]


def test_readme_has_exactly_two_setup_commands():
    blocks = _bash_blocks((ROOT / "README.md").read_text())
    assert len(blocks) == 2, blocks
    assert all("\n" not in b for b in blocks), "each set-up-and-run command is one line"


def test_ci_runs_readme_test_command_verbatim():
    test_command = _bash_blocks((ROOT / "README.md").read_text())[1]
    ci_lines = [ln.strip() for ln in (ROOT / ".ci" / "run").read_text().splitlines()]
    assert test_command in ci_lines


def test_cli_help_lists_every_subcommand():
    from flexred.reduction.cli import SUBCOMMANDS

    out = subprocess.run(
        [sys.executable, "-m", "flexred.reduction.cli", "--help"], capture_output=True, text=True, check=True
    ).stdout
    for name in SUBCOMMANDS:
        assert name in out


def test_readme_python_examples_print_what_the_readme_says(tmp_path):
    """The README's Python blocks run in order (one namespace) and print its ```text blocks.

    The own-arm block is a sketch with placeholders (T, U, q, ...) and is run by its notebook
    (notebooks/own_arm.ipynb) instead.
    """
    text = (ROOT / "README.md").read_text(encoding="utf-8")
    blocks = [b for b in re.findall(r"```python\n(.*?)```", text, flags=re.S) if "from_energies" not in b]
    expected = "".join(re.findall(r"```text\n(.*?)```", text, flags=re.S))
    script = tmp_path / "readme_examples.py"
    script.write_text("\n".join(blocks), encoding="utf-8")
    env = {**os.environ, "MPLBACKEND": "Agg"}
    result = subprocess.run(
        [sys.executable, str(script)], cwd=tmp_path, capture_output=True, text=True, timeout=600, env=env
    )
    assert result.returncode == 0, result.stderr[-3000:]
    assert result.stdout == expected
