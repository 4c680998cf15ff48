r"""The report's manipulator as :class:`~flexred.models.arm.ArmModel` objects, normalized or in SI units.

The same public constructor every user arm goes through, :meth:`ArmModel.from_matrices`, takes
the matrices derived from the energies (:func:`flexred.models.manipulator.symbolic.derive`):

* ``units="normalized"`` (default): the report's eqs. 11-12 -- the very ``M``, ``K``, ``B``,
  ``C`` of :func:`~flexred.models.manipulator.symbolic.symbolic_model` (time ``ω t``, torques
  ``τ/(Kb3 ℓ3²)``, parameters ``j1, j2, j3, m, l, k, kt``), so every number equals the built-in
  model's;
* ``units="SI"``: the condensed model *before* normalization, in seconds, N m, kg m² and the
  physical parameters ``J1..J3`` [kg m²], ``m2, m3`` [kg], ``l2, l3`` [m], ``Kb2, Kb3`` [N/m],
  ``Kt2`` [N m/rad] (link 3's torsion drops out). :func:`physical_parameters` builds them from
  lengths, masses, ``EI``, ``GJ``, motor inertias and gear ratios.

The transform between the two (module :mod:`flexred.models.manipulator.parameters`): with
``ω = sqrt(Kb3/m3)`` [rad/s] and ``τ_ref = Kb3 ℓ3²`` [N m], ``M_SI = m3 ℓ3² M̄``,
``K_SI = τ_ref K̄``, so the SI natural frequencies are ``ω`` times the normalized ones and an SI
transfer function is ``G_SI(s) = G(s/ω) / τ_ref`` (rad per N m).

Examples
--------
>>> arm = report_arm("radial")
>>> arm.coordinates, arm.inputs, arm.units.time
(('theta2', 'vbar_y2', 'theta3', 'vbar_y3'), ('taubar2', 'taubar3'), 'normalized time')
"""

from __future__ import annotations

import functools
import math

import numpy as np

from flexred.errors import FlexredValueError

__all__ = ["REPORT_ARMS", "report_arm", "report_units", "normalized_units", "physical_parameters"]

#: the report's models available as arms
REPORT_ARMS = ("full13", "tangential", "radial", "coupled")

_NORMALIZED_TIME = "normalized time"


def _coordinate_units(coords, si: bool) -> dict:
    out = {}
    for c in coords:
        if c.startswith("theta") or c.startswith("phi"):
            out[c] = "rad"
        elif c.startswith("vbar"):
            out[c] = "1 (deflection / l3)"
        else:
            out[c] = "m"
    return out


def report_units(name: str, coordinates, outputs, parameters=(), *, si: bool) -> dict:
    """The units of the report's model ``name`` (the ``units`` mapping of :func:`report_arm`).

    Parameters
    ----------
    name : {"full13", "tangential", "radial", "coupled"}
    coordinates, outputs : sequence of str
        The model's coordinate and output names (units follow from the names: angles ``rad``,
        normalized deflections ``1 (deflection / l3)``, other deflections ``m``).
    parameters : sequence of str
        The parameter names of a normalized model (each ``"1"``); the SI models' parameters are
        ``PHYSICAL_NAMES`` with their units.
    si : bool
        SI (always for ``full13``) or the report's normalization.

    Returns
    -------
    dict
        Keys ``time``, ``coordinates``, ``inputs``, ``outputs``, ``parameters`` (see
        :func:`flexred.models.arm.spec.units_spec`).
    """
    from flexred.models.manipulator.parameters import PHYSICAL_NAMES

    if si or name == "full13":
        return {
            "time": "s", "coordinates": _coordinate_units(coordinates, True), "inputs": "N m",
            "outputs": {o: ("rad" if o.startswith("theta") else "m") for o in outputs} if name == "full13" else _coordinate_units(coordinates, True),
            "parameters": {n: u for n, u in zip(PHYSICAL_NAMES, ("kg m^2",) * 3 + ("kg",) * 2 + ("m",) * 2 + ("N/m",) * 2 + ("N m/rad",) * 2)},
        }  # fmt: skip
    return {"time": _NORMALIZED_TIME, "coordinates": _coordinate_units(coordinates, False),
            "inputs": "1 (torque / (Kb3 l3^2))", "outputs": _coordinate_units(outputs, False),
            "parameters": {p: "1" for p in parameters}}  # fmt: skip


def normalized_units(coordinates, outputs) -> dict:
    """The units of the report's normalized models (time ``ω t``, torques ``τ/(Kb3 ℓ3²)``, deflections ``/ℓ3``).

    Returns
    -------
    dict
        ``{"time", "coordinates": {name: unit}, "inputs": unit, "outputs": {name: unit}}`` (the
        ``units`` mapping of :meth:`ArmModel.from_matrices <flexred.models.arm.ArmModel.from_matrices>`
        without parameters: :func:`report_units` of a normalized model).
    """
    units = report_units("radial", coordinates, outputs, (), si=False)
    del units["parameters"]
    return units


