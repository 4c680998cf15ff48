"""``resolve_model(name_or_arm)``: every model a stage can take as a :class:`ParametricSecondOrder`.

:class:`~flexred.models.arm.ArmModel` implements the protocol itself and is returned as it is. The
other model objects keep their own APIs and get a thin adapter that only translates (no arithmetic of
its own, so ``at(θ)`` is bit-identical to the wrapped object's model at ``θ``):

* :class:`BuiltinModel` -- a built-in generated model (``"radial"``, ``"tangential"``, ``"coupled"``,
  ``"full13"``; :class:`~flexred.codegen.evaluate.GeneratedModel`), units of the report
  (:func:`~flexred.models.manipulator.arms.report_units`);
* :class:`FiniteElementModel` -- the finite-element arm (``"fe_arm"``;
  :class:`~flexred.models.examples.fe_arm.FiniteElementArm`);
* :class:`ReducedModel` -- a :class:`~flexred.reduction.parametric.rom.ParametricROM` (recognised by
  its attributes, so :mod:`flexred.models` does not import :mod:`flexred.reduction`).

Examples
--------
>>> from flexred.models import resolve_model
>>> from flexred.models.protocol import ParametricSecondOrder
>>> radial = resolve_model("radial")                                       # doctest: +SKIP
>>> isinstance(radial, ParametricSecondOrder), radial.angle_names          # doctest: +SKIP
(True, ('theta1', 'theta2', 'theta3'))
"""

from __future__ import annotations

import functools
import hashlib
import json
from collections.abc import Mapping
from dataclasses import asdict

import numpy as np

from flexred.arrays import read_only_copy
from flexred.errors import DimensionError, FlexredTypeError, FlexredValueError
from flexred.models.angles import finite_angles
from flexred.models.arm.spec import UnitsFromArmUnits, angle_values, units_spec

__all__ = ["BUILTIN_MODELS", "BuiltinModel", "FiniteElementModel", "ReducedModel", "resolve_model"]

#: The names :func:`resolve_model` knows.
BUILTIN_MODELS = ("radial", "tangential", "coupled", "full13", "fe_arm")

_REPORT_MODELS = ("radial", "tangential", "coupled", "full13")


def _angles_batch(theta_rad, names) -> np.ndarray:
    """``theta_rad`` as a finite (N, n_a) array [rad]."""
    theta = np.atleast_2d(finite_angles(theta_rad, "theta_rad", "rad"))
    if theta.ndim != 2 or theta.shape[1] != len(names):
        raise DimensionError(
            f"theta_rad has shape {theta.shape}; (N, {len(names)}) angles [rad] are required, columns {list(names)}"
        )
    return theta


def _no_parameters(params, name: str) -> None:
    if params is not None and not (isinstance(params, Mapping) and not params):
        raise FlexredValueError(
            f"params = {params!r}: the model {name!r} has no parameters (they were fixed "
            f"when it was built); pass params=None"
        )


