"""The real path energies -> source hash -> cache -> `flexred regen --check` (issue 8, item 9).

A deliberate break (leaving U out of the source hash) once served stale generated code and let
`regen --check` return 0 with the whole suite passing. These tests go through the real functions:
an edit of U (or T, or the generalized forces) changes every model's hash, an edit of
`energies.py` changes the fingerprint that guards the hash memo, and with edited energies
`regen --check` on a cache that is current for the default energies fails and the old entry is
not what a load would use.
"""

from __future__ import annotations

import dataclasses
import shutil
from pathlib import Path

import pytest

from flexred import codegen
from flexred.codegen import cache
from flexred.models.manipulator import energies as energies_module
from flexred.models.manipulator import symbolic
from flexred.reduction.cli import main


def _edited(part: str):
    base = energies_module.default_energies()
    q = dict(zip((str(s) for s in base.coordinates), base.coordinates))
    p = dict(zip((str(s) for s in base.parameters), base.parameters))
    if part == "U":
        return dataclasses.replace(base, U=base.U + p["Kb3"] * q["v_y3"] ** 2 / 7)
    if part == "T":
        v = dict(zip((str(s) for s in base.coordinates), base.velocities))
        return dataclasses.replace(base, T=base.T + p["m3"] * v["v_y3"] ** 2 / 11)
    forces = list(base.generalized_forces)
    forces[0] = 2 * forces[0]
    return dataclasses.replace(base, generalized_forces=tuple(forces))


@pytest.mark.parametrize("part", ["U", "T", "f"])
def test_an_energy_edit_changes_every_source_hash(part):
    base, edited = energies_module.default_energies(), _edited(part)
    for name in symbolic.MODEL_NAMES:
        assert symbolic.source_hash(edited, name) != symbolic.source_hash(base, name), (part, name)


def test_an_edit_of_energies_py_changes_the_fingerprint_of_the_hash_memo(tmp_path, monkeypatch):
    import flexred.models.manipulator as package

    copy = tmp_path / "manipulator"
    shutil.copytree(Path(package.__file__).parent, copy, ignore=shutil.ignore_patterns("__pycache__"))
    monkeypatch.setattr(package, "__file__", str(copy / "__init__.py"))
    before = cache.source_fingerprint()
    assert cache.source_fingerprint() == before
    source = copy / "energies.py"
    source.write_text(source.read_text().replace("def default_energies", "# U edited\ndef default_energies", 1))
    assert cache.source_fingerprint() != before


@pytest.fixture
def current_radial_cache(tmp_path):
    """A cache directory whose radial entry is current for the default energies (copied from the session cache)."""
    codegen.load("radial", backend="casadi", compile=False)  # builds the entry in the session cache if needed
    root = tmp_path / "cache"
    root.mkdir(mode=0o700)
    shutil.copytree(cache.resolve_cache_dir() / "radial", root / "radial")
    return root


def test_edited_U_fails_regen_check_and_the_old_entry_is_not_used(current_radial_cache, monkeypatch, capsys):
    root = str(current_radial_cache)
    check = ["regen", "--check", "--no-compile", "--model", "radial", "--cache-dir", root]
    assert main(check) == 0, capsys.readouterr()  # control: current for the default energies
    old_hash = codegen.source_hash("radial", root, write=False)
    assert cache.read_entry("radial", old_hash, root) is not None
    capsys.readouterr()

    edited = _edited("U")
    fingerprint = cache.source_fingerprint()
    monkeypatch.setattr(energies_module, "default_energies", lambda: edited)
    # what editing energies.py does to the memo's key (previous test)
    monkeypatch.setattr(cache, "source_fingerprint", lambda: "edited-" + fingerprint)

    new_hash = codegen.source_hash("radial", root, write=False)
    assert new_hash == symbolic.source_hash(edited, "radial") != old_hash
    assert main(check) == 1
    captured = capsys.readouterr()
    row = next(line.split() for line in captured.out.splitlines() if line.startswith("radial"))
    assert row[1] == "changed" and "stale cache entries: radial" in captured.err
    assert cache.read_entry("radial", new_hash, root) is None  # nothing stale is served for the edit
