"""Read-only arrays: the one helper for the frozen result objects of flexred.

Examples
--------
>>> from flexred.arrays import read_only_copy
>>> a = [1, 2]
>>> b = read_only_copy(a)
>>> b.dtype.name, b.flags.writeable
('float64', False)
"""

from __future__ import annotations

import numpy as np

__all__ = ["read_only_copy"]


def read_only_copy(array, dtype=float) -> np.ndarray:
    """A C-contiguous copy of ``array`` as ``dtype`` (default float64) that cannot be written to.

    Parameters
    ----------
    array : array_like
        Any shape.
    dtype : numpy dtype, optional
        Default ``float``.

    Returns
    -------
    numpy.ndarray
        Own memory (the caller's array stays writable and is not shared), ``flags.writeable`` False.
    """
    out = np.array(array, dtype=dtype, order="C", copy=True)
    out.setflags(write=False)
    return out
