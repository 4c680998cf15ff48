"""A safe on-disk cache of generated functions.

Layout: one directory per model under the cache directory and, inside it, one directory per
cache key (an *entry*), so that several variants of a model name (e.g. the default energies and
modified ones, both named ``"radial"``) coexist without evicting each other,

.. code-block:: text

    <cache>/<name>/latest.json                 the most recently used key of <name> (a record for reports)
    <cache>/<name>/<key>/manifest.json         metadata (orders, B, C, hashes of the artefacts)
    <cache>/<name>/<key>/<key>.casadi          serialized casadi Function (SX)
    <cache>/<name>/<key>/<key>_numpy.py        vectorized numpy evaluator (source)
    <cache>/<name>/<key>/<key>.so              compiled C (optional)

``key`` hashes the model's ``source_hash`` (energies and derivation version), the generator
version, the casadi version and :data:`MANIFEST_FORMAT`, so a change of any of them makes a new
entry. Every file is written to a temporary file in the same directory and moved into place
with :func:`os.replace`; the manifest, written last, records the SHA-256 of each artefact and of
its own metadata (orders of angles, parameters and coordinates, B, C, ...: ``metadata_sha256``).
A reader trusts an artefact only if the manifest parses, its metadata matches its checksum, it
matches the wanted key and ``source_hash``, the file's SHA-256 matches and the artefact loads;
anything else is rebuilt
(:func:`ensure_entry`), never trusted. ``latest.json`` only tells reports what the previous
entry of a name was (:attr:`EnsureReport.status`, ``flexred regen``); it is never used to
decide what to trust. Old entries stay until :func:`prune_entries` removes them.

Entries of format 1 (one ``<cache>/<name>/manifest.json`` per name, artefacts beside it) are
ignored (their keys differ: the format is part of the key) and their files are deleted when a
new entry of that name is written.

The cache directory is ``$FLEXRED_CACHE_DIR`` if set, otherwise the platform's user cache
directory (``$XDG_CACHE_HOME/flexred`` or ``~/.cache/flexred`` on Linux,
``~/Library/Caches/flexred`` on macOS, ``%LOCALAPPDATA%\\flexred\\Cache`` on Windows).

The cache holds code: the compiled library is loaded with ``casadi.external`` and the numpy
evaluator is executed, and the checksums live beside them, so they detect corruption, not
tampering. Whoever can write the cache can run code in every flexred process that uses it, so
(on POSIX, as ssh does with its keys) the cache directory, its model and entry directories and
every file read from them must be owned by the current user and not writable by group or others,
and the directories above it must be owned by the user or root and not writable by group or
others unless sticky (like ``/tmp``); otherwise :class:`CacheError` says what to fix
(:func:`check_trusted`). The directories flexred creates get mode ``0o700``.
"""

from __future__ import annotations

import hashlib
import json
import os
import stat
import sys
import tempfile
import time
from dataclasses import dataclass, field
from pathlib import Path

from flexred.output import sha256_file
from types import MappingProxyType
from typing import Mapping

import casadi

from flexred.errors import CacheError, FlexredValueError

from .version import GENERATOR_VERSION, function_name

__all__ = [
    "MANIFEST_FORMAT",
    "ARTEFACTS",
    "CACHE_STATUSES",
    "LATEST_RECORD",
    "CacheEntry",
    "CacheReport",
    "EnsureReport",
    "LatestRecord",
    "default_cache_dir",
    "resolve_cache_dir",
    "cache_key",
    "HASH_MEMO",
    "source_fingerprint",
    "remembered_source_hash",
    "remember_source_hash",
    "read_latest",
    "record_latest",
    "read_manifest",
    "read_entry",
    "entry_keys",
    "prune_entries",
    "entry_status",
    "ensure_entry",
    "load_artefact",
    "load_verified",
    "atomic_write",
    "check_trusted",
    "make_private_dirs",
    "prepare_entry_dir",
]

#: format of the cache (2: one directory per key; 1: one manifest per model name, ignored)
MANIFEST_FORMAT = 2
#: file (in a model's cache directory) recording its most recently used key
LATEST_RECORD = "latest.json"
#: values of :attr:`CacheReport.status` / :attr:`EnsureReport.status`
CACHE_STATUSES = ("new", "changed", "unchanged", "repaired", "rebuilt")
_KEY_LENGTH = 24
#: artefact kinds and their file suffixes
ARTEFACTS: Mapping[str, str] = MappingProxyType({"function": ".casadi", "numpy": "_numpy.py", "library": ".so"})


