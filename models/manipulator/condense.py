"""Exact static condensation of the massless coordinates; tangential and radial models (eqs. 11-12).

The 13-coordinate mass matrix ``M(θ)`` is singular: the links are massless and the masses are
points, so six combinations of coordinates move no mass. With the coordinates adapted to them,

.. math::

    \\bar v_{z3} = (v_{z3} + \\ell_3 \\sin\\theta_3\\, \\varphi_{x2} - \\ell_3 \\cos\\theta_3\\, \\varphi_{y2})/\\ell_3,
    \\qquad \\bar v_{y3} = (v_{y3} + \\ell_3 \\varphi_{z2})/\\ell_3,
    \\qquad \\bar v_{y2} = v_{y2}/\\ell_3, \\quad \\bar v_{z2} = v_{z2}/\\ell_3,

(``ℓ3 v̄_z3``, ``ℓ3 v̄_y3``: the tip's displacement relative to link 3's undeformed line through
joint 3 *plus* the displacement that link 2's tip rotations cause; the sign of the ``φ_y2`` term
follows from right-handed rotations, see docs/errata.md), the massless directions are exactly the
six tip rotations ``c = (φ_x2, φ_y2, φ_z2, φ_x3, φ_y3, φ_z3)`` at fixed ``a = (θ1, v̄_z2, v̄_z3,
θ2, v̄_y2, θ3, v̄_y3)``. In these coordinates ``M = diag(M_aa, 0)`` and no torque acts on ``c``,
so the ``c`` equations are static, ``K_ca a + K_cc c = 0``, and eliminating them is exact:

.. math::

    M_{aa} \\ddot a + (K_{aa} - K_{ac} K_{cc}^{-1} K_{ca})\\, a = B_a \\tau .

The elimination is done one pivot at a time, cancelling each entry and reducing it modulo
``sin² + cos² = 1`` (:func:`~flexred.models.manipulator.linearize.simplify_trig_rational`), which keeps
the rational expressions small; no matrix is inverted symbolically.

The coordinate change is nonlinear (``sin θ3 φ_x2``), but at rest with zero deflection its
Jacobian ``S(θ)`` is what transforms the linearized equations, ``M̃ = Sᵀ M S``, ``K̃ = Sᵀ K S``.

Normalization (eqs. 11-12): time ``τ = ω t`` with ``ω = sqrt(Kb3/m3)``, ``M̄ = M_aa/(m3 ℓ3²)``,
``K̄ = K_red/(Kb3 ℓ3²)``, ``τ̄_j = τ_j/(Kb3 ℓ3²)``, and the parameters ``j_i = J_i/(m3 ℓ3²)``,
``m = m2/m3``, ``ℓ = ℓ2/ℓ3``, ``k = Kb2/Kb3``, ``k_t = Kt2/(Kb3 ℓ3²)`` (link 2's torsion; link 3's
torsion carries no mass and drops out).
"""

from __future__ import annotations

import functools
import types
from dataclasses import dataclass

import sympy as sp

from flexred.errors import FlexredValueError
from flexred.models.manipulator.energies import Energies
from flexred.models.manipulator.linearize import LinearizedModel, is_trig_zero, linearize, simplify_trig_rational

__all__ = [
    "TANGENTIAL_COORDINATES",
    "RADIAL_COORDINATES",
    "COUPLED_COORDINATES",
    "CONDENSED_COORDINATES",
    "CoordinateChange",
    "CondensedModel",
    "default_coordinate_change",
    "condense",
    "normalize",
    "split",
    "angle_dependence",
    "condensed_models",
]

#: Coordinates of the tangential model (eq. 11), in the report's order.
TANGENTIAL_COORDINATES: tuple[str, ...] = ("theta1", "vbar_z2", "vbar_z3")
#: Coordinates of the radial model (eq. 12), in the report's order.
RADIAL_COORDINATES: tuple[str, ...] = ("theta2", "vbar_y2", "theta3", "vbar_y3")
#: Coordinates of the coupled condensed model: tangential, then radial.
COUPLED_COORDINATES: tuple[str, ...] = TANGENTIAL_COORDINATES + RADIAL_COORDINATES
#: The six massless coordinates that are condensed out.
CONDENSED_COORDINATES: tuple[str, ...] = ("phi_x2", "phi_y2", "phi_z2", "phi_x3", "phi_y3", "phi_z3")


