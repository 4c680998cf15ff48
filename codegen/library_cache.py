"""Compiled casadi Functions, cached on disk with the trust checks of the codegen entries.

The nonlinear plant's right-hand side (:func:`flexred.models.nonlinear.nonlinear_plant`) is
compiled to C once and loaded from here by every later construction, in any process.

Layout, in the cache directory of the codegen entries (:func:`flexred.codegen.cache.resolve_cache_dir`:
``$FLEXRED_CACHE_DIR`` or the platform's user cache directory)::

    <cache>/compiled-functions/<key>/manifest.json    metadata, SHA-256 of the library and of the metadata
    <cache>/compiled-functions/<key>/<key>.so         the compiled library
    <cache>/compiled-functions/<key>/.build.lock      taken by the process that compiles (filelock)

``key`` (24 hex digits) hashes the C source casadi generates for the function
(:func:`flexred.codegen.compiler.c_source`: every instruction and constant of the function, its name
and its sparsity), the compiler flags, the casadi version, the platform and :data:`LIBRARY_FORMAT`,
so a changed function gets a new entry and identical functions (of any plant) share one.

Trust, as for the codegen entries (``docs/cache.md``): the cache directory and the directories
above it pass :func:`~flexred.codegen.cache.check_trusted` (``ancestors=True``); the
``compiled-functions`` and entry directories, the manifest and the library must belong to the
current user and not be writable by group or others, or :class:`~flexred.models.errors.CacheError`
refuses the entry (it is not rebuilt in place). The library is loaded only when the manifest
parses, its metadata matches its checksum, it is for this key and source, the library's SHA-256
matches the manifest's, and the loaded function has the original's name, inputs and outputs.
A missing or damaged manifest or library, or a library that fails to load or to match, is
compiled again (never loaded as it is). The checksums detect damage, not tampering.

Concurrent builders: the compiling process holds an exclusive lock on the entry's ``.build.lock``;
a second process waits for it, then finds the entry complete and loads it without compiling. The
library is compiled in a temporary directory of the entry and moved into place with
:func:`os.replace`, and the manifest, written last, is replaced atomically too, so a reader sees
either no entry or a complete one. A library already loaded by a process stays valid when the
file is replaced (a new file, never rewritten in place).

Examples
--------
>>> import casadi                                                        # doctest: +SKIP
>>> x = casadi.SX.sym("x", 2)                                            # doctest: +SKIP
>>> cached = compiled_function(casadi.Function("f", [x], [casadi.sin(x)]))   # doctest: +SKIP
>>> cached.status, cached.function(0.5)                                  # doctest: +SKIP
('new', DM([0.479426, 0.479426]))
"""

from __future__ import annotations

import hashlib
import json
import os
import platform
import sys
from dataclasses import dataclass
from pathlib import Path

import casadi

from flexred.models.errors import CacheError, FlexredTypeError
from flexred.output import sha256_file

__all__ = ["LIBRARY_FORMAT", "LIBRARY_DIRECTORY", "LIBRARY_STATUSES", "CompiledFunction", "library_key",
           "compiled_function"]  # fmt: skip

#: Format of an entry (part of the key).
LIBRARY_FORMAT = 1
#: The directory of the compiled functions' entries in the cache directory (not an identifier, so
#: it cannot be the name of a codegen model's directory).
LIBRARY_DIRECTORY = "compiled-functions"
#: Values of :attr:`CompiledFunction.status`.
LIBRARY_STATUSES = ("new", "unchanged", "repaired")
#: Most seconds a process waits for another one that compiles the same entry.
LOCK_TIMEOUT_S = 600.0
_KEY_LENGTH = 24


@dataclass(frozen=True)
class CompiledFunction:
    """A casadi Function compiled to C and loaded from the cache.

    Attributes
    ----------
    function : casadi.Function
        The loaded library (``casadi.external``), with casadi's finite differences enabled for
        its derivatives (the library holds the function only, no derivative code).
    path : pathlib.Path
        The library file.
    key : str
        The entry's key (:func:`library_key`).
    status : str
        ``"new"`` (no entry: compiled now), ``"unchanged"`` (loaded as it was; nothing compiled),
        ``"repaired"`` (an entry was there but its manifest or library was missing, damaged or
        did not load: compiled again).
    """

    function: casadi.Function
    path: Path
    key: str
    status: str


def library_key(source: str) -> str:
    """The key of the compiled ``source`` (C text): see the module docstring."""
    from .compiler import COMPILE_FLAGS

    digest = hashlib.sha256(source.encode("utf-8")).hexdigest()
    text = (f"c_source={digest}|flags={' '.join(COMPILE_FLAGS)}|casadi={casadi.__version__}|"
            f"platform={sys.platform}-{platform.machine()}|format={LIBRARY_FORMAT}")  # fmt: skip
    return hashlib.sha256(text.encode()).hexdigest()[:_KEY_LENGTH]


def _signature(function: casadi.Function) -> dict:
    """Name, inputs and outputs (names, shapes, nonzeros) of ``function``, as the manifest records them."""
    return {
        "function_name": function.name(),
        "inputs": [
            [function.name_in(i), list(function.size_in(i)), function.nnz_in(i)] for i in range(function.n_in())
        ],
        "outputs": [
            [function.name_out(i), list(function.size_out(i)), function.nnz_out(i)] for i in range(function.n_out())
        ],  # fmt: skip
    }


