"""Validated, immutable parameter sets of the manipulator (physical and normalized).

Physical parameters (SI units; :data:`PHYSICAL_NAMES`, the order of the ``full13`` model):
``J1, J2, J3`` joint (rotor-through-gear) inertias [kg m²], ``m2, m3`` point masses [kg],
``l2, l3`` link lengths [m], ``Kb2, Kb3`` bending stiffnesses ``EI/ℓ³`` [N/m], ``Kt2, Kt3``
torsional stiffnesses ``G I_p/ℓ`` [N m/rad].

Normalized parameters (eqs. 11-12; :data:`NORMALIZED_NAMES`, the order of the condensed models):

.. math::

    j_i = \\frac{J_i}{m_3 \\ell_3^2},\\quad m = \\frac{m_2}{m_3},\\quad \\ell = \\frac{\\ell_2}{\\ell_3},\\quad
    k = \\frac{K_{b2}}{K_{b3}},\\quad k_t = \\frac{K_{t2}}{K_{b3}\\ell_3^2},

with time ``ωt``, ``ω = sqrt(Kb3/m3)`` [rad/s], and torques ``τ/(Kb3 ℓ3²)``. ``k_t`` is link 2's
torsional stiffness: link 3's torsion moves no mass and drops out of every condensed model.

Every value must be a finite real number > 0 (a zero inertia or mass makes the condensed mass
matrix singular; a zero stiffness leaves a massless coordinate without stiffness).

Examples
--------
>>> p = NormalizedParameters.from_mapping({"j1": 1, "j2": 1, "j3": 1, "m": 1, "l": 1, "k": 1, "kt": 1})
>>> p["k"], p.as_array().shape
(1.0, (7,))
>>> normalize(physical_from_normalized(p))["kt"]
1.0
"""

from __future__ import annotations

import math
import numbers
from collections.abc import Mapping
from dataclasses import dataclass
from types import MappingProxyType
from typing import ClassVar

import numpy as np

from flexred.errors import FlexredTypeError, ParameterError

__all__ = [
    "PHYSICAL_NAMES",
    "NORMALIZED_NAMES",
    "Parameters",
    "PhysicalParameters",
    "NormalizedParameters",
    "normalize",
    "physical_from_normalized",
    "time_scale",
    "torque_scale",
    "validate_angles",
    "DEFAULT_NORMALIZED",
    "DEFAULT_PHYSICAL",
    "EXAMPLE2_SHIFT",
    "EXAMPLE2_RANGES",
    "CHOSEN_RANGES",
]

PHYSICAL_NAMES: tuple[str, ...] = ("J1", "J2", "J3", "m2", "m3", "l2", "l3", "Kb2", "Kb3", "Kt2", "Kt3")
NORMALIZED_NAMES: tuple[str, ...] = ("j1", "j2", "j3", "m", "l", "k", "kt")


def _check_value(kind: str, name: str, value) -> float:
    if isinstance(value, bool) or not isinstance(value, numbers.Real):
        raise FlexredTypeError(
            f"{kind} parameter {name}={value!r} has type {type(value).__name__}; a real number is required"
        )
    v = float(value)
    if not math.isfinite(v):
        raise ParameterError(f"{kind} parameter {name}={value!r} is not finite; a finite number > 0 is required")
    if v <= 0.0:
        what = "zero" if v == 0.0 else "negative"
        raise ParameterError(f"{kind} parameter {name}={value!r} is {what}; a finite number > 0 is required")
    return v


