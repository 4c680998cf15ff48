"""flexred code generation: casadi functions for configuration-dependent M(θ), K(θ).

The symbolic models of :mod:`flexred.models.manipulator.symbolic` are translated into a casadi SX
Function, compiled C and vectorized numpy code (:mod:`flexred.codegen.generate`), cached on disk
(:mod:`flexred.codegen.cache`) and evaluated over many configurations (:mod:`flexred.codegen.evaluate`).

Examples
--------
>>> import numpy as np; from flexred import codegen                                   # doctest: +SKIP
>>> model = codegen.load("full13")                                 # doctest: +SKIP
>>> M, K = model.M_K_batch(np.zeros((100, 3)), params)             # doctest: +SKIP
>>> M.shape                                                        # doctest: +SKIP
(100, 13, 13)
"""

from __future__ import annotations

import os

from flexred.errors import CacheError, FlexredValueError

from .evaluate import AUTO_PREFERENCE, BACKENDS, KIND_OF_BACKEND, GeneratedModel, check_backend

__all__ = [
    "MODEL_NAMES",
    "BACKENDS",
    "AUTO_PREFERENCE",
    "GeneratedModel",
    "load",
    "from_symbolic",
    "load_arm",
    "symbolic_model",
    "source_hash",
]

#: Names of the manipulator models provided by :func:`flexred.models.manipulator.symbolic.symbolic_model`.
MODEL_NAMES = ("full13", "tangential", "radial", "coupled")


def _check_name(name: str) -> str:
    if name not in MODEL_NAMES:
        raise FlexredValueError(f"name = {name!r} is not a manipulator model; allowed: {', '.join(MODEL_NAMES)}")
    return name


def symbolic_model(name: str):
    """The symbolic model ``name`` (:func:`flexred.models.manipulator.symbolic.symbolic_model`, cached there)."""
    from flexred.models.manipulator.symbolic import symbolic_model as derive

    return derive(_check_name(name))


def source_hash(name: str, cache_dir: str | os.PathLike | None = None, *, write: bool = True) -> str:
    """``source_hash`` of model ``name`` without deriving it.

    Equal to ``symbolic_model(name).source_hash``
    (:func:`flexred.models.manipulator.symbolic.source_hash` of
    :func:`~flexred.models.manipulator.energies.default_energies`). Computing it costs building the
    energies (sympy), not the derivation; while the sources of :mod:`flexred.models.manipulator` are
    unchanged it is taken from a memo in the cache directory
    (:func:`flexred.codegen.cache.remembered_source_hash`), so a warm :func:`load` imports no sympy.
    """
    from .cache import remembered_source_hash

    def compute() -> str:
        from flexred.models.manipulator import symbolic
        from flexred.models.manipulator.energies import default_energies

        return symbolic.source_hash(default_energies(), name)

    return remembered_source_hash(_check_name(name), compute, cache_dir, write=write)


def _wanted_kinds(backend: str) -> tuple[str, ...]:
    if backend == "auto":
        return tuple(KIND_OF_BACKEND[b] for b in AUTO_PREFERENCE)
    return (KIND_OF_BACKEND[backend],)


def _assemble(entry, backend: str, report) -> GeneratedModel:
    """Load the artefact of ``backend`` (or the first available for "auto") from a verified entry."""
    candidates = AUTO_PREFERENCE if backend == "auto" else (backend,)
    for candidate in candidates:
        kind = KIND_OF_BACKEND[candidate]
        if kind in entry.paths:
            return GeneratedModel.from_cache(entry.manifest, candidate, entry.paths[kind], cache_report=report)
    raise CacheError(f"the cache entry of {entry.name!r} in {entry.directory} has no artefact for backend {backend!r}")


