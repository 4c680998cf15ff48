"""The output layer: every file a flexred command writes goes through this module.

What it guarantees, for every command (``sweep``, ``lpv``, ``closedloop``, ``reproduce``,
``compare``; the code cache of :mod:`flexred.codegen.cache` keeps its own module with the same
rules):

* **Checks before work.** :func:`check_output_file`, :func:`check_output_dir` (bad input:
  :class:`~flexred.errors.FlexredValueError`) and :func:`check_writable_directory`
  (:class:`OutputError`) refuse a path that cannot be written (a parent that is a file, a
  read-only or pseudo file system such as ``/proc``, no permission) by creating and removing a
  probe file, so a command never computes for a minute and then fails to write.
* **One writer per output.** :class:`OutputLock` takes an exclusive lock (``filelock``) on one
  output file (``.<name>.lock`` beside it) or output directory (``.flexred.lock`` inside it); a
  second process is refused with a message naming the first (pid, host, start time).
* **Unique temporaries, atomic replace.** :func:`atomic_path` yields a fresh temporary name
  ``.<name>.<host>.<pid>.t<random>.tmp[.<ext>]`` beside the target (created exclusively, so it
  never replaces anything), and moves it into place with :func:`os.replace` only after the writer
  returned; on any exception or interrupt the temporary is removed, so nothing half-written is
  ever left under the final name. :func:`atomic_write_bytes`, :func:`atomic_write_text`,
  :func:`atomic_write_json`, :func:`write_netcdf_atomically`, :func:`save_figure`,
  :func:`save_mat`, :func:`save_casadi` and :func:`open_atomic` are the writers built on it.
  :func:`remove_stale_temporaries` deletes temporaries whose writer (on this host) has ended.
* **A record of what flexred wrote.** After writing, a file's name and SHA-256 go into
  ``.flexred-written.json`` in its directory (:func:`record_written`); an existing file is
  replaced only if it is recorded there with its current content (:func:`written_by_flexred`,
  :func:`check_may_replace`). The record carries a digest over itself; a file of that name that
  is not such a record (a user's file) is never overwritten. The record is bookkeeping against
  mistakes, not security: anyone can write a matching record.
* **One-line errors.** A read-only file system, a full disk (``ENOSPC``, or the HDF5 error that
  netCDF4 raises for it), a missing permission become :class:`OutputError` naming the file
  (exit status 1 of the command line).

Set :data:`WRITE_DELAY_ENV` to a number of seconds to make every writer wait that long with its
temporary file written and not yet moved into place (for the interrupt tests).
"""

from __future__ import annotations

import contextlib
import errno
import hashlib
import json
import os
import re
import secrets
import shutil
import socket
import tempfile
import threading
import time
from collections.abc import Callable, Iterator
from pathlib import Path
from typing import NoReturn

from flexred.errors import FlexredValueError, OutputBusyError, OutputError

__all__ = [
    "AtomicFile",
    "OutputBusyError",
    "OutputError",
    "OutputLock",
    "RECORD_NAME",
    "WRITE_DELAY_ENV",
    "append_bytes",
    "as_output_error",
    "atomic_path",
    "atomic_write_bytes",
    "atomic_write_json",
    "atomic_write_text",
    "interrupt_handler",
    "interrupt_noted",
    "noting_interrupts",
    "open_netcdf4_atomically",
    "check_may_replace",
    "check_output_dir",
    "check_output_file",
    "check_record",
    "check_writable_directory",
    "explain",
    "is_stale_temporary",
    "lock_path_for",
    "npz_bytes",
    "open_atomic",
    "record_written",
    "remove_stale_temporaries",
    "save_casadi",
    "save_figure",
    "save_mat",
    "sha256_file",
    "temporary_path",
    "write_failed",
    "write_netcdf_atomically",
    "written_by_flexred",
]

#: environment variable: seconds each writer waits between writing its temporary and the replace
WRITE_DELAY_ENV = "FLEXRED_OUTPUT_WRITE_DELAY"