@dataclass(frozen=True)
class Parameters:
    """A complete, validated parameter set (base class; use a subclass).

    Attributes
    ----------
    values : numpy.ndarray, shape (n,)
        Read-only values in the order of ``NAMES``.
    """

    NAMES: ClassVar[tuple[str, ...]] = ()
    KIND: ClassVar[str] = ""
    values: np.ndarray

    def __post_init__(self):
        arr = np.array(self.values, dtype=object).reshape(-1)
        if arr.shape != (len(self.NAMES),):
            raise ParameterError(
                f"{self.KIND} parameters need {len(self.NAMES)} values {self.NAMES}, got {arr.shape[0]}"
            )
        checked = np.array([_check_value(self.KIND, n, v) for n, v in zip(self.NAMES, arr)], dtype=float)
        checked.setflags(write=False)
        object.__setattr__(self, "values", checked)

    @classmethod
    def from_mapping(cls, mapping: Mapping[str, float]):
        """Build from ``{name: value}`` with exactly the names in ``NAMES``.

        Raises
        ------
        ParameterError
            A name is missing or unknown (the message names it and lists the allowed names), or
            a value is not finite or not > 0.
        FlexredTypeError
            ``mapping`` is not a mapping, or a value is not a real number.
        """
        if not isinstance(mapping, Mapping):
            raise FlexredTypeError(
                f"mapping={mapping!r} has type {type(mapping).__name__}; a mapping name -> value is required"
            )
        unknown = [n for n in mapping if n not in cls.NAMES]
        if unknown:
            raise ParameterError(f"unknown {cls.KIND} parameter(s) {unknown}; allowed names are {cls.NAMES}")
        missing = [n for n in cls.NAMES if n not in mapping]
        if missing:
            raise ParameterError(f"missing {cls.KIND} parameter(s) {missing}; required names are {cls.NAMES}")
        return cls(values=np.array([mapping[n] for n in cls.NAMES], dtype=object))

    def __getitem__(self, name: str) -> float:
        if name not in self.NAMES:
            raise ParameterError(f"{name!r} is not a {self.KIND} parameter; allowed names are {self.NAMES}")
        return float(self.values[self.NAMES.index(name)])

    def as_dict(self) -> dict[str, float]:
        """``{name: value}`` in the order of ``NAMES``."""
        return {n: float(v) for n, v in zip(self.NAMES, self.values)}

    def as_array(self, names=None) -> np.ndarray:
        """Values as a float array, in the order of ``names`` (default ``NAMES``)."""
        if names is None:
            return np.array(self.values)
        return np.array([self[str(n)] for n in names])

    def replace(self, **changes):
        """A copy with some values changed (validated again)."""
        d = self.as_dict()
        unknown = [n for n in changes if n not in self.NAMES]
        if unknown:
            raise ParameterError(f"unknown {self.KIND} parameter(s) {unknown}; allowed names are {self.NAMES}")
        d.update(changes)
        return type(self).from_mapping(d)

    def __eq__(self, other):
        return type(other) is type(self) and bool(np.array_equal(self.values, other.values))

    def __hash__(self):
        return hash((type(self).__name__, self.values.tobytes()))


@dataclass(frozen=True, eq=False)
class PhysicalParameters(Parameters):
    """Physical parameters, names :data:`PHYSICAL_NAMES` (SI units, see the module docstring)."""

    NAMES: ClassVar[tuple[str, ...]] = PHYSICAL_NAMES
    KIND: ClassVar[str] = "physical"


@dataclass(frozen=True, eq=False)
class NormalizedParameters(Parameters):
    """Normalized parameters of eqs. 11-12, names :data:`NORMALIZED_NAMES` (dimensionless)."""

    NAMES: ClassVar[tuple[str, ...]] = NORMALIZED_NAMES
    KIND: ClassVar[str] = "normalized"


def _require(params, cls):
    if not isinstance(params, cls):
        raise FlexredTypeError(f"params={params!r} has type {type(params).__name__}; a {cls.__name__} is required")


def normalize(physical: PhysicalParameters) -> NormalizedParameters:
    """The normalized parameters of a physical set (``Kt3`` drops out).

    Parameters
    ----------
    physical : PhysicalParameters
        SI values (see the module docstring).

    Returns
    -------
    NormalizedParameters
        ``j1, j2, j3, m, l, k, kt`` (dimensionless).

    Raises
    ------
    FlexredTypeError
        ``physical`` is not a :class:`PhysicalParameters`.
    """
    _require(physical, PhysicalParameters)
    p = physical.as_dict()
    ref_inertia = p["m3"] * p["l3"] ** 2
    return NormalizedParameters.from_mapping({
        "j1": p["J1"] / ref_inertia,
        "j2": p["J2"] / ref_inertia,
        "j3": p["J3"] / ref_inertia,
        "m": p["m2"] / p["m3"],
        "l": p["l2"] / p["l3"],
        "k": p["Kb2"] / p["Kb3"],
        "kt": p["Kt2"] / (p["Kb3"] * p["l3"] ** 2),
    })  # fmt: skip


