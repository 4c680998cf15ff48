"""The hand-over from the symbolic derivation (:mod:`models.manipulator`) to :mod:`codegen`."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import sympy as sp

__all__ = ["SymbolicModel"]


@dataclass(frozen=True)
class SymbolicModel:
    """A linear second-order model ``M(θ, p) q'' + K(θ, p) q = B u``, ``y = C q``, symbolically.

    Attributes
    ----------
    name : str
        ``"full13"``, ``"tangential"``, ``"radial"`` or ``"coupled"``.
    M, K : sympy.Matrix, shape (n, n)
        Mass and stiffness matrices in the symbols of ``angles`` and ``parameters`` only.
    B : numpy.ndarray, shape (n, m)
        Constant input matrix (generalized forces from the inputs).
    C : numpy.ndarray, shape (p, n)
        Constant output matrix (outputs from the coordinates).
    angles : tuple of sympy.Symbol
        The joint angles θ1, θ2, θ3 [rad], in this order (all three, also where M, K do not
        depend on some of them).
    parameters : tuple of sympy.Symbol
        The parameter symbols, in the order generated functions take them.
    coordinates, inputs, outputs : tuple of str
        Names of the generalized coordinates (n), inputs (m) and outputs (p).
    source_hash : str
        Hash of the energy expressions and of the generator version that produced ``M`` and ``K``.
    """

    name: str
    M: sp.Matrix
    K: sp.Matrix
    B: np.ndarray
    C: np.ndarray
    angles: tuple[sp.Symbol, ...]
    parameters: tuple[sp.Symbol, ...]
    coordinates: tuple[str, ...]
    inputs: tuple[str, ...]
    outputs: tuple[str, ...]
    source_hash: str
