"""Small validated pieces of an :class:`~flexred.models.arm.ArmModel`: units, damping, angles, parameters.

Examples
--------
>>> Damping.rayleigh(0.0, 1e-3).kind
'rayleigh'
>>> angle_values(["a", "b"], theta_deg={"a": 90.0, "b": 0.0}).round(6).tolist()
[1.570796, 0.0]
"""

from __future__ import annotations

import math
import numbers
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from types import MappingProxyType

import numpy as np

from flexred.models.angles import finite_angles
from flexred.errors import DimensionError, FlexredTypeError, FlexredValueError, ParameterError

__all__ = ["ArmUnits", "UnitsFromArmUnits", "Damping", "damping_spec", "angle_values", "parameter_values", "units_spec"]


class UnitsFromArmUnits:
    """The unit attributes of :class:`~flexred.models.protocol.ParametricSecondOrder` read from an
    :class:`ArmUnits` attribute ``units`` (a mixin: the class has ``units``, ``angle_names`` and
    ``parameter_names``)."""

    @property
    def angle_units(self) -> tuple[str, ...]:
        """Unit of each angle of ``angle_names`` (always ``"rad"``; ``theta_deg=`` converts)."""
        return ("rad",) * len(self.angle_names)

    @property
    def coordinate_units(self) -> tuple[str, ...]:
        return tuple(self.units.coordinates)

    @property
    def input_units(self) -> tuple[str, ...]:
        return tuple(self.units.inputs)

    @property
    def output_units(self) -> tuple[str, ...]:
        return tuple(self.units.outputs)

    @property
    def parameter_units(self) -> tuple[str, ...]:
        """Unit of each parameter of ``parameter_names`` (``""`` when not given)."""
        return tuple(self.units.parameters.get(name, "") for name in self.parameter_names)

    @property
    def time_unit(self) -> str:
        return self.units.time


@dataclass(frozen=True)
class ArmUnits:
    """The units a model is written in (strings, e.g. ``"s"``, ``"N m"``, ``"rad"``, ``"m"``; ``""`` unknown).

    Attributes
    ----------
    time : str
        Unit of time (``"s"`` for SI models, ``"normalized time"`` for the report's normalization).
    coordinates, inputs, outputs : tuple of str
        One unit per coordinate (n), input (m) and output (p).
    parameters : mapping
        Parameter name -> unit.
    """

    time: str
    coordinates: tuple[str, ...]
    inputs: tuple[str, ...]
    outputs: tuple[str, ...]
    parameters: Mapping = field(default_factory=lambda: MappingProxyType({}))

    def __reduce__(self):
        return (ArmUnits, (self.time, self.coordinates, self.inputs, self.outputs, dict(self.parameters)))

    def __post_init__(self):
        object.__setattr__(self, "parameters", MappingProxyType(dict(self.parameters)))

    def label(self, kind: str, names: Sequence[str]) -> list[str]:
        """``name [unit]`` for each name of ``kind`` (``"coordinates"``, ``"inputs"``, ``"outputs"``)."""
        units = getattr(self, kind)
        return [f"{n} [{u}]" if u else n for n, u in zip(names, units)]

    def as_dict(self) -> dict:
        return {"time": self.time, "coordinates": list(self.coordinates), "inputs": list(self.inputs),
                "outputs": list(self.outputs), "parameters": dict(self.parameters)}  # fmt: skip


def _unit_tuple(value, names: Sequence[str], label: str, default) -> tuple[str, ...]:
    if value is None:
        return tuple(default(n) for n in names)
    if isinstance(value, str):
        return (value,) * len(names)
    if isinstance(value, Mapping):
        unknown = [k for k in value if k not in names]
        if unknown:
            raise FlexredValueError(f"units[{label!r}] names {unknown}, which are not {label}; allowed: {list(names)}")
        return tuple(str(value.get(n, default(n))) for n in names)
    values = tuple(str(v) for v in value)
    if len(values) != len(names):
        raise DimensionError(f"units[{label!r}] has {len(values)} entries; {len(names)} ({list(names)}) are required")
    return values