def physical_from_normalized(normalized: NormalizedParameters, *, m3: float = 1.0, l3: float = 1.0,
                             Kb3: float = 1.0, Kt3: float | None = None) -> PhysicalParameters:  # fmt: skip
    """A physical set with the given reference scales whose normalization is ``normalized``.

    Parameters
    ----------
    normalized : NormalizedParameters
    m3 : float, optional
        Tip mass [kg] (> 0).
    l3 : float, optional
        Length of link 3 [m] (> 0).
    Kb3 : float, optional
        Bending stiffness of link 3, ``EI/ℓ3³`` [N/m] (> 0).
    Kt3 : float, optional
        Torsional stiffness of link 3 [N m/rad]; no condensed model sees it. Default
        ``kt · Kb3 ℓ3²`` (same torsional stiffness ratio as link 2).

    Returns
    -------
    PhysicalParameters

    Raises
    ------
    FlexredTypeError
        ``normalized`` is not a :class:`NormalizedParameters`, or a scale is not a real number.
    ParameterError
        A scale is not finite or not > 0.
    """
    _require(normalized, NormalizedParameters)
    n = normalized.as_dict()
    for name, v in (("m3", m3), ("l3", l3), ("Kb3", Kb3)):
        _check_value("physical", name, v)
    ref_inertia = m3 * l3**2
    return PhysicalParameters.from_mapping({
        "J1": n["j1"] * ref_inertia, "J2": n["j2"] * ref_inertia, "J3": n["j3"] * ref_inertia,
        "m2": n["m"] * m3, "m3": m3, "l2": n["l"] * l3, "l3": l3, "Kb2": n["k"] * Kb3, "Kb3": Kb3,
        "Kt2": n["kt"] * Kb3 * l3**2, "Kt3": n["kt"] * Kb3 * l3**2 if Kt3 is None else Kt3,
    })  # fmt: skip


def time_scale(physical: PhysicalParameters) -> float:
    """``ω = sqrt(Kb3/m3)`` [rad/s]: normalized time is ``ω t``.

    Parameters
    ----------
    physical : PhysicalParameters

    Returns
    -------
    float
        ``ω`` [rad/s].
    """
    _require(physical, PhysicalParameters)
    return math.sqrt(physical["Kb3"] / physical["m3"])


def torque_scale(physical: PhysicalParameters) -> float:
    """``Kb3 ℓ3²`` [N m]: normalized torque is ``τ / (Kb3 ℓ3²)``.

    Parameters
    ----------
    physical : PhysicalParameters

    Returns
    -------
    float
        The torque scale [N m].
    """
    _require(physical, PhysicalParameters)
    return physical["Kb3"] * physical["l3"] ** 2


def validate_angles(angles, name: str = "angles") -> np.ndarray:
    """Check joint angles ``(θ1, θ2, θ3)`` [rad], one configuration (3,) or a batch (N, 3).

    Parameters
    ----------
    angles : array_like, shape (3,) or (N, 3)
        Joint angles [rad].
    name : str, optional
        Name of the argument in error messages.

    Returns
    -------
    numpy.ndarray
        Float copy, shape (3,) or (N, 3).

    Raises
    ------
    FlexredTypeError
        Not numeric.
    ParameterError
        Wrong shape, or a value that is NaN or infinite.
    """
    try:
        arr = np.array(angles, dtype=float)
    except (TypeError, ValueError) as exc:
        raise FlexredTypeError(f"{name}={angles!r} is not an array of numbers ({exc})") from None
    if arr.ndim not in (1, 2) or arr.shape[-1] != 3:
        raise ParameterError(f"{name} has shape {arr.shape}; (3,) or (N, 3) joint angles [rad] are required")
    bad = ~np.isfinite(arr)
    if bad.any():
        where = tuple(int(i) for i in np.argwhere(bad)[0])
        raise ParameterError(f"{name}{list(where)}={arr[where]} is not finite; finite joint angles [rad] are required")
    return arr


