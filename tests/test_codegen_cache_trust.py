"""The cache holds code (issue 8, item 10): refuse a cache that other users can write or that is not ours.

flexred executes what the cache holds (the compiled library through ``casadi.external``, the numpy
evaluator through ``exec``), and the checksums live beside the artefacts, so they detect damage,
not tampering. Like ssh with its keys, the cache directory, its model and entry directories and
every file loaded from them must belong to the current user and must not be writable by group or
others; the directories flexred creates get mode 0o700. Tested on real directories with chmod
(ownership with chown where the tests run as root).
"""

from __future__ import annotations

import os
import shutil
import stat
from pathlib import Path

import pytest

from flexred import codegen
from flexred.codegen import cache
from flexred.codegen.toy import toy_model
from flexred.errors import CacheError

pytestmark = pytest.mark.skipif(os.name != "posix", reason="POSIX permissions")


@pytest.fixture(scope="module")
def built(tmp_path_factory):
    root = tmp_path_factory.mktemp("trust-master") / "cache"
    cache.ensure_entry(toy_model(), root, compile=False)
    return root


@pytest.fixture
def root(built, tmp_path):
    target = tmp_path / "cache"
    shutil.copytree(built, target)
    return target


def _entry(root: Path) -> Path:
    return root / "toy" / cache.cache_key(toy_model().source_hash)


def _load(root: Path):
    return codegen.from_symbolic(toy_model(), "numpy", cache_dir=root, compile=False)


def _mode(path: Path) -> int:
    return stat.S_IMODE(path.stat().st_mode)


def test_directories_created_by_flexred_are_private(tmp_path):
    root = tmp_path / "new" / "cache"
    cache.ensure_entry(toy_model(), root, compile=False)
    for directory in (tmp_path / "new", root, root / "toy", _entry(root)):
        assert _mode(directory) == 0o700, (directory, oct(_mode(directory)))
    for path in _entry(root).iterdir():
        assert _mode(path) & 0o022 == 0, (path, oct(_mode(path)))
    assert _load(root).M_K_batch  # and such a cache loads


@pytest.mark.parametrize("where", ["root", "model", "entry"])
@pytest.mark.parametrize("bits", [0o020, 0o002])
def test_directory_writable_by_others_is_refused_with_the_fix(root, where, bits):
    directory = {"root": root, "model": root / "toy", "entry": _entry(root)}[where]
    os.chmod(directory, _mode(directory) | bits)
    with pytest.raises(CacheError) as info:
        _load(root)
    message = str(info.value)
    assert str(directory) in message and "writable by" in message
    assert f"chmod go-w {directory}" in message and "FLEXRED_CACHE_DIR" in message
    with pytest.raises(CacheError):  # nor rebuilt in place: rebuilding does not make the directory safe
        cache.ensure_entry(toy_model(), root, compile=False)
    os.chmod(directory, _mode(directory) & ~0o022)
    assert _load(root).M_K_batch  # the fix works


@pytest.mark.parametrize("name", ["manifest.json", "numpy"])
def test_entry_file_writable_by_others_is_refused(root, name):
    entry = _entry(root)
    path = entry / name if name == "manifest.json" else next(entry.glob("*_numpy.py"))
    os.chmod(path, 0o666)
    with pytest.raises(CacheError, match=f"chmod go-w {path}"):
        _load(root)


def test_ancestor_writable_by_others_is_refused_unless_sticky(tmp_path):
    parent = tmp_path / "shared"
    root = parent / "cache"
    cache.ensure_entry(toy_model(), root, compile=False)
    os.chmod(parent, 0o777)
    with pytest.raises(CacheError, match="writable by"):
        _load(root)
    os.chmod(parent, 0o1777)  # like /tmp: others cannot rename or delete what is ours
    assert _load(root).M_K_batch


@pytest.mark.skipif(not hasattr(os, "getuid") or os.getuid() != 0, reason="chown needs root")
def test_entry_owned_by_another_user_is_refused(root):
    entry = _entry(root)
    os.chown(entry, 12345, -1)
    with pytest.raises(CacheError, match="owned by uid 12345"):
        _load(root)


def test_default_load_refuses_an_unsafe_environment_cache(monkeypatch, root):
    monkeypatch.setenv("FLEXRED_CACHE_DIR", str(root))
    os.chmod(root, 0o777)
    with pytest.raises(CacheError, match="FLEXRED_CACHE_DIR"):
        codegen.from_symbolic(toy_model(), "numpy", compile=False)
