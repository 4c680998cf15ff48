r"""A URDF link made flexible: the link builder's spec, and its integrals in SI units for the URDF energies.

The flexible link is the one of :func:`flexred.models.links.flexible_link` (the same spec a
:func:`~flexred.models.links.planar_chain` takes): shifted-Legendre assumed modes or cubic
Hermite elements, clamped or pinned, with or without foreshortening, a tip mass and inertia; its
integrals are the exact rationals of :func:`flexred.models.link_shapes.shape_integrals`. This
module keeps what is URDF-specific:

* :func:`urdf_flexible_link` — a spec from the URDF shorthand ``{"EI", "mass_per_length",
  "n_modes"[, "length", "foreshortening", "EI_out", "GJ", "polar_inertia_per_length"]}`` or ``(EI, mass_per_length, n_modes)`` (the CLI's
  ``--flexible LINK=EI,MASS_PER_LENGTH,N_MODES``), mapped onto ``flexible_link`` with the URDF's
  length; a ``FlexibleLink`` is checked against it (its length must be the URDF's).
* :class:`BeamModalIntegrals` — the shape integrals scaled by the link's length, mass per length
  and stiffness (floats, SI), in the form :mod:`flexred.models.urdf_energies` uses: with the
  deflection :math:`w(s) = \sum_k φ_k(s) δ_k` (:math:`φ_k(s) = L^{p_k}ψ_k(s/L)`),
  ``a = ∫ρφ``, ``b = ∫ρ s φ``, ``c = ∫ρφφᵀ``, ``K = EI ∫φ''φ''ᵀ``, and the foreshortening
  :math:`u(s) = -\tfrac12\int_0^s w'^2`: ``u(L) = -½ δᵀ S_L δ``, ``∫ρu = -½ δᵀ S_0 δ``,
  ``∫ρ s u = -½ δᵀ S_1 δ``.
"""

from __future__ import annotations

import dataclasses
import numbers
from dataclasses import dataclass
from typing import Mapping

import numpy as np
import sympy as sp

from flexred.errors import FlexredTypeError, FlexredValueError, UrdfError
from flexred.models.link_specs import FlexibleLink, flexible_link
from flexred.models.link_torsion import cross_mass

__all__ = ["BeamModalIntegrals", "beam_integrals", "urdf_flexible_link"]

_SHORTHAND_KEYS = ("EI", "mass_per_length", "n_modes", "length", "foreshortening", "EI_out", "GJ",
                   "polar_inertia_per_length")  # fmt: skip
_SPATIAL_KEYS = ("EI_out", "GJ", "polar_inertia_per_length")


def _positive(value, key: str, name: str) -> float:
    try:
        x = float(value)
    except (TypeError, ValueError):
        raise FlexredTypeError(f"{name}: {key} = {value!r} is not a number") from None
    if not (np.isfinite(x) and x > 0):
        raise FlexredValueError(f"{name}: {key} = {x} must be positive and finite")
    return x


