r"""Numeric second-order models :math:`M \ddot q + K q = B u`, :math:`y = C q`.

:class:`SecondOrderModel` is the hand-over object between the model builders (Example 1, the
manipulator's ``M(θ)``, ``K(θ)``) and :mod:`flexred.reduction`. It is immutable: the arrays are
read-only copies of what it was given, validated once.

Examples
--------
A free mass (rigid-body mode) coupled by a spring to a second mass:

>>> import numpy as np
>>> from flexred.models.second_order import SecondOrderModel
>>> model = SecondOrderModel(
...     M=np.diag([1.0, 2.0]), K=np.array([[4.0, -4.0], [-4.0, 4.0]]),
...     B=np.array([[1.0], [0.0]]), C=np.array([[0.0, 1.0]]))
>>> model.n_rigid
1
>>> np.round(model.natural_frequencies(), 6)
array([0.     , 2.44949])
>>> model.to_statespace().nstates
4
"""

from __future__ import annotations

from dataclasses import dataclass, field
from functools import cached_property
from typing import Any

import numpy as np
import scipy.linalg

from flexred.models.errors import DimensionError, FlexredTypeError, FlexredValueError, NonFiniteError

__all__ = ["SecondOrderModel", "SYMMETRY_RTOL", "RIGID_RTOL"]

#: Largest accepted ``||X - X^T||_F / ||X||_F`` for the symmetric matrices ``M`` and ``K``
#: (numerically evaluated Hessians are symmetric up to rounding, about 1e-16).
SYMMETRY_RTOL = 1e-10

#: An eigenvalue ``λ`` of ``K`` with ``|λ| <= RIGID_RTOL * max|λ(K)|`` counts as zero (a rigid-body
#: mode); ``λ < -RIGID_RTOL * max|λ(K)|`` makes ``K`` indefinite (rejected).
RIGID_RTOL = 1e-9


def _real_matrix(value: Any, name: str) -> np.ndarray:
    """A finite, real, 2-d float64 *copy* of ``value`` (read-only)."""
    if isinstance(value, (str, bytes)) or value is None:
        raise FlexredTypeError(f"{name} must be a real numeric matrix, got {type(value).__name__} {value!r}")
    try:
        array = np.array(value)
    except (TypeError, ValueError) as exc:
        raise FlexredTypeError(f"{name} must be a real numeric matrix, got {type(value).__name__}") from exc
    if array.dtype.kind not in "iuf":
        raise FlexredTypeError(
            f"{name} must have a real numeric dtype (integer or float), got dtype {array.dtype} "
            f"of shape {array.shape}"
        )
    if array.ndim != 2:
        raise DimensionError(f"{name} must be a two-dimensional matrix, got shape {array.shape}")
    array = np.array(array, dtype=np.float64)  # own copy
    if not np.isfinite(array).all():
        bad = tuple(int(i) for i in np.argwhere(~np.isfinite(array))[0])
        raise NonFiniteError(f"{name} must contain only finite numbers, got {float(array[bad])!r} at index {bad}")
    array.flags.writeable = False
    return array


def _names(value: Any, count: int, name: str, prefix: str) -> tuple[str, ...]:
    if value is None:
        return tuple(f"{prefix}{i + 1}" for i in range(count))
    if isinstance(value, str) or not all(isinstance(item, str) for item in value):
        raise FlexredTypeError(f"{name} must be a sequence of str, got {value!r}")
    names = tuple(value)
    if len(names) != count:
        raise DimensionError(f"{name} must have {count} entries, got {len(names)}: {names!r}")
    if len(set(names)) != count:
        raise FlexredValueError(f"{name} must be distinct, got {names!r}")
    return names


def _asymmetry(X: np.ndarray) -> float:
    norm = np.linalg.norm(X)
    return 0.0 if norm == 0.0 else float(np.linalg.norm(X - X.T) / norm)