@dataclass(frozen=True)
class CoordinateChange:
    """``q = S(θ) [a; c]`` at rest: retained coordinates ``a`` and massless coordinates ``c``.

    Attributes
    ----------
    S : sympy.Matrix, shape (13, 13)
        Columns: ``∂q/∂a_i`` then ``∂q/∂c_j`` at zero deflection (functions of the angles and
        parameters).
    retained : tuple of str
        Names of ``a`` (:data:`COUPLED_COORDINATES`).
    condensed : tuple of str
        Names of ``c`` (:data:`CONDENSED_COORDINATES`).
    definitions : tuple of sympy.Expr
        Each retained coordinate in terms of ``q`` (for documentation and outputs).
    """

    S: sp.Matrix
    retained: tuple[str, ...]
    condensed: tuple[str, ...]
    definitions: tuple[sp.Expr, ...]


@dataclass(frozen=True)
class CondensedModel:
    """``M a'' + K a = B u`` after condensation (physical or normalized).

    Attributes
    ----------
    M, K : sympy.Matrix, shape (n, n)
        Mass and stiffness matrices of the retained coordinates.
    B : sympy.Matrix, shape (n, m)
        Generalized forces per unit input (constant entries).
    coordinates : tuple of str
        Names of the retained coordinates.
    inputs : tuple of str
        Names of the inputs (``tau1``.. physical, ``taubar1``.. normalized).
    parameters : tuple of sympy.Symbol
        Parameter symbols the matrices are written in (fixed order).
    normalized : bool
        Whether time, torques and parameters are the report's normalized ones.
    """

    M: sp.Matrix
    K: sp.Matrix
    B: sp.Matrix
    coordinates: tuple[str, ...]
    inputs: tuple[str, ...]
    parameters: tuple[sp.Symbol, ...]
    normalized: bool


def default_coordinate_change(energies: Energies) -> CoordinateChange:
    """The adapted coordinates of eqs. 11-12 (module docstring) for the default kinematics.

    Parameters
    ----------
    energies : Energies
        Supplies the coordinate and parameter symbols (``l3``).

    Returns
    -------
    CoordinateChange
    """
    q = energies.coordinates
    by_name = {s.name: s for s in q}
    l3 = energies.symbol("l3")
    th3 = by_name["theta3"]
    a = [sp.Symbol(n, real=True) for n in COUPLED_COORDINATES]
    A = dict(zip(COUPLED_COORDINATES, a))
    c = [by_name[n] for n in CONDENSED_COORDINATES]
    px2, py2, pz2 = by_name["phi_x2"], by_name["phi_y2"], by_name["phi_z2"]
    q_of = {
        "theta1": A["theta1"],
        "theta2": A["theta2"],
        "theta3": A["theta3"],
        "v_y2": l3 * A["vbar_y2"],
        "v_z2": l3 * A["vbar_z2"],
        "v_y3": l3 * A["vbar_y3"] - l3 * pz2,
        "v_z3": l3 * A["vbar_z3"] - l3 * sp.sin(th3) * px2 + l3 * sp.cos(th3) * py2,
    }
    q_vec = sp.Matrix([q_of.get(s.name, s) for s in q])
    rest = {s: 0 for s in c}
    S = q_vec.jacobian(a + c).subs(rest)
    V = {s.name: s for s in q}
    definitions = (
        V["theta1"],
        V["v_z2"] / l3,
        (V["v_z3"] + l3 * sp.sin(th3) * px2 - l3 * sp.cos(th3) * py2) / l3,
        V["theta2"],
        V["v_y2"] / l3,
        V["theta3"],
        (V["v_y3"] + l3 * pz2) / l3,
    )
    return CoordinateChange(S=S, retained=COUPLED_COORDINATES, condensed=CONDENSED_COORDINATES,
                            definitions=definitions)  # fmt: skip


