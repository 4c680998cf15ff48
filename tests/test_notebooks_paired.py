"""Every notebook in ``notebooks/`` is a jupytext pair (``.ipynb`` + ``py:percent``) kept in sync.

The ``.py`` twin is what is reviewed and edited; the ``.ipynb`` is what ``pytest --nbmake``
executes. The pair is in sync when jupytext reads the same cells (type and source) from both,
i.e. what ``jupytext --sync`` would leave unchanged.
"""

from __future__ import annotations

import json
from pathlib import Path

import jupytext
import pytest

NOTEBOOK_DIR = Path(__file__).resolve().parent.parent / "notebooks"
NOTEBOOKS = sorted(NOTEBOOK_DIR.glob("*.ipynb"))
SCRIPTS = sorted(p for p in NOTEBOOK_DIR.glob("*.py") if p.name != "conftest.py")  # conftest.py: pytest's, no notebook
PAIRING = "ipynb,py:percent"


def cells(path: Path) -> list[tuple[str, str]]:
    """``(cell_type, source)`` of every cell as jupytext reads ``path`` (trailing blank lines ignored)."""
    notebook = jupytext.read(path)
    return [(cell.cell_type, cell.source.rstrip("\n")) for cell in notebook.cells]


def differences(ipynb: Path, script: Path) -> list[str]:
    """Human-readable differences between the cells of a notebook and of its script twin."""
    a, b = cells(ipynb), cells(script)
    out = [
        f"cell {i}: {x[0]} {x[1][:60]!r} (ipynb) != {y[0]} {y[1][:60]!r} (py)"
        for i, (x, y) in enumerate(zip(a, b))
        if x != y
    ]
    if len(a) != len(b):
        out.append(f"{len(a)} cells in {ipynb.name}, {len(b)} in {script.name}")
    return out


def test_the_notebooks_directory_has_notebooks():
    assert NOTEBOOKS, f"no notebooks found in {NOTEBOOK_DIR}"


@pytest.mark.parametrize("ipynb", NOTEBOOKS, ids=lambda p: p.name)
def test_notebook_is_in_sync_with_its_percent_script(ipynb):
    script = ipynb.with_suffix(".py")
    assert script.exists(), (
        f"{ipynb.name} has no py:percent twin {script.name} (run: jupytext --set-formats {PAIRING} {ipynb.name})"
    )
    assert (
        jupytext.read(script).metadata.get("jupytext", {}).get("text_representation", {}).get("format_name")
        == "percent"
    )
    diff = differences(ipynb, script)
    assert not diff, f"{ipynb.name} and {script.name} differ (run: jupytext --sync {script.name}):\n" + "\n".join(diff)


@pytest.mark.parametrize("ipynb", NOTEBOOKS, ids=lambda p: p.name)
def test_notebook_declares_the_pairing_and_the_python3_kernel(ipynb):
    metadata = json.loads(ipynb.read_text(encoding="utf-8"))["metadata"]
    assert metadata.get("jupytext", {}).get("formats") == PAIRING
    assert metadata.get("kernelspec", {}).get("name") == "python3"


@pytest.mark.parametrize("script", SCRIPTS, ids=lambda p: p.name)
def test_every_percent_script_has_its_notebook(script):
    assert script.with_suffix(".ipynb").exists(), (
        f"{script.name} has no .ipynb twin (run: jupytext --sync {script.name})"
    )


def test_an_edited_script_is_detected_as_out_of_sync(tmp_path):
    script = tmp_path / "pair.py"
    script.write_text("# %% [markdown]\n# Title\n\n# %%\nx = 1\n", encoding="utf-8")
    ipynb = tmp_path / "pair.ipynb"
    jupytext.write(jupytext.read(script), ipynb)
    assert differences(ipynb, script) == []
    script.write_text("# %% [markdown]\n# Title\n\n# %%\nx = 2\n", encoding="utf-8")
    assert len(differences(ipynb, script)) == 1
    script.write_text("# %% [markdown]\n# Title\n\n# %%\nx = 1\n\n# %%\ny = 2\n", encoding="utf-8")
    assert differences(ipynb, script) == ["2 cells in pair.ipynb, 3 in pair.py"]
