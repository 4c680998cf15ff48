r"""The specs of a chain's joints and links: :func:`joint`, :func:`rigid_link`, :func:`flexible_link`.

One spec for every arm builder: :func:`flexred.models.links.planar_chain` (planar chains) and
:meth:`ArmModel.from_urdf <flexred.models.arm.ArmModel.from_urdf>` (URDF robots,
:mod:`flexred.models.urdf_beam`) take the same :class:`FlexibleLink`. The builders only check and
hold their arguments (numbers or sympy expressions) and the link's exact shape integrals
(:mod:`flexred.models.link_shapes`); the energies are the arm builders'. Re-exported by
:mod:`flexred.models.links`.

Examples
--------
>>> link = flexible_link(1.0, 60.0, 1.2, n_modes=2)
>>> link.kind, link.count, link.boundary, link.foreshortening
('modes', 2, 'clamped', True)
"""

from __future__ import annotations

import numbers
from dataclasses import dataclass
from typing import Any

import sympy as sp

from flexred.errors import FlexredTypeError, FlexredValueError
from flexred.models.link_shapes import BOUNDARIES, ShapeIntegrals, shape_integrals
from flexred.models.link_torsion import TorsionIntegrals, torsion_integrals

__all__ = [
    "FlexibleLink",
    "Joint",
    "RigidLink",
    "checked_quantity",
    "checked_signed",
    "flexible_link",
    "joint",
    "rigid_link",
]


def checked_quantity(value: Any, name: str, *, positive: bool) -> sp.Expr:
    """A number (checked: finite, ``> 0`` if ``positive`` else ``>= 0``) or a sympy expression (a parameter), as sympy."""
    if isinstance(value, sp.Expr) and not value.is_number:
        return value
    if isinstance(value, bool) or not isinstance(value, (numbers.Real, sp.Expr)):
        raise FlexredTypeError(
            f"{name} must be a real number or a sympy expression, got {value!r} ({type(value).__name__})"
        )
    number = float(value)
    if not number == number or number in (float("inf"), float("-inf")):
        raise FlexredValueError(f"{name} must be finite, got {name}={value!r}")
    if positive and not number > 0:
        raise FlexredValueError(f"{name} must be > 0, got {name}={value!r}")
    if not positive and number < 0:
        raise FlexredValueError(f"{name} must be >= 0, got {name}={value!r}")
    return sp.Integer(int(number)) if number == int(number) and abs(number) < 2**53 else sp.Float(number)


def checked_signed(value: Any, name: str) -> sp.Expr:
    """A real number of either sign (checked) or a sympy expression."""
    if isinstance(value, numbers.Real) and not isinstance(value, bool) and value < 0:
        return -checked_quantity(-value, name, positive=False)
    return checked_quantity(value, name, positive=False)


@dataclass(frozen=True)
class Joint:
    """A revolute joint driven by a motor through a gear (see :func:`joint`).

    Attributes
    ----------
    motor_inertia : sympy.Expr
        Rotor inertia ``J_m`` [kg m²] (about the rotor's axis).
    gear_ratio : sympy.Expr
        ``n`` (rotor angle per joint angle) [1].
    mass : sympy.Expr
        Point mass at the joint (the motor's stator and housing) [kg].
    """

    motor_inertia: sp.Expr
    gear_ratio: sp.Expr
    mass: sp.Expr


def joint(motor_inertia=0.0, gear_ratio=1.0, *, mass=0.0) -> Joint:
    """A revolute joint: motor rotor inertia [kg m²], gear ratio [1] (> 0), stator point mass [kg].

    Raises
    ------
    FlexredTypeError, FlexredValueError
        A value that is not a real number (or sympy expression), negative, or a gear ratio <= 0.
    """
    return Joint(checked_quantity(motor_inertia, "motor_inertia", positive=False), checked_quantity(gear_ratio, "gear_ratio", positive=True),
                 checked_quantity(mass, "mass", positive=False))  # fmt: skip


@dataclass(frozen=True)
class RigidLink:
    """A rigid link (see :func:`rigid_link`); lengths [m], masses [kg], inertias [kg m²]."""

    length: sp.Expr
    mass: sp.Expr
    center_of_mass: sp.Expr
    inertia: sp.Expr
    tip_mass: sp.Expr
    tip_inertia: sp.Expr


