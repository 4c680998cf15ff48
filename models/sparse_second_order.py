r"""Sparse second-order models :math:`M \ddot q + D \dot q + K q = B u` for large finite-element arms.

:class:`SparseSecondOrderModel` holds ``scipy.sparse`` ``M``, ``D``, ``K`` (thousands of
coordinates) with dense, thin ``B`` and output matrices. It is what the scalable reductions of
:mod:`flexred.reduction.reductors.large` take; :meth:`SparseSecondOrderModel.to_dense` gives the
:class:`~flexred.models.second_order.SecondOrderModel` of the dense route (fully validated,
``O(n^3)``). Construction checks shapes, finiteness and symmetry only (cheap); definiteness is
the model builder's promise (the dense model checks it).

Examples
--------
>>> import numpy as np, scipy.sparse as sp
>>> model = SparseSecondOrderModel(M=sp.identity(3, format="csr"), K=sp.diags([0.0, 1.0, 4.0]).tocsr(),
...                                B=np.ones((3, 1)), C=np.ones((1, 3)))
>>> model.n, model.is_damped, model.to_dense().n_rigid
(3, False, 1)
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

import numpy as np
import scipy.sparse as sp

from flexred.errors import DimensionError, FlexredTypeError, FlexredValueError, NonFiniteError
from flexred.models.second_order import SYMMETRY_RTOL, SecondOrderModel

__all__ = ["SparseSecondOrderModel"]


def _sparse(value: Any, name: str, n: int | None) -> sp.csr_matrix:
    if not (sp.issparse(value) or isinstance(value, np.ndarray)):
        raise FlexredTypeError(f"{name} must be a scipy.sparse matrix or an ndarray, got {type(value).__name__}")
    matrix = sp.csr_matrix(value, dtype=float, copy=True)
    if n is not None and matrix.shape != (n, n):
        raise DimensionError(f"{name} must have shape ({n}, {n}), got shape {matrix.shape}")
    if matrix.shape[0] != matrix.shape[1] or matrix.shape[0] == 0:
        raise DimensionError(f"{name} must be square with at least one row, got shape {matrix.shape}")
    if not np.isfinite(matrix.data).all():
        raise NonFiniteError(f"{name} must contain only finite numbers")
    norm = sp.linalg.norm(matrix)
    if norm > 0 and sp.linalg.norm(matrix - matrix.T) > SYMMETRY_RTOL * norm:
        raise FlexredValueError(
            f"{name} must be symmetric: ||{name} - {name}^T||_F / ||{name}||_F = "
            f"{sp.linalg.norm(matrix - matrix.T) / norm:.3g} exceeds {SYMMETRY_RTOL:g}"
        )
    matrix.data.flags.writeable = False
    return matrix


def _dense(value: Any, name: str, rows: int | None, cols: int | None) -> np.ndarray:
    if value is None:
        array = np.zeros((0, cols))
    else:
        if sp.issparse(value):
            value = value.toarray()
        array = np.array(value, dtype=float)
    if (
        array.ndim != 2
        or (rows is not None and array.shape[0] != rows)
        or (cols is not None and array.shape[1] != cols)
    ):
        want = f"({rows if rows is not None else 'p'}, {cols if cols is not None else 'm'})"
        raise DimensionError(f"{name} must have shape {want}, got shape {array.shape}")
    if not np.isfinite(array).all():
        raise NonFiniteError(f"{name} must contain only finite numbers")
    array.flags.writeable = False
    return array


@dataclass(frozen=True, eq=False)
class SparseSecondOrderModel:
    r"""Second-order model with sparse ``M``, ``D``, ``K`` (see :class:`SecondOrderModel` for the meaning).

    Parameters
    ----------
    M, K : scipy.sparse matrix, shape (n, n)
        Mass (symmetric positive definite) and stiffness (symmetric positive semidefinite).
    B : array_like, shape (n, m)
    C : array_like, shape (p, n)
        Position outputs.
    coordinates, inputs, outputs : sequence of str, optional
        Names as in :class:`SecondOrderModel` (``outputs`` names every output, position first).
    damping : scipy.sparse matrix, shape (n, n), optional
        Symmetric positive semidefinite damping matrix (default none).
    C_velocity, C_acceleration : array_like, shapes (p_v, n), (p_a, n), optional
    """

    M: Any
    K: Any
    B: Any
    C: Any
    coordinates: tuple[str, ...] | None = field(default=None)
    inputs: tuple[str, ...] | None = field(default=None)
    outputs: tuple[str, ...] | None = field(default=None)
    damping: Any = field(default=None)
    C_velocity: Any = field(default=None)
    C_acceleration: Any = field(default=None)

    def __post_init__(self) -> None:
        M = _sparse(self.M, "M", None)
        n = M.shape[0]
        K = _sparse(self.K, "K", n)
        D = None if self.damping is None else _sparse(self.damping, "damping", n)
        B = _dense(self.B, "B", n, None)
        C = _dense(self.C, "C", None, n)
        C_v = _dense(self.C_velocity, "C_velocity", None, n)
        C_a = _dense(self.C_acceleration, "C_acceleration", None, n)
        for name, value in (
            ("M", M),
            ("K", K),
            ("damping", D),
            ("B", B),
            ("C", C),
            ("C_velocity", C_v),
            ("C_acceleration", C_a),
        ):
            object.__setattr__(self, name, value)
        # names validated the same way as the dense model (cheap: a 1 x 1 stand-in would not do)
        p_all = C.shape[0] + C_v.shape[0] + C_a.shape[0]
        from flexred.models.second_order import names_or_default

        object.__setattr__(self, "coordinates", names_or_default(self.coordinates, n, "coordinates", "q"))
        object.__setattr__(self, "inputs", names_or_default(self.inputs, B.shape[1], "inputs", "u"))
        object.__setattr__(self, "outputs", names_or_default(self.outputs, p_all, "outputs", "y"))

    @property
    def n(self) -> int:
        """Number of coordinates (``2 n`` states)."""
        return self.M.shape[0]

    @property
    def is_damped(self) -> bool:
        """True when a nonzero damping matrix is given."""
        return self.damping is not None and self.damping.count_nonzero() > 0

    @property
    def output_kinds(self) -> tuple[str, ...]:
        """``"position"``, ``"velocity"`` or ``"acceleration"`` per output."""
        counts = (self.C.shape[0], self.C_velocity.shape[0], self.C_acceleration.shape[0])
        return tuple(kind for kind, c in zip(("position", "velocity", "acceleration"), counts) for _ in range(c))

    def to_dense(self) -> SecondOrderModel:
        """The dense, fully validated :class:`SecondOrderModel` (``O(n^2)`` memory, ``O(n^3)`` checks)."""
        return SecondOrderModel(
            M=self.M.toarray(),
            K=self.K.toarray(),
            B=np.array(self.B),
            C=np.array(self.C),
            coordinates=self.coordinates,
            inputs=self.inputs,
            outputs=self.outputs,
            damping=None if self.damping is None else self.damping.toarray(),
            C_velocity=np.array(self.C_velocity),
            C_acceleration=np.array(self.C_acceleration),
        )
