"""Compile a casadi Function into a shared library (casadi ``CodeGenerator`` + the system C compiler).

No sympy here: checking for and running the compiler is cheap and needed on warm paths.
"""

from __future__ import annotations

import os
import shutil
import subprocess
import tempfile
from pathlib import Path

import casadi

from flexred.errors import CacheError, CompilerUnavailableError

__all__ = ["CompilerUnavailableError", "find_c_compiler", "c_source", "COMPILE_FLAGS", "compile_shared_library"]

#: Flags of every compilation (also part of the key of a cached library, :mod:`flexred.codegen.library_cache`).
COMPILE_FLAGS = ("-O2", "-shared", "-fPIC")


def find_c_compiler() -> str | None:
    """Path of the C compiler for compiled evaluation (``gcc``, else ``cc``, on ``PATH``), or None."""
    for candidate in ("gcc", "cc"):
        path = shutil.which(candidate)
        if path is not None:
            return path
    return None


def c_source(function) -> str:
    """The C source casadi's ``CodeGenerator`` writes for ``function`` (what
    :func:`compile_shared_library` compiles; a deterministic function of ``function``'s content)."""
    c_name = f"{function.name()}.c"
    generator = casadi.CodeGenerator(c_name, {"with_header": False, "casadi_real": "double"})
    generator.add(function)
    with tempfile.TemporaryDirectory(prefix="flexred-c-") as directory:
        generator.generate(directory + os.sep)
        return (Path(directory) / c_name).read_text(encoding="utf-8")


def compile_shared_library(function, target: Path, *, source: str | None = None) -> Path:
    """Generate C for ``function`` and compile it into the shared library ``target``.

    The library is built in a temporary directory next to ``target`` and moved into place
    with :func:`os.replace`, so a reader never sees a half-written file. The compiler runs in
    that directory on relative file names, so the same source gives the same bytes.

    Parameters
    ----------
    function : casadi.Function
        The function to generate code for (its name is the C symbol).
    target : pathlib.Path
        Where to put the shared library.
    source : str, optional
        The C source to compile (default :func:`c_source` of ``function``), e.g. the source
        whose hash keys a cached library.

    Returns
    -------
    pathlib.Path
        ``target``.

    Raises
    ------
    CompilerUnavailableError
        No C compiler (``gcc`` or ``cc``) on ``PATH``.
    CacheError
        The compiler failed (its output is in the message).
    """
    compiler = find_c_compiler()
    if compiler is None:
        raise CompilerUnavailableError(
            "no C compiler found on PATH (looked for 'gcc' and 'cc'); compiled C evaluation "
            "(backend 'casadi-c') is unavailable, use backend 'casadi' or 'numpy'"
        )
    target = Path(target)
    target.parent.mkdir(parents=True, exist_ok=True)
    with tempfile.TemporaryDirectory(dir=target.parent, prefix=".build-") as build:
        c_name = f"{function.name()}.c"
        (Path(build) / c_name).write_text(c_source(function) if source is None else source, encoding="utf-8")
        library = Path(build) / target.name
        command = [compiler, *COMPILE_FLAGS, "-o", target.name, c_name, "-lm"]
        try:
            subprocess.run(command, check=True, capture_output=True, text=True, cwd=build)
        except subprocess.CalledProcessError as exc:
            raise CacheError(
                f"compiling {function.name()} failed (exit status {exc.returncode}): {' '.join(command)}\n{exc.stderr}"
            ) from exc
        os.replace(library, target)
    return target