@functools.lru_cache(maxsize=16)
def report_arm(name: str = "radial", units: str = "normalized"):
    """The report's manipulator model ``name`` as an :class:`~flexred.models.arm.ArmModel`.

    Parameters
    ----------
    name : {"full13", "tangential", "radial", "coupled"}
    units : {"normalized", "SI"}
        ``"SI"`` is available for the condensed models (``full13`` is always physical).

    Returns
    -------
    ArmModel
        Default parameters: :data:`~flexred.models.manipulator.parameters.DEFAULT_NORMALIZED`
        (normalized) or :data:`~flexred.models.manipulator.parameters.DEFAULT_PHYSICAL` (SI).

    Raises
    ------
    FlexredValueError
        Unknown ``name`` or ``units``.
    """
    from flexred.models.arm.model import ArmModel
    from flexred.models.manipulator.parameters import DEFAULT_NORMALIZED, DEFAULT_PHYSICAL
    from flexred.models.manipulator.symbolic import symbolic_model

    if name not in REPORT_ARMS:
        raise FlexredValueError(f"name = {name!r} is not a report model; allowed: {REPORT_ARMS}")
    if units not in ("normalized", "SI"):
        raise FlexredValueError(f"units = {units!r}; allowed: 'normalized', 'SI'")
    sym = symbolic_model(name)
    if name == "full13" or units == "SI":
        M, K, B, coords, inputs, params = _physical(name)
        C = sym.C if name == "full13" else np.eye(len(coords))
        outputs = sym.outputs if name == "full13" else coords
        defaults = DEFAULT_PHYSICAL.as_dict()
        pdefaults = {p: defaults[p.name] for p in params}
        unit_map = report_units(name, coords, outputs, si=True)
        return ArmModel.from_matrices(
            M, K, B, C, angles=sym.angles, coordinates=coords, inputs=inputs, outputs=outputs, parameters=pdefaults,
            units=unit_map, name=f"report_{name}_si" if name != "full13" else "report_full13",
            description=f"the report's {name} model in SI units (condensed before normalization)",
            check=name != "full13",
        )  # fmt: skip
    defaults = DEFAULT_NORMALIZED.as_dict()
    pdefaults = {p: defaults[p.name] for p in sym.parameters}
    return ArmModel.from_matrices(
        sym.M, sym.K, sym.B, sym.C, angles=sym.angles, coordinates=sym.coordinates, inputs=sym.inputs,
        outputs=sym.outputs, parameters=pdefaults, name=f"report_{name}",
        units=report_units(name, sym.coordinates, sym.outputs, [p.name for p in sym.parameters], si=False),
        description=f"the report's {name} model, normalized (eqs. 11-12)",
    )  # fmt: skip


@functools.lru_cache(maxsize=8)
def _physical(name: str):
    """Physical (not normalized) condensed ``M``, ``K``, ``B`` of ``name``, or full13's."""
    from flexred.models.manipulator import condense
    from flexred.models.manipulator.energies import default_energies
    from flexred.models.manipulator.symbolic import derive

    energies = default_energies()
    if name == "full13":
        lin = derive(energies).linearized
        return (lin.M, lin.K, np.array(lin.force_matrix.tolist(), dtype=float),
                tuple(s.name for s in energies.coordinates), tuple(s.name for s in energies.inputs),
                tuple(energies.parameters))  # fmt: skip
    coupled = condense.condense(derive(energies).linearized)
    model = coupled if name == "coupled" else condense.split(coupled, energies)[name]
    used = model.M.free_symbols | model.K.free_symbols
    params = tuple(p for p in energies.parameters if p in used)
    return model.M, model.K, np.array(model.B.tolist(), dtype=float), model.coordinates, model.inputs, params


def physical_parameters(*, l2: float, l3: float, m2: float, m3: float, EI2: float, EI3: float, GJ2: float,
                        GJ3: float, motor_inertia=(0.0, 0.0, 0.0), gear_ratio=(1.0, 1.0, 1.0),
                        joint_inertia=(0.0, 0.0, 0.0)):  # fmt: skip
    """The manipulator's physical parameters from lengths, masses, ``EI``, ``GJ``, motors and gears.

    Parameters
    ----------
    l2, l3 : float
        Link lengths [m].
    m2, m3 : float
        Point masses at joint 3 and at the tip [kg].
    EI2, EI3 : float
        Bending stiffnesses [N m²] (``Kb = EI/ℓ³``).
    GJ2, GJ3 : float
        Torsional stiffnesses [N m²/rad] (``Kt = GJ/ℓ``).
    motor_inertia : 3 floats
        Rotor inertias ``J_m`` [kg m²] of joints 1-3.
    gear_ratio : 3 floats
        Gear ratios ``n`` (motor turns per joint turn); the joint sees ``n² J_m``.
    joint_inertia : 3 floats
        Further inertia on the joint side [kg m²] (gear output, hub).

    Returns
    -------
    PhysicalParameters
        ``J_j = n_j² J_mj + J_joint,j``, ``Kb = EI/ℓ³``, ``Kt = GJ/ℓ``.

    Examples
    --------
    >>> p = physical_parameters(l2=1.0, l3=1.0, m2=5.0, m3=13.0, EI2=13.0, EI3=13.0, GJ2=10.0, GJ3=10.0,
    ...                         motor_inertia=(4e-5, 4e-5, 1.5e-5), gear_ratio=(100, 100, 100))
    >>> round(p["J1"], 6), p["Kb3"], p["Kt2"]
    (0.4, 13.0, 10.0)
    """
    from flexred.models.manipulator.parameters import PhysicalParameters

    J = [float(n) ** 2 * float(jm) + float(jj) for n, jm, jj in zip(gear_ratio, motor_inertia, joint_inertia)]
    if len(J) != 3:
        raise FlexredValueError("motor_inertia, gear_ratio and joint_inertia need 3 values each (joints 1-3)")
    values = {"J1": J[0], "J2": J[1], "J3": J[2], "m2": m2, "m3": m3, "l2": l2, "l3": l3,
              "Kb2": EI2 / l2**3, "Kb3": EI3 / l3**3, "Kt2": GJ2 / l2, "Kt3": GJ3 / l3}  # fmt: skip
    bad = [k for k, v in values.items() if not (isinstance(v, float | int) and math.isfinite(v))]
    if bad:
        raise FlexredValueError(f"physical_parameters: {bad} are not finite numbers")
    return PhysicalParameters.from_mapping(values)