def eliminate(K: sp.Matrix, index: int, angles) -> sp.Matrix:
    """Schur complement of the pivot ``K[index, index]`` (symmetric ``K``), simplified entrywise."""
    pivot = K[index, index]
    if is_trig_zero(pivot, angles):
        raise FlexredValueError(
            f"the stiffness of condensed coordinate number {index} is zero ({pivot}); a massless "
            "coordinate without stiffness cannot be condensed (the model is not well posed)"
        )
    keep = [i for i in range(K.shape[0]) if i != index]
    out = sp.zeros(len(keep), len(keep))
    for r, i in enumerate(keep):
        for s, j in enumerate(keep):
            if s < r:
                out[r, s] = out[s, r]
                continue
            if K[i, index] == 0 or K[index, j] == 0:
                out[r, s] = K[i, j]
            else:
                out[r, s] = simplify_trig_rational(K[i, j] - K[i, index] * K[index, j] / pivot, angles)
    return out


def condense(linear: LinearizedModel, change: CoordinateChange | None = None) -> CondensedModel:
    """Eliminate the massless coordinates exactly (static condensation), in physical units.

    Parameters
    ----------
    linear : LinearizedModel
        The 13-coordinate ``M(θ)``, ``K(θ)``.
    change : CoordinateChange, optional
        Adapted coordinates; default :func:`default_coordinate_change`.

    Returns
    -------
    CondensedModel
        ``normalized=False``: ``M`` in kg m², ``K`` in N m (the ``v̄`` are dimensionless), ``B``
        maps the joint torques [N m].

    Raises
    ------
    FlexredValueError
        The condensed directions are not massless (``M S_c ≠ 0``; e.g. energies with a rotary
        inertia on a tip rotation), a torque acts on them, or one has no stiffness.
    """
    energies = linear.energies
    angles = energies.angles
    change = change or default_coordinate_change(energies)
    S = change.S
    n_a = len(change.retained)
    Mt = (S.T * linear.M * S).applyfunc(sp.expand)
    for j, name in enumerate(change.condensed):
        column = Mt[:, n_a + j]
        if not all(is_trig_zero(x, angles) for x in column):
            raise FlexredValueError(
                f"coordinate {name!r} is not massless for these energies (M S_c has nonzero column "
                f"{[str(x) for x in column if x != 0][:3]}...); static condensation needs massless "
                "directions: use the full13 model or supply a CoordinateChange for these energies"
            )
    Bt = (S.T * linear.force_matrix).applyfunc(sp.expand)
    if not Bt[n_a:, :].is_zero_matrix:
        raise FlexredValueError(
            f"inputs act on the condensed coordinates {change.condensed} (Sᵀ f has nonzero rows there); "
            "allowed are inputs acting only on the retained coordinates"
        )
    Kt = (S.T * linear.K * S).applyfunc(sp.expand)
    for _ in range(len(change.condensed)):
        Kt = eliminate(Kt, Kt.shape[0] - 1, angles)
    M_aa = Mt[:n_a, :n_a].applyfunc(lambda x: simplify_trig_rational(x, angles))
    used = M_aa.free_symbols | Kt.free_symbols
    params = tuple(s for s in energies.parameters if s in used)
    return CondensedModel(M=M_aa, K=Kt, B=Bt[:n_a, :], coordinates=change.retained,
                          inputs=tuple(s.name for s in energies.inputs), parameters=params,
                          normalized=False)  # fmt: skip


def normalize(condensed: CondensedModel, energies: Energies) -> CondensedModel:
    """Write a physical condensed model in the report's normalized time, torques and parameters.

    Parameters
    ----------
    condensed : CondensedModel
        Output of :func:`condense` (``normalized=False``).
    energies : Energies
        Supplies ``normalization``, ``normalized_parameters`` and ``reference_scales``.

    Returns
    -------
    CondensedModel
        ``normalized=True``, parameters ``energies.normalized_parameters`` (all of them, in
        their fixed order, also those an entry does not depend on), inputs ``taubar1..3``.

    Raises
    ------
    FlexredValueError
        A physical parameter or reference scale survives the normalization (the energies'
        ``normalization`` is incomplete for this model).
    """
    if condensed.normalized:
        raise FlexredValueError("condensed is already normalized; pass the output of condense()")
    m3, l3, Kb3 = energies.reference_scales
    angles = energies.angles
    subs = dict(energies.normalization)

    def norm(x, scale):
        return simplify_trig_rational(sp.sympify(x).subs(subs) / scale, angles)

    M = condensed.M.applyfunc(lambda x: norm(x, m3 * l3**2))
    K = condensed.K.applyfunc(lambda x: norm(x, Kb3 * l3**2))
    # f = B τ = B (Kb3 ℓ3²) τ̄, and the equation is divided by Kb3 ℓ3²: B is unchanged.
    allowed = set(energies.normalized_parameters) | set(angles)
    extra = (M.free_symbols | K.free_symbols) - allowed
    if extra:
        raise FlexredValueError(
            f"the normalized model still depends on {sorted(map(str, extra))}; energies.normalization "
            f"must write every physical parameter through {[str(s) for s in energies.normalized_parameters]} "
            f"and the scales {[str(s) for s in energies.reference_scales]}"
        )
    return CondensedModel(M=M, K=K, B=condensed.B, coordinates=condensed.coordinates,
                          inputs=tuple(n.replace("tau", "taubar") for n in condensed.inputs),
                          parameters=tuple(energies.normalized_parameters), normalized=True)  # fmt: skip