def default_cache_dir() -> Path:
    """The platform's user cache directory for flexred (ignores ``FLEXRED_CACHE_DIR``)."""
    if sys.platform == "win32":
        base = os.environ.get("LOCALAPPDATA") or str(Path.home() / "AppData" / "Local")
        return Path(base) / "flexred" / "Cache"
    if sys.platform == "darwin":
        return Path.home() / "Library" / "Caches" / "flexred"
    base = os.environ.get("XDG_CACHE_HOME") or str(Path.home() / ".cache")
    return Path(base) / "flexred"


def resolve_cache_dir(cache_dir: str | os.PathLike | None = None) -> Path:
    """The cache directory to use: ``cache_dir`` if given, else ``$FLEXRED_CACHE_DIR``, else the default.

    Raises
    ------
    FlexredValueError
        ``cache_dir`` (or ``$FLEXRED_CACHE_DIR``) exists but is not a directory, or is empty.
    CacheError
        The directory or one above it fails :func:`check_trusted`.
    """
    if cache_dir is None:
        env = os.environ.get("FLEXRED_CACHE_DIR")
        if env is not None and env.strip() == "":
            raise FlexredValueError("FLEXRED_CACHE_DIR is set but empty; set it to a directory path or unset it")
        path = Path(env) if env is not None else default_cache_dir()
        origin = "FLEXRED_CACHE_DIR" if env is not None else "the default cache directory"
    else:
        if str(cache_dir).strip() == "":
            raise FlexredValueError("cache_dir is empty; give a directory path")
        path = Path(cache_dir)
        origin = "cache_dir"
    path = path.expanduser()
    if path.exists() and not path.is_dir():
        raise FlexredValueError(f"{origin} = {str(path)!r} exists but is not a directory; give a directory path")
    try:
        check_trusted(path, ancestors=True)
    except CacheError as exc:
        raise CacheError(f"{origin} = {str(path)!r}: {exc}") from None
    return path


def _fix_hint(path: Path) -> str:
    return (
        f"the cache holds code that flexred executes; fix: chmod go-w {path} (and check who changed it), "
        "or use a cache directory that only you can write (FLEXRED_CACHE_DIR=DIR or --cache-dir DIR)"
    )


def _untrusted_reason(path: Path, *, ancestor: bool) -> str | None:
    """Why ``path`` cannot be trusted, or None (POSIX only; see :func:`check_trusted`)."""
    if os.name != "posix":
        return None
    try:
        info = os.stat(path)
    except (FileNotFoundError, NotADirectoryError):
        return None  # nothing there to trust or distrust (creating it will fail or be private)
    except OSError as exc:
        return f"cannot be checked ({exc})"
    uid = os.getuid()
    owners = (uid, 0) if ancestor else (uid,)
    if info.st_uid not in owners:
        allowed = "you or root" if ancestor else "you"
        return f"is owned by uid {info.st_uid}, not by {allowed} (uid {uid})"
    mode = stat.S_IMODE(info.st_mode)
    sticky_dir = stat.S_ISDIR(info.st_mode) and mode & stat.S_ISVTX
    if mode & 0o022 and not (ancestor and sticky_dir):
        who = " and ".join(w for w, bit in (("group", 0o020), ("others", 0o002)) if mode & bit)
        return f"is writable by {who} (mode {mode:#o})"
    return None


def check_trusted(path: str | os.PathLike, *, ancestors: bool = False) -> None:
    """Refuse a cache path that someone else could have written.

    Parameters
    ----------
    path : path-like
        A directory or file of the cache (a missing path passes: flexred creates it privately).
    ancestors : bool
        Also check every existing directory above ``path`` (owned by the user or root, not
        writable by group or others unless sticky).

    Raises
    ------
    CacheError
        ``path`` is not owned by the current user or is writable by group or others, or an
        ancestor fails its check; the message names the path and the fix.
    """
    path = Path(os.path.abspath(path))
    reason = _untrusted_reason(path, ancestor=False)
    if reason is not None:
        raise CacheError(f"refusing to use the flexred cache: {path} {reason}; {_fix_hint(path)}")
    if ancestors:
        for parent in path.parents:
            reason = _untrusted_reason(parent, ancestor=True)
            if reason is not None:
                raise CacheError(
                    f"refusing to use the flexred cache {path}: the directory above it, {parent}, {reason}; "
                    f"{_fix_hint(parent)}"
                )


