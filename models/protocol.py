r"""The one interface of a configuration-dependent second-order model: :class:`ParametricSecondOrder`.

.. math:: M(θ, p)\,q'' + D(θ, p)\,q' + K(θ, p)\,q = B u, \qquad y = C(θ, p)\,q \;(+\,C_v q' + C_a q'')

Every arm a stage can take implements it: :class:`~flexred.models.arm.ArmModel` (arms from energies,
matrices or affine terms, saved arms, the report's arms of :func:`~flexred.models.manipulator.arms.report_arm`)
directly; the built-in generated models (``"radial"``, ``"tangential"``, ``"coupled"``, ``"full13"``:
:class:`~flexred.codegen.evaluate.GeneratedModel`), the finite-element arm (``"fe_arm"``) and
:class:`~flexred.reduction.parametric.rom.ParametricROM` through the thin adapters that
:func:`flexred.models.resolve_model` returns (module :mod:`flexred.models.resolve`).

Conventions
-----------
* angles are radians inside (``at(theta_deg=...)`` converts); ``evaluate`` takes radians, shape
  ``(N, n_angles)``, columns in the order of ``angle_names``;
* ``params=None`` means the model's defaults (``default_parameters()``); a model without
  parameters (the finite-element arm, a reduced model) has ``parameter_names == ()``;
* signal names are bare names; units are metadata beside them (``coordinate_units``,
  ``input_units``, ``output_units``, ``angle_units``, ``parameter_units``, ``time_unit``);
* ``outputs`` names every output, position outputs first, then velocity and acceleration
  outputs (``output_kinds`` says which); a stage's sensors are chosen among them;
* ``damping`` is the damping *specification* (:class:`~flexred.models.arm.spec.Damping`, Rayleigh
  or modal) applied on top of a damping matrix ``"D"`` that ``evaluate`` returns when the model
  has one (the finite-element arm's Rayleigh damping and a reduced model's ``D_r`` are such
  matrices); None when there is none;
* ``source_hash`` is a string attribute (as on ``ArmModel``, ``GeneratedModel`` and
  ``SymbolicModel``): a digest of everything that defines the model.

Examples
--------
>>> from flexred.models.protocol import ParametricSecondOrder
>>> from flexred.models.manipulator.arms import report_arm
>>> isinstance(report_arm("radial"), ParametricSecondOrder)
True
"""

from __future__ import annotations

from collections.abc import Mapping
from typing import Any, Protocol, runtime_checkable

import numpy as np

__all__ = ["ParametricSecondOrder", "OUTPUT_KINDS"]

#: The kinds of outputs, in the order ``outputs`` lists them.
OUTPUT_KINDS = ("position", "velocity", "acceleration")


@runtime_checkable
class ParametricSecondOrder(Protocol):
    """A second-order model whose matrices depend on joint angles (and parameters).

    Attributes
    ----------
    name : str
        Identifier (dataset titles, cache directories).
    angle_names, angle_units : tuple of str
        The configuration angles (``n_a``) and their units (``"rad"``).
    parameter_names, parameter_units : tuple of str
        The parameters, in the order numeric values are taken, and their units (``""``: not given).
    coordinates, coordinate_units : tuple of str
        Generalized coordinates (``n``) and their units.
    inputs, input_units : tuple of str
        Inputs (``m``) and their units.
    outputs, output_units, output_kinds : tuple of str
        Every output (``p + p_v + p_a``, position first), units and kinds (:data:`OUTPUT_KINDS`).
    time_unit : str
        Unit of time (``"s"``, or ``"normalized time"`` for the report's normalization).
    damping : Damping or None
        Rayleigh or modal damping applied on top of the matrix ``"D"`` (if any).
    source_hash : str
        Digest of everything that defines the model.
    """

    name: str
    angle_names: tuple[str, ...]
    angle_units: tuple[str, ...]
    parameter_names: tuple[str, ...]
    parameter_units: tuple[str, ...]
    coordinates: tuple[str, ...]
    coordinate_units: tuple[str, ...]
    inputs: tuple[str, ...]
    input_units: tuple[str, ...]
    outputs: tuple[str, ...]
    output_units: tuple[str, ...]
    output_kinds: tuple[str, ...]
    time_unit: str
    damping: Any
    source_hash: str

    def default_parameters(self) -> Any:
        """The default parameter values (a parameter set or mapping name -> value), or None."""
        ...

    def at(self, *, theta_rad=None, theta_deg=None, params=None):
        """The numeric :class:`~flexred.models.second_order.SecondOrderModel` at one configuration.

        Parameters
        ----------
        theta_rad, theta_deg : sequence (n_a,) or mapping name -> angle
            Exactly one: the configuration in radians or degrees, keyword only.
        params : parameter set, mapping or sequence, optional
            Default :meth:`default_parameters`.
        """
        ...

    def evaluate(self, theta_rad, params=None) -> Mapping[str, np.ndarray]:
        """The matrices at many configurations.

        Parameters
        ----------
        theta_rad : array_like, shape (N, n_a)
            Angles [rad], columns in the order of ``angle_names``.
        params : optional
            As in :meth:`at`.

        Returns
        -------
        dict
            ``"M"``, ``"K"``: (N, n, n); ``"C"``: (N, p, n) (position outputs); ``"D"``: (N, n, n)
            when the model has a damping matrix; ``"C_velocity"``, ``"C_acceleration"`` when it has
            such outputs.
        """
        ...

    def affine(self, params=None):
        """The exact affine form (:class:`~flexred.codegen.affine.AffineModel`, all angles kept) at
        ``params``, or None when the model has none."""
        ...