def split(coupled: CondensedModel, energies: Energies) -> dict[str, CondensedModel]:
    """Split the coupled condensed model into the tangential and radial models.

    Parameters
    ----------
    coupled : CondensedModel
        With coordinates :data:`COUPLED_COORDINATES`.
    energies : Energies
        For the angle symbols.

    Returns
    -------
    dict
        ``{"tangential": ..., "radial": ...}``; inputs ``taubar1`` (tangential) and
        ``taubar2, taubar3`` (radial).

    Raises
    ------
    FlexredValueError
        The mass or stiffness matrix couples the two groups (they are independent only for
        energies that keep the in-plane and out-of-plane motions apart).
    """
    index = {n: i for i, n in enumerate(coupled.coordinates)}
    groups = {"tangential": TANGENTIAL_COORDINATES, "radial": RADIAL_COORDINATES}
    it = [index[n] for n in TANGENTIAL_COORDINATES]
    ir = [index[n] for n in RADIAL_COORDINATES]
    for label, A in (("M", coupled.M), ("K", coupled.K)):
        cross = A.extract(it, ir)
        if not all(is_trig_zero(x, energies.angles) for x in cross):
            raise FlexredValueError(
                f"{label} couples the tangential and radial coordinates ({[str(x) for x in cross if x != 0][:3]}); "
                "the model does not decouple: use the coupled model"
            )
    out = {}
    for name, coords in groups.items():
        idx = [index[n] for n in coords]
        B = coupled.B.extract(idx, list(range(coupled.B.shape[1])))
        used = [j for j in range(B.shape[1]) if any(B[i, j] != 0 for i in range(B.shape[0]))]
        out[name] = CondensedModel(
            M=coupled.M.extract(idx, idx), K=coupled.K.extract(idx, idx),
            B=B.extract(list(range(B.shape[0])), used), coordinates=coords,
            inputs=tuple(coupled.inputs[j] for j in used), parameters=coupled.parameters,
            normalized=coupled.normalized,
        )  # fmt: skip
    return out


def angle_dependence(model: CondensedModel, energies: Energies) -> tuple[str, ...]:
    """Names of the joint angles that ``M`` or ``K`` depend on (e.g. ``('theta3',)`` for radial).

    Parameters
    ----------
    model : CondensedModel
    energies : Energies
        For the angle symbols.

    Returns
    -------
    tuple of str
        In the order θ1, θ2, θ3.
    """
    used = model.M.free_symbols | model.K.free_symbols
    return tuple(a.name for a in energies.angles if a in used)


@functools.lru_cache(maxsize=8)
def condensed_models(energies: Energies) -> types.MappingProxyType:
    """Coupled, tangential and radial normalized models (read-only mapping, cached per energies).

    Parameters
    ----------
    energies : Energies

    Returns
    -------
    types.MappingProxyType
        ``{"coupled", "tangential", "radial"}`` -> normalized :class:`CondensedModel`.

    Raises
    ------
    FlexredValueError
        The energies do not allow condensation or decoupling (see :func:`condense`, :func:`split`).
    """
    coupled = normalize(condense(linearize(energies)), energies)
    parts = split(coupled, energies)
    return types.MappingProxyType({"coupled": coupled, **parts})
