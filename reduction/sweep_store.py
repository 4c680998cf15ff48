"""Storage of sweep results: atomic chunk files while running, one NetCDF file at the end.

While a sweep runs, every finished chunk of configurations goes into its own file in the
sidecar directory ``<out>.partial/`` (``chunk_00012.npz``), written to a temporary name and moved
into place with :func:`os.replace`, so a file either exists completely or not at all, whatever
moment the process is killed. ``manifest.json`` in the same directory records the sweep's
fingerprint and chunking. At the end the chunks are merged into ``<out>`` (written the same
atomic way) and the sidecar directory is removed.

NetCDF has no complex type; complex variables (poles) are written with an extra trailing
dimension ``complex_part = ["real", "imag"]`` and the attribute ``flexred_complex = 1``;
:func:`open_sweep` turns them back into complex variables (bit for bit).
"""

from __future__ import annotations

import json
import os
import shutil
from pathlib import Path

import numpy as np

from flexred.models.errors import FlexredValueError, SweepMismatchError

__all__ = [
    "ChunkStore",
    "partial_dir_for",
    "write_dataset",
    "open_sweep",
    "read_fingerprint",
    "encode_complex",
    "decode_complex",
    "netcdf_engine",
    "remove_stale_temporaries",
    "finished_output",
    "open_store",
]

MANIFEST = "manifest.json"
COMPLEX_DIM = "complex_part"


def partial_dir_for(out: str | os.PathLike) -> Path:
    """The sidecar directory ``<out>.partial`` of an output file."""
    out = Path(out)
    return out.with_name(out.name + ".partial")


def _atomic_write_bytes(path: Path, data: bytes) -> None:
    tmp = path.with_name(f".{path.name}.{os.getpid()}.tmp")
    with open(tmp, "wb") as fh:
        fh.write(data)
        fh.flush()
        os.fsync(fh.fileno())
    os.replace(tmp, path)


class ChunkStore:
    """The sidecar directory of one sweep output.

    Parameters
    ----------
    directory : path
        ``<out>.partial``.
    """

    def __init__(self, directory: str | os.PathLike):
        self.directory = Path(directory)

    def chunk_path(self, chunk_id: int) -> Path:
        return self.directory / f"chunk_{chunk_id:05d}.npz"

    def open(self, fingerprint: str, info: dict) -> dict:
        """Create the directory and manifest, or check an existing manifest; return it.

        Raises
        ------
        SweepMismatchError
            The directory holds chunks of a different sweep (another fingerprint).
        """
        manifest_path = self.directory / MANIFEST
        if manifest_path.exists():
            try:
                manifest = json.loads(manifest_path.read_text())
            except (OSError, ValueError) as exc:
                raise SweepMismatchError(
                    f"the partial-results directory {str(self.directory)!r} has an unreadable manifest ({exc}); "
                    "remove the directory to start this sweep afresh"
                ) from exc
            if manifest.get("fingerprint") != fingerprint:
                raise SweepMismatchError(
                    f"the partial-results directory {str(self.directory)!r} belongs to a different sweep "
                    f"(fingerprint {manifest.get('fingerprint')!r}, this sweep {fingerprint!r}: "
                    f"{manifest.get('description', '?')}); use another --out, or remove the directory"
                )
            return manifest
        self.directory.mkdir(parents=True, exist_ok=True)
        manifest = {"fingerprint": fingerprint, **info}
        _atomic_write_bytes(manifest_path, json.dumps(manifest, indent=1, sort_keys=True).encode())
        return manifest

    def remove_temporary_files(self) -> int:
        """Delete temporary files left by a killed writer; returns how many."""
        count = 0
        for path in self.directory.glob(".*.tmp"):
            path.unlink(missing_ok=True)
            count += 1
        return count

    def done_chunks(self) -> set[int]:
        """Ids of the chunks that are completely written (temporary files are ignored)."""
        done = set()
        for path in self.directory.glob("chunk_*.npz"):
            try:
                done.add(int(path.stem.split("_")[1]))
            except ValueError:
                continue
        return done

    def write_chunk(self, chunk_id: int, arrays: dict[str, np.ndarray]) -> None:
        """Write one chunk atomically (temporary file, fsync, :func:`os.replace`)."""
        import io

        buffer = io.BytesIO()
        np.savez(buffer, **arrays)
        _atomic_write_bytes(self.chunk_path(chunk_id), buffer.getvalue())

    def read_chunk(self, chunk_id: int) -> dict[str, np.ndarray]:
        with np.load(self.chunk_path(chunk_id), allow_pickle=False) as data:
            return {name: data[name] for name in data.files}

    def remove(self) -> None:
        shutil.rmtree(self.directory, ignore_errors=True)


