"""Input checks shared by the reduction functions (private).

Every check raises an exception from :mod:`flexred.errors` whose message names the argument, the
value it got and what is allowed. The checks are cheap (a few microseconds for the small systems
of a configuration sweep) so that even the array-level path runs them on every call.
"""

from __future__ import annotations

import numbers
from typing import Any

import numpy as np

from flexred.models.checks import check_positive_real, check_real_scalar  # noqa: F401  (re-exported)
from flexred.models.checks import describe as _describe
from flexred.errors import DimensionError, FlexredTypeError, FlexredValueError, NonFiniteError

__all__ = [
    "as_real_matrix",
    "check_state_space_arrays",
    "check_order",
    "check_positive_real",
    "check_real_scalar",
    "system_arrays",
    "transfer_function_to_statespace",
]

_REAL_KINDS = frozenset("iuf")


def as_real_matrix(value: Any, name: str) -> np.ndarray:
    """Return ``value`` as a finite, real, two-dimensional float64 array.

    Scalars and one-dimensional inputs are *not* promoted silently, except that a 0-d scalar is
    accepted as a 1 x 1 matrix (convenient for SISO feedthrough ``D = 0``).

    Parameters
    ----------
    value : array_like
        The matrix.
    name : str
        Argument name used in error messages.

    Returns
    -------
    numpy.ndarray, shape (rows, cols), float64
        A new array when a conversion was needed, otherwise ``value`` itself; callers must not
        write into it.

    Raises
    ------
    FlexredTypeError
        If ``value`` is not numeric and real (complex, boolean, object or string dtype).
    DimensionError
        If ``value`` is not two-dimensional.
    NonFiniteError
        If ``value`` contains NaN or infinity.
    """
    if isinstance(value, (str, bytes)) or value is None:
        raise FlexredTypeError(f"{name} must be a real numeric matrix, got {_describe(value)}")
    try:
        array = np.asarray(value)
    except (TypeError, ValueError) as exc:  # ragged nested sequences
        raise FlexredTypeError(f"{name} must be a real numeric matrix, got {_describe(value)}") from exc
    if array.dtype.kind not in _REAL_KINDS:
        raise FlexredTypeError(f"{name} must have a real numeric dtype (integer or float), got {_describe(array)}")
    if array.ndim == 0:
        array = array.reshape(1, 1)
    if array.ndim != 2:
        raise DimensionError(f"{name} must be a two-dimensional matrix, got {_describe(array)}")
    if array.dtype != np.float64:
        array = array.astype(np.float64)
    if not np.isfinite(array).all():
        bad = np.argwhere(~np.isfinite(array))[0]
        raise NonFiniteError(
            f"{name} must contain only finite numbers, got {float(array[tuple(bad)])!r} at index "
            f"{tuple(int(i) for i in bad)}"
        )
    return array


def check_state_space_arrays(A: Any, B: Any, C: Any, D: Any) -> tuple[np.ndarray, ...]:
    """Validate a continuous-time realization ``(A, B, C, D)`` and return it as float64 arrays.

    Parameters
    ----------
    A : array_like, shape (n, n)
    B : array_like, shape (n, m)
    C : array_like, shape (p, n)
    D : array_like, shape (p, m)

    Returns
    -------
    tuple of numpy.ndarray
        ``(A, B, C, D)`` as float64 arrays (not copies when no conversion was needed).

    Raises
    ------
    FlexredTypeError, DimensionError, NonFiniteError
        See :func:`as_real_matrix`; ``DimensionError`` also for non-square ``A`` or shapes that
        do not fit together.
    """
    A = as_real_matrix(A, "A")
    B = as_real_matrix(B, "B")
    C = as_real_matrix(C, "C")
    D = as_real_matrix(D, "D")
    n = A.shape[0]
    if A.shape[1] != n:
        raise DimensionError(f"A must be square, got shape {A.shape}")
    if n == 0:
        raise DimensionError("A must have at least one state, got shape (0, 0)")
    if B.shape[0] != n:
        raise DimensionError(f"B must have n = {n} rows (the size of A), got shape {B.shape}")
    if C.shape[1] != n:
        raise DimensionError(f"C must have n = {n} columns (the size of A), got shape {C.shape}")
    m, p = B.shape[1], C.shape[0]
    if m == 0 or p == 0:
        raise DimensionError(f"the system must have at least one input and one output, got B {B.shape}, C {C.shape}")
    if D.shape != (p, m):
        raise DimensionError(
            f"D must have shape (p, m) = ({p}, {m}) to fit C {C.shape} and B {B.shape}, got shape {D.shape}"
        )
    return A, B, C, D


def check_order(order: Any, n_states: int, name: str = "order") -> int:
    """Return ``order`` as an int after checking ``1 <= order <= n_states - 1``.

    Raises
    ------
    FlexredTypeError
        If ``order`` is not an integer (booleans and floats are rejected).
    FlexredValueError
        If ``order`` is outside ``1 .. n_states - 1``.
    """
    if isinstance(order, bool) or not isinstance(order, numbers.Integral):
        raise FlexredTypeError(f"{name} must be an integer, got {_describe(order)}")
    order = int(order)
    if not 1 <= order <= n_states - 1:
        if n_states < 2:
            allowed = "none: a system with a single state cannot be reduced"
        else:
            allowed = f"1 .. {n_states - 1} for a system with {n_states} states"
        raise FlexredValueError(f"{name} must be in {allowed}; got {name}={order}")
    return order


