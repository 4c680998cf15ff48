"""Grid specification of a sweep: the angle axes and the :class:`SweepSpec` (with its fingerprint).

A :class:`SweepSpec` holds everything that determines a sweep's numbers; its
:attr:`~SweepSpec.fingerprint` identifies the sweep's stored results (``docs/sweep.md``).
"""

from __future__ import annotations

import hashlib
import json
import numbers
from dataclasses import dataclass
from typing import Any

import numpy as np

from flexred.models.angles import finite_angles
from flexred.models.errors import FlexredTypeError, FlexredValueError, NonFiniteError

#: version of the dataset's variables and their definitions, part of every fingerprint, so that a
#: stored sweep or partial result of another layout is computed again rather than reused
#: (2: per-channel step error, issue 15)
DATASET_LAYOUT = 2

__all__ = ["AngleAxis", "GridSpecBase", "parse_axis", "spec_fields", "SweepSpec"]


@dataclass(frozen=True)
class AngleAxis:
    """One axis of the angle grid.

    Attributes
    ----------
    name : str
        ``"theta1"``, ``"theta2"`` or ``"theta3"``.
    degrees : ndarray, shape (k,)
        Strictly increasing, finite angles [deg] (read-only).
    """

    name: str
    degrees: np.ndarray

    @property
    def radians(self) -> np.ndarray:
        return np.deg2rad(self.degrees)


def _check_degrees(values: np.ndarray, name: str) -> np.ndarray:
    if values.ndim != 1:
        raise FlexredValueError(f"{name} must be a 1-D sequence of angles [deg], got shape {values.shape}")
    if values.size == 0:
        raise FlexredValueError(f"{name} is empty; give at least one angle [deg] (e.g. '0:90:19' or '30')")
    values = finite_angles(values, name, "deg")  # NaN, inf: NonFiniteError
    if values.size > 1 and not np.all(np.diff(values) > 0):
        raise FlexredValueError(f"{name} = {values.tolist()} must be strictly increasing (no repeated angles)")
    values = np.array(values, dtype=float)
    values.flags.writeable = False
    return values


def parse_axis(value: Any, name: str) -> AngleAxis:
    """Turn a grid specification into an :class:`AngleAxis`.

    Parameters
    ----------
    value : str, float or sequence of float
        ``"START:STOP:COUNT"`` (degrees, ``COUNT`` equally spaced values including both ends,
        ``COUNT = 1`` needs ``START = STOP``), a single angle ``"30"`` / ``30.0``, or a sequence
        of strictly increasing angles [deg].
    name : str
        Axis name used in messages.

    Raises
    ------
    FlexredValueError
        Malformed text, ``COUNT < 1``, ``STOP < START``, an empty or non-increasing sequence.
    NonFiniteError
        NaN or infinite angles.
    FlexredTypeError
        Neither text nor numbers.
    """
    if isinstance(value, AngleAxis):
        return AngleAxis(name, _check_degrees(np.asarray(value.degrees, dtype=float), name))
    if isinstance(value, str):
        text = value.strip()
        if not text:
            raise FlexredValueError(f"{name} is empty; give at least one angle [deg] (e.g. '0:90:19' or '30')")
        parts = text.split(":")
        if len(parts) == 1:
            try:
                return AngleAxis(name, _check_degrees(np.array([float(parts[0])]), name))
            except ValueError:
                raise FlexredValueError(
                    f"{name} = {value!r} is not an angle; use START:STOP:COUNT in degrees, e.g. '0:90:19'"
                ) from None
        if len(parts) != 3:
            raise FlexredValueError(f"{name} = {value!r} must have the form START:STOP:COUNT (degrees), e.g. '0:90:19'")
        try:
            start, stop = float(parts[0]), float(parts[1])
        except ValueError:
            raise FlexredValueError(f"{name} = {value!r}: START and STOP must be numbers (degrees)") from None
        try:
            count = int(parts[2])
        except ValueError:
            raise FlexredValueError(f"{name} = {value!r}: COUNT must be an integer >= 1, got {parts[2]!r}") from None
        try:
            finite_angles([start, stop], name, "deg")
        except NonFiniteError:
            raise NonFiniteError(
                f"{name} = {value!r}: START and STOP must be finite angles [deg], got {start} and {stop}"
            ) from None
        if count < 1:
            raise FlexredValueError(f"{name} = {value!r}: COUNT must be >= 1, got {count}")
        if stop < start:
            raise FlexredValueError(f"{name} = {value!r}: STOP ({stop}) must not be smaller than START ({start})")
        if count == 1 and stop != start:
            raise FlexredValueError(
                f"{name} = {value!r}: COUNT = 1 gives one angle, so START and STOP must be equal (e.g. '{start:g}:{start:g}:1')"
            )
        if count > 1 and stop == start:
            raise FlexredValueError(f"{name} = {value!r}: START = STOP gives one angle; COUNT must be 1, got {count}")
        return AngleAxis(name, _check_degrees(np.linspace(start, stop, count), name))
    if isinstance(value, numbers.Real) and not isinstance(value, bool):
        return AngleAxis(name, _check_degrees(np.array([float(value)]), name))
    try:
        array = np.asarray(value, dtype=float)
    except (TypeError, ValueError):
        raise FlexredTypeError(
            f"{name} must be 'START:STOP:COUNT', an angle or a sequence of angles [deg], got {type(value).__name__} {value!r}"
        ) from None
    return AngleAxis(name, _check_degrees(array.reshape(-1) if array.ndim == 0 else array, name))