#: the record of written files, one per directory
RECORD_NAME = ".flexred-written.json"
_RECORD_MARK = "flexred"


# --------------------------------------------------------------------------------------------
# messages


_REASONS = {
    errno.EROFS: "read-only file system",
    errno.EACCES: "permission denied",
    errno.EPERM: "operation not permitted",
    errno.ENOSPC: "no space left on device",
    errno.ENOTDIR: "a parent is not a directory",
    errno.ENOENT: "no such file or directory (a pseudo file system such as /proc or /sys cannot hold files)",
    errno.EDQUOT: "disk quota exceeded",
    errno.EFBIG: "file too large",
}


def explain(exc: BaseException) -> str:
    """A short reason for an OSError (``read-only file system``, ``no space left on device``, ...)."""
    if isinstance(exc, OSError):
        return _REASONS.get(exc.errno, exc.strerror or str(exc))
    return str(exc)


def write_failed(command: str, option: str, path, exc: OSError) -> str:
    """One line for an OSError while writing ``path`` (failed work: the caller exits with status 1)."""
    return f"flexred {command}: error: {option} {str(path)!r}: writing failed: {explain(exc)}"


def _free_bytes(directory: Path) -> int | None:
    try:
        return shutil.disk_usage(directory).free
    except OSError:
        return None


def as_output_error(exc: BaseException, path: Path) -> OutputError | None:
    """The :class:`OutputError` for a failure while writing ``path`` (None: not a write failure)."""
    if isinstance(exc, OutputError):
        return None
    if isinstance(exc, OSError):
        return OutputError(f"cannot write {str(path)!r}: {exc.strerror or explain(exc)}")
    text = str(exc)
    if isinstance(exc, RuntimeError) and text.startswith("NetCDF:"):  # netCDF4/HDF5 hide ENOSPC behind this
        free = _free_bytes(path.parent if str(path.parent) else Path("."))
        why = "No space left on device" if free is not None and free < 16 * 2**20 else "the NetCDF library failed"
        return OutputError(f"cannot write {str(path)!r}: {why} ({' '.join(text.split())})")
    return None


# --------------------------------------------------------------------------------------------
# digests


def sha256_file(path: str | os.PathLike) -> str:
    """Hex SHA-256 of the file at ``path``, read in 1 MiB blocks."""
    digest = hashlib.sha256()
    with open(path, "rb") as handle:
        for block in iter(lambda: handle.read(1 << 20), b""):
            digest.update(block)
    return digest.hexdigest()


# --------------------------------------------------------------------------------------------
# temporary names


def _host() -> str:
    return re.sub(r"[^A-Za-z0-9_-]", "_", socket.gethostname()) or "host"


_TMP_RE = re.compile(r"^\.(?P<name>.+)\.(?P<host>[^.]+)\.(?P<pid>\d+)(?:\.t[0-9a-f]+)?\.tmp(?:\.[A-Za-z0-9]+)?$")


def temporary_path(path: str | os.PathLike, *, keep_suffix: bool = False) -> Path:
    """A fresh, unique temporary file beside ``path``, created empty and exclusively (``O_EXCL``).

    Its name is ``.<name>.<host>.<pid>.t<random>.tmp`` (plus ``path``'s suffix with
    ``keep_suffix``, for libraries that choose the format from the name), so no other file is
    ever replaced and :func:`remove_stale_temporaries` can tell whose it is.
    """
    path = Path(path)
    suffix = path.suffix if keep_suffix else ""
    for _ in range(100):
        candidate = path.with_name(f".{path.name}.{_host()}.{os.getpid()}.t{secrets.token_hex(4)}.tmp{suffix}")
        try:
            handle = os.open(candidate, os.O_WRONLY | os.O_CREAT | os.O_EXCL, 0o600)
        except FileExistsError:
            continue
        os.close(handle)
        return candidate
    raise OutputError(f"cannot create a temporary file beside {str(path)!r}")  # pragma: no cover