class BuiltinModel(UnitsFromArmUnits):
    """A built-in generated model (:class:`~flexred.codegen.evaluate.GeneratedModel`) as a
    :class:`~flexred.models.protocol.ParametricSecondOrder`.

    Parameters
    ----------
    generated : GeneratedModel
        ``flexred.codegen.load(name)``.
    """

    damping = None

    def __init__(self, generated):
        self.generated = generated
        self.name = generated.name
        self.angle_names = tuple(generated.angle_names)
        self.parameter_names = tuple(generated.parameter_names)
        self.coordinates = tuple(generated.coordinates)
        self.inputs = tuple(generated.inputs)
        self.outputs = tuple(generated.outputs)
        self.output_kinds = ("position",) * len(self.outputs)
        self.source_hash = generated.source_hash

    def __repr__(self) -> str:
        return f"BuiltinModel({self.name!r}, backend={self.generated.backend!r})"

    @functools.cached_property
    def units(self):
        """:class:`~flexred.models.arm.spec.ArmUnits` of the report's model (normalized; ``full13`` SI)."""
        from flexred.models.manipulator.arms import report_units

        spec = report_units(self.name, self.coordinates, self.outputs, self.parameter_names, si=self.name == "full13")
        return units_spec(spec, self.coordinates, self.inputs, self.outputs)

    def default_parameters(self):
        """:meth:`GeneratedModel.default_parameters` (``DEFAULT_NORMALIZED``, or ``DEFAULT_PHYSICAL`` for full13)."""
        return self.generated.default_parameters()

    def _params(self, params):
        return self.default_parameters() if params is None else params

    def at(self, *, theta_rad=None, theta_deg=None, params=None):
        """:meth:`GeneratedModel.second_order` at one configuration (a mapping names the angles)."""
        if isinstance(theta_rad, Mapping) or isinstance(theta_deg, Mapping):
            theta_rad, theta_deg = angle_values(self.angle_names, theta_rad, theta_deg, required=()), None
        return self.generated.second_order(theta_rad=theta_rad, theta_deg=theta_deg, params=self._params(params))

    def evaluate(self, theta_rad, params=None) -> dict[str, np.ndarray]:
        """``M``, ``K`` (:meth:`GeneratedModel.M_K_batch`) and the constant ``C`` at every configuration."""
        theta = _angles_batch(theta_rad, self.angle_names)
        M, K = self.generated.M_K_batch(theta, self._params(params))
        C = np.broadcast_to(self.generated.C, (theta.shape[0],) + self.generated.C.shape)
        return {"M": M, "K": K, "C": C}

    def affine(self, params=None):
        """:func:`flexred.codegen.affine.affine_decomposition` of the model over its three angles."""
        from flexred.codegen.affine import affine_decomposition

        return affine_decomposition(self.name, self.angle_names, self._params(params), check=0)


