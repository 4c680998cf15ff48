"""The final sweep file: NetCDF-4 written row by row with netCDF4, with a digest of its content.

:class:`SweepFileWriter` writes the file without holding the whole grid: the variables are created
first, then filled chunk by chunk (a chunk is a contiguous range of configurations in row-major
(theta2, theta3) order), to a temporary file that is moved into place with :func:`os.replace`
at the end. It writes with the netCDF4 library directly (outside xarray and its locks), in the
layout xarray itself writes, so :func:`open_sweep` reads it with xarray as before.

The attribute ``content_sha256`` is a SHA-256 over every variable's values (in row order), the
names, dtypes and shapes, and every other attribute; :func:`content_digest` recomputes it from a
file slab by slab, so a finished file is trusted only if its content checks out.

NetCDF has no complex type; complex variables (poles) are written with an extra trailing
dimension ``complex_part = ["real", "imag"]`` and the attribute ``flexred_complex = 1``;
:func:`open_sweep` turns them back into complex variables (bit for bit).
"""

from __future__ import annotations

import hashlib
import os
import time
from pathlib import Path

import numpy as np

from flexred.models.errors import FlexredError, FlexredValueError

__all__ = [
    "COMPLEX_DIM",
    "DIGEST_ATTR",
    "SweepFileWriter",
    "content_digest",
    "decode_complex",
    "encode_complex",
    "netcdf_engine",
    "open_sweep",
    "read_fingerprint",
    "write_dataset",
    "LOAD_LIMIT_BYTES",
    "WRITE_DELAY_ENV",
]

COMPLEX_DIM = "complex_part"
DIGEST_ATTR = "content_sha256"

#: :func:`open_sweep` with ``load=None`` loads files whose variables take at most this many bytes
#: into memory; larger ones are opened file-backed (dask arrays, read when used)
LOAD_LIMIT_BYTES = 256 * 2**20

#: environment variable: seconds to sleep after each chunk written into the final file (for tests
#: that interrupt the final write)
WRITE_DELAY_ENV = "FLEXRED_SWEEP_WRITE_DELAY"

#: target size [bytes] of one HDF5 chunk of a grid variable
_HDF5_CHUNK_BYTES = 1 << 20
#: the most result bytes the writer buffers before writing them (whole rows where possible)
WRITE_BUFFER_BYTES = 16 << 20
#: HDF5 chunk cache per variable [bytes] while writing or checking a file. netCDF's default is
#: 64 MiB per variable: with 20 variables that alone grew a 10^6-configuration write to 2.2 GB
_VAR_CACHE_BYTES = 4 << 20


class _small_chunk_cache:
    """Open files with a small HDF5 chunk cache (netCDF4's global default, restored on exit)."""

    def __enter__(self):
        import netCDF4

        self._previous = netCDF4.get_chunk_cache()
        netCDF4.set_chunk_cache(_VAR_CACHE_BYTES, 1009, 0.75)

    def __exit__(self, *exc):
        import netCDF4

        netCDF4.set_chunk_cache(*self._previous)


def netcdf_engine() -> str:
    """The xarray engine used for sweep files: ``"netcdf4"`` (a declared dependency).

    Files are NetCDF-4/HDF5. The engine is fixed rather than picked from what happens to be
    installed, so that every machine writes and reads sweep files the same way.
    """
    return "netcdf4"


# --------------------------------------------------------------------------------------------
# complex values


def _encode_array(values: np.ndarray) -> np.ndarray:
    return np.stack([values.real, values.imag], axis=-1) if np.iscomplexobj(values) else values


def encode_complex(ds):
    """Replace complex variables by real ones with a trailing ``complex_part`` dimension."""
    import xarray as xr

    out = ds.copy()
    for name, var in ds.data_vars.items():
        if np.iscomplexobj(var.values):
            attrs = dict(var.attrs, flexred_complex=1)
            out[name] = xr.Variable(var.dims + (COMPLEX_DIM,), _encode_array(var.values), attrs)
    if COMPLEX_DIM in out.dims:
        out = out.assign_coords({COMPLEX_DIM: ["real", "imag"]})
    return out


def decode_complex(ds):
    """Inverse of :func:`encode_complex` (lazy for file-backed variables: dask arrays stay dask)."""
    import xarray as xr

    out = ds.copy()
    for name, var in ds.data_vars.items():
        if var.attrs.get("flexred_complex") == 1 and var.dims and var.dims[-1] == COMPLEX_DIM:
            data = var.data
            values = data[..., 0] + 1j * data[..., 1]
            attrs = {k: v for k, v in var.attrs.items() if k != "flexred_complex"}
            out[name] = xr.Variable(var.dims[:-1], values, attrs)
    if COMPLEX_DIM in out.coords:
        out = out.drop_vars(COMPLEX_DIM)
    return out