def _pid_alive(pid: int) -> bool:
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    except PermissionError:  # exists, owned by someone else
        return True
    try:  # a zombie is dead
        with open(f"/proc/{pid}/stat", encoding="ascii") as fh:
            return fh.read().rsplit(")", 1)[1].split()[0] != "Z"
    except (OSError, IndexError):
        return True


def is_stale_temporary(path: str | os.PathLike) -> bool:
    """Whether ``path`` is a temporary of :func:`temporary_path` left by a process of this host
    that no longer runs."""
    match = _TMP_RE.match(Path(path).name)
    return match is not None and match["host"] == _host() and not _pid_alive(int(match["pid"]))


def remove_stale_temporaries(path: str | os.PathLike) -> int:
    """Delete the temporaries of ``path`` whose writer (on this host) has ended; returns how many.

    Files of live processes, of other hosts and every other file are left alone.
    """
    path = Path(path)
    directory = path.parent if str(path.parent) else Path(".")
    count = 0
    for tmp in directory.glob(f".{glob_escape(path.name)}.*.tmp*"):
        match = _TMP_RE.match(tmp.name)
        if match is not None and match["name"] == path.name and is_stale_temporary(tmp) and tmp.is_file():
            tmp.unlink(missing_ok=True)
            count += 1
    return count


def glob_escape(name: str) -> str:
    """``name`` with the glob metacharacters escaped."""
    return re.sub(r"([*?\[])", r"[\1]", name)


# --------------------------------------------------------------------------------------------
# atomic writers


def _umask_mode() -> int:
    umask = os.umask(0)
    os.umask(umask)
    return 0o666 & ~umask


def _fsync(path: Path) -> None:
    try:
        handle = os.open(path, os.O_RDONLY)
    except OSError:
        return
    try:
        os.fsync(handle)
    except OSError:
        pass
    finally:
        os.close(handle)


class AtomicFile:
    """One file written atomically: a unique temporary beside the target (:attr:`tmp`), moved
    into place by :meth:`commit`, deleted by :meth:`abort`.

    For writers that keep a file open over many calls (the sweep's row-by-row NetCDF file);
    otherwise use :func:`atomic_path`. :meth:`open_netcdf4` opens the temporary with netCDF4.

    Parameters
    ----------
    path : path
        The final file.
    keep_suffix : bool
        Give the temporary ``path``'s suffix too (for libraries that choose the format from it).
    record : bool
        Record ``path`` as written by flexred after the commit.
    """

    def __init__(self, path: str | os.PathLike, *, keep_suffix: bool = False, record: bool = False):
        self.path = Path(path)
        self.record = record
        try:
            self.tmp = temporary_path(self.path, keep_suffix=keep_suffix)
        except OSError as exc:
            raise OutputError(f"cannot write {str(self.path)!r}: {explain(exc)}") from exc
        self.done = False

    def open_netcdf4(self, **kwargs):
        """``netCDF4.Dataset(tmp, "w", **kwargs)``."""
        import netCDF4

        try:
            return netCDF4.Dataset(self.tmp, "w", **kwargs)
        except BaseException as exc:
            self.abort_and_raise(exc)

    def failure(self, exc: BaseException) -> OutputError | None:
        """The one-line :class:`OutputError` for ``exc`` raised while writing (None: not a write failure)."""
        return as_output_error(exc, self.path)

    def commit(self, *, delay: bool = True) -> Path:
        """fsync the temporary, give it the umask's permissions and move it onto the target (and,
        with ``record``, record it: SIGINT and SIGTERM wait until both are done, so an interrupt
        never leaves a replaced file unrecorded)."""
        try:
            seconds = float(os.environ.get(WRITE_DELAY_ENV, "0") or 0) if delay else 0.0
            if seconds > 0:
                time.sleep(seconds)
            if _INTERRUPT_NOTED.is_set():  # a Ctrl-C that Python swallowed somewhere: honoured here
                raise KeyboardInterrupt
            _fsync(self.tmp)
            os.chmod(self.tmp, _umask_mode())
            with _signals_deferred(self.record):
                os.replace(self.tmp, self.path)
                self.done = True
                if self.record:
                    record_written(self.path)
        except BaseException as exc:
            self.abort_and_raise(exc)
        return self.path

    def abort_and_raise(self, exc: BaseException) -> NoReturn:
        """Delete the temporary and raise ``exc`` (called in its ``except`` block), as the one-line
        :class:`OutputError` when it is a write failure (:meth:`failure`)."""
        self.abort()
        translated = self.failure(exc)
        if translated is not None:
            raise translated from exc
        raise exc

    def abort(self) -> None:
        """Delete the temporary (idempotent)."""
        if not self.done:
            with contextlib.suppress(OSError):
                self.tmp.unlink()


