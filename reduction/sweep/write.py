"""The end of a sweep with a file: the checked chunks streamed into the final NetCDF file.

Chunks are read one at a time (each checked against its SHA-256) and written into the file's
variables with :class:`flexred.reduction.sweep.netcdf.SweepFileWriter`, so the merge holds one
chunk, never the whole grid.
"""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np

from flexred.models.errors import FlexredError
from flexred.reduction.sweep.dataset import attributes, coordinates, variable_layout
from flexred.reduction.sweep.spec import SweepSpec
from flexred.reduction.sweep.netcdf import SweepFileWriter
from flexred.reduction.sweep.store import ChunkStore

__all__ = ["write_output"]


def write_output(store: ChunkStore, spec: SweepSpec, out: Path, chunk_size: int, elapsed: float, model=None) -> None:
    """Write every chunk of ``store``, in order, into ``out`` (atomically, with ``content_sha256``).

    Raises
    ------
    FlexredError
        A chunk does not hold the configurations its number says (internal error).
    DamagedChunkError
        A chunk file changed after it was checked.
    """
    n_chunks = math.ceil(spec.n_configs / chunk_size)
    first = store.read_chunk(0)
    grid = (spec.theta2.degrees.size, spec.theta3.degrees.size)
    failure = ""
    with SweepFileWriter(out, coordinates(spec), variable_layout(first), {}, grid) as writer:
        for c in range(n_chunks):
            arrays = first if c == 0 else store.read_chunk(c)
            start = c * chunk_size
            expected = np.arange(start, min(start + chunk_size, spec.n_configs))
            if not np.array_equal(arrays["index"], expected):
                raise FlexredError(
                    f"internal error: chunk {c} holds configurations {arrays['index'][:3]}..., expected {start}..."
                )
            reason = arrays.get("failure")
            if not failure and reason is not None and str(reason[0]):
                failure = str(reason[0])
            writer.write(start, arrays)
            del arrays
        writer.attrs = attributes(spec, elapsed, model, failure)
        writer.commit()