def urdf_flexible_link(spec, length: float, *, name: str = "flexible link") -> FlexibleLink:
    """The :class:`~flexred.models.links.FlexibleLink` of a URDF link ``length`` [m] long.

    Parameters
    ----------
    spec : FlexibleLink, mapping or tuple
        ``flexible_link(length, EI, mass_per_length, n_modes=... | n_elements=..., ...)`` (its
        length must be the URDF's, to 1e-9 relative; None: the URDF's); a mapping ``{"EI": [N m²],
        "mass_per_length": [kg/m], "n_modes": int (default 2), "length": [m] (optional, must be the
        URDF's), "foreshortening": bool (default True), "EI_out": [N m²], "GJ": [N m²],
        "polar_inertia_per_length": [kg m] (optional: the spatial link, docs/urdf.md)}``; or
        ``(EI, mass_per_length, n_modes)``. The shorthand gives clamped assumed modes.
    length : float
        The distance from the link's joint to the next joint in the URDF [m].
    name : str
        How messages name the spec (e.g. ``"flexible['link1']"``).

    Raises
    ------
    FlexredValueError
        Unknown or missing keys, a value that is not positive and finite, ``n_modes`` not an
        integer in 1..8; ``GJ`` without ``polar_inertia_per_length`` (or the other way round);
        (:class:`~flexred.errors.UrdfError`) a length that is not the URDF's.
    FlexredTypeError
        Another type; a link with symbolic (sympy) parameters.
    """
    if isinstance(spec, FlexibleLink):
        link = spec
        if link.length is None:  # the URDF's length
            link = dataclasses.replace(link, length=sp.Float(length))
        for key in ("length", "EI", "mass_per_length", "tip_mass", "tip_inertia", "tip_polar_inertia") + _SPATIAL_KEYS:
            value = getattr(link, key)
            if value is not None and not value.is_number:
                raise FlexredTypeError(
                    f"{name}: {key} = {value} is symbolic; a URDF link needs numbers (parameters are not "
                    "supported on URDF arms)"
                )
        given = float(link.length)
        if abs(given - length) > 1e-9 * length:
            raise UrdfError(
                f"{name}: length = {given} m, but the URDF puts the next joint {length} m from its joint; "
                f"give flexible_link(length={length}, ...)"
            )
        return link
    if isinstance(spec, Mapping):
        unknown = set(spec) - set(_SHORTHAND_KEYS)
        if unknown:
            raise FlexredValueError(f"{name}: unknown keys {sorted(unknown)}; allowed: {', '.join(_SHORTHAND_KEYS)}")
        missing = {"EI", "mass_per_length"} - set(spec)
        if missing:
            raise FlexredValueError(
                f"{name}: missing {sorted(missing)} (EI [N m²] and mass_per_length [kg/m] are required)"
            )
        EI, rho, n, given = spec["EI"], spec["mass_per_length"], spec.get("n_modes", 2), spec.get("length")
        foreshortening = spec.get("foreshortening", True)
        spatial = {key: spec[key] for key in _SPATIAL_KEYS if spec.get(key) is not None}
    elif isinstance(spec, (tuple, list)) and len(spec) == 3:
        (EI, rho, n), given, foreshortening, spatial = spec, None, True, {}
    else:
        raise FlexredTypeError(
            f"{name}: expected flexible_link(...), a mapping or (EI, mass_per_length, n_modes), "
            f"got {type(spec).__name__}"
        )
    EI, rho = _positive(EI, "EI", name), _positive(rho, "mass_per_length", name)
    if isinstance(n, bool) or not isinstance(n, (numbers.Integral, np.integer)) or not 1 <= int(n) <= 8:
        raise FlexredValueError(f"{name}: n_modes = {n!r} must be an integer from 1 to 8")
    if given is not None:
        given = _positive(given, "length", name)
        if abs(given - length) > 1e-9 * length:
            raise UrdfError(
                f"{name}: length = {given} m, but the URDF puts the next joint {length} m from its joint; "
                f"leave length out or give {length}"
            )
    if not isinstance(foreshortening, bool):
        raise FlexredTypeError(f"{name}: foreshortening = {foreshortening!r} must be True or False")
    spatial = {key: _positive(value, key, name) for key, value in spatial.items()}
    try:
        return flexible_link(length, EI, rho, n_modes=int(n), foreshortening=foreshortening, **spatial)
    except FlexredValueError as error:
        raise FlexredValueError(f"{name}: {error}") from None


@dataclass(frozen=True)
class BeamModalIntegrals:
    """A flexible link's shape integrals in SI units (see the module docstring); ``n`` coordinates.

    Attributes
    ----------
    length : float
        ``L`` [m].
    mass, first_moment, second_moment : float
        ``∫ρ ds`` [kg], ``∫ρ s ds`` [kg m], ``∫ρ s² ds`` [kg m²].
    a, b : numpy.ndarray, shape (n,)
        ``∫ρ φ_k ds``, ``∫ρ s φ_k ds``.
    c : numpy.ndarray, shape (n, n)
        ``∫ρ φ_k φ_l ds``.
    stiffness : numpy.ndarray, shape (n, n)
        ``EI ∫ φ_k'' φ_l'' ds``.
    tip_deflection, tip_slope, root_slope : numpy.ndarray, shape (n,)
        ``φ_k(L)``, ``φ_k'(L)``, ``φ_k'(0)``.
    shortening_tip, shortening_mean, shortening_moment : numpy.ndarray, shape (n, n)
        ``S_L``, ``S_0``, ``S_1`` of the module docstring (zeros when ``foreshortening`` is False).
    labels : tuple of str
        The coordinates' labels (``e1..`` modes [m]; ``w<j>`` [m], ``s<j>`` [rad] elements).
    kind, boundary : str
        ``"modes"`` or ``"elements"``; ``"clamped"`` or ``"pinned"``.
    foreshortening : bool
    tip_mass, tip_inertia : float
        [kg], [kg m²] (the inertia about the bending normal; about both bending normals when the
        link bends out of its plane).
    out_of_plane : BeamModalIntegrals or None
        The out-of-plane bending's integrals (``EI_out``, clamped shapes, labels ``v<k>``, or
        ``vw<j>``, ``vs<j>`` for elements), or None.
    cross_mass : numpy.ndarray, shape (n, n_out), or None
        ``∫ρ φ_k φ^o_l ds`` between the in-plane and out-of-plane shapes.
    twist_mass, twist_stiffness : numpy.ndarray, shape (n_t, n_t), or None
        ``∫ρI_p χ_k χ_l ds`` [kg m²], ``GJ ∫χ_k' χ_l' ds`` [N m] of the twist (:mod:`flexred.models.link_torsion`).
    twist_mean : numpy.ndarray, shape (n_t,), or None
        ``∫ρI_p χ_k ds`` [kg m²].
    twist_tip : numpy.ndarray, shape (n_t,), or None
        ``χ_k(L)``.
    twist_labels : tuple of str
        ``t1..`` [rad].
    polar_inertia : float
        ``∫ρI_p ds`` [kg m²] (0 without twist).
    tip_polar_inertia : float
        The tip body's inertia about the axis [kg m²].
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
    root_slope: np.ndarray
    shortening_tip: np.ndarray
    shortening_mean: np.ndarray
    shortening_moment: np.ndarray
    labels: tuple
    kind: str
    boundary: str
    foreshortening: bool
    tip_mass: float = 0.0
    tip_inertia: float = 0.0
    out_of_plane: "BeamModalIntegrals | None" = None
    cross_mass: np.ndarray | None = None
    twist_mass: np.ndarray | None = None
    twist_stiffness: np.ndarray | None = None
    twist_mean: np.ndarray | None = None
    twist_tip: np.ndarray | None = None
    twist_labels: tuple = ()
    polar_inertia: float = 0.0
    tip_polar_inertia: float = 0.0

    @property
    def spatial(self) -> bool:
        """True when the link bends out of its plane, twists or has a polar tip inertia."""
        return self.out_of_plane is not None or self.twist_mass is not None or self.tip_polar_inertia != 0.0

    @property
    def n_modes(self) -> int:
        """The number of the link's coordinates."""
        return len(self.a)

    def describe(self) -> str:
        """E.g. ``"2 modes, clamped"``."""
        count = self.n_modes if self.kind == "modes" else self.n_modes // 2
        kind = self.kind if count != 1 else self.kind[:-1]
        spatial = (", out of plane" if self.out_of_plane is not None else "") + (
            ", torsion" if self.twist_mass is not None else ""
        )
        return f"{count} {kind}, {self.boundary}" + ("" if self.foreshortening else ", no foreshortening") + spatial