def _check_finite_transfer_function(sys: Any, name: str) -> None:
    """Raise NonFiniteError if a numerator or denominator coefficient is NaN or infinite.

    (``control.ss`` would otherwise fail with a bare ``numpy.linalg.LinAlgError``.)
    """
    for part, polynomials in (("numerator", sys.num), ("denominator", sys.den)):
        for i, row in enumerate(polynomials):
            for j, coefficients in enumerate(row):
                coefficients = np.asarray(coefficients)
                if coefficients.dtype.kind in "iufc" and not np.isfinite(coefficients).all():
                    bad = coefficients[~np.isfinite(coefficients)][0].item()
                    raise NonFiniteError(
                        f"{name} must have only finite transfer-function coefficients, got {bad!r} in "
                        f"the {part} of output {i}, input {j}: {coefficients.tolist()}"
                    )


def _degree(coefficients) -> int:
    """Degree of a polynomial given by its coefficients (highest power first), leading zeros ignored."""
    coefficients = np.atleast_1d(np.asarray(coefficients))
    nonzero = np.flatnonzero(coefficients != 0)
    return -1 if nonzero.size == 0 else int(coefficients.size - 1 - nonzero[0])


def transfer_function_to_statespace(sys: Any, name: str = "sys"):
    """Realize a proper ``control.TransferFunction`` with :func:`control.ss`, after checking it.

    Raises
    ------
    NonFiniteError
        NaN or infinite coefficients.
    FlexredValueError
        An entry is improper (numerator degree above the denominator's, e.g. ``s² / (s + 1)``:
        no state-space realization exists) or has a zero denominator.
    """
    import control

    _check_finite_transfer_function(sys, name)
    for i, (num_row, den_row) in enumerate(zip(sys.num, sys.den)):
        for j, (num, den) in enumerate(zip(num_row, den_row)):
            num_degree, den_degree = _degree(num), _degree(den)
            if den_degree < 0:
                raise FlexredValueError(
                    f"{name} has a zero denominator in output {i}, input {j} (allowed: nonzero polynomials)"
                )
            if num_degree > den_degree:
                raise FlexredValueError(
                    f"{name} is improper: output {i}, input {j} has numerator degree {num_degree} > denominator "
                    f"degree {den_degree} (numerator {np.asarray(num).tolist()}, denominator "
                    f"{np.asarray(den).tolist()}); allowed: proper transfer functions (degree of numerator <= "
                    "degree of denominator), which have a state-space realization"
                )
    try:
        return control.ss(sys)
    except (ValueError, np.linalg.LinAlgError) as exc:  # slycot/scipy realization failures
        raise FlexredValueError(f"{name}: the transfer function could not be realized in state space: {exc}") from exc


def system_arrays(sys: Any, name: str = "sys") -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """Return the validated ``(A, B, C, D)`` arrays of a continuous-time system.

    Parameters
    ----------
    sys : control.StateSpace, control.TransferFunction, models.second_order.SecondOrderModel,
          reduction.ReductionResult or tuple (A, B, C, D)
        The system. A transfer function is converted with :func:`control.ss` (a minimal
        realization by slycot ``td04ad``); a reduction result stands for its reduced model.
    name : str
        Argument name used in error messages.

    Returns
    -------
    tuple of numpy.ndarray
        ``(A (n, n), B (n, m), C (p, n), D (p, m))``, float64. They may share memory with
        ``sys``; callers must not write into them.

    Raises
    ------
    FlexredTypeError
        If ``sys`` is none of the accepted types, or a tuple not of length 4.
    FlexredValueError
        If ``sys`` is a discrete-time system (``dt`` not 0 or None).
    DimensionError, NonFiniteError
        See :func:`check_state_space_arrays`; NonFiniteError also for NaN or infinite
        transfer-function coefficients.
    """
    import control  # local import keeps `import reduction._validation` cheap

    # Imported here to avoid import cycles (result imports this module indirectly).
    from flexred.reduction.result import ReductionResult

    if isinstance(sys, ReductionResult):
        sys = sys.reduced
    if isinstance(sys, (control.StateSpace, control.TransferFunction)):
        dt = sys.dt
        if dt is not None and (isinstance(dt, bool) or dt != 0):
            raise FlexredValueError(
                f"{name} must be a continuous-time system (dt=0 or None), got dt={dt!r}; "
                "discrete-time systems are not supported"
            )
        if isinstance(sys, control.TransferFunction):
            sys = transfer_function_to_statespace(sys, name)
        return check_state_space_arrays(sys.A, sys.B, sys.C, sys.D)
    if isinstance(sys, tuple):
        if len(sys) != 4:
            raise FlexredTypeError(
                f"{name} given as a tuple must be (A, B, C, D) with 4 entries, got {len(sys)} entries"
            )
        return check_state_space_arrays(*sys)
    from flexred.models.second_order import SecondOrderModel

    if isinstance(sys, SecondOrderModel):
        ss = sys.to_statespace()
        return ss.A, ss.B, ss.C, ss.D
    raise FlexredTypeError(
        f"{name} must be a control.StateSpace, control.TransferFunction, SecondOrderModel, "
        f"ReductionResult or a tuple (A, B, C, D); got {_describe(sys)}"
    )