def make_private_dirs(path: str | os.PathLike) -> Path:
    """Create ``path`` and any missing parents with mode ``0o700``; return it (existing ones are left)."""
    path = Path(path)
    missing = []
    probe = path
    while not probe.exists():
        missing.append(probe)
        if probe.parent == probe:
            break
        probe = probe.parent
    for directory in reversed(missing):
        try:
            os.mkdir(directory, 0o700)
        except FileExistsError:
            continue
        os.chmod(directory, 0o700)  # whatever the umask
    return path


def prepare_entry_dir(directory: Path) -> None:
    """Create a cache entry directory (mode ``0o700``) and check it and its parent are trusted.

    Raises
    ------
    CacheError
        It cannot be created, or it or its parent fails :func:`check_trusted`.
    """
    try:
        make_private_dirs(directory)
    except OSError as exc:
        raise CacheError(f"cannot create the cache directory {directory}: {exc}") from exc
    for trusted in (directory.parent, directory):
        check_trusted(trusted)


def cache_key(source_hash: str) -> str:
    """Cache key of a model: hash of its ``source_hash``, the generator and the casadi version."""
    if not isinstance(source_hash, str) or not source_hash:
        raise FlexredValueError(f"source_hash = {source_hash!r} must be a non-empty string")
    text = f"{source_hash}|generator={GENERATOR_VERSION}|casadi={casadi.__version__}|format={MANIFEST_FORMAT}"
    return hashlib.sha256(text.encode()).hexdigest()[:_KEY_LENGTH]


def _is_key(text) -> bool:
    return isinstance(text, str) and len(text) == _KEY_LENGTH and all(c in "0123456789abcdef" for c in text)


def atomic_write(path: Path, data: bytes) -> None:
    """Write ``data`` to ``path`` through a temporary file in the same directory and :func:`os.replace`."""
    path = Path(path)
    make_private_dirs(path.parent)
    fd, tmp = tempfile.mkstemp(dir=path.parent, prefix=f".{path.name}.", suffix=".tmp")
    try:
        with os.fdopen(fd, "wb") as handle:
            handle.write(data)
            handle.flush()
            os.fsync(handle.fileno())
        os.chmod(tmp, 0o644)  # mkstemp makes 0600; cache files are readable like ordinary files
        os.replace(tmp, path)
    except BaseException:
        Path(tmp).unlink(missing_ok=True)
        raise


@dataclass(frozen=True)
class CacheEntry:
    """A verified cache entry of one model.

    Attributes
    ----------
    name : str
        Model name.
    directory : pathlib.Path
        The entry's directory ``<cache>/<name>/<key>``.
    manifest : Mapping
        The parsed manifest (read-only view).
    paths : Mapping[str, pathlib.Path]
        Verified artefacts present in the entry, by kind (``"function"``, ``"numpy"``,
        ``"library"``); ``"library"`` is missing when compiled C was not built.
    """

    name: str
    directory: Path
    manifest: Mapping
    paths: Mapping[str, Path]

    @property
    def source_hash(self) -> str:
        return self.manifest["source_hash"]

    @property
    def key(self) -> str:
        return self.manifest["key"]


@dataclass(frozen=True)
class CacheReport:
    """What the cache did when a :class:`~flexred.codegen.evaluate.GeneratedModel` was loaded.

    Attributes
    ----------
    status : str
        One of :data:`CACHE_STATUSES`: ``"new"`` (no usable entry of this key and no other
        entry recorded for the name), ``"changed"`` (no usable entry of this key; the most
        recent entry of the name was of another ``source_hash``), ``"unchanged"`` (the entry of
        this key was complete and valid; nothing was built, whatever entry was most recent),
        ``"repaired"`` (entry of this key found, but some artefacts were missing or corrupt and
        were rebuilt) or ``"rebuilt"`` (everything rebuilt on request, ``force``).
    key : str
        The cache key (:func:`cache_key`) of the entry.
    source_hash : str
        The ``source_hash`` the entry was generated from.
    previous_hash : str or None
        ``source_hash`` of the most recent entry of the name before this load (from
        ``latest.json``), None if none was recorded. Differs from ``source_hash`` when
        switching between variants, also for ``"unchanged"``.
    rebuilt : tuple of str
        Artefact kinds built by this load (empty for ``"unchanged"``).
    directory : str
        The entry's directory.
    """

    status: str
    key: str
    source_hash: str
    previous_hash: str | None
    rebuilt: tuple[str, ...]
    directory: str