# --------------------------------------------------------------------------------------------
# the digest


def _attribute_bytes(value) -> bytes:
    if isinstance(value, str):
        return b"s" + value.encode("utf-8")
    if isinstance(value, (list, tuple)) and all(isinstance(v, str) for v in value):
        return b"l" + "\x00".join(value).encode("utf-8")
    array = np.asarray(value)
    return array.dtype.str.encode() + repr(array.shape).encode() + array.tobytes()


class _Digest:
    """SHA-256 per variable (values in C order) and of the attributes, combined into one hex digest."""

    def __init__(self):
        self._variables: dict[str, hashlib._Hash] = {}

    def variable(self, name: str, dtype: np.dtype, shape: tuple[int, ...]) -> None:
        h = hashlib.sha256(f"{name}|{np.dtype(dtype).str}|{shape}|".encode())
        self._variables[name] = h

    def update(self, name: str, values: np.ndarray) -> None:
        if values.dtype.kind in "OUS":
            text = "\x00".join(str(v) for v in np.ravel(values))
            self._variables[name].update(text.encode("utf-8"))
        else:
            self._variables[name].update(np.ascontiguousarray(values).tobytes())

    def hexdigest(self, attrs: dict) -> str:
        h = hashlib.sha256()
        for name in sorted(self._variables):
            h.update(name.encode() + b"=" + self._variables[name].digest())
        for key in sorted(attrs):
            if key != DIGEST_ATTR:
                h.update(key.encode() + b":" + _attribute_bytes(attrs[key]) + b";")
        return h.hexdigest()