def units_spec(units, coordinates, inputs, outputs, angles=(), parameters=()) -> ArmUnits:
    """Build :class:`ArmUnits` from ``None``, an ``ArmUnits`` or a mapping with keys
    ``time``, ``coordinates``, ``inputs``, ``outputs``, ``parameters`` (each optional; a value is
    one unit for all, a sequence or a mapping name -> unit). Default: time ``"s"``, angle
    coordinates ``"rad"``, the rest unknown (``""``)."""
    if isinstance(units, ArmUnits):
        return units
    if units is None:
        units = {}
    if not isinstance(units, Mapping):
        raise FlexredTypeError(f"units = {units!r} must be a mapping (time, coordinates, inputs, outputs, parameters)")
    allowed = ("time", "coordinates", "inputs", "outputs", "parameters")
    bad = [k for k in units if k not in allowed]
    if bad:
        raise FlexredValueError(f"units has unknown keys {bad}; allowed: {allowed}")
    angle_names = set(angles)
    time = units.get("time", "s")
    if not isinstance(time, str):
        raise FlexredTypeError(f"units['time'] = {time!r} must be a str such as 's'")
    params = units.get("parameters", {})
    if not isinstance(params, Mapping):
        raise FlexredTypeError("units['parameters'] must be a mapping parameter name -> unit")
    return ArmUnits(
        time=time,
        coordinates=_unit_tuple(units.get("coordinates"), coordinates, "coordinates",
                                lambda n: "rad" if n in angle_names else ""),
        inputs=_unit_tuple(units.get("inputs"), inputs, "inputs", lambda n: ""),
        outputs=_unit_tuple(units.get("outputs"), outputs, "outputs", lambda n: ""),
        parameters=MappingProxyType({str(k): str(v) for k, v in params.items()}),
    )  # fmt: skip


@dataclass(frozen=True)
class Damping:
    """Damping of an arm: Rayleigh ``D = α M + β K`` or modal damping ratios ``ζ_i``.

    Attributes
    ----------
    kind : {"rayleigh", "modal"}
    alpha, beta : float
        Rayleigh coefficients ``α`` [1/time] and ``β`` [time] (``kind="rayleigh"``), both ≥ 0.
    ratios : tuple of float
        Modal damping ratios ``ζ_i ≥ 0`` of the flexible modes in ascending frequency
        (``kind="modal"``; one value applies to all; rigid modes stay undamped), applied by
        :func:`flexred.models.second_order.modal_damping` at each configuration.
    """

    kind: str
    alpha: float = 0.0
    beta: float = 0.0
    ratios: tuple[float, ...] = ()

    @classmethod
    def rayleigh(cls, alpha: float, beta: float) -> "Damping":
        return cls("rayleigh", _nonnegative(alpha, "damping alpha"), _nonnegative(beta, "damping beta"))

    @classmethod
    def modal(cls, ratios) -> "Damping":
        if isinstance(ratios, numbers.Real):
            ratios = (ratios,)
        values = tuple(_nonnegative(z, f"damping ratio [{i}]") for i, z in enumerate(ratios))
        if not values:
            raise FlexredValueError("damping: modal damping needs at least one ratio")
        return cls("modal", ratios=values)

    def as_json(self) -> dict:
        return {"kind": self.kind, "alpha": float(self.alpha).hex(), "beta": float(self.beta).hex(),
                "ratios": [float(z).hex() for z in self.ratios]}  # fmt: skip

    def matrix(self, M: np.ndarray, K: np.ndarray) -> np.ndarray:
        """The damping matrix ``D`` (n, n) at one configuration (numeric ``M``, ``K``)."""
        from flexred.models.second_order import modal_damping, rayleigh_damping

        if self.kind == "rayleigh":
            return rayleigh_damping(M, K, self.alpha, self.beta)
        return modal_damping(M, K, self.ratios[0] if len(self.ratios) == 1 else np.array(self.ratios))


def _nonnegative(value, label: str) -> float:
    if isinstance(value, bool) or not isinstance(value, numbers.Real):
        raise FlexredTypeError(f"{label} = {value!r} must be a real number >= 0")
    v = float(value)
    if not math.isfinite(v) or v < 0.0:
        raise FlexredValueError(
            f"{label} = {value!r} is {'negative' if v < 0 else 'not finite'}; a finite number >= 0 is required"
        )
    return v


def damping_spec(damping) -> Damping | None:
    """``None``, a :class:`Damping`, ``{"rayleigh": (alpha, beta)}``, ``("rayleigh", alpha, beta)``,
    ``{"modal": ratios}`` or ``("modal", ratios)``.

    Raises
    ------
    FlexredValueError
        A negative ratio or coefficient, an unknown kind.
    """
    if damping is None or isinstance(damping, Damping):
        return damping
    if isinstance(damping, Mapping) and len(damping) == 1:
        ((kind, value),) = damping.items()
        args = tuple(value) if kind == "rayleigh" else (value,)
    elif isinstance(damping, (tuple, list)) and damping and isinstance(damping[0], str):
        kind, args = damping[0], tuple(damping[1:])
    else:
        raise FlexredTypeError(
            f"damping = {damping!r}; allowed: None, Damping.rayleigh(alpha, beta), Damping.modal(ratios), "
            "{'rayleigh': (alpha, beta)} or {'modal': ratios}"
        )
    if kind == "rayleigh" and len(args) == 2:
        return Damping.rayleigh(*args)
    if kind == "modal" and len(args) == 1:
        return Damping.modal(args[0])
    raise FlexredValueError(f"damping = {damping!r}: kind must be 'rayleigh' (alpha, beta) or 'modal' (ratios)")


