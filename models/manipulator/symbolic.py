"""The hand-over from the symbolic derivation (:mod:`flexred.models.manipulator`) to :mod:`flexred.codegen`."""

from __future__ import annotations

import functools
import hashlib
import types
from dataclasses import dataclass

import numpy as np
import sympy as sp

from flexred.errors import FlexredTypeError, FlexredValueError
from flexred.models.manipulator import condense as _condense
from flexred.models.manipulator.energies import COORDINATE_NAMES, Energies, default_energies
from flexred.models.manipulator.linearize import LinearizedModel, linearize
from flexred.arrays import read_only_copy

__all__ = [
    "SymbolicModel",
    "GENERATOR_VERSION",
    "MODEL_NAMES",
    "FULL13_OUTPUTS",
    "Derivation",
    "derive",
    "symbolic_model",
    "source_hash",
]


@dataclass(frozen=True)
class SymbolicModel:
    """A linear second-order model ``M(θ, p) q'' + K(θ, p) q = B u``, ``y = C q``, symbolically.

    Attributes
    ----------
    name : str
        ``"full13"``, ``"tangential"``, ``"radial"`` or ``"coupled"``.
    M, K : sympy.Matrix, shape (n, n)
        Mass and stiffness matrices in the symbols of ``angles`` and ``parameters`` only.
    B : numpy.ndarray, shape (n, m)
        Constant input matrix (generalized forces from the inputs).
    C : numpy.ndarray, shape (p, n)
        Constant output matrix (outputs from the coordinates).
    angles : tuple of sympy.Symbol
        The joint angles θ1, θ2, θ3 [rad], in this order (all three, also where M, K do not
        depend on some of them).
    parameters : tuple of sympy.Symbol
        The parameter symbols, in the order generated functions take them.
    coordinates, inputs, outputs : tuple of str
        Names of the generalized coordinates (n), inputs (m) and outputs (p).
    source_hash : str
        Hash of the energy expressions and of the generator version that produced ``M`` and ``K``.
    """

    name: str
    M: sp.Matrix
    K: sp.Matrix
    B: np.ndarray
    C: np.ndarray
    angles: tuple[sp.Symbol, ...]
    parameters: tuple[sp.Symbol, ...]
    coordinates: tuple[str, ...]
    inputs: tuple[str, ...]
    outputs: tuple[str, ...]
    source_hash: str


# --------------------------------------------------------------------------------------------
# Derivation from the energies (the single source of truth) to the SymbolicModels.
#: Version of this derivation; part of every ``source_hash`` (bump it when the derivation changes).
GENERATOR_VERSION = "flexred.models.manipulator/1"

#: The models :func:`symbolic_model` knows.
MODEL_NAMES: tuple[str, ...] = ("full13", "tangential", "radial", "coupled")

#: Outputs of the full13 model: the joint angles [rad] and the tip deflections [m] of both links
#: (all linear in ``q`` with constant coefficients, unlike the adapted ``v̄`` coordinates).
FULL13_OUTPUTS: tuple[str, ...] = ("theta1", "theta2", "theta3", "v_y2", "v_z2", "v_y3", "v_z3")


def source_hash(energies: Energies, name: str) -> str:
    """sha256 of ``srepr`` of ``T``, ``U`` and ``f``, the model name and :data:`GENERATOR_VERSION`."""
    h = hashlib.sha256()
    for part in (GENERATOR_VERSION, name, sp.srepr(energies.T), sp.srepr(energies.U),
                 sp.srepr(sp.Tuple(*energies.generalized_forces))):  # fmt: skip
        h.update(part.encode())
        h.update(b"\x00")
    return h.hexdigest()


@dataclass(frozen=True)
class Derivation:
    """Everything derived from one :class:`~flexred.models.manipulator.energies.Energies`.

    Attributes
    ----------
    energies : Energies
    linearized : LinearizedModel
        The 13-coordinate ``M(θ)``, ``K(θ)`` (physical).
    condensed : mapping (read-only)
        ``{"coupled", "tangential", "radial"}`` -> normalized
        :class:`~flexred.models.manipulator.condense.CondensedModel`; empty if the energies do not allow
        condensation (see ``condensation_error``).
    condensation_error : str or None
        Why the condensed models are unavailable for these energies, if they are.
    """

    energies: Energies
    linearized: LinearizedModel
    condensed: types.MappingProxyType
    condensation_error: str | None


