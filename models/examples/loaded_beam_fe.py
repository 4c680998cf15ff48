r"""A finite-element cantilever under an axial load: the independent reference of geometric stiffening.

A uniform Euler–Bernoulli cantilever (clamped at ``x = 0``, length ``L``, ``ρA``, ``EI``, tip mass
``m_t``) under an axial force ``N(x)`` (tension positive) has the small vibrations

.. math::

    (K + K_G - \Omega^2 M_\perp)\,\phi = \omega^2 M\,\phi, \qquad
    K_G = \int_0^L N(x)\, N'(x)^T N'(x)\, dx

with the consistent cubic Hermite mass and stiffness matrices of
:func:`flexred.models.examples.fe_arm.beam_element_matrices` and the geometric stiffness of
``N(x)`` integrated by five-point Gauss–Legendre quadrature per element (exact for the
polynomial loads below). Loads (:func:`axial_force`):

* ``"centrifugal"``: a beam on a hub of zero radius turning at ``Ω`` [rad/s],
  ``N = ρA Ω² (L² - x²)/2 + m_t Ω² L``; in the plane of rotation the centrifugal softening
  ``-Ω² M`` (every mass of the model moves transversely, the tip mass included) is added (``in_plane=True``); frequencies
  in the rotating frame.
* ``"gravity"``: a link along the vertical, ``N = ± g (ρA (L - x) + m_t)``: ``+`` hanging
  (tension), ``-`` standing up (compression).

This module shares nothing with :mod:`flexred.models.links` (the assumed-mode energies it
checks) except the textbook element matrices.

Examples
--------
>>> import numpy as np
>>> w = loaded_cantilever_frequencies(1.0, 1.0, 1.0, n_elements=20, load="centrifugal", rate=0.0)
>>> float(np.round(w[0], 4))
3.516
"""

from __future__ import annotations

import numpy as np
import scipy.linalg

from flexred.errors import FlexredValueError
from flexred.models.examples.fe_arm import beam_element_matrices

__all__ = ["axial_force", "loaded_cantilever_frequencies", "loaded_cantilever_matrices"]


def axial_force(x, L: float, rhoA: float, *, load: str, rate: float = 0.0, g: float = 9.81, tip_mass: float = 0.0,
                hanging: bool = True) -> np.ndarray:  # fmt: skip
    """The axial force ``N(x)`` [N] (tension positive) of the load (see the module docstring)."""
    x = np.asarray(x, dtype=float)
    if load == "centrifugal":
        return rhoA * rate**2 * (L**2 - x**2) / 2.0 + tip_mass * rate**2 * L
    if load == "gravity":
        return (1.0 if hanging else -1.0) * g * (rhoA * (L - x) + tip_mass)
    raise FlexredValueError(f"load={load!r} is not allowed; 'centrifugal' or 'gravity' is required")


def loaded_cantilever_matrices(L: float, EI: float, rhoA: float, *, n_elements: int, load: str, rate: float = 0.0,
                               in_plane: bool = False, g: float = 9.81, hanging: bool = True,
                               tip_mass: float = 0.0) -> tuple[np.ndarray, np.ndarray]:  # fmt: skip
    """Mass and effective stiffness ``(M, K + K_G [- Ω² M])`` of the loaded cantilever, (2 N, 2 N),
    coordinates ``w_1, w'_1, ..., w_N, w'_N`` (the clamped root removed). Arguments as
    :func:`loaded_cantilever_frequencies`."""
    N = int(n_elements)
    if N < 1:
        raise FlexredValueError(f"n_elements must be >= 1, got {n_elements!r}")
    h = L / N
    Me, Ke, _ = beam_element_matrices(h, rhoA, EI)
    size = 2 * (N + 1)
    M = np.zeros((size, size))
    K = np.zeros((size, size))
    KG = np.zeros((size, size))
    gauss_t, gauss_w = np.polynomial.legendre.leggauss(5)
    for e in range(N):
        dofs = slice(2 * e, 2 * e + 4)
        M[dofs, dofs] += Me
        K[dofs, dofs] += Ke
        for t, wgt in zip(gauss_t, gauss_w):
            s = (t + 1.0) / 2.0  # local coordinate in [0, 1]
            x = e * h + s * h
            # derivatives of the Hermite shapes with respect to x
            dN = np.array([(-6 * s + 6 * s**2) / h, 1 - 4 * s + 3 * s**2, (6 * s - 6 * s**2) / h, -2 * s + 3 * s**2])
            KG[dofs, dofs] += wgt * h / 2.0 * axial_force(x, L, rhoA, load=load, rate=rate, g=g, tip_mass=tip_mass,
                                                           hanging=hanging) * np.outer(dN, dN)  # fmt: skip
    M[-2, -2] += tip_mass  # the tip mass moves with the tip deflection w_N
    A = K + KG
    if load == "centrifugal" and in_plane:
        A = A - rate**2 * M  # every mass of the model moves transversely
    keep = slice(2, size)  # clamped root
    return M[keep, keep], A[keep, keep]


def loaded_cantilever_frequencies(L: float, EI: float, rhoA: float, *, n_elements: int, load: str, rate: float = 0.0,
                                  in_plane: bool = False, g: float = 9.81, hanging: bool = True,
                                  tip_mass: float = 0.0, count: int = 3) -> np.ndarray:  # fmt: skip
    """The lowest ``count`` bending frequencies [rad/s] of the loaded cantilever (ascending).

    Parameters
    ----------
    L, EI, rhoA : float
        Length [m], bending stiffness [N m²], mass per length [kg/m].
    n_elements : int
        Hermite elements (the frequencies converge as ``h⁴``).
    load : {"centrifugal", "gravity"}
    rate : float
        ``Ω`` [rad/s] (centrifugal).
    in_plane : bool
        Bending in the plane of rotation (adds the centrifugal softening ``-Ω² M``).
    g : float
        [m/s²] (gravity).
    hanging : bool
        Gravity pulls toward the tip (tension) or toward the root (standing up: compression).
    tip_mass : float
        [kg].
    count : int

    Returns
    -------
    numpy.ndarray, shape (count,)
        A negative entry ``-sqrt(|ω²|)`` is a divergence (buckled).
    """
    M, A = loaded_cantilever_matrices(L, EI, rhoA, n_elements=n_elements, load=load, rate=rate, in_plane=in_plane, g=g,
                                      hanging=hanging, tip_mass=tip_mass)  # fmt: skip
    w2 = scipy.linalg.eigh(A, M, eigvals_only=True)[:count]
    return np.sqrt(np.abs(w2)) * np.sign(w2)