def _out_of_plane_label(label: str) -> str:
    return "v" + label[1:] if label.startswith("e") else "v" + label


def beam_integrals(link: FlexibleLink) -> BeamModalIntegrals:
    """The integrals of ``link`` (numeric parameters) in SI units, from its exact shape integrals."""
    beam = _planar_beam_integrals(link)
    if not link.spatial:
        return beam
    L, rho = beam.length, float(link.mass_per_length)
    extra = {"tip_polar_inertia": float(link.tip_polar_inertia)}
    if link.EI_out is not None:
        plain = dataclasses.replace(link, EI=link.EI_out, boundary="clamped", EI_out=None, GJ=None,
                                    polar_inertia_per_length=None, tip_polar_inertia=sp.Integer(0))  # fmt: skip
        out = _planar_beam_integrals(plain)
        out = dataclasses.replace(out, labels=tuple(_out_of_plane_label(x) for x in out.labels))
        Lp_in, Lp_out = L ** np.array(link.integrals.powers), L ** np.array(plain.integrals.powers)
        cross = np.array([[float(x) for x in row] for row in cross_mass(link.kind, link.boundary, link.count)])
        extra.update(out_of_plane=out, cross_mass=rho * L * cross * np.outer(Lp_in, Lp_out))
    if link.GJ is not None:
        t = link.torsion_integrals
        rho_ip = float(link.polar_inertia_per_length)
        extra.update(
            twist_mass=rho_ip * L * np.array([[float(x) for x in row] for row in t.mass]),
            twist_stiffness=float(link.GJ) / L * np.array([[float(x) for x in row] for row in t.stiffness]),
            twist_mean=rho_ip * L * np.array([float(x) for x in t.mean]), twist_tip=np.array([float(x) for x in t.tip]), twist_labels=t.labels, polar_inertia=rho_ip * L,
        )  # fmt: skip
    return dataclasses.replace(beam, **extra)


def _planar_beam_integrals(link: FlexibleLink) -> BeamModalIntegrals:
    """The in-plane bending's integrals of ``link`` in SI units."""
    s = link.integrals
    L, rho, EI = float(link.length), float(link.mass_per_length), float(link.EI)
    P = np.array(s.powers)
    Lp = L**P
    Lpp = np.outer(Lp, Lp)

    def m(A):
        return np.array([[float(x) for x in row] for row in A]) * Lpp

    def v(b):
        return np.array([float(x) for x in b]) * Lp

    fs = 1.0 if link.foreshortening else 0.0
    return BeamModalIntegrals(
        length=L, mass=rho * L, first_moment=rho * L**2 / 2, second_moment=rho * L**3 / 3,
        a=rho * L * v(s.mean), b=rho * L**2 * v(s.moment), c=rho * L * m(s.mass), stiffness=EI / L**3 * m(s.stiffness),
        tip_deflection=v(s.tip), tip_slope=v(s.tip_slope) / L, root_slope=v(s.root_slope) / L,
        shortening_tip=fs * m(s.shortening) / L, shortening_mean=fs * rho * m(s.shortening_mean),
        shortening_moment=fs * rho * L * m(s.shortening_moment), labels=s.labels, kind=s.kind, boundary=s.boundary,
        foreshortening=link.foreshortening, tip_mass=float(link.tip_mass), tip_inertia=float(link.tip_inertia),
    )  # fmt: skip
