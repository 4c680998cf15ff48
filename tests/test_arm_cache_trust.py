"""User-arm cache entries get the built-in entries' trust checks (issue 14, item 3.1).

``codegen.load_arm`` (``--model FILE.py:NAME``) executes what its cache entry holds (the numpy
evaluator through ``exec``, the compiled library through ``casadi.external``), and the checksums
live beside the artefacts. An entry directory 0777 owned by ``nobody`` with foreign code and its
hash updated in the manifest was loaded and the code ran; arm entry directories were created
0755. Now the same checks as tests/test_codegen_cache_trust.py (ownership with chown: the tests
run as root).
"""

from __future__ import annotations

import hashlib
import json
import os
import pwd
import shutil
import stat
from pathlib import Path

import numpy as np
import pytest
import sympy as sp

from flexred.codegen.arm import load_arm
from flexred.models.arm import ArmModel
from flexred.errors import CacheError

pytestmark = pytest.mark.skipif(os.name != "posix", reason="POSIX permissions")


def _arm() -> ArmModel:
    q = sp.Symbol("q", real=True)
    return ArmModel.from_matrices(
        sp.Matrix([[2 + sp.cos(q), 0], [0, 1]]),
        np.diag([0.0, 4.0]),
        [[1.0], [0.0]],
        [[1.0, 1.0]],
        angles=[q],
        name="trust_arm",
    )


def _mode(path: Path) -> int:
    return stat.S_IMODE(path.stat().st_mode)


@pytest.fixture(scope="module")
def built(tmp_path_factory):
    root = tmp_path_factory.mktemp("arm-trust-master") / "cache"
    load_arm(_arm(), "numpy", cache_dir=root, compile=False)
    return root


@pytest.fixture
def root(built, tmp_path):
    target = tmp_path / "cache"
    shutil.copytree(built, target)
    return target


def _entry(root: Path) -> Path:
    (entry,) = (root / "arm-trust_arm").iterdir()
    return entry


def _load(root: Path):
    return load_arm(_arm(), "numpy", cache_dir=root, compile=False)


def test_arm_directories_created_by_flexred_are_private(tmp_path):
    root = tmp_path / "cache"
    generated = load_arm(_arm(), "numpy", cache_dir=root, compile=False)
    entry = Path(generated.directory)
    for directory in (root, entry.parent, entry):
        assert _mode(directory) == 0o700, (directory, oct(_mode(directory)))
    for path in entry.iterdir():
        assert _mode(path) & 0o022 == 0, (path, oct(_mode(path)))


@pytest.mark.parametrize("where", ["arm", "entry"])
@pytest.mark.parametrize("bits", [0o020, 0o002])
def test_arm_directory_writable_by_others_is_refused_with_the_fix(root, where, bits):
    directory = {"arm": root / "arm-trust_arm", "entry": _entry(root)}[where]
    os.chmod(directory, _mode(directory) | bits)
    with pytest.raises(CacheError) as info:
        _load(root)
    assert str(directory) in str(info.value) and "writable by" in str(info.value)
    assert f"chmod go-w {directory}" in str(info.value)
    os.chmod(directory, _mode(directory) & ~0o022)
    assert _load(root).M_K_batch(np.zeros((1, 1)))[0].shape == (1, 2, 2)  # the fix works


@pytest.mark.parametrize("name", ["manifest.json", "_numpy.py"])
def test_arm_entry_file_writable_by_others_is_refused(root, name):
    (path,) = [p for p in _entry(root).iterdir() if p.name.endswith(name)]
    os.chmod(path, _mode(path) | 0o002)
    with pytest.raises(CacheError, match="writable by others"):
        _load(root)


@pytest.mark.skipif(os.geteuid() != 0, reason="chown to another user needs root")
def test_a_foreign_entry_with_its_hash_updated_is_refused_and_its_code_never_runs(root, tmp_path):
    """The report's attack: the entry directory 0777 and owned by nobody, a foreign evaluator whose
    hash is updated in the manifest (so the checksum passes)."""
    entry = _entry(root)
    marker = tmp_path / "foreign-code-ran"
    (evaluator,) = [p for p in entry.iterdir() if p.name.endswith("_numpy.py")]
    evaluator.write_text(evaluator.read_text() + f"\nopen({str(marker)!r}, 'w').close()\n")
    manifest_path = entry / "manifest.json"
    manifest = json.loads(manifest_path.read_text())
    manifest["artefacts"]["numpy"]["sha256"] = hashlib.sha256(evaluator.read_bytes()).hexdigest()
    manifest_path.write_text(json.dumps(manifest))
    nobody = pwd.getpwnam("nobody").pw_uid
    for path in (entry, *entry.iterdir()):
        os.chown(path, nobody, -1)
    os.chmod(entry, 0o777)
    with pytest.raises(CacheError, match=f"owned by uid {nobody}"):
        _load(root)
    assert not marker.exists()  # the foreign code did not run
    os.chmod(entry, 0o700)  # owned by nobody but private: still not ours
    with pytest.raises(CacheError, match=f"owned by uid {nobody}"):
        _load(root)
    assert not marker.exists()
