"""The fixed cost of ``flexred sweep``: a plain sweep imports nothing it does not use (issue 16, item 3).

python-control and scipy.signal cost ~0.7 s of imports on an idle machine; a plain sweep on the
batched kernel uses neither. Before, the configurations with modes without input-output effect
(θ2 = 90°, θ3 = 0° of the coupled model) were handed to the per-configuration method, which imports
python-control. The check runs the command in a fresh interpreter (the test process has imported
everything already) on a two-configuration grid that contains such a configuration.
"""

from __future__ import annotations

import ast
import json
import subprocess
import sys
from pathlib import Path

#: modules a plain sweep must not import (what they cost at import, idle: control + scipy.signal 0.7 s,
#: sympy 0.3 s)
NOT_IMPORTED = ("control", "scipy.signal", "sympy")

_CHILD = """
import json, sys
from flexred.reduction.cli import main
status = main(sys.argv[1:])
print(json.dumps({"status": status, "loaded": [name for name in %r if name in sys.modules]}))
"""


def test_plain_sweep_imports_neither_python_control_nor_scipy_signal(tmp_path):
    out = tmp_path / "s.nc"
    args = ["sweep", "--model", "coupled", "--theta2", "45:90:2", "--theta3", "0:0:1", "--out", str(out), "--quiet"]
    done = subprocess.run([sys.executable, "-c", _CHILD % (NOT_IMPORTED,), *args], capture_output=True, text=True,
                          timeout=300, cwd=tmp_path)  # fmt: skip
    assert done.returncode == 0, done.stderr
    report = json.loads(done.stdout.strip().splitlines()[-1])
    assert report == {"status": 0, "loaded": []}
    assert out.exists() and out.with_suffix(".png").exists()  # the figure was drawn (matplotlib without pyplot)


def _imported_modules(path: Path) -> set[str]:
    names = set()
    for node in ast.walk(ast.parse(path.read_text())):
        if isinstance(node, ast.ImportFrom) and node.module:
            names.add(node.module)
            names.update(f"{node.module}.{alias.name}" for alias in node.names)
        elif isinstance(node, ast.Import):
            names.update(alias.name for alias in node.names)
    return names


def test_the_general_path_does_not_import_the_chunk_module():
    """sweep_chunk -> sweep_general only (the shared arrays live in sweep_arrays): no import cycle."""
    import flexred.reduction.sweep.general as general

    imported = _imported_modules(Path(general.__file__))
    assert not any(name.startswith("flexred.reduction.sweep.chunk") for name in imported), imported
    assert "flexred.reduction.sweep.arrays" in imported
