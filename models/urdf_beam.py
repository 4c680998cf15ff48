r"""A flexible link's modal integrals from a small spec (EI, mass per length, number of modes).

A uniform Euler-Bernoulli beam of length ``L`` clamped at its joint, bending in one plane, with the
assumed-mode shapes ``φ_k(s) = (s/L)^(k+1)``, ``k = 1..n`` (each satisfies ``φ(0) = φ'(0) = 0``
and ``φ(L) = 1``): ``w(s, t) = Σ_k φ_k(s) δ_k(t)``. Every integral the energies need is a closed
form (a rational number times a power of ``L``):

.. math::

    a_k = ∫_0^L ρ φ_k\,ds = \frac{ρL}{k+2}, \qquad b_k = ∫_0^L ρ s φ_k\,ds = \frac{ρL^2}{k+3}, \qquad
    c_{kl} = ∫_0^L ρ φ_k φ_l\,ds = \frac{ρL}{k+l+3},

.. math::

    K_{kl} = EI ∫_0^L φ_k'' φ_l''\,ds = EI\,\frac{k(k+1)\,l(l+1)}{(k+l-1)\,L^3},

and the beam's mass ``ρL``, first moment ``ρL²/2`` and second moment ``ρL³/3``. The tip deflection is
``w(L) = Σ δ_k`` and the tip slope ``w'(L) = Σ (k+1) δ_k / L``.

The energies of :mod:`flexred.models.urdf_energies` use only a :class:`BeamModalIntegrals`, so a
richer link builder (other shapes, tip masses) can hand over its own integrals instead.
"""

from __future__ import annotations

from dataclasses import dataclass
from fractions import Fraction
from typing import Mapping

import numpy as np

from flexred.errors import FlexredTypeError, FlexredValueError

__all__ = ["BeamModalIntegrals", "FlexibleLinkSpec", "flexible_link_spec", "polynomial_beam"]


@dataclass(frozen=True)
class FlexibleLinkSpec:
    """A uniform flexible link, clamped at its joint, bending in the plane of its joint's motion.

    Attributes
    ----------
    EI : float
        Bending stiffness [N m²].
    mass_per_length : float
        [kg/m].
    n_modes : int
        Number of assumed modes (polynomial shapes, 1..8).
    length : float or None
        [m]; None: the distance from the link's joint to the next joint in the URDF (a given
        length must equal it).
    """

    EI: float
    mass_per_length: float
    n_modes: int = 2
    length: float | None = None


def flexible_link_spec(spec, *, name: str = "flexible link") -> FlexibleLinkSpec:
    """A :class:`FlexibleLinkSpec` from itself, a mapping ``{"EI", "mass_per_length", "n_modes"[, "length"]}``
    or a tuple ``(EI, mass_per_length, n_modes)``.

    Raises
    ------
    FlexredValueError
        A value that is not positive and finite, ``n_modes`` not an integer in 1..8, unknown keys.
    FlexredTypeError
        Another type.
    """
    if isinstance(spec, FlexibleLinkSpec):
        values = dict(EI=spec.EI, mass_per_length=spec.mass_per_length, n_modes=spec.n_modes, length=spec.length)
    elif isinstance(spec, Mapping):
        unknown = set(spec) - {"EI", "mass_per_length", "n_modes", "length"}
        if unknown:
            raise FlexredValueError(f"{name}: unknown keys {sorted(unknown)}; allowed: EI, mass_per_length, n_modes, length")
        missing = {"EI", "mass_per_length"} - set(spec)
        if missing:
            raise FlexredValueError(f"{name}: missing {sorted(missing)} (EI [N m²] and mass_per_length [kg/m] are required)")
        values = dict(EI=spec["EI"], mass_per_length=spec["mass_per_length"], n_modes=spec.get("n_modes", 2),
                      length=spec.get("length"))
    elif isinstance(spec, (tuple, list)) and len(spec) == 3:
        values = dict(EI=spec[0], mass_per_length=spec[1], n_modes=spec[2], length=None)
    else:
        raise FlexredTypeError(f"{name}: expected a FlexibleLinkSpec, a mapping or (EI, mass_per_length, n_modes), "
                               f"got {type(spec).__name__}")
    for key in ("EI", "mass_per_length") + (("length",) if values["length"] is not None else ()):
        try:
            x = float(values[key])
        except (TypeError, ValueError):
            raise FlexredTypeError(f"{name}: {key} = {values[key]!r} is not a number") from None
        if not (np.isfinite(x) and x > 0):
            raise FlexredValueError(f"{name}: {key} = {x} must be positive and finite")
        values[key] = x
    n = values["n_modes"]
    if isinstance(n, bool) or not isinstance(n, (int, np.integer)) or not 1 <= int(n) <= 8:
        raise FlexredValueError(f"{name}: n_modes = {n!r} must be an integer from 1 to 8")
    values["n_modes"] = int(n)
    return FlexibleLinkSpec(**values)


@dataclass(frozen=True)
class BeamModalIntegrals:
    """The closed-form integrals of a clamped beam's assumed modes (see the module docstring).

    Attributes
    ----------
    length : float
        ``L`` [m].
    mass, first_moment, second_moment : float
        ``∫ρ ds`` [kg], ``∫ρ s ds`` [kg m], ``∫ρ s² ds`` [kg m²].
    a, b : numpy.ndarray, shape (n,)
        ``∫ρ φ_k ds`` [kg], ``∫ρ s φ_k ds`` [kg m].
    c : numpy.ndarray, shape (n, n)
        ``∫ρ φ_k φ_l ds`` [kg].
    stiffness : numpy.ndarray, shape (n, n)
        ``EI ∫ φ_k'' φ_l'' ds`` [N/m].
    tip_deflection, tip_slope : numpy.ndarray, shape (n,)
        ``φ_k(L)`` [1] and ``φ_k'(L)`` [1/m].
    """

    length: float
    mass: float
    first_moment: float
    second_moment: float
    a: np.ndarray
    b: np.ndarray
    c: np.ndarray
    stiffness: np.ndarray
    tip_deflection: np.ndarray
    tip_slope: np.ndarray

    @property
    def n_modes(self) -> int:
        return len(self.a)


def polynomial_beam(spec: FlexibleLinkSpec, length: float) -> BeamModalIntegrals:
    """The integrals of the shapes ``(s/L)^(k+1)``, ``k = 1..spec.n_modes``, for a link of ``length`` [m]."""
    rho, L, n = spec.mass_per_length, float(length), spec.n_modes
    ks = range(1, n + 1)
    a = np.array([rho * L * float(Fraction(1, k + 2)) for k in ks])
    b = np.array([rho * L**2 * float(Fraction(1, k + 3)) for k in ks])
    c = np.array([[rho * L * float(Fraction(1, k + l + 3)) for l in ks] for k in ks])
    K = np.array([[spec.EI * float(Fraction(k * (k + 1) * l * (l + 1), k + l - 1)) / L**3 for l in ks] for k in ks])
    return BeamModalIntegrals(length=L, mass=rho * L, first_moment=rho * L**2 / 2, second_moment=rho * L**3 / 3, a=a, b=b,
                              c=c, stiffness=K, tip_deflection=np.ones(n), tip_slope=np.array([(k + 1) / L for k in ks]))