def _row_block(shape: tuple[int, ...], itemsize: int) -> int:
    """Rows (along the first dimension) per slab of about :data:`_HDF5_CHUNK_BYTES` x 16."""
    row = itemsize * int(np.prod(shape[1:], dtype=np.int64)) if len(shape) > 1 else itemsize
    return max(1, (16 * _HDF5_CHUNK_BYTES) // max(row, 1))


def content_digest(path: str | os.PathLike) -> tuple[str | None, str]:
    """``(recorded, actual)``: the file's ``content_sha256`` attribute (None if absent) and the
    digest recomputed from its content, read slab by slab (bounded memory).

    Raises
    ------
    OSError
        The file cannot be read as NetCDF.
    """
    import netCDF4

    with _small_chunk_cache():
        nc = netCDF4.Dataset(path, "r")
    with nc:
        nc.set_auto_mask(False)
        digest = _Digest()
        for name, var in nc.variables.items():
            dtype = np.dtype(object) if var.dtype is str else var.dtype
            digest.variable(name, dtype, var.shape)
            if var.ndim == 0:
                digest.update(name, np.asarray(var.getValue()))
                continue
            step = _row_block(var.shape, max(dtype.itemsize, 8))
            for start in range(0, var.shape[0], step):
                digest.update(name, np.asarray(var[start : start + step]))
        attrs = {key: nc.getncattr(key) for key in nc.ncattrs()}
    recorded = attrs.get(DIGEST_ATTR)
    return (None if recorded is None else str(recorded)), digest.hexdigest(attrs)


# --------------------------------------------------------------------------------------------
# writing


def _set_attribute(obj, key: str, value) -> None:
    if isinstance(value, (list, tuple)) and all(isinstance(v, str) for v in value):
        obj.setncattr_string(key, list(value))
    else:
        obj.setncattr(key, value)


class SweepFileWriter:
    """Write a sweep's NetCDF file row range by row range.

    Parameters
    ----------
    path : path
        The final file; the data go to a unique temporary beside it
        (:class:`flexred.output.AtomicFile`) until :meth:`commit`.
    coords : dict
        ``name -> (dims, values, attrs)`` of the coordinate variables (small).
    variables : dict
        ``name -> (dims, trailing shape, dtype, attrs)`` of the grid variables; ``dims`` start
        with ``("theta2", "theta3")``. Complex dtypes get the trailing ``complex_part`` dimension.
    attrs : dict
        Global attributes.
    grid_shape : (int, int)
        ``(n_theta2, n_theta3)``.

    Use as a context manager: leaving it without :meth:`commit` (an exception, an interrupt)
    closes and deletes the temporary file.
    """

    def __init__(self, path, coords: dict, variables: dict, attrs: dict, grid_shape: tuple[int, int]):
        from flexred.output import AtomicFile

        self.path = Path(path)
        self._file = AtomicFile(self.path)
        self.tmp = self._file.tmp
        self.grid_shape = (int(grid_shape[0]), int(grid_shape[1]))
        self.attrs = dict(attrs)
        self._digest = _Digest()
        self._next = 0
        self._buffered, self._pending_bytes, self._pending = 0, 0, {}
        self._delay = float(os.environ.get(WRITE_DELAY_ENV, "0") or 0)
        self._nc = None
        with _small_chunk_cache():
            self._nc = self._file.open_netcdf4(format="NETCDF4")
        try:
            self._define(coords, variables)
        except BaseException as exc:
            self.abort()
            raise self._file.failure(exc) or exc

    def _define(self, coords: dict, variables: dict) -> None:
        nc = self._nc
        complex_needed = any(np.dtype(spec[2]).kind == "c" for spec in variables.values())
        if complex_needed:
            coords = dict(coords, **{COMPLEX_DIM: ((COMPLEX_DIM,), np.array(["real", "imag"]), {})})
        sizes: dict[str, int] = {"theta2": self.grid_shape[0], "theta3": self.grid_shape[1]}
        for _, (dims, values, _) in coords.items():
            for dim, size in zip(dims, np.shape(values)):
                sizes.setdefault(dim, int(size))
        for name, (dims, trailing, _, _) in variables.items():
            for dim, size in zip(dims[2:], trailing):
                sizes.setdefault(dim, int(size))
        order = ["theta2", "theta3"] + [d for d in sizes if d not in ("theta2", "theta3")]
        for dim in order:
            nc.createDimension(dim, sizes[dim])
        scalar_coords = [name for name, (dims, _, _) in coords.items() if dims == ()]
        self._variables = {}
        for name, (dims, trailing, dtype, attrs) in variables.items():
            dtype = np.dtype(dtype)
            store = np.dtype(np.float64) if dtype.kind == "c" else dtype
            full_dims = tuple(dims) + ((COMPLEX_DIM,) if dtype.kind == "c" else ())
            shape = tuple(sizes[d] for d in full_dims)
            kwargs = {}
            if store.kind == "f":
                inner = int(np.prod(shape[2:], dtype=np.int64)) * store.itemsize
                cols = max(1, min(shape[1], _HDF5_CHUNK_BYTES // max(inner, 1)))
                rows = max(1, min(shape[0], _HDF5_CHUNK_BYTES // max(inner * cols, 1)))
                kwargs = dict(
                    zlib=True, complevel=1, shuffle=True, chunksizes=(rows, cols) + shape[2:], fill_value=np.nan
                )
            var = nc.createVariable(name, store, full_dims, **kwargs)
            var.set_auto_mask(False)
            var.set_var_chunk_cache(size=_VAR_CACHE_BYTES)
            for key, value in attrs.items():
                _set_attribute(var, key, value)
            if dtype.kind == "c":
                var.setncattr("flexred_complex", np.int64(1))
            if scalar_coords:
                var.setncattr("coordinates", " ".join(scalar_coords))
            self._digest.variable(name, store, shape)
            self._variables[name] = (var, dtype.kind == "c")
        for name, (dims, values, attrs) in coords.items():
            values = np.asarray(values)
            if values.dtype.kind in "US":
                var = nc.createVariable(name, str, dims)
                var[:] = values.astype(object)
                self._digest.variable(name, np.dtype(object), values.shape)
            else:
                kwargs = {"fill_value": np.nan} if values.dtype.kind == "f" else {}
                var = nc.createVariable(name, values.dtype, dims, **kwargs)
                var.set_auto_mask(False)
                if values.ndim == 0:
                    var.assignValue(values)
                else:
                    var[:] = values
                self._digest.variable(name, values.dtype, values.shape)
            for key, value in attrs.items():
                _set_attribute(var, key, value)
            self._digest.update(name, values)

    def write(self, start: int, arrays: dict[str, np.ndarray]) -> None:
        """Write configurations ``start, start + 1, ...`` (flat, row-major) of every variable.

        Ranges must come in order, without gaps (so the digest follows the file's row order).
        They are buffered up to :data:`WRITE_BUFFER_BYTES` and written in whole rows of
        the grid where possible (few, large writes).
        """
        if start != self._next + self._buffered:
            raise FlexredError(
                f"internal error: rows written out of order (expected {self._next + self._buffered}, got {start})"
            )
        count = 0
        for name, (var, is_complex) in self._variables.items():
            values = _encode_array(np.asarray(arrays[name])) if is_complex else np.asarray(arrays[name])
            count = values.shape[0]
            self._digest.update(name, values)
            self._pending.setdefault(name, []).append(values)
            self._pending_bytes += values.nbytes
        self._buffered += count
        if self._pending_bytes >= WRITE_BUFFER_BYTES:
            self._flush()
        if self._delay > 0:
            time.sleep(self._delay)

    def _flush(self) -> None:
        if not self._buffered:
            return
        n3 = self.grid_shape[1]
        for name, (var, _) in self._variables.items():
            values = np.concatenate(self._pending[name]) if len(self._pending[name]) > 1 else self._pending[name][0]
            count, position, start = values.shape[0], 0, self._next
            while position < count:  # pieces: the rest of a row, whole rows, the start of a row
                i, j = divmod(start + position, n3)
                if j == 0 and count - position >= n3:
                    rows = (count - position) // n3
                    var[i : i + rows] = values[position : position + rows * n3].reshape((rows, n3) + values.shape[1:])
                    position += rows * n3
                else:
                    take = min(count - position, n3 - j)
                    var[i, j : j + take] = values[position : position + take]
                    position += take
        self._next += self._buffered
        self._buffered, self._pending_bytes = 0, 0
        self._pending = {}

    def commit(self) -> None:
        """Write the attributes (with ``content_sha256``), close, and move the file into place."""
        self._flush()
        total = self.grid_shape[0] * self.grid_shape[1]
        if self._next != total:
            raise FlexredError(f"internal error: {self._next} of {total} configurations written")
        for key, value in self.attrs.items():
            _set_attribute(self._nc, key, value)
        self._nc.setncattr(DIGEST_ATTR, self._digest.hexdigest(self.attrs))
        nc, self._nc = self._nc, None
        try:
            nc.close()
        except BaseException as exc:
            self._file.abort()
            raise self._file.failure(exc) or exc
        self._file.commit()

    def abort(self) -> None:
        """Close and delete the temporary file (idempotent)."""
        if self._nc is not None:
            try:
                self._nc.close()
            except Exception:  # noqa: BLE001 - already broken; the file goes anyway
                pass
            self._nc = None
        self._file.abort()

    def __enter__(self) -> "SweepFileWriter":
        return self

    def __exit__(self, kind, exc, traceback) -> None:
        if self._nc is not None or not self._file.done:
            self.abort()
        if exc is not None:
            translated = self._file.failure(exc)  # a full disk: one line naming the file
            if translated is not None:
                raise translated from exc


def write_dataset(ds, path: str | os.PathLike) -> None:
    """Write an in-memory sweep dataset to NetCDF-4 atomically (with ``content_sha256``).

    ``ds`` has the layout of :func:`flexred.reduction.sweep.dataset.assemble`: grid variables
    with the dimensions ``(theta2, theta3, ...)``, coordinates and attributes.
    """
    n2, n3 = ds.sizes["theta2"], ds.sizes["theta3"]
    coords = {name: (c.dims, np.asarray(c.values), dict(c.attrs)) for name, c in ds.coords.items()}
    variables = {name: (v.dims, v.shape[2:], v.dtype, dict(v.attrs)) for name, v in ds.data_vars.items()}
    with SweepFileWriter(path, coords, variables, dict(ds.attrs), (n2, n3)) as writer:
        flat = {name: np.asarray(v.values).reshape((n2 * n3,) + v.shape[2:]) for name, v in ds.data_vars.items()}
        writer.write(0, flat)
        writer.commit()


# --------------------------------------------------------------------------------------------
# reading


def open_sweep(path: str | os.PathLike, load: bool | None = None):
    """Open a sweep NetCDF file (complex variables restored).

    Parameters
    ----------
    path : path
    load : bool or None
        True: read everything into memory (the file is closed). False: file-backed (dask arrays,
        read when used; close the dataset when done). None (default): load when the variables take
        at most :data:`LOAD_LIMIT_BYTES`, else file-backed.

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
        with _small_chunk_cache():
            ds = xr.open_dataset(path, engine=netcdf_engine())
    except (OSError, ValueError) as exc:
        raise FlexredValueError(f"{str(path)!r} is not a readable NetCDF file: {exc}") from exc
    if "fingerprint" not in ds.attrs:
        ds.close()
        raise FlexredValueError(f"{str(path)!r} is not a flexred sweep file (no 'fingerprint' attribute)")
    nbytes = sum(v.size * v.dtype.itemsize for v in ds.variables.values())
    if load is None:
        load = nbytes <= LOAD_LIMIT_BYTES
    if load:
        with ds:
            loaded = ds.load()
        return decode_complex(loaded)
    row = max(1, nbytes // max(1, ds.sizes.get("theta2", 1)))
    return decode_complex(ds.chunk({"theta2": max(1, (64 * 2**20) // row)}))


def read_fingerprint(path: str | os.PathLike) -> str | None:
    """The ``fingerprint`` attribute of an existing output file, or None if it has none."""
    import netCDF4

    try:
        with netCDF4.Dataset(path, "r") as nc:
            return str(nc.getncattr("fingerprint")) if "fingerprint" in nc.ncattrs() else None
    except (OSError, ValueError, RuntimeError):
        return None