def _manifest(function: casadi.Function, key: str, source: str, library: Path) -> dict:
    from .cache import metadata_digest

    manifest = {
        "format": LIBRARY_FORMAT,
        "kind": "compiled-function",
        "key": key,
        "c_source_sha256": hashlib.sha256(source.encode("utf-8")).hexdigest(),
        "casadi_version": casadi.__version__,
        "platform": f"{sys.platform}-{platform.machine()}",
        **_signature(function),
        "artefacts": {},
    }
    manifest["metadata_sha256"] = metadata_digest(manifest)
    manifest["artefacts"]["library"] = {"file": library.name, "sha256": sha256_file(library)}
    return manifest


def _load(directory: Path, key: str, function: casadi.Function, source: str) -> tuple[casadi.Function | None, bool]:
    """The entry's library, verified and loaded, or None; and whether an entry (a manifest) was there.

    Raises
    ------
    CacheError
        The entry directory, the manifest or the library fails
        :func:`~flexred.codegen.cache.check_trusted`.
    """
    from .cache import metadata_digest, check_trusted

    manifest_path = directory / "manifest.json"
    for trusted in (directory.parent, directory, manifest_path):
        check_trusted(trusted)
    if not manifest_path.exists():
        return None, False
    try:
        manifest = json.loads(manifest_path.read_text(encoding="utf-8"))
    except (OSError, ValueError, UnicodeDecodeError):
        return None, True
    wanted = {"format": LIBRARY_FORMAT, "kind": "compiled-function", "key": key,
              "c_source_sha256": hashlib.sha256(source.encode("utf-8")).hexdigest(), **_signature(function)}  # fmt: skip
    if (
        not isinstance(manifest, dict)
        or any(manifest.get(k) != v for k, v in wanted.items())
        or manifest.get("metadata_sha256") != metadata_digest(manifest)
    ):
        return None, True
    record = manifest.get("artefacts", {}).get("library")
    if not isinstance(record, dict) or record.get("file") != f"{key}.so":
        return None, True
    library = directory / record["file"]
    check_trusted(library)
    try:
        if not library.is_file() or sha256_file(library) != record.get("sha256"):
            return None, True
        loaded = casadi.external(function.name(), str(library), {"enable_fd": True})
    except (OSError, RuntimeError):
        return None, True
    if _signature(loaded) != _signature(function):
        return None, True
    return loaded, True


def compiled_function(function: casadi.Function, cache_dir: str | os.PathLike | None = None) -> CompiledFunction:
    """``function`` compiled to C, from the cache when a valid entry exists (see the module docstring).

    Parameters
    ----------
    function : casadi.Function
        The function (SX or MX, anything casadi generates C for); its name is the C symbol.
    cache_dir : path-like, optional
        Cache directory (default :func:`~flexred.codegen.cache.resolve_cache_dir`:
        ``$FLEXRED_CACHE_DIR`` or the platform's user cache directory).

    Returns
    -------
    CompiledFunction

    Raises
    ------
    FlexredTypeError
        ``function`` is not a casadi Function.
    CompilerUnavailableError
        The entry must be compiled and no C compiler is on ``PATH``.
    CacheError
        A cache path fails the trust checks, the entry cannot be written, the compiler fails,
        or the library just compiled does not load.
    """
    from filelock import FileLock, Timeout

    from . import compiler
    from .cache import prepare_entry_dir, resolve_cache_dir

    if not isinstance(function, casadi.Function):
        raise FlexredTypeError(
            f"function={function!r} has type {type(function).__name__}; a casadi.Function is required"
        )
    source = compiler.c_source(function)
    key = library_key(source)
    directory = resolve_cache_dir(cache_dir) / LIBRARY_DIRECTORY / key
    library = directory / f"{key}.so"
    loaded, existed = _load(directory, key, function, source)
    if loaded is not None:
        return CompiledFunction(function=loaded, path=library, key=key, status="unchanged")
    if compiler.find_c_compiler() is None:
        raise compiler.CompilerUnavailableError(
            f"no C compiler found on PATH (looked for 'gcc' and 'cc') to compile {function.name()!r} into {library}"
        )
    prepare_entry_dir(directory)
    try:
        with FileLock(str(directory / ".build.lock"), timeout=LOCK_TIMEOUT_S):
            loaded, existed_now = _load(directory, key, function, source)  # built by another process meanwhile?
            if loaded is not None:
                return CompiledFunction(function=loaded, path=library, key=key, status="unchanged")
            existed = existed or existed_now
            compiler.compile_shared_library(function, library, source=source)
            os.chmod(library, 0o755)  # as the codegen entries' libraries, whatever the umask
            from .cache import atomic_write

            manifest = _manifest(function, key, source, library)
            atomic_write(directory / "manifest.json", json.dumps(manifest, indent=1).encode("utf-8"))
            loaded, _ = _load(directory, key, function, source)
    except Timeout:
        raise CacheError(
            f"another process has held the build lock {directory / '.build.lock'} for {LOCK_TIMEOUT_S:.0f} s; "
            "wait for it, or remove the lock file if no flexred process is running"
        ) from None
    except OSError as exc:
        raise CacheError(f"cannot write the compiled library's cache entry {directory}: {exc}") from exc
    if loaded is None:
        raise CacheError(f"the library just compiled, {library}, does not load as {function.name()!r} with its "
                         "inputs and outputs")  # fmt: skip
    return CompiledFunction(function=loaded, path=library, key=key, status="repaired" if existed else "new")
