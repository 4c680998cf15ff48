"""Storage of sweep results while running: atomic, checksummed chunk files in ``<out>.partial/``.

While a sweep runs, every finished chunk of configurations goes into its own file in the
sidecar directory ``<out>.partial/`` (``chunk_00012.npz``), written to a temporary name and moved
into place with :func:`os.replace`, so a file either exists completely or not at all, whatever
moment the process is killed. ``manifest.json`` in the same directory records the sweep's
fingerprint and chunking; ``chunks.sha256`` (the format of ``sha256sum``, one line appended per
chunk before the chunk is moved into place) records the SHA-256 of every chunk file. A chunk whose
file does not match its recorded digest (damaged, truncated, altered, or without a digest) is
reported and computed again; a directory without this sweep's manifest is never adopted, and
removing the directory at the end deletes only the files the sweep writes there.

The final NetCDF file is written by :mod:`flexred.reduction.sweep.netcdf`; :func:`open_sweep`,
:func:`write_dataset`, :func:`read_fingerprint`, :func:`encode_complex` and
:func:`decode_complex` are re-exported from there.
"""

from __future__ import annotations

import hashlib
import io
import json
import os
import re
from collections.abc import Callable
from pathlib import Path

import numpy as np

from flexred import output
from flexred.errors import DamagedChunkError, SweepMismatchError
from flexred.output import atomic_write_bytes as _atomic_write_bytes
from flexred.output import is_stale_temporary as _is_stale
from flexred.reduction.sweep.netcdf import (
    COMPLEX_DIM,
    decode_complex,
    encode_complex,
    netcdf_engine,
    open_sweep,
    read_fingerprint,
    write_dataset,
)

__all__ = [
    "ChunkStore",
    "DamagedChunkError",
    "partial_dir_for",
    "write_dataset",
    "open_sweep",
    "read_fingerprint",
    "encode_complex",
    "decode_complex",
    "netcdf_engine",
    "remove_stale_temporaries",
    "COMPLEX_DIM",
]

MANIFEST = "manifest.json"
DIGESTS = "chunks.sha256"
_CHUNK_RE = re.compile(r"^chunk_(\d{5,})\.npz$")


def partial_dir_for(out: str | os.PathLike) -> Path:
    """The sidecar directory ``<out>.partial`` of an output file."""
    out = Path(out)
    return out.with_name(out.name + ".partial")


def remove_stale_temporaries(path: str | os.PathLike) -> int:
    """Delete the temporaries of ``path`` (and of its summary figure ``.png``) whose writer (on
    this host) has ended; returns the number deleted (see :func:`flexred.output.remove_stale_temporaries`)."""
    path = Path(path)
    return output.remove_stale_temporaries(path) + output.remove_stale_temporaries(path.with_suffix(".png"))


