"""Tests of the generated-code cache (codegen.cache): keys, atomic writes, variants, stale and corrupt entries."""

from __future__ import annotations

import dataclasses
import hashlib
import json
import pickle
import os
from pathlib import Path

import numpy as np
import pytest

from flexred import codegen
from flexred.output import sha256_file
from flexred.codegen import cache, compiler, generate
from flexred.codegen.toy import TOY_PARAMETER_NAMES, toy_model
from flexred.errors import CacheError, FlexredValueError

P = np.linspace(1.0, 2.0, len(TOY_PARAMETER_NAMES))
ANGLES = np.random.default_rng(7).uniform(-np.pi, np.pi, size=(4, 3))


@pytest.fixture(scope="module")
def built(tmp_path_factory):
    """A complete entry of the toy model (compiled once for this module); copied per test."""
    root = tmp_path_factory.mktemp("cache-master")
    report = cache.ensure_entry(toy_model(), root, compile=True)
    assert report.status == "new" and set(report.rebuilt) == {"function", "numpy", "library"}
    return root


@pytest.fixture
def root(built, tmp_path):
    import shutil

    target = tmp_path / "cache"
    shutil.copytree(built, target)
    return target


def _reference(model_backend="casadi", cache_dir=None):
    return codegen.from_symbolic(toy_model(), model_backend, cache_dir=cache_dir).M_K_batch(ANGLES, P)


def _entry_dir(root: Path, model=None) -> Path:
    return root / "toy" / cache.cache_key((model or toy_model()).source_hash)


def _files(root: Path, model=None) -> dict[str, Path]:
    entry_dir = _entry_dir(root, model)
    manifest = json.loads((entry_dir / "manifest.json").read_text())
    return {kind: entry_dir / record["file"] for kind, record in manifest["artefacts"].items()}


def _stiff_toy():
    """A variant of the toy model with the same name: doubled stiffness, its own source hash."""
    model = toy_model()
    return dataclasses.replace(model, K=2 * model.K, source_hash=hashlib.sha256(b"stiff toy").hexdigest())


def _mtimes(root: Path) -> dict[str, int]:
    return {str(p.relative_to(root)): p.stat().st_mtime_ns for p in root.rglob("*") if p.is_file()}


def test_second_ensure_is_unchanged_and_rebuilds_nothing(root):
    files = dict(_files(root), manifest=_entry_dir(root) / "manifest.json")
    before = {kind: path.stat().st_mtime_ns for kind, path in files.items()}
    report = cache.ensure_entry(toy_model(), root, compile=True)
    assert report.status == "unchanged" and report.rebuilt == ()
    assert {kind: path.stat().st_mtime_ns for kind, path in files.items()} == before
    assert cache.entry_status("toy", toy_model().source_hash, root) == "unchanged"


def test_key_depends_on_source_hash_and_generator_version(monkeypatch):
    key = cache.cache_key("abc")
    assert cache.cache_key("abd") != key
    monkeypatch.setattr(cache, "GENERATOR_VERSION", "999")
    assert cache.cache_key("abc") != key


def test_no_temporary_files_are_left_behind(root):
    assert not [p.name for p in (root / "toy").rglob("*") if p.name.startswith(".")]
    assert sorted(p.name for p in (root / "toy").iterdir()) == sorted([cache.LATEST_RECORD, _entry_dir(root).name])