@dataclass(frozen=True, eq=False)
class SecondOrderModel:
    r"""Undamped linear second-order model :math:`M \ddot q + K q = B u`, :math:`y = C q`.

    Parameters
    ----------
    M : array_like, shape (n, n)
        Mass matrix, symmetric positive definite (units of the generalized coordinates: kg,
        kg m^2, ...).
    K : array_like, shape (n, n)
        Stiffness matrix, symmetric positive semidefinite; its null space holds the rigid-body
        modes.
    B : array_like, shape (n, m)
        Force input matrix (generalized force per input unit).
    C : array_like, shape (p, n)
        Position output matrix.
    coordinates : sequence of str, optional
        Names of the ``n`` generalized coordinates (default ``q1 .. qn``).
    inputs : sequence of str, optional
        Names of the ``m`` inputs (default ``u1 .. um``).
    outputs : sequence of str, optional
        Names of the ``p`` outputs (default ``y1 .. yp``).

    Raises
    ------
    FlexredTypeError
        Non-numeric or complex matrices, names that are not strings.
    DimensionError
        Shapes that do not fit together; wrong number of names.
    NonFiniteError
        NaN or infinite entries.
    FlexredValueError
        ``M`` or ``K`` not symmetric (relative tolerance :data:`SYMMETRY_RTOL`), ``M`` not
        positive definite (its Cholesky factorization fails), ``K`` indefinite (an eigenvalue
        below ``-RIGID_RTOL * max|λ(K)|``), repeated names.

    Notes
    -----
    The arrays are stored as read-only copies; the Cholesky factor of ``M`` and the
    eigen-decomposition are computed once and cached.
    """

    M: np.ndarray
    K: np.ndarray
    B: np.ndarray
    C: np.ndarray
    coordinates: tuple[str, ...] | None = field(default=None)
    inputs: tuple[str, ...] | None = field(default=None)
    outputs: tuple[str, ...] | None = field(default=None)

    def __post_init__(self) -> None:
        M = _real_matrix(self.M, "M")
        K = _real_matrix(self.K, "K")
        B = _real_matrix(self.B, "B")
        C = _real_matrix(self.C, "C")
        n = M.shape[0]
        if M.shape != (n, n) or n == 0:
            raise DimensionError(f"M must be square with at least one row, got shape {M.shape}")
        if K.shape != (n, n):
            raise DimensionError(f"K must have the shape of M, ({n}, {n}), got shape {K.shape}")
        if B.shape[0] != n or B.shape[1] == 0:
            raise DimensionError(f"B must have shape ({n}, m) with m >= 1, got shape {B.shape}")
        if C.shape[1] != n or C.shape[0] == 0:
            raise DimensionError(f"C must have shape (p, {n}) with p >= 1, got shape {C.shape}")
        for name, X in (("M", M), ("K", K)):
            asym = _asymmetry(X)
            if asym > SYMMETRY_RTOL:
                raise FlexredValueError(
                    f"{name} must be symmetric: ||{name} - {name}^T||_F / ||{name}||_F = {asym:.3g} "
                    f"exceeds {SYMMETRY_RTOL:g}"
                )
        try:
            cholesky = scipy.linalg.cho_factor(M, lower=True, check_finite=False)
        except np.linalg.LinAlgError as exc:
            eig_min = float(np.linalg.eigvalsh(M)[0])
            raise FlexredValueError(
                f"M must be positive definite (its Cholesky factorization failed); smallest "
                f"eigenvalue of M = {eig_min:.6g}"
            ) from exc
        eig_K = np.linalg.eigvalsh(K)
        scale = float(np.max(np.abs(eig_K))) if eig_K.size else 0.0
        if eig_K[0] < -RIGID_RTOL * scale:
            raise FlexredValueError(
                f"K must be positive semidefinite; smallest eigenvalue {eig_K[0]:.6g} is below "
                f"-{RIGID_RTOL:g} * max|eig(K)| = {-RIGID_RTOL * scale:.6g}"
            )
        object.__setattr__(self, "M", M)
        object.__setattr__(self, "K", K)
        object.__setattr__(self, "B", B)
        object.__setattr__(self, "C", C)
        object.__setattr__(self, "coordinates", _names(self.coordinates, n, "coordinates", "q"))
        object.__setattr__(self, "inputs", _names(self.inputs, B.shape[1], "inputs", "u"))
        object.__setattr__(self, "outputs", _names(self.outputs, C.shape[0], "outputs", "y"))
        # private caches (not dataclass fields)
        object.__setattr__(self, "_cholesky", cholesky)
        object.__setattr__(self, "_n_rigid", int(np.count_nonzero(np.abs(eig_K) <= RIGID_RTOL * scale)))

    def __reduce__(self):
        # rebuild (and re-validate) through the constructor: arrays read-only again, caches fresh
        return (
            SecondOrderModel,
            (np.array(self.M), np.array(self.K), np.array(self.B), np.array(self.C),
             self.coordinates, self.inputs, self.outputs),
        )

    # --- sizes -------------------------------------------------------------------------------
    @property
    def n(self) -> int:
        """Number of generalized coordinates (the state dimension is ``2 n``)."""
        return self.M.shape[0]

    @property
    def n_inputs(self) -> int:
        """Number of inputs ``m``."""
        return self.B.shape[1]

    @property
    def n_outputs(self) -> int:
        """Number of outputs ``p``."""
        return self.C.shape[0]

    @property
    def n_rigid(self) -> int:
        """Dimension of the null space of ``K`` (number of rigid-body modes).

        Counted as the eigenvalues of ``K`` with ``|λ| <= RIGID_RTOL * max|λ(K)|``.
        """
        return self._n_rigid

    # --- derived quantities ------------------------------------------------------------------
    def _solve_M(self, rhs: np.ndarray) -> np.ndarray:
        """``M^{-1} rhs`` by the cached Cholesky factorization (no explicit inverse)."""
        return scipy.linalg.cho_solve(self._cholesky, rhs, check_finite=False)

    @cached_property
    def _eigh(self) -> tuple[np.ndarray, np.ndarray]:
        values, vectors = scipy.linalg.eigh(self.K, self.M, check_finite=False)
        values.flags.writeable = False
        vectors.flags.writeable = False
        return values, vectors

    def natural_frequencies(self) -> np.ndarray:
        r"""Undamped natural frequencies :math:`\omega_i` (rad/s), ascending, shape (n,).

        From the generalized symmetric eigenproblem :math:`K \phi = \omega^2 M \phi`
        (``scipy.linalg.eigh(K, M)``). The ``n_rigid`` rigid-body modes give 0 (eigenvalues
        within ``RIGID_RTOL`` of zero, which rounding may make slightly negative, are set to 0).
        """
        values = self._eigh[0]
        scale = float(np.max(np.abs(values)))
        zero = np.abs(values) <= RIGID_RTOL * scale
        omega_sq = np.where(zero, 0.0, values)
        out = np.sqrt(np.maximum(omega_sq, 0.0))
        out.flags.writeable = False
        return out

    def mode_shapes(self) -> np.ndarray:
        """Mass-normalized mode shapes ``Phi`` (n, n): ``Phi.T M Phi = I``, ``Phi.T K Phi = diag(ω²)``.

        Columns in the order of :meth:`natural_frequencies`.
        """
        return self._eigh[1]

    def state_matrices(self) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
        """First-order matrices ``(A (2n, 2n), B (2n, m), C (p, 2n), D (p, m))`` of :meth:`to_statespace`."""
        n, m, p = self.n, self.n_inputs, self.n_outputs
        A = np.zeros((2 * n, 2 * n))
        A[:n, n:] = np.eye(n)
        A[n:, :n] = -self._solve_M(self.K)
        B = np.zeros((2 * n, m))
        B[n:] = self._solve_M(self.B)
        C = np.zeros((p, 2 * n))
        C[:, :n] = self.C
        return A, B, C, np.zeros((p, m))

    def to_statespace(self):
        r"""First-order realization with state :math:`x = [q; \dot q]`.

        .. math::

            A = \begin{bmatrix} 0 & I \\ -M^{-1}K & 0 \end{bmatrix}, \quad
            B = \begin{bmatrix} 0 \\ M^{-1}B \end{bmatrix}, \quad
            C = \begin{bmatrix} C & 0 \end{bmatrix}, \quad D = 0,

        with :math:`M^{-1}K`, :math:`M^{-1}B` from Cholesky solves (never an explicit inverse).

        Returns
        -------
        control.StateSpace
            Continuous time, ``2 n`` states (``q`` then ``q'``), named after ``coordinates``,
            ``inputs`` and ``outputs``.
        """
        import control

        A, B, C, D = self.state_matrices()
        states = list(self.coordinates) + [f"d{name}/dt" for name in self.coordinates]
        return control.ss(A, B, C, D, states=states, inputs=list(self.inputs), outputs=list(self.outputs))