class FiniteElementModel(UnitsFromArmUnits):
    """The finite-element arm (:class:`~flexred.models.examples.fe_arm.FiniteElementArm`) as a
    :class:`~flexred.models.protocol.ParametricSecondOrder` (SI units; no free parameters: they
    are fixed by :func:`~flexred.models.examples.fe_arm.fe_arm`)."""

    damping = None  # its Rayleigh damping is the matrix "D" of evaluate()
    parameter_names: tuple[str, ...] = ()

    def __init__(self, arm):
        self.arm = arm
        self.name = "fe_arm"
        self.angle_names = tuple(str(a) for a in arm.angles)
        self.coordinates = tuple(arm.coordinates)
        self.inputs = tuple(arm.inputs)
        self.outputs = tuple(arm.outputs)
        counts = {"position": arm.C_terms, "velocity": arm.C_velocity_terms, "acceleration": arm.C_acceleration_terms}
        self.output_kinds = tuple(
            kind for kind, terms in counts.items() for _ in range(terms[0][1].shape[0] if terms else 0)
        )
        coordinate_units = ["rad" if c.startswith("theta") else "" for c in self.coordinates]
        self.units = units_spec(
            {"time": "s", "coordinates": coordinate_units, "inputs": "N m"}, self.coordinates, self.inputs, self.outputs
        )

    def __repr__(self) -> str:
        return f"FiniteElementModel(n_elements={self.arm.n_elements}, n={self.arm.n})"

    @functools.cached_property
    def source_hash(self) -> str:
        """SHA-256 of the element count, parameters, Rayleigh coefficients, names and every affine term."""
        arm = self.arm
        h = hashlib.sha256(b"flexred.models.resolve.FiniteElementModel/1\x00")
        meta = {"n_elements": arm.n_elements, "parameters": {k: float(v).hex() for k, v in asdict(arm.parameters).items()},
                "rayleigh": [float(x).hex() for x in arm.rayleigh], "coordinates": self.coordinates,
                "inputs": self.inputs, "outputs": self.outputs}  # fmt: skip
        h.update(json.dumps(meta, sort_keys=True).encode())
        for label in ("M_terms", "K_terms", "D_terms", "C_terms", "C_velocity_terms", "C_acceleration_terms"):
            for f, X in getattr(arm, label):
                dense = np.ascontiguousarray(X.toarray() if hasattr(X, "toarray") else X, dtype=float)
                h.update(label.encode() + str(f).encode() + repr(dense.shape).encode() + dense.tobytes())
        h.update(np.ascontiguousarray(arm.B, dtype=float).tobytes())
        return h.hexdigest()

    def default_parameters(self):
        return None

    def at(self, *, theta_rad=None, theta_deg=None, params=None):
        """:meth:`FiniteElementArm.second_order` (dense) at one configuration."""
        _no_parameters(params, self.name)
        return self.arm.second_order(angle_values(self.angle_names, theta_rad, theta_deg, required=()))

    def evaluate(self, theta_rad, params=None) -> dict[str, np.ndarray]:
        """Dense ``M``, ``K``, ``C`` (and ``D``, ``C_velocity``, ``C_acceleration``) of
        :meth:`FiniteElementArm.matrices` at every configuration (``O(N n²)`` memory)."""
        _no_parameters(params, self.name)
        theta = _angles_batch(theta_rad, self.angle_names)
        per_row = [self.arm.matrices(row) for row in theta]
        out = {}
        for label in ("M", "K", "D", "C", "C_velocity", "C_acceleration"):
            values = [m[label] for m in per_row]
            if values[0] is None or (label.startswith("C_") and values[0].shape[0] == 0):
                continue
            out[label] = np.stack([v.toarray() if hasattr(v, "toarray") else np.asarray(v) for v in values])
        return out

    def affine(self, params=None):
        """:func:`flexred.codegen.affine.affine_from_terms` of the arm's terms over both angles."""
        from flexred.codegen.affine import affine_from_terms

        _no_parameters(params, self.name)
        arm = self.arm
        p = arm.C_terms[0][1].shape[0]
        return affine_from_terms(
            list(self.angle_names),
            all_angles=arm.angles,
            M_terms=arm.M_terms,
            K_terms=arm.K_terms,
            D_terms=arm.D_terms,
            B=arm.B,
            C_terms=arm.C_terms,
            coordinates=arm.coordinates,
            inputs=arm.inputs,
            outputs=arm.outputs[:p],
            name="fe_arm",
            description=f"{arm.n_elements} elements per link, n = {arm.n}",
        )