#: set by :func:`interrupt_handler` when SIGINT arrives (cleared by :func:`noting_interrupts`)
_INTERRUPT_NOTED = threading.Event()


def interrupt_handler(signum, frame):  # noqa: ARG001 - signal handler signature
    """SIGINT handler of the ``flexred`` commands: note the interrupt, then raise ``KeyboardInterrupt``.

    Python raises the interrupt in whatever code runs when it arrives; where that code cannot
    propagate it (a weakref callback of the import system, a finalizer), Python prints "Exception
    ignored" and the work goes on as if nothing had happened. The note makes the next commit of
    any output file raise it again (:meth:`AtomicFile.commit`), so a command never completes its
    outputs after a Ctrl-C."""
    _INTERRUPT_NOTED.set()
    raise KeyboardInterrupt


def interrupt_noted() -> bool:
    """Whether a SIGINT arrived under :func:`interrupt_handler` since :func:`noting_interrupts` began."""
    return _INTERRUPT_NOTED.is_set()


@contextlib.contextmanager
def noting_interrupts():
    """Run a command with :func:`interrupt_handler` for SIGINT (main thread, where SIGINT has
    Python's default handler: an ignored or custom disposition is left alone)."""
    import signal

    installed = (
        threading.current_thread() is threading.main_thread()
        and signal.getsignal(signal.SIGINT) is signal.default_int_handler
    )
    _INTERRUPT_NOTED.clear()
    if installed:
        signal.signal(signal.SIGINT, interrupt_handler)
    try:
        yield
    finally:
        if installed:
            signal.signal(signal.SIGINT, signal.default_int_handler)
        _INTERRUPT_NOTED.clear()


@contextlib.contextmanager
def _signals_deferred(active: bool = True):
    """Hold SIGINT and SIGTERM back inside the block (main thread): a signal that arrives is
    handled by the previous handler when the block ends. (A Python handler, not a signal mask:
    a process-directed signal would reach another thread, e.g. of the BLAS, despite a mask of the
    main thread, and Python would still raise KeyboardInterrupt in the main thread.)"""
    import signal
    import threading

    if not active or threading.current_thread() is not threading.main_thread():
        yield
        return
    caught: list[int] = []
    previous = {}
    for sig in (signal.SIGINT, signal.SIGTERM):
        try:
            previous[sig] = signal.signal(sig, lambda signum, frame: caught.append(signum))
        except (ValueError, OSError):  # pragma: no cover - not settable here
            pass
    try:
        yield
    finally:
        for sig, old in previous.items():
            signal.signal(sig, old)
        for signum in dict.fromkeys(caught):
            old = previous.get(signum)
            if callable(old):
                old(signum, None)  # default_int_handler raises KeyboardInterrupt
            elif old == signal.SIG_DFL:
                os.kill(os.getpid(), signum)


