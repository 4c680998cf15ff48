"""pytest configuration of the notebooks folder (nbmake executes every notebook here).

The notebooks in ``collect_ignore`` are executed by a test that also checks their figures
(tests/test_notebook_figures.py, tests/test_sweep_figure.py): nbmake would execute them a second
time. tests/test_notebook_figures.py checks that every notebook is executed exactly once.
"""

collect_ignore = ["closed_loop.ipynb", "own_arm.ipynb", "sweep.ipynb"]