# --------------------------------------------------------------------------------------------
# specification and fingerprint


@dataclass(frozen=True, kw_only=True)
class GridSpecBase:
    """What every sweep's specification holds besides its grid: the model's names and the reduction settings.

    The base of :class:`SweepSpec` (the built-in models' θ2 × θ3 grid) and of
    :class:`flexred.reduction.sweep.arm.ArmSweepSpec` (a user's arm over named axes); a subclass adds its
    grid and its :meth:`as_json`, which starts from :meth:`settings_json`.

    Attributes
    ----------
    model : str
        Model name.
    model_source_hash : str
        ``source_hash`` of the generated model ("" if unknown).
    coordinates, inputs, outputs : tuple of str
        Names from the model.
    parameter_names : tuple of str
    parameter_values : tuple of float
    order : int or None
        Fixed order, or None when ``tol`` chooses it.
    tol : float or None
        Bound tolerance (``2 Σ truncated σ ≤ tol``).
    shift : float
        Shift ``a`` [1/time].
    method : str
        Registered method name.
    horizon : float
        Step-response horizon ``T`` [time].
    n_time : int
        Samples on ``[0, T]``.
    certificate : bool
        Whether the certified step-error bound on ``[0, T]`` is computed per configuration.
    dc_correction : bool
        Whether methods with a DC correction (:data:`flexred.reduction.sweep.chunk.DC_CORRECTION_METHODS`)
        add the feedthrough that restores the DC gain of the flexible part.
    """

    model: str
    model_source_hash: str
    coordinates: tuple[str, ...]
    inputs: tuple[str, ...]
    outputs: tuple[str, ...]
    parameter_names: tuple[str, ...]
    parameter_values: tuple[float, ...]
    order: int | None
    tol: float | None
    shift: float
    method: str
    horizon: float | None
    n_time: int
    certificate: bool = False
    dc_correction: bool = False

    @property
    def n_states(self) -> int:
        return 2 * len(self.coordinates)

    @property
    def r_max(self) -> int:
        return self.order if self.order is not None else self.n_states

    def settings_json(self) -> dict:
        """The exact, JSON-serializable model names and settings (floats as ``float.hex``)."""
        return {
            "dataset_layout": DATASET_LAYOUT,
            "model": self.model,
            "model_source_hash": self.model_source_hash,
            "coordinates": list(self.coordinates),
            "inputs": list(self.inputs),
            "outputs": list(self.outputs),
            "parameters": {n: float(v).hex() for n, v in zip(self.parameter_names, self.parameter_values)},
            "order": self.order,
            "tol": None if self.tol is None else float(self.tol).hex(),
            "shift": float(self.shift).hex(),
            "method": self.method,
            "horizon": None if self.horizon is None else float(self.horizon).hex(),
            "n_time": self.n_time,
            "certificate": self.certificate,
            "dc_correction": self.dc_correction,
        }

    @property
    def fingerprint(self) -> str:
        """SHA-256 (first 32 hex digits) of the subclass's ``as_json()`` (the settings and the grid)."""
        text = json.dumps(self.as_json(), sort_keys=True, separators=(",", ":"))
        return hashlib.sha256(text.encode()).hexdigest()[:32]

    def settings_text(self) -> str:
        """``"<method>[ with DC correction], order r | tol t, shift a"`` (the end of :meth:`describe`)."""
        what = f"order {self.order}" if self.order is not None else f"tol {self.tol:g}"
        return f"{self.method}{' with DC correction' if self.dc_correction else ''}, {what}, shift {self.shift:g}"


