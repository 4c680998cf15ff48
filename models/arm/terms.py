r"""Configuration-dependent matrices in affine form, :math:`X(θ, p) = S(θ, p) + \sum_k f_k(θ, p) X_k`.

The building block of :class:`flexred.models.arm.ArmModel`: a sympy matrix ``S`` in the angle and
parameter symbols (possibly absent) plus terms ``(f_k, X_k)`` with sympy scalar coefficients
``f_k`` and constant numeric matrices ``X_k`` (the form in which finite-element links enter:
constant element matrices times trigonometric functions of the joint angles). Only the scalar
parts are symbolic, so a large numeric ``X_k`` costs no sympy work.

Examples
--------
>>> import numpy as np, sympy as sp
>>> t = sp.Symbol("t", real=True)
>>> X = affine_matrix([(1, np.eye(2)), (sp.cos(t), np.ones((2, 2)))], "M")
>>> X.shape, len(X.terms), X.symbolic is None
((2, 2), 2, True)
"""

from __future__ import annotations

import hashlib
from dataclasses import dataclass

import numpy as np
import sympy as sp

from flexred.errors import DimensionError, FlexredTypeError, FlexredValueError, NonFiniteError
from flexred.arrays import read_only_copy

__all__ = ["AffineMatrix", "affine_matrix", "is_affine_terms"]


@dataclass(frozen=True, eq=False)
class AffineMatrix:
    """``S(θ, p) + Σ_k f_k(θ, p) X_k`` (see the module docstring).

    Attributes
    ----------
    shape : (int, int)
    symbolic : sympy.ImmutableMatrix or None
        The symbolic part ``S`` (None: zero).
    terms : tuple of (sympy.Expr, numpy.ndarray)
        Coefficients ``f_k`` and read-only constant matrices ``X_k`` of ``shape``.
    """

    shape: tuple[int, int]
    symbolic: sp.ImmutableMatrix | None
    terms: tuple[tuple[sp.Expr, np.ndarray], ...]

    @property
    def free_symbols(self) -> set:
        out = set() if self.symbolic is None else set(self.symbolic.free_symbols)
        for f, _ in self.terms:
            out |= f.free_symbols
        return out

    def scalars(self) -> list[sp.Expr]:
        """The symbolic scalars to generate: entries of ``S`` (row-major), then the ``f_k``."""
        out = [] if self.symbolic is None else list(self.symbolic)
        return out + [f for f, _ in self.terms]

    def assemble(self, values: np.ndarray) -> np.ndarray:
        """The numeric matrices from evaluated :meth:`scalars` ``values`` (N, len(scalars)) -> (N, *shape)."""
        values = np.asarray(values, dtype=float)
        N = values.shape[0]
        rows, cols = self.shape
        if self.symbolic is None:
            out = np.zeros((N, rows, cols))
            offset = 0
        else:
            out = values[:, : rows * cols].reshape(N, rows, cols).copy()
            offset = rows * cols
        for k, (_, X) in enumerate(self.terms):
            out += values[:, offset + k, None, None] * X
        return out

    def as_sympy(self) -> sp.Matrix:
        """The whole matrix as one sympy Matrix (for small matrices and checks)."""
        out = sp.zeros(*self.shape) if self.symbolic is None else sp.Matrix(self.symbolic)
        for f, X in self.terms:
            out += f * sp.Matrix(X.tolist())
        return out

    def digest(self) -> str:
        """SHA-256 of ``srepr`` of the symbolic parts and of the bytes of the numeric ones."""
        h = hashlib.sha256(repr(self.shape).encode())
        h.update(b"S" + (b"-" if self.symbolic is None else sp.srepr(self.symbolic).encode()))
        for f, X in self.terms:
            h.update(b"f" + sp.srepr(f).encode() + b"X" + np.ascontiguousarray(X).tobytes())
        return h.hexdigest()


def is_affine_terms(value) -> bool:
    """Whether ``value`` is a list of ``(f_k, X_k)`` pairs with 2-D ``X_k`` (not a nested numeric list)."""
    if isinstance(value, (sp.MatrixBase, np.ndarray, str)) or not isinstance(value, (list, tuple)) or not value:
        return False
    for item in value:
        if not isinstance(item, (list, tuple)) or len(item) != 2:
            return False
        try:
            if np.ndim(item[1]) != 2 or isinstance(item[1], str):
                return False
        except Exception:  # noqa: BLE001 - anything not array-like
            return False
    return True