# --- default values ---------------------------------------------------------------------------
# j2, j3, m, l, k: identified from Example 2 (the radial model at θ2 = θ3 = 60°):
#   models/manipulator/identify.py, docs/errata.md E2-4 (every printed NUM/DEN/NR/DENR coefficient
#   reproduced at its 5 printed digits). The values are the joint identification of the five
#   parameters and the shift from all 72 printed coefficients (`identify_parameters_and_shift`,
#   rounding margin 0.015 half-units of the last printed digit), kept to 10 significant digits:
#   6-digit values lose 4 of the 53 NR/DENR coefficients, because the feasible set is thin.
#   tests/test_example2.py::test_package_defaults_reproduce_all_72_printed_coefficients.
#   Ranges over which all 72 printed coefficients (with the shift a = 0.2000007) still round to
#   the print (`flexred reproduce example2`, key example2.parameter_ranges):
#     j2 [0.0372807, 0.0372809], j3 [0.01342110, 0.01342111], m [0.384607, 0.384641],
#     l [0.999990, 1.000003], k [0.999995, 1.000020]  -- consistent with l = k = 1 (identical
#     links and tubes) and m = m2/m3 = 5/13 (tests/test_example2.py::test_round_values_...).
#   * j1 (chosen default, not identifiable from Example 2, which is the radial model): joint 1 is
#     the same kind of compact joint (motor and high reduction gearing) as joints 2 and 3, so its
#     reflected rotor inertia is taken equal to joint 2's: j1 = j2. Plausible range: from the
#     smaller joint 3 to a larger base joint, [j3, 3 j2] = [0.013, 0.11].
#   * kt (chosen default, not identifiable from Example 2): for a thin-walled round tube
#     G I_p = 2 G I = E I / (1 + ν), so Kt2/(Kb2 ℓ2²) = 1/(1 + ν) ≈ 0.77 (ν ≈ 0.3), i.e.
#     kt = k ℓ² / (1 + ν). Range for isotropic metal tubes (ν in [0.25, 0.35]): kt in
#     [0.74, 0.80]; a composite tube with a low shear modulus would have a smaller kt.
_NU = 0.3
_DEFAULT_VALUES = {
    "j2": 0.03728091007,
    "j3": 0.01342110419,
    "m": 0.3846253361,
    "l": 0.9999942382,
    "k": 1.000013482,
}
#: The shift a [1/normalized time] of the report's 7th-order Example 2 model, identified jointly
#: with the values above (interval [0.1999996, 0.2000009]; Example 1 independently gives 0.2).
EXAMPLE2_SHIFT = 0.2000006745
_DEFAULT_VALUES["j1"] = _DEFAULT_VALUES["j2"]
_DEFAULT_VALUES["kt"] = _DEFAULT_VALUES["k"] * _DEFAULT_VALUES["l"] ** 2 / (1.0 + _NU)
#: Ranges (lower, upper) of the identified values and of the shift ``a`` over which all 72 printed
#: Example 2 coefficients still round to the print (the computed ranges of
#: ``flexred.reduction.studies.example2.identify_parameters_and_shift``, printed to 8 significant
#: digits; the computation itself defines the end points only to its linearization error, 1e-9 to
#: 6e-7 relative, which is the tolerance of
#: tests/test_example2.py::test_package_defaults_and_documented_ranges_are_the_computed_ones).
EXAMPLE2_RANGES = MappingProxyType({
    "j2": (0.037280743, 0.037280923),
    "j3": (0.013421103, 0.013421106),
    "m": (0.38460694, 0.38464051),
    "l": (0.99998988, 1.0000027),
    "k": (0.99999522, 1.0000201),
    "a": (0.19999965, 0.20000088),
})  # fmt: skip
#: Plausible ranges of the two chosen (not identifiable) defaults, argued above: j1 from the
#: smaller joint 3 to a base joint three times joint 2; kt = k ℓ²/(1 + ν) for ν in [0.25, 0.35].
CHOSEN_RANGES = MappingProxyType({
    "j1": (_DEFAULT_VALUES["j3"], 3 * _DEFAULT_VALUES["j2"]),
    "kt": (_DEFAULT_VALUES["k"] * _DEFAULT_VALUES["l"] ** 2 / 1.35, _DEFAULT_VALUES["k"] * _DEFAULT_VALUES["l"] ** 2 / 1.25),
})  # fmt: skip
#: Default normalized parameters (Example 2's identified values plus chosen j1, kt; see above).
DEFAULT_NORMALIZED = NormalizedParameters.from_mapping(_DEFAULT_VALUES)
#: Physical equivalent with m3 = ℓ3 = Kb3 = 1 (and Kt3 = kt).
DEFAULT_PHYSICAL = physical_from_normalized(DEFAULT_NORMALIZED)