def _load(get_model, name: str, current_hash: str, backend: str, cache_dir, compile: bool) -> GeneratedModel:
    from .cache import CacheReport, ensure_entry, read_entry, read_latest, record_latest

    check_backend(backend)
    if backend == "casadi-c":
        compile = True
    entry = read_entry(name, current_hash, cache_dir)
    wanted = _wanted_kinds(backend)
    needs_build = entry is None or not any(kind in entry.paths for kind in wanted)
    if not needs_build and backend == "auto" and compile and "library" not in entry.paths:
        from .compiler import find_c_compiler

        needs_build = find_c_compiler() is not None  # "auto" prefers compiled C: build it if possible
    if not needs_build:
        latest = read_latest(name, cache_dir)
        report = CacheReport(
            status="unchanged",
            key=entry.key,
            source_hash=entry.source_hash,
            previous_hash=latest.source_hash if latest is not None else None,
            rebuilt=(),
            directory=str(entry.directory),
        )
        try:
            model = _assemble(entry, backend, report)
        except CacheError:
            needs_build = True  # corrupt although its checksum matches: never trusted, rebuilt below
        else:
            if latest is None or latest.source_hash != current_hash:
                try:
                    record_latest(name, current_hash, cache_dir)
                except CacheError:
                    pass  # only a record for reports; a read-only cache still loads its valid entries
            return model
    # ensure_entry loads every artefact it keeps, so whatever failed above is rebuilt
    ensured = ensure_entry(get_model(), cache_dir, compile=compile)
    if backend == "casadi-c" and "library" not in ensured.entry.paths:
        raise CacheError(f"backend 'casadi-c' is unavailable for {name!r}: {ensured.compile_error}")
    return _assemble(ensured.entry, backend, ensured.cache_report())


def load(
    name: str,
    backend: str = "auto",
    *,
    cache_dir: str | os.PathLike | None = None,
    compile: bool = True,
) -> GeneratedModel:
    """Load the generated ``M(θ, p)``, ``K(θ, p)`` of a manipulator model, generating it if needed.

    Parameters
    ----------
    name : {"full13", "tangential", "radial", "coupled"}
        Model name (see :func:`flexred.models.manipulator.symbolic.symbolic_model`).
    backend : {"auto", "casadi-c", "casadi", "numpy"}
        Evaluation back end; ``"auto"`` takes the first available of
        :data:`~flexred.codegen.evaluate.AUTO_PREFERENCE` (compiled C when a C compiler exists).
    cache_dir : path-like, optional
        Cache directory (default: ``$FLEXRED_CACHE_DIR`` or the user cache directory).
    compile : bool
        Whether a missing compiled library may be built (for ``"auto"``); ``"casadi-c"``
        always compiles.

    Returns
    -------
    GeneratedModel
        Its :attr:`~GeneratedModel.cache_status` says whether the cache entry was ``"new"``,
        ``"changed"``, ``"unchanged"`` or ``"repaired"`` (:class:`flexred.codegen.cache.CacheReport`,
        with the key and hashes, is :attr:`~GeneratedModel.cache_report`). Variants of a model
        (other energies, same name) have their own entries, so alternating between them
        rebuilds nothing.

    Raises
    ------
    FlexredValueError
        Unknown model name or backend.
    CacheError
        The cache cannot be written, or ``"casadi-c"`` was asked for without a C compiler.
    """
    _check_name(name)
    current = source_hash(name, cache_dir)

    def derive():
        model = symbolic_model(name)
        if model.source_hash != current:  # the memo was wrong (edited by hand?): correct it
            from .cache import remember_source_hash

            remember_source_hash(name, model.source_hash, cache_dir)
        return model

    return _load(derive, name, current, backend, cache_dir, compile)


def from_symbolic(
    model,
    backend: str = "auto",
    *,
    cache_dir: str | os.PathLike | None = None,
    compile: bool = True,
) -> GeneratedModel:
    """Like :func:`load`, for a given :class:`~flexred.models.manipulator.symbolic.SymbolicModel`.

    Raises
    ------
    FlexredTypeError
        ``model`` is not a SymbolicModel.
    """
    from flexred.errors import FlexredTypeError
    from flexred.models.manipulator.symbolic import SymbolicModel

    if not isinstance(model, SymbolicModel):
        raise FlexredTypeError(f"model = {model!r} is a {type(model).__name__}, expected a SymbolicModel")
    return _load(lambda: model, model.name, model.source_hash, backend, cache_dir, compile)


def load_arm(arm, backend: str = "auto", *, cache_dir: str | os.PathLike | None = None, compile: bool = True):
    """The generated, cached, batched evaluator of an :class:`~flexred.models.arm.ArmModel`
    (:func:`flexred.codegen.arm.load_arm`), keyed by the arm's own ``source_hash``."""
    from .arm import load_arm as _load_arm

    return _load_arm(arm, backend, cache_dir=cache_dir, compile=compile)