@dataclass(frozen=True)
class EnsureReport:
    """What :func:`ensure_entry` found and did for one model.

    Attributes
    ----------
    entry : CacheEntry
        The up-to-date entry.
    status : str
        See :attr:`CacheReport.status`.
    previous_hash : str or None
        ``source_hash`` of the most recent entry of the name before this call, if recorded.
    rebuilt : tuple of str
        Artefact kinds that were (re)built.
    timings : Mapping[str, float]
        Seconds spent per step (``"casadi"``, ``"numpy"``, ``"compile"``, ``"verify"``).
    compile_error : str or None
        Why compiled C is unavailable, when it was asked for and could not be built
        because no compiler was found.
    """

    entry: CacheEntry
    status: str
    previous_hash: str | None
    rebuilt: tuple[str, ...]
    timings: Mapping[str, float] = field(default_factory=dict)
    compile_error: str | None = None

    def cache_report(self) -> CacheReport:
        """The :class:`CacheReport` of this call."""
        return CacheReport(
            status=self.status,
            key=self.entry.key,
            source_hash=self.entry.source_hash,
            previous_hash=self.previous_hash,
            rebuilt=self.rebuilt,
            directory=str(self.entry.directory),
        )


#: file (in the cache directory) that remembers source hashes per fingerprint of their sources
HASH_MEMO = "source-hashes.json"


def source_fingerprint() -> str:
    """SHA-256 of every module of :mod:`flexred.models.manipulator` and of the sympy version.

    The default energies and their ``source_hash`` are a pure function of these sources, so
    a ``source_hash`` remembered under this fingerprint (:func:`remembered_source_hash`) is
    still the current one while the fingerprint is unchanged. Needs no sympy import.
    """
    from importlib.metadata import version

    import flexred.models.manipulator

    from flexred import models

    digest = hashlib.sha256(f"sympy={version('sympy')}|format={MANIFEST_FORMAT}".encode())
    for path in sorted(Path(models.manipulator.__file__).parent.glob("*.py")):
        digest.update(path.name.encode() + b"\x00" + path.read_bytes() + b"\x00")
    return digest.hexdigest()


def _read_hash_memo(root: Path, fingerprint: str) -> dict[str, str]:
    try:
        memo = json.loads((root / HASH_MEMO).read_text(encoding="utf-8"))
    except (OSError, ValueError, UnicodeDecodeError):
        return {}
    if not isinstance(memo, dict) or memo.get("fingerprint") != fingerprint or not isinstance(memo.get("hashes"), dict):
        return {}
    return {k: v for k, v in memo["hashes"].items() if isinstance(k, str) and isinstance(v, str) and v}


def remembered_source_hash(name: str, compute, cache_dir=None, *, write: bool = True) -> str:
    """The ``source_hash`` of model ``name``, from the memo when its sources are unchanged.

    Parameters
    ----------
    name : str
        Model name.
    compute : callable
        ``compute() -> str`` computes the hash (builds the energies; imports sympy).
    cache_dir : path-like, optional
        Cache directory holding the memo (default: :func:`resolve_cache_dir`).
    write : bool
        Store a newly computed hash in the memo (atomically).

    Returns
    -------
    str
        The hash; a missing, corrupt or outdated memo is recomputed, never trusted.
    """
    root = resolve_cache_dir(cache_dir)
    fingerprint = source_fingerprint()
    hashes = _read_hash_memo(root, fingerprint)
    if name in hashes:
        return hashes[name]
    value = compute()
    if write:
        remember_source_hash(name, value, root, fingerprint=fingerprint)
    return value


def remember_source_hash(name: str, value: str, cache_dir=None, *, fingerprint: str | None = None) -> None:
    """Store ``value`` as the ``source_hash`` of ``name`` for the current sources (see above)."""
    root = resolve_cache_dir(cache_dir)
    fingerprint = source_fingerprint() if fingerprint is None else fingerprint
    hashes = _read_hash_memo(root, fingerprint)
    hashes[name] = value
    try:
        atomic_write(root / HASH_MEMO, json.dumps({"fingerprint": fingerprint, "hashes": hashes}, indent=1).encode())
    except OSError as exc:
        raise CacheError(f"cannot write {root / HASH_MEMO}: {exc}") from exc


