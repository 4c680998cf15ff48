"""Output paths of the subcommands, checked before any work (private).

A subcommand that computes for a minute and then cannot write its result wastes the minute and,
before these checks, ended in a raw traceback. :func:`check_output_file` and
:func:`check_output_dir` raise :class:`~flexred.models.errors.FlexredValueError` (bad input, exit
status 2) naming the option and the path; they probe the directory that will receive the output by
creating and removing a temporary file in it, which also catches what permission bits do not show
(``/proc``, a read-only file system, a root-owned directory for a normal user). :func:`write_failed`
formats a failure while writing (disk full, a directory removed meanwhile: failed work, exit status 1).
"""

from __future__ import annotations

import os
import tempfile
from pathlib import Path

from flexred.models.errors import FlexredValueError

__all__ = ["check_output_dir", "check_output_file", "write_failed"]


def _nearest_existing(path: Path) -> Path:
    probe = path
    while not probe.exists() and probe.parent != probe:
        probe = probe.parent
    return probe


def _probe_directory(directory: Path, option: str, path: Path) -> None:
    """Create and remove a temporary file in ``directory`` (which exists)."""
    if not directory.is_dir():
        raise FlexredValueError(
            f"{option} {str(path)!r}: {str(directory)!r} is not a directory (allowed: a path in a writable directory)"
        )
    try:
        handle, temporary = tempfile.mkstemp(prefix=".flexred-probe-", dir=directory)
    except OSError as exc:
        raise FlexredValueError(
            f"{option} {str(path)!r}: cannot write in {str(directory)!r} ({exc.strerror or exc}); "
            "allowed: a path in a writable directory"
        ) from None
    os.close(handle)
    os.unlink(temporary)


def check_output_file(path, option: str, *, suffix: str | None = None) -> Path:
    """Check that ``path`` can be written as a file (its directory may still have to be created).

    Parameters
    ----------
    path : path-like
        The output file.
    option : str
        The option that gave it (``"--csv"``), for the message.
    suffix : str, optional
        Required suffix, e.g. ``".png"`` (case-insensitive).

    Returns
    -------
    pathlib.Path

    Raises
    ------
    FlexredValueError
        Empty path, an existing directory, a wrong suffix, a parent that is a file, or a directory
        in which nothing can be created.
    """
    if path is None or str(path).strip() == "":
        raise FlexredValueError(f"{option}: got an empty path (allowed: a file path)")
    path = Path(path)
    if path.is_dir():
        raise FlexredValueError(f"{option} {str(path)!r} is a directory (allowed: a file path)")
    if suffix is not None and path.suffix.lower() != suffix:
        raise FlexredValueError(f"{option} {str(path)!r}: the file name must end in {suffix}")
    if path.exists() and not os.access(path, os.W_OK):
        raise FlexredValueError(f"{option} {str(path)!r} exists and is not writable (allowed: a writable file path)")
    parent = path.parent if str(path.parent) else Path(".")
    _probe_directory(_nearest_existing(parent), option, path)
    return path


def check_output_dir(path, option: str) -> Path:
    """Check that ``path`` is, or can be created as, a directory in which files can be written.

    Raises
    ------
    FlexredValueError
        Empty path, an existing file, a file among its parents, or no permission to create or write.
    """
    if path is None or str(path).strip() == "":
        raise FlexredValueError(f"{option}: got an empty path (allowed: a directory path)")
    path = Path(path)
    if path.exists() and not path.is_dir():
        raise FlexredValueError(f"{option} {str(path)!r} is an existing file (allowed: a directory path)")
    _probe_directory(_nearest_existing(path), option, path)
    return path


def write_failed(command: str, option: str, path, exc: OSError) -> str:
    """One line for an OSError while writing ``path`` (failed work: the caller exits with status 1)."""
    return f"flexred {command}: error: {option} {str(path)!r}: writing failed: {exc.strerror or exc}"
