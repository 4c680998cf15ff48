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

__all__ = ["CompilerUnavailableError", "find_c_compiler", "compile_shared_library"]


def find_c_compiler() -> str | None:
    """Path of the C compiler for compiled evaluation (``gcc``, else ``cc``, on ``PATH``), or None."""
    for candidate in ("gcc", "cc"):
        path = shutil.which(candidate)
        if path is not None:
            return path
    return None


def compile_shared_library(function, target: Path) -> Path:
    """Generate C for ``function`` and compile it into the shared library ``target``.

    The library is built in a temporary directory next to ``target`` and moved into place
    with :func:`os.replace`, so a reader never sees a half-written file.

    Parameters
    ----------
    function : casadi.Function
        The function to generate code for (its name is the C symbol).
    target : pathlib.Path
        Where to put the shared library.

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
        generator = casadi.CodeGenerator(c_name, {"with_header": False, "casadi_real": "double"})
        generator.add(function)
        generator.generate(build + os.sep)
        library = Path(build) / target.name
        command = [compiler, "-O2", "-shared", "-fPIC", "-o", str(library), str(Path(build) / c_name), "-lm"]
        try:
            subprocess.run(command, check=True, capture_output=True, text=True)
        except subprocess.CalledProcessError as exc:
            raise CacheError(
                f"compiling {function.name()} failed (exit status {exc.returncode}): {' '.join(command)}\n{exc.stderr}"
            ) from exc
        os.replace(library, target)
    return target
