"""The output of a sweep on disk: checks before any work, one sweep per output, the finished file.

* :func:`check_output_path` refuses, before any work, an output that cannot be written (a parent
  that is a file, a read-only or pseudo file system such as ``/proc``, no permission), with the
  reason in one line.
* :class:`OutputLock` (``filelock``) lets one sweep at a time work on an output: a second one is
  refused with a message naming the first (pid, host, start time).
* :func:`finished_output` trusts an existing output only if its fingerprint is this sweep's and
  its content matches its recorded ``content_sha256``.
"""

from __future__ import annotations

import os
from pathlib import Path

from flexred.errors import SweepBusyError, SweepMismatchError
from flexred.output import OutputError, check_writable_directory, lock_path_for
from flexred.output import OutputLock as _Lock
from flexred.reduction.sweep.netcdf import content_digest, read_fingerprint
from flexred.reduction.sweep.store import ChunkStore, partial_dir_for, remove_stale_temporaries

__all__ = [
    "SweepBusyError",
    "OutputError",
    "OutputLock",
    "check_output_path",
    "check_writable_directory",
    "finished_output",
    "lock_path_for",
    "open_store",
]


def check_output_path(out: str | os.PathLike) -> Path:
    """Check, before any work, that the sweep can write ``out`` and its sidecar files.

    Raises
    ------
    OutputError
        ``out`` is a directory, or its directory cannot hold new files.
    """
    out = Path(out)
    if out.is_dir():
        raise OutputError(
            f"cannot write the sweep output {str(out)!r}: it is a directory; give a file name such as r.nc"
        )
    check_writable_directory(out.parent if str(out.parent) else Path("."), f"the sweep output {str(out)!r}")
    return out


class OutputLock(_Lock):
    """The lock of one sweep output (:class:`flexred.output.OutputLock`): ``.<name>.lock`` beside
    it, the holder in ``.<name>.lock.owner``; a second sweep gets :class:`SweepBusyError`."""

    def __init__(self, out: str | os.PathLike):
        super().__init__(
            out,
            busy="another sweep is working on",
            advice="wait for it to finish, or choose another --out",
            error=SweepBusyError,
        )


def finished_output(out: str | os.PathLike, fingerprint: str, description: str) -> bool:
    """Whether ``out`` already holds the sweep with ``fingerprint``, content checked (False: absent).

    Raises
    ------
    SweepMismatchError
        ``out`` exists and is not this sweep's file, or its content does not match its recorded
        ``content_sha256`` (damaged or altered).
    """
    out_path = Path(out)
    if not out_path.exists():
        return False
    existing = read_fingerprint(out_path)
    if existing != fingerprint:
        what = (
            "is not a flexred sweep file"
            if existing is None
            else f"belongs to a different sweep (fingerprint {existing})"
        )
        raise SweepMismatchError(
            f"output file {str(out_path)!r} exists and {what}; this sweep ({description}) has fingerprint "
            f"{fingerprint}. Choose another --out or remove the file"
        )
    try:
        recorded, actual = content_digest(out_path)
    except (OSError, RuntimeError, ValueError) as exc:
        recorded, actual = "", f"unreadable: {exc}"
    if recorded != actual:
        why = "records no content_sha256" if recorded is None else "does not match its recorded content_sha256"
        raise SweepMismatchError(
            f"output file {str(out_path)!r} has this sweep's fingerprint but its content {why} (damaged or altered); "
            "remove it to compute the sweep again, or choose another --out"
        )
    if partial_dir_for(out_path).exists():  # killed after the final replace, before the clean-up
        ChunkStore(partial_dir_for(out_path)).remove()
    return True


def open_store(out: str | os.PathLike, fingerprint: str, description: str, chunk_size: int, n_configs: int,
               report=None):  # fmt: skip
    """Open (or start) the chunk store of ``out``; returns ``(store, chunk_size, done chunk ids)``.

    A resumed sweep keeps the chunk size it started with (from the manifest); damaged chunks are
    reported (``report``, one line each) and left out of the done ones.
    """
    import math

    store = ChunkStore(partial_dir_for(out), report=report)
    manifest = store.open(fingerprint, {"description": description, "chunk_size": chunk_size, "n_configs": n_configs})
    store.remove_temporary_files()
    remove_stale_temporaries(out)
    chunk_size = int(manifest["chunk_size"])
    return store, chunk_size, store.done_chunks(math.ceil(n_configs / chunk_size))