@contextlib.contextmanager
def atomic_path(path: str | os.PathLike, *, keep_suffix: bool = False, record: bool = False) -> Iterator[Path]:
    """Yield a unique temporary path beside ``path``; when the block ends normally, fsync it,
    give it the permissions an ordinary file gets under the umask and move it onto ``path``
    (:func:`os.replace`); with ``record``, record it as written by flexred.

    On any exception or interrupt the temporary is removed and ``path`` is untouched. An OSError
    (disk full, read-only file system) or the NetCDF library's error for it becomes one
    :class:`OutputError` naming ``path``.
    """
    target = AtomicFile(path, keep_suffix=keep_suffix, record=record)
    try:
        yield target.tmp
    except BaseException as exc:
        target.abort_and_raise(exc)
    target.commit()


@contextlib.contextmanager
def open_netcdf4_atomically(path: str | os.PathLike, *, record: bool = False, **dataset) -> Iterator:
    """A ``netCDF4.Dataset`` opened for writing on a unique temporary of ``path`` (:func:`atomic_path`),
    closed and moved onto ``path`` when the block ends without an exception; keyword arguments go
    to ``netCDF4.Dataset`` (e.g. ``format="NETCDF4"``)."""
    import netCDF4

    with atomic_path(path, record=record) as tmp:
        with netCDF4.Dataset(tmp, "w", **dataset) as nc:
            yield nc


def atomic_write_bytes(path: str | os.PathLike, data: bytes, *, record: bool = False) -> None:
    """Write ``data`` to ``path`` atomically (see :func:`atomic_path`)."""
    with atomic_path(path, record=record) as tmp:
        with open(tmp, "wb") as handle:
            handle.write(data)


def atomic_write_text(path: str | os.PathLike, text: str, *, record: bool = False) -> None:
    """Write ``text`` (UTF-8) to ``path`` atomically (see :func:`atomic_path`)."""
    atomic_write_bytes(path, text.encode("utf-8"), record=record)


def atomic_write_json(path: str | os.PathLike, data, *, record: bool = False, **dumps) -> None:
    """Write ``json.dumps(data, **dumps)`` (plus a newline) to ``path`` atomically."""
    atomic_write_text(path, json.dumps(data, **dumps) + "\n", record=record)


@contextlib.contextmanager
def open_atomic(path: str | os.PathLike, mode: str = "w", *, record: bool = False, **kwargs):
    """``open()`` a temporary beside ``path`` for writing (``"w"`` or ``"wb"``); moved onto
    ``path`` when the block ends normally (e.g. for :mod:`csv`)."""
    if mode not in ("w", "wb"):
        raise FlexredValueError(f"mode = {mode!r}; allowed: 'w' or 'wb'")
    with atomic_path(path, record=record) as tmp:
        with open(tmp, mode, **kwargs) as handle:
            yield handle


def write_netcdf_atomically(
    path: str | os.PathLike,
    dataset_or_writer,
    *,
    record: bool = False,
    extra_attributes: Callable[[Path], dict] | None = None,
    **to_netcdf,
) -> Path:
    """Write a NetCDF file atomically; returns ``path``.

    Parameters
    ----------
    path : path
        The final file.
    dataset_or_writer : xarray.Dataset or callable
        A dataset (written with ``to_netcdf(tmp, **to_netcdf)``), or ``writer(tmp)`` that writes
        the temporary file itself.
    record : bool
        Record the file as written by flexred.
    extra_attributes : callable, optional
        ``extra_attributes(tmp) -> dict`` of global attributes added to the written temporary
        (e.g. a digest of its content) before it is moved into place.
    """
    path = Path(path)
    with atomic_path(path, record=record) as tmp:
        if callable(dataset_or_writer) and not hasattr(dataset_or_writer, "to_netcdf"):
            dataset_or_writer(tmp)
        else:
            dataset_or_writer.to_netcdf(tmp, **to_netcdf)
        if extra_attributes is not None:
            import netCDF4

            attributes = extra_attributes(tmp)
            with netCDF4.Dataset(tmp, "a") as nc:
                for key, value in attributes.items():
                    nc.setncattr(key, value)
    return path