@functools.lru_cache(maxsize=8)
def derive(energies: Energies) -> Derivation:
    """Derive the linear models from the energies ``T`` and ``U``.

    Parameters
    ----------
    energies : Energies
        Default :func:`~flexred.models.manipulator.energies.default_energies`; a modified copy
        (:meth:`Energies.with_energies`) changes every model downstream.

    Returns
    -------
    Derivation
        Cached per ``energies`` (repeated calls are free).

    Raises
    ------
    FlexredTypeError
        ``energies`` is not an ``Energies``.
    FlexredValueError
        The energies admit no linearization at rest (see :func:`linearize`).

    Examples
    --------
    >>> from flexred.models.manipulator.energies import default_energies
    >>> d = derive(default_energies())
    >>> sorted(d.condensed)
    ['coupled', 'radial', 'tangential']
    """
    if not isinstance(energies, Energies):
        raise FlexredTypeError(f"energies={energies!r} has type {type(energies).__name__}; an Energies is required")
    lin = linearize(energies)
    try:
        condensed = _condense.condensed_models(energies)
        error = None
    except FlexredValueError as exc:  # recorded, and raised again when a condensed model is asked for
        condensed, error = types.MappingProxyType({}), str(exc)
    return Derivation(energies=energies, linearized=lin, condensed=condensed, condensation_error=error)


@functools.lru_cache(maxsize=32)
def _symbolic_model(name: str, energies: Energies) -> SymbolicModel:
    d = derive(energies)
    if name == "full13":
        lin = d.linearized
        index = {n: i for i, n in enumerate(COORDINATE_NAMES)}
        C = np.zeros((len(FULL13_OUTPUTS), len(COORDINATE_NAMES)))
        for r, n in enumerate(FULL13_OUTPUTS):
            C[r, index[n]] = 1.0
        return SymbolicModel(
            name=name, M=lin.M, K=lin.K, B=read_only_copy(lin.force_matrix.tolist()), C=read_only_copy(C),
            angles=tuple(energies.angles), parameters=tuple(energies.parameters),
            coordinates=tuple(s.name for s in energies.coordinates),
            inputs=tuple(s.name for s in energies.inputs), outputs=FULL13_OUTPUTS,
            source_hash=source_hash(energies, name),
        )  # fmt: skip
    if not d.condensed:
        raise FlexredValueError(f"model {name!r} is not available for these energies: {d.condensation_error}")
    m = d.condensed[name]
    return SymbolicModel(
        name=name, M=m.M, K=m.K, B=read_only_copy(m.B.tolist()), C=read_only_copy(np.eye(len(m.coordinates))),
        angles=tuple(energies.angles), parameters=tuple(m.parameters), coordinates=m.coordinates,
        inputs=m.inputs, outputs=m.coordinates, source_hash=source_hash(energies, name),
    )  # fmt: skip


def symbolic_model(name: str, energies: Energies | None = None) -> SymbolicModel:
    """The symbolic linear model ``name`` (the hand-over to :mod:`flexred.codegen`).

    Parameters
    ----------
    name : {"full13", "tangential", "radial", "coupled"}
        * ``full13``: the 13 coordinates of eq. 8 (``COORDINATE_NAMES``), physical units and
          parameters ``(J1, J2, J3, m2, m3, l2, l3, Kb2, Kb3, Kt2, Kt3)``; inputs ``tau1..3``
          [N m]; outputs :data:`FULL13_OUTPUTS`. Its ``M`` is singular (massless links), so it
          is not a :class:`~flexred.models.second_order.SecondOrderModel`; use it for checks.
        * ``tangential`` (eq. 11): coordinates/outputs ``theta1, vbar_z2, vbar_z3``; input
          ``taubar1``; depends on ``θ2`` and ``θ3``.
        * ``radial`` (eq. 12): coordinates/outputs ``theta2, vbar_y2, theta3, vbar_y3`` (the
          order of Example 2); inputs ``taubar2, taubar3``; depends on ``θ3`` only.
        * ``coupled``: both together (tangential first), inputs ``taubar1..3``.

        The condensed models are normalized: time ``ωt`` with ``ω = sqrt(Kb3/m3)``, torques
        ``τ/(Kb3 ℓ3²)``, parameters ``(j1, j2, j3, m, l, k, kt)`` (all seven for each model, in
        this order; see :mod:`flexred.models.manipulator.parameters`). No model depends on ``θ1``.
    energies : Energies, optional
        Default :func:`~flexred.models.manipulator.energies.default_energies`.

    Returns
    -------
    SymbolicModel
        Cached: repeated calls return the same object.

    Raises
    ------
    FlexredValueError
        Unknown ``name``, or a condensed model asked for energies that do not allow condensation.

    Examples
    --------
    >>> m = symbolic_model("radial")
    >>> m.coordinates, m.inputs, [str(p) for p in m.parameters]
    (('theta2', 'vbar_y2', 'theta3', 'vbar_y3'), ('taubar2', 'taubar3'), ['j1', 'j2', 'j3', 'm', 'l', 'k', 'kt'])
    """
    if not isinstance(name, str) or name not in MODEL_NAMES:
        raise FlexredValueError(f"name={name!r} is not a model; allowed are {MODEL_NAMES}")
    return _symbolic_model(name, default_energies() if energies is None else energies)
