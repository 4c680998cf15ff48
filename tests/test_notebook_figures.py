"""Every notebook shows its figures when executed headless (``MPLBACKEND=Agg``, as the suite runs them).

Under Agg, ``plt.show()`` draws nothing into the notebook, so a figure must be the value of the
cell's last line (a :class:`matplotlib.figure.Figure`, which IPython renders as PNG). The fast test
reads every notebook's cells; the slow one executes the two that kept no figure before
(closed_loop, own_arm; ``sweep.ipynb`` is executed by tests/test_sweep_figure.py) and checks
that each plotting cell has a PNG output. Those notebooks are executed here instead of by nbmake
(notebooks/conftest.py), once per suite.
"""

from __future__ import annotations

import os
from pathlib import Path

import pytest

NOTEBOOK_DIR = Path(__file__).resolve().parent.parent / "notebooks"
NOTEBOOKS = sorted(NOTEBOOK_DIR.glob("*.ipynb"))
#: what makes a cell a plotting cell
PLOTTING = ("Figure(", "subplots(", ".plot(", ".plot.", "summary_figure(", "spy(")


def code_cells(path: Path):
    import nbformat

    return [c for c in nbformat.read(path, as_version=4).cells if c.cell_type == "code"]


def plotting_cells(cells):
    return [c for c in cells if any(token in c.source for token in PLOTTING)]


def last_line(cell) -> str:
    lines = [line for line in cell.source.rstrip().splitlines() if line.strip() and not line.lstrip().startswith("#")]
    return lines[-1] if lines else ""


#: notebooks executed by the tests of their figures (here and tests/test_sweep_figure.py) instead of nbmake
EXECUTED_BY_FIGURE_TESTS = {"closed_loop.ipynb", "own_arm.ipynb", "sweep.ipynb"}


def test_every_notebook_is_executed_exactly_once_by_the_suite():
    import runpy

    ignored = set(runpy.run_path(str(NOTEBOOK_DIR / "conftest.py"))["collect_ignore"])
    assert ignored == EXECUTED_BY_FIGURE_TESTS  # not executed by nbmake, but here
    assert ignored <= {p.name for p in NOTEBOOKS}  # every other notebook: by nbmake


def test_there_are_notebooks_with_figures():
    with_figures = [p.name for p in NOTEBOOKS if plotting_cells(code_cells(p))]
    assert {"closed_loop.ipynb", "own_arm.ipynb", "sweep.ipynb", "lpv.ipynb", "derivation.ipynb"} <= set(with_figures)


@pytest.mark.parametrize("path", NOTEBOOKS, ids=lambda p: p.name)
def test_every_plotting_cell_ends_with_its_figure(path):
    cells = code_cells(path)
    for cell in cells:
        assert "plt.show()" not in cell.source, f"{path.name}: plt.show() shows nothing under MPLBACKEND=Agg"
    for cell in plotting_cells(cells):
        last = last_line(cell)
        assert last == "fig" or last.startswith("summary_figure("), (
            f"{path.name}: a plotting cell must end with its Figure (got {last!r}):\n{cell.source[:200]}"
        )


def _execute(path: Path, workdir: Path):
    import nbclient
    import nbformat

    nb = nbformat.read(path, as_version=4)
    saved = os.environ.get("MPLBACKEND")
    os.environ["MPLBACKEND"] = "Agg"
    try:
        nbclient.NotebookClient(
            nb, kernel_name="python3", timeout=600, resources={"metadata": {"path": str(workdir)}}
        ).execute()
    finally:
        if saved is None:
            os.environ.pop("MPLBACKEND")
        else:
            os.environ["MPLBACKEND"] = saved
    return [c for c in nb.cells if c.cell_type == "code"]


@pytest.mark.slow
def test_closed_loop_and_own_arm_keep_their_figures_headless(tmp_path):
    for name in ("own_arm.ipynb", "closed_loop.ipynb"):
        cells = _execute(NOTEBOOK_DIR / name, tmp_path)
        plotting = plotting_cells(cells)
        assert plotting, name
        for cell in plotting:
            assert any("image/png" in out.get("data", {}) for out in cell.outputs), f"{name}: {cell.source[:80]}"
