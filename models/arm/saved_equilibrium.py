r"""The static equilibrium of a gravity-loaded arm in a saved arm file (:mod:`flexred.models.arm.io`).

A gravity arm (:meth:`ArmModel.from_energies(..., gravity=) <flexred.models.arm.ArmModel.from_energies>`)
carries a :class:`~flexred.models.gravity.GravityEquilibrium`: the gravity vector, the deflection
names, ``e*(θ, p)`` and ``τ*(θ, p)`` as sympy matrices, the input names and whether ``e*`` is a
polynomial in sin/cos. The saved arm's JSON document holds it as the entry ``"equilibrium"``::

    {"gravity": [float.hex, float.hex, float.hex],   # g [m/s²], exact
     "deflections": [...], "inputs": [...],
     "deflection": srepr text, "holding_torque": srepr text, "polynomial": bool}

The expressions are stored and rebuilt like the matrices' symbolic parts (``sympy.srepr`` text,
:func:`flexred.models.srepr_text.expression_from_srepr`: nothing executed, the text must print
back to itself), so the loaded equilibrium has the same :meth:`GravityEquilibrium.digest` and the
loaded arm the same ``source_hash``.
"""

from __future__ import annotations

import sympy as sp

from flexred.errors import FlexredValueError
from flexred.models.gravity import Gravity, GravityEquilibrium
from flexred.models.srepr_text import expression_from_srepr

__all__ = ["equilibrium_entry", "equilibrium_from_entry"]


def equilibrium_entry(equilibrium: GravityEquilibrium) -> dict:
    """The JSON entry of ``equilibrium`` (floats as ``float.hex``, expressions as ``sympy.srepr``).

    Raises
    ------
    FlexredValueError
        ``e*`` or ``τ*`` holds a construct that :func:`equilibrium_from_entry` could not rebuild.
    """
    entry = {
        "gravity": [float(v).hex() for v in equilibrium.gravity.vector],
        "deflections": list(equilibrium.deflections),
        "inputs": list(equilibrium.inputs),
        "deflection": sp.srepr(equilibrium.deflection),
        "holding_torque": sp.srepr(equilibrium.holding_torque),
        "polynomial": bool(equilibrium.polynomial),
    }
    for key in ("deflection", "holding_torque"):
        expression_from_srepr(entry[key])  # refuse now what could not be loaded later
    return entry


def _column(entry: dict, key: str, rows: int) -> sp.ImmutableMatrix:
    value = expression_from_srepr(entry[key])
    if not (isinstance(value, sp.ImmutableMatrix) and value.shape == (rows, 1)):
        shape = getattr(value, "shape", None)
        raise FlexredValueError(
            f"equilibrium.{key} is a {type(value).__name__} of shape {shape}; an immutable matrix ({rows}, 1) is required"
        )
    return value


def equilibrium_from_entry(entry: dict, inputs: tuple[str, ...]) -> GravityEquilibrium:
    """The :class:`GravityEquilibrium` of a saved arm's ``"equilibrium"`` entry.

    Parameters
    ----------
    entry : dict
        As written by :func:`equilibrium_entry`.
    inputs : tuple of str
        The arm's input names (the holding torques are one per input).

    Raises
    ------
    FlexredValueError
        A gravity vector that is not three finite numbers (or is zero), input names that are not the
        arm's, names that are not strings, expressions that do not rebuild or have the wrong shape.
    """
    vector = entry["gravity"]
    if not (isinstance(vector, list) and len(vector) == 3 and all(isinstance(v, str) for v in vector)):
        raise FlexredValueError(f"equilibrium.gravity = {vector!r} must be 3 numbers written with float.hex")
    gravity = Gravity(tuple(float.fromhex(v) for v in vector))
    deflections = tuple(entry["deflections"])
    stored_inputs = tuple(entry["inputs"])
    if not all(isinstance(s, str) for s in deflections + stored_inputs):
        raise FlexredValueError("equilibrium.deflections and equilibrium.inputs must be lists of names (str)")
    if stored_inputs != tuple(inputs):
        raise FlexredValueError(f"equilibrium.inputs = {list(stored_inputs)} are not the arm's inputs {list(inputs)}")
    polynomial = entry["polynomial"]
    if not isinstance(polynomial, bool):
        raise FlexredValueError(f"equilibrium.polynomial = {polynomial!r} must be true or false")
    return GravityEquilibrium(
        gravity=gravity,
        deflections=deflections,
        deflection=_column(entry, "deflection", len(deflections)),
        inputs=stored_inputs,
        holding_torque=_column(entry, "holding_torque", len(stored_inputs)),
        polynomial=polynomial,
    )