def _model_dir(root: Path, name: str) -> Path:
    function_name(name)  # validates the name (an identifier, so a safe directory name)
    return root / name


def _entry_dir(root: Path, name: str, key: str) -> Path:
    if not _is_key(key):
        raise FlexredValueError(f"key = {key!r} is not a cache key; expected {_KEY_LENGTH} lowercase hex digits")
    return _model_dir(root, name) / key


@dataclass(frozen=True)
class LatestRecord:
    """The most recently used entry of a model name (``<cache>/<name>/latest.json``)."""

    name: str
    key: str
    source_hash: str


def read_latest(name: str, cache_dir: str | os.PathLike | None = None) -> LatestRecord | None:
    """The record of the most recently used entry of ``name``, or None if missing or unreadable.

    The record only serves reports (what changed); it says nothing about the entry's validity.
    """
    path = _model_dir(resolve_cache_dir(cache_dir), name) / LATEST_RECORD
    try:
        record = json.loads(path.read_text(encoding="utf-8"))
    except (OSError, ValueError, UnicodeDecodeError):
        return None
    if (
        not isinstance(record, dict)
        or record.get("format") != MANIFEST_FORMAT
        or record.get("name") != name
        or not _is_key(record.get("key"))
        or not isinstance(record.get("source_hash"), str)
        or not record["source_hash"]
    ):
        return None
    return LatestRecord(name=name, key=record["key"], source_hash=record["source_hash"])


def record_latest(name: str, source_hash: str, cache_dir: str | os.PathLike | None = None) -> None:
    """Record the entry of ``source_hash`` as the most recent one of ``name`` (atomically; only if it differs).

    Raises
    ------
    CacheError
        The record cannot be written.
    """
    root = resolve_cache_dir(cache_dir)
    key = cache_key(source_hash)
    previous = read_latest(name, root)
    if previous is not None and previous.key == key and previous.source_hash == source_hash:
        return
    record = {"format": MANIFEST_FORMAT, "name": name, "key": key, "source_hash": source_hash}
    path = _model_dir(root, name) / LATEST_RECORD
    try:
        atomic_write(path, json.dumps(record, indent=1).encode("utf-8"))
    except OSError as exc:
        raise CacheError(f"cannot write {path}: {exc}") from exc


def read_manifest(name: str, cache_dir: str | os.PathLike | None = None, *, key: str | None = None) -> dict | None:
    """The parsed manifest of the entry ``key`` of model ``name``, or None if missing, unreadable or
    damaged (its metadata does not match its ``metadata_sha256``).

    ``key`` defaults to the most recently used entry of ``name`` (:func:`read_latest`).

    Raises
    ------
    CacheError
        The model or entry directory or the manifest fails :func:`check_trusted`.
    """
    root = resolve_cache_dir(cache_dir)
    if key is None:
        latest = read_latest(name, root)
        if latest is None:
            return None
        key = latest.key
    path = _entry_dir(root, name, key) / "manifest.json"
    for trusted in (path.parent.parent, path.parent, path):
        check_trusted(trusted)
    try:
        manifest = json.loads(path.read_text(encoding="utf-8"))
    except (OSError, ValueError, UnicodeDecodeError):
        return None
    if (
        not isinstance(manifest, dict)
        or manifest.get("format") != MANIFEST_FORMAT
        or manifest.get("name") != name
        or manifest.get("key") != key
        or manifest.get("metadata_sha256") != metadata_digest(manifest)  # damaged or edited metadata
    ):
        return None
    return manifest


def entry_keys(name: str, cache_dir: str | os.PathLike | None = None) -> tuple[str, ...]:
    """Keys of the entry directories of ``name`` present in the cache (valid or not), sorted."""
    directory = _model_dir(resolve_cache_dir(cache_dir), name)
    try:
        return tuple(sorted(p.name for p in directory.iterdir() if p.is_dir() and _is_key(p.name)))
    except OSError:
        return ()