def netcdf_engine() -> str:
    """The xarray engine used for sweep files: ``"netcdf4"`` (a declared dependency).

    Files are NetCDF-4/HDF5. The engine is fixed rather than picked from what happens to be
    installed, so that every machine writes and reads sweep files the same way.
    """
    return "netcdf4"


def encode_complex(ds):
    """Replace complex variables by real ones with a trailing ``complex_part`` dimension."""
    import xarray as xr

    out = ds.copy()
    for name, var in ds.data_vars.items():
        if np.iscomplexobj(var.values):
            stacked = np.stack([var.values.real, var.values.imag], axis=-1)
            attrs = dict(var.attrs, flexred_complex=1)
            out[name] = xr.Variable(var.dims + (COMPLEX_DIM,), stacked, attrs)
    if COMPLEX_DIM in out.dims:
        out = out.assign_coords({COMPLEX_DIM: ["real", "imag"]})
    return out


def decode_complex(ds):
    """Inverse of :func:`encode_complex`."""
    import xarray as xr

    out = ds.copy()
    for name, var in ds.data_vars.items():
        if var.attrs.get("flexred_complex") == 1 and var.dims and var.dims[-1] == COMPLEX_DIM:
            values = var.values[..., 0] + 1j * var.values[..., 1]
            attrs = {k: v for k, v in var.attrs.items() if k != "flexred_complex"}
            out[name] = xr.Variable(var.dims[:-1], values, attrs)
    if COMPLEX_DIM in out.coords:
        out = out.drop_vars(COMPLEX_DIM)
    return out


def remove_stale_temporaries(path: str | os.PathLike) -> None:
    """Delete ``.<name>.<pid>.tmp`` files of ``path`` left by a writer that was killed."""
    path = Path(path)
    for tmp in path.parent.glob(f".{path.name}.*.tmp"):
        tmp.unlink(missing_ok=True)


def write_dataset(ds, path: str | os.PathLike) -> None:
    """Write a sweep dataset to NetCDF-4 (engine :func:`netcdf_engine`) atomically."""
    path = Path(path)
    tmp = path.with_name(f".{path.name}.{os.getpid()}.tmp")
    encoded = encode_complex(ds)
    encoding = {name: {"zlib": True, "complevel": 1} for name, v in encoded.data_vars.items() if v.dtype.kind == "f"}
    encoded.to_netcdf(tmp, engine=netcdf_engine(), encoding=encoding, format="NETCDF4")
    os.replace(tmp, path)


def open_sweep(path: str | os.PathLike):
    """Open a sweep NetCDF file (complex variables restored), fully loaded into memory.

    Raises
    ------
    FlexredValueError
        The file does not exist or is not a flexred sweep file.
    """
    import xarray as xr

    path = Path(path)
    if not path.is_file():
        raise FlexredValueError(f"sweep file {str(path)!r} does not exist")
    try:
        with xr.open_dataset(path, engine=netcdf_engine()) as ds:
            loaded = ds.load()
    except (OSError, ValueError) as exc:
        raise FlexredValueError(f"{str(path)!r} is not a readable NetCDF file: {exc}") from exc
    if "fingerprint" not in loaded.attrs:
        raise FlexredValueError(f"{str(path)!r} is not a flexred sweep file (no 'fingerprint' attribute)")
    return decode_complex(loaded)


def read_fingerprint(path: str | os.PathLike) -> str | None:
    """The ``fingerprint`` attribute of an existing output file, or None if it has none."""
    import xarray as xr

    try:
        with xr.open_dataset(path, engine=netcdf_engine()) as ds:
            return ds.attrs.get("fingerprint")
    except (OSError, ValueError):
        return None


def finished_output(out: str | os.PathLike, fingerprint: str, description: str) -> bool:
    """Whether ``out`` already holds the sweep with ``fingerprint`` (False: it does not exist).

    Raises
    ------
    SweepMismatchError
        ``out`` exists and is not this sweep's file.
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
    if partial_dir_for(out_path).exists():  # killed after the final replace, before the clean-up
        ChunkStore(partial_dir_for(out_path)).remove()
    return True


def open_store(out: str | os.PathLike, fingerprint: str, description: str, chunk_size: int, n_configs: int):
    """Open (or start) the chunk store of ``out``; returns ``(store, chunk_size, done chunk ids)``.

    A resumed sweep keeps the chunk size it started with (from the manifest).
    """
    store = ChunkStore(partial_dir_for(out))
    manifest = store.open(fingerprint, {"description": description, "chunk_size": chunk_size, "n_configs": n_configs})
    store.remove_temporary_files()
    remove_stale_temporaries(out)
    return store, int(manifest["chunk_size"]), store.done_chunks()
