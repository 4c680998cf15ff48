"""Typed results of the reduction functions: :class:`ReductionResult`, :class:`BalancingTransform`.

Both are frozen dataclasses whose arrays are read-only, so a result can be shared (cached, sent to
another process, stored in a sweep) without anyone changing it behind the others' backs.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

__all__ = ["BalancingTransform", "Projection", "ReductionResult", "read_only"]


def read_only(array: np.ndarray) -> np.ndarray:
    """Return a read-only float64 view of ``array`` (a copy if ``array`` is not float64).

    The caller must not keep a writable reference to ``array`` itself; the functions of
    :mod:`flexred.reduction` only pass arrays they created.
    """
    out = np.asarray(array, dtype=np.float64)
    if out is array and array.flags.writeable:
        out = array.view()
    out.flags.writeable = False
    return out


@dataclass(frozen=True, eq=False)
class BalancingTransform:
    """State transformation that balances a (shifted) system.

    With ``A`` the matrix of the original realization and ``a`` the shift,

    .. math::

        A_b = T^{-1} (A - a I) T, \\qquad B_b = T^{-1} B, \\qquad C_b = C T,

    and the controllability and observability Gramians of ``(A_b, B_b, C_b)`` are both equal to
    ``diag(hankel_singular_values)``. The reduced model of order ``r`` is
    ``(A_b[:r, :r] + a I, B_b[:r], C_b[:, :r], D)``.

    Attributes
    ----------
    T : numpy.ndarray, shape (n, n)
        Balancing transformation (columns: balanced state directions in the original coordinates).
    T_inv : numpy.ndarray, shape (n, n)
        Its inverse, computed directly by the square-root formula (not by inverting ``T``).
    """

    T: np.ndarray
    T_inv: np.ndarray

    def __post_init__(self) -> None:
        object.__setattr__(self, "T", read_only(self.T))
        object.__setattr__(self, "T_inv", read_only(self.T_inv))

    def __reduce__(self):
        # rebuild through the constructor so that unpickled arrays are read-only again
        return (BalancingTransform, (np.array(self.T), np.array(self.T_inv)))


@dataclass(frozen=True, eq=False)
class Projection:
    r"""The projection that maps the full model onto the reduced one.

    In the states ``x`` of the full first-order model (for a
    :class:`~flexred.models.second_order.SecondOrderModel`, ``x = [q; q']`` of its
    :meth:`~flexred.models.second_order.SecondOrderModel.to_statespace`; for a state-space input, its
    own states) and the reduced states ``x_r``:

    .. math::

        x \approx V x_r, \qquad x_r = W^T x, \qquad W^T V = I, \qquad
        A_r = W^T A V, \quad B_r = W^T B, \quad C_r = C V

    (``D_r = D`` plus the DC correction, where a method adds one). For shifted balanced truncation
    ``V = T[:, :r]`` and ``W^T = T^{-1}[:r]`` of the balancing transformation (the shift cancels).

    Attributes
    ----------
    V : numpy.ndarray, shape (n, r)
        Trial (right) basis: the reduced states' directions in the full state space.
    W : numpy.ndarray, shape (n, r)
        Test (left) basis.
    full_states : tuple of str
        Names of the ``n`` full states (rows of ``V`` and ``W``).
    reduced_states : tuple of str
        Names of the ``r`` reduced states (columns), as in ``reduced.state_labels``.
    """

    V: np.ndarray
    W: np.ndarray
    full_states: tuple[str, ...]
    reduced_states: tuple[str, ...]

    def __post_init__(self) -> None:
        object.__setattr__(self, "V", read_only(self.V))
        object.__setattr__(self, "W", read_only(self.W))
        object.__setattr__(self, "full_states", tuple(str(s) for s in self.full_states))
        object.__setattr__(self, "reduced_states", tuple(str(s) for s in self.reduced_states))

    def __reduce__(self):
        return (Projection, (np.array(self.V), np.array(self.W), self.full_states, self.reduced_states))


@dataclass(frozen=True, eq=False)
class ReductionResult:
    """Outcome of one model reduction.

    Attributes
    ----------
    reduced : control.StateSpace
        The reduced model of the *original* (unshifted) system, continuous time, ``order``
        states, same inputs and outputs as the full model.
    hankel_singular_values : numpy.ndarray, shape (n,)
        Hankel singular values of the shifted full system ``(A - shift I, B, C)``, descending.
        Dimension: that of the transfer function (output unit / input unit).
    shift : float
        The shift ``a`` (1/s); 0 for plain balanced truncation.
    order : int
        Number of states kept.
    error_bound : float or None
        ``2 * sum(hankel_singular_values[order:])``, an upper bound of
        ``sup_w ||G(a + jw) - G_r(a + jw)||_2``, i.e. of the error on the line
        ``Re s = shift`` (not on the imaginary axis when ``shift > 0``). None for methods
        without an a-priori bound.
    method : str
        Name of the method in :data:`flexred.reduction.reductors.methods.METHODS` (e.g. ``"shifted_bt"``).
    transform : BalancingTransform or None
        The full balancing transformation (``shifted_bt``), only when it was asked for.
    projection : Projection or None
        ``V``, ``W`` of the reduction in the full model's states; set by every registered method
        (None only for a state-space input whose modal coordinates are not a function of its
        states, i.e. a non-minimal realization given to a second-order method).
    """

    reduced: object
    hankel_singular_values: np.ndarray
    shift: float
    order: int
    error_bound: float | None
    method: str
    transform: BalancingTransform | None = None
    projection: Projection | None = None

    def __post_init__(self) -> None:
        object.__setattr__(self, "hankel_singular_values", read_only(self.hankel_singular_values))
        # the reduced model's matrices are frozen too, so that the result cannot be changed
        # behind the back of whoever else holds it (python-control copies before it writes)
        for name in ("A", "B", "C", "D"):
            matrix = getattr(self.reduced, name, None)
            if isinstance(matrix, np.ndarray):
                matrix.flags.writeable = False

    def __reduce__(self):
        # control.StateSpace (python-control 0.10) cannot be pickled (it holds a lambda), which
        # would keep results from crossing process boundaries; pickle its matrices and names.
        reduced = self.reduced
        state = (
            np.array(reduced.A),
            np.array(reduced.B),
            np.array(reduced.C),
            np.array(reduced.D),
            list(reduced.state_labels),
            list(reduced.input_labels),
            list(reduced.output_labels),
        )
        return (
            rebuild_result,
            (
                state,
                np.array(self.hankel_singular_values),
                self.shift,
                self.order,
                self.error_bound,
                self.method,
                self.transform,
                self.projection,
            ),
        )


def rebuild_result(state, hankel_singular_values, shift, order, error_bound, method, transform, projection=None):
    """Unpickle a :class:`ReductionResult` (see ``ReductionResult.__reduce__``)."""
    import control

    A, B, C, D, states, inputs, outputs = state
    reduced = control.ss(A, B, C, D, states=states, inputs=inputs, outputs=outputs)
    return ReductionResult(
        reduced=reduced,
        hankel_singular_values=hankel_singular_values,
        shift=shift,
        order=order,
        error_bound=error_bound,
        method=method,
        transform=transform,
        projection=projection,
    )
