r"""The (Petrov--)Galerkin projection of a second-order model: the one copy in the library.

A second-order model :math:`M q'' + D q' + K q = B u`, :math:`y = C q + C_v q' + C_a q''` and a trial
basis :math:`V` (n, r), :math:`q \approx V \xi`, with the test basis :math:`W` (n, r) (``W = V``:
Galerkin) give the reduced model

.. math::

    W^T M V \xi'' + W^T D V \xi' + W^T K V \xi = W^T B u, \qquad
    y = C V \xi + C_v V \xi' + C_a V \xi''.

The Galerkin projection of symmetric matrices is symmetrized, ``(X_r + X_rᵀ) / 2`` (exactly
symmetric reduced matrices: a symmetric positive definite ``M_r`` stays so for Cholesky and
``eigh``); the Petrov--Galerkin one is returned as computed.

Every matrix may be a stack with leading axes (the affine terms :math:`X_k` of
:math:`X(θ) = Σ_k f_k(θ) X_k` are projected term by term, ``(K, n, n)``), ``M`` may be None (the
identity: modal coordinates) and ``K`` or ``D`` a vector (a diagonal matrix, e.g. ``Ω²``). The
arithmetic is fixed: ``(Wᵀ X) V`` by ``matmul``, ``(Wᵀ * d) V`` for a diagonal, ``Wᵀ V`` for the
identity, ``Wᵀ B``, ``C V``.

Used by the structure-preserving reductors (:mod:`flexred.reduction.reductors.structure`,
``structure_damped``), the parametric model (:mod:`flexred.reduction.parametric.build`, ``local``,
``interpolated``) and the controllers (:mod:`flexred.reduction.control.grid`: the damped reduction;
``control.design``: the rigid-body model).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from flexred.errors import DimensionError

__all__ = ["ProjectedSecondOrder", "project_matrix", "project_second_order"]


def _transpose(X: np.ndarray) -> np.ndarray:
    return np.swapaxes(X, -1, -2)


def project_matrix(X: np.ndarray | None, V: np.ndarray, W: np.ndarray | None = None) -> np.ndarray:
    """``Wᵀ X V`` (``W = V`` when None: Galerkin, symmetrized).

    Parameters
    ----------
    X : ndarray, shape (..., n, n) or (n,), or None
        The matrix (or a stack of them), the diagonal of a diagonal matrix, or None for the identity.
    V : ndarray, shape (n, r)
        Trial basis.
    W : ndarray, shape (n, r), optional
        Test basis (Petrov--Galerkin); the result is then not symmetrized.

    Returns
    -------
    ndarray, shape (..., r, r)
    """
    Wt = _transpose(V if W is None else W)
    if X is None:
        reduced = Wt @ V
    elif np.ndim(X) == 1:
        reduced = (Wt * X) @ V
    else:
        reduced = Wt @ X @ V
    if W is None:
        reduced = (reduced + _transpose(reduced)) / 2
    return reduced


@dataclass(frozen=True, eq=False)
class ProjectedSecondOrder:
    """The reduced matrices of :func:`project_second_order` (None where the full model had none).

    Attributes
    ----------
    M, D, K : ndarray, shape (..., r, r) or None
        Reduced mass, damping and stiffness matrices (units of the full ones times those of ``V``, ``W``).
    B : ndarray, shape (r, m) or None
    C, C_velocity, C_acceleration : ndarray, shape (..., p, r) or None
    """

    M: np.ndarray | None
    D: np.ndarray | None
    K: np.ndarray | None
    B: np.ndarray | None
    C: np.ndarray | None
    C_velocity: np.ndarray | None = None
    C_acceleration: np.ndarray | None = None


def project_second_order(
    V: np.ndarray,
    *,
    M: np.ndarray | None = None,
    K: np.ndarray | None = None,
    D: np.ndarray | None = None,
    B: np.ndarray | None = None,
    C: np.ndarray | None = None,
    C_velocity: np.ndarray | None = None,
    C_acceleration: np.ndarray | None = None,
    W: np.ndarray | None = None,
    identity_mass: bool = False,
) -> ProjectedSecondOrder:
    r"""The (Petrov--)Galerkin projection of ``M q'' + D q' + K q = B u``, ``y = C q + C_v q' + C_a q''``.

    Parameters
    ----------
    V : ndarray, shape (n, r)
        Trial basis, ``q ≈ V ξ``.
    M, K, D : ndarray, shape (..., n, n) or (n,), optional
        Mass, stiffness and damping matrices (stacks allowed; a vector is a diagonal matrix). A matrix
        that is not given is not projected (None in the result), except ``M`` with ``identity_mass``.
    B : ndarray, shape (n, m), optional
    C, C_velocity, C_acceleration : ndarray, shape (..., p, n), optional
    W : ndarray, shape (n, r), optional
        Test basis (Petrov--Galerkin); default ``V`` (Galerkin, reduced ``M, D, K`` symmetrized).
    identity_mass : bool, optional
        ``M`` is the identity (modal coordinates): ``M_r = Wᵀ V``.

    Returns
    -------
    ProjectedSecondOrder

    Raises
    ------
    DimensionError
        ``V`` not 2-D, ``W`` not of the shape of ``V``, or a matrix whose size does not match ``V``'s rows.

    Examples
    --------
    >>> import numpy as np
    >>> from flexred.reduction.algorithms.projection import project_second_order
    >>> V = np.array([[1.0], [1.0]]) / np.sqrt(2.0)
    >>> red = project_second_order(V, M=np.eye(2), K=np.array([[2.0, -1.0], [-1.0, 2.0]]), B=np.array([[1.0], [0.0]]))
    >>> red.K, red.B
    (array([[1.]]), array([[0.70710678]]))
    """
    V = np.asarray(V, dtype=float)
    if V.ndim != 2:
        raise DimensionError(f"V must be a 2-D basis (n, r), got shape {V.shape}")
    n = V.shape[0]
    if W is not None:
        W = np.asarray(W, dtype=float)
        if W.shape != V.shape:
            raise DimensionError(f"W has shape {W.shape}; it must have the shape of V, {V.shape}")
    Wt = _transpose(V if W is None else W)
    for name, X in (("M", M), ("K", K), ("D", D), ("B", B)):
        if X is not None and np.shape(X)[-2 if np.ndim(X) > 1 else -1] != n:
            raise DimensionError(f"{name} has shape {np.shape(X)}; its rows must match V's {n}")
    for name, X in (("C", C), ("C_velocity", C_velocity), ("C_acceleration", C_acceleration)):
        if X is not None and np.shape(X)[-1] != n:
            raise DimensionError(f"{name} has shape {np.shape(X)}; its columns must match V's {n}")

    def matrix(X):
        return None if X is None else project_matrix(X, V, W)

    def columns(X):
        return None if X is None else np.asarray(X) @ V

    return ProjectedSecondOrder(
        M=project_matrix(None, V, W) if identity_mass else matrix(M),
        D=matrix(D),
        K=matrix(K),
        B=None if B is None else Wt @ np.asarray(B),
        C=columns(C),
        C_velocity=columns(C_velocity),
        C_acceleration=columns(C_acceleration),
    )