def spec_fields(model, parameter_values, settings: dict, order: int | None) -> dict:
    """The :class:`GridSpecBase` fields of a sweep of ``model`` (built-in or arm) with checked ``settings``.

    Parameters
    ----------
    model : GeneratedModel or ArmModel
        Its ``name``, ``source_hash``, ``coordinates``, ``inputs``, ``outputs`` and ``parameter_names``.
    parameter_values : array_like, shape (n_p,)
    settings : dict
        Checked settings (``tol``, ``shift``, ``method``, ``horizon``, ``n_time``, ``certificate``,
        ``dc_correction``; :func:`flexred.reduction.sweep.plan.check_settings`).
    order : int or None
        The checked order.
    """
    return dict(
        model=str(model.name),
        model_source_hash=str(getattr(model, "source_hash", "")),
        coordinates=tuple(model.coordinates),
        inputs=tuple(model.inputs),
        outputs=tuple(model.outputs),
        parameter_names=tuple(model.parameter_names),
        parameter_values=tuple(float(x) for x in parameter_values),
        order=order,
        tol=settings["tol"],
        shift=settings["shift"],
        method=settings["method"],
        horizon=settings["horizon"],
        n_time=settings["n_time"],
        certificate=settings["certificate"],
        dc_correction=bool(settings.get("dc_correction", False)),
    )


@dataclass(frozen=True)
class SweepSpec(GridSpecBase):
    """Everything that determines a built-in model's sweep (its fingerprint covers all of it).

    The fields of :class:`GridSpecBase` (keyword-only) and the grid:

    Attributes
    ----------
    theta1 : float
        The fixed first joint angle [deg].
    theta2, theta3 : AngleAxis
    """

    theta1: float
    theta2: AngleAxis
    theta3: AngleAxis

    @property
    def n_configs(self) -> int:
        return self.theta2.degrees.size * self.theta3.degrees.size

    def as_json(self) -> dict:
        """Exact, JSON-serializable description (floats as ``float.hex``)."""
        return {
            **self.settings_json(),
            "theta1": float(self.theta1).hex(),
            "theta2": [float(x).hex() for x in self.theta2.degrees],
            "theta3": [float(x).hex() for x in self.theta3.degrees],
        }

    def describe(self) -> str:
        return (
            f"model {self.model}, {self.theta2.degrees.size}x{self.theta3.degrees.size} angles "
            f"(theta2 {self.theta2.degrees[0]:g}..{self.theta2.degrees[-1]:g} deg, theta3 "
            f"{self.theta3.degrees[0]:g}..{self.theta3.degrees[-1]:g} deg), {self.settings_text()}"
        )