def save_figure(fig, path: str | os.PathLike, *, record: bool = False, **savefig) -> Path:
    """``fig.savefig`` into ``path`` atomically, the format taken from ``path``'s suffix."""
    path = Path(path)
    savefig.setdefault("format", (path.suffix[1:] or "png").lower())
    with atomic_path(path, record=record) as tmp:
        fig.savefig(tmp, **savefig)
    return path


def save_mat(path: str | os.PathLike, data: dict, *, record: bool = False, **savemat) -> Path:
    """``scipy.io.savemat`` into ``path`` atomically."""
    import scipy.io

    path = Path(path)
    with atomic_path(path, record=record) as tmp:
        with open(tmp, "wb") as handle:
            scipy.io.savemat(handle, data, **savemat)
    return path


def save_casadi(function, path: str | os.PathLike, *, record: bool = False) -> Path:
    """``casadi.Function.save`` into ``path`` atomically."""
    path = Path(path)
    with atomic_path(path, record=record) as tmp:
        function.save(str(tmp))
    return path


def npz_bytes(arrays: dict) -> bytes:
    """The bytes of ``numpy.savez(file, **arrays)`` (in memory; write them with
    :func:`atomic_write_bytes`)."""
    import io

    import numpy as np

    buffer = io.BytesIO()
    np.savez(buffer, **arrays)
    return buffer.getvalue()


def append_bytes(path: str | os.PathLike, data: bytes) -> None:
    """Append ``data`` to the file ``path`` (created if missing), for append-only logs of the
    output's own sidecar files (e.g. a sweep's ``chunks.sha256``)."""
    try:
        with open(path, "ab") as handle:
            handle.write(data)
    except OSError as exc:
        raise OutputError(f"cannot write {str(path)!r}: {explain(exc)}") from exc


# --------------------------------------------------------------------------------------------
# checks before work


def _nearest_existing(path: Path) -> Path:
    probe = path
    while not probe.exists() and probe.parent != probe:
        probe = probe.parent
    return probe


def _probe(directory: Path) -> None:
    """Create and remove a temporary file in the existing ``directory`` (raises OSError)."""
    handle, temporary = tempfile.mkstemp(prefix=".flexred-probe-", dir=directory)
    os.close(handle)
    os.unlink(temporary)


def _probe_directory(directory: Path, option: str, path: Path) -> None:
    if not directory.is_dir():
        raise FlexredValueError(
            f"{option} {str(path)!r}: {str(directory)!r} is not a directory (allowed: a path in a writable directory)"
        )
    try:
        _probe(directory)
    except OSError as exc:
        raise FlexredValueError(
            f"{option} {str(path)!r}: cannot write in {str(directory)!r} ({explain(exc)}); "
            "allowed: a path in a writable directory"
        ) from None


def check_output_file(path, option: str, *, suffix: str | None = None) -> Path:
    """Check, before any work, that ``path`` can be written as a file (its directory may still
    have to be created).

    Parameters
    ----------
    path : path-like
        The output file.
    option : str
        The option that gave it (``"--csv"``), for the message.
    suffix : str, optional
        Required suffix, e.g. ``".png"`` (case-insensitive).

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
    """Check, before any work, that ``path`` is, or can be created as, a directory in which files
    can be written.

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


def check_writable_directory(directory: Path, what: str) -> None:
    """Create ``directory`` (with parents) if needed and check that a file can be created in it.

    Raises
    ------
    OutputError
        A parent is a file, the file system is read-only or does not hold files, no permission.
    """
    directory = Path(directory)
    for parent in (directory, *directory.parents):
        if parent.exists():
            if not parent.is_dir():
                raise OutputError(f"cannot write {what}: {str(parent)!r} is a file, not a directory")
            break
    try:
        directory.mkdir(parents=True, exist_ok=True)
        _probe(directory)
    except OSError as exc:
        raise OutputError(f"cannot write {what} in {str(directory)!r}: {explain(exc)}") from exc


# --------------------------------------------------------------------------------------------
# the record of written files


def _record_digest(files: dict[str, str]) -> str:
    return hashlib.sha256(json.dumps(files, sort_keys=True, separators=(",", ":")).encode()).hexdigest()