def prune_entries(
    name: str, cache_dir: str | os.PathLike | None = None, *, keep: tuple[str, ...] = ()
) -> tuple[str, ...]:
    """Delete the entries of ``name`` except the most recent one and those of ``keep``.

    Parameters
    ----------
    name : str
        Model name.
    cache_dir : path-like, optional
        Cache directory (default: :func:`resolve_cache_dir`).
    keep : tuple of str
        Further keys to keep.

    Returns
    -------
    tuple of str
        The keys deleted.
    """
    import shutil

    root = resolve_cache_dir(cache_dir)
    for key in keep:
        _entry_dir(root, name, key)  # validates
    latest = read_latest(name, root)
    kept = set(keep) | ({latest.key} if latest is not None else set())
    removed = []
    for key in entry_keys(name, root):
        if key not in kept:
            shutil.rmtree(_entry_dir(root, name, key), ignore_errors=True)
            removed.append(key)
    return tuple(removed)


def load_artefact(kind: str, path: Path, manifest: Mapping):
    """Load one artefact and check it against the manifest.

    Returns
    -------
    casadi.Function or callable
        ``"function"``: the deserialized casadi Function; ``"library"``: the
        ``casadi.external`` Function; ``"numpy"``: the ``evaluate(theta, p)`` callable.

    Raises
    ------
    CacheError
        The artefact does not load or does not fit the manifest (sizes, name).
    """
    fname = manifest["function_name"]
    n = len(manifest["coordinates"])
    n_p = len(manifest["parameters"])
    try:
        if kind == "function":
            function = casadi.Function.deserialize(path.read_text(encoding="ascii"))
        elif kind == "library":
            function = casadi.external(fname, str(path))
        elif kind == "numpy":
            namespace: dict = {}
            exec(compile(path.read_text(encoding="utf-8"), str(path), "exec"), namespace)  # noqa: S102 (own artefact)
            evaluate = namespace.get("evaluate")
            if not callable(evaluate):
                raise CacheError(f"{path} defines no evaluate(theta, p)")
            return evaluate
        else:
            raise FlexredValueError(f"kind = {kind!r} is not an artefact kind; allowed: {tuple(ARTEFACTS)}")
    except (RuntimeError, OSError, SyntaxError, ValueError, UnicodeDecodeError) as exc:
        if isinstance(exc, FlexredValueError):
            raise
        raise CacheError(f"cache artefact {path} ({kind}) failed to load: {exc}") from exc
    expected = ([(3, 1), (n_p, 1)], [(n, n), (n, n)])
    got = (
        [function.size_in(i) for i in range(function.n_in())],
        [function.size_out(i) for i in range(function.n_out())],
    )
    sizes = ([tuple(s) for s in got[0]], [tuple(s) for s in got[1]])
    if function.name() != fname or sizes[0] != expected[0] or sizes[1] != expected[1]:
        raise CacheError(
            f"cache artefact {path} ({kind}) is {function}, expected {fname} with inputs {expected[0]} and "
            f"outputs {expected[1]}"
        )
    return function


def load_verified(kind: str, path: Path, manifest: Mapping):
    """Load an artefact after checking its SHA-256 against ``manifest`` (see :func:`load_artefact`).

    Raises
    ------
    CacheError
        The file is missing, its checksum differs from the manifest's, it does not load, or it or
        its directory fails :func:`check_trusted` (the checksum detects damage, not tampering).
    """
    path = Path(path)
    check_trusted(path.parent)
    check_trusted(path)
    record = manifest.get("artefacts", {}).get(kind, {})
    try:
        digest = sha256_file(path)
    except OSError as exc:
        raise CacheError(f"cache artefact {path} ({kind}) cannot be read: {exc}") from exc
    if digest != record.get("sha256"):
        raise CacheError(f"cache artefact {path} ({kind}) does not match its checksum in the manifest")
    return load_artefact(kind, path, manifest)


def _verified_paths(manifest: Mapping, directory: Path, load: bool) -> dict[str, Path]:
    """Artefacts of ``manifest`` whose files exist, match their SHA-256 and (if ``load``) load."""
    good: dict[str, Path] = {}
    for kind, record in manifest.get("artefacts", {}).items():
        if kind not in ARTEFACTS or not isinstance(record, dict):
            continue
        path = directory / str(record.get("file", ""))
        if path.parent != directory or not path.is_file():
            continue
        check_trusted(path)
        try:
            if sha256_file(path) != record.get("sha256"):
                continue
        except OSError:
            continue
        if load:
            try:
                load_artefact(kind, path, manifest)
            except CacheError:
                continue
        good[kind] = path
    return good