def rigid_link(length, mass, *, center_of_mass=None, inertia=None, tip_mass=0.0, tip_inertia=0.0) -> RigidLink:
    """A rigid link from its joint to the next joint (or its tip) along its axis.

    Parameters
    ----------
    length : float or sympy.Expr
        Distance from the joint to the next joint [m] (> 0).
    mass : float or sympy.Expr
        [kg] (>= 0).
    center_of_mass : float or sympy.Expr, optional
        Distance of the centre of mass from the joint along the axis [m]; default ``length / 2``.
    inertia : float or sympy.Expr, optional
        About the centre of mass [kg m²]; default a slender rod's ``mass length² / 12``.
    tip_mass, tip_inertia : float or sympy.Expr, optional
        A payload at the far end [kg], [kg m²].
    """
    L = checked_quantity(length, "length", positive=True)
    m = checked_quantity(mass, "mass", positive=False)
    c = L / 2 if center_of_mass is None else checked_quantity(center_of_mass, "center_of_mass", positive=False)
    inertia_ = m * L**2 / 12 if inertia is None else checked_quantity(inertia, "inertia", positive=False)
    return RigidLink(L, m, c, inertia_, checked_quantity(tip_mass, "tip_mass", positive=False),
                     checked_quantity(tip_inertia, "tip_inertia", positive=False))  # fmt: skip


@dataclass(frozen=True)
class FlexibleLink:
    """A flexible link (see :func:`flexible_link`).

    Attributes
    ----------
    length, EI, mass_per_length, tip_mass, tip_inertia : sympy.Expr
        [m], [N m²], [kg/m], [kg], [kg m²].
    kind : {"modes", "elements"}
    count : int
        Number of assumed modes or of elements.
    boundary : {"clamped", "pinned"}
    foreshortening : bool
    EI_out : sympy.Expr or None
        Out-of-plane bending stiffness [N m²] (None: no out-of-plane deflection).
    GJ, polar_inertia_per_length : sympy.Expr or None
        Torsion stiffness [N m²] and the sections' polar mass moment per length ``ρI_p`` [kg m]
        (None: no twist).
    tip_polar_inertia : sympy.Expr
        The tip body's inertia about the link's axis [kg m²].

    A ``length`` of None stands for the URDF's joint-to-joint length (``ArmModel.from_urdf`` fills it in).
    """

    length: sp.Expr
    EI: sp.Expr
    mass_per_length: sp.Expr
    tip_mass: sp.Expr
    tip_inertia: sp.Expr
    kind: str
    count: int
    boundary: str
    foreshortening: bool
    EI_out: sp.Expr | None = None
    GJ: sp.Expr | None = None
    polar_inertia_per_length: sp.Expr | None = None
    tip_polar_inertia: sp.Expr = sp.Integer(0)

    @property
    def spatial(self) -> bool:
        """True when the link bends out of its plane, twists, or carries a polar tip inertia."""
        return self.EI_out is not None or self.GJ is not None or self.tip_polar_inertia != 0

    @property
    def torsion_integrals(self) -> TorsionIntegrals | None:
        """The integrals of the twist (same kind and count as the bending shapes), or None without ``GJ``."""
        return None if self.GJ is None else torsion_integrals(self.kind, self.count)

    @property
    def integrals(self) -> ShapeIntegrals:
        """The exact shape integrals of the in-plane deflection (cached by ``(kind, boundary, count)``)."""
        return shape_integrals(self.kind, self.boundary, self.count)

    @property
    def out_of_plane_integrals(self) -> ShapeIntegrals | None:
        """The integrals of the out-of-plane deflection (clamped: the joint's bearing holds it), or None."""
        return None if self.EI_out is None else shape_integrals(self.kind, "clamped", self.count)