class ReducedModel:
    """A :class:`~flexred.reduction.parametric.rom.ParametricROM` as a
    :class:`~flexred.models.protocol.ParametricSecondOrder` (coordinates ``ξ``; no parameters; valid
    on its angle box: outside it :meth:`at` and :meth:`evaluate` raise as ``ParametricROM.matrices``)."""

    damping = None  # a reduced model's damping is its matrix D_r
    parameter_names: tuple[str, ...] = ()
    parameter_units: tuple[str, ...] = ()
    time_unit = ""

    def __init__(self, rom):
        self.rom = rom
        self.name = rom.model or "parametric_rom"
        self.angle_names = tuple(rom.angle_names)
        self.angle_units = ("rad",) * len(self.angle_names)
        self.coordinates = tuple(rom.coordinates)
        self.inputs = tuple(rom.inputs)
        self.outputs = tuple(rom.outputs)
        self.output_kinds = ("position",) * len(self.outputs)
        self.coordinate_units = ("",) * len(self.coordinates)
        self.input_units = ("",) * len(self.inputs)
        self.output_units = ("",) * len(self.outputs)

    def __repr__(self) -> str:
        return f"ReducedModel({self.name!r}, r={self.rom.r}, angles={list(self.angle_names)})"

    @functools.cached_property
    def source_hash(self) -> str:
        """``ParametricROM.checksum()`` (SHA-256 of every array and attribute)."""
        return self.rom.checksum()

    def default_parameters(self):
        return None

    def _matrices(self, theta, params):
        _no_parameters(params, self.name)
        mats = self.rom.matrices(theta)
        out = {"M": mats.M, "K": mats.K, "C": mats.C}
        if self.rom.D.any():
            out["D"] = mats.D
        return out

    def at(self, *, theta_rad=None, theta_deg=None, params=None):
        """The reduced second-order model ``M_r, D_r, K_r, B_r, C_r`` at one configuration of the box."""
        from flexred.models.second_order import SecondOrderModel

        theta = angle_values(self.angle_names, theta_rad, theta_deg, required=())
        mats = self._matrices(theta[None, :], params)
        kwargs = {"damping": mats["D"][0]} if "D" in mats else {}
        return SecondOrderModel(
            M=mats["M"][0],
            K=mats["K"][0],
            B=self.rom.B,
            C=mats["C"][0],
            coordinates=self.coordinates,
            inputs=self.inputs,
            outputs=self.outputs,
            **kwargs,
        )

    def evaluate(self, theta_rad, params=None) -> dict[str, np.ndarray]:
        """``ParametricROM.matrices`` at every configuration (inside the box)."""
        return self._matrices(_angles_batch(theta_rad, self.angle_names), params)

    def affine(self, params=None):
        """The ROM's own affine form (its basis and reduced coefficient matrices) as an AffineModel."""
        from flexred.codegen.affine import AffineModel

        _no_parameters(params, self.name)
        rom = self.rom
        return AffineModel(
            basis=rom.basis,
            M=read_only_copy(rom.M),
            K=read_only_copy(rom.K),
            D=read_only_copy(rom.D),
            B=rom.B,
            C=rom.C,
            coordinates=self.coordinates,
            inputs=self.inputs,
            outputs=self.outputs,
            name=self.name,
            description="parametric reduced model",
        )


def _is_parametric_rom(obj) -> bool:
    return all(hasattr(obj, attr) for attr in ("basis", "box", "projection", "matrices", "checksum", "n_rigid"))


def resolve_model(model, *, backend: str = "auto"):
    """The :class:`~flexred.models.protocol.ParametricSecondOrder` for ``model``.

    Parameters
    ----------
    model : str, ArmModel, GeneratedModel, FiniteElementArm, ParametricROM or ParametricSecondOrder
        A built-in name (:data:`BUILTIN_MODELS`: ``"radial"``, ``"tangential"``, ``"coupled"``,
        ``"full13"``, ``"fe_arm"`` -- the finite-element arm with its default 10 elements per link),
        or a model object.
    backend : str, optional
        Back end of a built-in generated model (:func:`flexred.codegen.load`).

    Returns
    -------
    ParametricSecondOrder
        ``model`` itself when it already implements the protocol (an ``ArmModel``), else an adapter.

    Raises
    ------
    FlexredValueError
        An unknown name.
    FlexredTypeError
        An object that is none of these (the message names its type, not its repr).
    """
    from flexred.models.protocol import ParametricSecondOrder

    if isinstance(model, str):
        if model in _REPORT_MODELS:
            from flexred import codegen

            return BuiltinModel(codegen.load(model, backend=backend))
        if model == "fe_arm":
            from flexred.models.examples.fe_arm import fe_arm

            return FiniteElementModel(fe_arm())
        raise FlexredValueError(
            f"model = {model!r} is not a built-in model; allowed: {', '.join(BUILTIN_MODELS)} (or pass an ArmModel)"
        )
    if isinstance(model, ParametricSecondOrder):
        return model
    if type(model).__name__ == "GeneratedModel" and hasattr(model, "M_K_batch"):
        return BuiltinModel(model)
    if type(model).__name__ == "FiniteElementArm" and hasattr(model, "M_terms"):
        return FiniteElementModel(model)
    if _is_parametric_rom(model):
        return ReducedModel(model)
    raise FlexredTypeError(
        f"model is a {type(model).__module__}.{type(model).__qualname__}; allowed: a built-in name "
        f"({', '.join(BUILTIN_MODELS)}), an ArmModel, a GeneratedModel, a FiniteElementArm or a ParametricROM"
    )