@pytest.mark.parametrize("kind", ["function", "numpy", "library"])
@pytest.mark.parametrize("damage", ["truncate", "garbage"])
def test_corrupt_artefact_is_rebuilt_not_trusted(root, kind, damage):
    path = _files(root)[kind]
    data = path.read_bytes()
    path.write_bytes(data[: len(data) // 2] if damage == "truncate" else b"\x00garbage" * 10)
    entry = cache.read_entry("toy", toy_model().source_hash, root)
    assert kind not in entry.paths  # the checksum no longer matches
    assert cache.entry_status("toy", toy_model().source_hash, root) == "incomplete"
    report = cache.ensure_entry(toy_model(), root, compile=True)
    assert report.status == "repaired" and report.rebuilt == (kind,)
    assert path.read_bytes() == data  # generation is deterministic
    backend = {"function": "casadi", "numpy": "numpy", "library": "casadi-c"}[kind]
    M, K = codegen.from_symbolic(toy_model(), backend, cache_dir=root).M_K_batch(ANGLES, P)
    M_ref, K_ref = _reference("casadi", root)
    np.testing.assert_allclose(M, M_ref, rtol=1e-13, atol=0)
    np.testing.assert_allclose(K, K_ref, rtol=1e-13, atol=1e-13 * np.abs(K_ref).max())


@pytest.mark.parametrize("backend", ["casadi", "numpy", "casadi-c"])
def test_load_repairs_corrupt_artefact_by_itself(root, backend):
    kind = {"casadi": "function", "numpy": "numpy", "casadi-c": "library"}[backend]
    path = _files(root)[kind]
    path.write_bytes(path.read_bytes()[:100])
    model = codegen.from_symbolic(toy_model(), backend, cache_dir=root)
    assert model.backend == backend
    assert cache.entry_status("toy", toy_model().source_hash, root) == "unchanged"


@pytest.mark.parametrize("kind", ["function", "numpy", "library"])
def test_artefact_that_matches_its_checksum_but_does_not_load_is_rebuilt(root, kind):
    """Garbage written together with a matching checksum in the manifest is still not trusted."""
    path = _files(root)[kind]
    path.write_bytes(b"not an artefact at all (\n")
    manifest_path = _entry_dir(root) / "manifest.json"
    manifest = json.loads(manifest_path.read_text())
    manifest["artefacts"][kind]["sha256"] = sha256_file(path)
    manifest_path.write_text(json.dumps(manifest))
    assert kind in cache.read_entry("toy", toy_model().source_hash, root).paths  # checksum alone passes
    assert kind not in cache.read_entry("toy", toy_model().source_hash, root, load=True).paths
    report = cache.ensure_entry(toy_model(), root, compile=True)
    assert report.rebuilt == (kind,)
    backend = {"function": "casadi", "numpy": "numpy", "library": "casadi-c"}[kind]
    path.write_bytes(b"again garbage")
    manifest = json.loads(manifest_path.read_text())
    manifest["artefacts"][kind]["sha256"] = sha256_file(path)
    manifest_path.write_text(json.dumps(manifest))
    model = codegen.from_symbolic(toy_model(), backend, cache_dir=root)  # load notices and rebuilds
    M, _ = model.M_K_batch(ANGLES, P)
    np.testing.assert_allclose(M, _reference("casadi", root)[0], rtol=1e-13)


@pytest.mark.parametrize(
    "damage", ["truncate", "not-json", "wrong-format", "swapped-parameters", "changed-B", "no-checksum"]
)
def test_corrupt_manifest_means_a_new_entry(root, damage):
    manifest_path = _entry_dir(root) / "manifest.json"
    text = manifest_path.read_text()
    manifest = json.loads(text)
    if damage == "truncate":
        manifest_path.write_text(text[: len(text) // 3])
    elif damage == "not-json":
        manifest_path.write_bytes(b"\xff\xfe\x00")
    elif damage == "wrong-format":
        manifest_path.write_text(json.dumps(manifest | {"format": 0}))
    elif damage == "swapped-parameters":  # still valid JSON of the right sizes: only the checksum notices
        manifest_path.write_text(json.dumps(manifest | {"parameters": manifest["parameters"][::-1]}))
    elif damage == "changed-B":
        manifest_path.write_text(json.dumps(manifest | {"B": np.flipud(np.array(manifest["B"])).tolist()}))
    else:
        del manifest["metadata_sha256"]
        manifest_path.write_text(json.dumps(manifest))
    assert cache.read_manifest("toy", root) is None
    assert cache.entry_status("toy", toy_model().source_hash, root) == "new"
    report = cache.ensure_entry(toy_model(), root, compile=False)
    assert report.status == "new" and set(report.rebuilt) == {"function", "numpy"}


def test_entry_of_another_source_hash_is_added_beside_the_old_one(root):
    old_files = set(_files(root).values())
    changed = dataclasses.replace(toy_model(), source_hash="0" * 64)
    assert cache.entry_status("toy", changed.source_hash, root) == "changed"
    assert cache.read_entry("toy", changed.source_hash, root) is None
    report = cache.ensure_entry(changed, root, compile=False)
    assert report.status == "changed" and report.previous_hash == toy_model().source_hash
    assert set(report.rebuilt) == {"function", "numpy"} and "library" not in report.entry.paths
    assert report.entry.directory == _entry_dir(root, changed) != _entry_dir(root)
    assert all(p.exists() for p in old_files)  # the other entry stays
    assert cache.read_latest("toy", root).source_hash == changed.source_hash
    assert cache.entry_keys("toy", root) == tuple(sorted([_entry_dir(root).name, _entry_dir(root, changed).name]))
    assert cache.entry_status("toy", changed.source_hash, root, compiled=False) == "unchanged"
    assert cache.entry_status("toy", changed.source_hash, root, compiled=True) == "incomplete"
    assert cache.entry_status("toy", toy_model().source_hash, root) == "unchanged"


def test_variants_alternate_without_rebuilding(tmp_path):
    """Default, variant, default again: the third load finds its entry and writes nothing."""
    default, stiff = toy_model(), _stiff_toy()
    first = codegen.from_symbolic(default, "casadi-c", cache_dir=tmp_path)
    assert first.cache_status == "new" and first.cache_report.previous_hash is None
    assert set(first.cache_report.rebuilt) == {"function", "numpy", "library"}
    second = codegen.from_symbolic(stiff, "casadi-c", cache_dir=tmp_path)
    assert second.cache_status == "changed" and second.cache_report.previous_hash == default.source_hash
    assert second.cache_report.key == cache.cache_key(stiff.source_hash) != first.cache_report.key
    before = _mtimes(tmp_path)
    artefacts = {k: v for k, v in before.items() if not k.endswith((cache.LATEST_RECORD, cache.HASH_MEMO))}
    assert len(artefacts) == 8  # two entries of manifest + three artefacts each

    third = codegen.from_symbolic(default, "casadi-c", cache_dir=tmp_path)
    assert third.cache_status == "unchanged" and third.cache_report.rebuilt == ()
    assert third.cache_report.previous_hash == stiff.source_hash  # it switched back from the variant
    after = _mtimes(tmp_path)
    assert {k: after[k] for k in artefacts} == artefacts  # no artefact or manifest was rewritten
    assert cache.read_latest("toy", tmp_path).source_hash == default.source_hash  # only the record moved
    fourth = codegen.from_symbolic(stiff, "casadi-c", cache_dir=tmp_path)
    assert fourth.cache_status == "unchanged" and {k: _mtimes(tmp_path)[k] for k in artefacts} == artefacts
    for report in (cache.ensure_entry(default, tmp_path), cache.ensure_entry(stiff, tmp_path)):
        assert report.status == "unchanged" and report.rebuilt == ()

    M, K = third.M_K_batch(ANGLES, P)  # each entry holds its own model
    M_stiff, K_stiff = fourth.M_K_batch(ANGLES, P)
    np.testing.assert_array_equal(M_stiff, M)
    np.testing.assert_allclose(K_stiff, 2 * K, rtol=1e-14, atol=1e-14 * np.abs(K).max())
    assert np.abs(K).max() > 0


def test_cache_report_of_a_repair_and_after_pickling(root):
    path = _files(root)["library"]
    path.write_bytes(b"broken")
    model = codegen.from_symbolic(toy_model(), "casadi-c", cache_dir=root)
    report = model.cache_report
    assert (report.status, report.rebuilt) == ("repaired", ("library",))
    assert report.key == cache.cache_key(toy_model().source_hash) and report.source_hash == toy_model().source_hash
    assert report.status in cache.CACHE_STATUSES and report.directory == str(_entry_dir(root))
    with pytest.raises(dataclasses.FrozenInstanceError):
        report.status = "unchanged"
    assert pickle.loads(pickle.dumps(model)).cache_report == report
    assert codegen.from_symbolic(toy_model(), "casadi-c", cache_dir=root).cache_status == "unchanged"


def test_forced_rebuild_is_reported(root):
    report = cache.ensure_entry(toy_model(), root, compile=True, force=True)
    assert report.status == "rebuilt" and set(report.rebuilt) == {"function", "numpy", "library"}


@pytest.mark.parametrize("damage", ["missing", "not-json", "traversal", "other-name"])
def test_damaged_latest_record_is_ignored(root, damage):
    record = root / "toy" / cache.LATEST_RECORD
    if damage == "missing":
        record.unlink()
    elif damage == "not-json":
        record.write_text("{")
    else:
        data = json.loads(record.read_text())
        data |= {"key": "../../elsewhere"} if damage == "traversal" else {"name": "radial"}
        record.write_text(json.dumps(data))
    assert cache.read_latest("toy", root) is None and cache.read_manifest("toy", root) is None
    # the record decides nothing about validity: the entry is still found and trusted after its checks
    assert cache.entry_status("toy", toy_model().source_hash, root) == "unchanged"
    model = codegen.from_symbolic(toy_model(), "casadi", cache_dir=root)
    assert model.cache_status == "unchanged" and model.cache_report.previous_hash is None
    assert cache.read_latest("toy", root).source_hash == toy_model().source_hash  # written again


def test_record_of_another_hash_does_not_make_an_entry_trusted(root):
    """A latest record naming a key does not make that key's manifest valid for another hash."""
    other = dataclasses.replace(toy_model(), source_hash="1" * 64)
    cache.record_latest("toy", other.source_hash, root)
    assert cache.read_entry("toy", other.source_hash, root) is None
    assert cache.read_manifest("toy", root) is None  # no entry of the recorded key
    assert cache.entry_status("toy", toy_model().source_hash, root) == "unchanged"


def test_bad_key_raises(root):
    with pytest.raises(FlexredValueError, match="key = '../x' is not a cache key"):
        cache.read_manifest("toy", root, key="../x")
    with pytest.raises(FlexredValueError, match="key = 'zz' is not a cache key"):
        cache.prune_entries("toy", root, keep=("zz",))


def test_format1_entry_is_ignored_and_its_files_removed(tmp_path):
    """An entry of the earlier layout (one manifest per name) is never read; writing a new entry deletes it."""
    model_dir = tmp_path / "toy"
    model_dir.mkdir()
    key = cache.cache_key(toy_model().source_hash)
    old = [model_dir / "manifest.json", model_dir / f"{'a' * 24}.casadi", model_dir / f"{'a' * 24}_numpy.py"]
    old[0].write_text(json.dumps({"format": 1, "name": "toy", "key": key, "source_hash": toy_model().source_hash}))
    for path in old[1:]:
        path.write_text("old artefact")
    (model_dir / "notes.txt").write_text("not ours")
    assert cache.read_manifest("toy", tmp_path) is None
    assert cache.entry_status("toy", toy_model().source_hash, tmp_path) == "new"
    model = codegen.from_symbolic(toy_model(), "numpy", cache_dir=tmp_path, compile=False)
    assert model.cache_status == "new"
    assert not any(p.exists() for p in old) and (model_dir / "notes.txt").exists()


def test_prune_keeps_the_latest_and_the_asked_entries(root):
    variants = [dataclasses.replace(toy_model(), source_hash=c * 64) for c in "234"]
    for variant in variants:
        cache.ensure_entry(variant, root, compile=False)
    keys = {m.source_hash: cache.cache_key(m.source_hash) for m in [toy_model(), *variants]}
    assert set(cache.entry_keys("toy", root)) == set(keys.values())
    removed = cache.prune_entries("toy", root, keep=(keys[toy_model().source_hash],))
    assert set(removed) == {keys["2" * 64], keys["3" * 64]}  # "4"*64 is the latest
    assert set(cache.entry_keys("toy", root)) == {keys[toy_model().source_hash], keys["4" * 64]}
    assert cache.entry_status("toy", toy_model().source_hash, root) == "unchanged"
    assert cache.prune_entries("toy", root) == (keys[toy_model().source_hash],)
    assert cache.entry_keys("toy", root) == (keys["4" * 64],)


def test_manifest_records_orders_and_matrices(root):
    manifest = cache.read_manifest("toy", root)
    model = toy_model()
    assert manifest["parameters"] == list(TOY_PARAMETER_NAMES)
    assert manifest["positive_parameters"] == list(TOY_PARAMETER_NAMES)  # all declared positive=True
    assert manifest["angles"] == ["theta1", "theta2", "theta3"]
    assert manifest["coordinates"] == list(model.coordinates)
    assert np.array_equal(np.array(manifest["B"]), model.B) and np.array_equal(np.array(manifest["C"]), model.C)
    assert manifest["source_hash"] == model.source_hash and manifest["generator_version"] == generate.GENERATOR_VERSION


def test_cache_dir_from_environment(monkeypatch, tmp_path):
    monkeypatch.setenv("FLEXRED_CACHE_DIR", str(tmp_path / "env-cache"))
    assert cache.resolve_cache_dir() == tmp_path / "env-cache"
    assert cache.resolve_cache_dir(tmp_path / "explicit") == tmp_path / "explicit"  # argument wins
    monkeypatch.delenv("FLEXRED_CACHE_DIR")
    monkeypatch.setenv("XDG_CACHE_HOME", str(tmp_path / "xdg"))
    if os.name == "posix" and not os.uname().sysname == "Darwin":
        assert cache.resolve_cache_dir() == tmp_path / "xdg" / "flexred"


def test_bad_cache_dirs_raise(monkeypatch, tmp_path):
    not_a_dir = tmp_path / "file"
    not_a_dir.write_text("x")
    with pytest.raises(FlexredValueError, match="cache_dir = .*file.* is not a directory"):
        cache.resolve_cache_dir(not_a_dir)
    monkeypatch.setenv("FLEXRED_CACHE_DIR", str(not_a_dir))
    with pytest.raises(FlexredValueError, match="FLEXRED_CACHE_DIR = .* is not a directory"):
        cache.resolve_cache_dir()
    monkeypatch.setenv("FLEXRED_CACHE_DIR", "")
    with pytest.raises(FlexredValueError, match="FLEXRED_CACHE_DIR is set but empty"):
        cache.resolve_cache_dir()


def test_without_compiler_c_is_unavailable_but_sx_works(monkeypatch, tmp_path):
    monkeypatch.setattr(compiler, "find_c_compiler", lambda: None)
    report = cache.ensure_entry(toy_model(), tmp_path, compile=True)
    assert "library" not in report.entry.paths
    assert "no C compiler found on PATH" in report.compile_error
    with pytest.raises(CacheError, match="backend 'casadi-c' is unavailable for 'toy': no C compiler found"):
        codegen.from_symbolic(toy_model(), "casadi-c", cache_dir=tmp_path)
    model = codegen.from_symbolic(toy_model(), "auto", cache_dir=tmp_path)
    assert model.backend == codegen.AUTO_PREFERENCE[1]  # the next one in the documented order
    M, K = model.M_K_batch(ANGLES, P)
    assert M.shape == (4, 5, 5)


def test_compiler_failure_raises_with_its_output(monkeypatch, tmp_path):
    monkeypatch.setattr(compiler, "find_c_compiler", lambda: "/bin/false")
    with pytest.raises(CacheError, match="compiling toy_MK failed"):
        cache.ensure_entry(toy_model(), tmp_path, compile=True)
    assert not (_entry_dir(tmp_path) / "manifest.json").exists()
    assert cache.read_latest("toy", tmp_path) is None


def test_unwritable_cache_raises_cache_error(tmp_path):
    blocker = tmp_path / "toy"
    blocker.write_text("a file where the model directory should be")
    with pytest.raises(CacheError, match="cannot create the cache directory"):
        cache.ensure_entry(toy_model(), tmp_path, compile=False)


def test_unknown_artefact_kind_raises(root):
    with pytest.raises(FlexredValueError, match="kind = 'wheel' is not an artefact kind"):
        cache.load_artefact("wheel", _entry_dir(root) / "x", cache.read_manifest("toy", root))


def test_load_verified_rejects_a_changed_file(root):
    manifest = cache.read_manifest("toy", root)
    path = _files(root)["function"]
    cache.load_verified("function", path, manifest)  # intact: loads
    path.write_bytes(path.read_bytes() + b" ")
    with pytest.raises(CacheError, match="does not match its checksum"):
        cache.load_verified("function", path, manifest)
    path.unlink()
    with pytest.raises(CacheError, match="cannot be read"):
        cache.load_verified("function", path, manifest)


def test_auto_prefers_compiled_c_and_builds_it_when_missing(tmp_path):
    cache.ensure_entry(toy_model(), tmp_path, compile=False)
    assert codegen.from_symbolic(toy_model(), "auto", cache_dir=tmp_path, compile=False).backend == "numpy"
    model = codegen.from_symbolic(toy_model(), "auto", cache_dir=tmp_path)
    assert model.backend == "casadi-c" == codegen.AUTO_PREFERENCE[0]
    assert "library" in cache.read_entry("toy", toy_model().source_hash, tmp_path).paths


# --- the memo of source hashes -------------------------------------------------------------


def test_source_hash_is_remembered_per_fingerprint(tmp_path):
    calls = []

    def compute():
        calls.append(1)
        return "h" * 64

    assert cache.remembered_source_hash("toy", compute, tmp_path) == "h" * 64
    assert cache.remembered_source_hash("toy", compute, tmp_path) == "h" * 64
    assert len(calls) == 1  # the second call used the memo
    memo = json.loads((tmp_path / cache.HASH_MEMO).read_text())
    assert memo == {"fingerprint": cache.source_fingerprint(), "hashes": {"toy": "h" * 64}}


@pytest.mark.parametrize("damage", ["truncate", "other-fingerprint", "not-a-dict"])
def test_damaged_or_outdated_memo_is_recomputed(tmp_path, damage):
    cache.remember_source_hash("toy", "old", tmp_path)
    memo_path = tmp_path / cache.HASH_MEMO
    if damage == "truncate":
        memo_path.write_text(memo_path.read_text()[:10])
    elif damage == "other-fingerprint":
        memo_path.write_text(json.dumps({"fingerprint": "0" * 64, "hashes": {"toy": "old"}}))
    else:
        memo_path.write_text(json.dumps(["toy", "old"]))
    assert cache.remembered_source_hash("toy", lambda: "new", tmp_path) == "new"
    assert cache.remembered_source_hash("toy", lambda: "unused", tmp_path) == "new"


def test_memo_is_not_written_when_asked_not_to(tmp_path):
    assert cache.remembered_source_hash("toy", lambda: "x", tmp_path, write=False) == "x"
    assert not (tmp_path / cache.HASH_MEMO).exists()


def test_fingerprint_covers_the_manipulator_sources(monkeypatch, tmp_path):
    import flexred.models.manipulator
    from flexred import models

    before = cache.source_fingerprint()
    fake_package = tmp_path / "manipulator"
    fake_package.mkdir()
    for path in Path(models.manipulator.__file__).parent.glob("*.py"):
        (fake_package / path.name).write_bytes(path.read_bytes())
    monkeypatch.setattr(models.manipulator, "__file__", str(fake_package / "__init__.py"))
    assert cache.source_fingerprint() == before  # same sources, same fingerprint
    energies = fake_package / "energies.py"
    energies.write_bytes(energies.read_bytes() + b"\n# an edit\n")
    assert cache.source_fingerprint() != before