def _parse_record(text: str) -> dict[str, str] | None:
    """The files of a record written by flexred (None: not such a record)."""
    try:
        data = json.loads(text)
    except ValueError:
        return None
    if not isinstance(data, dict) or data.get("written_by") != _RECORD_MARK or not isinstance(data.get("files"), dict):
        return None
    files = data["files"]
    if not all(
        isinstance(k, str) and isinstance(v, str) and re.fullmatch(r"[0-9a-f]{64}", v) for k, v in files.items()
    ):
        return None
    if "sha256" in data and data["sha256"] != _record_digest(files):
        return None  # damaged or edited
    return dict(files)


def _read_record(directory: Path) -> dict[str, str] | None:
    """The record of ``directory``: ``{}`` if there is none, None if a file of that name is not
    a record flexred wrote (a user's file, or a damaged record)."""
    path = directory / RECORD_NAME
    if not path.exists() and not path.is_symlink():
        return {}
    if path.is_symlink() or not path.is_file():
        return None
    try:
        return _parse_record(path.read_text(encoding="utf-8"))
    except (OSError, UnicodeDecodeError):
        return None


def _directory_of(path: Path) -> Path:
    return path.parent if str(path.parent) else Path(".")


def written_by_flexred(path) -> bool:
    """Whether ``path`` is recorded beside it as written by flexred, with its current content."""
    path = Path(path)
    if not path.is_file() or path.is_symlink():
        return False
    expected = (_read_record(_directory_of(path)) or {}).get(path.name)
    try:
        return expected is not None and expected == sha256_file(path)
    except OSError:
        return False


def check_record(directory, option: str) -> None:
    """Refuse (bad input, before any work) a ``.flexred-written.json`` in ``directory`` that is
    not a record flexred wrote: flexred would have to replace it.

    Raises
    ------
    FlexredValueError
    """
    directory = Path(directory)
    if _read_record(directory) is None:
        raise FlexredValueError(
            f"{option}: {str(directory / RECORD_NAME)!r} exists and is not a record written by flexred (flexred keeps "
            "the list of files it wrote under that name); it is left untouched: give another directory, or move the "
            "file away"
        )


def check_may_replace(path, option: str) -> Path:
    """Refuse (bad input, before any work) an existing ``path`` that flexred did not write, and a
    foreign ``.flexred-written.json`` beside it.

    Raises
    ------
    FlexredValueError
        ``path`` exists and is not a file flexred wrote (or it changed since), or the record
        beside it is not flexred's.
    """
    path = Path(path)
    if path.name == RECORD_NAME:
        raise FlexredValueError(
            f"{option} {str(path)!r}: that name is flexred's record of written files; give another name"
        )
    if path.exists() and not written_by_flexred(path):
        raise FlexredValueError(
            f"{option} {str(path)!r} exists and was not written by flexred (or was changed since); it is left untouched: "
            "give another path, or move the file away"
        )
    if _directory_of(path).is_dir():
        check_record(_directory_of(path), option)
    return path


@contextlib.contextmanager
def _directory_locked(directory: Path):
    """An exclusive ``flock`` on the directory itself while the record is rewritten (no lock file)."""
    try:
        import fcntl
    except ImportError:  # pragma: no cover - not POSIX
        yield
        return
    try:
        handle = os.open(directory, os.O_RDONLY)
    except OSError:
        yield
        return
    try:
        fcntl.flock(handle, fcntl.LOCK_EX)
        yield
    finally:
        os.close(handle)


def _update_record(directory: Path, change: Callable[[dict[str, str]], None]) -> None:
    with _directory_locked(directory):
        files = _read_record(directory)
        if files is None:
            raise OutputError(
                f"{str(directory / RECORD_NAME)!r} is not a record written by flexred; it is left untouched, so the "
                "files just written are not recorded as flexred's"
            )
        change(files)
        data = {"written_by": _RECORD_MARK, "files": files, "sha256": _record_digest(files)}
        target = AtomicFile(directory / RECORD_NAME)
        try:
            with open(target.tmp, "wb") as handle:
                handle.write((json.dumps(data, indent=1, sort_keys=True) + "\n").encode("utf-8"))
        except BaseException as exc:
            target.abort()
            raise target.failure(exc) or exc
        target.commit(delay=False)