def read_entry(
    name: str, source_hash: str, cache_dir: str | os.PathLike | None = None, *, load: bool = False
) -> CacheEntry | None:
    """The cache entry of ``name`` for ``source_hash`` with its verified artefacts, or None.

    Parameters
    ----------
    name : str
        Model name.
    source_hash : str
        The ``source_hash`` the entry must have been generated from.
    cache_dir : path-like, optional
        Cache directory (default: :func:`resolve_cache_dir`).
    load : bool
        Also load every artefact to check it (slower; checksums are always checked).

    Returns
    -------
    CacheEntry or None
        None when the entry's manifest is missing, corrupt or for another ``source_hash``;
        otherwise the entry, listing only the artefacts that passed the checks.
    """
    root = resolve_cache_dir(cache_dir)
    key = cache_key(source_hash)
    directory = _entry_dir(root, name, key)
    manifest = read_manifest(name, root, key=key)
    if manifest is None or manifest.get("source_hash") != source_hash:
        return None
    paths = _verified_paths(manifest, directory, load)
    return CacheEntry(
        name=name, directory=directory, manifest=MappingProxyType(manifest), paths=MappingProxyType(paths)
    )


def _status_without_entry(latest: LatestRecord | None, source_hash: str) -> str:
    return "changed" if latest is not None and latest.source_hash != source_hash else "new"


def entry_status(
    name: str, source_hash: str, cache_dir: str | os.PathLike | None = None, *, compiled: bool = True
) -> str:
    """``"unchanged"``, ``"new"``, ``"changed"`` or ``"incomplete"`` for the cache entry of ``source_hash``.

    ``"new"`` and ``"changed"`` mean there is no usable entry for ``source_hash``
    (``"changed"``: the most recent entry of ``name`` is of another ``source_hash``);
    ``"incomplete"`` means the entry's manifest is current but an artefact (including the
    compiled library when ``compiled``) is missing or corrupt. Other entries of ``name`` do not
    matter: a variant's entry is ``"unchanged"`` while it is complete, whichever was used last.
    """
    entry = read_entry(name, source_hash, cache_dir, load=True)
    if entry is None:
        return _status_without_entry(read_latest(name, cache_dir), source_hash)
    wanted = {"function", "numpy"} | ({"library"} if compiled else set())
    return "unchanged" if wanted <= set(entry.paths) else "incomplete"


def metadata_digest(manifest: Mapping) -> str:
    """SHA-256 of a manifest's metadata: everything but the artefact records and this checksum."""
    metadata = {k: v for k, v in manifest.items() if k not in ("artefacts", "metadata_sha256")}
    return hashlib.sha256(json.dumps(metadata, sort_keys=True, separators=(",", ":")).encode("utf-8")).hexdigest()


def _manifest_for(model, key: str) -> dict:
    from .generate import function_docstring

    manifest = {
        "format": MANIFEST_FORMAT,
        "name": model.name,
        "source_hash": model.source_hash,
        "generator_version": GENERATOR_VERSION,
        "casadi_version": casadi.__version__,
        "key": key,
        "function_name": function_name(model.name),
        "docstring": function_docstring(model),
        "angles": [str(a) for a in model.angles],
        "parameters": [str(p) for p in model.parameters],
        "positive_parameters": [str(p) for p in model.parameters if getattr(p, "is_positive", False)],
        "coordinates": list(model.coordinates),
        "inputs": list(model.inputs),
        "outputs": list(model.outputs),
        "B": [[float(x) for x in row] for row in model.B],
        "C": [[float(x) for x in row] for row in model.C],
        "artefacts": {},
    }
    manifest["metadata_sha256"] = metadata_digest(manifest)
    return manifest


