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

import errno
import json
import os
import socket
import time
from pathlib import Path

from flexred.models.errors import FlexredError, SweepMismatchError
from flexred.reduction.sweep_netcdf import content_digest, read_fingerprint
from flexred.reduction.sweep_store import ChunkStore, partial_dir_for, remove_stale_temporaries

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


class SweepBusyError(FlexredError, RuntimeError):
    """Another sweep is working on the same output."""


class OutputError(FlexredError, OSError):
    """The output cannot be written (one line: what, where and why)."""

    def __str__(self) -> str:
        return str(self.args[0]) if self.args else "output error"


def lock_path_for(out: str | os.PathLike) -> Path:
    """The lock file ``.<name>.lock`` beside the output."""
    out = Path(out)
    return out.with_name(f".{out.name}.lock")


def _owner_path(out: Path) -> Path:
    return out.with_name(f".{out.name}.lock.owner")


def _explain(exc: OSError) -> str:
    reasons = {
        errno.EROFS: "read-only file system",
        errno.EACCES: "permission denied",
        errno.EPERM: "operation not permitted",
        errno.ENOSPC: "no space left on device",
        errno.ENOTDIR: "a parent is not a directory",
        errno.ENOENT: "no such file or directory (a pseudo file system such as /proc or /sys cannot hold files)",
        errno.EDQUOT: "disk quota exceeded",
    }
    return reasons.get(exc.errno, exc.strerror or str(exc))


def check_writable_directory(directory: Path, what: str) -> None:
    """Create ``directory`` (with parents) if needed and check that a file can be created in it.

    Raises
    ------
    OutputError
        A parent is a file, the file system is read-only or does not hold files, no permission.
    """
    for parent in (directory, *directory.parents):
        if parent.exists():
            if not parent.is_dir():
                raise OutputError(f"cannot write {what}: {str(parent)!r} is a file, not a directory")
            break
    try:
        directory.mkdir(parents=True, exist_ok=True)
        probe = directory / f".flexred-probe.{socket.gethostname()}.{os.getpid()}.tmp"
        with open(probe, "wb"):
            pass
        probe.unlink()
    except OSError as exc:
        raise OutputError(f"cannot write {what} in {str(directory)!r}: {_explain(exc)}") from exc


def check_output_path(out: str | os.PathLike) -> Path:
    """Check, before any work, that the sweep can write ``out`` and its sidecar files.

    Raises
    ------
    OutputError
        ``out`` is a directory, or its directory cannot hold new files.
    """
    out = Path(out)
    if out.is_dir():
        raise OutputError(f"cannot write the sweep output {str(out)!r}: it is a directory; give a file name such as r.nc")
    check_writable_directory(out.parent if str(out.parent) else Path("."), f"the sweep output {str(out)!r}")
    return out


class OutputLock:
    """An exclusive lock on one output (``.<name>.lock``), with the holder's pid, host and start
    time in ``.<name>.lock.owner``; released when the process ends, however it ends.

    Raises
    ------
    SweepBusyError
        (on entering) another process holds the lock; the message names it.
    OutputError
        The lock file cannot be created.
    """

    def __init__(self, out: str | os.PathLike):
        from filelock import FileLock

        self.out = Path(out)
        self._lock = FileLock(str(lock_path_for(self.out)), timeout=0)
        self._owner = _owner_path(self.out)

    def __enter__(self) -> "OutputLock":
        from filelock import Timeout

        try:
            self._lock.acquire()
        except Timeout:
            raise SweepBusyError(
                f"another sweep is working on {str(self.out)!r} ({self._holder()}); wait for it to finish, or "
                "choose another --out"
            ) from None
        except OSError as exc:
            raise OutputError(f"cannot create the lock file of {str(self.out)!r}: {_explain(exc)}") from exc
        info = {"pid": os.getpid(), "host": socket.gethostname(), "started": time.strftime("%Y-%m-%d %H:%M:%S %Z")}
        try:
            self._owner.write_text(json.dumps(info))
        except OSError:
            pass  # only for the message of a second sweep
        return self

    def _holder(self) -> str:
        try:
            info = json.loads(self._owner.read_text())
            return f"pid {info['pid']} on {info['host']}, started {info['started']}"
        except (OSError, ValueError, KeyError, TypeError):
            return "holder unknown"

    def __exit__(self, *exc) -> None:
        self._owner.unlink(missing_ok=True)
        self._lock.release()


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
        what = "is not a flexred sweep file" if existing is None else f"belongs to a different sweep (fingerprint {existing})"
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
