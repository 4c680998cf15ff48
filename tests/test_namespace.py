"""One import namespace: the stage folders install as flexred.models, flexred.codegen, flexred.reduction.

Generic top-level names (``models``, ``codegen``, ``reduction``) collide with other PyPI
distributions, so none of them may be importable after installation. These tests run Python in
a temporary working directory, so the repository root (where the folders lie) is not on sys.path.
"""

from __future__ import annotations

import subprocess
import sys
import tomllib
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
STAGES = ("models", "codegen", "reduction")


def _python(code: str, cwd: Path) -> subprocess.CompletedProcess:
    return subprocess.run([sys.executable, "-c", code], cwd=cwd, capture_output=True, text=True, timeout=120)


@pytest.mark.parametrize("name", STAGES)
def test_no_generic_top_level_package_is_importable(name, tmp_path):
    result = _python(
        f"import importlib.util, sys; sys.exit(0 if importlib.util.find_spec({name!r}) is None else 3)", tmp_path
    )
    assert result.returncode == 0, f"'{name}' is importable at top level: {result.stdout}{result.stderr}"


@pytest.mark.parametrize("name", STAGES)
def test_each_stage_imports_under_the_flexred_namespace(name, tmp_path):
    result = _python(f"import flexred.{name} as m; print(m.__file__)", tmp_path)
    assert result.returncode == 0, result.stderr
    assert Path(result.stdout.strip()).resolve() == (ROOT / name / "__init__.py").resolve()


def test_import_flexred_gives_the_main_api_and_version(tmp_path):
    code = (
        "import sys, flexred\n"
        "assert 'sympy' not in sys.modules and 'casadi' not in sys.modules, 'import flexred must stay light'\n"
        "from importlib.metadata import version\n"
        "assert flexred.__version__ == version('flexred'), flexred.__version__\n"
        "for name in flexred.__all__: getattr(flexred, name)\n"
        "assert flexred.shifted_balanced_truncation is __import__('flexred.reduction', fromlist=['x']).shifted_balanced_truncation\n"
        "print(len(flexred.__all__))\n"
    )
    result = _python(code, tmp_path)
    assert result.returncode == 0, result.stderr
    assert int(result.stdout) >= 15


def test_unknown_attribute_is_an_attribute_error():
    import flexred

    with pytest.raises(AttributeError, match="no attribute 'not_there'"):
        flexred.not_there  # noqa: B018


def test_every_package_folder_is_listed_in_pyproject():
    config = tomllib.loads((ROOT / "pyproject.toml").read_text(encoding="utf-8"))["tool"]["setuptools"]
    listed = set(config["packages"])
    on_disk = {"flexred"} | {
        "flexred." + ".".join(init.parent.relative_to(ROOT).parts)
        for stage in STAGES
        for init in (ROOT / stage).rglob("__init__.py")
        if "__pycache__" not in init.parts
    }
    assert on_disk - listed == set(), (
        f"package folders missing from [tool.setuptools] packages: {sorted(on_disk - listed)}"
    )
    assert listed - on_disk == set(), f"packages listed without a folder: {sorted(listed - on_disk)}"
    assert config["package-dir"] == {"flexred": "src/flexred", **{f"flexred.{s}": s for s in STAGES}}


def test_python_dash_m_flexred_is_the_command(tmp_path):
    result = subprocess.run(
        [sys.executable, "-m", "flexred", "--version"], cwd=tmp_path, capture_output=True, text=True, timeout=120
    )
    assert result.returncode == 0, result.stderr
    assert result.stdout.startswith("flexred ")