def angle_values(
    angle_names: Sequence[str], theta_rad=None, theta_deg=None, *, required: Sequence[str] | None = None
) -> np.ndarray:
    """The angles [rad] of one configuration, from ``theta_rad=`` or ``theta_deg=`` (exactly one).

    Each is a sequence in the order of ``angle_names`` or a mapping name -> value; a mapping may
    leave out angles not in ``required`` (they are 0).

    Raises
    ------
    FlexredTypeError
        Neither or both given, or not numbers.
    FlexredValueError
        Unknown or missing names, wrong length, NaN or infinity.
    """
    if (theta_rad is None) == (theta_deg is None):
        raise FlexredTypeError(
            "give the configuration with its unit: exactly one of theta_rad= (radians) or theta_deg= (degrees); "
            f"angles are {list(angle_names)}"
        )
    label, value = ("theta_rad", theta_rad) if theta_deg is None else ("theta_deg", theta_deg)
    names = list(angle_names)
    if isinstance(value, Mapping):
        unknown = [k for k in value if k not in names]
        if unknown:
            raise FlexredValueError(f"{label} names {unknown}, which are not angles of the model; allowed: {names}")
        missing = [n for n in (required if required is not None else names) if n not in value]
        if missing:
            raise FlexredValueError(f"{label} lacks the angle(s) {missing}; the model depends on them")
        raw = [value.get(n, 0.0) for n in names]
    else:
        raw = value
    try:
        arr = np.array(raw, dtype=float).reshape(-1)
    except (TypeError, ValueError):
        raise FlexredTypeError(
            f"{label} = {value!r} must be numbers (a sequence in the order {names} or a mapping)"
        ) from None
    if arr.shape != (len(names),):
        raise DimensionError(f"{label} has {arr.size} values; {len(names)} are required, in the order {names}")
    arr = finite_angles(arr, label, "deg" if theta_deg is not None else "rad")  # NaN, inf: NonFiniteError
    return np.deg2rad(arr) if theta_deg is not None else arr


def parameter_values(
    params, names: Sequence[str], defaults: Mapping | None, *, positive: Sequence[str] = ()
) -> np.ndarray:
    """The parameter values in the order ``names``.

    ``params``: None (the defaults), a mapping name -> value (exactly the names, or with
    defaults: any subset overriding them), an object with ``as_dict()`` (a parameter set: the
    names are taken from it), or a sequence in the order ``names``.

    Raises
    ------
    ParameterError
        Missing or unknown names, a wrong number of values, no defaults, a value of ``positive``
        that is not > 0, NaN or infinity.
    """
    names = list(names)
    if params is None:
        if defaults is None:
            if not names:
                return np.zeros(0)
            raise ParameterError(f"params: the model has no default values; give {names} (a mapping name -> value)")
        mapping = dict(defaults)
    elif isinstance(params, Mapping) or callable(getattr(params, "as_dict", None)):
        given = dict(params) if isinstance(params, Mapping) else dict(params.as_dict())
        given = {str(k): v for k, v in given.items()}
        if isinstance(params, Mapping):
            unknown = [k for k in given if k not in names]
            if unknown:
                raise ParameterError(f"params has unknown name(s) {unknown}; the model's parameters are {names}")
        mapping = dict(defaults or {})
        mapping.update({k: v for k, v in given.items() if k in names})
        missing = [n for n in names if n not in mapping]
        if missing:
            raise ParameterError(f"params lacks {missing}; the model needs {names}")
    else:
        try:
            arr = np.array(params, dtype=float).reshape(-1)
        except (TypeError, ValueError):
            raise FlexredTypeError(
                f"params = {params!r} is neither a mapping nor numbers in the order {names}"
            ) from None
        if arr.shape != (len(names),):
            raise ParameterError(f"params has {arr.size} values; {len(names)} are required, in the order {names}")
        mapping = dict(zip(names, arr))
    values = []
    for n in names:
        v = mapping[n]
        if isinstance(v, bool) or not isinstance(v, numbers.Real):
            raise FlexredTypeError(f"params[{n!r}] = {v!r} is not a real number")
        v = float(v)
        if not math.isfinite(v):
            raise ParameterError(f"params[{n!r}] = {v!r} is not finite")
        if n in positive and v <= 0.0:
            raise ParameterError(f"params[{n!r}] = {v!r} must be > 0 (declared positive)")
        values.append(v)
    return np.array(values, dtype=float)