class ChunkStore:
    """The sidecar directory of one sweep output.

    Parameters
    ----------
    directory : path
        ``<out>.partial``.
    report : callable, optional
        Called with one line of text for every damaged chunk found (default: :func:`warnings.warn`).
    """

    def __init__(self, directory: str | os.PathLike, report: Callable[[str], None] | None = None):
        self.directory = Path(directory)
        self.report = report
        self._digests: dict[int, str] | None = None

    def chunk_path(self, chunk_id: int) -> Path:
        return self.directory / f"chunk_{chunk_id:05d}.npz"

    # ---------------------------------------------------------------- manifest

    def open(self, fingerprint: str, info: dict) -> dict:
        """Create the directory and manifest, or check an existing manifest; return it.

        Raises
        ------
        SweepMismatchError
            The directory holds chunks of a different sweep (another fingerprint), or it exists
            without a readable manifest (it was not written by a sweep: never adopted), or
            ``<out>.partial`` is not a directory.
        """
        manifest_path = self.directory / MANIFEST
        if self.directory.exists() or self.directory.is_symlink():
            if not self.directory.is_dir():
                raise SweepMismatchError(
                    f"{str(self.directory)!r} exists and is not a directory; the sweep keeps its partial results "
                    "there: move it away or choose another --out"
                )
            if not manifest_path.is_file():
                raise SweepMismatchError(
                    f"the directory {str(self.directory)!r} exists but holds no sweep manifest ({MANIFEST}), so it was "
                    "not written by a flexred sweep; it is left untouched: move it away or choose another --out"
                )
            try:
                manifest = json.loads(manifest_path.read_text())
            except (OSError, ValueError) as exc:
                raise SweepMismatchError(
                    f"the partial-results directory {str(self.directory)!r} has an unreadable manifest ({exc}); "
                    "remove the directory to start this sweep afresh"
                ) from exc
            if not isinstance(manifest, dict) or not isinstance(manifest.get("fingerprint"), str):
                raise SweepMismatchError(
                    f"the directory {str(self.directory)!r} holds a {MANIFEST} that is not a flexred sweep manifest (it "
                    "records no sweep fingerprint), so it was not written by a flexred sweep; it is left untouched: move "
                    "it away or choose another output file"
                )
            if manifest["fingerprint"] != fingerprint:
                theirs = manifest.get("description")
                raise SweepMismatchError(
                    f"the partial-results directory {str(self.directory)!r} belongs to a different sweep"
                    + (f" ({theirs})" if isinstance(theirs, str) and theirs else "")
                    + f", not to this one ({info.get('description', fingerprint)}); choose another output file, or "
                    "remove the directory to start afresh"
                )
            return manifest
        self.directory.mkdir(parents=True)
        manifest = {"fingerprint": fingerprint, **info}
        _atomic_write_bytes(manifest_path, json.dumps(manifest, indent=1, sort_keys=True).encode())
        return manifest

    # ---------------------------------------------------------------- digests

    def _read_digests(self) -> dict[int, str]:
        """Chunk id -> recorded SHA-256 (the last line for a chunk wins; malformed lines are ignored)."""
        digests: dict[int, str] = {}
        try:
            text = (self.directory / DIGESTS).read_text(encoding="ascii", errors="replace")
        except FileNotFoundError:
            return digests
        for line in text.splitlines():
            parts = line.split()
            if len(parts) != 2 or len(parts[0]) != 64:
                continue
            match = _CHUNK_RE.match(parts[1].lstrip("*"))
            if match is not None:
                digests[int(match[1])] = parts[0].lower()
        return digests

    def _record_digest(self, chunk_id: int, digest: str) -> None:
        line = f"{digest}  {self.chunk_path(chunk_id).name}\n".encode("ascii")
        # appended before the chunk is moved into place; not fsync'ed: after a power loss a chunk
        # without its line is reported and computed again, never trusted
        output.append_bytes(self.directory / DIGESTS, line)
        if self._digests is not None:
            self._digests[chunk_id] = digest

    def _say(self, text: str) -> None:
        if self.report is not None:
            self.report(text)
        else:
            import warnings

            warnings.warn(text, RuntimeWarning, stacklevel=3)

    # ---------------------------------------------------------------- chunks

    def remove_temporary_files(self) -> int:
        """Delete temporary files left by killed writers (only of processes that have ended)."""
        count = 0
        for path in self.directory.glob(".*.tmp*"):
            if _is_stale(path):
                path.unlink(missing_ok=True)
                count += 1
        return count

    def done_chunks(self, n_chunks: int | None = None) -> set[int]:
        """Ids of the chunks that are completely written and match their recorded SHA-256.

        A chunk file that does not match (or has no recorded digest, or an id ``>= n_chunks``)
        is reported in one line, deleted (it is the sweep's own file) and will be computed again.
        """
        self._digests = self._read_digests()
        done = set()
        for path in sorted(self.directory.glob("chunk_*.npz")):
            match = _CHUNK_RE.match(path.name)
            if match is None:
                continue
            chunk_id = int(match[1])
            expected = self._digests.get(chunk_id)
            try:
                actual = hashlib.sha256(path.read_bytes()).hexdigest()
            except OSError as exc:
                actual, expected = f"unreadable ({exc.strerror})", expected or ""
            if n_chunks is not None and chunk_id >= n_chunks:
                problem = f"is not a chunk of this sweep (it has {n_chunks} chunks)"
            elif expected is None:
                problem = "has no recorded SHA-256"
            elif actual != expected:
                problem = "does not match its recorded SHA-256 (damaged or altered)"
            else:
                done.add(chunk_id)
                continue
            self._say(f"flexred sweep: chunk file {path} {problem}; computing it again")
            path.unlink(missing_ok=True)
        return done

    def write_chunk(self, chunk_id: int, arrays: dict[str, np.ndarray]) -> None:
        """Write one chunk: its SHA-256 appended to ``chunks.sha256``, then the file atomically
        (temporary file, fsync, :func:`os.replace`)."""
        data = output.npz_bytes(arrays)
        self._record_digest(chunk_id, hashlib.sha256(data).hexdigest())
        _atomic_write_bytes(self.chunk_path(chunk_id), data)

    def read_chunk(self, chunk_id: int) -> dict[str, np.ndarray]:
        """The arrays of one chunk, checked against its recorded SHA-256.

        Raises
        ------
        DamagedChunkError
            The file changed since the sweep checked it (or cannot be read as a chunk).
        """
        if self._digests is None:
            self._digests = self._read_digests()
        path = self.chunk_path(chunk_id)
        data = path.read_bytes()
        if hashlib.sha256(data).hexdigest() != self._digests.get(chunk_id):
            raise DamagedChunkError(
                f"chunk file {path} changed while the sweep ran (SHA-256 mismatch); run the same command again: "
                "it computes that chunk again"
            )
        try:
            with np.load(io.BytesIO(data), allow_pickle=False) as npz:
                return {name: npz[name] for name in npz.files}
        except (ValueError, OSError, EOFError, KeyError) as exc:  # pragma: no cover - digest matched
            raise DamagedChunkError(f"chunk file {path} cannot be read ({exc})") from exc

    def remove(self) -> list[Path]:
        """Delete the files the sweep writes here (manifest, digests, chunks, its stale temporary
        files), then the directory if it is empty; returns the other entries, left untouched."""
        if not self.directory.is_dir():
            return []
        left = []
        for path in self.directory.iterdir():
            ours = path.name in (MANIFEST, DIGESTS) or _CHUNK_RE.match(path.name) or _is_stale(path)
            if ours and path.is_file() and not path.is_symlink():
                path.unlink(missing_ok=True)
            else:
                left.append(path)
        if not left:
            try:
                self.directory.rmdir()
            except OSError:
                pass
        return left