def ensure_entry(
    model,
    cache_dir: str | os.PathLike | None = None,
    *,
    compile: bool = True,
    force: bool = False,
) -> EnsureReport:
    """Make the cache entry of ``model`` current, rebuilding whatever is missing, stale or corrupt.

    The entry of ``cache_key(model.source_hash)`` is checked and completed; entries of other
    keys (variants of the same name) are left alone. The entry is then recorded as the most
    recent one of the name (:func:`record_latest`).

    Parameters
    ----------
    model : models.manipulator.symbolic.SymbolicModel
        The symbolic model.
    cache_dir : path-like, optional
        Cache directory (default: :func:`resolve_cache_dir`).
    compile : bool
        Also build the compiled C library. Without a C compiler this is skipped and the
        reason is returned in :attr:`EnsureReport.compile_error` (the other artefacts are
        still built).
    force : bool
        Rebuild every artefact even if it is valid.

    Returns
    -------
    EnsureReport

    Raises
    ------
    CacheError
        An artefact cannot be written, or compilation fails for another reason than a
        missing compiler.
    """
    from . import compiler, generate

    root = resolve_cache_dir(cache_dir)
    key = cache_key(model.source_hash)
    directory = _entry_dir(root, model.name, key)
    timings: dict[str, float] = {}
    latest = read_latest(model.name, root)
    previous_hash = latest.source_hash if latest is not None else None
    previous = read_manifest(model.name, root, key=key)
    same = previous is not None and previous.get("source_hash") == model.source_hash
    start = time.perf_counter()
    good = {} if (force or not same) else _verified_paths(previous, directory, load=True)
    timings["verify"] = time.perf_counter() - start
    manifest = _manifest_for(model, key)
    for kind, path in good.items():
        manifest["artefacts"][kind] = previous["artefacts"][kind]
    wanted = ["function", "numpy"] + (["library"] if compile else [])  # a valid library is kept anyway
    rebuilt: list[str] = []
    compile_error = None
    function = None
    prepare_entry_dir(directory)

    def record(kind: str, path: Path) -> None:
        manifest["artefacts"][kind] = {"file": path.name, "sha256": sha256_file(path)}
        rebuilt.append(kind)

    try:
        for kind in ("function", "numpy", "library"):
            if kind not in wanted or kind in good:
                continue
            path = directory / f"{key}{ARTEFACTS[kind]}"
            if kind in ("function", "library") and function is None:
                start = time.perf_counter()
                function = generate.to_casadi_function(model)
                timings["casadi"] = time.perf_counter() - start
            if kind == "function":
                atomic_write(path, function.serialize().encode("ascii"))
                record(kind, path)
            elif kind == "numpy":
                start = time.perf_counter()
                atomic_write(path, generate.numpy_source(model).encode("utf-8"))
                timings["numpy"] = time.perf_counter() - start
                record(kind, path)
            else:
                start = time.perf_counter()
                try:
                    compiler.compile_shared_library(function, path)
                except compiler.CompilerUnavailableError as exc:
                    compile_error = str(exc)
                else:
                    os.chmod(path, 0o755)  # the compiler's mode follows the umask (0o775 under umask 002)
                    record(kind, path)
                timings["compile"] = time.perf_counter() - start
        if rebuilt or manifest != previous:  # leave a current manifest untouched (concurrent readers)
            atomic_write(directory / "manifest.json", json.dumps(manifest, indent=1).encode("utf-8"))
    except OSError as exc:
        raise CacheError(f"cannot write the cache entry of {model.name!r} in {directory}: {exc}") from exc
    record_latest(model.name, model.source_hash, root)
    _remove_stale_files(directory, manifest)
    _remove_format1_files(directory.parent)
    if not same:
        status = _status_without_entry(latest, model.source_hash)
    else:
        status = "rebuilt" if force else ("repaired" if rebuilt else "unchanged")
    paths = {kind: directory / record["file"] for kind, record in manifest["artefacts"].items()}
    entry = CacheEntry(
        name=model.name, directory=directory, manifest=MappingProxyType(manifest), paths=MappingProxyType(paths)
    )
    return EnsureReport(
        entry=entry,
        status=status,
        previous_hash=previous_hash,
        rebuilt=tuple(rebuilt),
        timings=MappingProxyType(timings),
        compile_error=compile_error,
    )


def _remove_stale_files(directory: Path, manifest: Mapping) -> None:
    """Delete artefacts in an entry's directory that its manifest does not list; leave unknown files alone."""
    keep = {record["file"] for record in manifest["artefacts"].values()} | {"manifest.json"}
    suffixes = tuple(ARTEFACTS.values())
    for path in directory.iterdir():
        if path.name not in keep and path.is_file() and path.name.endswith(suffixes) and not path.name.startswith("."):
            try:
                path.unlink()
            except OSError:
                pass  # another process may hold it; it is unreferenced and harmless


def _remove_format1_files(model_dir: Path) -> None:
    """Delete the files of a format-1 entry (manifest and artefacts directly in ``<cache>/<name>``)."""
    suffixes = tuple(ARTEFACTS.values())
    for path in model_dir.iterdir():
        if (
            path.is_file()
            and not path.name.startswith(".")
            and (path.name == "manifest.json" or path.name.endswith(suffixes))
        ):
            try:
                path.unlink()
            except OSError:
                pass  # another process may hold it; it is unreferenced and harmless