def _scalar(value, label: str) -> sp.Expr:
    if isinstance(value, (sp.MatrixBase, np.ndarray, list, tuple)):
        raise FlexredTypeError(f"{label} = {value!r} must be a sympy scalar expression or a number, not a matrix")
    try:
        expr = sp.sympify(value)
    except (sp.SympifyError, TypeError) as exc:
        raise FlexredTypeError(f"{label} = {value!r} is not a sympy scalar expression ({exc})") from None
    if not isinstance(expr, sp.Expr):
        raise FlexredTypeError(f"{label} = {value!r} is not a scalar expression")
    return expr


def _numeric(value, label: str) -> np.ndarray:
    if hasattr(value, "toarray") and callable(value.toarray):  # scipy.sparse (finite-element matrices)
        value = value.toarray()
    try:
        array = np.array(value, dtype=float)
    except (TypeError, ValueError) as exc:
        raise FlexredTypeError(f"{label} must be a numeric matrix, got {type(value).__name__} ({exc})") from None
    if array.ndim != 2:
        raise DimensionError(f"{label} must be a 2-D matrix, got shape {array.shape}")
    if not np.isfinite(array).all():
        where = tuple(int(i) for i in np.argwhere(~np.isfinite(array))[0])
        raise NonFiniteError(
            f"{label}{list(where)} = {array[where]}: {label} has NaN or infinite entries; finite numbers are required"
        )
    return read_only_copy(array)


_NON_FINITE = (sp.nan, sp.zoo, sp.oo, -sp.oo)


def _check_finite_expr(expr: sp.Expr, label: str) -> sp.Expr:
    """Refuse a symbolic entry that is or contains NaN or infinity (``nan``, ``oo``, ``zoo``, a float NaN)."""
    if expr.has(*_NON_FINITE) or any(
        isinstance(a, sp.Float) and not np.isfinite(float(a)) for a in expr.atoms(sp.Float)
    ):
        raise NonFiniteError(f"{label} = {expr} contains NaN or infinity; finite expressions are required")
    return expr


def affine_matrix(value, label: str, shape: tuple[int, int] | None = None) -> AffineMatrix:
    """Turn a sympy matrix, a numeric matrix or a list of ``(f_k, X_k)`` into an :class:`AffineMatrix`.

    Parameters
    ----------
    value : sympy.Matrix, array_like or list of (scalar, array_like)
        The matrix.
    label : str
        Name of the argument (in messages), e.g. ``"M"``.
    shape : (int, int), optional
        Required shape.

    Raises
    ------
    DimensionError
        Terms of mismatched shapes (the message names the term), or not ``shape``.
    NonFiniteError
        NaN or infinity in a numeric matrix, a symbolic entry or a coefficient.

    Notes
    -----
    ``scipy.sparse`` matrices are accepted and stored dense (the numeric models per
    configuration are dense).
    FlexredTypeError
        A coefficient that is not a scalar, a matrix that is not numeric.
    """
    if isinstance(value, AffineMatrix):
        result = value
    elif isinstance(value, sp.MatrixBase):
        if value.shape[1] == 0 or (value.shape[0] == 0 and not label.startswith("C")):
            raise DimensionError(f"{label} has shape {value.shape}; at least one row and column are required")
        bad = [x for x in value if not isinstance(x, sp.Expr)]
        if bad:
            raise FlexredTypeError(f"{label} has entries that are not scalar expressions: {bad[:3]}")
        cols = value.shape[1]
        for k, x in enumerate(value):
            _check_finite_expr(x, f"{label}[{k // cols}, {k % cols}]")
        result = AffineMatrix(tuple(value.shape), sp.ImmutableMatrix(value), ())
    elif is_affine_terms(value):
        terms = []
        first = None
        for k, (f, X) in enumerate(value):
            arr = _numeric(X, f"{label} term {k} matrix")
            if first is None:
                first = arr.shape
            elif arr.shape != first:
                raise DimensionError(
                    f"{label}: affine term {k} has a matrix of shape {arr.shape}, term 0 has {first}; "
                    "all terms (f_k, {label}_k) of one matrix must have the same shape"
                )
            terms.append(
                (_check_finite_expr(_scalar(f, f"{label} term {k} coefficient"), f"{label} term {k} coefficient"), arr)
            )
        result = AffineMatrix(first, None, tuple(terms))
    else:
        arr = _numeric(value, label)
        result = AffineMatrix(arr.shape, None, ((sp.Integer(1), arr),))
    if shape is not None and tuple(result.shape) != tuple(shape):
        raise DimensionError(f"{label} has shape {result.shape}; {tuple(shape)} is required")
    return result