def record_written(path) -> None:
    """Record ``path`` (just written) with its SHA-256 in the record beside it, atomically.

    Raises
    ------
    OutputError
        The record beside it is a file flexred did not write (it is left untouched).
    """
    path = Path(path)
    digest = sha256_file(path)
    _update_record(_directory_of(path), lambda files: files.__setitem__(path.name, digest))


def forget_written(path) -> None:
    """Remove ``path`` from the record beside it (after flexred deleted its own file)."""
    path = Path(path)
    if _read_record(_directory_of(path)):
        _update_record(_directory_of(path), lambda files: files.pop(path.name, None))


# --------------------------------------------------------------------------------------------
# one writer per output


def lock_path_for(out: str | os.PathLike) -> Path:
    """The lock file of an output: ``.<name>.lock`` beside a file, ``.flexred.lock`` inside a directory."""
    out = Path(out)
    if out.is_dir():
        return out / ".flexred.lock"
    return out.with_name(f".{out.name}.lock")


class OutputLock:
    """An exclusive lock on one output file or directory (:func:`lock_path_for`), with the
    holder's pid, host and start time in ``<lock>.owner``; released when the process ends,
    however it ends.

    Parameters
    ----------
    out : path
        The output file, or an existing output directory.
    busy : str
        How the message names the work that holds the lock (``"another sweep is working on"``).
    advice : str
        The end of the message (what to do).
    error : type
        The exception raised when the lock is held (a subclass of :class:`OutputBusyError` or
        compatible).

    Raises
    ------
    OutputBusyError
        (on entering) another process holds the lock; the message names it.
    OutputError
        The lock file cannot be created.
    """

    def __init__(
        self,
        out: str | os.PathLike,
        *,
        busy: str = "another flexred command is writing",
        advice: str = "wait for it to finish, or choose another output",
        error: type = OutputBusyError,
    ):
        from filelock import FileLock

        self.out = Path(out)
        self.path = lock_path_for(self.out)
        self._lock = FileLock(str(self.path), timeout=0)
        self._owner = self.path.with_name(self.path.name + ".owner")
        self._busy, self._advice, self._error = busy, advice, error

    def __enter__(self) -> "OutputLock":
        from filelock import Timeout

        try:
            self._lock.acquire()
        except Timeout:
            raise self._error(f"{self._busy} {str(self.out)!r} ({self._holder()}); {self._advice}") from None
        except OSError as exc:
            raise OutputError(f"cannot create the lock file of {str(self.out)!r}: {explain(exc)}") from exc
        info = {"pid": os.getpid(), "host": socket.gethostname(), "started": time.strftime("%Y-%m-%d %H:%M:%S %Z")}
        try:
            remove_stale_temporaries(self._owner)  # of a holder killed while it wrote this file
            atomic_write_text(self._owner, json.dumps(info))
        except OSError:
            pass  # only for the message of a second process
        return self

    def _holder(self, wait_s: float = 1.0) -> str:
        """The holder, from ``<lock>.owner``; the holder writes that file just after it took the
        lock, so a missing file is read again for up to ``wait_s`` seconds before "unknown"."""
        deadline = time.monotonic() + wait_s
        while True:
            try:
                info = json.loads(self._owner.read_text())
                return f"pid {info['pid']} on {info['host']}, started {info['started']}"
            except (OSError, ValueError, KeyError, TypeError):
                if time.monotonic() >= deadline:
                    return "holder unknown"
                time.sleep(0.05)

    def __exit__(self, *exc) -> None:
        self._owner.unlink(missing_ok=True)
        self._lock.release()