def flexible_link(length, EI, mass_per_length, *, tip_mass=0.0, tip_inertia=0.0, n_modes=None, n_elements=None,
                  boundary: str = "clamped", foreshortening: bool = True, EI_out=None, GJ=None,
                  polar_inertia_per_length=None, tip_polar_inertia=0.0) -> FlexibleLink:  # fmt: skip
    r"""A uniform Euler–Bernoulli link bending in the plane of the chain (and optionally out of it, and twisting).

    Parameters
    ----------
    length : float, sympy.Expr or None
        ``L`` [m] (> 0); None (on a URDF link only): the URDF's distance from the link's joint to
        the next joint (:func:`flexred.models.urdf_lengths.urdf_link_length`).
    EI : float or sympy.Expr
        In-plane bending stiffness [N m²] (> 0).
    mass_per_length : float or sympy.Expr
        ``ρA`` [kg/m] (> 0).
    tip_mass, tip_inertia : float or sympy.Expr, optional
        Point mass [kg] and rotary inertia [kg m²] at the tip (the rotary inertia acts in the
        plane), e.g. the next joint's stator, a payload.
    n_modes, n_elements : int
        Exactly one: assumed modes (shifted-Legendre polynomial shapes, coordinates ``e<i>_<k>``
        [m]) or cubic Hermite elements (nodal ``w<i>_<j>`` [m], ``s<i>_<j>`` [rad]), see
        :mod:`flexred.models.link_shapes`.
    boundary : {"clamped", "pinned"}
        The link's frame: the root tangent (``w(0) = w'(0) = 0``) or the chord to the tip
        (``w(0) = w(L) = 0``, root slope free; the joint angle is still the root tangent's).
    foreshortening : bool
        Include the second-order axial displacement ``u = -½ ∫ w'²`` (geometric stiffening).
    EI_out : float or sympy.Expr, optional
        Out-of-plane bending stiffness [N m²]: adds an out-of-plane deflection (clamped shapes,
        coordinates ``v<i>_<k>`` [m]; on a URDF link ``<link>_v<k>``); on a planar chain, only on
        its last link.
    GJ : float or sympy.Expr, optional
        Torsion stiffness [N m²] (> 0): adds the twist about the link's axis (clamped-free shaft
        shapes of :mod:`flexred.models.link_torsion`, the same kind and count as the bending ones,
        coordinates ``<link>_t<k>`` [rad]); URDF links only. Needs ``polar_inertia_per_length``.
    polar_inertia_per_length : float or sympy.Expr, optional
        ``ρI_p`` [kg m] (> 0), the sections' mass moment of inertia about the axis per length
        (a tube of density ρ: ``ρ π (r_o⁴ - r_i⁴)/2``); required with ``GJ``, refused without.
    tip_polar_inertia : float or sympy.Expr, optional
        The tip body's inertia about the link's axis [kg m²] (>= 0); URDF links only.

    Returns
    -------
    FlexibleLink

    Raises
    ------
    FlexredTypeError, FlexredValueError
        Neither or both of ``n_modes``, ``n_elements``; a count that is not an integer >= 1; an
        unknown ``boundary``; a non-positive length, stiffness or mass per length; ``GJ`` without
        ``polar_inertia_per_length`` or the other way round.
    """
    if (n_modes is None) == (n_elements is None):
        raise FlexredValueError(
            f"give exactly one of n_modes and n_elements, got n_modes={n_modes!r}, n_elements={n_elements!r}"
        )
    kind, count = ("modes", n_modes) if n_modes is not None else ("elements", n_elements)
    if boundary not in BOUNDARIES:
        raise FlexredValueError(f"boundary={boundary!r} is not allowed; one of {BOUNDARIES} is required")
    if not isinstance(foreshortening, bool):
        raise FlexredTypeError(f"foreshortening must be True or False, got {foreshortening!r}")
    if (GJ is None) != (polar_inertia_per_length is None):
        raise FlexredValueError(
            "give both GJ [N m²] and polar_inertia_per_length [kg m] for a twisting link, or neither; got "
            f"GJ={GJ!r}, polar_inertia_per_length={polar_inertia_per_length!r}"
        )
    link = FlexibleLink(
        None if length is None else checked_quantity(length, "length", positive=True), checked_quantity(EI, "EI", positive=True),
        checked_quantity(mass_per_length, "mass_per_length", positive=True), checked_quantity(tip_mass, "tip_mass", positive=False),
        checked_quantity(tip_inertia, "tip_inertia", positive=False), kind, count, boundary, foreshortening,
        None if EI_out is None else checked_quantity(EI_out, "EI_out", positive=True),
        None if GJ is None else checked_quantity(GJ, "GJ", positive=True),
        None if GJ is None else checked_quantity(polar_inertia_per_length, "polar_inertia_per_length", positive=True),
        checked_quantity(tip_polar_inertia, "tip_polar_inertia", positive=False),
    )  # fmt: skip
    link.integrals  # validates count (and computes the integrals once)
    link.torsion_integrals
    return link
